//! Triangle surfaces as VTK XML PolyData (`.vtp`), the format ParaView, 3D
//! Slicer (model export) and VTK pipelines save a surface in; `pennate dti
//! architecture --aponeurosis-surface` reads an aponeurosis from one (or from
//! STL, [`crate::stl`]; [`read_triangle_surface`] picks by the file's
//! extension).
//!
//! Like STL, the format has no units: pennate reads the coordinates as scanner
//! (world) millimetres, the frame of the other aponeurosis inputs. A
//! triangle's orientation is that of its vertex order.
//!
//! What is read: every `Piece` of `VTKFile type="PolyData"`; its `Points`
//! (`NumberOfComponents="3"`, any numeric type); the triangles of `Polys`
//! (polygons of three points) and of `Strips` (a strip of n points gives the
//! n − 2 triangles `(p_i, p_i+1, p_i+2)`, every second one reversed so that all
//! keep the strip's orientation, as VTK does). `Verts`, `Lines`, point and cell
//! data are ignored. Data arrays must be `format="ascii"` (ParaView: *Save
//! Data*, Data Mode *Ascii*); binary and appended data are refused with that
//! advice, and so are polygons of more than three points (ParaView: *Filters ›
//! Triangulate*).
//!
//! A complete file (one square as two triangles, 10 mm × 10 mm in z = 0):
//!
//! ```xml
//! <?xml version="1.0"?>
//! <VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
//!   <PolyData>
//!     <Piece NumberOfPoints="4" NumberOfVerts="0" NumberOfLines="0"
//!            NumberOfStrips="0" NumberOfPolys="2">
//!       <Points>
//!         <DataArray type="Float64" NumberOfComponents="3" format="ascii">
//!           0 0 0  10 0 0  10 10 0  0 10 0
//!         </DataArray>
//!       </Points>
//!       <Polys>
//!         <DataArray type="Int64" Name="connectivity" format="ascii">0 1 2  0 2 3</DataArray>
//!         <DataArray type="Int64" Name="offsets" format="ascii">3 6</DataArray>
//!       </Polys>
//!     </Piece>
//!   </PolyData>
//! </VTKFile>
//! ```
//!
//! Errors name the file, the line of the element at fault, the element and
//! (for a polygon, strip or point index) its number counted from 0 as VTK
//! counts them; a file without triangles and a coordinate that is not finite
//! are refused. XML itself is parsed by `roxmltree`; the PolyData layer is a
//! few checks and is written here (the VTK readers on crates.io load whole
//! VTK file families without saying where a file is malformed).

use std::path::Path;

use roxmltree::{Document, Node};

use crate::stl::Triangle;
use crate::{FormatError, Result};

/// Reads a triangle surface, STL (`.stl`) or VTK XML PolyData (`.vtp`), by the
/// file's extension (case-insensitive).
pub fn read_triangle_surface(path: &Path) -> Result<Vec<Triangle>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("stl") => crate::stl::read_stl(path),
        Some("vtp") => read_vtp_triangles(path),
        _ => Err(FormatError::content(
            path,
            None,
            "unknown surface format: expected a .stl (ASCII or binary STL) or .vtp (VTK XML PolyData, ASCII) file",
        )),
    }
}

/// Reads the triangles (of `Polys` and `Strips`) of an ASCII VTK XML PolyData
/// file.
pub fn read_vtp_triangles(path: &Path) -> Result<Vec<Triangle>> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::os(path, e))?;
    let doc = Document::parse(&text).map_err(|e| {
        FormatError::content(
            path,
            Some(e.pos().row as usize),
            format!("not well-formed XML: {e}"),
        )
    })?;
    let reader = Reader { path, doc: &doc };
    let root = doc.root_element();
    if root.tag_name().name() != "VTKFile" || root.attribute("type") != Some("PolyData") {
        return Err(reader.err(
            root,
            "not a VTK PolyData file: expected <VTKFile type=\"PolyData\">",
        ));
    }
    let Some(poly) = child(root, "PolyData") else {
        return Err(reader.err(root, "<VTKFile> has no <PolyData> element"));
    };
    let mut triangles = Vec::new();
    for piece in poly.children().filter(|n| n.has_tag_name("Piece")) {
        reader.piece(piece, &mut triangles)?;
    }
    if triangles.is_empty() {
        return Err(FormatError::content(
            path,
            None,
            "the file holds no triangle (no <Polys> or <Strips> cells in any <Piece>); an aponeurosis surface needs at least one",
        ));
    }
    Ok(triangles)
}

/// The first child element named `name`.
fn child<'a, 'i>(node: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|n| n.has_tag_name(name))
}

struct Reader<'a, 'i> {
    path: &'a Path,
    doc: &'a Document<'i>,
}

impl Reader<'_, '_> {
    /// An error at the line where `node` begins, naming the element.
    fn err(&self, node: Node, message: impl AsRef<str>) -> FormatError {
        let line = self.doc.text_pos_at(node.range().start).row as usize;
        FormatError::content(
            self.path,
            Some(line),
            format!("<{}>: {}", node.tag_name().name(), message.as_ref()),
        )
    }

    /// A whole-number attribute of `node`; absent counts as 0 for the cell
    /// counts VTK writes only when non-zero.
    fn count(&self, node: Node, name: &str, required: bool) -> Result<usize> {
        match node.attribute(name) {
            None if !required => Ok(0),
            None => Err(self.err(node, format!("has no {name} attribute"))),
            Some(v) => v.trim().parse().map_err(|_| {
                self.err(
                    node,
                    format!("{name}=\"{v}\" is not a whole number of at least 0"),
                )
            }),
        }
    }

    fn piece(&self, piece: Node, out: &mut Vec<Triangle>) -> Result<()> {
        let n_points = self.count(piece, "NumberOfPoints", true)?;
        let points = self.points(piece, n_points)?;
        for (section, cells) in [("Polys", "NumberOfPolys"), ("Strips", "NumberOfStrips")] {
            let n_cells = self.count(piece, cells, false)?;
            let Some(node) = child(piece, section) else {
                if n_cells > 0 {
                    return Err(self.err(
                        piece,
                        format!("{cells}=\"{n_cells}\" but the piece has no <{section}>"),
                    ));
                }
                continue;
            };
            let (connectivity, offsets) = self.cells(node, n_cells, points.len())?;
            let mut start = 0;
            for (c, &end) in offsets.iter().enumerate() {
                let ids = &connectivity[start..end];
                start = end;
                if section == "Polys" {
                    if ids.len() != 3 {
                        return Err(self.err(
                            node,
                            format!(
                                "polygon {c} has {} points; only triangles are read: triangulate the surface first (ParaView: Filters › Triangulate)",
                                ids.len()
                            ),
                        ));
                    }
                    out.push([points[ids[0]], points[ids[1]], points[ids[2]]]);
                } else {
                    if ids.len() < 3 {
                        return Err(self.err(
                            node,
                            format!(
                                "strip {c} has {} points; a strip needs at least 3",
                                ids.len()
                            ),
                        ));
                    }
                    for i in 0..ids.len() - 2 {
                        let (a, b) = if i % 2 == 0 { (i, i + 1) } else { (i + 1, i) };
                        out.push([points[ids[a]], points[ids[b]], points[ids[i + 2]]]);
                    }
                }
            }
        }
        Ok(())
    }

    /// The piece's point coordinates.
    fn points(&self, piece: Node, n_points: usize) -> Result<Vec<[f64; 3]>> {
        let Some(points) = child(piece, "Points") else {
            return Err(self.err(piece, "has no <Points>"));
        };
        let Some(array) = child(points, "DataArray") else {
            return Err(self.err(points, "has no <DataArray>"));
        };
        if let Some(c) = array.attribute("NumberOfComponents")
            && c.trim() != "3"
        {
            return Err(self.err(
                array,
                format!("point coordinates have NumberOfComponents=\"{c}\"; expected 3"),
            ));
        }
        let values: Vec<f64> = self.numbers(array, "a number", Some(n_points.saturating_mul(3)))?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(self.err(
                array,
                format!("point {} has a coordinate that is not finite", i / 3),
            ));
        }
        Ok(values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
    }

    /// `connectivity` and `offsets` of a cell section, checked: `n_cells`
    /// offsets, increasing, the last one the connectivity's length, every
    /// index a point of the piece.
    fn cells(
        &self,
        node: Node,
        n_cells: usize,
        n_points: usize,
    ) -> Result<(Vec<usize>, Vec<usize>)> {
        let array = |name: &str| {
            node.children()
                .find(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some(name))
                .ok_or_else(|| self.err(node, format!("has no <DataArray Name=\"{name}\">")))
        };
        let (conn_node, off_node) = (array("connectivity")?, array("offsets")?);
        let connectivity: Vec<usize> =
            self.numbers(conn_node, "a point index (whole, ≥ 0)", None)?;
        let offsets: Vec<usize> =
            self.numbers(off_node, "an offset (whole, ≥ 0)", Some(n_cells))?;
        let mut previous = 0;
        for (c, &o) in offsets.iter().enumerate() {
            if o < previous || o > connectivity.len() {
                return Err(self.err(
                    off_node,
                    format!(
                        "offset of cell {c} is {o}: offsets must increase and end at the connectivity's length ({})",
                        connectivity.len()
                    ),
                ));
            }
            previous = o;
        }
        if previous != connectivity.len() {
            return Err(self.err(
                off_node,
                format!(
                    "the last offset is {previous} but the connectivity holds {} indices",
                    connectivity.len()
                ),
            ));
        }
        if let Some(i) = connectivity.iter().position(|&p| p >= n_points) {
            return Err(self.err(
                conn_node,
                format!(
                    "index {i} refers to point {} of a piece of {n_points} points",
                    connectivity[i]
                ),
            ));
        }
        Ok((connectivity, offsets))
    }

    /// The whitespace-separated values of an ASCII data array (`what`: what
    /// each must be, for the error), `expected` of them when given.
    fn numbers<T: std::str::FromStr>(
        &self,
        array: Node,
        what: &str,
        expected: Option<usize>,
    ) -> Result<Vec<T>> {
        let format = array.attribute("format").unwrap_or("ascii");
        if format != "ascii" {
            return Err(self.err(
                array,
                format!(
                    "format=\"{format}\": only ASCII data arrays are read; save the surface with Data Mode Ascii (ParaView: File › Save Data)"
                ),
            ));
        }
        let text = array.text().unwrap_or("");
        let mut values = Vec::with_capacity(expected.unwrap_or(0).min(1 << 24));
        for (i, word) in text.split_ascii_whitespace().enumerate() {
            let v = word
                .parse()
                .map_err(|_| self.err(array, format!("value {i} ('{word}') is not {what}")))?;
            values.push(v);
        }
        match expected {
            Some(n) if values.len() != n => Err(self.err(
                array,
                format!("holds {} values; expected {n}", values.len()),
            )),
            _ => Ok(values),
        }
    }
}
