//! VTK XML PolyData (`.vtp`) for ParaView: point clouds with point-data arrays
//! (fibre samples: a vector array plus scalars) and polylines (streamlines).
//! ASCII, `Float64` arrays; a free-text comment (frame, units) goes into an XML
//! comment at the top of the file.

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

/// Writes a `.vtp`: a point cloud (one vertex cell per point) when `lines` is
/// empty, otherwise polylines.
pub fn write_vtp(path: &Path, pd: &PolyData) -> Result<()> {
    check(path, pd)?;
    write_atomic(path, |w| render(w, pd)).map_err(|e| FormatError::os(path, e))
}

/// The `.vtp` bytes [`write_vtp`] writes, rendered in memory (for outputs
/// written together with `atomic::write_all_or_none`); `path` names the file in
/// errors.
pub fn vtp_bytes(path: &Path, pd: &PolyData) -> Result<Vec<u8>> {
    check(path, pd)?;
    let mut out = Vec::new();
    render(&mut out, pd).map_err(|e| FormatError::os(path, e))?;
    Ok(out)
}

fn render(w: &mut dyn Write, pd: &PolyData) -> std::io::Result<()> {
    let n = pd.points.len();
    {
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
            let vec = pd
                .point_data
                .iter()
                .find(|a| a.components == 3)
                .map(|a| a.name.clone());
            let sc = pd
                .point_data
                .iter()
                .find(|a| a.components == 1)
                .map(|a| a.name.clone());
            write!(w, "<PointData")?;
            if let Some(v) = vec {
                write!(w, " Vectors=\"{v}\"")?;
            }
            if let Some(s) = sc {
                write!(w, " Scalars=\"{s}\"")?;
            }
            writeln!(w, ">")?;
            for a in &pd.point_data {
                writeln!(
                    w,
                    "<DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">",
                    a.name, a.components
                )?;
                write_numbers(w, a.values.iter().copied())?;
                writeln!(w, "</DataArray>")?;
            }
            writeln!(w, "</PointData>")?;
        }
        writeln!(
            w,
            "<Points>\n<DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">"
        )?;
        write_numbers(w, pd.points.iter().flatten().copied())?;
        writeln!(w, "</DataArray>\n</Points>")?;
        let cells = |w: &mut dyn Write,
                     tag: &str,
                     conn: &mut dyn Iterator<Item = usize>,
                     offs: &mut dyn Iterator<Item = usize>|
         -> std::io::Result<()> {
            writeln!(w, "<{tag}>")?;
            writeln!(
                w,
                "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
            )?;
            for c in conn {
                write!(w, "{c} ")?;
            }
            writeln!(
                w,
                "\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
            )?;
            for o in offs {
                write!(w, "{o} ")?;
            }
            writeln!(w, "\n</DataArray>\n</{tag}>")
        };
        if pd.lines.is_empty() {
            cells(w, "Verts", &mut (0..n), &mut (1..=n))?;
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
            cells(
                w,
                "Lines",
                &mut pd.lines.iter().flatten().copied(),
                &mut offs.into_iter(),
            )?;
        }
        writeln!(w, "</Piece>\n</PolyData>\n</VTKFile>")
    }
}
