//! The CLI's use of `pennate-io`: reading meshes and fields, writing results.

use std::path::Path;

use anyhow::{Context, Result};
use pennate_io::vtu::{VtuOptions, write_mesh_vtu};
use pennate_mesh::Region;
use pennate_mesh::union::BodyRange;

/// The two files [`write_region_pair`] writes, for the output-is-input guard.
pub fn region_pair_files(dir: &Path, stem: &str) -> [std::path::PathBuf; 2] {
    [
        dir.join(format!("{stem}.exf")),
        dir.join(format!("{stem}.vtu")),
    ]
}

/// Writes a region as EX and VTU side by side; returns the file names.
pub fn write_region_pair(
    region: &Region,
    dir: &Path,
    stem: &str,
    resolution: usize,
) -> Result<Vec<String>> {
    let ex = dir.join(format!("{stem}.exf"));
    pennate_io::ex::write_region(&ex, region)
        .with_context(|| format!("cannot write {}", ex.display()))?;
    let vtu = dir.join(format!("{stem}.vtu"));
    write_mesh_vtu(
        &vtu,
        region,
        &VtuOptions {
            resolution: resolution.max(1),
        },
    )
    .with_context(|| format!("cannot write {}", vtu.display()))?;
    Ok(vec![ex.display().to_string(), vtu.display().to_string()])
}

/// The stems of the per-body files of `stem` (`STEM.BODY`, one per name in
/// `bodies`; none for one body).
pub fn body_stems(stem: &str, bodies: &[String]) -> Vec<String> {
    bodies.iter().map(|b| body_stem(stem, b)).collect()
}

/// The stem of body `body`'s own files beside `stem`: `STEM.BODY`.
fn body_stem(stem: &str, body: &str) -> String {
    format!("{stem}.{body}")
}

/// [`region_pair_files`] of `stem` and of its per-body stems.
pub fn region_and_body_files(dir: &Path, stem: &str, bodies: &[String]) -> Vec<std::path::PathBuf> {
    std::iter::once(stem.to_string())
        .chain(body_stems(stem, bodies))
        .flat_map(|s| region_pair_files(dir, &s))
        .collect()
}

/// The files of each rigid `[[body]]`'s moved geometry beside `stem`
/// (`pennate_project::body::BodySpec::rigid_output_files`: the names
/// [`write_rigid_bodies`] writes).
pub fn rigid_body_files(
    dir: &Path,
    stem: &str,
    bodies: &[pennate_project::body::BodySpec],
) -> Vec<std::path::PathBuf> {
    bodies
        .iter()
        .flat_map(|b| b.rigid_output_files(dir, stem))
        .collect()
}

/// Writes each rigid body moved to `load` to the files
/// `pennate_project::body::RigidBody::output_files` names (a mesh with its
/// coordinates as EX and VTU, triangles as ASCII STL); returns the files
/// written.
pub fn write_rigid_bodies(
    rigid: &[pennate_project::body::RigidBody],
    load: f64,
    dir: &Path,
    stem: &str,
    resolution: usize,
) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for body in rigid {
        let paths = body.output_files(dir, stem);
        if let (Some(region), [ex, vtu]) = (body.moved_region(load), paths.as_slice()) {
            pennate_io::ex::write_region(ex, &region)
                .with_context(|| format!("cannot write {}", ex.display()))?;
            let opts = VtuOptions {
                resolution: resolution.max(1),
            };
            write_mesh_vtu(vtu, &region, &opts)
                .with_context(|| format!("cannot write {}", vtu.display()))?;
        }
        if let (Some(triangles), [path]) = (body.moved_triangles(load), paths.as_slice()) {
            pennate_io::stl::write_stl(
                path,
                &body.name,
                &triangles,
                pennate_io::stl::StlEncoding::Ascii,
            )
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
        files.extend(paths.iter().map(|p| p.display().to_string()));
    }
    Ok(files)
}

/// Writes the deformed mesh with result fields as `deformed.exf`/`.vtu`
/// and, with several bodies (`bodies`: where each lies in the joined mesh),
/// each body alone as `deformed.BODY.exf`/`.vtu` (its own region with its
/// input's node and element identifiers, groups without the body prefix, so
/// that Zinc and ParaView open one body by itself); returns the files
/// written.
pub fn write_solution(
    solver: &pennate_mech::Solver,
    sol: &pennate_mech::Solution,
    dir: &Path,
    resolution: usize,
    bodies: &[BodyRange],
) -> Result<Vec<String>> {
    let region = solver.solution_region(sol)?;
    write_region_and_bodies(&region, dir, "deformed", resolution, bodies)
}

/// Writes `region` as `STEM.exf`/`.vtu` and, with several bodies
/// (`bodies`: where each lies in the joined mesh), each body alone as
/// `STEM.BODY.exf`/`.vtu` (`pennate_mesh::union::body_region_as_input`:
/// the input's identifiers, groups without the body prefix) — the names
/// [`region_and_body_files`] lists; returns the files written.
pub fn write_region_and_bodies(
    region: &Region,
    dir: &Path,
    stem: &str,
    resolution: usize,
    bodies: &[BodyRange],
) -> Result<Vec<String>> {
    with_bodies(region, stem, bodies, |r, s| {
        write_region_pair(r, dir, s, resolution)
    })
}

/// `write(region, stem)` and, for each of `bodies`, `write` of that body
/// alone (the input's identifiers) under `STEM.BODY`: the one per-body loop
/// of the solution and state writers; returns the files written.
fn with_bodies(
    region: &Region,
    stem: &str,
    bodies: &[BodyRange],
    mut write: impl FnMut(&Region, &str) -> Result<Vec<String>>,
) -> Result<Vec<String>> {
    let mut files = write(region, stem)?;
    for body in bodies {
        let part = pennate_mesh::union::body_region_as_input(region, body)?;
        files.extend(write(&part, &body_stem(stem, &body.name))?);
    }
    Ok(files)
}

/// Writes state `index` of a sequence, at `time` (s): the deformed mesh with
/// its result fields and a `time` field as EX, the same with the VTU
/// `TimeValue` (and so each of several `bodies` alone, `STEM.BODY.exf`/
/// `.vtu`, as [`write_solution`]), and the exact unknowns as a restart
/// state file (`pennate_io::series`); returns the files written.
#[allow(clippy::too_many_arguments)]
pub fn write_state(
    solver: &pennate_mech::Solver,
    sol: &pennate_mech::Solution,
    dir: &Path,
    stem: &str,
    index: usize,
    time: f64,
    resolution: usize,
    bodies: &[BodyRange],
) -> Result<Vec<String>> {
    let mut region = solver.solution_region(sol)?;
    region.fields.push(solver.time_field(time)?);
    let mut files = with_bodies(&region, stem, bodies, |r, s| {
        write_region_at_time(r, dir, s, resolution, time)
    })?;
    let state = dir.join(format!("{stem}.state"));
    pennate_io::series::StateFile {
        index,
        time,
        load: sol.level.load,
        activation: sol.level.activation,
        x: sol.x.clone(),
        p: sol.p.clone(),
    }
    .write(&state)
    .with_context(|| format!("cannot write {}", state.display()))?;
    files.push(state.display().to_string());
    Ok(files)
}

/// A state's region as `STEM.exf` and `STEM.vtu` (the VTU with its
/// `TimeValue`); returns the files written.
fn write_region_at_time(
    region: &Region,
    dir: &Path,
    stem: &str,
    resolution: usize,
    time: f64,
) -> Result<Vec<String>> {
    let ex = dir.join(format!("{stem}.exf"));
    pennate_io::ex::write_region(&ex, region)
        .with_context(|| format!("cannot write {}", ex.display()))?;
    let vtu = dir.join(format!("{stem}.vtu"));
    let opts = VtuOptions {
        resolution: resolution.max(1),
    };
    pennate_io::vtu::write_mesh_vtu_at_time(&vtu, region, &opts, time)
        .with_context(|| format!("cannot write {}", vtu.display()))?;
    Ok(vec![ex.display().to_string(), vtu.display().to_string()])
}
