//! `pennate calibrate`, `pennate sensitivity`, `pennate predict`.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pennate_calib::{
    Calibration, CalibrationResult, ChangeScale, Evaluation, SensitivityTable, sensitivity_table,
};
use serde_json::{Value, json};

use pennate_project::CalibrationFile;
use pennate_report::plots::{Series, line_chart};

/// Estimate material parameters so simulated shapes (surface RMS, mm) or forces
/// (N) match the measured ones at every position.
///
/// The calibration file (TOML) is documented key by key, with a complete
/// example, in docs/calibration-file.md; the problem file it names in
/// docs/problem-file.md. Writes OUT/calibration.json (fitted parameters,
/// per-position errors, history, warnings), OUT/positions.md (the per-position
/// table), OUT/convergence.png, the deformed meshes of every position (EX and
/// VTU), and OUT/checkpoint.json after every iteration (`--resume` continues
/// from it). A run stopped by its iteration limit is reported as a warning.
#[derive(Args, Debug)]
#[command(
    after_help = "Writes OUT/calibration.json (with `converged` and, when there is anything to warn about, `warnings`), positions.md, convergence.png, checkpoint.json and the deformed mesh of every position. The calibration file: docs/calibration-file.md (every key, unit and default, with a complete example); the problem file it names: docs/problem-file.md."
)]
pub struct CalibrateArgs {
    /// Calibration file (TOML; see docs/calibration-file.md).
    pub file: PathBuf,
    /// Output folder (default: [output].dir, or `calibration` beside the file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue from OUT/checkpoint.json.
    #[arg(long)]
    pub resume: bool,
    /// Override the global strategy: `none` or `multistart`.
    #[arg(long)]
    pub global: Option<String>,
    /// Print nothing but warnings and errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Perturb each parameter by ±DELTA and report the change of the objective.
///
/// The calibration file is documented in docs/calibration-file.md. Writes
/// OUT/sensitivity.md and OUT/sensitivity.json. Changes are relative (%) unless
/// the objective at the values is nearly zero (an exact optimum), where they
/// are absolute and a warning says so.
#[derive(Args, Debug)]
#[command(
    after_help = "Writes OUT/sensitivity.md and OUT/sensitivity.json. Changes are relative (%) unless the objective at the values is nearly zero (an exact optimum): then they are absolute, and a warning says so. The calibration file: docs/calibration-file.md."
)]
pub struct SensitivityArgs {
    /// Calibration file (TOML; see docs/calibration-file.md).
    pub file: PathBuf,
    /// Parameter values: a calibration.json written by `pennate calibrate`.
    #[arg(long)]
    pub values: Option<PathBuf>,
    /// Parameter values as NAME=VALUE (repeatable; overrides --values).
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Relative perturbation.
    #[arg(long, default_value_t = 0.1)]
    pub delta: f64,
    /// Output folder (default: [output].dir, or `calibration` beside the file).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Apply fitted parameters to another subject's calibration file and report the
/// error at each of its positions.
///
/// The calibration file is documented in docs/calibration-file.md. Writes
/// OUT/prediction/prediction.json, positions.md and the deformed meshes.
#[derive(Args, Debug)]
#[command(
    after_help = "Writes OUT/prediction/prediction.json, positions.md and the deformed meshes. The calibration file: docs/calibration-file.md."
)]
pub struct PredictArgs {
    /// The other subject's calibration file (TOML; see docs/calibration-file.md).
    pub file: PathBuf,
    /// Parameter values: a calibration.json written by `pennate calibrate`.
    #[arg(long)]
    pub values: Option<PathBuf>,
    /// Parameter values as NAME=VALUE (repeatable; overrides --values).
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Output folder (default: [output].dir, or `calibration` beside the file);
    /// the results go into its `prediction` subfolder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Parameter values from a calibration.json and NAME=VALUE overrides, in the order
/// of the calibration's parameters (start values where not given).
pub fn parameter_values(
    cal: &Calibration,
    values: Option<&Path>,
    set: &[String],
) -> Result<Vec<f64>> {
    let mut out: Vec<f64> = cal.parameters.iter().map(|p| p.start).collect();
    if let Some(path) = values {
        let v: Value = serde_json::from_str(
            &std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?,
        )
        .with_context(|| format!("{} is not JSON", path.display()))?;
        if v["converged"].as_bool() == Some(false) {
            eprintln!(
                "warning: {} holds values of a calibration that did not converge; what follows ran on an unconverged result",
                path.display()
            );
        }
        for (k, p) in cal.parameters.iter().enumerate() {
            let x = v["parameters"][&p.name]["fitted"]
                .as_f64()
                .or_else(|| v["parameters"][&p.name]["recovered"].as_f64())
                .or_else(|| v["parameters"][&p.name].as_f64())
                .ok_or_else(|| {
                    anyhow!("{}: no value for parameter `{}`", path.display(), p.name)
                })?;
            out[k] = x;
        }
    }
    for s in set {
        let (n, v) = s
            .split_once('=')
            .ok_or_else(|| anyhow!("--set `{s}`: expected NAME=VALUE"))?;
        let k = cal
            .parameters
            .iter()
            .position(|p| p.name == n.trim())
            .ok_or_else(|| anyhow!("--set `{s}`: the calibration has no parameter `{n}`"))?;
        out[k] = v
            .trim()
            .parse()
            .map_err(|_| anyhow!("--set `{s}`: `{v}` is not a number"))?;
    }
    // NaN or ∞ would run and print NaN results as if valid (issue 16 §4)
    if let Some((p, x)) = cal
        .parameters
        .iter()
        .zip(&out)
        .find(|(_, x)| !x.is_finite())
    {
        bail!(
            "parameter `{}` = {x}: expected a finite number (from --set or --values)",
            p.name
        );
    }
    cal.check_values(&out)?;
    Ok(out)
}

/// The per-position table (thesis Table 5-4 style) as Markdown.
pub fn positions_markdown(ev: &Evaluation) -> String {
    let mut s = String::from(
        "| position | points | RMS (mm) | max (mm) | force simulated (N) | force measured (N) | force error (%) | solved |\n|---|---|---|---|---|---|---|---|\n",
    );
    let f = |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "–".into());
    for p in &ev.positions {
        let err = match (p.force_simulated, p.force_measured) {
            (Some(a), Some(b)) => Some(100.0 * (a - b) / b),
            _ => None,
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            p.name,
            p.points,
            f(p.rms_mm, 3),
            f(p.max_mm, 3),
            f(p.force_simulated, 4),
            f(p.force_measured, 4),
            f(err, 2),
            if p.converged { "yes" } else { "no" }
        ));
    }
    if let Some(r) = ev.surface_rms() {
        s.push_str(&format!("\nCombined surface RMS: {r:.3} mm\n"));
    }
    s
}

pub fn evaluation_json(ev: &Evaluation) -> Value {
    json!({
        "objective": ev.cost.sqrt(),
        "surface_rms_mm": ev.surface_rms(),
        "failures": ev.failures,
        "positions": ev.positions.iter().map(|p| json!({
            "name": p.name, "points": p.points, "rms_mm": p.rms_mm, "max_mm": p.max_mm,
            "force_simulated_N": p.force_simulated, "force_measured_N": p.force_measured,
            "converged": p.converged, "message": p.message,
        })).collect::<Vec<_>>(),
    })
}

fn write_json(path: &Path, v: &Value) -> Result<()> {
    pennate_io::atomic::write_atomic_bytes(path, serde_json::to_string_pretty(v)?.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes the deformed mesh of every position (after an evaluation).
pub fn write_position_meshes(cal: &Calibration, dir: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for (i, p) in cal.positions.iter().enumerate() {
        if let Some(sol) = &p.last {
            let region = p.solver.solution_region(sol)?;
            files.extend(crate::io_bridge::write_region_pair(
                &region,
                dir,
                &format!("position_{}", i + 1),
                3,
            )?);
        }
    }
    Ok(files)
}

/// Runs a calibration with progress display and checkpoints; returns the result
/// and writes everything into `out`.
pub fn calibrate(
    cal: &mut Calibration,
    file: &CalibrationFile,
    out: &Path,
    resume: bool,
    quiet: bool,
) -> Result<CalibrationResult> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut options = file.options()?;
    let checkpoint = out.join("checkpoint.json");
    if resume {
        options.resume = Some(checkpoint_values(cal, &checkpoint)?);
    }
    let (bar, last_err) = show_progress(cal, &checkpoint, quiet);
    let res = cal.run(&options)?;
    bar.finish_and_clear();
    if let Some(e) = last_err.lock().unwrap().take() {
        eprintln!("warning: checkpoint not written: {e}");
    }
    write_calibration(cal, &res, out)?;
    Ok(res)
}

/// The parameter values of a checkpoint (`--resume`), checked against the
/// calibration's parameters.
fn checkpoint_values(cal: &Calibration, checkpoint: &Path) -> Result<Vec<f64>> {
    let v: Value = serde_json::from_str(
        &std::fs::read_to_string(checkpoint)
            .with_context(|| format!("--resume: cannot read {}", checkpoint.display()))?,
    )?;
    let values: Vec<f64> = v["values"]
        .as_array()
        .ok_or_else(|| anyhow!("{}: no `values`", checkpoint.display()))?
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect();
    if values.len() != cal.parameters.len() || values.iter().any(|x| !x.is_finite()) {
        bail!(
            "{}: the checkpoint does not match this calibration's parameters",
            checkpoint.display()
        );
    }
    Ok(values)
}

/// A spinner showing each accepted iteration, and the checkpoint written after
/// it; the second value holds the last checkpoint write error.
fn show_progress(
    cal: &mut Calibration,
    checkpoint: &Path,
    quiet: bool,
) -> (ProgressBar, Arc<Mutex<Option<String>>>) {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").unwrap());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar.set_message("evaluating the start point");
    let names = cal.names();
    let bar2 = bar.clone();
    let ck = checkpoint.to_path_buf();
    let last_err: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
    let le = last_err.clone();
    cal.on_iteration = Some(Box::new(move |r| {
        let vals: Vec<String> = names
            .iter()
            .zip(&r.values)
            .map(|(n, v)| format!("{n}={v:.5}"))
            .collect();
        bar2.set_message(format!(
            "run {} iteration {}: objective {:.4e}  {}",
            r.run,
            r.iteration,
            r.cost.sqrt(),
            vals.join(" ")
        ));
        let v = json!({"run": r.run, "iteration": r.iteration, "values": r.values, "names": names, "objective": r.cost.sqrt()});
        if let Err(e) = write_json(&ck, &v) {
            *le.lock().unwrap() = Some(e.to_string());
        }
    }));
    (bar, last_err)
}

/// calibration.json, positions.md, convergence.png and the position meshes.
fn write_calibration(cal: &Calibration, res: &CalibrationResult, out: &Path) -> Result<()> {
    // outputs
    let meshes = write_position_meshes(cal, out)?;
    let history: Vec<Value> = res
        .history
        .iter()
        .map(|h| json!({"run": h.run, "iteration": h.iteration, "values": h.values, "objective": h.cost.sqrt(), "rms_mm": h.rms_mm, "seconds": h.seconds}))
        .collect();
    // linearised standard errors (s²(JᵀJ)⁻¹); absent when the data do not
    // determine the parameters or there is no redundancy
    let unc = res.uncertainty();
    let mut params = serde_json::Map::new();
    for (k, (p, v)) in cal.parameters.iter().zip(&res.values).enumerate() {
        let se = unc.as_ref().map(|u| u.standard_errors[k]);
        let at_bound = (v - p.lower).abs() <= 1e-9 * (p.upper - p.lower)
            || (p.upper - v).abs() <= 1e-9 * (p.upper - p.lower);
        params.insert(p.name.clone(), json!({"fitted": v, "standard_error": se, "at_bound": at_bound, "start": p.start, "lower": p.lower, "upper": p.upper, "tied": p.tied}));
    }
    let correlation: Option<Vec<Vec<f64>>> = unc.as_ref().map(|u| {
        (0..u.correlation.nrows())
            .map(|a| {
                (0..u.correlation.ncols())
                    .map(|b| u.correlation[(a, b)])
                    .collect()
            })
            .collect()
    });
    let mut result = json!({
        "parameters": params,
        "correlation": correlation,
        "evaluation": evaluation_json(&res.evaluation),
        "history": history,
        "evaluations": res.evaluations,
        "converged": res.converged,
        "reason": res.reason,
        "seconds": res.seconds,
        "files": meshes,
        "units": {"length": "mm", "force": "N", "stress": "MPa"},
    });
    // only when there is something to say: a converged run's file is unchanged
    if !res.warnings.is_empty() {
        result["warnings"] = json!(res.warnings);
    }
    write_json(&out.join("calibration.json"), &result)?;
    pennate_io::atomic::write_atomic_bytes(
        &out.join("positions.md"),
        positions_markdown(&res.evaluation).as_bytes(),
    )?;
    let pts: Vec<(f64, f64)> = res
        .history
        .iter()
        .filter(|h| h.run > 0 && h.cost.is_finite())
        .enumerate()
        .map(|(i, h)| (i as f64 + 1.0, h.cost.sqrt()))
        .collect();
    if !pts.is_empty() {
        line_chart(
            &out.join("convergence.png"),
            "Calibration convergence",
            "accepted iteration",
            "objective",
            &[Series {
                name: "objective",
                points: pts,
            }],
            true,
        )?;
    }
    eprintln!(
        "wrote calibration.json, positions.md, convergence.png, checkpoint.json and {} position meshes (EX + VTU) in {}",
        meshes.len() / 2,
        out.display()
    );
    Ok(())
}

pub fn run_calibrate(args: CalibrateArgs) -> Result<()> {
    let mut file = CalibrationFile::read(&args.file)?;
    if let Some(g) = &args.global {
        file.optimizer.global = Some(g.clone());
    }
    let mut cal = file.build(&args.file)?;
    let out = file.output_dir(&args.file, args.out.as_deref());
    let res = calibrate(&mut cal, &file, &out, args.resume, args.quiet)?;
    print_result(&res, &out, args.quiet);
    Ok(())
}

/// The terminal summary of a calibration: warnings always (these values must
/// not be taken for an optimum, whatever --quiet says), the values with their
/// standard errors and the per-position table unless `quiet`.
pub fn print_result(res: &CalibrationResult, out: &Path, quiet: bool) {
    for w in &res.warnings {
        eprintln!("warning: {w}");
    }
    if quiet {
        return;
    }
    let unc = res.uncertainty();
    for (k, (n, v)) in res.names.iter().zip(&res.values).enumerate() {
        match &unc {
            Some(u) => println!(
                "{n} = {v:.6} ± {:.6} (standard error)",
                u.standard_errors[k]
            ),
            None => println!("{n} = {v:.6}"),
        }
    }
    print!("{}", positions_markdown(&res.evaluation));
    println!(
        "{} evaluations in {:.1} s ({}); results in {}",
        res.evaluations,
        res.seconds,
        res.reason,
        out.display()
    );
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

/// sensitivity.json: relative changes as before; at an exact optimum the
/// percentages and local sensitivities are null, the absolute changes given,
/// and `changes` and `warnings` say why.
fn sensitivity_json(table: &SensitivityTable, delta: f64) -> Value {
    let absolute = table.changes == ChangeScale::Absolute;
    let rows: Vec<Value> = table
        .rows
        .iter()
        .map(|r| {
            let mut v = json!({
                "name": r.name, "value": r.value, "objective_minus": r.minus, "objective": r.base, "objective_plus": r.plus,
                "change_minus_percent": r.change_minus_percent, "change_plus_percent": r.change_plus_percent, "local": r.normalised,
            });
            if absolute {
                v["change_minus_percent"] = Value::Null;
                v["change_plus_percent"] = Value::Null;
                v["local"] = Value::Null;
                v["change_minus"] = json!(r.change_minus);
                v["change_plus"] = json!(r.change_plus);
            }
            v
        })
        .collect();
    let mut v = json!({"delta": delta, "rows": rows});
    if absolute {
        v["changes"] = json!("absolute");
        v["warnings"] = json!(table.warnings);
    }
    v
}

pub fn run_sensitivity(args: SensitivityArgs) -> Result<()> {
    let file = CalibrationFile::read(&args.file)?;
    let mut cal = file.build(&args.file)?;
    let values = parameter_values(&cal, args.values.as_deref(), &args.set)?;
    if !(args.delta > 0.0 && args.delta < 1.0) {
        bail!(
            "--delta must be between 0 and 1 (a fraction), got {}",
            args.delta
        );
    }
    let out = file.output_dir(&args.file, args.out.as_deref());
    sensitivity(&mut cal, &file, &values, args.delta, &out)
}

/// The sensitivity table at `values` (±`delta` relative): printed, and written
/// as `sensitivity.md` and `sensitivity.json` into `out` (created).
pub fn sensitivity(
    cal: &mut Calibration,
    file: &CalibrationFile,
    values: &[f64],
    delta: f64,
    out: &Path,
) -> Result<()> {
    let table = sensitivity_table(cal, values, delta, &file.weights());
    let md = sensitivity_markdown(&table, delta);
    print!("{md}");
    for w in &table.warnings {
        eprintln!("warning: {w}");
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    pennate_io::atomic::write_atomic_bytes(&out.join("sensitivity.md"), md.as_bytes())?;
    write_json(
        &out.join("sensitivity.json"),
        &sensitivity_json(&table, delta),
    )?;
    eprintln!(
        "wrote {}, {}",
        out.join("sensitivity.md").display(),
        out.join("sensitivity.json").display()
    );
    Ok(())
}

pub fn run_predict(args: PredictArgs) -> Result<()> {
    let file = CalibrationFile::read(&args.file)?;
    let mut cal = file.build(&args.file)?;
    let values = parameter_values(&cal, args.values.as_deref(), &args.set)?;
    let ev = cal.evaluate(&values, &file.weights());
    let md = positions_markdown(&ev);
    print!("{md}");
    let out = file
        .output_dir(&args.file, args.out.as_deref())
        .join("prediction");
    std::fs::create_dir_all(&out)?;
    let meshes = write_position_meshes(&cal, &out)?;
    pennate_io::atomic::write_atomic_bytes(&out.join("positions.md"), md.as_bytes())?;
    let mut params = serde_json::Map::new();
    for (p, v) in cal.parameters.iter().zip(&values) {
        params.insert(p.name.clone(), json!(v));
    }
    write_json(
        &out.join("prediction.json"),
        &json!({"parameters": params, "evaluation": evaluation_json(&ev), "files": meshes}),
    )?;
    eprintln!(
        "wrote {} position meshes (EX + VTU), positions.md and prediction.json in {}",
        meshes.len() / 2,
        out.display()
    );
    Ok(())
}
