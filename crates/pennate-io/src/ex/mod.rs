//! Zinc / CMGUI EX files: the format cmlibs.zinc 4.x reads and writes (`EX
//! Version: 3`, `.exf`), its version 2 predecessor, and the legacy CMGUI/CMISS
//! `.exnode` / `.exelem` / `.exdata` files.
//!
//! * [`read_files`] reads one or more files (e.g. an `.exnode` and its `.exelem`)
//!   into one [`Region`]; [`ExReader`] does the same incrementally. Files named
//!   `*.exdata` put nodes without a `!#nodeset` directive into the data points.
//! * [`write_region`] writes a region as Zinc 4 does: node and element templates
//!   (deduplicated), scale factor sets, versions, face/line meshes, groups, data
//!   points; numbers as `%.15e` (16 significant digits).
//! * [`write_datapoints`] writes a [`PointSet`] alone (`!#nodeset datapoints`).
//!
//! Every error names the file and line and says what was expected; no input makes
//! the reader panic (it is fuzzed, see `fuzz/`).
//!
//! Model limits (refused with an error naming the line, never skipped): real
//! values only (no integer, string or element:xi fields), node-based parameters
//! only (no `element based`/`grid based`/`constant` fields, no time sequences),
//! line/square/cube shapes, `no modify` bases, one region per model. Fields on
//! face/line elements are refused; face and line meshes are kept as topology.
//! The one thing read but not kept: which groups data points belong to (a
//! [`PointSet`] has no groups), so a group of data points only — the `Group name:`
//! every legacy `.exdata` file starts with — is dropped.

mod build;
mod lexer;
mod read;
mod write;

use std::path::Path;

use pennate_mesh::{PointSet, Region};

use crate::format_error::FormatError;

pub(crate) use write::{datapoints_text, region_text};
pub use write::{datapoints_to_string, region_to_string, write_datapoints, write_region};

/// Reads EX files one after another into one region (Zinc's `Region.readFile`
/// called once per file).
///
/// Nodes, elements and groups with the same identifier or name in several files
/// are merged, so an `.exelem` may come before or after its `.exnode`.
#[derive(Debug, Default)]
pub struct ExReader {
    builder: build::Builder,
}

impl ExReader {
    /// A reader with no files read yet.
    pub fn new() -> ExReader {
        ExReader::default()
    }

    /// Reads a file; `*.exdata` files default to data points.
    pub fn read_file(&mut self, path: &Path) -> Result<(), FormatError> {
        let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
        let data = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("exdata"));
        let name = path.display().to_string();
        self.read_bytes(&name, &bytes, data)
    }

    /// Reads EX text held in memory; `name` is used in error messages.
    /// `datapoints` makes nodes outside any `!#nodeset` directive data points (as
    /// for `.exdata` files).
    pub fn read_bytes(
        &mut self,
        name: &str,
        bytes: &[u8],
        datapoints: bool,
    ) -> Result<(), FormatError> {
        read::Parser::new(name, bytes, &mut self.builder, datapoints).run()
    }

    /// Builds the region from everything read. Call only after every read succeeded.
    pub fn finish(self) -> Result<Region, FormatError> {
        self.builder.build()
    }
}

/// Reads one or more EX files into one region.
pub fn read_files<P: AsRef<Path>>(paths: &[P]) -> Result<Region, FormatError> {
    let mut r = ExReader::new();
    for p in paths {
        r.read_file(p.as_ref())?;
    }
    r.finish()
}

/// Reads one EX file.
pub fn read_file(path: &Path) -> Result<Region, FormatError> {
    read_files(&[path])
}

/// Reads EX text; `name` is used in error messages.
pub fn read_str(name: &str, text: &str) -> Result<Region, FormatError> {
    read_bytes(name, text.as_bytes())
}

/// Reads EX bytes (any bytes: invalid input gives an error, never a panic).
pub fn read_bytes(name: &str, bytes: &[u8]) -> Result<Region, FormatError> {
    let mut r = ExReader::new();
    r.read_bytes(name, bytes, false)?;
    r.finish()
}

/// Reads a mesh as users name it on the command line or in a problem file: one
/// EX file, or a legacy pair written `mesh.exnode,mesh.exelem`. A file without
/// elements is refused (a mesh is expected).
pub fn read_mesh(path: &Path) -> Result<Region, FormatError> {
    let parts = mesh_path_parts(path);
    let region = read_files(&parts)?;
    if region.mesh.element_count() == 0 {
        return Err(FormatError::invalid(
            &path.display().to_string(),
            "the file has no elements",
        ));
    }
    Ok(region)
}

/// The files a mesh path names: `a.exnode,a.exelem` is two files, anything else
/// one (so callers can check each against their outputs).
pub fn mesh_path_parts(path: &Path) -> Vec<std::path::PathBuf> {
    let s = path.to_string_lossy();
    if s.contains(',') {
        s.split(',')
            .map(|q| std::path::PathBuf::from(q.trim()))
            .collect()
    } else {
        vec![path.to_path_buf()]
    }
}

/// Reads a 3-component vector field (e.g. fibre directions) from an EX file
/// written on `mesh` (same node and element identifiers, as `pennate fit fibres`
/// writes it). `name` picks the field; by default the first non-coordinate
/// field with three components.
pub fn read_vector_field_on(
    path: &Path,
    name: Option<&str>,
    mesh: &pennate_mesh::Mesh,
) -> Result<pennate_mesh::Field, FormatError> {
    use pennate_mesh::FieldKind;
    let file = path.display().to_string();
    let region = read_mesh(path)?;
    if region.mesh.node_ids() != mesh.node_ids()
        || region
            .mesh
            .elements()
            .iter()
            .map(|e| e.id)
            .ne(mesh.elements().iter().map(|e| e.id))
    {
        return Err(FormatError::invalid(
            &file,
            "the field is defined on a different mesh (node or element identifiers differ); \
             write it with the same mesh as the problem",
        ));
    }
    let field = match name {
        Some(n) => region
            .field(n)
            .ok_or_else(|| FormatError::invalid(&file, format!("no field `{n}`")))?,
        None => region
            .fields
            .iter()
            .find(|f| f.kind != FieldKind::Coordinate && f.component_count() == 3)
            .ok_or_else(|| {
                FormatError::invalid(
                    &file,
                    "no 3-component fibre field (name it with fibres.field_name)",
                )
            })?,
    };
    if field.component_count() != 3 {
        return Err(FormatError::invalid(
            &file,
            format!(
                "field `{}` has {} components; a fibre vector field needs 3",
                field.name,
                field.component_count()
            ),
        ));
    }
    Ok(field.clone())
}

/// Reads the data points of an EX file (`.exdata` or any file with `!#nodeset
/// datapoints`); an empty set when it has none.
pub fn read_datapoints(path: &Path) -> Result<PointSet, FormatError> {
    Ok(read_file(path)?.datapoints.unwrap_or_default())
}
