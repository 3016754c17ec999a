//! `pennate solve problem.toml`: one static finite-elasticity problem.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use pennate_mech::{NewtonRecord, Solution, Solver};
use serde_json::json;

use pennate_io::result_set::ResultSet;
use pennate_project::ProblemFile;

use crate::cmd::series::{SeriesRun, probe_values, probes_json};

/// Solve a large-deformation incompressible problem described by a TOML file.
///
/// Units: lengths mm, stresses and pressures MPa, forces N. Writes
/// OUT/result.json (probes, volume change, Newton history, timings) and the
/// deformed mesh with displacement, pressure, strains and stresses.
#[derive(Args, Debug)]
#[command(
    after_help = "The problem file: docs/problem-file.md (every key, unit and default, with a complete example). Writes OUT/result.json and OUT/deformed.exf, OUT/deformed.vtu; with an [activation] history, one OUT/state_NNNN.exf/.vtu/.state per time, OUT/series.pvd (ParaView), OUT/probes.csv and OUT/result.json; with [[body]] tables also each body alone (OUT/deformed.BODY.exf/.vtu, OUT/state_NNNN.BODY.exf/.vtu, OUT/series.BODY.pvd)."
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
    /// Continue a sequence ([activation]) after this state file
    /// (OUT/state_NNNN.state of an earlier run) instead of starting at t = 0;
    /// the continuation (that state and the later ones) goes to --out, which
    /// must be another folder.
    #[arg(long, value_name = "STATE")]
    pub restart: Option<PathBuf>,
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

/// Per `[[body]]` (`bodies`: their names): its name, element count and
/// volume (reference, deformed, relative change), from the body's group of
/// elements, its law and support reaction.
pub(crate) fn bodies_json(solver: &Solver, sol: &Solution, bodies: &[String]) -> serde_json::Value {
    serde_json::Value::Array(
        bodies
            .iter()
            .map(|name| {
                let elements = solver
                    .mesh()
                    .group(name)
                    .map(|g| g.elements.clone())
                    .unwrap_or_default();
                let nodes = (solver.mesh().group(name)).map_or(&[][..], |g| &g.nodes[..]);
                let (v0, v) = solver.volumes_of(sol, &elements);
                let law = elements.first().map(|&e| solver.element_law(e));
                json!({
                    "name": name,
                    "elements": elements.len(),
                    "volume": {"reference_mm3": v0, "deformed_mm3": v, "relative_change": (v - v0) / v0},
                    "law": law.map(|l| l.name()),
                    "parameters": law.map(|l| l.parameters().into_iter().collect::<std::collections::BTreeMap<_, _>>()),
                    "support_reaction_N": solver.support_reaction_of_nodes(sol, nodes),
                })
            })
            .collect(),
    )
}

/// Per rigid `[[body]]`: its motion at full load and displacement at the
/// solution's load (mm), and the contact force on it (N: minus the forces
/// on the slaves of the pairs pressing on it).
pub(crate) fn rigid_bodies_json(
    rigid: &[pennate_project::body::RigidBody],
    masters: &[Option<String>],
    sol: &Solution,
    reports: &[pennate_mech::ContactReport],
) -> Vec<serde_json::Value> {
    (rigid.iter())
        .map(|r| {
            let mut entry = json!({
                "name": r.name,
                "rigid": true,
                "motion_mm": r.motion,
                "displacement_mm": r.displacement(sol.level.load),
                "contact_force_N": r.contact_force(masters, reports),
            });
            // only with a rotation, so translation-only outputs stay as they were
            if let (Some(rot), Some(deg)) = (r.rotation, r.rotation_deg) {
                entry["rotation_deg"] = json!(deg);
                entry["rotation_centre_mm"] = json!(rot.centre);
            }
            entry
        })
        .collect()
}

/// Per contact pair: method and relaxation of its multiplier updates (null
/// for a penalty pair), total force on the body (N), largest penetration
/// (mm), area in contact (mm², current).
pub(crate) fn contact_json(solver: &Solver, sol: &Solution) -> serde_json::Value {
    let pairs = solver.contact_pairs();
    let reports = solver.contact_report(sol);
    let relaxations = solver.contact_relaxations();
    let relaxation = |i: usize| relaxations[i].map(|r| r.name());
    serde_json::Value::Array(
        pairs
            .iter()
            .zip(&reports)
            .enumerate()
            .map(|(i, (p, r))| {
                json!({
                    "name": r.name,
                    "surface": p.surface.kind(),
                    "method": p.method.name(),
                    "relaxation": relaxation(i),
                    "force_N": r.force,
                    "max_penetration_mm": r.max_penetration,
                    "contact_area_mm2": r.contact_area,
                })
            })
            .chain(
                solver
                    .body_contact_pairs()
                    .iter()
                    .zip(reports.iter().skip(pairs.len()))
                    .enumerate()
                    .map(|(i, (p, r))| {
                        json!({
                            "name": r.name,
                            "surface": "body",
                            "slave_body": p.slave_body,
                            "master_body": p.master_body,
                            "method": p.method.name(),
                            "relaxation": relaxation(pairs.len() + i),
                            "force_N": r.force,
                            "max_penetration_mm": r.max_penetration,
                            "contact_area_mm2": r.contact_area,
                        })
                    }),
            )
            .collect(),
    )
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
    // no output may be an input (through links or relative paths): before any work
    let write_mesh = file.output.write_mesh != Some(false);
    // the bodies of the joined mesh; rigid bodies are written apart
    let body_names = file.deformable_body_names();
    let rigid_files = crate::io_bridge::rigid_body_files(&out_dir, "deformed", &file.body);
    let mut outputs = vec![out_dir.join("result.json")];
    if write_mesh {
        outputs.splice(
            0..0,
            crate::io_bridge::region_and_body_files(&out_dir, "deformed", &body_names)
                .into_iter()
                .chain(rigid_files.iter().cloned()),
        );
    }
    pennate_io::paths::check_outputs(&file.input_files(&args.problem), &outputs)?;
    let (built, _mesh) = file
        .build(&base)
        .with_context(|| format!("in problem file {}", args.problem.display()))?;
    let mut solver = Solver::new(built.problem).context("setting up the problem")?;
    if let Some(laws) = &built.body_laws {
        laws.apply(&mut solver).with_context(|| {
            format!(
                "in problem file {}, [body.material]",
                args.problem.display()
            )
        })?;
    }
    // body pairs reserve their tangent blocks in the pattern (a rebuild
    // keeps the memory budget, ordering and positions set below)
    for pair in built.body_contacts {
        solver
            .add_body_contact(pair)
            .with_context(|| format!("in problem file {}, [[contact]]", args.problem.display()))?;
    }
    // the factor is refused before it is computed if it would not fit
    solver.set_memory_budget(Some(pennate_io::machine::memory_budget_bytes()));
    solver.set_iterative_linear_solver(built.linear);
    solver.set_linear_ordering(built.ordering);
    solver.set_contact_relaxation(built.contact_relaxation);
    for (i, pair) in built.contacts.into_iter().enumerate() {
        solver.add_contact(pair).with_context(|| {
            format!(
                "in problem file {}, [[contact]] {i}",
                args.problem.display()
            )
        })?;
    }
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
    if let Some(plan) = &built.sequence {
        // a sequence writes each state as it is solved (a restart reads
        // them back), so it is not staged; the lock keeps a second run out
        let _lock = ResultSet::in_folder(&out_dir)?;
        let run = SeriesRun {
            probes: &built.probes,
            faces: &built.faces,
            plan,
            options: &built.options,
            out: &out_dir,
            resolution: file.output.resolution.unwrap_or(4),
            restart: args.restart.as_deref(),
            quiet: args.quiet,
            bodies: &body_names,
            body_ranges: &built.body_ranges,
        };
        return run_series(&mut solver, &run, setup, t0);
    }
    if let Some(r) = &args.restart {
        anyhow::bail!(
            "--restart {}: the problem has no [activation] history, so there is no sequence to continue",
            r.display()
        );
    }
    // Locked and staged before the solve: deformed.exf, deformed.vtu and
    // result.json replace an earlier run's together, or not at all.
    let mut set = ResultSet::in_folder(&out_dir)?;
    // a run with write_mesh = false leaves no older deformed.* beside it
    set.replaces_previous(&out_dir, "solve")?;
    if write_mesh {
        let body_files = crate::io_bridge::region_and_body_files(&out_dir, "deformed", &body_names);
        for p in body_files.iter().chain(&rigid_files) {
            set.stage(p)?; // a folder in the way is named now, not after the solve
        }
    }
    set.stage(&out_dir.join("result.json"))?;
    let staged = set.folder(&out_dir)?;
    let t1 = Instant::now();
    let sol = solver.solve(&built.options)?;
    let solve_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let probes = probes_json(&probe_values(&built.probes, &solver, &sol, &built.faces)?);
    let v0 = solver.reference_volume();
    let v = solver.deformed_volume(&sol);
    let mesh_files = if write_mesh {
        let resolution = file.output.resolution()?;
        crate::io_bridge::write_solution(&solver, &sol, &staged, resolution, &built.body_ranges)?;
        let (rigid, load) = (&built.rigid_bodies, sol.level.load);
        crate::io_bridge::write_rigid_bodies(rigid, load, &staged, "deformed", resolution)?;
        // the names the files will have once committed
        crate::io_bridge::region_and_body_files(&out_dir, "deformed", &body_names)
            .iter()
            .chain(&rigid_files)
            .map(|p| p.display().to_string())
            .collect()
    } else {
        Vec::new()
    };
    let output_s = t2.elapsed().as_secs_f64();
    let mut result = result_json(&solver, &sol, probes.clone(), mesh_files);
    if solver.has_contact() {
        result["contact"] = contact_json(&solver, &sol);
        if !solver.body_contact_pairs().is_empty() {
            result["contact_pattern_rebuilds"] = json!(solver.contact_pattern_rebuilds());
        }
    }
    if !file.body.is_empty() {
        result["bodies"] = bodies_json(&solver, &sol, &body_names);
        let reports = solver.contact_report(&sol);
        if let Some(list) = result["bodies"].as_array_mut() {
            let masters = &built.contact_masters;
            list.extend(rigid_bodies_json(
                &built.rigid_bodies,
                masters,
                &sol,
                &reports,
            ));
        }
    }
    result["timings_s"] = json!({"setup": setup, "solve": solve_s, "output": output_s, "total": t0.elapsed().as_secs_f64()});
    let path = out_dir.join("result.json");
    set.write(&path, serde_json::to_string_pretty(&result)?.as_bytes())?;
    set.commit()?;
    if !args.quiet {
        for p in &probes {
            eprintln!("  probe {p}");
        }
        for (p, r) in solver
            .contact_pairs()
            .iter()
            .zip(solver.contact_report(&sol))
        {
            eprintln!(
                "  contact {} ({} {}): force [{:.4e}, {:.4e}, {:.4e}] N, largest penetration {:.3e} mm, area in contact {:.4} mm²",
                r.name,
                p.method.name(),
                p.surface.kind(),
                r.force[0],
                r.force[1],
                r.force[2],
                r.max_penetration,
                r.contact_area
            );
        }
        let rigid = solver.contact_pairs().len();
        for (p, r) in solver
            .body_contact_pairs()
            .iter()
            .zip(solver.contact_report(&sol).iter().skip(rigid))
        {
            eprintln!(
                "  contact {} ({} body '{}' on body '{}'): force [{:.4e}, {:.4e}, {:.4e}] N, largest penetration {:.3e} mm, area in contact {:.4} mm²",
                r.name,
                p.method.name(),
                p.slave_body,
                p.master_body,
                r.force[0],
                r.force[1],
                r.force[2],
                r.max_penetration,
                r.contact_area
            );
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

/// The sequence of an [activation] history: solved and written by
/// [`crate::cmd::series::run`], then result.json (also when a state failed).
fn run_series(solver: &mut Solver, run: &SeriesRun, setup: f64, t0: Instant) -> Result<()> {
    if !run.quiet {
        eprintln!(
            "  {} states, t = {} … {} s",
            run.plan.times.len(),
            run.plan.times[0],
            run.plan.times[run.plan.times.len() - 1]
        );
    }
    let (mut result, failure) = crate::cmd::series::run(solver, run)?;
    result["timings_s"]["setup"] = json!(setup);
    result["timings_s"]["total"] = json!(t0.elapsed().as_secs_f64());
    let path = run.out.join("result.json");
    pennate_io::atomic::write_atomic_bytes(
        &path,
        serde_json::to_string_pretty(&result)?.as_bytes(),
    )
    .with_context(|| format!("cannot write {}", path.display()))?;
    if let Some(e) = failure {
        return Err(e);
    }
    if !run.quiet {
        eprintln!(
            "  wrote {} states as {}/state_NNNN.exf, .vtu, .state; {}, {}, {} ({:.2} s)",
            result["sequence"]["solved"],
            run.out.display(),
            run.out.join("series.pvd").display(),
            run.out.join("probes.csv").display(),
            path.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
