//! Element + ξ locations (`pennate mesh info --xi FILE`): where in a mesh to
//! evaluate its fields, one location per row `element_id,xi1[,xi2[,xi3]]`.
//!
//! A first line that does not start with a number is a header; blank lines
//! and lines starting with `#` are skipped. ξ are element coordinates, each in
//! [0, 1] (a value outside would be an extrapolation past the element, which
//! is refused rather than evaluated). Errors name the file and line.
//!
//! ```text
//! element,xi1,xi2,xi3
//! 1,0.5,0.5,0.5
//! 3,0,1,0.25
//! ```
//!
//! ```
//! use pennate_io::xi_locations::parse_xi_locations;
//! let rows = parse_xi_locations("xi.csv", "element,xi1,xi2,xi3\n1,0.5,0.5,0.5\n").unwrap();
//! assert_eq!((rows[0].line, rows[0].element, rows[0].xi.clone()), (2, 1, vec![0.5; 3]));
//! let e = parse_xi_locations("xi.csv", "1,0.5,1.5,0\n").unwrap_err();
//! assert!(e.to_string().starts_with("xi.csv:1:"));
//! ```

use std::path::Path;

use crate::format_error::FormatError;

/// One location: its 1-based line, element identifier and 1–3 ξ in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct XiLocation {
    /// 1-based line of the file.
    pub line: usize,
    /// Element identifier (as in the EX file).
    pub element: u32,
    /// Element coordinates, each in [0, 1].
    pub xi: Vec<f64>,
}

/// Reads a locations file.
pub fn read_xi_locations(path: &Path) -> crate::Result<Vec<XiLocation>> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    parse_xi_locations(&path.display().to_string(), &text)
}

/// Parses a locations text; `name` is the file name used in errors.
pub fn parse_xi_locations(name: &str, text: &str) -> crate::Result<Vec<XiLocation>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let row = line.trim();
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        let bad = |m: String| FormatError::syntax(name, i + 1, m);
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        let Ok(element) = cells[0].parse::<u32>() else {
            if i == 0 {
                continue; // header
            }
            return Err(bad(format!("`{}` is not an element identifier", cells[0])));
        };
        let mut xi = Vec::new();
        for c in &cells[1..] {
            match c.parse::<f64>() {
                Ok(v) if (0.0..=1.0).contains(&v) => xi.push(v),
                Ok(v) if v.is_finite() => {
                    return Err(bad(format!(
                        "ξ = {v} is outside the element: each ξ must be in [0, 1]"
                    )));
                }
                _ => return Err(bad(format!("`{c}` is not a finite ξ value"))),
            }
        }
        if xi.is_empty() || xi.len() > 3 {
            return Err(bad("expected element_id and 1–3 ξ values".into()));
        }
        out.push(XiLocation {
            line: i + 1,
            element,
            xi,
        });
    }
    if out.is_empty() {
        return Err(FormatError::invalid(
            name,
            "no locations: expected rows element_id,xi1[,xi2[,xi3]]",
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_rows_are_refused_with_their_line() {
        for (text, line, what) in [
            ("e,x\n1,0.5\nq,0.5\n", 3, "not an element identifier"),
            ("1,-0.1,0.5,0.5\n", 1, "outside the element"),
            ("1,nan\n", 1, "not a finite"),
            ("1\n", 1, "1–3 ξ values"),
            ("1,0,0,0,0\n", 1, "1–3 ξ values"),
        ] {
            let e = parse_xi_locations("xi.csv", text).unwrap_err();
            assert_eq!(e.line(), Some(line), "{text}: {e}");
            assert!(e.to_string().contains(what), "{text}: {e}");
        }
        let e = parse_xi_locations("xi.csv", "element,xi1\n").unwrap_err();
        assert!(e.to_string().contains("no locations"), "{e}");
    }
}
