//! Named-column CSV tables: the small lab files pennate analyses (force
//! readings through rigor mortis, tension–length pairs, body masses), read by
//! the names in their header rather than by position, and the CSV text of the
//! tables pennate writes back.
//!
//! The format: the first line that is neither blank nor a comment (`#` first) is
//! the header, one name per column; then one row per line with as many cells.
//! Cells are separated by commas and trimmed; a cell wrapped in double quotes
//! has them removed (quoted commas are not supported: these files never need
//! them). A name is matched exactly, else case-insensitively when only one
//! column matches that way: `X` and `x` may both be columns (a reference and a
//! deformed coordinate, as motion-capture and DIC exports write them), and then
//! `x` means the column written `x`. A unit may be part of a column
//! name (`length_mm`): [`Table::unit_column`] finds a column by its stem among
//! the accepted units.
//!
//! Every error names the file and the line, and for a cell the column, in the
//! form `forces.csv:12: column force_N: `abc` is not a number` that editors and
//! terminals link to, and says what to do.
//!
//! ```
//! use pennate_io::table::Table;
//! let t = Table::parse("lab.csv", "# passive stretch\nsubject,length_mm,tension_N\nS1,420,0.5\n").unwrap();
//! let (col, unit) = t.unit_column("length", &["m", "mm"]).unwrap().unwrap();
//! assert_eq!(unit, "mm");
//! let row = &t.rows[0];
//! assert_eq!((row.line, t.number(row, col).unwrap()), (3, 420.0));
//! let e = Table::parse("lab.csv", "a,b\n1\n").unwrap_err();
//! assert_eq!(e.to_string(), "lab.csv:2: 1 cell, but the header (line 1) names 2 columns: a,b");
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::format_error::FormatError;

type Result<T> = std::result::Result<T, FormatError>;

/// One data row: its 1-based line in the file and its cells (trimmed, quotes
/// removed), as many as the header has columns.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    /// 1-based line of the file.
    pub line: usize,
    /// The cells, in header order.
    pub cells: Vec<String>,
}

/// A CSV table with a header of column names.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The file name used in error messages.
    pub file: String,
    /// 1-based line of the header.
    pub header_line: usize,
    /// The column names as written (trimmed, quotes removed).
    pub columns: Vec<String>,
    /// The data rows in file order.
    pub rows: Vec<TableRow>,
}

fn unquote(cell: &str) -> &str {
    let c = cell.trim();
    if c.len() >= 2 && c.starts_with('"') && c.ends_with('"') {
        c[1..c.len() - 1].trim()
    } else {
        c
    }
}

fn plural(n: usize, one: &str) -> String {
    if n == 1 {
        format!("{n} {one}")
    } else {
        format!("{n} {one}s")
    }
}

impl Table {
    /// Reads a table from a file (UTF-8 text).
    pub fn read(path: &Path) -> Result<Table> {
        let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
        let name = path.display().to_string();
        let text = String::from_utf8(bytes)
            .map_err(|e| FormatError::invalid(&name, format!("not UTF-8 text: {e}")))?;
        Table::parse(&name, &text)
    }

    /// Parses table text; `name` is used in error messages.
    pub fn parse(name: &str, text: &str) -> Result<Table> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut table: Option<Table> = None;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let row = raw.trim();
            if row.is_empty() || row.starts_with('#') {
                continue;
            }
            let cells: Vec<String> = row.split(',').map(|c| unquote(c).to_string()).collect();
            let Some(t) = table.as_mut() else {
                if let Some(k) = cells.iter().position(|c| c.is_empty()) {
                    return Err(FormatError::syntax(
                        name,
                        line,
                        format!(
                            "header: column {} has no name (the header must name every column, e.g. `animal,position,time_h,repeat,force_N`)",
                            k + 1
                        ),
                    ));
                }
                for (k, c) in cells.iter().enumerate() {
                    if let Some(j) = cells[..k].iter().position(|d| d == c) {
                        return Err(FormatError::syntax(
                            name,
                            line,
                            format!(
                                "header: columns {} and {} are both named `{c}`; rename one",
                                j + 1,
                                k + 1
                            ),
                        ));
                    }
                }
                table = Some(Table {
                    file: name.to_string(),
                    header_line: line,
                    columns: cells,
                    rows: Vec::new(),
                });
                continue;
            };
            if cells.len() != t.columns.len() {
                return Err(FormatError::syntax(
                    name,
                    line,
                    format!(
                        "{}, but the header (line {}) names {} columns: {}",
                        plural(cells.len(), "cell"),
                        t.header_line,
                        t.columns.len(),
                        t.columns.join(",")
                    ),
                ));
            }
            t.rows.push(TableRow { line, cells });
        }
        table.ok_or_else(|| {
            FormatError::invalid(
                name,
                "empty file: expected a header line naming the columns, then one row per line",
            )
        })
    }

    /// The index of the column `name`: the one written exactly so, else the
    /// only one equal to it ignoring case; `None` when there is none, or
    /// several that differ from `name` only in case ([`Table::require`] says so).
    pub fn column(&self, name: &str) -> Option<usize> {
        if let Some(k) = self.columns.iter().position(|c| c == name) {
            return Some(k);
        }
        let mut matches = self
            .columns
            .iter()
            .enumerate()
            .filter(|(_, c)| c.eq_ignore_ascii_case(name));
        match (matches.next(), matches.next()) {
            (Some((k, _)), None) => Some(k),
            _ => None,
        }
    }

    /// The indices of the columns `names`; an error at the header line naming
    /// the first missing one and the columns the file has.
    pub fn require(&self, names: &[&str]) -> Result<Vec<usize>> {
        names
            .iter()
            .map(|n| {
                self.column(n).ok_or_else(|| {
                    let alike: Vec<&str> = self
                        .columns
                        .iter()
                        .filter(|c| c.eq_ignore_ascii_case(n))
                        .map(String::as_str)
                        .collect();
                    let message = if alike.len() > 1 {
                        format!(
                            "header: `{n}` could be any of the columns {}; name one exactly as written",
                            alike.join(", ")
                        )
                    } else {
                        format!(
                            "header: no column `{n}` (the header has: {}; the file needs: {})",
                            self.columns.join(","),
                            names.join(",")
                        )
                    };
                    FormatError::syntax(&self.file, self.header_line, message)
                })
            })
            .collect()
    }

    /// The column named `STEM_UNIT` for one of `units` (`length_m`, `length_mm`),
    /// with its unit; `Ok(None)` when there is none, an error when more than one
    /// unit is present (which one is meant would be a guess).
    pub fn unit_column<'u>(
        &self,
        stem: &str,
        units: &[&'u str],
    ) -> Result<Option<(usize, &'u str)>> {
        let found: Vec<(usize, &'u str)> = units
            .iter()
            .filter_map(|u| self.column(&format!("{stem}_{u}")).map(|k| (k, *u)))
            .collect();
        if found.len() > 1 {
            let names: Vec<String> = found
                .iter()
                .map(|(k, _)| self.columns[*k].clone())
                .collect();
            return Err(FormatError::syntax(
                &self.file,
                self.header_line,
                format!(
                    "header: columns {} give `{stem}` in more than one unit; keep one",
                    names.join(" and ")
                ),
            ));
        }
        Ok(found.into_iter().next())
    }

    /// An error about the cell of `row` in column `col`:
    /// `file:line: column NAME: message`.
    pub fn cell_error(&self, row: &TableRow, col: usize, message: impl AsRef<str>) -> FormatError {
        FormatError::syntax(
            &self.file,
            row.line,
            format!("column {}: {}", self.columns[col], message.as_ref()),
        )
    }

    /// The text of a cell, which must not be empty.
    pub fn text<'a>(&self, row: &'a TableRow, col: usize) -> Result<&'a str> {
        let c = row.cells[col].as_str();
        if c.is_empty() {
            return Err(self.cell_error(
                row,
                col,
                "empty cell; every row needs a value here (delete the row if the reading is missing)",
            ));
        }
        Ok(c)
    }

    /// A finite number.
    pub fn number(&self, row: &TableRow, col: usize) -> Result<f64> {
        let c = self.text(row, col)?;
        let v: f64 = c
            .parse()
            .map_err(|_| self.cell_error(row, col, format!("`{c}` is not a number")))?;
        if !v.is_finite() {
            return Err(self.cell_error(
                row,
                col,
                format!("`{c}`: NaN and infinite values are not allowed (delete the row if the reading is missing)"),
            ));
        }
        Ok(v)
    }

    /// A finite number ≥ 0.
    pub fn non_negative(&self, row: &TableRow, col: usize) -> Result<f64> {
        let v = self.number(row, col)?;
        if v < 0.0 {
            return Err(self.cell_error(row, col, format!("{v} is negative; it must be ≥ 0")));
        }
        Ok(v)
    }

    /// A finite number > 0.
    pub fn positive(&self, row: &TableRow, col: usize) -> Result<f64> {
        let v = self.number(row, col)?;
        if !(v > 0.0) {
            return Err(self.cell_error(row, col, format!("{v} must be > 0")));
        }
        Ok(v)
    }
}

/// The CSV text of a table pennate writes: the header, then one line per row.
/// A cell holding a comma, a quote or a line break is refused (the readers of
/// these files split on commas), as is a row of the wrong length.
pub fn csv_text(columns: &[&str], rows: &[Vec<String>]) -> std::result::Result<String, String> {
    let bad = |c: &str| c.contains([',', '"', '\n', '\r']);
    if let Some(c) = columns.iter().find(|c| bad(c)) {
        return Err(format!(
            "column name `{c}` holds a comma, quote or line break"
        ));
    }
    let mut out = columns.join(",");
    out.push('\n');
    for (i, r) in rows.iter().enumerate() {
        if r.len() != columns.len() {
            return Err(format!(
                "row {} has {} cells for {} columns",
                i + 1,
                r.len(),
                columns.len()
            ));
        }
        if let Some(c) = r.iter().find(|c| bad(c)) {
            return Err(format!(
                "row {}: cell `{c}` holds a comma, quote or line break",
                i + 1
            ));
        }
        let _ = writeln!(out, "{}", r.join(","));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "\u{feff}# rigor readings\n\nAnimal, position ,time_h,repeat,force_N\n\
                        r1,\"15 deg\",0,1,0.71\n# a comment between rows\nr1,15 deg,1,1,0.70\n";

    #[test]
    fn header_names_rows_and_lines() {
        let t = Table::parse("f.csv", GOOD).unwrap();
        assert_eq!(t.header_line, 3);
        assert_eq!(
            t.columns,
            ["Animal", "position", "time_h", "repeat", "force_N"]
        );
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows[0].line, 4);
        assert_eq!(t.rows[1].line, 6);
        let cols = t.require(&["animal", "POSITION", "force_n"]).unwrap();
        assert_eq!(cols, [0, 1, 4]);
        assert_eq!(t.text(&t.rows[0], 1).unwrap(), "15 deg");
        assert_eq!(t.number(&t.rows[1], 4).unwrap(), 0.70);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let t = Table::parse("f.csv", GOOD).unwrap();
        let e = t.require(&["animal", "mass_kg"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:3: header: no column `mass_kg` (the header has: Animal,position,time_h,repeat,force_N; the file needs: animal,mass_kg)"
        );
        let t = Table::parse("f.csv", "a,b\nx,\n1,-2\nnan,abc\n").unwrap();
        assert_eq!(
            t.number(&t.rows[0], 1).unwrap_err().to_string(),
            "f.csv:2: column b: empty cell; every row needs a value here (delete the row if the reading is missing)"
        );
        assert_eq!(
            t.non_negative(&t.rows[1], 1).unwrap_err().to_string(),
            "f.csv:3: column b: -2 is negative; it must be ≥ 0"
        );
        assert_eq!(
            t.number(&t.rows[2], 1).unwrap_err().to_string(),
            "f.csv:4: column b: `abc` is not a number"
        );
        assert!(
            t.number(&t.rows[2], 0)
                .unwrap_err()
                .to_string()
                .starts_with("f.csv:4: column a: `nan`: NaN")
        );
        assert!(t.positive(&t.rows[1], 0).is_ok());
        let e = Table::parse("f.csv", "a,,c\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("f.csv:1: header: column 2 has no name"),
            "{e}"
        );
        let e = Table::parse("f.csv", "a,b,a\n").unwrap_err();
        assert!(
            e.to_string().contains("columns 1 and 3 are both named `a`"),
            "{e}"
        );
        let e = Table::parse("f.csv", "# only a comment\n\n").unwrap_err();
        assert!(e.to_string().starts_with("f.csv: empty file"), "{e}");
        let e = Table::parse("f.csv", "a,b\n1,2,3\n").unwrap_err();
        assert_eq!(e.line(), Some(2));
    }

    #[test]
    fn names_differing_in_case_are_matched_exactly_first() {
        // reference X,Y,Z and deformed x,y,z coordinates side by side
        let t = Table::parse("f.csv", "id,X,Y,Z,x,y,z\n1,0,0,0,1,2,3\n").unwrap();
        assert_eq!(t.require(&["x", "y", "z"]).unwrap(), [4, 5, 6]);
        assert_eq!(t.require(&["X", "Y", "Z"]).unwrap(), [1, 2, 3]);
        assert_eq!(t.column("ID"), Some(0));
        let e = t.require(&["id", "Z"]).unwrap();
        assert_eq!(e, [0, 3]);
        let t = Table::parse("f.csv", "X,x\n").unwrap();
        let e = t.require(&["x", "Y"]).unwrap_err();
        assert!(e.to_string().contains("no column `Y`"), "{e}");
        let e = t.require(&["x"]).unwrap();
        assert_eq!(e, [1]);
        let t = Table::parse("f.csv", "Force,FORCE\n").unwrap();
        let e = t.require(&["force"]).unwrap_err();
        assert!(
            e.to_string()
                .contains("`force` could be any of the columns Force, FORCE"),
            "{e}"
        );
    }

    #[test]
    fn units_from_the_header() {
        let t = Table::parse("f.csv", "subject,length_m,tension_N\n").unwrap();
        assert_eq!(
            t.unit_column("length", &["m", "mm"]).unwrap(),
            Some((1, "m"))
        );
        assert_eq!(t.unit_column("width", &["m", "mm"]).unwrap(), None);
        let t = Table::parse("f.csv", "subject,length_m,length_mm\n").unwrap();
        let e = t.unit_column("length", &["m", "mm"]).unwrap_err();
        assert!(e.to_string().contains("length_m and length_mm"), "{e}");
    }

    #[test]
    fn csv_text_round_trips_and_refuses_commas() {
        let text = csv_text(
            &["position", "peak_N"],
            &[
                vec!["15 deg".into(), "4.8".into()],
                vec!["30 deg".into(), "".into()],
            ],
        )
        .unwrap();
        assert_eq!(text, "position,peak_N\n15 deg,4.8\n30 deg,\n");
        let t = Table::parse("o.csv", &text).unwrap();
        assert_eq!(t.rows[1].cells, ["30 deg", ""]);
        assert!(csv_text(&["a"], &[vec!["x,y".into()]]).is_err());
        assert!(csv_text(&["a", "b"], &[vec!["x".into()]]).is_err());
    }
}
