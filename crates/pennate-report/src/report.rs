//! The readable report of a whole-chain run: `report.md` and `report.html` with the
//! tables (surface fit, fibre angle errors, calibration per position, sensitivity,
//! stage times), the plots (calibration convergence, force vs insertion
//! displacement, FA histogram, fibre strain along the muscle) and links to the
//! VTU/EX files to open in ParaView or CMGUI.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::Value;

use crate::plots::{Series, histogram, line_chart};
use pennate_fit::field_compare::{ReferenceFibres, angles_to_reference};
use pennate_math::Summary;
use pennate_project::CalibrationFile;
use pennate_project::subject::TruthSpec;

/// What a whole-chain run hands to its report: the run folder (stage folders
/// `dti/`, `surface/`, `fibres/`, `calibration/`, `sensitivity/` inside), the
/// stages with their times, and the calibration result (`calibration.json`).
pub struct RunOutcome {
    /// The run folder.
    pub out: PathBuf,
    /// (stage, seconds, skipped because up to date)
    pub stages: Vec<(String, f64, bool)>,
    /// The calibration stage's `calibration.json`.
    pub calibration: Value,
}

/// What is known of a synthetic subject (the demo's): true parameter values and
/// how far the fitted fibre field lies from the true one.
#[derive(Clone, Debug, Default)]
pub struct Truth {
    /// (parameter name, true value).
    pub parameters: Vec<(String, f64)>,
    /// Sign-free angles (degrees) between the fitted and the true fibre field.
    pub fibre_angles: Option<Summary>,
}

impl Truth {
    /// Reads the subject file's `[truth]` (paths relative to `base`, the subject
    /// file's folder) and compares the fibre field of the run folder `out`
    /// (`fibres/muscle.exf`, field named in `fibres/fibres.json`) with the true
    /// one.
    pub fn read(spec: &TruthSpec, base: &Path, out: &Path) -> Result<Truth> {
        let mut truth = Truth::default();
        if let Some(p) = &spec.parameters {
            let path = base.join(p);
            let v = read_json(&path)
                .with_context(|| format!("truth.parameters: cannot read {}", path.display()))?;
            let obj = v["parameters"].as_object().with_context(|| {
                format!(
                    "{}: expected {{\"parameters\": {{NAME: VALUE}}}}",
                    path.display()
                )
            })?;
            for (name, value) in obj {
                let x = value.as_f64().with_context(|| {
                    format!("{}: parameters.{name} is not a number", path.display())
                })?;
                truth.parameters.push((name.clone(), x));
            }
        }
        if let Some(p) = &spec.fibres {
            let path = base.join(p);
            let name = spec.fibre_field.as_deref().unwrap_or("fibre_direction");
            let t = pennate_io::ex::read_mesh(&path)?;
            let (tg, tf) = geometry_and_field(&t, name, &path)?;
            let fitted_path = out.join("fibres/muscle.exf");
            let fitted = pennate_io::ex::read_mesh(&fitted_path)?;
            let fitted_name = read_json(&out.join("fibres/fibres.json"))
                .and_then(|v| v["vector_field"].as_str().map(str::to_string))
                .unwrap_or_else(|| "fibre_direction".into());
            let (fg, ff) = geometry_and_field(&fitted, &fitted_name, &fitted_path)?;
            let reference = ReferenceFibres::new(&t.mesh, tg, tf);
            let angles = angles_to_reference(fitted.mesh.element_count(), fg, ff, &reference);
            truth.fibre_angles = Summary::of(&angles);
        }
        Ok(truth)
    }
}

/// The coordinate field and the named field of a region read from `path`.
fn geometry_and_field<'a>(
    r: &'a pennate_mesh::Region,
    name: &str,
    path: &Path,
) -> Result<(&'a pennate_mesh::Field, &'a pennate_mesh::Field)> {
    let g = r
        .coordinates()
        .with_context(|| format!("{}: no coordinate field", path.display()))?;
    let f = r
        .field(name)
        .with_context(|| format!("{}: no field `{name}`", path.display()))?;
    Ok((g, f))
}

/// A report as sections of Markdown, with the files it links.
pub struct Report {
    /// (title, Markdown body), in order.
    pub sections: Vec<(String, String)>,
    /// (title, PNG path) of the plots.
    pub images: Vec<(String, PathBuf)>,
    /// (title, path) of the files to open in ParaView or CMGUI.
    pub links: Vec<(String, PathBuf)>,
    /// The PNGs under `report/`, staged as they are drawn and committed with
    /// report.md and report.html by [`write`] (issue 16 §2): the report is
    /// one set, and a plot an earlier run drew that this one does not (a
    /// contraction removed from the subject) goes with the old set.
    files: pennate_io::result_set::ResultSet,
}

impl Report {
    /// Where to draw the plot that will be `final_path` once the report is
    /// written (its staged path).
    pub(crate) fn plot_path(&mut self, final_path: &Path) -> Result<PathBuf> {
        Ok(self.files.stage(final_path)?)
    }
}

fn read_json(p: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
}

fn num(v: &Value) -> Option<f64> {
    v.as_f64()
}

fn fmt_opt(v: Option<f64>, d: usize) -> String {
    v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "–".into())
}

/// First of several keys that is present.
fn pick<'a>(v: &'a Value, keys: &[&str]) -> Option<&'a Value> {
    keys.iter().map(|k| &v[*k]).find(|x| !x.is_null())
}

fn dti_section(out: &Path, rep: &mut Report) -> Result<()> {
    let mut s = String::new();
    let fit = out.join("dti/fit");
    if let Some(qa) = read_json(&fit.join("qa.json")) {
        let _ = writeln!(
            s,
            "Tensor fit: `{}` (method {}).\n",
            fit.display(),
            pick(&qa, &["method"])
                .and_then(|v| v.as_str())
                .unwrap_or("ols")
        );
        if let Some(c) = pick(&qa, &["counts", "voxel_counts"]) {
            let _ = writeln!(s, "| count | voxels |\n|---|---|");
            if let Some(o) = c.as_object() {
                for (k, v) in o {
                    let _ = writeln!(s, "| {k} | {v} |");
                }
            }
            s.push('\n');
        }
    }
    let csv = out.join("dti/fibres.csv");
    if let Ok(samples) = pennate_io::fibre_samples::read_fibre_samples(&csv) {
        let n = samples.points.len();
        let _ = writeln!(
            s,
            "Fibre samples handed to the mesh stage: {n} (`dti/fibres.csv`, world frame, mm).\n"
        );
    }
    // FA histogram inside the fit mask
    let fa_path = pennate_io::dti_fit_dir::find_map(&fit, "FA").ok();
    let mask_path = pennate_io::dti_fit_dir::find_map(&fit, "mask").ok();
    if let Some(fa_path) = fa_path {
        let fa = pennate_io::nifti::read_volume(&fa_path)?;
        let mask = mask_path.and_then(|m| pennate_io::nifti::read_volume(&m).ok());
        let vals: Vec<f64> = fa
            .data
            .iter()
            .enumerate()
            .filter(|(i, v)| v.is_finite() && mask.as_ref().is_none_or(|m| m.data[*i] > 0.5))
            .map(|(_, v)| *v)
            .collect();
        if !vals.is_empty() {
            let img = out.join("report/fa_histogram.png");
            let staged = rep.plot_path(&img)?;
            histogram(
                &staged,
                "Fractional anisotropy in the mask",
                "FA",
                &vals,
                40,
            )?;
            rep.images.push(("FA histogram".into(), img));
        }
    }
    rep.links.push((
        "fibre samples (ParaView)".into(),
        out.join("dti/fibres.vtp"),
    ));
    rep.sections.push(("Diffusion tensor imaging".into(), s));
    Ok(())
}

fn surface_section(out: &Path, rep: &mut Report) {
    let mut s = String::new();
    if let Some(f) = read_json(&out.join("surface/fit.json")) {
        let _ = writeln!(s, "| iteration | RMS (mm) | max (mm) |\n|---|---|---|");
        if let Some(its) = pick(&f, &["iterations"]).and_then(|v| v.as_array()) {
            for (i, it) in its.iter().enumerate() {
                let rms = pick(it, &["rms_mm", "rms"]).and_then(num);
                let max = pick(it, &["max_mm", "max"]).and_then(num);
                let _ = writeln!(
                    s,
                    "| {} | {} | {} |",
                    i + 1,
                    fmt_opt(rms, 4),
                    fmt_opt(max, 4)
                );
            }
        }
        if let Some(v) = pick(&f, &["final_volume_mm3", "volume_mm3", "final_volume"]).and_then(num)
        {
            let _ = writeln!(s, "\nFitted volume: {v:.1} mm³.");
        }
        if let Some(t) = pick(&f, &["seconds_total"]).and_then(num) {
            let _ = writeln!(s, "Fit time: {t:.3} s.");
        }
    }
    rep.links.push((
        "fitted rest mesh (EX)".into(),
        out.join("surface/muscle.exf"),
    ));
    rep.links.push((
        "fitted rest mesh (ParaView)".into(),
        out.join("surface/muscle.vtu"),
    ));
    rep.sections
        .push(("Surface fit of the rest shape".into(), s));
}

fn fibre_section(out: &Path, rep: &mut Report, truth_angles: Option<&Summary>) {
    let mut s = String::new();
    if let Some(f) = read_json(&out.join("fibres/fibres.json")) {
        let used = pick(&f, &["used", "samples_used"])
            .cloned()
            .unwrap_or(Value::Null);
        let dropped = pick(&f, &["dropped", "samples_dropped", "outside"])
            .cloned()
            .unwrap_or(Value::Null);
        let _ = writeln!(s, "Samples used: {used}, outside the mesh: {dropped}.\n");
        for (key, what) in [
            ("vector_error", "vector form"),
            ("angle_error", "angle form"),
        ] {
            let st = &f[key];
            if st.is_null() {
                continue;
            }
            let _ = writeln!(
                s,
                "| angle between sample and fitted field ({what}) | degrees |\n|---|---|"
            );
            for k in ["mean", "median", "p95", "max"] {
                let _ = writeln!(
                    s,
                    "| {k} | {} |",
                    fmt_opt(st[format!("{k}_deg")].as_f64(), 2)
                );
            }
            s.push('\n');
        }
    }
    if let Some(t) = truth_angles {
        let _ = writeln!(
            s,
            "| angle between fitted field and the true bipennate field | degrees |\n|---|---|"
        );
        for (k, v) in [
            ("mean", t.mean),
            ("median", t.median),
            ("p95", t.p95),
            ("max", t.max),
        ] {
            let _ = writeln!(s, "| {k} | {v:.2} |");
        }
        s.push('\n');
    }
    rep.links.push((
        "mesh with fibre field (EX)".into(),
        out.join("fibres/muscle.exf"),
    ));
    rep.links.push((
        "mesh with fibre field (ParaView)".into(),
        out.join("fibres/muscle.vtu"),
    ));
    rep.sections.push(("Fibre field".into(), s));
}

/// Tendon force (N) of each position, from the calibration file's boundaries.
fn position_forces(out: &Path) -> Vec<Option<f64>> {
    let Ok(cal) = CalibrationFile::read(&out.join("calibration/calib.toml")) else {
        return Vec::new();
    };
    cal.position
        .iter()
        .map(|p| {
            p.boundary
                .iter()
                .filter_map(|b| b.force)
                .map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt())
                .reduce(|a, b| a + b)
        })
        .collect()
}

fn mean_face_displacement(region: &pennate_mesh::Region, group: &str) -> Option<f64> {
    let disp = region.field("displacement")?;
    let g = region.mesh.group(group)?;
    let mut s = 0.0;
    let mut n = 0.0;
    for &node in &g.nodes {
        let u: Vec<f64> = (0..3)
            .filter_map(|c| disp.node_value(node, c, pennate_mesh::ValueLabel::Value, 0))
            .collect();
        if u.len() == 3 {
            s += (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            n += 1.0;
        }
    }
    (n > 0.0).then(|| s / n)
}

/// (position along the reference long axis, fibre-axis E11) at element centres.
fn strain_along(region: &pennate_mesh::Region) -> Vec<(f64, f64)> {
    let (Some(reference), Some(strain)) = (
        region.field("reference_coordinates"),
        region.field("fibre_strain"),
    ) else {
        return Vec::new();
    };
    let mut pts = Vec::new();
    for e in 0..region.mesh.element_count() {
        for xi1 in [0.25, 0.75] {
            let xi = [xi1, 0.5, 0.5];
            if let (Some(x), Some(s)) = (reference.evaluate(e, &xi, 0), strain.evaluate(e, &xi, 0))
            {
                pts.push((x.value[2], s.value[0]));
            }
        }
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    // average points at the same height (around the axis)
    let mut out: Vec<(f64, f64, f64)> = Vec::new();
    for (z, e) in pts {
        match out.last_mut() {
            Some((z0, s, n)) if (z - *z0 / *n).abs() < 1.0 => {
                *z0 += z;
                *s += e;
                *n += 1.0;
            }
            _ => out.push((z, e, 1.0)),
        }
    }
    out.into_iter().map(|(z, s, n)| (z / n, s / n)).collect()
}

/// The confidence intervals (linearised and profile likelihood, with their
/// level) and the identifiability (eigenvalues of the scaled JᵀJ, the
/// collinearity index) of a calibration.json; the combinations not determined
/// are among its warnings, shown above the table.
fn intervals_and_identifiability(c: &Value, s: &mut String) {
    if let Some(iv) = c["intervals"].as_object().filter(|m| !m.is_empty()) {
        let level = iv
            .values()
            .next()
            .and_then(|v| v["level"].as_f64())
            .unwrap_or(0.95);
        let _ = writeln!(
            s,
            "\n| parameter | {p:.0} % interval, linearised (θ ± t·SE) | {p:.0} % interval, profile likelihood |\n|---|---|---|",
            p = 100.0 * level
        );
        let pair = |v: &Value, open: [&str; 2]| match v.as_array() {
            Some(a) if a.len() == 2 => format!(
                "[{}, {}]",
                a[0].as_f64()
                    .map_or(open[0].to_string(), |x| format!("{x:.5}")),
                a[1].as_f64()
                    .map_or(open[1].to_string(), |x| format!("{x:.5}"))
            ),
            _ => "–".into(),
        };
        for (name, v) in iv {
            let _ = writeln!(
                s,
                "| {name} | {} | {} |",
                pair(&v["linearised"], ["–", "–"]),
                pair(
                    &v["profile"],
                    ["below the lower bound", "beyond the upper bound"]
                )
            );
        }
        let _ = writeln!(
            s,
            "\nThe profile interval re-optimises the other parameters along each one; where it differs from the linearised one the objective is far from quadratic (a curved valley), and the profile is the one to trust. Both measure scatter from noise only."
        );
    }
    let id = &c["identifiability"];
    if let Some(ev) = id["eigenvalues"].as_array() {
        let values: Vec<String> = ev
            .iter()
            .filter_map(|v| v.as_f64())
            .map(|v| format!("{v:.3e}"))
            .collect();
        let gamma = id["collinearity_index"]
            .as_f64()
            .map_or("∞".to_string(), |g| format!("{g:.1}"));
        let unidentified = id["unidentified"].as_array().map_or(0, |u| u.len());
        let _ = writeln!(
            s,
            "\nIdentifiability at the optimum: eigenvalues of the scaled JᵀJ {} (collinearity index {gamma}; a combination with an eigenvalue below 0.01, index above 10, is not determined by the data). {}",
            values.join(", "),
            if unidentified == 0 {
                "Every parameter is determined.".to_string()
            } else {
                format!("{unidentified} combination(s) not determined: see the warnings above.")
            }
        );
    }
}

fn calibration_section(
    out: &Path,
    rep: &mut Report,
    outcome: &RunOutcome,
    truth: Option<&[(String, f64)]>,
) -> Result<()> {
    let c = &outcome.calibration;
    let mut s = String::new();
    for w in c["warnings"].as_array().into_iter().flatten() {
        let _ = writeln!(s, "**Warning:** {}\n", w.as_str().unwrap_or(""));
    }
    let _ = writeln!(
        s,
        "| parameter | start | bounds | recovered | standard error |{} \n|---|---|---|---|---|{}",
        if truth.is_some() {
            " truth | error |"
        } else {
            ""
        },
        if truth.is_some() { "---|---|" } else { "" }
    );
    if let Some(ps) = c["parameters"].as_object() {
        for (name, p) in ps {
            let rec = p["fitted"].as_f64();
            let mut row = format!(
                "| {name} | {} | [{}, {}] | {}{} | {} |",
                fmt_opt(p["start"].as_f64(), 5),
                fmt_opt(p["lower"].as_f64(), 4),
                fmt_opt(p["upper"].as_f64(), 4),
                fmt_opt(rec, 5),
                if p["at_bound"].as_bool() == Some(true) {
                    " (at a bound)"
                } else {
                    ""
                },
                fmt_opt(p["standard_error"].as_f64(), 5)
            );
            if let Some(t) = truth {
                let tv = t.iter().find(|(n, _)| n == name).map(|(_, v)| *v);
                let err = match (rec, tv) {
                    (Some(r), Some(t)) => Some(100.0 * (r - t) / t),
                    _ => None,
                };
                let _ = write!(row, " {} | {} % |", fmt_opt(tv, 5), fmt_opt(err, 2));
            }
            let _ = writeln!(s, "{row}");
        }
    }
    if let Some(rho) = c["correlation"].as_array() {
        let names: Vec<&String> = c["parameters"]
            .as_object()
            .map(|m| m.keys().collect())
            .unwrap_or_default();
        if names.len() == 2
            && rho.len() == 2
            && let Some(r) = rho[0].get(1).and_then(|v| v.as_f64())
        {
            let _ = writeln!(
                s,
                "\nStandard errors are the linearised s²(JᵀJ)⁻¹ at the optimum: they measure the scatter the measurement noise causes, not the bias that errors in the fitted geometry or fibre field cause. The correlation of {} and {} is {r:.3}{}.",
                names[0],
                names[1],
                if r.abs() > 0.95 {
                    " — the measurements constrain mainly a combination of the two"
                } else {
                    ""
                }
            );
        }
    }
    intervals_and_identifiability(c, &mut s);
    let _ = writeln!(
        s,
        "\n{} evaluations of the objective in {:.1} s; stopped because: {}.\n",
        c["evaluations"],
        c["seconds"].as_f64().unwrap_or(0.0),
        c["reason"].as_str().unwrap_or("")
    );
    if let Ok(table) = std::fs::read_to_string(out.join("calibration/positions.md")) {
        let _ = writeln!(
            s,
            "Per position (surface distance from the measured points to the simulated surface):\n\n{table}"
        );
    }
    rep.images.push((
        "Calibration convergence".into(),
        out.join("calibration/convergence.png"),
    ));
    // force vs insertion displacement, fibre strain along the muscle
    let forces = position_forces(out);
    let mut fd = vec![(0.0, 0.0)];
    let mut last_strain = Vec::new();
    for (i, f) in forces.iter().enumerate() {
        let p = out.join(format!("calibration/position_{}.exf", i + 1));
        let Ok(region) = pennate_io::ex::read_file(&p) else {
            continue;
        };
        if let (Some(f), Some(d)) = (f, mean_face_displacement(&region, "insertion")) {
            fd.push((d, *f));
        }
        last_strain = strain_along(&region);
        rep.links.push((
            format!("position {} deformed (ParaView)", i + 1),
            out.join(format!("calibration/position_{}.vtu", i + 1)),
        ));
    }
    if fd.len() > 1 {
        let img = out.join("report/force_displacement.png");
        line_chart(
            &rep.plot_path(&img)?,
            "Tendon force vs insertion displacement (simulated, fitted parameters)",
            "mean insertion displacement (mm)",
            "tendon force (N)",
            &[Series {
                name: "simulated",
                points: fd,
            }],
            false,
        )?;
        rep.images.push(("Force vs position".into(), img));
    }
    if !last_strain.is_empty() {
        let img = out.join("report/strain_along.png");
        line_chart(
            &rep.plot_path(&img)?,
            "Fibre strain along the muscle (largest load)",
            "reference z (mm)",
            "fibre-axis Green strain E11",
            &[Series {
                name: "E11",
                points: last_strain,
            }],
            false,
        )?;
        rep.images.push(("Strain along the muscle".into(), img));
    }
    rep.sections.push(("Calibration".into(), s));
    Ok(())
}

fn sensitivity_section(out: &Path, rep: &mut Report, calibration: &Value) {
    if let Ok(md) = std::fs::read_to_string(out.join("sensitivity/sensitivity.md")) {
        let caveat = if calibration["converged"].as_bool() == Some(false) {
            "**Warning:** the calibration did not converge, so this table is taken at unconverged values, not at an optimum.\n\n"
        } else {
            ""
        };
        rep.sections.push((
            "Sensitivity".into(),
            format!("{caveat}Objective (the combined surface RMS, mm, for shape targets) when each parameter changes by the given fraction, with the others at their recovered values:\n\n{md}"),
        ));
    }
}

/// Gathers the report of a finished run; `truth` adds true-vs-recovered columns
/// and the fitted-vs-true fibre angle statistics.
pub fn build(outcome: &RunOutcome, truth: Option<&Truth>) -> Result<Report> {
    let out = &outcome.out;
    let mut files = pennate_io::result_set::ResultSet::in_folder(out)?;
    files.replaces_previous(&out.join("report"), "report")?;
    let mut rep = Report {
        sections: Vec::new(),
        images: Vec::new(),
        links: Vec::new(),
        files,
    };
    dti_section(out, &mut rep)?;
    surface_section(out, &mut rep);
    fibre_section(out, &mut rep, truth.and_then(|t| t.fibre_angles.as_ref()));
    calibration_section(
        out,
        &mut rep,
        outcome,
        truth.map(|t| t.parameters.as_slice()),
    )?;
    sensitivity_section(out, &mut rep, &outcome.calibration);
    crate::contraction::section(out, &mut rep)?;
    Ok(rep)
}

fn rel(out: &Path, p: &Path) -> String {
    p.strip_prefix(out).unwrap_or(p).display().to_string()
}

fn markdown_to_html(md: &str) -> String {
    // enough Markdown for our own tables and paragraphs
    let mut h = String::new();
    let mut in_table = false;
    for line in md.lines() {
        let l = line.trim();
        if l.starts_with('|') {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            if cells
                .iter()
                .all(|c| c.chars().all(|x| x == '-' || x == ':') && !c.is_empty())
            {
                continue;
            }
            if !in_table {
                h.push_str("<table>\n<tr>");
                for c in &cells {
                    let _ = write!(h, "<th>{}</th>", html_escape(c));
                }
                h.push_str("</tr>\n");
                in_table = true;
            } else {
                h.push_str("<tr>");
                for c in &cells {
                    let _ = write!(h, "<td>{}</td>", html_escape(c));
                }
                h.push_str("</tr>\n");
            }
            continue;
        }
        if in_table {
            h.push_str("</table>\n");
            in_table = false;
        }
        if !l.is_empty() {
            let _ = writeln!(h, "<p>{}</p>", html_escape(l).replace('`', ""));
        }
    }
    if in_table {
        h.push_str("</table>\n");
    }
    h
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Writes `report.md` and `report.html` into `out`.
pub fn write(out: &Path, rep: &mut Report, stages: &[(String, f64, bool)]) -> Result<()> {
    let mut md = String::from("# pennate report\n\nUnits: mm, MPa, N.\n\n");
    let mut stage_table = String::from("| stage | seconds | |\n|---|---|---|\n");
    for (n, t, skipped) in stages {
        let _ = writeln!(
            stage_table,
            "| {n} | {t:.2} | {} |",
            if *skipped { "up to date (skipped)" } else { "" }
        );
    }
    let mut html = String::from(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>pennate report</title>\n<style>body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}th{background:#eee}img{max-width:100%;border:1px solid #ddd}</style></head><body>\n<h1>pennate report</h1>\n<p>Units: mm, MPa, N.</p>\n",
    );
    for (title, body) in &rep.sections {
        let _ = writeln!(md, "## {title}\n\n{body}\n");
        let _ = writeln!(
            html,
            "<h2>{}</h2>\n{}",
            html_escape(title),
            markdown_to_html(body)
        );
    }
    let _ = writeln!(md, "## Plots\n");
    let _ = writeln!(html, "<h2>Plots</h2>");
    for (title, p) in &rep.images {
        if p.exists() || rep.files.stages(p) {
            let r = rel(out, p);
            let _ = writeln!(md, "![{title}]({r})\n");
            let _ = writeln!(
                html,
                "<h3>{}</h3><img src=\"{r}\" alt=\"{}\">",
                html_escape(title),
                html_escape(title)
            );
        }
    }
    let _ = writeln!(md, "## Files\n");
    let _ = writeln!(
        html,
        "<h2>Files (open VTU in ParaView, EX in CMGUI / Zinc)</h2><ul>"
    );
    for (title, p) in &rep.links {
        if p.exists() {
            let r = rel(out, p);
            let _ = writeln!(md, "- [{title}]({r})");
            let _ = writeln!(
                html,
                "<li><a href=\"{r}\">{}</a> — {}</li>",
                html_escape(title),
                html_escape(&r)
            );
        }
    }
    let _ = writeln!(html, "</ul>");
    let _ = writeln!(md, "\n## Stage times\n\n{stage_table}");
    let _ = writeln!(
        html,
        "<h2>Stage times</h2>\n{}",
        markdown_to_html(&stage_table)
    );
    html.push_str("</body></html>\n");
    // report.md, report.html and the PNGs under report/ (staged while the
    // report was gathered) appear together
    let mut set = std::mem::take(&mut rep.files);
    set.write(&out.join("report.md"), md.as_bytes())?;
    set.write(&out.join("report.html"), html.as_bytes())?;
    set.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 16 §2: the PNGs are part of the report's set. Nothing appears
    /// before `write`, and a plot the previous report drew that this one
    /// does not draw is gone afterwards (a stale contraction picture).
    #[test]
    fn plots_are_committed_with_the_report_and_old_ones_removed() {
        let dir = tempfile::tempdir().unwrap();
        let outcome = RunOutcome {
            out: dir.path().to_path_buf(),
            stages: Vec::new(),
            calibration: Value::Null,
        };
        let draw = |names: &[&str], bytes: &[u8]| {
            let mut rep = build(&outcome, None).unwrap();
            for n in names {
                let img = dir.path().join("report").join(n);
                std::fs::write(rep.plot_path(&img).unwrap(), bytes).unwrap();
                let before = std::fs::read(&img).ok();
                assert_ne!(
                    before.as_deref(),
                    Some(bytes),
                    "{n} appeared before the report"
                );
                rep.images.push((n.to_string(), img));
            }
            write(dir.path(), &mut rep, &[]).unwrap();
            std::fs::read_to_string(dir.path().join("report.md")).unwrap()
        };
        let md = draw(&["contraction_force.png", "strain_along.png"], b"one");
        assert!(md.contains("](report/contraction_force.png)"), "{md}");
        let md = draw(&["strain_along.png"], b"two");
        assert!(!md.contains("contraction_force"), "{md}");
        assert!(!dir.path().join("report/contraction_force.png").exists());
        assert_eq!(
            std::fs::read(dir.path().join("report/strain_along.png")).unwrap(),
            b"two"
        );
    }

    /// The report's interval table and identifiability line from a
    /// calibration.json fragment: the level in the header, an open profile
    /// end said in words, the eigenvalues and the count of undetermined
    /// combinations.
    #[test]
    fn intervals_and_identifiability_are_reported_with_their_level() {
        let c: Value = serde_json::json!({
            "intervals": {
                "k11": {"linearised": [0.04, 0.06], "profile": [0.045, null], "level": 0.9},
                "a11": {"linearised": [0.2, 0.3], "profile": [0.21, 0.31], "level": 0.9}
            },
            "identifiability": {
                "eigenvalues": [2.5e-5, 1.99997],
                "collinearity_index": 200.0,
                "unidentified": [{"parameters": ["k11", "a11"], "note": "…"}]
            }
        });
        let mut s = String::new();
        intervals_and_identifiability(&c, &mut s);
        assert!(
            s.contains("| parameter | 90 % interval, linearised (θ ± t·SE) | 90 % interval, profile likelihood |"),
            "{s}"
        );
        assert!(
            s.contains("| k11 | [0.04000, 0.06000] | [0.04500, beyond the upper bound] |"),
            "{s}"
        );
        assert!(
            s.contains("| a11 | [0.20000, 0.30000] | [0.21000, 0.31000] |"),
            "{s}"
        );
        assert!(
            s.contains("eigenvalues of the scaled JᵀJ 2.500e-5, 2.000e0 (collinearity index 200.0"),
            "{s}"
        );
        assert!(s.contains("1 combination(s) not determined"), "{s}");
        // a calibration.json without them (an older run) adds nothing
        let mut s = String::new();
        intervals_and_identifiability(&serde_json::json!({}), &mut s);
        assert!(s.is_empty(), "{s}");
    }
}
