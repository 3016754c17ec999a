//! VTK XML PolyData (`.vtp`) for ParaView: point clouds with point-data arrays
//! (fibre samples: a vector array plus scalars) and polylines (streamlines).
//! `Float64` values and `Int64` cells; a free-text comment (frame, units) goes
//! into an XML comment at the top of the file.
//!
//! Three encodings ([`VtpEncoding`]), all read by VTK's `vtkXMLPolyDataReader`
//! (ParaView, 3D Slicer) and by [`crate::vtp_surface`]:
//! - `ascii`: numbers as text in each `<DataArray format="ascii">`
//!   (shortest round-trip decimal, so no value changes);
//! - `base64` (VTK's own writer default, `vtkXMLWriter`'s
//!   `EncodeAppendedData`): every array `format="appended"` with its `offset`
//!   into one `<AppendedData encoding="base64">` block after `_`, each array
//!   there the base64 of a little-endian UInt64 byte count followed by its
//!   little-endian values (count and values encoded as one run, as VTK writes
//!   them); valid XML, about two-thirds of the ASCII size for streamlines;
//! - `raw`: the same with the bytes themselves after `_` (smallest, fastest;
//!   not XML that a plain XML parser accepts, which VTK reads all the same).

use std::io::Write;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::{FormatError, Result};

/// A named point-data array: `values[p * components + c]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointArray {
    /// Array name (ParaView shows it).
    pub name: String,
    /// Components per point (1 scalar, 3 vector).
    pub components: usize,
    /// The values, point by point.
    pub values: Vec<f64>,
}

/// Points plus optional polylines (each a list of point indices).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PolyData {
    /// Point positions, mm.
    pub points: Vec<[f64; 3]>,
    /// Each polyline lists point indices; empty for a point cloud.
    pub lines: Vec<Vec<usize>>,
    /// Point-data arrays, one value set per point.
    pub point_data: Vec<PointArray>,
    /// Written as an XML comment (frame, units).
    pub comment: String,
}

/// How a `.vtp`'s data arrays are stored (the module documentation describes
/// each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VtpEncoding {
    /// Numbers as text (`format="ascii"`).
    #[default]
    Ascii,
    /// Appended binary data, base64-encoded (`encoding="base64"`).
    Base64,
    /// Appended binary data, raw bytes (`encoding="raw"`).
    Raw,
}

fn check(path: &Path, pd: &PolyData) -> Result<()> {
    let n = pd.points.len();
    for a in &pd.point_data {
        if a.components == 0 || a.values.len() != n * a.components {
            return Err(FormatError::content(
                path,
                None,
                format!(
                    "array '{}' has {} values for {n} points of {} components",
                    a.name,
                    a.values.len(),
                    a.components
                ),
            ));
        }
    }
    if let Some(l) = pd.lines.iter().flatten().find(|&&i| i >= n) {
        return Err(FormatError::content(
            path,
            None,
            format!("polyline refers to point {l} of {n}"),
        ));
    }
    Ok(())
}

fn write_numbers(w: &mut dyn Write, v: impl Iterator<Item = f64>) -> std::io::Result<()> {
    let mut k = 0;
    for x in v {
        // NaN cannot be read by VTK's ASCII parser; callers check before.
        write!(w, "{x:e} ")?;
        k += 1;
        if k % 12 == 0 {
            writeln!(w)?;
        }
    }
    writeln!(w)
}

/// Writes a `.vtp` in ASCII: a point cloud (one vertex cell per point) when
/// `lines` is empty, otherwise polylines.
pub fn write_vtp(path: &Path, pd: &PolyData) -> Result<()> {
    write_vtp_encoded(path, pd, VtpEncoding::Ascii)
}

/// Writes a `.vtp` as [`write_vtp`] does, its arrays stored as `encoding`
/// says.
pub fn write_vtp_encoded(path: &Path, pd: &PolyData, encoding: VtpEncoding) -> Result<()> {
    check(path, pd)?;
    write_atomic(path, |w| render(w, pd, encoding)).map_err(|e| FormatError::os(path, e))
}

/// The `.vtp` bytes [`write_vtp`] writes, rendered in memory (for outputs
/// written together with `result_set::write_all_or_none`); `path` names the file in
/// errors.
pub fn vtp_bytes(path: &Path, pd: &PolyData) -> Result<Vec<u8>> {
    check(path, pd)?;
    let mut out = Vec::new();
    render(&mut out, pd, VtpEncoding::Ascii).map_err(|e| FormatError::os(path, e))?;
    Ok(out)
}

/// Where the arrays' values go: inline text, or the appended block.
struct Arrays {
    encoding: VtpEncoding,
    /// The appended block so far (after `_`): base64 text or raw bytes.
    appended: Vec<u8>,
}

impl Arrays {
    /// One `<DataArray>` of `ty` (`Float64` or `Int64`) with `attrs` (name,
    /// components) and `values`, each given as its 8 little-endian bytes
    /// (`bytes`) and as text (`text`, the ASCII form).
    fn array(
        &mut self,
        w: &mut dyn Write,
        head: &str,
        count: usize,
        bytes: &mut dyn Iterator<Item = [u8; 8]>,
        text: &mut dyn FnMut(&mut dyn Write) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        if self.encoding == VtpEncoding::Ascii {
            writeln!(w, "{head} format=\"ascii\">")?;
            return text(w);
        }
        writeln!(
            w,
            "{head} format=\"appended\" offset=\"{}\"/>",
            self.appended.len()
        )?;
        // the UInt64 byte count, then the values: one run (vtkXMLWriter)
        let mut run = Vec::with_capacity(8 + 8 * count);
        run.extend_from_slice(&((8 * count) as u64).to_le_bytes());
        bytes.for_each(|b| run.extend_from_slice(&b));
        match self.encoding {
            VtpEncoding::Raw => self.appended.extend_from_slice(&run),
            _ => {
                use base64::Engine as _;
                let text = base64::engine::general_purpose::STANDARD.encode(&run);
                self.appended.extend_from_slice(text.as_bytes());
            }
        }
        Ok(())
    }

    /// The closing `</DataArray>` of an inline array (none when appended).
    fn close(&self, w: &mut dyn Write) -> std::io::Result<()> {
        if self.encoding == VtpEncoding::Ascii {
            writeln!(w, "</DataArray>")?;
        }
        Ok(())
    }

    /// The `<AppendedData>` element, when there is one.
    fn finish(&self, w: &mut dyn Write) -> std::io::Result<()> {
        let name = match self.encoding {
            VtpEncoding::Ascii => return Ok(()),
            VtpEncoding::Base64 => "base64",
            VtpEncoding::Raw => "raw",
        };
        write!(w, "<AppendedData encoding=\"{name}\">\n_")?;
        w.write_all(&self.appended)?;
        writeln!(w, "\n</AppendedData>")
    }
}

fn render(w: &mut dyn Write, pd: &PolyData, encoding: VtpEncoding) -> std::io::Result<()> {
    let n = pd.points.len();
    let mut arrays = Arrays {
        encoding,
        appended: Vec::new(),
    };
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    if !pd.comment.is_empty() {
        writeln!(w, "<!-- {} -->", pd.comment.replace("--", "- -"))?;
    }
    writeln!(
        w,
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "<PolyData>")?;
    let (nv, nl) = if pd.lines.is_empty() {
        (n, 0)
    } else {
        (0, pd.lines.len())
    };
    writeln!(
        w,
        "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{nv}\" NumberOfLines=\"{nl}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    )?;
    if !pd.point_data.is_empty() {
        point_data(w, pd, &mut arrays)?;
    }
    writeln!(w, "<Points>")?;
    float_array(w, &mut arrays, "Points", 3, pd.points.as_flattened())?;
    writeln!(w, "</Points>")?;
    if pd.lines.is_empty() {
        let conn: Vec<usize> = (0..n).collect();
        let offs: Vec<usize> = (1..=n).collect();
        cells(w, &mut arrays, "Verts", &conn, &offs)?;
    } else {
        let mut acc = 0;
        let offs: Vec<usize> = pd
            .lines
            .iter()
            .map(|l| {
                acc += l.len();
                acc
            })
            .collect();
        let conn: Vec<usize> = pd.lines.iter().flatten().copied().collect();
        cells(w, &mut arrays, "Lines", &conn, &offs)?;
    }
    writeln!(w, "</Piece>\n</PolyData>")?;
    arrays.finish(w)?;
    writeln!(w, "</VTKFile>")
}

/// `<PointData>` with every array, the first vector and scalar named as the
/// active ones.
fn point_data(w: &mut dyn Write, pd: &PolyData, arrays: &mut Arrays) -> std::io::Result<()> {
    let vec = pd.point_data.iter().find(|a| a.components == 3);
    let sc = pd.point_data.iter().find(|a| a.components == 1);
    write!(w, "<PointData")?;
    if let Some(v) = vec {
        write!(w, " Vectors=\"{}\"", v.name)?;
    }
    if let Some(s) = sc {
        write!(w, " Scalars=\"{}\"", s.name)?;
    }
    writeln!(w, ">")?;
    for a in &pd.point_data {
        float_array(w, arrays, &a.name, a.components, &a.values)?;
    }
    writeln!(w, "</PointData>")
}

/// One `Float64` array.
fn float_array(
    w: &mut dyn Write,
    arrays: &mut Arrays,
    name: &str,
    components: usize,
    values: &[f64],
) -> std::io::Result<()> {
    let head =
        format!("<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{components}\"");
    arrays.array(
        w,
        &head,
        values.len(),
        &mut values.iter().map(|x| x.to_le_bytes()),
        &mut |w| write_numbers(w, values.iter().copied()),
    )?;
    arrays.close(w)
}

/// `<Verts>` or `<Lines>`: connectivity and offsets, `Int64`.
fn cells(
    w: &mut dyn Write,
    arrays: &mut Arrays,
    tag: &str,
    conn: &[usize],
    offs: &[usize],
) -> std::io::Result<()> {
    writeln!(w, "<{tag}>")?;
    for (name, values) in [("connectivity", conn), ("offsets", offs)] {
        let head = format!("<DataArray type=\"Int64\" Name=\"{name}\"");
        arrays.array(
            w,
            &head,
            values.len(),
            &mut values.iter().map(|&i| (i as i64).to_le_bytes()),
            &mut |w| {
                for c in values {
                    write!(w, "{c} ")?;
                }
                writeln!(w)
            },
        )?;
        arrays.close(w)?;
    }
    writeln!(w, "</{tag}>")
}
