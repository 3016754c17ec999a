//! Time series of solved states: the ParaView collection file (`.pvd`) that
//! lists one VTU file per time, and the restart state file of a quasi-static
//! sequence.
//!
//! # `series.pvd`
//!
//! The VTK collection format ParaView opens as one time series (VTK file
//! formats, "ParaView Data (PVD)"):
//!
//! ```xml
//! <?xml version="1.0"?>
//! <VTKFile type="Collection" version="0.1" byte_order="LittleEndian">
//!   <Collection>
//!     <DataSet timestep="0" group="" part="0" file="state_0000.vtu"/>
//!     <DataSet timestep="0.05" group="" part="0" file="state_0001.vtu"/>
//!   </Collection>
//! </VTKFile>
//! ```
//!
//! File names are relative to the `.pvd`'s folder; times in seconds.
//!
//! # State files (`state_NNNN.state`)
//!
//! Every unknown of one solved state, exactly, so that a sequence restarted
//! from it continues as the unbroken run did: a text file of `key value` header
//! lines, then the geometry parameters and the pressure unknowns one per line,
//! each written as the shortest decimal that reads back to the same f64:
//!
//! ```text
//! pennate-state 1
//! index 3
//! time 0.15
//! load 1
//! activation 0.6766764161830635
//! x 2
//! 0.0125
//! 10.000000000000002
//! p 1
//! -0.0031
//! ```
//!
//! `index` is the state's place in its sequence (0-based), `time` in seconds,
//! `load` and `activation` the level it was solved at (load fraction,
//! activation factor), `x` the count and values of the current geometry's
//! nodal parameters (mm; the order of the mesh's coordinate field) and `p` the
//! pressure unknowns (MPa).
//!
//! # `probes.csv`
//!
//! One row per solved state: its index, time (s), load fraction and
//! activation, then three columns per probe of the problem file, in order —
//! the deformed position of a point probe (mm) or the reaction force on a
//! face group (N), each written `%.9e`:
//!
//! ```text
//! step,time_s,load,activation,probe1_x_mm,probe1_y_mm,probe1_z_mm,probe2_fx_N,probe2_fy_N,probe2_fz_N
//! 0,0,1,0,1.000000000e1,5.000000000e-1,1.000000000e0,-1.250000000e-2,0.000000000e0,0.000000000e0
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::format_error::FormatError;

type Result<T> = std::result::Result<T, FormatError>;

/// What a probe records in `probes.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProbeKind {
    /// The deformed position of a point (mm).
    Point,
    /// The reaction force on a face group (N).
    Reaction,
}

/// The column names of `probes.csv` (module docs) for probes of these kinds.
pub fn probe_csv_columns(kinds: &[ProbeKind]) -> Vec<String> {
    let mut c: Vec<String> = ["step", "time_s", "load", "activation"]
        .map(String::from)
        .to_vec();
    for (i, k) in kinds.iter().enumerate() {
        let n = i + 1;
        match k {
            ProbeKind::Point => c.extend(["x", "y", "z"].map(|a| format!("probe{n}_{a}_mm"))),
            ProbeKind::Reaction => c.extend(["fx", "fy", "fz"].map(|a| format!("probe{n}_{a}_N"))),
        }
    }
    c
}

/// One row of `probes.csv`: state `step` at `time` (s), its load fraction and
/// activation, and each probe's three values (mm or N).
pub fn probe_csv_row(
    step: usize,
    time: f64,
    load: f64,
    activation: f64,
    values: &[[f64; 3]],
) -> Vec<String> {
    let mut row = vec![
        step.to_string(),
        time.to_string(),
        load.to_string(),
        activation.to_string(),
    ];
    for x in values {
        row.extend(x.iter().map(|c| format!("{c:.9e}")));
    }
    row
}

/// The `.pvd` text of a series: (time s, VTU file name relative to the `.pvd`).
pub fn pvd_text(entries: &[(f64, String)]) -> String {
    let mut out = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        let f = file
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('"', "&quot;");
        let _ = writeln!(
            out,
            "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>"
        );
    }
    out.push_str("  </Collection>\n</VTKFile>\n");
    out
}

/// Writes a `.pvd` collection (atomically).
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<()> {
    let text = pvd_text(entries);
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))
}

/// One solved state of a sequence, as a state file holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct StateFile {
    /// Place in the sequence (0-based).
    pub index: usize,
    /// Time (s).
    pub time: f64,
    /// Load fraction the state was solved at.
    pub load: f64,
    /// Activation factor the state was solved at.
    pub activation: f64,
    /// Current geometry parameters (mm).
    pub x: Vec<f64>,
    /// Pressure unknowns (MPa).
    pub p: Vec<f64>,
}

impl StateFile {
    /// The file's text (Rust's `{}` of an f64 is the shortest decimal that
    /// parses back to it, so the values survive exactly).
    pub fn text(&self) -> String {
        let mut s = String::with_capacity(24 * (self.x.len() + self.p.len()) + 100);
        let _ = writeln!(s, "pennate-state 1");
        let _ = writeln!(s, "index {}", self.index);
        let _ = writeln!(s, "time {}", self.time);
        let _ = writeln!(s, "load {}", self.load);
        let _ = writeln!(s, "activation {}", self.activation);
        for (key, v) in [("x", &self.x), ("p", &self.p)] {
            let _ = writeln!(s, "{key} {}", v.len());
            for x in v.iter() {
                let _ = writeln!(s, "{x}");
            }
        }
        s
    }

    /// Writes the state (atomically).
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = self.text();
        write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))
    }

    /// Reads a state file; errors name the file and line.
    pub fn read(path: &Path) -> Result<StateFile> {
        let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
        StateFile::parse(&path.display().to_string(), &text)
    }

    /// Parses state-file text (`name` for messages).
    pub fn parse(name: &str, text: &str) -> Result<StateFile> {
        let mut r = Lines {
            name,
            lines: text.lines().enumerate(),
        };
        let (l, head) = r.next("the header")?;
        if head != "pennate-state 1" {
            return Err(FormatError::syntax(
                name,
                l,
                format!("expected `pennate-state 1`, found `{head}` (not a pennate state file)"),
            ));
        }
        let (li, iv) = r.keyed("index")?;
        let index = iv
            .parse::<usize>()
            .map_err(|_| FormatError::syntax(name, li, format!("index `{iv}` is not a count")))?;
        let time = r.number("time")?;
        let load = r.number("load")?;
        let activation = r.number("activation")?;
        let x = r.values("x")?;
        let p = r.values("p")?;
        Ok(StateFile {
            index,
            time,
            load,
            activation,
            x,
            p,
        })
    }
}

/// The lines of a state file, numbered from 1.
struct Lines<'a> {
    name: &'a str,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
}

impl<'a> Lines<'a> {
    fn next(&mut self, what: &str) -> Result<(usize, &'a str)> {
        self.lines
            .next()
            .map(|(i, l)| (i + 1, l.trim()))
            .ok_or_else(|| FormatError::invalid(self.name, format!("the file ends before {what}")))
    }

    fn keyed(&mut self, key: &str) -> Result<(usize, &'a str)> {
        let (l, line) = self.next(&format!("`{key}`"))?;
        match line.split_once(' ') {
            Some((k, v)) if k == key => Ok((l, v.trim())),
            _ => Err(FormatError::syntax(
                self.name,
                l,
                format!("expected `{key} …`, found `{line}`"),
            )),
        }
    }

    fn parse_number(&self, l: usize, s: &str) -> Result<f64> {
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(FormatError::syntax(
                self.name,
                l,
                format!("`{s}` is not a finite number"),
            )),
        }
    }

    fn number(&mut self, key: &str) -> Result<f64> {
        let (l, v) = self.keyed(key)?;
        self.parse_number(l, v)
    }

    fn values(&mut self, key: &str) -> Result<Vec<f64>> {
        let (l, n) = self.keyed(key)?;
        let n: usize = n.parse().map_err(|_| {
            FormatError::syntax(self.name, l, format!("`{key} {n}`: expected a count"))
        })?;
        let mut v = Vec::with_capacity(n.min(1 << 24));
        for _ in 0..n {
            let (l, s) = self.next(&format!("the {n} values of `{key}`"))?;
            v.push(self.parse_number(l, s)?);
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The module docs' example rows, exactly.
    #[test]
    fn probe_rows_and_columns_are_as_documented() {
        let cols = probe_csv_columns(&[ProbeKind::Point, ProbeKind::Reaction]);
        assert_eq!(
            cols.join(","),
            "step,time_s,load,activation,probe1_x_mm,probe1_y_mm,probe1_z_mm,probe2_fx_N,probe2_fy_N,probe2_fz_N"
        );
        let row = probe_csv_row(0, 0.0, 1.0, 0.0, &[[10.0, 0.5, 1.0], [-0.0125, 0.0, 0.0]]);
        assert_eq!(
            row.join(","),
            "0,0,1,0,1.000000000e1,5.000000000e-1,1.000000000e0,-1.250000000e-2,0.000000000e0,0.000000000e0"
        );
    }

    #[test]
    fn a_state_reads_back_bit_for_bit() {
        let s = StateFile {
            index: 3,
            time: 0.15,
            load: 1.0,
            activation: (1.0f64 / 3.0).exp(),
            x: vec![0.1 + 0.2, 1e-300, -7.123456789012345e10, 10.000000000000002],
            p: vec![-0.0031, 5e-324],
        };
        let back = StateFile::parse("s", &s.text()).unwrap();
        assert_eq!(back, s);
        for (a, b) in back.x.iter().zip(&s.x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn broken_state_files_name_the_line() {
        let s = StateFile {
            index: 0,
            time: 0.0,
            load: 1.0,
            activation: 0.0,
            x: vec![1.0, 2.0],
            p: vec![],
        }
        .text();
        let cut = s.replace("2\np 0", "");
        let e = StateFile::parse("s.state", &cut).unwrap_err().to_string();
        assert!(e.contains("s.state"), "{e}");
        let e = StateFile::parse("s.state", &s.replace("\n2\n", "\nnope\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.state:8") && e.contains("nope"), "{e}");
        assert!(StateFile::parse("a", "EX Version: 3\n").is_err());
    }

    #[test]
    fn pvd_lists_the_files_with_their_times() {
        let t = pvd_text(&[
            (0.0, "state_0000.vtu".into()),
            (0.05, "state_0001.vtu".into()),
        ]);
        assert!(t.contains("timestep=\"0.05\" group=\"\" part=\"0\" file=\"state_0001.vtu\""));
        assert!(t.starts_with("<?xml") && t.ends_with("</VTKFile>\n"));
    }
}
