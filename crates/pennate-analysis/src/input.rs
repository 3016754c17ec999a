//! The lab tables of the analyses, as parsed by `pennate_io::table`, turned
//! into the rows the analyses take — and the analyses' row errors turned back
//! into `file:line: column NAME: …` messages. No file is opened here: the
//! caller reads the tables.
//!
//! | table | columns |
//! | --- | --- |
//! | force readings | `animal,position,time_h,repeat,force_N` |
//! | body masses | `animal,mass_kg` |
//! | in-vivo forces | `position,force_N` |
//! | tension–length | `subject,length_m,tension_N` (or `length_mm`, or `length` with the unit given separately) |
//!
//! Other columns are ignored; column names are case-insensitive.

use std::collections::BTreeMap;

use pennate_io::FormatError;
use pennate_io::table::Table;

use crate::error::{AnalysisError, InputKind};
use crate::rigor::{BodyMass, InVivoForce, RigorSample};
use crate::tension_length::TensionSample;

/// Rows read from a table, with where each came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Rows<T> {
    /// The rows, in file order.
    pub rows: Vec<T>,
    file: String,
    header_line: usize,
    lines: Vec<usize>,
    /// canonical column name → the name in the file's header
    columns: BTreeMap<&'static str, String>,
}

impl<T> Rows<T> {
    /// The file the rows were read from.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The 1-based line of row `index`.
    pub fn line(&self, index: usize) -> usize {
        self.lines.get(index).copied().unwrap_or(self.header_line)
    }

    /// `file:line: column NAME: message` for row `index`.
    pub fn error(&self, index: usize, column: &str, message: &str) -> FormatError {
        let name = self
            .columns
            .get(column)
            .map(String::as_str)
            .unwrap_or(column);
        FormatError::syntax(
            &self.file,
            self.line(index),
            format!("column {name}: {message}"),
        )
    }
}

fn start<T>(t: &Table, names: &[(&'static str, usize)]) -> Rows<T> {
    Rows {
        rows: Vec::with_capacity(t.rows.len()),
        file: t.file.clone(),
        header_line: t.header_line,
        lines: t.rows.iter().map(|r| r.line).collect(),
        columns: names
            .iter()
            .map(|&(n, k)| (n, t.columns[k].clone()))
            .collect(),
    }
}

/// [`start`] for columns found by [`Table::require`]: `names[i]` at `columns[i]`.
fn start_named<T>(t: &Table, names: &[&'static str], columns: &[usize]) -> Rows<T> {
    let pairs: Vec<_> = names.iter().copied().zip(columns.iter().copied()).collect();
    start(t, &pairs)
}

/// The force readings `animal,position,time_h,repeat,force_N`.
pub fn rigor_samples(t: &Table) -> Result<Rows<RigorSample>, FormatError> {
    let names = ["animal", "position", "time_h", "repeat", "force_N"];
    let c = t.require(&names)?;
    let mut out = start_named(t, &names, &c);
    for r in &t.rows {
        out.rows.push(RigorSample {
            animal: t.text(r, c[0])?.to_string(),
            position: t.text(r, c[1])?.to_string(),
            time_h: t.non_negative(r, c[2])?,
            repeat: t.text(r, c[3])?.to_string(),
            force_N: t.number(r, c[4])?,
        });
    }
    Ok(out)
}

/// The body masses `animal,mass_kg`.
pub fn body_masses(t: &Table) -> Result<Rows<BodyMass>, FormatError> {
    let names = ["animal", "mass_kg"];
    let c = t.require(&names)?;
    let mut out = start_named(t, &names, &c);
    for r in &t.rows {
        out.rows.push(BodyMass {
            animal: t.text(r, c[0])?.to_string(),
            mass_kg: t.positive(r, c[1])?,
        });
    }
    Ok(out)
}

/// The in-vivo forces `position,force_N`.
pub fn in_vivo_forces(t: &Table) -> Result<Rows<InVivoForce>, FormatError> {
    let names = ["position", "force_N"];
    let c = t.require(&names)?;
    let mut out = start_named(t, &names, &c);
    for r in &t.rows {
        out.rows.push(InVivoForce {
            position: t.text(r, c[0])?.to_string(),
            force_N: t.positive(r, c[1])?,
        });
    }
    Ok(out)
}

/// Unit of the length column of a tension–length table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthUnit {
    /// metres
    M,
    /// millimetres
    Mm,
}

impl LengthUnit {
    /// `m` or `mm`.
    pub fn from_name(s: &str) -> Option<LengthUnit> {
        match s {
            "m" => Some(LengthUnit::M),
            "mm" => Some(LengthUnit::Mm),
            _ => None,
        }
    }

    fn name(&self) -> &'static str {
        match self {
            LengthUnit::M => "m",
            LengthUnit::Mm => "mm",
        }
    }

    /// Lengths in this unit per metre (a division by 1000 gives 470 mm as
    /// 0.47 m exactly; a product by 1e-3 would not).
    fn per_m(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Mm => 1000.0,
        }
    }
}

/// The tension–length pairs `subject,length_m,tension_N`. The length's unit
/// is the header's (`length_m`, `length_mm`) or, for a column named plain
/// `length`, `unit`; when both are given they must agree. Lengths are
/// returned in m.
pub fn tension_samples(
    t: &Table,
    unit: Option<LengthUnit>,
) -> Result<Rows<TensionSample>, FormatError> {
    let c = t.require(&["subject", "tension_N"])?;
    let header_unit = t.unit_column("length", &["m", "mm"])?;
    let (lc, u) = match (header_unit, unit) {
        (Some((k, hu)), Some(u)) if hu != u.name() => {
            return Err(FormatError::syntax(
                &t.file,
                t.header_line,
                format!(
                    "header: column {} gives lengths in {hu}, but the length unit asked for is {}; drop the option or correct the header",
                    t.columns[k],
                    u.name()
                ),
            ));
        }
        (Some((k, hu)), _) => (
            k,
            LengthUnit::from_name(hu).expect("one of the units asked for"),
        ),
        (None, Some(u)) => (t.require(&["length"])?[0], u),
        (None, None) => {
            return Err(FormatError::syntax(
                &t.file,
                t.header_line,
                if t.column("length").is_some() {
                    "header: column length has no unit; name it length_m or length_mm, or give the unit (--length-unit m|mm)".to_string()
                } else {
                    format!(
                        "header: no column length_m or length_mm (the header has: {}; the file needs: subject,length_m,tension_N)",
                        t.columns.join(",")
                    )
                },
            ));
        }
    };
    let mut out = start(
        t,
        &[("subject", c[0]), ("length_m", lc), ("tension_N", c[1])],
    );
    for r in &t.rows {
        out.rows.push(TensionSample {
            subject: t.text(r, c[0])?.to_string(),
            length_m: t.positive(r, lc)? / u.per_m(),
            tension_N: t.number(r, c[1])?,
        });
    }
    Ok(out)
}

fn locate_in<T>(
    rows: &Rows<T>,
    index: usize,
    column: &str,
    message: &str,
    related: Option<usize>,
) -> FormatError {
    let msg = match related {
        Some(j) => format!("{message} (see line {})", rows.line(j)),
        None => message.to_string(),
    };
    rows.error(index, column, &msg)
}

/// A rigor analysis error as `file:line: column NAME: …` of the table the row
/// came from (errors of the whole input name the force readings' file).
pub fn locate_rigor(
    err: AnalysisError,
    samples: &Rows<RigorSample>,
    masses: Option<&Rows<BodyMass>>,
    in_vivo: Option<&Rows<InVivoForce>>,
) -> FormatError {
    match err {
        AnalysisError::Row {
            input,
            index,
            column,
            message,
            related,
        } => match (input, masses, in_vivo) {
            (InputKind::BodyMass, Some(m), _) => locate_in(m, index, column, &message, related),
            (InputKind::InVivo, _, Some(v)) => locate_in(v, index, column, &message, related),
            _ => locate_in(samples, index, column, &message, related),
        },
        AnalysisError::Invalid(m) => FormatError::invalid(samples.file(), m),
    }
}

/// A tension–length analysis error as `file:line: column NAME: …`.
pub fn locate_tension(err: AnalysisError, rows: &Rows<TensionSample>) -> FormatError {
    match err {
        AnalysisError::Row {
            index,
            column,
            message,
            related,
            ..
        } => locate_in(rows, index, column, &message, related),
        AnalysisError::Invalid(m) => FormatError::invalid(rows.file(), m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigor::{RigorOptions, analyse_rigor};

    #[test]
    fn lengths_in_mm_become_metres_exactly() {
        let t = Table::parse("p.csv", "Subject,Length_mm,Tension_N\nS1,470,2.5\n").unwrap();
        let r = tension_samples(&t, None).unwrap();
        assert_eq!(r.rows[0].length_m, 0.47);
        assert_eq!(r.line(0), 2);
        let t = Table::parse("p.csv", "subject,length,tension_N\nS1,0.47,2.5\n").unwrap();
        assert_eq!(
            tension_samples(&t, Some(LengthUnit::M)).unwrap().rows[0].length_m,
            0.47
        );
        let e = tension_samples(&t, None).unwrap_err().to_string();
        assert!(
            e.starts_with("p.csv:1: header: column length has no unit"),
            "{e}"
        );
    }

    /// A library row error comes back as the file, line and header name of the
    /// cell, and a duplicate names the other line.
    #[test]
    fn row_errors_are_located_in_the_file() {
        let text = "# readings\nAnimal,Position,Time_h,Repeat,Force_N\na,15 deg,0,1,1.0\na,15 deg,0,1,1.1\n";
        let t = Table::parse("r.csv", text).unwrap();
        let rows = rigor_samples(&t).unwrap();
        let e = analyse_rigor(&rows.rows, &[], &[], &RigorOptions::default()).unwrap_err();
        let located = locate_rigor(e, &rows, None, None).to_string();
        assert!(
            located.starts_with(
                "r.csv:4: column Repeat: animal a, position 15 deg, 0 h, repeat 1 is read twice"
            ),
            "{located}"
        );
        assert!(located.ends_with("(see line 3)"), "{located}");
        let t = Table::parse(
            "r.csv",
            "animal,position,time_h,repeat,force_N\na,p,-1,1,2\n",
        )
        .unwrap();
        let e = rigor_samples(&t).unwrap_err().to_string();
        assert_eq!(e, "r.csv:2: column time_h: -1 is negative; it must be ≥ 0");
    }
}
