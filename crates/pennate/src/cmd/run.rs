//! `pennate run subject.toml`: the whole chain for one subject — DTI → fibre samples
//! → surface fit of the rest shape → fibre-field fit → calibration → sensitivity →
//! (with `[contraction]`) an active contraction → report — each stage in its
//! own folder, skipping stages whose inputs have not changed. The subject file
//! is `pennate_project::SubjectFile` (docs/subject-file.md).
//!
//! Every stage runs the same pennate command a user would type, with its inputs
//! and options written down in the stage folder, so a stage can be inspected and
//! rerun by hand.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use pennate_report::RunOutcome;

use crate::cmd::{calibrate, dti, fit, solve};
use serde_json::{Value, json};

use pennate_project::calibration::{CalibrationFile, OutputSpec as CalOutput};
use pennate_project::problem::{FibreSpec, MeshSpec, OutputSpec, ProblemFile};
use pennate_project::subject::SubjectFile;

/// Run the whole chain for one subject: DTI, surface fit, fibre fit, calibration,
/// sensitivity, (with [contraction]) an active contraction, report. Stages whose inputs have not changed since the last run are
/// skipped (delete a stage folder, or pass --force, to redo it).
///
/// The subject file (TOML) is documented key by key, with a complete example, in
/// docs/subject-file.md; its [[position]] and [[parameter]] tables are those of the
/// calibration file (docs/calibration-file.md), its [mechanics] those of the problem
/// file (docs/problem-file.md). Units: mm, MPa, N.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Subject file (TOML; see docs/subject-file.md).
    pub subject: PathBuf,
    /// Output folder (default: [output].dir, or `run` beside the subject file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Redo every stage.
    #[arg(long)]
    pub force: bool,
}

/// FNV-1a, 64 bit: a stable fingerprint of a stage's inputs (stage state files
/// must compare equal across runs and builds, which std's hasher does not promise).
struct Fingerprint(u64);

impl Fingerprint {
    fn new() -> Fingerprint {
        Fingerprint(0xcbf29ce484222325)
    }
    fn bytes(&mut self, b: &[u8]) -> &mut Self {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
        // separator, so concatenations differ
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x100000001b3);
        self
    }
    fn file(&mut self, p: &Path) -> Result<&mut Self> {
        let b = std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?;
        Ok(self.bytes(&b))
    }
    fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// A stage folder with its state file `stage.json`.
struct Stage {
    name: &'static str,
    dir: PathBuf,
    fingerprint: String,
}

impl Stage {
    fn up_to_date(&self, outputs: &[&str]) -> bool {
        let Ok(text) = std::fs::read_to_string(self.dir.join("stage.json")) else {
            return false;
        };
        let Ok(v) = serde_json::from_str::<Value>(&text) else {
            return false;
        };
        v["inputs"].as_str() == Some(self.fingerprint.as_str())
            && outputs.iter().all(|o| self.dir.join(o).exists())
    }
    fn done(&self, seconds: f64) -> Result<()> {
        let v = json!({"stage": self.name, "inputs": self.fingerprint, "seconds": seconds});
        let path = self.dir.join("stage.json");
        pennate_io::atomic::write_atomic_bytes(&path, serde_json::to_string_pretty(&v)?.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(())
    }
    fn last_seconds(&self) -> f64 {
        std::fs::read_to_string(self.dir.join("stage.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .and_then(|v| v["seconds"].as_f64())
            .unwrap_or(0.0)
    }
}

/// `text` with the run folder's absolute path replaced by a placeholder: the
/// stage files name the files of earlier stages by absolute path, and a
/// fingerprint that held it made a copied or moved run folder redo every
/// stage (issue 16 §2). The contents of those files are fingerprinted by
/// the stages that wrote them.
fn without_run_folder(text: &str, out: &Path) -> String {
    let out = out.display().to_string();
    if out.is_empty() {
        return text.to_string();
    }
    text.replace(&out, "<run folder>")
}

fn abs(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// Runs (or skips) one stage.
fn stage(
    out: &Path,
    name: &'static str,
    fp: Fingerprint,
    outputs: &[&str],
    force: bool,
    log: &mut Vec<(String, f64, bool)>,
    body: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    let dir = out.join(name);
    let st = Stage {
        name,
        dir: dir.clone(),
        fingerprint: fp.hex(),
    };
    if !force && st.up_to_date(outputs) {
        eprintln!("== {name}: up to date, skipped");
        log.push((name.to_string(), st.last_seconds(), true));
        return Ok(());
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // a stage that fails half-way must not look done to the next run
    match std::fs::remove_file(dir.join("stage.json")) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("cannot reset {}", dir.display())),
    }
    eprintln!("== {name}");
    let t = Instant::now();
    body(&dir).with_context(|| format!("stage `{name}` failed"))?;
    let secs = t.elapsed().as_secs_f64();
    st.done(secs)?;
    log.push((name.to_string(), secs, false));
    Ok(())
}

/// One run of the chain: the subject, where it lives and where it goes, and
/// the stages done so far (name, seconds, skipped).
struct Chain<'a> {
    subject: &'a SubjectFile,
    base: PathBuf,
    out: PathBuf,
    force: bool,
    plan: StagePlan,
    log: Vec<(String, f64, bool)>,
}

impl Chain<'_> {
    fn stage(
        &mut self,
        name: &'static str,
        fp: &Fingerprint,
        outputs: &[&str],
        body: impl FnOnce(&Path) -> Result<()>,
    ) -> Result<()> {
        stage(
            &self.out,
            name,
            Fingerprint(fp.0),
            outputs,
            self.force,
            &mut self.log,
            body,
        )
    }

    /// Stage 1, DTI → fibre samples; returns the stage's fingerprint.
    fn dti(&mut self) -> Result<Fingerprint> {
        let mut fp = Fingerprint::new();
        let fit = &self.plan.dti_fit;
        for p in [&fit.dwi, &fit.bval, &fit.bvec].into_iter().flatten() {
            fp.file(p)?;
        }
        fp.bytes(toml::to_string(&self.subject.dti)?.as_bytes());
        let (fit, fibres) = (self.plan.dti_fit.clone(), self.plan.dti_fibres.clone());
        self.stage("dti", &fp, &["fibres.csv", "fit/qa.json"], |_| {
            dti::fit(fit)?;
            dti::fibres(fibres)
        })?;
        Ok(fp)
    }

    /// Stage 2, surface fit of the rest shape.
    fn surface(&mut self) -> Result<Fingerprint> {
        let mut fp = Fingerprint::new();
        fp.file(&self.plan.surface.io.mesh)?
            .file(&self.plan.surface.points)?
            .bytes(toml::to_string(&self.subject.surface)?.as_bytes());
        let args = self.plan.surface.clone();
        self.stage("surface", &fp, &["muscle.exf", "fit.json"], |_| {
            fit::surface(args)
        })?;
        Ok(fp)
    }

    /// Stage 3, fibre field on the fitted mesh.
    fn fibres(&mut self, dti: &Fingerprint, surface: &Fingerprint) -> Result<Fingerprint> {
        let mut fp = Fingerprint::new();
        fp.bytes(&dti.0.to_le_bytes())
            .bytes(&surface.0.to_le_bytes())
            .bytes(toml::to_string(&self.subject.fibres)?.as_bytes());
        let args = self.plan.fibres.clone();
        self.stage("fibres", &fp, &["muscle.exf", "fibres.json"], |_| {
            fit::fibres(args)
        })?;
        Ok(fp)
    }

    /// Stage 4, calibration on the fitted mesh with the fitted fibres: the
    /// problem and calibration files are written for a rerun by hand, and the
    /// calibration runs on the same values in memory.
    fn calibration(
        &mut self,
        fibres: &Fingerprint,
        problem: &ProblemFile,
        calib: &CalibrationFile,
    ) -> Result<Fingerprint> {
        let problem_text = toml::to_string(problem)?;
        let calib_text = toml::to_string(calib)?;
        let mut fp = Fingerprint::new();
        fp.bytes(&fibres.0.to_le_bytes())
            .bytes(without_run_folder(&problem_text, &self.out).as_bytes())
            .bytes(without_run_folder(&calib_text, &self.out).as_bytes());
        for p in &calib.position {
            if let Some(pts) = &p.target.points {
                fp.file(pts)?;
            }
        }
        let calib_path = self.out.join("calibration/calib.toml");
        self.stage("calibration", &fp, &["calibration.json"], |dir| {
            let mut files = pennate_io::result_set::ResultSet::new();
            files.write(&dir.join("base.toml"), problem_text.as_bytes())?;
            files.write(&calib_path, calib_text.as_bytes())?;
            files.commit()?;
            let mut cal = calib.build_with_problem(problem, dir, &calib_path)?;
            cal.set_memory_budget(Some(pennate_io::machine::memory_budget_bytes()));
            let res = calibrate::calibrate(&mut cal, calib, dir, false, false)?;
            calibrate::print_result(&res, dir, false);
            Ok(())
        })?;
        Ok(fp)
    }

    /// Stage 5, sensitivity at the calibrated values.
    fn sensitivity(
        &mut self,
        calibrated: &Fingerprint,
        problem: &ProblemFile,
        calib: &CalibrationFile,
    ) -> Result<()> {
        let delta = self.subject.sensitivity.delta.unwrap_or(0.1);
        let mut fp = Fingerprint::new();
        fp.bytes(&calibrated.0.to_le_bytes())
            .bytes(&delta.to_le_bytes());
        let cal_dir = self.out.join("calibration");
        self.stage("sensitivity", &fp, &["sensitivity.json"], |dir| {
            let mut cal =
                calib.build_with_problem(problem, &cal_dir, &cal_dir.join("calib.toml"))?;
            cal.set_memory_budget(Some(pennate_io::machine::memory_budget_bytes()));
            let values =
                calibrate::parameter_values(&cal, Some(&cal_dir.join("calibration.json")), &[])?;
            calibrate::sensitivity(&mut cal, calib, &values, delta, dir)
        })
    }
}

/// The folders and files of a run folder that the stages and the report
/// replace.
const STAGE_OUTPUTS: [&str; 10] = [
    "dti",
    "surface",
    "fibres",
    "calibration",
    "sensitivity",
    "contraction",
    "report",
    "report.md",
    "report.html",
    "summary.json",
];

/// Refuses a subject whose input files lie where a stage writes (issue 16
/// §1): a stage would replace them, and the next run would read its own
/// output as the measurement.
fn check_inputs_outside_stages(
    plan: &StagePlan,
    calib: &CalibrationFile,
    out: &Path,
) -> Result<()> {
    let fit = &plan.dti_fit;
    let inputs = [&fit.dwi, &fit.bval, &fit.bvec]
        .into_iter()
        .flatten()
        .chain([&plan.surface.io.mesh, &plan.surface.points])
        .chain(
            calib
                .position
                .iter()
                .filter_map(|p| p.target.points.as_ref()),
        );
    let stages: Vec<PathBuf> = STAGE_OUTPUTS
        .iter()
        .map(|s| pennate_io::paths::resolve(&out.join(s)))
        .collect();
    for input in inputs {
        let r = pennate_io::paths::resolve(input);
        if let Some(s) = stages.iter().find(|s| r.starts_with(s)) {
            bail!(
                "{}: this input lies in {}, which the run replaces; move it out of the run folder \
                 or choose another output folder",
                input.display(),
                s.display()
            );
        }
    }
    Ok(())
}

/// Refuses a subject the chain cannot calibrate (before any folder is made).
fn check_runnable(subject: &SubjectFile, subject_path: &Path) -> Result<()> {
    if subject.position.is_empty() || subject.parameter.is_empty() {
        bail!(
            "{}: a subject needs [[position]] and [[parameter]] entries for the calibration",
            subject_path.display()
        );
    }
    Ok(())
}

impl Chain<'_> {
    /// Stage 6, with `[contraction]`: the calibrated muscle contracting over
    /// time, run as `pennate solve contraction/problem.toml` (written with the
    /// calibrated values, so it can be rerun by hand).
    fn contraction(
        &mut self,
        calibrated: &Fingerprint,
        problem: &ProblemFile,
        calibration: &Value,
    ) -> Result<()> {
        let Some(c) = &self.subject.contraction else {
            // a run folder reused after `[contraction]` was removed from the
            // subject file must not keep (and report) the earlier one; the
            // folder is the run's own (inputs there are refused up front)
            let dir = self.out.join("contraction");
            if dir.exists() {
                std::fs::remove_dir_all(&dir)
                    .with_context(|| format!("cannot remove {}", dir.display()))?;
                eprintln!(
                    "== contraction: the subject file has no [contraction]; removed the earlier stage {}",
                    dir.display()
                );
            }
            return Ok(());
        };
        let fitted: Vec<(String, f64)> = self
            .subject
            .parameter
            .iter()
            .filter_map(|p| {
                let v = calibration["parameters"][&p.name]["fitted"].as_f64()?;
                Some((p.name.clone(), v))
            })
            .collect();
        let text = toml::to_string(&c.problem(problem, &fitted)?)?;
        let mut fp = Fingerprint::new();
        fp.bytes(&calibrated.0.to_le_bytes()).bytes(text.as_bytes());
        let outputs = ["problem.toml", "probes.csv", "series.pvd", "result.json"];
        self.stage("contraction", &fp, &outputs, |dir| {
            let path = dir.join("problem.toml");
            pennate_io::atomic::write_atomic_bytes(&path, text.as_bytes())?;
            solve::run(solve::SolveArgs {
                problem: path,
                out: Some(dir.to_path_buf()),
                quiet: false,
                restart: None,
            })
        })
    }
}

/// Runs the chain for `subject_path` into `out`.
pub fn run_subject(subject_path: &Path, out: &Path, force: bool) -> Result<RunOutcome> {
    let subject = SubjectFile::read(subject_path)?;
    // absolute, because the stages' own files (calib.toml in OUT/calibration)
    // resolve relative paths against their own folders
    let base = std::path::absolute(subject_path)
        .with_context(|| format!("cannot resolve {}", subject_path.display()))?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    check_runnable(&subject, subject_path)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = out
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", out.display()))?;
    let plan = StagePlan::new(&subject, &base, &out)?;
    let mut chain = Chain {
        subject: &subject,
        base,
        out,
        force,
        plan,
        log: Vec::new(),
    };
    let problem = calibration_problem(&subject, &chain.out);
    let calib = calibration_file(&subject, &chain.base);
    check_inputs_outside_stages(&chain.plan, &calib, &chain.out)?;
    let dti = chain.dti()?;
    let surface = chain.surface()?;
    let fibres = chain.fibres(&dti, &surface)?;
    let calibrated = chain.calibration(&fibres, &problem, &calib)?;
    chain.sensitivity(&calibrated, &problem, &calib)?;
    let cal_json = chain.out.join("calibration/calibration.json");
    let calibration: Value = serde_json::from_str(
        &std::fs::read_to_string(&cal_json)
            .with_context(|| format!("cannot read {}", cal_json.display()))?,
    )
    .with_context(|| format!("{} is not JSON", cal_json.display()))?;
    chain.contraction(&calibrated, &problem, &calibration)?;
    Ok(RunOutcome {
        out: chain.out,
        stages: chain.log,
        calibration,
    })
}

/// The typed arguments of the DTI and fitting stages, built and checked from
/// the subject file before any stage runs (a bad choice fails at once).
struct StagePlan {
    dti_fit: dti::FitArgs,
    dti_fibres: dti::FibreArgs,
    surface: fit::SurfaceArgs,
    fibres: fit::FibresArgs,
}

/// A subject-file choice (`key = "value"`) as one of the command's values.
fn choice<T: ValueEnum>(value: &str, key: &str) -> Result<T> {
    T::from_str(value, true).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value().map(|p| p.get_name().to_string()))
            .collect();
        anyhow!("{key} = \"{value}\": expected one of {}", names.join(", "))
    })
}

impl StagePlan {
    fn new(subject: &SubjectFile, base: &Path, out: &Path) -> Result<StagePlan> {
        let d = &subject.dti;
        let dti_dir = out.join("dti");
        let mut dti_fit = dti::FitArgs::new(
            abs(base, &d.dwi),
            abs(base, &d.bval),
            abs(base, &d.bvec),
            dti_dir.join("fit"),
        );
        if let Some(m) = &d.method {
            dti_fit.method = choice(m, "dti.method")?;
        }
        dti_fit.skip = vec!["voxels.csv".into()];
        let mut dti_fibres = dti::FibreArgs::new(dti_dir.join("fit"), dti_dir.join("fibres"));
        dti_fibres.fa_threshold = d.fa_threshold.unwrap_or(dti_fibres.fa_threshold);
        dti_fibres.s0_threshold = d.s0_threshold;
        dti_fibres.s0_threshold_frac = d.s0_threshold_frac;
        dti_fibres.average = d.average.clone();
        dti_fibres.orient = d.orient.clone();

        let sf = &subject.surface;
        let surface_dir = out.join("surface");
        let mut surface = fit::SurfaceArgs::new(
            abs(base, &sf.mesh),
            abs(base, &sf.points),
            surface_dir.join("muscle.exf"),
        );
        surface.io.report = Some(surface_dir.join("fit.json"));
        surface.iterations = sf.iterations.unwrap_or(4);
        surface.faces = sf.faces.clone();
        surface.smoothing = sf.smoothing.clone();
        if let Some(m) = &sf.mode {
            surface.mode = choice(m, "surface.mode")?;
        }

        let fs = &subject.fibres;
        let fibre_dir = out.join("fibres");
        let mut fibres = fit::FibresArgs::new(
            surface_dir.join("muscle.exf"),
            dti_dir.join("fibres.csv"),
            fibre_dir.join("muscle.exf"),
        );
        fibres.io.report = Some(fibre_dir.join("fibres.json"));
        fibres.basis = choice(fs.basis.as_deref().unwrap_or("linear"), "fibres.basis")?;
        fibres.form = choice(fs.form.as_deref().unwrap_or("vector"), "fibres.form")?;
        fibres.smoothing = fs.smoothing.clone();
        Ok(StagePlan {
            dti_fit,
            dti_fibres,
            surface,
            fibres,
        })
    }
}

/// The calibration stage's problem: the subject's mechanics on the fitted mesh
/// with the fitted fibre field.
fn calibration_problem(subject: &SubjectFile, out: &Path) -> ProblemFile {
    let m = &subject.mechanics;
    let muscle = out.join("fibres/muscle.exf");
    ProblemFile {
        mesh: MeshSpec {
            generator: None,
            file: Some(muscle.clone()),
            size: None,
            elements: None,
            basis: None,
            length: None,
            radii: None,
            bow: None,
            ends: None,
            apex: None,
        },
        material: m.material.clone(),
        fibres: Some(FibreSpec {
            sheet: m.sheet,
            field: Some(muscle),
            field_name: Some(fibre_field_name(&out.join("fibres/fibres.json"))),
            ..FibreSpec::default()
        }),
        active: m.active.clone(),
        activation: None,
        boundary: m.boundary.clone(),
        solver: m.solver.clone(),
        probe: Vec::new(),
        body: Vec::new(),
        contact: Vec::new(),
        output: OutputSpec::default(),
    }
}

/// The calibration stage's calibration file: the subject's positions (target
/// paths made absolute), parameters, objective and optimiser.
fn calibration_file(subject: &SubjectFile, base: &Path) -> CalibrationFile {
    let mut positions = subject.position.clone();
    for p in &mut positions {
        if let Some(pts) = &mut p.target.points {
            *pts = abs(base, pts);
        }
    }
    CalibrationFile {
        problem: PathBuf::from("base.toml"),
        position: positions,
        parameter: subject.parameter.clone(),
        objective: subject.objective.clone(),
        optimizer: subject.optimizer.clone(),
        uncertainty: subject.uncertainty.clone(),
        output: CalOutput {
            dir: Some(PathBuf::from(".")),
        },
    }
}

/// The fitted vector field's name from the fibre stage's report (default
/// `fibre_direction`).
fn fibre_field_name(report: &Path) -> String {
    std::fs::read_to_string(report)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v["vector_field"].as_str().map(str::to_string))
        .unwrap_or_else(|| "fibre_direction".to_string())
}

/// A finished run with its report written: the outcome, the truth it was
/// compared with (a synthetic subject's `[truth]`), and every stage with its time.
pub struct Reported {
    pub outcome: RunOutcome,
    pub truth: Option<pennate_report::Truth>,
    pub stages: Vec<(String, f64, bool)>,
}

/// Runs the chain for a subject file and writes `report.md`/`report.html` into
/// the run folder; `before` lists stages the caller ran first (the demo's
/// synthetic subject), for the stage table.
pub fn run_and_report(
    subject_path: &Path,
    out: &Path,
    force: bool,
    before: Vec<(String, f64, bool)>,
) -> Result<Reported> {
    let subject = SubjectFile::read(subject_path)?;
    check_runnable(&subject, subject_path)?;
    // one run at a time in a run folder: every stage and the report write
    // under it (the stages' own locks are re-entrant within this process)
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let _lock = pennate_io::result_set::FolderLock::acquire(out)?;
    let outcome = run_subject(subject_path, out, force)?;
    let rt = Instant::now();
    let base = subject_path.parent().unwrap_or(Path::new(""));
    let truth = subject
        .truth
        .as_ref()
        .map(|t| pennate_report::Truth::read(t, base, &outcome.out))
        .transpose()
        .context("[truth] of the subject file")?;
    let mut report = pennate_report::build(&outcome, truth.as_ref())?;
    let mut stages = before;
    stages.extend(outcome.stages.iter().cloned());
    stages.push(("report".into(), rt.elapsed().as_secs_f64(), false));
    pennate_report::write(&outcome.out, &mut report, &stages)?;
    Ok(Reported {
        outcome,
        truth,
        stages,
    })
}

/// Default output folder of a subject file: `[output].dir`, or `run`, beside it.
fn default_out(subject_path: &Path) -> Result<PathBuf> {
    let subject = SubjectFile::read(subject_path)?;
    let base = subject_path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    Ok(base.join(subject.output.dir.unwrap_or_else(|| PathBuf::from("run"))))
}

pub fn run(args: RunArgs) -> Result<()> {
    let out = match &args.out {
        Some(o) => o.clone(),
        None => default_out(&args.subject)?,
    };
    let t = Instant::now();
    let r = run_and_report(&args.subject, &out, args.force, Vec::new())?;
    let names: Vec<String> = r
        .stages
        .iter()
        .map(|(n, _, skipped)| {
            if *skipped {
                format!("{n} (up to date)")
            } else {
                n.clone()
            }
        })
        .collect();
    println!(
        "pennate run: {} stages ({}) in {:.1} s; report {}",
        r.stages.len(),
        names.join(", "),
        t.elapsed().as_secs_f64(),
        r.outcome.out.join("report.html").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SUBJECT: &str = r#"
[dti]
dwi = "dwi.nii.gz"
bval = "dwi.bval"
bvec = "dwi.bvec"
[surface]
mesh = "start.exf"
points = "surface.csv"
[mechanics.material]
law = "pole-zero"
preset = "rabbit"
"#;

    /// The subject file's `[uncertainty]` reaches the calibration stage, so a
    /// run can skip the profile intervals (issue 18: they were always on).
    #[test]
    fn the_subject_files_uncertainty_reaches_the_calibration_stage() {
        let base = Path::new("/subject");
        let default: SubjectFile = toml::from_str(SUBJECT).unwrap();
        let o = calibration_file(&default, base).interval_options().unwrap();
        assert!(o.profile);
        let text = format!("{SUBJECT}[uncertainty]\nprofile = false\nlevel = 0.9\n");
        let off: SubjectFile = toml::from_str(&text).unwrap();
        let o = calibration_file(&off, base).interval_options().unwrap();
        assert!(!o.profile);
        assert_eq!(o.level, 0.9);
    }
}
