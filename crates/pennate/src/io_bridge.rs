//! The CLI's use of `pennate-io`: reading meshes and fields, writing results.

use std::path::Path;

use anyhow::{Context, Result};
use pennate_io::vtu::{VtuOptions, write_mesh_vtu};
use pennate_mesh::Region;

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

/// Writes the deformed mesh with result fields; returns the files written.
pub fn write_solution(
    solver: &pennate_mech::Solver,
    sol: &pennate_mech::Solution,
    dir: &Path,
    resolution: usize,
) -> Result<Vec<String>> {
    let region = solver.solution_region(sol)?;
    write_region_pair(&region, dir, "deformed", resolution)
}

/// Writes state `index` of a sequence, at `time` (s): the deformed mesh with
/// its result fields and a `time` field as EX, the same with the VTU
/// `TimeValue`, and the exact unknowns as a restart state file
/// (`pennate_io::series`); returns the files written.
pub fn write_state(
    solver: &pennate_mech::Solver,
    sol: &pennate_mech::Solution,
    dir: &Path,
    stem: &str,
    index: usize,
    time: f64,
    resolution: usize,
) -> Result<Vec<String>> {
    let mut region = solver.solution_region(sol)?;
    region.fields.push(solver.time_field(time)?);
    let ex = dir.join(format!("{stem}.exf"));
    pennate_io::ex::write_region(&ex, &region)
        .with_context(|| format!("cannot write {}", ex.display()))?;
    let vtu = dir.join(format!("{stem}.vtu"));
    let opts = VtuOptions {
        resolution: resolution.max(1),
    };
    pennate_io::vtu::write_mesh_vtu_at_time(&vtu, &region, &opts, time)
        .with_context(|| format!("cannot write {}", vtu.display()))?;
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
    Ok([ex, vtu, state]
        .iter()
        .map(|p| p.display().to_string())
        .collect())
}
