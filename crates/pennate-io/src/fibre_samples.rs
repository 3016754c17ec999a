//! Fibre samples: the hand-over from the DTI stage to the mesh stage (`pennate
//! dti fibres` writes them, `pennate fit fibres` reads them), as a CSV table, as
//! EX data points (CMGUI/Zinc) and as VTK PolyData (ParaView).
//!
//! **CSV** (what a user opens): `#` comment lines (the frame and filters used),
//! a header, one sample per row, numbers as C's `%.9g` ([`crate::g9`]).
//!
//! | column | meaning | unit | |
//! |---|---|---|---|
//! | `x,y,z` | sample position (voxel centre), world frame | mm | required |
//! | `vx,vy,vz` | fibre direction, world frame | unit vector (any non-zero length is read) | required |
//! | `fa` | fractional anisotropy of the voxel | — | optional |
//! | `md` | mean diffusivity of the voxel | mm²/s | optional |
//! | `weight` | weight of the sample in a fit | ≥ 0 | optional |
//!
//! The reader takes the columns in any order (names are case-insensitive);
//! blank lines are skipped. For example:
//!
//! ```text
//! # world frame: scanner mm of the image affine (…); units mm, md mm^2/s; filters: fitted, none, FA > 0.3; average none; orientation as fitted
//! x,y,z,vx,vy,vz,fa,md
//! 20,25.1705437,12.3204947,0.425655293,0.315634339,0.848052201,0.428499818,0.000856682076
//! ```
//!
//! **EX data points** (`.exdata`): a `coordinates` field (mm), a 3-component
//! `fibre` field and 1-component `fa`, `md`, `weight` fields where present.
//! **VTP**: the positions with point arrays `fibre`, `fa`, `md`, `weight`.
//!
//! ```
//! use pennate_io::fibre_samples::{FibreSampleSet, parse_fibre_csv};
//! let set = parse_fibre_csv("s.csv", "# world frame\nx,y,z,vx,vy,vz,fa\n1,2,3,0,0,1,0.5\n").unwrap();
//! assert_eq!(set.points, vec![[1.0, 2.0, 3.0]]);
//! assert_eq!(set.directions, vec![[0.0, 0.0, 1.0]]);
//! assert_eq!(set.fa.as_deref(), Some(&[0.5][..]));
//! assert_eq!(set.comments, vec!["world frame".to_string()]);
//! let e = parse_fibre_csv("s.csv", "x,y,z,vx,vy,vz\n1,2,3,0,0,0\n").unwrap_err();
//! assert_eq!(e.to_string(), "s.csv:2: the direction (vx, vy, vz) is zero; remove the row");
//! ```

use std::path::Path;

use crate::atomic::write_atomic;
use crate::exdata::{DataPoints, PointField, write_datapoints};
use crate::g9::push_g9;
use crate::points::{extension, is_ex};
use crate::vtk_poly::{PointArray, PolyData, write_vtp};
use crate::{FormatError, Result};

/// Fibre samples with their optional per-sample columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FibreSampleSet {
    /// Positions, world frame, mm.
    pub points: Vec<[f64; 3]>,
    /// Directions, world frame (unit when written by pennate; any non-zero
    /// length when read).
    pub directions: Vec<[f64; 3]>,
    /// Fractional anisotropy per sample.
    pub fa: Option<Vec<f64>>,
    /// Mean diffusivity per sample, mm²/s.
    pub md: Option<Vec<f64>>,
    /// Weight per sample (≥ 0).
    pub weight: Option<Vec<f64>>,
    /// `#` comment lines of a CSV file (without the `#`): the frame note.
    pub comments: Vec<String>,
}

impl FibreSampleSet {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// `true` without samples.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The optional scalar columns present, in file order.
    fn scalars(&self) -> Vec<(&'static str, &[f64])> {
        [("fa", &self.fa), ("md", &self.md), ("weight", &self.weight)]
            .into_iter()
            .filter_map(|(n, v)| v.as_deref().map(|v| (n, v)))
            .collect()
    }
}

/// Writes the CSV table: the comment lines, the header, one row per sample.
pub fn write_fibre_csv(path: &Path, set: &FibreSampleSet) -> Result<()> {
    let scalars = set.scalars();
    write_atomic(path, |w| {
        for c in &set.comments {
            writeln!(w, "# {c}")?;
        }
        let mut header = String::from("x,y,z,vx,vy,vz");
        for (name, _) in &scalars {
            header += ",";
            header += name;
        }
        writeln!(w, "{header}")?;
        let mut b = Vec::new();
        for p in 0..set.len() {
            b.clear();
            let extra = scalars.iter().map(|(_, v)| &v[p]);
            let row = set.points[p].iter().chain(&set.directions[p]).chain(extra);
            for (c, x) in row.enumerate() {
                if c > 0 {
                    b.push(b',');
                }
                push_g9(&mut b, *x);
            }
            b.push(b'\n');
            w.write_all(&b)?;
        }
        Ok(())
    })
    .map_err(|e| FormatError::io(path, e))
}

/// Writes the samples as EX data points with `comment` as the file's comment.
pub fn write_fibre_exdata(path: &Path, set: &FibreSampleSet, comment: &str) -> Result<()> {
    let mut fields = vec![PointField {
        name: "fibre".into(),
        components: 3,
        values: set.directions.iter().flatten().copied().collect(),
    }];
    for (name, v) in set.scalars() {
        fields.push(PointField {
            name: name.into(),
            components: 1,
            values: v.to_vec(),
        });
    }
    let points = DataPoints {
        region: "/".into(),
        coordinates: set.points.clone(),
        fields,
        comments: vec![comment.to_string()],
    };
    write_datapoints(path, &points)
}

/// Writes the samples as a VTK PolyData point cloud with `comment` at the top.
pub fn write_fibre_vtp(path: &Path, set: &FibreSampleSet, comment: &str) -> Result<()> {
    let mut point_data = vec![PointArray {
        name: "fibre".into(),
        components: 3,
        values: set.directions.iter().flatten().copied().collect(),
    }];
    for (name, v) in set.scalars() {
        point_data.push(PointArray {
            name: name.into(),
            components: 1,
            values: v.to_vec(),
        });
    }
    let pd = PolyData {
        points: set.points.clone(),
        lines: Vec::new(),
        point_data,
        comment: comment.to_string(),
    };
    write_vtp(path, &pd)
}

/// Reads fibre samples from a CSV table or EX data points (by extension).
pub fn read_fibre_samples(path: &Path) -> Result<FibreSampleSet> {
    let name = path.display().to_string();
    if extension(path) == "csv" {
        let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
        return parse_fibre_csv(&name, &text);
    }
    if !is_ex(path) {
        return Err(FormatError::invalid(
            &name,
            "unknown sample file type (use .csv with `x,y,z,vx,vy,vz[,fa,md]`, or EX data \
             points .exdata with a `fibre` field)",
        ));
    }
    read_fibre_exdata(path)
}

/// Column positions of a fibre CSV header.
struct Columns {
    names: Vec<String>,
    /// x, y, z, vx, vy, vz.
    required: [usize; 6],
    fa: Option<usize>,
    md: Option<usize>,
    weight: Option<usize>,
}

const REQUIRED: [&str; 6] = ["x", "y", "z", "vx", "vy", "vz"];

fn parse_header(name: &str, line: usize, row: &str, cells: &[&str]) -> Result<Columns> {
    let names: Vec<String> = cells.iter().map(|c| c.to_ascii_lowercase()).collect();
    let find = |n: &str| names.iter().position(|c| c == n);
    let mut required = [0; 6];
    for (k, n) in REQUIRED.iter().enumerate() {
        required[k] = find(n).ok_or_else(|| {
            let hint = if cells.iter().all(|c| c.parse::<f64>().is_ok()) {
                " (the first line after the # comments must be the header)"
            } else {
                ""
            };
            FormatError::syntax(
                name,
                line,
                format!(
                    "the header `{row}` has no column `{n}`; fibre samples need the header \
                     `x,y,z,vx,vy,vz` (optionally `,fa,md`){hint}"
                ),
            )
        })?;
    }
    Ok(Columns {
        required,
        fa: find("fa"),
        md: find("md"),
        weight: find("weight"),
        names,
    })
}

/// The numbers of one data row, each finite.
fn parse_row(name: &str, line: usize, cells: &[&str], cols: &Columns) -> Result<Vec<f64>> {
    if cells.len() != cols.names.len() {
        return Err(FormatError::syntax(
            name,
            line,
            format!(
                "{} columns, expected {} ({})",
                cells.len(),
                cols.names.len(),
                cols.names.join(",")
            ),
        ));
    }
    let mut v = Vec::with_capacity(cells.len());
    for (k, cell) in cells.iter().enumerate() {
        let col = &cols.names[k];
        v.push(crate::csv_points::finite_cell(
            name,
            line,
            k + 1,
            col,
            cell,
            "; remove or repair the row",
        )?);
    }
    Ok(v)
}

/// Adds one parsed row to `set`.
fn push_sample(
    name: &str,
    line: usize,
    v: &[f64],
    cols: &Columns,
    set: &mut FibreSampleSet,
) -> Result<()> {
    let r = cols.required;
    let d = [v[r[3]], v[r[4]], v[r[5]]];
    if d.iter().all(|c| *c == 0.0) {
        return Err(FormatError::syntax(
            name,
            line,
            "the direction (vx, vy, vz) is zero; remove the row",
        ));
    }
    if let Some(c) = cols.weight
        && v[c] < 0.0
    {
        return Err(FormatError::syntax(
            name,
            line,
            format!("weight {} is negative; weights must be ≥ 0", v[c]),
        ));
    }
    set.points.push([v[r[0]], v[r[1]], v[r[2]]]);
    set.directions.push(d);
    for (col, out) in [
        (cols.fa, &mut set.fa),
        (cols.md, &mut set.md),
        (cols.weight, &mut set.weight),
    ] {
        if let (Some(c), Some(o)) = (col, out.as_mut()) {
            o.push(v[c]);
        }
    }
    Ok(())
}

/// Parses a fibre-sample CSV table; `name` (the file) is used in messages,
/// which give the line (`s.csv:4: …`).
pub fn parse_fibre_csv(name: &str, text: &str) -> Result<FibreSampleSet> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut set = FibreSampleSet::default();
    let mut cols: Option<Columns> = None;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let row = raw.trim();
        if row.is_empty() {
            continue;
        }
        if let Some(c) = row.strip_prefix('#') {
            set.comments.push(c.trim().to_string());
            continue;
        }
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        match &cols {
            None => {
                let c = parse_header(name, line, row, &cells)?;
                set.fa = c.fa.map(|_| Vec::new());
                set.md = c.md.map(|_| Vec::new());
                set.weight = c.weight.map(|_| Vec::new());
                cols = Some(c);
            }
            Some(c) => {
                let v = parse_row(name, line, &cells, c)?;
                push_sample(name, line, &v, c, &mut set)?;
            }
        }
    }
    if cols.is_none() {
        return Err(FormatError::invalid(
            name,
            "empty file: expected the header `x,y,z,vx,vy,vz[,fa,md]` and one sample per line",
        ));
    }
    if set.is_empty() {
        return Err(FormatError::invalid(
            name,
            "the file has a header but no samples",
        ));
    }
    Ok(set)
}

/// Fibre samples from EX data points: `coordinates`, a 3-component `fibre`
/// field, optional 1-component `fa`, `md`, `weight`.
fn read_fibre_exdata(path: &Path) -> Result<FibreSampleSet> {
    let name = path.display().to_string();
    let set = crate::ex::read_datapoints(path)?;
    if set.is_empty() {
        return Err(FormatError::invalid(
            &name,
            "the file has no data points (`!#nodeset datapoints`)",
        ));
    }
    let xyz = set.coordinates().ok_or_else(|| {
        FormatError::invalid(&name, "the data points have no `coordinates` field")
    })?;
    let fibre = set
        .field("fibre")
        .filter(|f| f.component_count() == 3)
        .ok_or_else(|| {
            FormatError::invalid(
                &name,
                "the data points have no 3-component `fibre` field (the direction)",
            )
        })?;
    let scalar = |n: &str| {
        set.field(n)
            .filter(|f| f.component_count() == 1)
            .map(|f| f.values.clone())
    };
    let mut out = FibreSampleSet {
        fa: scalar("fa"),
        md: scalar("md"),
        weight: scalar("weight"),
        ..Default::default()
    };
    for (i, p) in xyz.iter().enumerate() {
        let d = fibre.point(i);
        let d = [d[0], d[1], d[2]];
        if p.iter().chain(&d).any(|v| !v.is_finite()) || d.iter().all(|c| *c == 0.0) {
            return Err(FormatError::invalid(
                &name,
                format!(
                    "data point {} has a non-finite position or a zero/non-finite direction; \
                     remove or repair it",
                    set.ids[i]
                ),
            ));
        }
        out.points.push(*p);
        out.directions.push(d);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_csv_with_frame_comment_is_read_and_bad_rows_name_the_line() {
        let text = "# world frame (mm)\nx,y,z,vx,vy,vz,fa,md\n1,2,3,1,0,0,0.5,1e-3\n";
        let s = parse_fibre_csv("s.csv", text).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s.points[0], [1.0, 2.0, 3.0]);
        assert_eq!(s.fa.as_deref(), Some(&[0.5][..]));
        assert_eq!(s.comments, vec!["world frame (mm)".to_string()]);
        let e = parse_fibre_csv("s.csv", "x,y,z,vx,vy,vz\n1,2,3,nan,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:2") && e.contains("vx"), "{e}");
        let e = parse_fibre_csv("s.csv", "x,y,z\n1,2,3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`vx`"), "{e}");
        let e = parse_fibre_csv("s.csv", "").unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        let e = parse_fibre_csv("s.csv", "x,y,z,vx,vy,vz\n1,2,3,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("zero"), "{e}");
        let e = parse_fibre_csv("s.csv", "x,y,z,vx,vy,vz,weight\n1,2,3,0,0,1,-1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:2") && e.contains("negative"), "{e}");
    }

    #[test]
    fn every_format_reads_back_what_was_written() {
        let d = tempfile::tempdir().unwrap();
        let set = FibreSampleSet {
            points: vec![[1.0, 2.0, 3.0], [-4.5, 0.125, 1e-7]],
            directions: vec![[0.0, 0.6, 0.8], [1.0, 0.0, 0.0]],
            fa: Some(vec![0.5, 0.25]),
            md: Some(vec![1e-3, 2.5e-3]),
            weight: None,
            comments: vec!["world frame".into()],
        };
        let csv = d.path().join("s.csv");
        write_fibre_csv(&csv, &set).unwrap();
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(
            text.starts_with("# world frame\nx,y,z,vx,vy,vz,fa,md\n1,2,3,0,0.6,0.8,0.5,0.001\n"),
            "{text}"
        );
        assert_eq!(read_fibre_samples(&csv).unwrap(), set);
        let ex = d.path().join("s.exdata");
        write_fibre_exdata(&ex, &set, "world frame").unwrap();
        let back = read_fibre_samples(&ex).unwrap();
        assert_eq!(back.points, set.points);
        assert_eq!(back.directions, set.directions);
        assert_eq!((back.fa, back.md), (set.fa.clone(), set.md.clone()));
        let vtp = d.path().join("s.vtp");
        write_fibre_vtp(&vtp, &set, "world frame").unwrap();
        let xml = std::fs::read_to_string(&vtp).unwrap();
        assert!(
            xml.contains("world frame") && xml.contains("Name=\"md\""),
            "{xml}"
        );
        let e = read_fibre_samples(&d.path().join("s.txt")).unwrap_err();
        assert!(e.to_string().contains("unknown sample file type"), "{e}");
    }
}
