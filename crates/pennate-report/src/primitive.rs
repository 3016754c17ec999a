//! The report of `pennate primitive calibrate` (issue 13 §3): the fitted
//! strain-energy curves of every subject on one axis (W11 along the fibre,
//! W22/W33 across it — thesis Fig. 6-6), measured against computed forces,
//! and `report.md` from `primitive.json`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;
use serde_json::Value;

use crate::plots::{COLOURS, range, register_font};

/// One subject's curves and forces, as plotted.
pub struct SubjectPlot<'a> {
    /// Legend label.
    pub name: &'a str,
    /// Green–Lagrange strain samples.
    pub strain: &'a [f64],
    /// W(E11) at each strain (MPa).
    pub w11: &'a [f64],
    /// W(E22) (MPa).
    pub w22: &'a [f64],
    /// W(E33) (MPa); drawn only where it differs from W22.
    pub w33: &'a [f64],
    /// (measured, computed) force per stage (N); a failed stage is left out.
    pub forces: &'a [(f64, f64)],
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("{e}")
}

/// strain_energy.png: W11 (solid, with markers) and W22/W33 (thin) against
/// strain, one colour per subject.
pub fn strain_energy_png(path: &Path, subjects: &[SubjectPlot]) -> Result<()> {
    register_font();
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (x0, x1) = range(subjects.iter().flat_map(|s| s.strain.iter().copied()));
        let all_w = subjects
            .iter()
            .flat_map(|s| s.w11.iter().chain(s.w22).chain(s.w33).copied());
        let (_, y1) = range(all_w);
        let mut chart = ChartBuilder::on(&root)
            .caption("Fitted strain energy (thesis Fig. 6-6)", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(x0.max(0.0)..x1, 0.0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("Green-Lagrange strain E")
            .y_desc("W (MPa = mJ/mm³)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for (i, s) in subjects.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let pts = |w: &[f64]| -> Vec<(f64, f64)> {
                s.strain.iter().copied().zip(w.iter().copied()).collect()
            };
            let w11 = pts(s.w11);
            chart
                .draw_series(LineSeries::new(w11.clone(), c.stroke_width(3)))
                .map_err(err)?
                .label(format!("{} W11", s.name))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                });
            chart
                .draw_series(
                    w11.iter()
                        .step_by(5)
                        .map(|p| Circle::new(*p, 3, c.filled())),
                )
                .map_err(err)?;
            let same = s.w22 == s.w33;
            let label = if same { "W22 = W33" } else { "W22" };
            chart
                .draw_series(LineSeries::new(pts(s.w22), c.stroke_width(1)))
                .map_err(err)?
                .label(format!("{} {label}", s.name))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(1))
                });
            if !same {
                chart
                    .draw_series(LineSeries::new(pts(s.w33), c.mix(0.5).stroke_width(1)))
                    .map_err(err)?
                    .label(format!("{} W33", s.name))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.mix(0.5).stroke_width(1))
                    });
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// forces.png: computed against measured force per stage, one colour per
/// subject, and the line computed = measured.
pub fn forces_png(path: &Path, subjects: &[SubjectPlot]) -> Result<()> {
    register_font();
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (600, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let all = subjects
            .iter()
            .flat_map(|s| s.forces.iter().flat_map(|p| [p.0, p.1]));
        let (lo, hi) = range(all.chain([0.0]));
        let mut chart = ChartBuilder::on(&root)
            .caption("Muscle force per stage", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("measured force (N)")
            .y_desc("computed force (N)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.mix(0.4)))
            .map_err(err)?
            .label("computed = measured")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.4)));
        for (i, s) in subjects.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(s.forces.iter().map(|p| Circle::new(*p, 5, c.filled())))
                .map_err(err)?
                .label(s.name)
                .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.4}"),
        None => "—".into(),
    }
}

/// report.md of a `primitive.json` (docs/calibration-file.md lists its keys).
pub fn primitive_markdown(j: &Value) -> String {
    let p = j["parameter"].as_str().unwrap_or("a11");
    let mut md = format!(
        "# Primitive force calibration\n\n{p} fitted per subject to the muscle force at each \
         host stage (relative force residuals).\n\n| subject | {p} | standard error | true {p} | \
         fitted − true % | RMS force error % | evaluations |\n|---|---|---|---|---|---|---|\n"
    );
    let subjects = j["subjects"].as_array().cloned().unwrap_or_default();
    for s in &subjects {
        let off = match (s["fitted"].as_f64(), s["true_value"].as_f64()) {
            (Some(f), Some(t)) if t != 0.0 => Value::from(100.0 * (f - t) / t.abs()),
            _ => Value::Null,
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            s["name"].as_str().unwrap_or(""),
            num(&s["fitted"]),
            num(&s["standard_error"]),
            num(&s["true_value"]),
            num(&off),
            num(&s["rms_error_percent"]),
            s["evaluations"]
        );
    }
    let e = &j["error_percent"];
    let _ = writeln!(
        md,
        "\nForce error across subjects (mean ± SD of each subject's RMS): {} ± {} %.\n",
        num(&e["mean"]),
        num(&e["sd"])
    );
    md.push_str("## Per stage\n\n| subject | stage | measured N | computed N | error % |\n|---|---|---|---|---|\n");
    for s in &subjects {
        for st in s["stages"].as_array().into_iter().flatten() {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                s["name"].as_str().unwrap_or(""),
                st["name"].as_str().unwrap_or(""),
                num(&st["measured_N"]),
                num(&st["computed_N"]),
                num(&st["error_percent"])
            );
        }
    }
    md.push_str("\n![strain energy](strain_energy.png)\n\n![forces](forces.png)\n");
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plots_are_written_and_the_table_lists_every_subject() {
        let d = tempfile::tempdir().unwrap();
        let strain: Vec<f64> = (0..11).map(|i| 0.03 * i as f64).collect();
        let w: Vec<f64> = strain.iter().map(|e| 0.1 * e * e / (0.6 - e)).collect();
        let w2: Vec<f64> = strain.iter().map(|e| 0.01 * e * e / (0.8 - e)).collect();
        let forces = [(1.5, 1.49), (4.1, 4.12)];
        let s = SubjectPlot {
            name: "subject 1",
            strain: &strain,
            w11: &w,
            w22: &w2,
            w33: &w2,
            forces: &forces,
        };
        strain_energy_png(&d.path().join("w.png"), &[s]).unwrap();
        let s = SubjectPlot {
            name: "subject 1",
            strain: &strain,
            w11: &w,
            w22: &w2,
            w33: &w,
            forces: &forces,
        };
        forces_png(&d.path().join("f.png"), &[s]).unwrap();
        for f in ["w.png", "f.png"] {
            let bytes = std::fs::read(d.path().join(f)).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{f}");
        }
        let j = serde_json::json!({"parameter": "a11", "subjects": [
            {"name": "S1", "fitted": 0.6, "standard_error": 0.01, "true_value": null,
             "rms_error_percent": 0.5, "evaluations": 9,
             "stages": [{"name": "stage 1", "measured_N": 1.5, "computed_N": 1.49, "error_percent": -0.67}]}],
            "error_percent": {"mean": 0.5, "sd": 0.0}});
        let md = primitive_markdown(&j);
        assert!(
            md.contains("| S1 | 0.6000 | 0.0100 | — | — | 0.5000 | 9 |"),
            "{md}"
        );
        assert!(
            md.contains("| S1 | stage 1 | 1.5000 | 1.4900 | -0.6700 |"),
            "{md}"
        );
    }
}
