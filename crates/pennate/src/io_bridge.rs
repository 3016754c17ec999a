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
