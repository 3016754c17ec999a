//! `pennate calibrate`, `pennate sensitivity`, `pennate predict`.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pennate_calib::{
    Calibration, CalibrationResult, ChangeScale, Evaluation, Identifiability, Interval, Phase,
    SensitivityTable, sensitivity_table,
};
use pennate_report::calibration::{
    identifiability_text, intervals_text, positions_markdown, sensitivity_markdown, significant,
};
use serde_json::{Value, json};

use pennate_io::result_set::ResultSet;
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
/// from it). A run stopped by its iteration limit is reported as a warning, as
/// is a parameter combination the data do not determine (identifiability:
/// eigenvalues of the scaled JᵀJ, correlations) and residuals far above the
/// stated measurement noise. Each parameter gets linearised and
/// profile-likelihood confidence intervals. `--check` reports the
/// identifiability at the start values without fitting.
#[derive(Args, Debug)]
#[command(
    after_help = "Writes OUT/calibration.json (fitted values, standard errors, `intervals` (linearised and profile likelihood, with their level), `identifiability` (eigenvalues and eigenvectors of the scaled JᵀJ, correlation, combinations not determined), `converged` and, when there is anything to warn about, `warnings`), positions.md, convergence.png, checkpoint.json and the deformed mesh of every position; with --check only OUT/identifiability.json. Progress is shown on a terminal. The calibration file: docs/calibration-file.md (every key, unit and default, with a complete example; the thresholds of the identifiability check); the problem file it names: docs/problem-file.md."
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
    /// Only check identifiability at the start values (one evaluation and one
    /// per parameter): write OUT/identifiability.json and print it; no fit.
    #[arg(long, conflicts_with = "resume")]
    pub check: bool,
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

pub fn evaluation_json(ev: &Evaluation) -> Value {
    json!({
        "objective": ev.cost.sqrt(),
        "surface_rms_mm": ev.surface_rms(),
        "failures": ev.failures,
        "positions": ev.positions.iter().map(position_json).collect::<Vec<_>>(),
    })
}

/// One position of [`evaluation_json`]; only a position with a force history
/// carries `force_history`, so files without one are unchanged.
fn position_json(p: &pennate_calib::PositionResult) -> Value {
    let mut v = json!({
        "name": p.name, "points": p.points, "rms_mm": p.rms_mm, "max_mm": p.max_mm,
        "force_simulated_N": p.force_simulated, "force_measured_N": p.force_measured,
        "converged": p.converged, "message": p.message,
    });
    if !p.history.is_empty() {
        v["force_history"] = p
            .history
            .iter()
            .map(
                |h| json!({"entry": h.entry, "simulated_N": h.simulated, "measured_N": h.measured}),
            )
            .collect();
    }
    v
}

fn write_json(path: &Path, v: &Value) -> Result<()> {
    pennate_io::atomic::write_atomic_bytes(path, serde_json::to_string_pretty(v)?.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes the deformed mesh of every position (after an evaluation) into
/// `dir` (a result set's staging folder); returns the files as they will be
/// named in `shown` (the output folder) once committed.
pub fn write_position_meshes(cal: &Calibration, dir: &Path, shown: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for (i, p) in cal.positions.iter().enumerate() {
        if let Some(sol) = &p.last {
            let region = p.solver.solution_region(sol)?;
            let stem = format!("position_{}", i + 1);
            crate::io_bridge::write_region_pair(&region, dir, &stem, 3)?;
            files.extend(
                crate::io_bridge::region_pair_files(shown, &stem)
                    .iter()
                    .map(|p| p.display().to_string()),
            );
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
) -> Result<Calibrated> {
    // locked for the whole run; the checkpoint is written straight into the
    // folder (--resume reads it after an interruption), the results are
    // staged and replace an earlier run's together
    let mut set = ResultSet::in_folder(out)?;
    // position_N files of positions since removed from the file go too
    set.replaces_previous(out, "calibrate")?;
    let mut options = file.options()?;
    let checkpoint = out.join("checkpoint.json");
    if resume {
        options.resume = Some(checkpoint_values(cal, &checkpoint)?);
    }
    let (bar, last_err) = show_progress(cal, &checkpoint, quiet);
    let res = cal.run(&options)?;
    let intervals = cal.intervals(&res, &options, &file.interval_options()?);
    bar.finish_and_clear();
    if let Some(e) = last_err.lock().unwrap().take() {
        eprintln!("warning: checkpoint not written: {e}");
    }
    let staged = set.folder(out)?;
    write_calibration(cal, &res, &intervals, &staged, out)?;
    set.commit()?;
    eprintln!(
        "wrote calibration.json, positions.md, convergence.png, checkpoint.json and {} position meshes (EX + VTU) in {}",
        cal.positions.iter().filter(|p| p.last.is_some()).count(),
        out.display()
    );
    Ok(Calibrated {
        result: res,
        intervals,
    })
}

/// A finished calibration with its confidence intervals.
pub struct Calibrated {
    /// The fit.
    pub result: CalibrationResult,
    /// Per parameter, its linearised and profile intervals.
    pub intervals: Vec<Interval>,
}

/// `pennate calibrate --check`: the identifiability at the start values,
/// written to OUT/identifiability.json and printed; nothing is fitted.
pub fn check(cal: &mut Calibration, file: &CalibrationFile, out: &Path, quiet: bool) -> Result<()> {
    let options = file.options()?;
    let start: Vec<f64> = cal.parameters.iter().map(|p| p.start).collect();
    let bar = progress_bar(quiet);
    attach_progress(cal, &bar);
    let id = cal.identifiability_at(&start, &options)?;
    bar.finish_and_clear();
    let id = id.ok_or_else(|| {
        anyhow!("the positions cannot be solved at the start values; move the starts (or use --global multistart)")
    })?;
    let path = out.join("identifiability.json");
    let mut v = identifiability_json(&id);
    v["at"] = json!("start");
    let mut set = ResultSet::new();
    set.write(&path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    set.commit()?;
    for u in &id.unidentified {
        eprintln!("warning: {}", u.note);
    }
    if !quiet {
        print!("{}", identifiability_text(&id));
        if id.unidentified.is_empty() {
            println!("every parameter is determined at the start values");
        }
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// The identifiability as calibration.json and identifiability.json hold it.
pub fn identifiability_json(id: &Identifiability) -> Value {
    let matrix = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|a| (0..m.ncols()).map(|b| m[(a, b)]).collect())
            .collect()
    };
    let sensitivity: serde_json::Map<String, Value> = id
        .names
        .iter()
        .zip(&id.sensitivity)
        .map(|(n, s)| (n.clone(), json!(s)))
        .collect();
    json!({
        "parameters": id.names,
        "values": id.values,
        "scaling": match id.scaling {
            pennate_calib::Scaling::Log => "columns ∂r/∂ln θ, each divided by its length",
            pennate_calib::Scaling::Range => "columns ∂r/∂(θ/(upper − lower)), each divided by its length",
        },
        "eigenvalues": id.eigenvalues,
        "eigenvectors": id.eigenvectors,
        "collinearity_index": if id.collinearity_index.is_finite() { json!(id.collinearity_index) } else { Value::Null },
        "correlation": id.correlation.as_ref().map(matrix),
        "sensitivity": sensitivity,
        "unidentified": id.unidentified.iter().map(|u| json!({"parameters": u.parameters, "note": u.note})).collect::<Vec<_>>(),
        "thresholds": {
            "collinearity_index": pennate_calib::identifiability::COLLINEARITY_LIMIT,
            "member_component": pennate_calib::identifiability::MEMBER_ABOVE,
            "insensitive_fraction": pennate_calib::identifiability::INSENSITIVE_BELOW,
        },
    })
}

/// The intervals of calibration.json: per parameter its linearised and
/// profile interval (an end `null` where the profile does not reach the level
/// inside the bounds) and the level.
pub fn intervals_json(intervals: &[Interval]) -> Value {
    let mut m = serde_json::Map::new();
    for i in intervals {
        let mut v = json!({
            "linearised": i.linearised,
            "profile": i.profile,
            "level": i.level,
        });
        if !i.notes.is_empty() {
            v["notes"] = json!(i.notes);
        }
        m.insert(i.name.clone(), v);
    }
    Value::Object(m)
}

/// The parameter values of a checkpoint (`--resume`), checked against the
/// calibration's parameters.
fn checkpoint_values(cal: &Calibration, checkpoint: &Path) -> Result<Vec<f64>> {
    let v: Value = serde_json::from_str(
        &std::fs::read_to_string(checkpoint)
            .with_context(|| format!("--resume: cannot read {}", checkpoint.display()))?,
    )
    .with_context(|| {
        format!(
            "--resume: {} is not a complete checkpoint (truncated or damaged); run without --resume to start again",
            checkpoint.display()
        )
    })?;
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

/// A spinner on a terminal (stderr), hidden with `quiet` or in a pipe.
fn progress_bar(quiet: bool) -> ProgressBar {
    use std::io::IsTerminal;
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").unwrap());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar.set_message("evaluating the start point");
    bar
}

/// The progress line of one evaluation: what is being done, the evaluation
/// count, this objective, the best, and the estimate of what is left.
fn progress_message(p: &pennate_calib::Progress) -> String {
    let what = match &p.phase {
        Phase::Screening => "multi-start screen".to_string(),
        Phase::Fitting { run, runs } if *runs > 1 => format!("fit (start {run} of {runs})"),
        Phase::Fitting { .. } => "fit".to_string(),
        Phase::Jacobian => "Jacobian at the optimum".to_string(),
        Phase::Profile { parameter } => format!("profile interval of {parameter}"),
    };
    let left = p
        .left_s
        // whole seconds: "about 42.00 s" claimed digits an estimate does not have
        .map(|s| format!(", about {:.0} s left", s.max(0.0).round().max(1.0)))
        .unwrap_or_default();
    format!(
        "{what}: {} evaluations, objective {}, best {}, {:.0} s elapsed{left}",
        p.evaluations,
        significant(p.objective),
        significant(p.best),
        p.elapsed_s
    )
}

/// Shows every evaluation on `bar`.
fn attach_progress(cal: &mut Calibration, bar: &ProgressBar) {
    let bar = bar.clone();
    cal.on_progress = Some(Box::new(move |p| bar.set_message(progress_message(p))));
}

/// The spinner, fed after every evaluation, and the checkpoint written after
/// every accepted iteration; the second value holds the last checkpoint write
/// error.
fn show_progress(
    cal: &mut Calibration,
    checkpoint: &Path,
    quiet: bool,
) -> (ProgressBar, Arc<Mutex<Option<String>>>) {
    let bar = progress_bar(quiet);
    attach_progress(cal, &bar);
    let names = cal.names();
    let ck = checkpoint.to_path_buf();
    let last_err: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
    let le = last_err.clone();
    cal.on_iteration = Some(Box::new(move |r| {
        let v = json!({"run": r.run, "iteration": r.iteration, "values": r.values, "names": names, "objective": r.cost.sqrt()});
        if let Err(e) = write_json(&ck, &v) {
            *le.lock().unwrap() = Some(e.to_string());
        }
    }));
    (bar, last_err)
}

/// calibration.json, positions.md, convergence.png and the position meshes,
/// written into `staged` for the output folder `out`.
fn write_calibration(
    cal: &Calibration,
    res: &CalibrationResult,
    intervals: &[Interval],
    staged: &Path,
    out: &Path,
) -> Result<()> {
    let meshes = write_position_meshes(cal, staged, out)?;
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
        let at_bound = p.is_at_bound(*v);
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
        "intervals": intervals_json(intervals),
        "identifiability": res.identifiability.as_ref().map(identifiability_json),
    });
    // only when there is something to say: a converged run's file is unchanged
    if !res.warnings.is_empty() {
        result["warnings"] = json!(res.warnings);
    }
    write_json(&staged.join("calibration.json"), &result)?;
    let md = staged.join("positions.md");
    pennate_io::atomic::write_atomic_bytes(&md, positions_markdown(&res.evaluation).as_bytes())
        .with_context(|| format!("cannot write {}", md.display()))?;
    let pts: Vec<(f64, f64)> = res
        .history
        .iter()
        .filter(|h| h.run > 0 && h.cost.is_finite())
        .enumerate()
        .map(|(i, h)| (i as f64 + 1.0, h.cost.sqrt()))
        .collect();
    if !pts.is_empty() {
        line_chart(
            &staged.join("convergence.png"),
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
    Ok(())
}

/// Refuses a run whose outputs in `out` (the per-position meshes and `names`)
/// would overwrite one of its inputs: a mesh named `position_1.exf` in the
/// output folder was replaced, and the next run silently fitted the wrong
/// geometry (issue 16 §1).
fn check_outputs(
    file: &CalibrationFile,
    path: &Path,
    out: &Path,
    names: &[&str],
    position_meshes: bool,
) -> Result<()> {
    let mut outputs: Vec<PathBuf> = names.iter().map(|n| out.join(n)).collect();
    for i in (1..=file.position.len()).filter(|_| position_meshes) {
        outputs.extend(crate::io_bridge::region_pair_files(
            out,
            &format!("position_{i}"),
        ));
    }
    pennate_io::paths::check_outputs(&file.input_files(path)?, &outputs)?;
    Ok(())
}

pub fn run_calibrate(args: CalibrateArgs) -> Result<()> {
    let mut file = CalibrationFile::read(&args.file)?;
    if let Some(g) = &args.global {
        file.optimizer.global = Some(g.clone());
    }
    let mut cal = file.build(&args.file)?;
    cal.set_memory_budget(Some(pennate_io::machine::memory_budget_bytes()));
    let out = file.output_dir(&args.file, args.out.as_deref());
    check_outputs(
        &file,
        &args.file,
        &out,
        &[
            "calibration.json",
            "positions.md",
            "convergence.png",
            "checkpoint.json",
            "identifiability.json",
        ],
        true,
    )?;
    if args.check {
        return check(&mut cal, &file, &out, args.quiet);
    }
    let res = calibrate(&mut cal, &file, &out, args.resume, args.quiet)?;
    print_result(&res, &out, args.quiet);
    Ok(())
}

/// The terminal summary of a calibration: warnings always (these values must
/// not be taken for an optimum, whatever --quiet says), the values with their
/// standard errors and the per-position table unless `quiet`.
pub fn print_result(calibrated: &Calibrated, out: &Path, quiet: bool) {
    let res = &calibrated.result;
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
    print!("{}", intervals_text(&calibrated.intervals));
    if let Some(id) = &res.identifiability {
        print!("{}", identifiability_text(id));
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
    cal.set_memory_budget(Some(pennate_io::machine::memory_budget_bytes()));
    let values = parameter_values(&cal, args.values.as_deref(), &args.set)?;
    if !(args.delta > 0.0 && args.delta < 1.0) {
        bail!(
            "--delta must be between 0 and 1 (a fraction), got {}",
            args.delta
        );
    }
    let out = file.output_dir(&args.file, args.out.as_deref());
    check_outputs(
        &file,
        &args.file,
        &out,
        &["sensitivity.md", "sensitivity.json"],
        false,
    )?;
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
    let mut set = ResultSet::in_folder(out)?;
    set.write(&out.join("sensitivity.md"), md.as_bytes())?;
    let json = serde_json::to_string_pretty(&sensitivity_json(&table, delta))?;
    set.write(&out.join("sensitivity.json"), json.as_bytes())?;
    set.commit()?;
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
    cal.set_memory_budget(Some(pennate_io::machine::memory_budget_bytes()));
    let values = parameter_values(&cal, args.values.as_deref(), &args.set)?;
    let out = file
        .output_dir(&args.file, args.out.as_deref())
        .join("prediction");
    check_outputs(
        &file,
        &args.file,
        &out,
        &["positions.md", "prediction.json"],
        true,
    )?;
    let ev = cal.evaluate(&values, &file.weights());
    let md = positions_markdown(&ev);
    print!("{md}");
    let mut set = ResultSet::in_folder(&out)?;
    let staged = set.folder(&out)?;
    let meshes = write_position_meshes(&cal, &staged, &out)?;
    set.write(&out.join("positions.md"), md.as_bytes())?;
    let mut params = serde_json::Map::new();
    for (p, v) in cal.parameters.iter().zip(&values) {
        params.insert(p.name.clone(), json!(v));
    }
    let json = json!({"parameters": params, "evaluation": evaluation_json(&ev), "files": meshes});
    set.write(
        &out.join("prediction.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    set.commit()?;
    eprintln!(
        "wrote {} position meshes (EX + VTU), positions.md and prediction.json in {}",
        meshes.len() / 2,
        out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The terminal's progress line names the phase, the counts and the
    /// estimate with four significant digits (issue 18 §4; the spinner itself
    /// needs a terminal and is not driven here).
    #[test]
    fn the_progress_line_names_phase_counts_objective_best_and_time_left() {
        let p = pennate_calib::Progress {
            phase: Phase::Profile {
                parameter: "a11".into(),
            },
            evaluations: 37,
            objective: 0.111_634,
            best: 0.111_598,
            elapsed_s: 12.4,
            left_s: Some(41.7),
        };
        assert_eq!(
            progress_message(&p),
            "profile interval of a11: 37 evaluations, objective 0.1116, best 0.1116, 12 s elapsed, about 42 s left"
        );
        let first = pennate_calib::Progress {
            phase: Phase::Fitting { run: 2, runs: 3 },
            left_s: None,
            objective: f64::INFINITY,
            ..p
        };
        assert_eq!(
            progress_message(&first),
            "fit (start 2 of 3): 37 evaluations, objective inf, best 0.1116, 12 s elapsed"
        );
    }
}
