//! The CLI's use of `pennate-io`: reading meshes and fields, writing results.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use pennate_io::vtu::{VtuOptions, write_mesh_vtu};
use pennate_mesh::{Field, FieldKind, Mesh, Region};

/// Reads an EX mesh (new or legacy format) into a region. A legacy pair may be
/// given as `mesh.exnode,mesh.exelem`.
pub fn read_mesh(path: &Path) -> Result<Region> {
    let s = path.to_string_lossy();
    let parts: Vec<&str> = s.split(',').collect();
    let region = if parts.len() > 1 {
        pennate_io::ex::read_files(&parts)?
    } else {
        pennate_io::ex::read_file(path)?
    };
    if region.mesh.element_count() == 0 {
        bail!("{}: the file has no elements", path.display());
    }
    Ok(region)
}

/// Reads a 3-component fibre vector field from an EX file written on the same mesh
/// (same node and element identifiers, e.g. the output of `pennate fit fibres`).
pub fn read_fibre_field(path: &Path, name: Option<&str>, mesh: &Mesh) -> Result<Field> {
    let region = read_mesh(path)?;
    if region.mesh.node_ids() != mesh.node_ids()
        || region
            .mesh
            .elements()
            .iter()
            .map(|e| e.id)
            .ne(mesh.elements().iter().map(|e| e.id))
    {
        bail!(
            "{}: the fibre field is defined on a different mesh (node or element identifiers differ); \
             write it with the same mesh as the problem",
            path.display()
        );
    }
    let field = match name {
        Some(n) => region
            .field(n)
            .ok_or_else(|| anyhow!("{}: no field `{n}`", path.display()))?,
        None => region
            .fields
            .iter()
            .find(|f| f.kind != FieldKind::Coordinate && f.component_count() == 3)
            .ok_or_else(|| {
                anyhow!(
                    "{}: no 3-component fibre field (name it with fibres.field_name)",
                    path.display()
                )
            })?,
    };
    if field.component_count() != 3 {
        bail!(
            "{}: field `{}` has {} components; a fibre vector field needs 3",
            path.display(),
            field.name,
            field.component_count()
        );
    }
    Ok(field.clone())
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

/// The solved state as a region: `coordinates` (deformed), `reference_coordinates`,
/// `displacement`, `pressure`, and the nodal result fields of
/// `Solver::nodal_result_fields`.
pub fn solution_region(
    solver: &pennate_mech::Solver,
    sol: &pennate_mech::Solution,
) -> Result<Region> {
    let mut reference = solver.reference.clone();
    reference.name = "reference_coordinates".into();
    let mut fields = vec![
        solver.deformed_field(sol),
        reference,
        solver.displacement_field(sol),
    ];
    if let Some(p) = solver.pressure_field(sol) {
        fields.push(p);
    }
    fields.extend(solver.nodal_result_fields(sol)?);
    Ok(Region {
        path: "/".into(),
        mesh: solver.mesh.clone(),
        fields,
        datapoints: None,
    })
}

/// Writes the deformed mesh with result fields; returns the files written.
pub fn write_solution(
    solver: &pennate_mech::Solver,
    sol: &pennate_mech::Solution,
    dir: &Path,
    resolution: usize,
) -> Result<Vec<String>> {
    let region = solution_region(solver, sol)?;
    write_region_pair(&region, dir, "deformed", resolution)
}

/// The lower-case extension of a path ("" when it has none).
pub(crate) fn ext(p: &Path) -> String {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Whether a path names a Zinc/CMGUI EX file (any of the extensions in use).
pub(crate) fn is_ex(p: &Path) -> bool {
    matches!(
        ext(p).as_str(),
        "exf" | "ex" | "ex2" | "ex3" | "exfile" | "exnode" | "exelem" | "exdata"
    )
}
