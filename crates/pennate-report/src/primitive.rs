//! The report of `pennate primitive calibrate` (issue 13 §3): the fitted
//! strain-energy curves of every subject on one axis (W11 along the fibre,
//! W22/W33 across it — thesis Fig. 6-6), measured against computed forces,
//! and `report.md` from `primitive.json`; [`write_primitive_report`] writes
//! all four files of a finished set of subject fits.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow};
use pennate_calib::primitive::{
    EnergyCurves, SubjectSummary, curve_strain_limit, energy_curves, mean_sd,
};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde_json::{Value, json};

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

/// The chart the two primitive plots draw on.
type Chart<'a> = ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A plot's frame: size, caption, axes and their labels.
struct Frame<'a> {
    size: (u32, u32),
    caption: &'a str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &'a str,
    y_desc: &'a str,
    y_label_area: u32,
}

/// The set-up both plots share: a white PNG with `frame`'s axes, `draw`'s
/// series, the legend in the upper left; written to a temporary name and
/// renamed, so a failed plot leaves no half-drawn file.
fn plot_png(path: &Path, frame: Frame, draw: impl FnOnce(&mut Chart) -> Result<()>) -> Result<()> {
    register_font();
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, frame.size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(frame.caption, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(frame.y_label_area)
            .build_cartesian_2d(frame.x, frame.y)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(frame.x_desc)
            .y_desc(frame.y_desc)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        draw(&mut chart)?;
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

/// strain_energy.png: W11 (solid, with markers) and W22/W33 (thin) against
/// strain, one colour per subject.
pub fn strain_energy_png(path: &Path, subjects: &[SubjectPlot]) -> Result<()> {
    let (x0, x1) = range(subjects.iter().flat_map(|s| s.strain.iter().copied()));
    let all_w = subjects
        .iter()
        .flat_map(|s| s.w11.iter().chain(s.w22).chain(s.w33).copied());
    let (_, y1) = range(all_w);
    let frame = Frame {
        size: (800, 500),
        caption: "Fitted strain energy (thesis Fig. 6-6)",
        x: x0.max(0.0)..x1,
        y: 0.0..y1,
        x_desc: "Green-Lagrange strain E",
        y_desc: "W (MPa = mJ/mm³)",
        y_label_area: 80,
    };
    plot_png(path, frame, |chart| {
        for (i, s) in subjects.iter().enumerate() {
            energy_series(chart, s, COLOURS[i % COLOURS.len()])?;
        }
        Ok(())
    })
}

/// One subject's W11 (thick, markers every fifth sample) and W22 / W33 (thin).
fn energy_series(chart: &mut Chart, s: &SubjectPlot, c: RGBColor) -> Result<()> {
    let pts = |w: &[f64]| -> Vec<(f64, f64)> {
        s.strain.iter().copied().zip(w.iter().copied()).collect()
    };
    let w11 = pts(s.w11);
    chart
        .draw_series(LineSeries::new(w11.clone(), c.stroke_width(3)))
        .map_err(err)?
        .label(format!("{} W11", s.name))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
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
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(1)));
    if !same {
        chart
            .draw_series(LineSeries::new(pts(s.w33), c.mix(0.5).stroke_width(1)))
            .map_err(err)?
            .label(format!("{} W33", s.name))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.mix(0.5).stroke_width(1))
            });
    }
    Ok(())
}

/// forces.png: computed against measured force per stage, one colour per
/// subject, and the line computed = measured.
pub fn forces_png(path: &Path, subjects: &[SubjectPlot]) -> Result<()> {
    let all = subjects
        .iter()
        .flat_map(|s| s.forces.iter().flat_map(|p| [p.0, p.1]));
    let (lo, hi) = range(all.chain([0.0]));
    let frame = Frame {
        size: (600, 600),
        caption: "Muscle force per stage",
        x: lo..hi,
        y: lo..hi,
        x_desc: "measured force (N)",
        y_desc: "computed force (N)",
        y_label_area: 60,
    };
    plot_png(path, frame, |chart| {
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
        Ok(())
    })
}

/// The files [`write_primitive_report`] writes, in this order.
pub const PRIMITIVE_FILES: [&str; 4] = [
    "primitive.json",
    "report.md",
    "strain_energy.png",
    "forces.png",
];

/// One subject's finished fit, as primitive.json reports it.
pub struct FittedSubject {
    /// The subject's name.
    pub name: String,
    /// The fitted parameter's name (e.g. `a11`).
    pub parameter: String,
    /// Its fitted value.
    pub value: f64,
    /// The value the data were made with, when known (a synthetic subject).
    pub true_value: Option<f64>,
    /// Stage forces, errors, standard errors and the fitted law.
    pub summary: SubjectSummary,
    /// The displacement field (host stage) of each stage, in stage order.
    pub stage_files: Vec<PathBuf>,
    /// Objective evaluations the fit took.
    pub evaluations: usize,
    /// Whether the optimiser converged.
    pub converged: bool,
    /// Why it stopped.
    pub reason: String,
    /// Seconds the fit took.
    pub seconds: f64,
}

/// The fitted laws' curves on one strain range (up to 0.8 of the smallest
/// pole, at most 0.3), 61 samples.
fn fitted_curves(fits: &[FittedSubject]) -> Vec<EnergyCurves> {
    let laws: Vec<&dyn pennate_mech::Law> = fits.iter().map(|f| &*f.summary.law).collect();
    let limit = curve_strain_limit(&laws, 0.3);
    laws.iter()
        .filter_map(|l| energy_curves(*l, limit, 61))
        .collect()
}

/// primitive.json, report.md, strain_energy.png and forces.png
/// ([`PRIMITIVE_FILES`]) into `dir`; `seconds` is the whole run's time.
/// Returns the JSON.
pub fn write_primitive_report(dir: &Path, fits: &[FittedSubject], seconds: f64) -> Result<Value> {
    let curves = fitted_curves(fits);
    let rms: Vec<f64> = fits
        .iter()
        .filter_map(|f| f.summary.rms_error_percent)
        .collect();
    let (mean, sd) = mean_sd(&rms).unzip();
    let subjects: Vec<Value> = fits
        .iter()
        .zip(&curves)
        .map(|(f, c)| subject_json(f, c))
        .collect();
    let report = json!({
        "parameter": fits.first().map(|f| f.parameter.clone()),
        "subjects": subjects,
        "error_percent": {"mean": mean, "sd": sd, "of": "each subject's RMS over its stages of 100 (computed - measured) / measured"},
        "strain_energy": {"strain": curves.first().map(|c| c.strain.clone()), "unit": "MPa", "strain_measure": "Green-Lagrange, one component at a time"},
        "files": PRIMITIVE_FILES,
        "units": {"force": "N", "energy": "MPa", "length": "mm"},
        "seconds": seconds,
    });
    let mut text = serde_json::to_string_pretty(&report)?;
    text.push('\n');
    std::fs::write(dir.join(PRIMITIVE_FILES[0]), text)?;
    std::fs::write(dir.join(PRIMITIVE_FILES[1]), primitive_markdown(&report))?;
    let forces: Vec<Vec<(f64, f64)>> = fits.iter().map(force_pairs).collect();
    let plots: Vec<SubjectPlot> = fits
        .iter()
        .zip(&curves)
        .zip(&forces)
        .map(|((f, c), forces)| SubjectPlot {
            name: &f.name,
            strain: &c.strain,
            w11: &c.w11,
            w22: &c.w22,
            w33: &c.w33,
            forces,
        })
        .collect();
    strain_energy_png(&dir.join(PRIMITIVE_FILES[2]), &plots)?;
    forces_png(&dir.join(PRIMITIVE_FILES[3]), &plots)?;
    Ok(report)
}

/// (measured, computed) force of each stage whose solve succeeded (N).
fn force_pairs(f: &FittedSubject) -> Vec<(f64, f64)> {
    (f.summary.stages.iter())
        .filter_map(|s| Some((s.measured_n, s.computed_n?)))
        .collect()
}

/// One subject's entry of primitive.json.
fn subject_json(f: &FittedSubject, c: &EnergyCurves) -> Value {
    let stages: Vec<Value> = f
        .summary
        .stages
        .iter()
        .zip(&f.stage_files)
        .map(|(s, file)| {
            json!({"name": s.name, "displacement_field": file, "measured_N": s.measured_n,
                   "computed_N": s.computed_n, "error_percent": s.error_percent()})
        })
        .collect();
    let se = f.summary.standard_errors.as_ref().map(|s| s[0]);
    json!({
        "name": f.name,
        "fitted": f.value,
        "standard_error": se,
        "true_value": f.true_value,
        "rms_error_percent": f.summary.rms_error_percent,
        "stages": stages,
        "law": (f.summary.law.parameters().into_iter())
            .map(|(k, v)| (k.to_string(), json!(v)))
            .collect::<serde_json::Map<_, _>>(),
        "w11": c.w11, "w22": c.w22, "w33": c.w33,
        "evaluations": f.evaluations,
        "converged": f.converged,
        "reason": f.reason,
        "seconds": f.seconds,
    })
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

/// The two pictures of a contracted whole muscle ([`principal_strain_pngs`]).
pub const PRINCIPAL_STRAIN_FILES: [&str; 2] = [
    "principal_tensile_strain.png",
    "principal_compressive_strain.png",
];

/// Pictures of a solved muscle (`deformed.exf` of `pennate solve`, with its
/// `principal_strain` field: three Green-strain eigenvalues, descending) into
/// `dir`: the largest (tensile) and the smallest (compressive) principal
/// strain on the deformed surface ([`PRINCIPAL_STRAIN_FILES`]; side view, the
/// diverging map of [`crate::render`], blue = compression). Returns each
/// picture's colour range ±max |E|.
pub fn principal_strain_pngs(region: &pennate_mesh::Region, dir: &Path) -> Result<[f64; 2]> {
    let field = region.field("principal_strain").ok_or_else(|| {
        anyhow!("the solved mesh has no `principal_strain` field (write it with `pennate solve`)")
    })?;
    if field.component_count() != 3 {
        return Err(anyhow!(
            "field `principal_strain` has {} components; expected the three principal strains",
            field.component_count()
        ));
    }
    let tensile = crate::render::surface_png(
        &dir.join(PRINCIPAL_STRAIN_FILES[0]),
        "Principal tensile strain (largest eigenvalue of E)",
        region,
        "principal_strain",
        0,
        "E1 (Green, tensile)",
    )?;
    let compressive = crate::render::surface_png(
        &dir.join(PRINCIPAL_STRAIN_FILES[1]),
        "Principal compressive strain (smallest eigenvalue of E)",
        region,
        "principal_strain",
        2,
        "E3 (Green, compressive)",
    )?;
    Ok([tensile, compressive])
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
