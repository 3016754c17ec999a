//! CSV point clouds: a header `x,y,z` or `x,y,z,weight`, then one point per row,
//! coordinates in mm, weights dimensionless and ≥ 0. Blank lines and lines starting
//! with `#` are skipped. Errors name the file, the line and the column.
//!
//! Written by hand rather than with the `csv` crate: the format is four numeric
//! columns, and the error messages (line, column name, what is wrong) matter more
//! than quoting rules, which these files never use.

use std::fmt::Write as _;
use std::path::Path;

use pennate_mesh::{FieldKind, PointField, PointSet};

use crate::atomic::write_atomic;
use crate::format_error::FormatError;

type Result<T> = std::result::Result<T, FormatError>;

/// Points (mm) with optional per-point weights.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CsvPoints {
    /// Positions, mm.
    pub points: Vec<[f64; 3]>,
    /// One weight (≥ 0) per point, when the file has a `weight` column.
    pub weights: Option<Vec<f64>>,
}

impl CsvPoints {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// `true` without points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// As data points: identifiers 1…n, field `coordinates` (x, y, z) and, with
    /// weights, field `weight`.
    pub fn to_point_set(&self) -> PointSet {
        let mut fields = vec![PointField {
            name: "coordinates".into(),
            kind: FieldKind::Coordinate,
            component_names: vec!["x".into(), "y".into(), "z".into()],
            values: self.points.iter().flatten().copied().collect(),
        }];
        if let Some(w) = &self.weights {
            fields.push(PointField {
                name: "weight".into(),
                kind: FieldKind::General,
                component_names: vec!["1".into()],
                values: w.clone(),
            });
        }
        PointSet {
            ids: (1..=self.points.len() as u32).collect(),
            fields,
        }
    }
}

/// Reads a CSV point cloud.
pub fn read_csv_points(path: &Path) -> Result<CsvPoints> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    let name = path.display().to_string();
    let text = String::from_utf8(bytes)
        .map_err(|e| FormatError::invalid(&name, format!("not UTF-8 text: {e}")))?;
    parse_csv_points(&name, &text)
}

/// Parses CSV point text; `name` is used in error messages.
pub fn parse_csv_points(name: &str, text: &str) -> Result<CsvPoints> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut header: Option<Vec<String>> = None;
    let mut out = CsvPoints::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let row = raw.trim();
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        let Some(cols) = &header else {
            let names: Vec<String> = cells.iter().map(|c| c.to_ascii_lowercase()).collect();
            let ok = names == ["x", "y", "z"] || names == ["x", "y", "z", "weight"];
            if !ok {
                let hint = if cells.iter().all(|c| c.parse::<f64>().is_ok()) {
                    " (the first line must be the header; add `x,y,z` above the data)"
                } else {
                    ""
                };
                return Err(FormatError::syntax(
                    name,
                    line,
                    format!("expected the header `x,y,z` or `x,y,z,weight`, found `{row}`{hint}"),
                ));
            }
            if names.len() == 4 {
                out.weights = Some(Vec::new());
            }
            header = Some(names);
            continue;
        };
        if cells.len() != cols.len() {
            return Err(FormatError::syntax(
                name,
                line,
                format!(
                    "{} columns, expected {} ({})",
                    cells.len(),
                    cols.len(),
                    cols.join(",")
                ),
            ));
        }
        let mut v = [0.0f64; 4];
        for (k, (cell, col)) in cells.iter().zip(cols).enumerate() {
            let x = finite_cell(name, line, k + 1, col, cell, "")?;
            if k == 3 && x < 0.0 {
                return Err(FormatError::syntax(
                    name,
                    line,
                    format!("column 4 (weight): {x} is negative; weights must be ≥ 0"),
                ));
            }
            v[k] = x;
        }
        out.points.push([v[0], v[1], v[2]]);
        if let Some(w) = out.weights.as_mut() {
            w.push(v[3]);
        }
    }
    if header.is_none() {
        return Err(FormatError::invalid(
            name,
            "empty file: expected the header `x,y,z` or `x,y,z,weight` and one point per line",
        ));
    }
    Ok(out)
}

/// The CSV text of a point cloud (shortest exact decimal for every value).
pub fn csv_points_to_string(points: &CsvPoints) -> Result<String> {
    if let Some(w) = &points.weights
        && w.len() != points.points.len()
    {
        return Err(FormatError::invalid(
            "<output>",
            format!("{} weights for {} points", w.len(), points.points.len()),
        ));
    }
    let mut out = String::from(if points.weights.is_some() {
        "x,y,z,weight\n"
    } else {
        "x,y,z\n"
    });
    for (i, p) in points.points.iter().enumerate() {
        let w = points.weights.as_ref().map(|w| w[i]);
        if p.iter().chain(w.iter()).any(|v| !v.is_finite()) {
            return Err(FormatError::invalid(
                "<output>",
                format!("point {} has a non-finite value", i + 1),
            ));
        }
        let _ = write!(out, "{},{},{}", p[0], p[1], p[2]);
        if let Some(w) = w {
            let _ = write!(out, ",{w}");
        }
        out.push('\n');
    }
    Ok(out)
}

/// Writes a point cloud as CSV (atomically).
pub fn write_csv_points(path: &Path, points: &CsvPoints) -> Result<()> {
    let text = csv_points_to_string(points).map_err(|e| match e {
        FormatError::Invalid { message, .. } => {
            FormatError::invalid(&path.display().to_string(), message)
        }
        other => other,
    })?;
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))
}

/// One cell of a numeric CSV row (column `column`, 1-based, named `col`) as a
/// finite number, or the error naming the file, line and column; `advice`
/// follows the NaN/∞ message (e.g. "; remove or repair the row"). Shared by
/// the point and fibre-sample readers so both word their refusals alike.
pub(crate) fn finite_cell(
    name: &str,
    line: usize,
    column: usize,
    col: &str,
    cell: &str,
    advice: &str,
) -> Result<f64> {
    let x: f64 = cell.parse().map_err(|_| {
        FormatError::syntax(
            name,
            line,
            format!("column {column} ({col}): `{cell}` is not a number"),
        )
    })?;
    if !x.is_finite() {
        return Err(FormatError::syntax(
            name,
            line,
            format!(
                "column {column} ({col}): `{cell}` — NaN and infinite values are not allowed{advice}"
            ),
        ));
    }
    Ok(x)
}
