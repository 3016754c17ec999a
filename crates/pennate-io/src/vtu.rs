//! ParaView output: VTK XML UnstructuredGrid (`.vtu`) files.
//!
//! * [`write_mesh_vtu`]: every element of a region sampled on a sub-grid of
//!   `resolution` cells per ξ direction and written as hexahedra (quads, lines in
//!   2-D, 1-D), so Hermite and quadratic/cubic Lagrange geometry shows curved;
//!   elements whose geometry is linear in every direction are written exactly, one
//!   `VTK_HEXAHEDRON` each. Point data: every field of the region evaluated at the
//!   sample points (NaN where a field is undefined on an element; 3-component
//!   fields are vectors). Cell data: `element_id` and one 0/1 array per element
//!   group, `group:NAME`.
//! * [`write_points_vtu`]: a point set as `VTK_VERTEX` cells with its fields as
//!   point data.
//!
//! Encoding: inline `format="binary"` (base64 of a UInt64 byte count followed by
//! little-endian data, uncompressed), read by ParaView/VTK and by meshio. Sample
//! points are not shared between elements, so fields discontinuous across element
//! boundaries show as they are (ParaView's *Clean to Grid* merges them if wanted).
//! Lengths are in the units of the coordinates (mm in pennate).

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine as _;
use pennate_mesh::{Field, PointSet, Region};
use rayon::prelude::*;

use crate::atomic::write_atomic;
use crate::format_error::FormatError;

type Result<T> = std::result::Result<T, FormatError>;

/// VTK cell types used here.
pub const VTK_VERTEX: u8 = 1;
/// VTK line cell.
pub const VTK_LINE: u8 = 3;
/// VTK quadrilateral cell.
pub const VTK_QUAD: u8 = 9;
/// VTK hexahedron cell.
pub const VTK_HEXAHEDRON: u8 = 12;

/// How elements are sampled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VtuOptions {
    /// Sub-cells per ξ direction for elements whose geometry is not linear (≥ 1).
    pub resolution: usize,
}

impl Default for VtuOptions {
    fn default() -> Self {
        VtuOptions { resolution: 4 }
    }
}

/// Sizes of a written grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VtuSummary {
    /// Points written.
    pub points: usize,
    /// Cells written.
    pub cells: usize,
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn b64_block(bytes: &[u8]) -> String {
    let mut buf = Vec::with_capacity(8 + bytes.len());
    buf.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    buf.extend_from_slice(bytes);
    base64::engine::general_purpose::STANDARD.encode(buf)
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn i64_bytes(v: &[i64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn data_array(out: &mut String, ty: &str, name: Option<&str>, components: usize, bytes: &[u8]) {
    let _ = write!(out, "        <DataArray type=\"{ty}\"");
    if let Some(n) = name {
        let _ = write!(out, " Name=\"{}\"", xml_escape(n));
    }
    if components != 1 {
        let _ = write!(out, " NumberOfComponents=\"{components}\"");
    }
    let _ = writeln!(
        out,
        " format=\"binary\">\n          {}\n        </DataArray>",
        b64_block(bytes)
    );
}

/// Everything needed to write one unstructured grid.
struct Grid {
    points: Vec<f64>,
    connectivity: Vec<i64>,
    offsets: Vec<i64>,
    types: Vec<u8>,
    point_data: Vec<(String, usize, Vec<f64>)>,
    point_ids: Option<Vec<i64>>,
    cell_data_i64: Vec<(String, Vec<i64>)>,
    cell_data_u8: Vec<(String, Vec<u8>)>,
    /// The time (s) of a state of a series, written as the `TimeValue`
    /// field data ParaView reads.
    time: Option<f64>,
}

impl Grid {
    fn xml(&self) -> String {
        let np = self.points.len() / 3;
        let nc = self.types.len();
        let mut out = String::new();
        out.push_str("<?xml version=\"1.0\"?>\n");
        out.push_str(
            "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
        );
        out.push_str("  <UnstructuredGrid>\n");
        if let Some(t) = self.time {
            // ASCII, so the time is readable in the file as well
            let _ = writeln!(
                out,
                "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{t}</DataArray>\n    </FieldData>"
            );
        }
        let _ = writeln!(
            out,
            "    <Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nc}\">"
        );
        out.push_str("      <PointData>\n");
        for (name, nc, v) in &self.point_data {
            data_array(&mut out, "Float64", Some(name), *nc, &f64_bytes(v));
        }
        if let Some(ids) = &self.point_ids {
            data_array(&mut out, "Int64", Some("id"), 1, &i64_bytes(ids));
        }
        out.push_str("      </PointData>\n      <CellData>\n");
        for (name, v) in &self.cell_data_i64 {
            data_array(&mut out, "Int64", Some(name), 1, &i64_bytes(v));
        }
        for (name, v) in &self.cell_data_u8 {
            data_array(&mut out, "UInt8", Some(name), 1, v);
        }
        out.push_str("      </CellData>\n      <Points>\n");
        data_array(&mut out, "Float64", None, 3, &f64_bytes(&self.points));
        out.push_str("      </Points>\n      <Cells>\n");
        data_array(
            &mut out,
            "Int64",
            Some("connectivity"),
            1,
            &i64_bytes(&self.connectivity),
        );
        data_array(
            &mut out,
            "Int64",
            Some("offsets"),
            1,
            &i64_bytes(&self.offsets),
        );
        data_array(&mut out, "UInt8", Some("types"), 1, &self.types);
        out.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
        out
    }
}

/// Corner offsets of a VTK hexahedron / quad / line in (i, j, k) steps.
fn cell_corners(dim: usize) -> (&'static [[usize; 3]], u8) {
    const HEX: [[usize; 3]; 8] = [
        [0, 0, 0],
        [1, 0, 0],
        [1, 1, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1, 0, 1],
        [1, 1, 1],
        [0, 1, 1],
    ];
    const QUAD: [[usize; 3]; 4] = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]];
    const LINE: [[usize; 3]; 2] = [[0, 0, 0], [1, 0, 0]];
    match dim {
        3 => (&HEX, VTK_HEXAHEDRON),
        2 => (&QUAD, VTK_QUAD),
        _ => (&LINE, VTK_LINE),
    }
}

/// One element's grid points (x, y, z each) and field values (per field,
/// point-major), `n` sub-cells per direction (1 for a linear element).
struct ElementBlock {
    n: usize,
    points: Vec<f64>,
    data: Vec<Vec<f64>>,
}

/// Evaluates the geometry and every field of `region` on element `e`'s grid.
fn element_block(
    region: &Region,
    geometry: &Field,
    e: usize,
    resolution: usize,
    file: &str,
) -> Result<ElementBlock> {
    let mesh = &region.mesh;
    let dim = mesh.dimension();
    let Some(def) = geometry.element_def(e) else {
        return Err(FormatError::invalid(
            file,
            format!(
                "element {} has no `{}` field, so it cannot be placed in the grid",
                mesh.element(e).id,
                geometry.name
            ),
        ));
    };
    let linear = def
        .templates
        .iter()
        .all(|t| t.basis.degrees().iter().all(|&d| d <= 1));
    let n = if linear { 1 } else { resolution };
    let np = [
        n + 1,
        if dim > 1 { n + 1 } else { 1 },
        if dim > 2 { n + 1 } else { 1 },
    ];
    let mut points = Vec::with_capacity(3 * np[0] * np[1] * np[2]);
    let mut data: Vec<Vec<f64>> = vec![Vec::new(); region.fields.len()];
    for k in 0..np[2] {
        for j in 0..np[1] {
            for i in 0..np[0] {
                let xi = [
                    i as f64 / n as f64,
                    j as f64 / n as f64,
                    k as f64 / n as f64,
                ];
                let x = geometry.evaluate(e, &xi[..dim], 0).expect("defined").value;
                for c in 0..3 {
                    let v = x.get(c).copied().unwrap_or(0.0);
                    if !v.is_finite() {
                        return Err(FormatError::invalid(
                            file,
                            format!(
                                "element {} evaluates to a non-finite position at ξ {:?}",
                                mesh.element(e).id,
                                &xi[..dim]
                            ),
                        ));
                    }
                    points.push(v);
                }
                for (f, d) in region.fields.iter().zip(data.iter_mut()) {
                    match f.evaluate(e, &xi[..dim], 0) {
                        Some(ev) => d.extend_from_slice(&ev.value),
                        None => d.extend(std::iter::repeat_n(f64::NAN, f.component_count())),
                    }
                }
            }
        }
    }
    Ok(ElementBlock { n, points, data })
}

fn mesh_grid(region: &Region, options: &VtuOptions, file: &str) -> Result<Grid> {
    let geometry = region.coordinates().ok_or_else(|| {
        FormatError::invalid(file, "the region has no coordinate field to place the grid")
    })?;
    if options.resolution == 0 {
        return Err(FormatError::invalid(
            file,
            "VTU resolution must be at least 1",
        ));
    }
    let mesh = &region.mesh;
    let dim = mesh.dimension();
    let (corners, cell_type) = cell_corners(dim);
    let mut g = Grid {
        points: Vec::new(),
        connectivity: Vec::new(),
        offsets: Vec::new(),
        types: Vec::new(),
        point_data: region
            .fields
            .iter()
            .map(|f| (f.name.clone(), f.component_count(), Vec::new()))
            .collect(),
        point_ids: None,
        cell_data_i64: vec![("element_id".into(), Vec::new())],
        cell_data_u8: Vec::new(),
        time: None,
    };
    let element_groups: Vec<_> = mesh
        .groups
        .iter()
        .filter(|gr| !gr.elements.is_empty())
        .collect();
    let mut member = vec![vec![0u8; mesh.element_count()]; element_groups.len()];
    for (k, gr) in element_groups.iter().enumerate() {
        for &e in &gr.elements {
            if let Some(m) = member[k].get_mut(e) {
                *m = 1;
            }
        }
    }
    let mut group_cells: Vec<Vec<u8>> = vec![Vec::new(); element_groups.len()];
    // The points and field values of every element, evaluated in parallel
    // (the evaluation is most of the cost: 12 fields at (n+1)³ points per
    // element); written in element order, so the file is the same as serial.
    let blocks: Vec<Result<ElementBlock>> = (0..mesh.element_count())
        .into_par_iter()
        .map(|e| element_block(region, geometry, e, options.resolution, file))
        .collect();
    for (e, block) in blocks.into_iter().enumerate() {
        let ElementBlock { n, points, data } = block?;
        let np = [
            n + 1,
            if dim > 1 { n + 1 } else { 1 },
            if dim > 2 { n + 1 } else { 1 },
        ];
        let base = (g.points.len() / 3) as i64;
        g.points.extend_from_slice(&points);
        for ((_, _, all), d) in g.point_data.iter_mut().zip(data) {
            all.extend_from_slice(&d);
        }
        let nc = [n, if dim > 1 { n } else { 1 }, if dim > 2 { n } else { 1 }];
        for k in 0..nc[2] {
            for j in 0..nc[1] {
                for i in 0..nc[0] {
                    for c in corners {
                        let (a, b, d) = (i + c[0], j + c[1], k + c[2]);
                        g.connectivity
                            .push(base + (a + np[0] * (b + np[1] * d)) as i64);
                    }
                    g.offsets.push(g.connectivity.len() as i64);
                    g.types.push(cell_type);
                    g.cell_data_i64[0].1.push(mesh.element(e).id as i64);
                    for (k2, cells) in group_cells.iter_mut().enumerate() {
                        cells.push(member[k2][e]);
                    }
                }
            }
        }
    }
    for (gr, cells) in element_groups.iter().zip(group_cells) {
        g.cell_data_u8.push((format!("group:{}", gr.name), cells));
    }
    Ok(g)
}

/// The VTU text of a region and its sizes.
pub fn mesh_vtu_string(region: &Region, options: &VtuOptions) -> Result<(String, VtuSummary)> {
    mesh_vtu_named(region, options, "<output>")
}

/// [`mesh_vtu_string`] with `file` named in errors.
pub(crate) fn mesh_vtu_named(
    region: &Region,
    options: &VtuOptions,
    file: &str,
) -> Result<(String, VtuSummary)> {
    let g = mesh_grid(region, options, file)?;
    let s = VtuSummary {
        points: g.points.len() / 3,
        cells: g.types.len(),
    };
    Ok((g.xml(), s))
}

/// Writes a region as a VTU file (atomically).
pub fn write_mesh_vtu(path: &Path, region: &Region, options: &VtuOptions) -> Result<VtuSummary> {
    write_vtu(path, region, options, None)
}

/// Writes a region as a VTU file holding the state at `time` (s), as the
/// `TimeValue` field data ParaView shows for a file of a series (atomically).
pub fn write_mesh_vtu_at_time(
    path: &Path,
    region: &Region,
    options: &VtuOptions,
    time: f64,
) -> Result<VtuSummary> {
    write_vtu(path, region, options, Some(time))
}

fn write_vtu(
    path: &Path,
    region: &Region,
    options: &VtuOptions,
    time: Option<f64>,
) -> Result<VtuSummary> {
    let file = path.display().to_string();
    let mut g = mesh_grid(region, options, &file)?;
    g.time = time;
    let s = VtuSummary {
        points: g.points.len() / 3,
        cells: g.types.len(),
    };
    let text = g.xml();
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))?;
    Ok(s)
}

fn points_grid(points: &PointSet, file: &str) -> Result<Grid> {
    let xyz = points
        .coordinates()
        .ok_or_else(|| FormatError::invalid(file, "the point set has no `coordinates` field"))?;
    let n = points.len();
    let mut g = Grid {
        points: Vec::with_capacity(3 * n),
        connectivity: (0..n as i64).collect(),
        offsets: (1..=n as i64).collect(),
        types: vec![VTK_VERTEX; n],
        point_data: Vec::new(),
        point_ids: Some(points.ids.iter().map(|&i| i as i64).collect()),
        cell_data_i64: Vec::new(),
        cell_data_u8: Vec::new(),
        time: None,
    };
    for (i, p) in xyz.iter().enumerate() {
        if p.iter().any(|v| !v.is_finite()) {
            return Err(FormatError::invalid(
                file,
                format!("point {} has a non-finite coordinate", points.ids[i]),
            ));
        }
        g.points.extend_from_slice(p);
    }
    for f in &points.fields {
        if f.name == "coordinates" {
            continue;
        }
        if f.values.len() != n * f.component_count() {
            return Err(FormatError::invalid(
                file,
                format!(
                    "point field `{}` has {} values for {n} points",
                    f.name,
                    f.values.len()
                ),
            ));
        }
        g.point_data
            .push((f.name.clone(), f.component_count(), f.values.clone()));
    }
    Ok(g)
}

/// The VTU text of a point cloud (one `VTK_VERTEX` cell per point).
pub fn points_vtu_string(points: &PointSet) -> Result<String> {
    Ok(points_grid(points, "<output>")?.xml())
}

/// Writes a point cloud as a VTU file (atomically).
pub fn write_points_vtu(path: &Path, points: &PointSet) -> Result<VtuSummary> {
    let file = path.display().to_string();
    let g = points_grid(points, &file)?;
    let s = VtuSummary {
        points: g.points.len() / 3,
        cells: g.types.len(),
    };
    let text = g.xml();
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))?;
    Ok(s)
}
