//! The calibration's tables as a person reads them: `positions.md` (the
//! thesis's Table 5-4 per position, with force histories), `sensitivity.md`
//! (Table 5-5), and the intervals and identifiability as printed after a
//! calibration. The numbers come from `pennate-calib`; this module only
//! formats them (the CLI writes the files, the run report embeds them).

use pennate_calib::{ChangeScale, Evaluation, Identifiability, Interval, SensitivityTable};

/// The per-position table (thesis Table 5-4 style) as Markdown.
pub fn positions_markdown(ev: &Evaluation) -> String {
    let mut s = String::from(
        "| position | points | RMS (mm) | max (mm) | force simulated (N) | force measured (N) | force error (%) | solved |\n|---|---|---|---|---|---|---|---|\n",
    );
    let f = |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "–".into());
    let g = |v: Option<f64>| v.map(significant).unwrap_or_else(|| "–".into());
    for p in &ev.positions {
        // a position with a force history and no static force shows the
        // history's entry of largest measured |force|, marked †
        let peak = p
            .history
            .iter()
            .max_by(|a, b| a.measured.abs().total_cmp(&b.measured.abs()));
        let (sim, meas, mark) = match (p.force_simulated, p.force_measured, peak) {
            (None, None, Some(h)) => (Some(h.simulated), Some(h.measured), " †"),
            (a, b, _) => (a, b, ""),
        };
        let err = match (sim, meas) {
            (Some(a), Some(b)) => Some(100.0 * (a - b) / b),
            _ => None,
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {}{mark} | {}{mark} | {}{mark} | {} |\n",
            p.name,
            p.points,
            g(p.rms_mm),
            g(p.max_mm),
            f(sim, 4),
            f(meas, 4),
            f(err, 2),
            if p.converged { "yes" } else { "no" }
        ));
    }
    if let Some(r) = ev.surface_rms() {
        s.push_str(&format!("\nCombined surface RMS: {} mm\n", significant(r)));
    }
    s.push_str(&history_markdown(ev));
    s
}

/// The force histories' entries (simulated, measured, error), when any
/// position has one; empty otherwise.
fn history_markdown(ev: &Evaluation) -> String {
    if ev.positions.iter().all(|p| p.history.is_empty()) {
        return String::new();
    }
    let mut s = String::from(
        "\n† force history: the entry of largest measured |force|. Every entry \
         (`force_history[entry]` of the calibration file):\n\n\
         | position | entry | force simulated (N) | force measured (N) | error (N) |\n|---|---|---|---|---|\n",
    );
    for p in &ev.positions {
        for h in &p.history {
            s.push_str(&format!(
                "| {} | {} | {:.4} | {:.4} | {:.4} |\n",
                p.name,
                h.entry,
                h.simulated,
                h.measured,
                h.simulated - h.measured
            ));
        }
    }
    s
}

/// Four significant digits: fixed notation from 0.001 to 99999, else
/// scientific (a good fit's RMS of 2.3e-7 mm must not read 0.000).
pub fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// The identifiability for the terminal: eigenvalues with their eigenvectors,
/// the collinearity index and the correlations.
pub fn identifiability_text(id: &Identifiability) -> String {
    let mut s = String::from(
        "identifiability (eigenvalues of the scaled JᵀJ, weakest first; a combination is not determined below 0.01, collinearity index above 10):\n",
    );
    for (l, v) in id.eigenvalues.iter().zip(&id.eigenvectors) {
        let parts: Vec<String> = id
            .names
            .iter()
            .zip(v)
            .map(|(n, c)| format!("{c:+.3} {n}"))
            .collect();
        s.push_str(&format!("  {:.4e}  along {}\n", l, parts.join(" ")));
    }
    s.push_str(&format!(
        "  collinearity index {}\n",
        significant(id.collinearity_index)
    ));
    if let Some(c) = &id.correlation {
        for a in 0..c.nrows() {
            for b in a + 1..c.ncols() {
                s.push_str(&format!(
                    "  correlation {}–{}: {:.5}\n",
                    id.names[a],
                    id.names[b],
                    c[(a, b)]
                ));
            }
        }
    }
    s
}

/// The intervals for the terminal, with their level.
pub fn intervals_text(intervals: &[Interval]) -> String {
    let Some(first) = intervals.first() else {
        return String::new();
    };
    let mut s = format!(
        "{:.0} % confidence intervals (linearised θ ± t·SE; profile likelihood, the others re-optimised):\n",
        100.0 * first.level
    );
    let end = |v: Option<f64>, side: &str| {
        v.map(significant)
            .unwrap_or_else(|| format!("beyond the {side} bound"))
    };
    for i in intervals {
        let lin = i
            .linearised
            .map(|[a, b]| format!("[{}, {}]", significant(a), significant(b)))
            .unwrap_or_else(|| "–".into());
        let prof = i
            .profile
            .map(|[a, b]| format!("[{}, {}]", end(a, "lower"), end(b, "upper")))
            .unwrap_or_else(|| "–".into());
        s.push_str(&format!("  {}: linearised {lin}, profile {prof}\n", i.name));
        for n in &i.notes {
            s.push_str(&format!("    ({n})\n"));
        }
    }
    s
}

/// The sensitivity table as Markdown: relative changes (%) as the thesis's
/// Table 5-5, or absolute ones at an exact optimum (see `SensitivityTable`).
pub fn sensitivity_markdown(table: &SensitivityTable, delta: f64) -> String {
    let absolute = table.changes == ChangeScale::Absolute;
    let (unit, local) = if absolute {
        (" (absolute)", "local (omitted)")
    } else {
        ("", "local (θ/f)∂f/∂θ")
    };
    let mut s = format!(
        "| parameter | value | objective −{p:.0} % | objective | objective +{p:.0} % | change −{p:.0} %{unit} | change +{p:.0} %{unit} | {local} |\n|---|---|---|---|---|---|---|---|\n",
        p = 100.0 * delta
    );
    for r in &table.rows {
        let (cm, cp, l) = if absolute {
            (
                format!("{:+.4e}", r.change_minus),
                format!("{:+.4e}", r.change_plus),
                "–".to_string(),
            )
        } else {
            (
                format!("{:+.1} %", r.change_minus_percent),
                format!("{:+.1} %", r.change_plus_percent),
                format!("{:.3}", r.normalised),
            )
        };
        s.push_str(&format!(
            "| {} | {:.5} | {:.4e} | {:.4e} | {:.4e} | {cm} | {cp} | {l} |\n",
            r.name, r.value, r.minus, r.base, r.plus
        ));
    }
    for w in &table.warnings {
        s.push_str(&format!("\nWarning: {w}\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_significant_digits_switch_to_scientific_outside_the_fixed_range() {
        assert_eq!(significant(0.0), "0");
        assert_eq!(significant(1.23456), "1.235");
        assert_eq!(significant(-12.3456), "-12.35");
        assert_eq!(significant(0.0012345), "0.001234");
        assert_eq!(significant(2.3e-7), "2.300e-7");
        assert_eq!(significant(123456.0), "1.235e5");
        assert_eq!(significant(f64::NAN), "NaN");
    }

    #[test]
    fn an_empty_evaluation_has_the_header_only() {
        let ev = Evaluation {
            residuals: vec![],
            cost: 0.0,
            failures: 0,
            positions: vec![],
        };
        let md = positions_markdown(&ev);
        assert_eq!(md.lines().count(), 2, "{md}");
        assert!(md.starts_with("| position | points | RMS (mm) |"));
        assert!(!md.contains('†'));
    }
}
