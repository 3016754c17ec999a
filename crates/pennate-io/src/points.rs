//! Point clouds as users give them: a CSV file (`x,y,z[,weight]`, see
//! [`crate::csv_points`]; or, for [`read_point_columns`], any table with named
//! columns as labs write them, see [`crate::table`]) or EX data points
//! (`.exdata`/`.exf` with a `coordinates` field and an optional 1-component
//! `weight` field). Positions in mm, weights dimensionless and ≥ 0.

use std::path::Path;

use crate::csv_points::{CsvPoints, read_csv_points};
use crate::format_error::FormatError;

/// The lower-case extension of a path (`""` when it has none).
pub fn extension(p: &Path) -> String {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Whether a path names a Zinc/CMGUI EX file (any of the extensions in use).
pub fn is_ex(p: &Path) -> bool {
    matches!(
        extension(p).as_str(),
        "exf" | "ex" | "ex2" | "ex3" | "exfile" | "exnode" | "exelem" | "exdata"
    )
}

/// Reads surface points (mm) with optional weights from CSV or EX data points.
/// An empty file, a non-finite coordinate or a negative weight is refused with
/// the file and the point named.
pub fn read_surface_points(path: &Path) -> Result<CsvPoints, FormatError> {
    let file = path.display().to_string();
    if extension(path) == "csv" {
        let c = read_csv_points(path)?;
        if c.is_empty() {
            return Err(FormatError::invalid(
                &file,
                "the file has a header but no points; add one `x,y,z` row per point (mm)",
            ));
        }
        return Ok(c);
    }
    if !is_ex(path) {
        return Err(FormatError::invalid(
            &file,
            "unknown point file type (use .csv with `x,y,z[,weight]`, or EX data points \
             .exdata/.exf)",
        ));
    }
    let set = crate::ex::read_datapoints(path)?;
    if set.is_empty() {
        return Err(FormatError::invalid(
            &file,
            "the file has no data points (`!#nodeset datapoints`)",
        ));
    }
    let points = set.coordinates().ok_or_else(|| {
        FormatError::invalid(&file, "the data points have no `coordinates` field")
    })?;
    let weights = set
        .field("weight")
        .map(|f| (0..set.len()).map(|i| f.point(i)[0]).collect::<Vec<f64>>());
    if let Some(i) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(FormatError::invalid(
            &file,
            format!(
                "data point {} has a non-finite coordinate; remove or repair it",
                set.ids[i]
            ),
        ));
    }
    if let Some(w) = &weights
        && let Some(i) = w.iter().position(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(FormatError::invalid(
            &file,
            format!(
                "data point {} has weight {}; weights must be finite and ≥ 0",
                set.ids[i], w[i]
            ),
        ));
    }
    Ok(CsvPoints { points, weights })
}

/// Which columns of a point table hold the coordinates and the weight.
#[derive(Clone, Debug, PartialEq)]
pub struct PointColumns {
    /// The x, y, z columns (default `x`, `y`, `z`).
    pub coordinates: [String; 3],
    /// The weight column; `None`: the column named `weight` if there is one.
    pub weight: Option<String>,
}

impl Default for PointColumns {
    fn default() -> Self {
        PointColumns {
            coordinates: ["x".into(), "y".into(), "z".into()],
            weight: None,
        }
    }
}

/// Reads points (mm) with optional weights from a CSV table whose columns are
/// named in its header — `id,X,Y,Z,x,y,z` or any other — taking the
/// coordinates from `columns` and ignoring the rest; or from EX data points
/// (only with the default columns: EX files name their own fields). Errors name
/// the file, the line and the column.
pub fn read_point_columns(path: &Path, columns: &PointColumns) -> Result<CsvPoints, FormatError> {
    let file = path.display().to_string();
    if extension(path) != "csv" {
        if is_ex(path) && *columns != PointColumns::default() {
            return Err(FormatError::invalid(
                &file,
                "`columns` and `weight_column` apply to CSV tables; EX data points have their \
                 `coordinates` and `weight` fields",
            ));
        }
        return read_surface_points(path);
    }
    let table = crate::table::Table::read(path)?;
    let names: Vec<&str> = columns.coordinates.iter().map(String::as_str).collect();
    let xyz = table.require(&names)?;
    let weight = match &columns.weight {
        Some(w) => Some(table.require(&[w.as_str()])?[0]),
        None => table.column("weight"),
    };
    if table.rows.is_empty() {
        return Err(FormatError::invalid(
            &file,
            format!(
                "the file has a header but no points; add one row per point (columns {}, mm)",
                names.join(",")
            ),
        ));
    }
    let mut out = CsvPoints {
        points: Vec::with_capacity(table.rows.len()),
        weights: weight.map(|_| Vec::with_capacity(table.rows.len())),
    };
    for row in &table.rows {
        let mut p = [0.0; 3];
        for (c, k) in xyz.iter().enumerate() {
            p[c] = table.number(row, *k)?;
        }
        out.points.push(p);
        if let (Some(k), Some(w)) = (weight, out.weights.as_mut()) {
            w.push(table.non_negative(row, k)?);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_columns_are_read_and_the_others_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("lab.csv");
        std::fs::write(
            &p,
            "# marker export\nid,X,Y,Z,x,y,z,w\nm1,0,0,0,1.5,2,3,0.5\nm2,1,0,0,2.5,2,3,2\n",
        )
        .unwrap();
        let c = read_point_columns(&p, &PointColumns::default()).unwrap();
        assert_eq!(c.points, [[1.5, 2.0, 3.0], [2.5, 2.0, 3.0]]);
        assert_eq!(c.weights, None);
        let cols = PointColumns {
            coordinates: ["X".into(), "Y".into(), "Z".into()],
            weight: Some("w".into()),
        };
        let c = read_point_columns(&p, &cols).unwrap();
        assert_eq!(c.points[1], [1.0, 0.0, 0.0]);
        assert_eq!(c.weights, Some(vec![0.5, 2.0]));
        // a plain x,y,z,weight file reads as before
        std::fs::write(&p, "x,y,z,weight\n1,2,3,0.25\n").unwrap();
        let c = read_point_columns(&p, &PointColumns::default()).unwrap();
        assert_eq!(c.weights, Some(vec![0.25]));
        // errors name the line and the column
        std::fs::write(&p, "id,x,y,z\na,1,2,3\nb,1,oops,3\n").unwrap();
        let e = read_point_columns(&p, &PointColumns::default()).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("lab.csv:3: column y: `oops` is not a number"),
            "{e}"
        );
        std::fs::write(&p, "id,u,v\na,1,2\n").unwrap();
        let e = read_point_columns(&p, &PointColumns::default()).unwrap_err();
        assert!(e.to_string().contains("no column `x`"), "{e}");
        std::fs::write(&p, "x,y,z,weight\n1,2,3,-1\n").unwrap();
        let e = read_point_columns(&p, &PointColumns::default()).unwrap_err();
        assert!(
            e.to_string().contains("column weight: -1 is negative"),
            "{e}"
        );
    }
}
