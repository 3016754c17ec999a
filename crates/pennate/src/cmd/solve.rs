//! `pennate solve problem.toml`: one static finite-elasticity problem.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use pennate_mech::{NewtonRecord, Solution, Solver};
use serde_json::json;

use pennate_project::ProblemFile;

/// Solve a large-deformation incompressible problem described by a TOML file.
///
/// Units: lengths mm, stresses and pressures MPa, forces N. Writes
/// OUT/result.json (probes, volume change, Newton history, timings) and the
/// deformed mesh with displacement, pressure, strains and stresses.
#[derive(Args, Debug)]
#[command(
    after_help = "The problem file: docs/problem-file.md (every key, unit and default, with a complete example). Writes OUT/result.json and OUT/deformed.exf, OUT/deformed.vtu."
)]
pub struct SolveArgs {
    /// Problem file (TOML).
    pub problem: PathBuf,
    /// Output folder (overrides [output].dir; default `out` beside the problem file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

fn record_json(r: &NewtonRecord) -> serde_json::Value {
    json!({
        "increment": r.increment,
        "load": r.load,
        "iteration": r.iteration,
        "residual_force_N": r.residual_force,
        "residual_volume_mm3": r.residual_volume,
        "update_mm": r.update,
        "step_length": r.step_length,
        "rejected_trials": r.rejected.iter().map(ToString::to_string).collect::<Vec<_>>(),
    })
}

/// The `[[probe]]` results: deformed positions and reactions, in file order.
fn probes_json(
    file: &ProblemFile,
    solver: &Solver,
    sol: &Solution,
    faces: &std::collections::BTreeMap<String, Vec<pennate_mesh::FaceRef>>,
) -> Result<Vec<serde_json::Value>> {
    let mut probes = Vec::new();
    for (i, p) in file.probe.iter().enumerate() {
        if let Some(pt) = p.point {
            let d = solver.deformed_position(sol, pt).with_context(|| {
                format!("probe[{i}]: point {pt:?} is outside the reference mesh")
            })?;
            probes.push(json!({"point": pt, "deformed": d}));
        } else if let Some(r) = &p.reaction {
            let f = solver.reaction(sol, &faces[r]);
            probes.push(json!({"reaction": r, "force": f}));
        }
    }
    Ok(probes)
}

/// result.json without its timings.
fn result_json(
    solver: &Solver,
    sol: &Solution,
    probes: Vec<serde_json::Value>,
    files: Vec<String>,
) -> serde_json::Value {
    let v0 = solver.reference_volume();
    let v = solver.deformed_volume(sol);
    json!({
        "probes": probes,
        "volume": {"reference_mm3": v0, "deformed_mm3": v, "relative_change": (v - v0) / v0},
        "newton": sol.history.iter().map(record_json).collect::<Vec<_>>(),
        "load_step_cuts": sol.cuts,
        "load_step_cut_reasons": sol.cut_reasons.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "unknowns": solver.unknowns(),
        "material": {
            "law": solver.law().name(),
            "isochoric": solver.law().is_isochoric(),
            "parameters": solver.law().parameters().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        },
        "files": files,
        "units": {"length": "mm", "stress": "MPa", "force": "N"},
    })
}

pub fn run(args: SolveArgs) -> Result<()> {
    let t0 = Instant::now();
    let file = ProblemFile::read(&args.problem)?;
    let base = args
        .problem
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_default();
    let out_dir = file.output_dir(&args.problem, args.out.as_deref(), "out");
    let (built, _mesh) = file
        .build(&base)
        .with_context(|| format!("in problem file {}", args.problem.display()))?;
    let mut solver = Solver::new(built.problem).context("setting up the problem")?;
    let setup = t0.elapsed().as_secs_f64();
    if !args.quiet {
        eprintln!(
            "pennate solve: {} elements, {} unknowns, law {}, {} load step(s)",
            solver.mesh().element_count(),
            solver.unknowns(),
            solver.law().name(),
            built.options.load_steps
        );
    }
    let quiet = args.quiet;
    solver.set_progress(Box::new(move |r: &NewtonRecord| {
        if !quiet {
            eprintln!(
                "  load {:.4}  iteration {:2}  |R| = {:.3e} N  |R_vol| = {:.3e} mm³  |du| = {:.3e} mm  step {:.3}",
                r.load, r.iteration, r.residual_force, r.residual_volume, r.update, r.step_length
            );
        }
    }));
    let t1 = Instant::now();
    let sol = solver.solve(&built.options)?;
    let solve_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let probes = probes_json(&file, &solver, &sol, &built.faces)?;
    let v0 = solver.reference_volume();
    let v = solver.deformed_volume(&sol);
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mesh_files =
        crate::io_bridge::write_solution(&solver, &sol, &out_dir, file.output.resolution()?)?;
    let output_s = t2.elapsed().as_secs_f64();
    let mut result = result_json(&solver, &sol, probes.clone(), mesh_files);
    result["timings_s"] = json!({"setup": setup, "solve": solve_s, "output": output_s, "total": t0.elapsed().as_secs_f64()});
    let path = out_dir.join("result.json");
    pennate_io::atomic::write_atomic_bytes(
        &path,
        serde_json::to_string_pretty(&result)?.as_bytes(),
    )
    .with_context(|| format!("cannot write {}", path.display()))?;
    if !args.quiet {
        for p in &probes {
            eprintln!("  probe {p}");
        }
        eprintln!(
            "  volume change {:.2e}; wrote {} ({:.2} s)",
            (v - v0) / v0,
            path.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
