//! Fibre landmarks for host-mesh fitting (`pennate hostmesh fit`): the origin
//! and insertion of each digitised fibre at rest ("landmarks") and at each
//! stretch ("targets"), and optional interior fibre points.
//!
//! Landmark and target files are named-column CSV tables ([`crate::table`]):
//!
//! ```text
//! id,fibre,end,x,y,z[,weight]
//! 1,1,origin,2.9,10.0,-4.0
//! 2,1,insertion,29.0,0.5,-4.0
//! ```
//!
//! `id` and `fibre` are labels (any text without commas), `end` is `origin` or
//! `insertion` (or `0` / `1`), x, y, z in mm, `weight` an optional landmark
//! weight ≥ 0 (default 1). Row i of a target file is the target of row i of the
//! landmark file; [`check_matching`] refuses files whose rows do not match.
//! Interior fibre points have the columns `id,fibre,x,y,z`.
//!
//! Every error names the file and line (`targets.csv:7: column x: …`).

use std::path::Path;

use crate::format_error::FormatError;
use crate::table::{Table, csv_text};

type Result<T> = std::result::Result<T, FormatError>;

/// Which end of a fibre a landmark marks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FibreEnd {
    /// `origin` or `0`.
    Origin,
    /// `insertion` or `1`.
    Insertion,
}

impl FibreEnd {
    /// `origin` / `insertion`.
    pub fn name(self) -> &'static str {
        match self {
            FibreEnd::Origin => "origin",
            FibreEnd::Insertion => "insertion",
        }
    }
}

/// One landmark or target row.
#[derive(Clone, Debug, PartialEq)]
pub struct LandmarkRow {
    /// 1-based line in the file.
    pub line: usize,
    /// The `id` label.
    pub id: String,
    /// The `fibre` label.
    pub fibre: String,
    /// The `end` column.
    pub end: FibreEnd,
    /// x, y, z (mm).
    pub point: [f64; 3],
    /// The `weight` column, if the file has one.
    pub weight: Option<f64>,
}

/// A landmark or target file.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmarks {
    /// The file name used in messages.
    pub file: String,
    /// The rows in file order.
    pub rows: Vec<LandmarkRow>,
}

/// One interior fibre point.
#[derive(Clone, Debug, PartialEq)]
pub struct FibrePointRow {
    /// 1-based line in the file.
    pub line: usize,
    /// The `id` label.
    pub id: String,
    /// The `fibre` label.
    pub fibre: String,
    /// x, y, z (mm).
    pub point: [f64; 3],
}

/// An interior fibre-point file.
#[derive(Clone, Debug, PartialEq)]
pub struct FibrePoints {
    /// The file name used in messages.
    pub file: String,
    /// The rows in file order.
    pub rows: Vec<FibrePointRow>,
}

/// Reads a landmark or target file.
pub fn read_landmarks(path: &Path) -> Result<Landmarks> {
    landmarks_from_table(&Table::read(path)?)
}

/// Parses landmark or target CSV text (`name` is used in messages).
pub fn parse_landmarks(name: &str, text: &str) -> Result<Landmarks> {
    landmarks_from_table(&Table::parse(name, text)?)
}

fn point(t: &Table, row: &crate::table::TableRow, cols: &[usize]) -> Result<[f64; 3]> {
    Ok([
        t.number(row, cols[0])?,
        t.number(row, cols[1])?,
        t.number(row, cols[2])?,
    ])
}

fn landmarks_from_table(t: &Table) -> Result<Landmarks> {
    let c = t.require(&["id", "fibre", "end", "x", "y", "z"])?;
    let weight = t.column("weight");
    let mut rows = Vec::with_capacity(t.rows.len());
    for r in &t.rows {
        let end = match t.text(r, c[2])?.to_ascii_lowercase().as_str() {
            "origin" | "0" => FibreEnd::Origin,
            "insertion" | "1" => FibreEnd::Insertion,
            other => {
                return Err(t.cell_error(
                    r,
                    c[2],
                    format!("`{other}`: expected `origin` or `insertion` (or 0 / 1)"),
                ));
            }
        };
        rows.push(LandmarkRow {
            line: r.line,
            id: t.text(r, c[0])?.to_string(),
            fibre: t.text(r, c[1])?.to_string(),
            end,
            point: point(t, r, &c[3..6])?,
            weight: weight.map(|k| t.non_negative(r, k)).transpose()?,
        });
    }
    if rows.is_empty() {
        return Err(FormatError::invalid(
            &t.file,
            "no landmark rows: give one row per fibre end (id,fibre,end,x,y,z)",
        ));
    }
    Ok(Landmarks {
        file: t.file.clone(),
        rows,
    })
}

/// Refuses a target file whose rows do not match the landmarks row by row:
/// another row count, or a row naming another fibre or end (the error names the
/// line of the target file).
pub fn check_matching(landmarks: &Landmarks, targets: &Landmarks) -> Result<()> {
    if landmarks.rows.len() != targets.rows.len() {
        return Err(FormatError::invalid(
            &targets.file,
            format!(
                "{} target rows for the {} landmark rows of {}: row i of a target file is the \
                 target of row i of the landmarks",
                targets.rows.len(),
                landmarks.rows.len(),
                landmarks.file
            ),
        ));
    }
    for (l, t) in landmarks.rows.iter().zip(&targets.rows) {
        if l.fibre != t.fibre || l.end != t.end {
            return Err(FormatError::syntax(
                &targets.file,
                t.line,
                format!(
                    "fibre {} {} does not match line {} of {} (fibre {} {}): keep the rows of \
                     both files in the same order",
                    t.fibre,
                    t.end.name(),
                    l.line,
                    landmarks.file,
                    l.fibre,
                    l.end.name()
                ),
            ));
        }
    }
    Ok(())
}

/// The rows of one fibre: indices of its origin and insertion in the landmark
/// file and of its interior points (file order) in the fibre-point file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FibreRows {
    /// The `fibre` label.
    pub label: String,
    /// Row index of the origin landmark.
    pub origin: usize,
    /// Row index of the insertion landmark.
    pub insertion: usize,
    /// Row indices of the interior points.
    pub interior: Vec<usize>,
}

/// Groups the landmark rows by fibre (in order of first appearance; each fibre
/// needs exactly one origin and one insertion) and the interior points by fibre
/// (each must name a fibre of the landmarks). Errors name the file and line.
pub fn fibres(landmarks: &Landmarks, points: Option<&FibrePoints>) -> Result<Vec<FibreRows>> {
    let mut out: Vec<(FibreRows, [bool; 2])> = Vec::new();
    for (i, r) in landmarks.rows.iter().enumerate() {
        let k = match out.iter().position(|(f, _)| f.label == r.fibre) {
            Some(k) => k,
            None => {
                let f = FibreRows {
                    label: r.fibre.clone(),
                    origin: i,
                    insertion: i,
                    interior: Vec::new(),
                };
                out.push((f, [false; 2]));
                out.len() - 1
            }
        };
        let (f, seen) = &mut out[k];
        let end = (r.end == FibreEnd::Insertion) as usize;
        if seen[end] {
            let first = if end == 0 { f.origin } else { f.insertion };
            return Err(FormatError::syntax(
                &landmarks.file,
                r.line,
                format!(
                    "fibre {} has a second {} (the first is on line {}): one origin and one \
                     insertion row per fibre",
                    r.fibre,
                    r.end.name(),
                    landmarks.rows[first].line
                ),
            ));
        }
        seen[end] = true;
        if end == 0 {
            f.origin = i;
        } else {
            f.insertion = i;
        }
    }
    if let Some((f, seen)) = out.iter().find(|(_, s)| !(s[0] && s[1])) {
        let missing = if seen[0] { "insertion" } else { "origin" };
        let line = landmarks.rows[f.origin.max(f.insertion)].line;
        return Err(FormatError::syntax(
            &landmarks.file,
            line,
            format!(
                "fibre {} has no {missing} row: one origin and one insertion per fibre",
                f.label
            ),
        ));
    }
    let mut out: Vec<FibreRows> = out.into_iter().map(|(f, _)| f).collect();
    if let Some(p) = points {
        for (i, r) in p.rows.iter().enumerate() {
            let Some(f) = out.iter_mut().find(|f| f.label == r.fibre) else {
                return Err(FormatError::syntax(
                    &p.file,
                    r.line,
                    format!(
                        "fibre {} is not in the landmarks {}",
                        r.fibre, landmarks.file
                    ),
                ));
            };
            f.interior.push(i);
        }
    }
    Ok(out)
}

/// Reads an interior fibre-point file (`id,fibre,x,y,z`).
pub fn read_fibre_points(path: &Path) -> Result<FibrePoints> {
    fibre_points_from_table(&Table::read(path)?)
}

/// Parses interior fibre-point CSV text.
pub fn parse_fibre_points(name: &str, text: &str) -> Result<FibrePoints> {
    fibre_points_from_table(&Table::parse(name, text)?)
}

fn fibre_points_from_table(t: &Table) -> Result<FibrePoints> {
    let c = t.require(&["id", "fibre", "x", "y", "z"])?;
    let rows = t
        .rows
        .iter()
        .map(|r| {
            Ok(FibrePointRow {
                line: r.line,
                id: t.text(r, c[0])?.to_string(),
                fibre: t.text(r, c[1])?.to_string(),
                point: point(t, r, &c[2..5])?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(FibrePoints {
        file: t.file.clone(),
        rows,
    })
}

fn g(v: f64) -> String {
    format!("{v:.9}")
}

/// The CSV text of landmark rows (`id,fibre,end,x,y,z`, plus `weight` when any
/// row has one).
pub fn landmarks_csv(rows: &[LandmarkRow]) -> std::result::Result<String, String> {
    let weighted = rows.iter().any(|r| r.weight.is_some());
    let mut cols = vec!["id", "fibre", "end", "x", "y", "z"];
    if weighted {
        cols.push("weight");
    }
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut c = vec![
                r.id.clone(),
                r.fibre.clone(),
                r.end.name().to_string(),
                g(r.point[0]),
                g(r.point[1]),
                g(r.point[2]),
            ];
            if weighted {
                c.push(g(r.weight.unwrap_or(1.0)));
            }
            c
        })
        .collect();
    csv_text(&cols, &cells)
}

/// The CSV text of interior fibre points (`id,fibre,x,y,z`).
pub fn fibre_points_csv(rows: &[FibrePointRow]) -> std::result::Result<String, String> {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.id.clone(),
                r.fibre.clone(),
                g(r.point[0]),
                g(r.point[1]),
                g(r.point[2]),
            ]
        })
        .collect();
    csv_text(&["id", "fibre", "x", "y", "z"], &cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: &str = "id,fibre,end,x,y,z\n1,1,origin,0,0,0\n2,1,insertion,10,1,0\n";

    #[test]
    fn rows_are_read_and_written_back() {
        let l = parse_landmarks("l.csv", L).unwrap();
        assert_eq!(l.rows[1].end, FibreEnd::Insertion);
        assert_eq!(l.rows[1].point, [10.0, 1.0, 0.0]);
        assert_eq!(l.rows[1].line, 3);
        let again = parse_landmarks("l.csv", &landmarks_csv(&l.rows).unwrap()).unwrap();
        assert_eq!(again.rows, l.rows);
    }

    #[test]
    fn rows_are_grouped_by_fibre_and_bad_groups_refused() {
        let l = parse_landmarks(
            "l.csv",
            "id,fibre,end,x,y,z\n1,a,insertion,1,0,0\n2,b,origin,0,1,0\n3,a,origin,0,0,0\n\
             4,b,1,1,1,0\n",
        )
        .unwrap();
        let p = parse_fibre_points("p.csv", "id,fibre,x,y,z\n1,b,0.5,1,0\n2,a,0.5,0,0\n").unwrap();
        let f = fibres(&l, Some(&p)).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(
            (f[0].label.as_str(), f[0].origin, f[0].insertion),
            ("a", 2, 0)
        );
        assert_eq!(
            (f[1].origin, f[1].insertion, f[1].interior.clone()),
            (1, 3, vec![0])
        );
        assert_eq!(f[0].interior, vec![1]);
        let twice = parse_landmarks(
            "l.csv",
            "id,fibre,end,x,y,z\n1,a,origin,0,0,0\n2,a,origin,1,0,0\n3,a,insertion,1,0,0\n",
        )
        .unwrap();
        let e = fibres(&twice, None).unwrap_err().to_string();
        assert!(
            e.starts_with("l.csv:3:") && e.contains("second origin"),
            "{e}"
        );
        let lone = parse_landmarks("l.csv", "id,fibre,end,x,y,z\n1,a,origin,0,0,0\n").unwrap();
        let e = fibres(&lone, None).unwrap_err().to_string();
        assert!(
            e.starts_with("l.csv:2:") && e.contains("no insertion"),
            "{e}"
        );
        let stray = parse_fibre_points("p.csv", "id,fibre,x,y,z\n1,c,0,0,0\n").unwrap();
        let e = fibres(&l, Some(&stray)).unwrap_err().to_string();
        assert!(e.starts_with("p.csv:2:") && e.contains("fibre c"), "{e}");
    }

    #[test]
    fn bad_rows_are_refused_naming_the_line() {
        let e = parse_landmarks("t.csv", "id,fibre,end,x,y,z\n1,1,origin,0,nan,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.csv:2: column y"), "{e}");
        let e = parse_landmarks("t.csv", "id,fibre,end,x,y,z\n1,1,middle,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.csv:2: column end"), "{e}");
        let l = parse_landmarks("l.csv", L).unwrap();
        let short = parse_landmarks("t.csv", "id,fibre,end,x,y,z\n1,1,origin,0,0,0\n").unwrap();
        let e = check_matching(&l, &short).unwrap_err().to_string();
        assert!(e.contains("1 target rows for the 2 landmark rows"), "{e}");
        let swapped = parse_landmarks(
            "t.csv",
            "id,fibre,end,x,y,z\n1,1,insertion,0,0,0\n2,1,origin,1,1,1\n",
        )
        .unwrap();
        let e = check_matching(&l, &swapped).unwrap_err().to_string();
        assert!(e.starts_with("t.csv:2:"), "{e}");
    }
}
