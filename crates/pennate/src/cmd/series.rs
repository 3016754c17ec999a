//! `pennate solve` of a problem with an `[activation]` history: the
//! quasi-static sequence, one state per time, with progress per state; every
//! state written as it is solved (EX, VTU, restart state), then the ParaView
//! series, the probe table and result.json.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use pennate_io::series::{ProbeKind, StateFile, probe_csv_columns, probe_csv_row};
use pennate_mech::{Level, Solution, Solver, SolverOptions};
use pennate_mesh::FaceRef;
use pennate_project::problem::{Probe, SequencePlan};
use serde_json::{Value, json};

/// One probe's value at one state.
pub enum ProbeValue {
    /// A reference point and its deformed position (mm).
    Point([f64; 3], [f64; 3]),
    /// A face group and its total reaction force (N).
    Reaction(String, [f64; 3]),
}

/// The `[[probe]]` values at a state, in file order (the points located
/// together: one locator for all of them).
pub fn probe_values(
    probes: &[Probe],
    solver: &Solver,
    sol: &Solution,
    faces: &BTreeMap<String, Vec<FaceRef>>,
) -> Result<Vec<ProbeValue>> {
    let points: Vec<[f64; 3]> = probes
        .iter()
        .filter_map(|p| match p {
            Probe::Point { point, .. } => Some(*point),
            Probe::Reaction(_) => None,
        })
        .collect();
    let mut deformed = solver.deformed_positions(sol, &points).into_iter();
    let mut out = Vec::with_capacity(probes.len());
    for p in probes {
        match p {
            Probe::Point { point, origin } => {
                let d = deformed.next().flatten().with_context(|| {
                    format!("{origin}: point {point:?} is outside the reference mesh")
                })?;
                out.push(ProbeValue::Point(*point, d));
            }
            Probe::Reaction(r) => {
                out.push(ProbeValue::Reaction(
                    r.clone(),
                    solver.reaction(sol, &faces[r]),
                ));
            }
        }
    }
    Ok(out)
}

/// The probes as result.json writes them.
pub fn probes_json(values: &[ProbeValue]) -> Vec<Value> {
    values
        .iter()
        .map(|v| match v {
            ProbeValue::Point(p, d) => json!({"point": p, "deformed": d}),
            ProbeValue::Reaction(r, f) => json!({"reaction": r, "force": f}),
        })
        .collect()
}

/// The kinds of the problem's probes, for probes.csv's columns.
fn probe_kinds(probes: &[Probe]) -> Vec<ProbeKind> {
    probes
        .iter()
        .map(|p| match p {
            Probe::Point { .. } => ProbeKind::Point,
            _ => ProbeKind::Reaction,
        })
        .collect()
}

fn csv_row(k: usize, time: f64, level: Level, values: &[ProbeValue]) -> Vec<String> {
    let xs: Vec<[f64; 3]> = values
        .iter()
        .map(|v| match v {
            ProbeValue::Point(_, d) => *d,
            ProbeValue::Reaction(_, f) => *f,
        })
        .collect();
    probe_csv_row(k, time, level.load, level.activation, &xs)
}

/// State `k`'s file stem.
fn stem(k: usize) -> String {
    format!("state_{k:04}")
}

/// Removes what an earlier series left in `dir` before this one writes
/// anything (issue 16 §2): its summary files (result.json, series.pvd and
/// each body's series.BODY.pvd, probes.csv, written again at the end) and every state file but `keep`'s
/// (the state a restart continues from). A run interrupted later leaves only
/// its own states, which `--restart` continues, never old ones beside them;
/// returns the state files' names.
fn remove_stale(dir: &Path, keep: Option<usize>) -> Result<Vec<String>> {
    for name in ["result.json", "series.pvd", "probes.csv"] {
        let p = dir.join(name);
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
        }
    }
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(removed);
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        // a body's own collection, series.BODY.pvd (written again at the end)
        let body_pvd = (name.strip_prefix("series."))
            .and_then(|n| n.strip_suffix(".pvd"))
            .is_some_and(|b| !b.is_empty() && !b.contains('.'));
        if body_pvd && e.path().is_file() {
            std::fs::remove_file(e.path())
                .with_context(|| format!("cannot remove {}", e.path().display()))?;
            continue;
        }
        let Some(rest) = name.strip_prefix("state_") else {
            continue;
        };
        let Some((digits, ext)) = rest.split_once('.') else {
            continue;
        };
        // a body's own files are state_NNNN.BODY.exf / .vtu
        let body_file = (ext.rsplit_once('.'))
            .is_some_and(|(body, e)| !body.contains('.') && ["exf", "vtu"].contains(&e));
        let ours = (["exf", "vtu", "state"].contains(&ext) || body_file)
            && digits.len() >= 4
            && digits.bytes().all(|b| b.is_ascii_digit());
        if ours
            && let Ok(k) = digits.parse::<usize>()
            && keep != Some(k)
        {
            std::fs::remove_file(e.path())
                .with_context(|| format!("cannot remove {}", e.path().display()))?;
            removed.push(name);
        }
    }
    removed.sort();
    Ok(removed)
}

/// The restart state `path` checked against the plan: its index, time and
/// level must be the plan's, its unknowns the problem's.
fn restart_state(path: &Path, plan: &SequencePlan, solver: &Solver) -> Result<(usize, Solution)> {
    let st = StateFile::read(path)?;
    let k = st.index;
    if k >= plan.times.len() {
        bail!(
            "{}: state {k} is past the problem's last state ({})",
            path.display(),
            plan.times.len() - 1
        );
    }
    let level = Level {
        load: st.load,
        activation: st.activation,
    };
    if st.time != plan.times[k] || level != plan.levels[k] {
        bail!(
            "{}: state {k} is at t = {} s, load {}, activation {}; the problem's state {k} is at t = {} s, load {}, activation {}: not a state of this problem's series",
            path.display(),
            st.time,
            st.load,
            st.activation,
            plan.times[k],
            plan.levels[k].load,
            plan.levels[k].activation
        );
    }
    let sol = solver
        .state_at(st.x, st.p, level)
        .with_context(|| format!("restarting from {}", path.display()))?;
    Ok((k, sol))
}

/// What the sequence needs besides the solver.
pub struct SeriesRun<'a> {
    /// The probes, `points` files expanded.
    pub probes: &'a [Probe],
    /// The face groups of the reaction probes.
    pub faces: &'a BTreeMap<String, Vec<FaceRef>>,
    /// The times and levels.
    pub plan: &'a SequencePlan,
    /// Newton controls.
    pub options: &'a SolverOptions,
    /// The output folder.
    pub out: &'a Path,
    /// VTU sub-cells per element direction.
    pub resolution: usize,
    /// A state file to continue after.
    pub restart: Option<&'a Path>,
    /// Print nothing but errors.
    pub quiet: bool,
    /// The `[[body]]` names (empty for one body): each state then has
    /// `bodies` as a static solve's result.json has it.
    pub bodies: &'a [String],
    /// Where each of `bodies` lies in the joined mesh, with its input's
    /// identifiers (its own files are numbered with them).
    pub body_ranges: &'a [pennate_mesh::union::BodyRange],
}

/// Solves and writes the sequence; returns result.json's content (without
/// the setup time) and, when a state failed, the error to report after
/// result.json is written.
pub fn run(solver: &mut Solver, r: &SeriesRun) -> Result<(Value, Option<anyhow::Error>)> {
    let start = match r.restart {
        Some(p) => {
            check_restart_folder(p, r.out)?;
            Some(restart_state(p, r.plan, solver)?)
        }
        None => None,
    };
    let last = r.plan.times.len() - 1;
    std::fs::create_dir_all(r.out).with_context(|| format!("cannot create {}", r.out.display()))?;
    let removed = remove_stale(r.out, start.as_ref().map(|(k, _)| *k))?;
    let mut w = Writer {
        r,
        last,
        states: Vec::new(),
        rows: Vec::new(),
        pvd: Vec::new(),
        output_s: 0.0,
    };
    let t_solve = Instant::now();
    if let Some((k, sol)) = &start {
        w.record(*k, sol, solver)?;
    }
    let mut failure = None;
    let mut seq = solver
        .sequence(r.plan.levels.clone(), start, r.options)
        .with_times(r.plan.times.clone());
    while let Some(state) = seq.next() {
        match state {
            // each state is written as soon as it is solved (a later failure keeps it)
            Ok((k, sol)) => w.record(k, &sol, seq.solver())?,
            Err(e) => {
                failure = Some(format!("{e:#}"));
                break;
            }
        }
    }
    let solve_s = t_solve.elapsed().as_secs_f64() - w.output_s;
    let result = w.finish(seq.solver(), removed, failure.as_deref(), solve_s)?;
    let error = failure.map(|f| {
        anyhow::anyhow!(
            "the sequence stopped at state {} of {last}: {f} (the states before it are written in {}; continue from the last one with --restart)",
            w_next(&result),
            r.out.display()
        )
    });
    Ok((result, error))
}

/// The index of the first state not solved, from result.json's states.
fn w_next(result: &Value) -> usize {
    result["states"]
        .as_array()
        .and_then(|s| s.last())
        .and_then(|s| s["index"].as_u64())
        .map_or(0, |k| k as usize + 1)
}

/// A restart must not overwrite its own state file: the continuation goes to
/// another folder.
fn check_restart_folder(state: &Path, out: &Path) -> Result<()> {
    let dir = state.parent().unwrap_or(Path::new("."));
    let same = match (dir.canonicalize(), out.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        bail!(
            "--restart {} would be overwritten by the continuation written to {}: give another folder with --out",
            state.display(),
            out.display()
        );
    }
    Ok(())
}

/// The per-state outputs, collected as the states are written.
struct Writer<'a> {
    r: &'a SeriesRun<'a>,
    last: usize,
    states: Vec<Value>,
    rows: Vec<Vec<String>>,
    pvd: Vec<(f64, String)>,
    output_s: f64,
}

impl Writer<'_> {
    /// Writes state `k` (EX, VTU, restart state) and notes its probes.
    fn record(&mut self, k: usize, sol: &Solution, solver: &Solver) -> Result<()> {
        let t = Instant::now();
        let r = self.r;
        let time = r.plan.times[k];
        let values = probe_values(r.probes, solver, sol, r.faces)?;
        let files = crate::io_bridge::write_state(
            solver,
            sol,
            r.out,
            &stem(k),
            k,
            time,
            r.resolution,
            r.body_ranges,
        )?;
        if !r.quiet {
            progress(k, self.last, time, sol, &values);
        }
        self.rows.push(csv_row(k, time, sol.level, &values));
        self.pvd.push((time, format!("{}.vtu", stem(k))));
        self.states
            .push(state_json(k, time, solver, sol, &values, files, r.bodies));
        self.output_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Writes series.pvd and probes.csv; returns result.json's content.
    fn finish(
        &self,
        solver: &Solver,
        removed: Vec<String>,
        failure: Option<&str>,
        solve_s: f64,
    ) -> Result<Value> {
        let r = self.r;
        let pvd = r.out.join("series.pvd");
        pennate_io::series::write_pvd(&pvd, &self.pvd)?;
        let mut files = vec![pvd.display().to_string()];
        // per body, its own collection of its own state files
        for body in r.bodies {
            let entries: Vec<(f64, String)> = (self.pvd.iter())
                .map(|(t, f)| (*t, f.replace(".vtu", &format!(".{body}.vtu"))))
                .collect();
            let path = r.out.join(format!("series.{body}.pvd"));
            pennate_io::series::write_pvd(&path, &entries)?;
            files.push(path.display().to_string());
        }
        let columns = probe_csv_columns(&probe_kinds(r.probes));
        let cols: Vec<&str> = columns.iter().map(String::as_str).collect();
        let text = pennate_io::table::csv_text(&cols, &self.rows).map_err(anyhow::Error::msg)?;
        let csv = r.out.join("probes.csv");
        pennate_io::atomic::write_atomic_bytes(&csv, text.as_bytes())
            .with_context(|| format!("cannot write {}", csv.display()))?;
        let active = solver.active().map(|a| {
            let p: BTreeMap<&str, f64> = a
                .parameter_names()
                .iter()
                .map(|n| (*n, a.parameter(n).unwrap_or(f64::NAN)))
                .collect();
            json!({"model": a.name(), "parameters": p})
        });
        let n = self.states.len().max(1) as f64;
        Ok(json!({
            "sequence": {
                "states": r.plan.times.len(),
                "solved": self.states.len(),
                "times_s": r.plan.times,
                "restarted_from": r.restart.map(|p| p.display().to_string()),
                "failed": failure,
                "removed_stale_files": removed,
            },
            "states": self.states,
            "unknowns": solver.unknowns(),
            "material": {
                "law": solver.law().name(),
                "isochoric": solver.law().is_isochoric(),
                "parameters": solver.law().parameters().into_iter().collect::<BTreeMap<_, _>>(),
            },
            "active": active,
            "files": files.into_iter().chain([csv.display().to_string()]).collect::<Vec<_>>(),
            "units": {"length": "mm", "stress": "MPa", "force": "N", "time": "s"},
            "timings_s": {"solve": solve_s, "output": self.output_s, "solve_per_state": solve_s / n},
        }))
    }
}

/// One state's line of progress.
fn progress(k: usize, last: usize, time: f64, sol: &Solution, values: &[ProbeValue]) {
    let its = sol.history.len();
    let mut line = format!(
        "  state {k}/{last}  t = {time:.4} s  activation {:.4}  load {:.4}: {its} Newton iteration(s), {} cut(s), {:.2} s",
        sol.level.activation, sol.level.load, sol.cuts, sol.seconds
    );
    for v in values {
        match v {
            ProbeValue::Point(_, d) => {
                line.push_str(&format!("  [{:.4}, {:.4}, {:.4}] mm", d[0], d[1], d[2]))
            }
            ProbeValue::Reaction(f, r) => {
                line.push_str(&format!("  {f}: [{:.4}, {:.4}, {:.4}] N", r[0], r[1], r[2]))
            }
        }
    }
    eprintln!("{line}");
}

/// A state's entry in result.json.
fn state_json(
    k: usize,
    time: f64,
    solver: &Solver,
    sol: &Solution,
    values: &[ProbeValue],
    files: Vec<String>,
    bodies: &[String],
) -> Value {
    let v0 = solver.reference_volume();
    let v = solver.deformed_volume(sol);
    let mut state = json!({
        "index": k,
        "time_s": time,
        "load": sol.level.load,
        "activation": sol.level.activation,
        "probes": probes_json(values),
        "volume_relative_change": (v - v0) / v0,
        "newton_iterations": sol.history.len(),
        "load_step_cuts": sol.cuts,
        "load_step_cut_reasons": sol.cut_reasons.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "files": files,
    });
    // per pair, as the single solve's result.json has it; absent without pairs
    if solver.has_contact() {
        state["contact"] = crate::cmd::solve::contact_json(solver, sol);
    }
    if !bodies.is_empty() {
        state["bodies"] = crate::cmd::solve::bodies_json(solver, sol, bodies);
    }
    state
}
