//! `pennate primitive`: the ultrasound muscle primitive's force calibration
//! per subject (issue 13 §3; the file form in `pennate_project::primitive`,
//! the numbers in `pennate_calib::primitive`, the plots in
//! `pennate_report::primitive`) and the synthetic four-subject demo with known
//! truth (§5; its data from `pennate_demo::primitive`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use pennate_calib::primitive::{
    EnergyCurves, SubjectSummary, curve_strain_limit, energy_curves, mean_sd, summarise,
};
use pennate_io::result_set::ResultSet;
use pennate_project::PrimitiveFile;
use pennate_report::primitive::{SubjectPlot, forces_png, primitive_markdown, strain_energy_png};
use serde_json::{Value, json};

#[derive(Subcommand)]
pub enum PrimitiveCommand {
    Calibrate(CalibrateArgs),
    Demo(DemoArgs),
}

/// Fit the primitive's fibre pole (a11) per subject to the muscle force
/// measured at each host-mesh stage.
///
/// FILE is a primitive calibration file (docs/calibration-file.md, "Primitive
/// calibration"): the primitive's problem file and, per subject, a `pennate
/// hostmesh fit` folder whose stage-K.exf move the driven faces, and the force
/// (N) measured at each stage. Writes into the output folder primitive.json
/// (fitted value, standard error, force per stage and its error in %),
/// report.md, strain_energy.png (W11 and W22/W33 against strain for every
/// subject, thesis Fig. 6-6) and forces.png (computed against measured).
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The primitive calibration file (TOML).
    pub file: PathBuf,
    /// Output folder (overrides [output].dir; default `primitive` beside FILE).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print nothing but errors and warnings.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Run a synthetic primitive set with known a11 end to end.
///
/// Four subjects' landmarks made from a known deformation plus noise (0.2 mm)
/// and forces made with a known a11 each; `pennate hostmesh fit` per subject,
/// then `pennate primitive calibrate`. OUT/primitive/report.md shows
/// recovered against true a11.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (inputs in OUT/sK and OUT/primitive.toml, results in
    /// OUT/primitive).
    #[arg(long, default_value = "pennate-primitive-demo", value_name = "DIR")]
    pub out: PathBuf,
    /// How many of the four subjects (1–4).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub subjects: u32,
    /// How many of the stretch stages 25, 50, 75, 100 % (1–4; fewer for a
    /// quick run).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub stages: u32,
    /// Noise of the digitised targets, mm per coordinate (Gaussian; 0 for a
    /// noise-free check of the pipeline).
    #[arg(long, default_value_t = 0.2, value_name = "MM")]
    pub noise: f64,
    /// Print nothing but errors and warnings.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(cmd: PrimitiveCommand) -> Result<()> {
    match cmd {
        PrimitiveCommand::Calibrate(a) => calibrate(&a.file, a.out.as_deref(), a.quiet).map(|_| ()),
        PrimitiveCommand::Demo(a) => demo(&a),
    }
}

/// One subject's fit: its name, values, summary.
struct Fitted {
    name: String,
    parameter: String,
    value: f64,
    true_value: Option<f64>,
    summary: SubjectSummary,
    stage_files: Vec<PathBuf>,
    evaluations: usize,
    converged: bool,
    reason: String,
    seconds: f64,
}

/// `pennate primitive calibrate`; returns the output folder and primitive.json.
pub fn calibrate(file: &Path, over: Option<&Path>, quiet: bool) -> Result<(PathBuf, Value)> {
    let t0 = Instant::now();
    let pf = PrimitiveFile::read(file)?;
    let mut cals = Vec::new();
    for i in 0..pf.subject.len() {
        cals.push(pf.build(i, file)?);
    }
    let out = pf.output_dir(file, over);
    let names = [
        "primitive.json",
        "report.md",
        "strain_energy.png",
        "forces.png",
    ];
    let outputs: Vec<PathBuf> = names.iter().map(|n| out.join(n)).collect();
    pennate_io::paths::check_outputs(&pf.input_files(file)?, &outputs)?;
    let mut set = ResultSet::in_folder(&out)?;
    let mut fits = Vec::new();
    for (i, (cf, cal)) in cals.iter_mut().enumerate() {
        let s = &pf.subject[i];
        if !quiet {
            eprintln!(
                "subject {}/{} `{}`: fitting {} to {} stage forces …",
                i + 1,
                pf.subject.len(),
                s.name,
                pf.parameter().name,
                s.forces.len()
            );
        }
        let res = cal.run(&cf.options()?)?;
        for w in &res.warnings {
            eprintln!("warning: subject `{}`: {w}", s.name);
        }
        fits.push(Fitted {
            name: s.name.clone(),
            parameter: pf.parameter().name,
            value: res.values[0],
            true_value: s.true_value,
            summary: summarise(cal, &res)?,
            stage_files: pf.stage_files(i, file)?,
            evaluations: res.evaluations,
            converged: res.converged,
            reason: res.reason.clone(),
            seconds: res.seconds,
        });
    }
    let staged = set.folder(&out)?;
    let report = write_report(&staged, &fits, t0.elapsed().as_secs_f64())?;
    set.commit()?;
    if !quiet {
        print_table(&fits);
        for p in &outputs {
            println!("wrote {}", p.display());
        }
    }
    Ok((out, report))
}

/// The fitted laws' curves on one strain range (up to 0.8 of the smallest
/// pole, at most 0.3).
fn curves(fits: &[Fitted]) -> Vec<EnergyCurves> {
    let laws: Vec<&dyn pennate_mech::Law> = fits.iter().map(|f| &*f.summary.law).collect();
    let limit = curve_strain_limit(&laws, 0.3);
    laws.iter()
        .filter_map(|l| energy_curves(*l, limit, 61))
        .collect()
}

/// primitive.json, report.md and the two PNGs into `dir`; returns the JSON.
fn write_report(dir: &Path, fits: &[Fitted], seconds: f64) -> Result<Value> {
    let curves = curves(fits);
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
        "files": ["primitive.json", "report.md", "strain_energy.png", "forces.png"],
        "units": {"force": "N", "energy": "MPa", "length": "mm"},
        "seconds": seconds,
    });
    let mut text = serde_json::to_string_pretty(&report)?;
    text.push('\n');
    std::fs::write(dir.join("primitive.json"), text)?;
    std::fs::write(dir.join("report.md"), primitive_markdown(&report))?;
    let forces: Vec<Vec<(f64, f64)>> = fits
        .iter()
        .map(|f| {
            (f.summary.stages.iter())
                .filter_map(|s| Some((s.measured_n, s.computed_n?)))
                .collect()
        })
        .collect();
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
    strain_energy_png(&dir.join("strain_energy.png"), &plots)?;
    forces_png(&dir.join("forces.png"), &plots)?;
    Ok(report)
}

fn subject_json(f: &Fitted, c: &EnergyCurves) -> Value {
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

fn print_table(fits: &[Fitted]) {
    for f in fits {
        let se = f.summary.standard_errors.as_ref().map(|s| s[0]);
        let se = se.map(|v| format!(" ± {v:.5}")).unwrap_or_default();
        let truth = f
            .true_value
            .map(|t| format!(" (true {t})"))
            .unwrap_or_default();
        let rms = f
            .summary
            .rms_error_percent
            .map(|r| format!("{r:.3}"))
            .unwrap_or("—".into());
        println!(
            "{}: {} = {:.5}{se}{truth}; force error RMS {rms} % over {} stages",
            f.name,
            f.parameter,
            f.value,
            f.summary.stages.len()
        );
    }
}

/// `pennate primitive demo`.
fn demo(a: &DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    if !a.quiet {
        eprintln!("== synthetic primitive subjects → {}", a.out.display());
    }
    if !(a.noise.is_finite() && a.noise >= 0.0) {
        anyhow::bail!("--noise {}: expected a noise level ≥ 0 in mm", a.noise);
    }
    let subjects = pennate_demo::primitive::write_primitive_demo(
        &a.out,
        a.subjects as usize,
        a.stages as usize,
        Some(a.noise),
    )?;
    if !a.quiet {
        println!("wrote {}", a.out.join("primitive.toml").display());
        println!("wrote {}", a.out.join("primitive-problem.toml").display());
        for s in &subjects {
            println!(
                "wrote {} (landmarks, targets, fibre points)",
                s.dir.display()
            );
        }
    }
    for s in &subjects {
        if !a.quiet {
            eprintln!("== hostmesh fit: {}", s.name);
        }
        let written = super::hostmesh::fit(super::hostmesh::FitArgs {
            landmarks: s.rest.clone(),
            targets: s.targets.clone(),
            fibre_points: Some(s.points.clone()),
            host: None,
            host_box: None,
            elements: "3,1,1".into(),
            basis: "quadratic-lagrange".into(),
            pad: 3.0,
            smoothing: "thesis".into(),
            free_volume: false,
            volume_penalty: None,
            out: s.dir.join("hostmesh"),
            resolution: 4,
            quiet: true,
        })?;
        if !a.quiet {
            println!(
                "wrote {} files in {}",
                written.len(),
                s.dir.join("hostmesh").display()
            );
        }
    }
    if !a.quiet {
        eprintln!("== primitive calibrate");
    }
    let (out, _) = calibrate(&a.out.join("primitive.toml"), None, a.quiet)?;
    if !a.quiet {
        println!(
            "demo done in {:.1} s; recovered against true a11 in {}",
            t0.elapsed().as_secs_f64(),
            out.join("report.md").display()
        );
    }
    Ok(())
}
