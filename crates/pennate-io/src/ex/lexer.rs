//! A byte cursor over an EX file with the scanning primitives Zinc's reader is
//! built from (whitespace-tolerant literals, integers, reals, rest of line), each
//! failing with the file, the 1-based line and what was expected.
//!
//! Written by hand because the EX grammar is token-driven but partly line-based
//! (value label and scale factor index lists run to the end of their line), which
//! no general-purpose parser crate expresses more clearly than these few functions.

use crate::format_error::FormatError;

pub(crate) type Result<T> = std::result::Result<T, FormatError>;

pub(crate) struct Cursor<'a> {
    file: &'a str,
    text: &'a [u8],
    pos: usize,
    /// Byte offsets of line starts, for turning positions into line numbers.
    line_starts: Vec<usize>,
}

fn is_ws(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | b'\n' | b'\x0b' | b'\x0c')
}

impl<'a> Cursor<'a> {
    pub fn new(file: &'a str, text: &'a [u8]) -> Cursor<'a> {
        let mut line_starts = vec![0];
        for (i, &c) in text.iter().enumerate() {
            if c == b'\n' {
                line_starts.push(i + 1);
            }
        }
        Cursor {
            file,
            text,
            pos: 0,
            line_starts,
        }
    }

    /// 1-based line of byte offset `pos`.
    pub fn line_of(&self, pos: usize) -> usize {
        self.line_starts.partition_point(|&s| s <= pos)
    }

    /// 1-based line of the next non-blank character (where a reader looks next).
    pub fn line(&self) -> usize {
        let mut p = self.pos;
        while p < self.text.len() && is_ws(self.text[p]) {
            p += 1;
        }
        self.line_of(p.min(self.text.len().saturating_sub(1)))
    }

    pub fn peek(&self) -> Option<u8> {
        self.text.get(self.pos).copied()
    }

    pub fn bump(&mut self) -> Option<u8> {
        let c = self.peek()?;
        self.pos += 1;
        Some(c)
    }

    /// Skips all whitespace including line ends.
    pub fn skip_ws(&mut self) {
        while let Some(c) = self.peek() {
            if !is_ws(c) {
                break;
            }
            self.pos += 1;
        }
    }

    /// Skips spaces and tabs only.
    pub fn skip_blanks(&mut self) {
        while let Some(b' ' | b'\t') = self.peek() {
            self.pos += 1;
        }
    }

    /// A short description of the text at the cursor for "found …" messages.
    pub fn found(&self) -> String {
        let mut p = self.pos;
        while p < self.text.len() && is_ws(self.text[p]) && self.text[p] != b'\n' {
            p += 1;
        }
        if p >= self.text.len() {
            return "end of file".to_string();
        }
        if self.text[p] == b'\n' || self.text[p] == b'\r' {
            return "end of line".to_string();
        }
        let mut e = p;
        while e < self.text.len() && !is_ws(self.text[e]) && e - p < 40 {
            e += 1;
        }
        format!("`{}`", String::from_utf8_lossy(&self.text[p..e]))
    }

    /// An error at the next non-blank character.
    pub fn err(&self, message: impl Into<String>) -> FormatError {
        FormatError::syntax(self.file, self.line(), message)
    }

    /// An error at a given line.
    pub fn err_at(&self, line: usize, message: impl Into<String>) -> FormatError {
        FormatError::syntax(self.file, line, message)
    }

    /// "expected X, found Y" at the cursor.
    pub fn expected(&self, what: &str) -> FormatError {
        self.err(format!("expected {what}, found {}", self.found()))
    }

    /// Matches `pattern` scanf-style: a space in the pattern matches any run of
    /// whitespace (possibly empty, line ends included), other characters match
    /// exactly. On failure the cursor is left where it was.
    pub fn try_literal(&mut self, pattern: &str) -> bool {
        let start = self.pos;
        for &pc in pattern.as_bytes() {
            if pc == b' ' {
                self.skip_ws();
            } else if self.peek() == Some(pc) {
                self.pos += 1;
            } else {
                self.pos = start;
                return false;
            }
        }
        true
    }

    /// As [`try_literal`](Self::try_literal), failing with "expected `pattern`".
    pub fn literal(&mut self, pattern: &str) -> Result<()> {
        if self.try_literal(pattern) {
            Ok(())
        } else {
            let shown = pattern.trim();
            Err(self.expected(&format!("`{shown}`")))
        }
    }

    /// An integer after optional whitespace (line ends included).
    pub fn int(&mut self, what: &str) -> Result<i64> {
        self.skip_ws();
        let start = self.pos;
        if let Some(b'+' | b'-') = self.peek() {
            self.pos += 1;
        }
        let digits = self.pos;
        while let Some(b'0'..=b'9') = self.peek() {
            self.pos += 1;
        }
        if self.pos == digits {
            self.pos = start;
            return Err(self.expected(what));
        }
        let s = std::str::from_utf8(&self.text[start..self.pos]).unwrap_or("");
        match s.parse::<i64>() {
            Ok(v) if v.abs() <= i32::MAX as i64 => Ok(v),
            _ => {
                self.pos = start;
                Err(self.err(format!("{what} `{s}` is out of range")))
            }
        }
    }

    /// A non-negative integer that fits the EX identifier range.
    pub fn count(&mut self, what: &str) -> Result<usize> {
        let line = self.line();
        let v = self.int(what)?;
        if v < 0 {
            return Err(self.err_at(line, format!("{what} must not be negative, found {v}")));
        }
        Ok(v as usize)
    }

    /// A finite real number after optional whitespace. `nan` and `inf` are errors.
    pub fn real(&mut self, what: &str) -> Result<f64> {
        self.skip_ws();
        let start = self.pos;
        while let Some(c) = self.peek() {
            if c.is_ascii_alphanumeric() || matches!(c, b'+' | b'-' | b'.') {
                self.pos += 1;
            } else {
                break;
            }
        }
        let s = std::str::from_utf8(&self.text[start..self.pos]).unwrap_or("");
        let line = self.line_of(start.min(self.text.len().saturating_sub(1)));
        let plain = !s.is_empty()
            && s.bytes()
                .all(|c| c.is_ascii_digit() || matches!(c, b'+' | b'-' | b'.' | b'e' | b'E'));
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() && plain => Ok(v),
            Ok(_) if plain => Err(self.err_at(
                line,
                format!("{what} `{s}` is out of the range of double precision"),
            )),
            Ok(_) => Err(self.err_at(
                line,
                format!("{what} is `{s}`: NaN and infinite values are not allowed"),
            )),
            Err(_) => {
                self.pos = start;
                Err(self.expected(what))
            }
        }
    }

    /// The rest of the current line (without the line end), consuming the line end.
    pub fn rest_of_line(&mut self) -> &'a str {
        let start = self.pos;
        while let Some(c) = self.peek() {
            if c == b'\n' || c == b'\r' {
                break;
            }
            self.pos += 1;
        }
        let s = &self.text[start..self.pos];
        if self.peek() == Some(b'\r') {
            self.pos += 1;
        }
        if self.peek() == Some(b'\n') {
            self.pos += 1;
        }
        std::str::from_utf8(s).unwrap_or("\u{fffd}")
    }

    /// Text up to (not including) the first of `stops` or a line end, on the
    /// current line.
    pub fn until_in_line(&mut self, stops: &[u8]) -> &'a str {
        let start = self.pos;
        while let Some(c) = self.peek() {
            if c == b'\n' || c == b'\r' || stops.contains(&c) {
                break;
            }
            self.pos += 1;
        }
        std::str::from_utf8(&self.text[start..self.pos]).unwrap_or("\u{fffd}")
    }

    /// Zinc's string token: after whitespace, either a quoted string (single or
    /// double quotes, backslash escapes) or a run of characters other than
    /// whitespace and `stops`.
    pub fn string_token(&mut self, stops: &[u8], what: &str) -> Result<String> {
        self.skip_ws();
        match self.peek() {
            Some(q @ (b'"' | b'\'')) => {
                let line = self.line();
                self.pos += 1;
                let mut out = Vec::new();
                loop {
                    match self.bump() {
                        None => {
                            return Err(self.err_at(line, format!("missing end quote on {what}")));
                        }
                        Some(b'\\') => match self.bump() {
                            Some(b'n') => out.push(b'\n'),
                            Some(b't') => out.push(b'\t'),
                            Some(b'r') => out.push(b'\r'),
                            Some(c) => out.push(c),
                            None => {
                                return Err(
                                    self.err_at(line, format!("missing end quote on {what}"))
                                );
                            }
                        },
                        Some(c) if c == q => break,
                        Some(c) => out.push(c),
                    }
                }
                Ok(String::from_utf8_lossy(&out).into_owned())
            }
            _ => {
                let start = self.pos;
                while let Some(c) = self.peek() {
                    if is_ws(c) || stops.contains(&c) {
                        break;
                    }
                    self.pos += 1;
                }
                if self.pos == start {
                    return Err(self.expected(what));
                }
                Ok(String::from_utf8_lossy(&self.text[start..self.pos]).into_owned())
            }
        }
    }

    /// Comma-separated `key=value` pairs to the end of the line (Zinc's
    /// `readKeyValueMap`). With `leading_comma`, pairs must each be introduced by a
    /// comma; without, the first pair follows directly. The line end is consumed.
    pub fn key_values(&mut self, leading_comma: bool) -> Result<Vec<(String, String)>> {
        let mut out = Vec::new();
        let mut need_comma = leading_comma;
        loop {
            self.skip_blanks();
            match self.peek() {
                None => break,
                Some(b'\n' | b'\r') => {
                    self.rest_of_line();
                    break;
                }
                _ => {}
            }
            if need_comma {
                if self.peek() != Some(b',') {
                    return Err(self.err(format!(
                        "unexpected text {} where only `, key=value` pairs may follow",
                        self.found()
                    )));
                }
                self.pos += 1;
            }
            let key_line = self.line();
            let key = self.until_in_line(b"=").trim().to_string();
            if self.peek() != Some(b'=') {
                if !need_comma && key.is_empty() {
                    self.rest_of_line();
                    break;
                }
                return Err(self.err_at(
                    key_line,
                    format!("unexpected text `{key}` where only `key=value` pairs may follow"),
                ));
            }
            self.pos += 1;
            if key.is_empty() {
                return Err(self.err_at(key_line, "missing key before `=`"));
            }
            let value = self.string_token(b",;=", &format!("value of `{key}`"))?;
            if out.iter().any(|(k, _)| *k == key) {
                return Err(self.err_at(key_line, format!("key `{key}` given twice")));
            }
            out.push((key, value));
            need_comma = true;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_ints_reals_and_lines() {
        let mut c = Cursor::new("t.exf", b"Shape.  Dimension=3\n #Nodes= 8\n 1.5e+01 -2 nan");
        assert!(c.try_literal("Shape. Dimension="));
        assert_eq!(c.int("dimension").unwrap(), 3);
        c.literal(" #Nodes=").unwrap();
        assert_eq!(c.count("nodes").unwrap(), 8);
        assert_eq!(c.line(), 3);
        assert_eq!(c.real("value").unwrap(), 15.0);
        assert_eq!(c.real("value").unwrap(), -2.0);
        let e = c.real("value").unwrap_err().to_string();
        assert!(e.starts_with("t.exf:3: value is `nan`"), "{e}");
    }

    #[test]
    fn key_values_and_quoted_strings() {
        let mut c = Cursor::new(
            "t",
            b", #Scale factors=1, identifiers=\"global_general(1)\"\nnext",
        );
        let kv = c.key_values(true).unwrap();
        assert_eq!(kv[0], ("#Scale factors".into(), "1".into()));
        assert_eq!(kv[1], ("identifiers".into(), "global_general(1)".into()));
        assert_eq!(c.rest_of_line(), "next");
        let mut c = Cursor::new("t", b" scale factor set=scaling1\n");
        let kv = c.key_values(false).unwrap();
        assert_eq!(kv, vec![("scale factor set".into(), "scaling1".into())]);
        let mut c = Cursor::new("t", b" junk here\n");
        assert!(c.key_values(false).is_err());
    }
}
