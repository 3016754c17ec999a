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
//! data are ignored. Data arrays may be `format="ascii"`, `"binary"` (inline
//! base64) or `"appended"` (an `<AppendedData>` block, `encoding="base64"` or
//! `"raw"`: what ParaView's *Save Data* and VTK's writers produce with the
//! compressor set to none — their default compresses with zlib), with a
//! UInt32 (VTK's default) or UInt64 `header_type`, either `byte_order`, and
//! any integer or float `type`; compressed data (a `compressor` attribute) is
//! refused with the advice to save it uncompressed, and so are polygons of
//! more than three points (ParaView: *Filters › Triangulate*).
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
            "unknown surface format: expected a .stl (ASCII or binary STL) or .vtp (VTK XML PolyData) file",
        )),
    }
}

/// Reads the triangles (of `Polys` and `Strips`) of a VTK XML PolyData file
/// with ASCII, inline binary or appended (base64 or raw) arrays, uncompressed.
pub fn read_vtp_triangles(path: &Path) -> Result<Vec<Triangle>> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::os(path, e))?;
    let (text, raw) = split_raw_appended(&bytes);
    let text = std::str::from_utf8(text).map_err(|e| {
        FormatError::content(
            path,
            None,
            format!("not UTF-8 text before the appended data: {e}"),
        )
    })?;
    let text = match raw {
        // the XML with the raw block cut out, closed again (line numbers kept)
        Some(_) => format!("{text}\n</AppendedData>\n</VTKFile>\n"),
        None => text.to_string(),
    };
    let doc = Document::parse(&text).map_err(|e| {
        FormatError::content(
            path,
            Some(e.pos().row as usize),
            format!("not well-formed XML: {e}"),
        )
    })?;
    let root = doc.root_element();
    let appended = appended_block(path, &doc, raw)?;
    let reader = Reader {
        path,
        doc: &doc,
        little: root.attribute("byte_order") != Some("BigEndian"),
        header_u64: root.attribute("header_type") == Some("UInt64"),
        compressed: root.attribute("compressor").is_some(),
        appended,
    };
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
    /// `byte_order` is `LittleEndian` (the default here as in VTK).
    little: bool,
    /// `header_type="UInt64"` (VTK's default is UInt32).
    header_u64: bool,
    /// The file names a `compressor` (not read).
    compressed: bool,
    /// The appended data after its `_`, base64 text or raw bytes.
    appended: Option<Appended<'a>>,
}

/// The `<AppendedData>` block after its leading `_`.
enum Appended<'a> {
    /// `encoding="base64"`: text, each array a separate base64 run.
    Base64(String),
    /// `encoding="raw"`: the bytes themselves.
    Raw(&'a [u8]),
}

/// A raw `<AppendedData>` block is not XML: the file is split at the `_`
/// that starts it (kept in the text part) and the block runs to the last
/// `</AppendedData>`, as VTK's parser reads it. Other files are all text.
fn split_raw_appended(bytes: &[u8]) -> (&[u8], Option<&[u8]>) {
    let find = |hay: &[u8], needle: &[u8]| hay.windows(needle.len()).position(|w| w == needle);
    let Some(start) = find(bytes, b"<AppendedData") else {
        return (bytes, None);
    };
    let Some(close) = find(&bytes[start..], b">").map(|k| start + k) else {
        return (bytes, None);
    };
    let tag = String::from_utf8_lossy(&bytes[start..close]);
    if !tag.contains("encoding=\"raw\"") {
        return (bytes, None);
    }
    let Some(underscore) = find(&bytes[close..], b"_").map(|k| close + k) else {
        return (bytes, None);
    };
    let end = bytes
        .windows(15)
        .rposition(|w| w == b"</AppendedData>")
        .filter(|&e| e > underscore)
        .unwrap_or(bytes.len());
    (&bytes[..underscore + 1], Some(&bytes[underscore + 1..end]))
}

/// The appended block of `doc` (base64: its text after `_`; raw: the bytes
/// [`split_raw_appended`] cut out).
fn appended_block<'a>(
    path: &Path,
    doc: &Document,
    raw: Option<&'a [u8]>,
) -> Result<Option<Appended<'a>>> {
    if let Some(r) = raw {
        return Ok(Some(Appended::Raw(r)));
    }
    let Some(node) = doc.descendants().find(|n| n.has_tag_name("AppendedData")) else {
        return Ok(None);
    };
    let line = doc.text_pos_at(node.range().start).row as usize;
    // raw data was split off before parsing (`raw` above); what is left
    // must say how it is encoded
    let Some(encoding) = node.attribute("encoding") else {
        return Err(FormatError::content(
            path,
            Some(line),
            "<AppendedData> has no encoding attribute (base64 or raw)",
        ));
    };
    match encoding {
        "base64" => {
            let text = node.text().unwrap_or("");
            let Some(k) = text.find('_') else {
                return Err(FormatError::content(
                    path,
                    Some(line),
                    "<AppendedData>: the data does not start with '_'",
                ));
            };
            let body: String = text[k + 1..].split_ascii_whitespace().collect();
            Ok(Some(Appended::Base64(body)))
        }
        // raw data is cut out before parsing; here it had no '_' to start at
        "raw" => Err(FormatError::content(
            path,
            Some(line),
            "<AppendedData encoding=\"raw\">: the data does not start with '_'",
        )),
        other => Err(FormatError::content(
            path,
            Some(line),
            format!("<AppendedData>: encoding=\"{other}\" is not read (base64 or raw)"),
        )),
    }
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

    /// The values of a data array (`what`: what each must be, for the
    /// error), `expected` of them when given: ASCII text, inline base64 or
    /// appended data.
    fn numbers<T: Number>(
        &self,
        array: Node,
        what: &str,
        expected: Option<usize>,
    ) -> Result<Vec<T>> {
        let values = match array.attribute("format").unwrap_or("ascii") {
            "ascii" => self.ascii(array, what, expected)?,
            format @ ("binary" | "appended") => {
                let bytes = self.binary_bytes(array, format)?;
                self.decode(array, &bytes, what)?
            }
            format => {
                return Err(self.err(
                    array,
                    format!("format=\"{format}\" is not a VTK data array format (ascii, binary or appended)"),
                ));
            }
        };
        match expected {
            Some(n) if values.len() != n => Err(self.err(
                array,
                format!("holds {} values; expected {n}", values.len()),
            )),
            _ => Ok(values),
        }
    }

    fn ascii<T: Number>(&self, array: Node, what: &str, expected: Option<usize>) -> Result<Vec<T>> {
        let text = array.text().unwrap_or("");
        let mut values = Vec::with_capacity(expected.unwrap_or(0).min(1 << 24));
        for (i, word) in text.split_ascii_whitespace().enumerate() {
            let v = word
                .parse()
                .map_err(|_| self.err(array, format!("value {i} ('{word}') is not {what}")))?;
            values.push(v);
        }
        Ok(values)
    }

    /// The bytes of a binary array (without its byte-count header): inline
    /// base64 text, or its run of the appended block at `offset`.
    fn binary_bytes(&self, array: Node, format: &str) -> Result<Vec<u8>> {
        use base64::Engine as _;
        if self.compressed {
            return Err(self.err(
                array,
                "compressed binary data is not read; save the surface uncompressed (ParaView: File › Save Data, Compressor Type None) or as ASCII",
            ));
        }
        let header: usize = if self.header_u64 { 8 } else { 4 };
        let b64 = base64::engine::general_purpose::STANDARD;
        let bad = |m: &str| self.err(array, m);
        // base64 text of a run: its header's characters first, then the
        // whole run, as VTK encodes header and values together
        let from_base64 = |text: &[u8]| -> Result<Vec<u8>> {
            let head_chars = header.div_ceil(3) * 4;
            let head = b64
                .decode(
                    text.get(..head_chars)
                        .ok_or_else(|| bad("base64 data shorter than its header"))?,
                )
                .map_err(|e| bad(&format!("bad base64 data: {e}")))?;
            // the header's characters may decode to fewer bytes than the
            // header (padding): refused, not sliced past the end
            let n = self.byte_count(
                head.get(..header)
                    .ok_or_else(|| bad("base64 data shorter than its header"))?,
            );
            let short = || bad(&format!("base64 data shorter than its byte count {n}"));
            // a byte count near u64::MAX cannot be there: checked, not wrapped
            let chars = n
                .checked_add(header as u64)
                .and_then(|t| t.div_ceil(3).checked_mul(4))
                .and_then(|c| usize::try_from(c).ok())
                .ok_or_else(short)?;
            let run = text.get(..chars).ok_or_else(short)?;
            let mut bytes = b64
                .decode(run)
                .map_err(|e| bad(&format!("bad base64 data: {e}")))?;
            bytes.drain(..header);
            bytes.truncate(n as usize);
            Ok(bytes)
        };
        if format == "binary" {
            let text: String = array
                .text()
                .unwrap_or("")
                .split_ascii_whitespace()
                .collect();
            return from_base64(text.as_bytes());
        }
        let offset: usize = self.count(array, "offset", true)?;
        match &self.appended {
            None => Err(bad(
                "format=\"appended\" but the file has no <AppendedData>",
            )),
            Some(Appended::Base64(text)) => from_base64(
                text.as_bytes()
                    .get(offset..)
                    .ok_or_else(|| bad("offset past the appended data"))?,
            ),
            Some(Appended::Raw(raw)) => {
                let run = raw
                    .get(offset..)
                    .ok_or_else(|| bad("offset past the appended data"))?;
                let head = run
                    .get(..header)
                    .ok_or_else(|| bad("appended data shorter than its header"))?;
                let n = self.byte_count(head);
                run.get(header..)
                    .and_then(|r| r.get(..usize::try_from(n).ok()?))
                    .map(<[u8]>::to_vec)
                    .ok_or_else(|| bad(&format!("appended data shorter than its byte count {n}")))
            }
        }
    }

    /// A UInt32 or UInt64 byte count in the file's byte order.
    fn byte_count(&self, b: &[u8]) -> u64 {
        let mut w = [0u8; 8];
        let k = b.len();
        if self.little {
            w[..k].copy_from_slice(b);
            u64::from_le_bytes(w)
        } else {
            w[8 - k..].copy_from_slice(b);
            u64::from_be_bytes(w)
        }
    }

    /// The values of `bytes` in the array's `type`.
    fn decode<T: Number>(&self, array: Node, bytes: &[u8], what: &str) -> Result<Vec<T>> {
        let ty = array.attribute("type").unwrap_or("");
        let size = match ty {
            "Int8" | "UInt8" => 1,
            "Int16" | "UInt16" => 2,
            "Int32" | "UInt32" | "Float32" => 4,
            "Int64" | "UInt64" | "Float64" => 8,
            _ => return Err(self.err(array, format!("type=\"{ty}\" is not a numeric VTK type"))),
        };
        if !bytes.len().is_multiple_of(size) {
            return Err(self.err(
                array,
                format!("{} bytes are not whole {ty} values", bytes.len()),
            ));
        }
        let little = self.little;
        bytes
            .chunks_exact(size)
            .enumerate()
            .map(|(i, c)| {
                let mut w = [0u8; 8];
                if little {
                    w[..size].copy_from_slice(c);
                } else {
                    for (k, &b) in c.iter().rev().enumerate() {
                        w[k] = b;
                    }
                }
                let v = match ty {
                    "Float32" => f32::from_le_bytes(w[..4].try_into().unwrap()) as f64,
                    "Float64" => f64::from_le_bytes(w),
                    "Int8" => w[0] as i8 as f64,
                    "Int16" => i16::from_le_bytes([w[0], w[1]]) as f64,
                    "Int32" => i32::from_le_bytes(w[..4].try_into().unwrap()) as f64,
                    "Int64" => i64::from_le_bytes(w) as f64,
                    _ => u64::from_le_bytes(w) as f64,
                };
                T::from_f64(v)
                    .ok_or_else(|| self.err(array, format!("value {i} ({v}) is not {what}")))
            })
            .collect()
    }
}

/// A value type read from a data array: parsed from text, or converted from
/// a binary value (`None` when it does not fit: a negative or fractional index).
trait Number: std::str::FromStr {
    fn from_f64(v: f64) -> Option<Self>;
}

impl Number for f64 {
    fn from_f64(v: f64) -> Option<f64> {
        Some(v)
    }
}

impl Number for usize {
    fn from_f64(v: f64) -> Option<usize> {
        (v >= 0.0 && v.fract() == 0.0 && v < 2f64.powi(53)).then_some(v as usize)
    }
}
