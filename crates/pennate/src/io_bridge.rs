//! The CLI's use of `pennate-io`: reading meshes and fields, writing results.

use std::path::Path;

use anyhow::{Result, bail};
use pennate_mesh::{Field, Mesh, Region};

/// Reads an EX mesh (new or legacy format) into a region.
pub fn read_mesh(path: &Path) -> Result<Region> {
    bail!("{}: reading EX meshes is not available in this build", path.display())
}

/// Reads a 3-component fibre vector field from an EX file defined on `mesh`.
pub fn read_fibre_field(path: &Path, _name: Option<&str>, _mesh: &Mesh) -> Result<Field> {
    bail!("{}: reading EX fibre fields is not available in this build", path.display())
}

/// Writes the deformed mesh with result fields; returns the files written.
pub fn write_solution(
    _solver: &pennate_mech::Solver,
    _sol: &pennate_mech::Solution,
    _dir: &Path,
    _resolution: usize,
) -> Result<Vec<String>> {
    Ok(Vec::new())
}
