//! Point-wise displacements: a CSV table `x,y,z,ux,uy,uz` (mm) — the rest
//! position of each point and its displacement — read as a displacement field
//! for a problem file's `[[boundary]] displacement_field` (issue 13 §2). Other
//! columns (an id, a label) are ignored; the named-column rules of
//! [`crate::table`] apply.
//!
//! ```text
//! # displacements digitised at the ends of a primitive, mm
//! id,x,y,z,ux,uy,uz
//! 1,6.0,-8.0,-4.0,-0.42,0.31,0.01
//! 2,6.0,8.0,-4.0,-0.42,-0.29,0.01
//! ```
//!
//! ```
//! let t = "x,y,z,ux,uy,uz\n0,0,0,0.1,0,0\n1,0,0,0.2,0,0\n";
//! let d = pennate_io::displacement_csv::parse("u.csv", t).unwrap();
//! assert_eq!(d.points[1], [1.0, 0.0, 0.0]);
//! assert_eq!(d.displacements[1], [0.2, 0.0, 0.0]);
//! let e = pennate_io::displacement_csv::parse("u.csv", "x,y,z,ux,uy\n").unwrap_err();
//! assert!(e.to_string().contains("no column `uz`"), "{e}");
//! ```

use std::path::Path;

use crate::format_error::FormatError;
use crate::table::Table;

/// The points of a displacement CSV and their displacements, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct PointDisplacements {
    /// Rest positions (mm).
    pub points: Vec<[f64; 3]>,
    /// Displacements u = x − X (mm).
    pub displacements: Vec<[f64; 3]>,
    /// 1-based file line of each point (for messages).
    pub lines: Vec<usize>,
}

/// The columns, in the order they are read.
pub const COLUMNS: [&str; 6] = ["x", "y", "z", "ux", "uy", "uz"];

/// Reads a displacement CSV (errors name the file and line).
pub fn read(path: &Path) -> Result<PointDisplacements, FormatError> {
    from_table(&Table::read(path)?)
}

/// Parses displacement CSV text; `name` is used in error messages.
pub fn parse(name: &str, text: &str) -> Result<PointDisplacements, FormatError> {
    from_table(&Table::parse(name, text)?)
}

fn from_table(t: &Table) -> Result<PointDisplacements, FormatError> {
    let cols = t.require(&COLUMNS)?;
    let mut out = PointDisplacements {
        points: Vec::new(),
        displacements: Vec::new(),
        lines: Vec::new(),
    };
    for row in &t.rows {
        let mut v = [0.0; 6];
        for (k, &c) in cols.iter().enumerate() {
            v[k] = t.number(row, c)?;
        }
        out.points.push([v[0], v[1], v[2]]);
        out.displacements.push([v[3], v[4], v[5]]);
        out.lines.push(row.line);
    }
    if out.points.is_empty() {
        return Err(FormatError::syntax(
            &t.file,
            t.header_line,
            "no rows after the header: give one point per line (x,y,z,ux,uy,uz in mm)",
        ));
    }
    Ok(out)
}
