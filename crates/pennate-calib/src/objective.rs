//! Objective evaluation: solve every position with the trial parameters and
//! measure the distance from the measured surface points to the simulated
//! deformed surface, or the simulated reaction force against the measured one
//! (a single value, or a history over a quasi-static sequence).

use std::sync::Arc;

use pennate_mech::{Law, Level, Solution, Solver, SolverOptions};
use pennate_mesh::{FaceProjector, FaceRef, Field};
use rayon::prelude::*;

/// What a position is compared against.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// Measured points on the deformed surface (mm), and the faces of the mesh that
    /// form that surface.
    Surface {
        /// Measured points (mm).
        points: Vec<[f64; 3]>,
        /// One weight (finite, ≥ 0) per point, or `None` for weight 1 each. A
        /// weight multiplies the point's squared distance in the objective, so
        /// the RMS is √(Σ w d² / Σ w); a point of weight 0 is not fitted.
        weights: Option<Vec<f64>>,
        /// The faces they lie on.
        faces: Vec<FaceRef>,
    },
    /// A measured total force (N) along `direction` (unit vector) on faces — the
    /// reaction at a prescribed displacement, or the load at the tendon.
    Force {
        /// The faces whose reaction is measured.
        faces: Vec<FaceRef>,
        /// Unit direction the force is measured along.
        direction: [f64; 3],
        /// The measured force (N).
        measured: f64,
    },
    /// A measured force history (N) along `direction` on faces over a
    /// quasi-static sequence — an isometric twitch or tetanus: the state at
    /// `levels[0]` is solved from the reference configuration, every later one
    /// warm-started from the one before ([`Solver::solve_next`]), one residual
    /// per level.
    ForceHistory {
        /// The faces whose reaction is measured.
        faces: Vec<FaceRef>,
        /// Unit direction the force is measured along.
        direction: [f64; 3],
        /// The load fraction and activation of each measured time (from the
        /// activation history, e.g. `SequencePlan`'s levels).
        levels: Vec<Level>,
        /// The measured force at each level (N).
        measured: Vec<f64>,
    },
}

impl Target {
    /// Residuals of this target.
    fn count(&self) -> usize {
        match self {
            Target::Surface { points, .. } => points.len(),
            Target::Force { .. } => 1,
            Target::ForceHistory { measured, .. } => measured.len(),
        }
    }

    /// Whether it measures forces (weighted by the force weight).
    pub fn is_force(&self) -> bool {
        !matches!(self, Target::Surface { .. })
    }
}

/// One experimental position: its own solver (its loads and boundary conditions),
/// its targets, and the last converged solution for warm starts.
pub struct Position {
    /// Name, for reports.
    pub name: String,
    /// Its discretised problem.
    pub solver: Solver,
    /// What it is compared against.
    pub targets: Vec<Target>,
    /// Newton and load-stepping controls.
    pub options: SolverOptions,
    /// The last converged solution (the next warm start).
    pub last: Option<Solution>,
}

/// Agreement of one position with its measurements.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PositionResult {
    /// The position's name.
    pub name: String,
    /// Surface points.
    pub points: usize,
    /// Sum of the surface points' weights (the number of points when they
    /// carry none).
    pub weight_sum: f64,
    /// RMS distance of the points to the simulated surface (mm), weighted:
    /// √(Σ w d² / Σ w).
    pub rms_mm: Option<f64>,
    /// Largest distance (mm).
    pub max_mm: Option<f64>,
    /// Simulated force (N).
    pub force_simulated: Option<f64>,
    /// Measured force (N).
    pub force_measured: Option<f64>,
    /// Simulated minus measured force (N) of every force target.
    pub force_errors: Vec<f64>,
    /// Force histories: the simulated and measured force (N) along the
    /// target's direction at each entry of every force-history target, in
    /// target and entry order (empty without one).
    pub history: Vec<HistoryForce>,
    /// Whether the solve converged (a failed solve is penalised).
    pub converged: bool,
    /// Why it failed, when it did.
    pub message: Option<String>,
}

/// One entry of a force-history target, as evaluated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HistoryForce {
    /// The entry's index in its history (`force_history[entry]`).
    pub entry: usize,
    /// Simulated force along the target's direction (N).
    pub simulated: f64,
    /// Measured force (N).
    pub measured: f64,
}

/// Residuals and per-position results at one parameter vector.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation {
    /// Residual vector: surface distances scaled by √(w / Σw) (so Σr² = RMS²,
    /// weighted by the points' weights w), force errors scaled by the force
    /// weight and measured magnitude.
    pub residuals: Vec<f64>,
    /// Σ r².
    pub cost: f64,
    /// Per position.
    pub positions: Vec<PositionResult>,
    /// Positions whose solve failed.
    pub failures: usize,
}

impl Evaluation {
    /// Combined surface RMS (mm) over all positions' points, weighted by the
    /// points' weights: √(Σ w d² / Σ w).
    pub fn surface_rms(&self) -> Option<f64> {
        let (mut s, mut n, mut w) = (0.0, 0usize, 0.0);
        for p in &self.positions {
            if let Some(r) = p.rms_mm {
                s += r * r * p.weight_sum;
                n += p.points;
                w += p.weight_sum;
            }
        }
        (n > 0 && w > 0.0).then(|| (s / w).sqrt())
    }

    /// RMS of the force errors F − F_meas (N) over every force target, where
    /// there are any.
    pub fn force_rms(&self) -> Option<f64> {
        let errors: Vec<f64> = self
            .positions
            .iter()
            .flat_map(|p| p.force_errors.iter().copied())
            .collect();
        (!errors.is_empty())
            .then(|| (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt())
    }
}

/// How residuals are weighted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// Weight of the surface residuals.
    pub surface: f64,
    /// Weight of force residuals; they are relative errors (F − F_meas)/|F_meas|
    /// when `relative_force`, else errors in N.
    pub force: f64,
    /// Force residuals relative to the measured force.
    pub relative_force: bool,
    /// Distance (mm) given to each point of a position whose solve failed.
    pub penalty_mm: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            surface: 1.0,
            force: 1.0,
            relative_force: true,
            penalty_mm: 100.0,
        }
    }
}

/// Outward-signed distance of `z` to the closest face: positive outside.
fn signed_distances(deformed: &Field, faces: &[FaceRef], points: &[[f64; 3]]) -> Vec<f64> {
    let proj = FaceProjector::new(deformed, faces);
    points
        .par_iter()
        .map(|z| {
            let Some(p) = proj.project(z) else {
                return f64::NAN;
            };
            let f = proj.faces()[p.face];
            let Some(ev) = deformed.evaluate(f.element, &p.xi, 1) else {
                return p.distance;
            };
            let free = f.free_axes(3);
            let t1 = [ev.dxi[0][free[0]], ev.dxi[1][free[0]], ev.dxi[2][free[0]]];
            let t2 = [ev.dxi[0][free[1]], ev.dxi[1][free[1]], ev.dxi[2][free[1]]];
            let ta = [
                ev.dxi[0][f.axis()],
                ev.dxi[1][f.axis()],
                ev.dxi[2][f.axis()],
            ];
            let n = [
                t1[1] * t2[2] - t1[2] * t2[1],
                t1[2] * t2[0] - t1[0] * t2[2],
                t1[0] * t2[1] - t1[1] * t2[0],
            ];
            let out = if f.side() == 1 { 1.0 } else { -1.0 };
            let orient = (n[0] * ta[0] + n[1] * ta[1] + n[2] * ta[2]) * out;
            let d = [z[0] - p.point[0], z[1] - p.point[1], z[2] - p.point[2]];
            let s = (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) * orient.signum();
            if s < 0.0 { -p.distance } else { p.distance }
        })
        .collect()
}

impl Position {
    /// Number of residuals this position contributes.
    pub fn residual_count(&self) -> usize {
        self.targets.iter().map(Target::count).sum()
    }

    /// The penalty residuals and result of a position that could not be
    /// solved, with the reason.
    fn failed(&self, message: &str, weights: &Weights) -> (Vec<f64>, PositionResult) {
        let result = PositionResult {
            name: self.name.clone(),
            points: self.surface_points(),
            weight_sum: self.surface_weight_sum(),
            message: Some(message.to_string()),
            ..Default::default()
        };
        let mut r = Vec::new();
        for t in &self.targets {
            r.extend(std::iter::repeat_n(weights.penalty_mm, t.count()));
        }
        (r, result)
    }

    fn surface_points(&self) -> usize {
        self.targets
            .iter()
            .map(|t| match t {
                Target::Surface { points, .. } => points.len(),
                _ => 0,
            })
            .sum()
    }

    /// Σ w over the surface points (their number when unweighted).
    pub fn surface_weight_sum(&self) -> f64 {
        self.targets
            .iter()
            .map(|t| match t {
                Target::Surface {
                    weights: Some(w), ..
                } => w.iter().sum(),
                Target::Surface { points, .. } => points.len() as f64,
                _ => 0.0,
            })
            .sum()
    }

    /// Residuals that take part in the fit: every force, and every surface
    /// point of non-zero weight (the observations of the standard errors).
    pub fn fitted_residual_count(&self) -> usize {
        self.targets
            .iter()
            .map(|t| match t {
                Target::Surface {
                    weights: Some(w), ..
                } => w.iter().filter(|w| **w > 0.0).count(),
                t => t.count(),
            })
            .sum()
    }

    /// Solves with `material` (warm-started from `warm` when given) and measures.
    /// Returns the residuals (unscaled: distances in mm, force errors per
    /// `weights`), the result and the solution.
    pub fn measure(
        &mut self,
        law: &Arc<dyn Law>,
        warm: Option<&Solution>,
        weights: &Weights,
    ) -> (Vec<f64>, PositionResult, Option<Solution>) {
        let (sol, mut histories) = match self.solve_all(law, warm) {
            Ok(s) => s,
            Err(e) => {
                let (r, result) = self.failed(&e.to_string(), weights);
                return (r, result, None);
            }
        };
        let mut result = PositionResult {
            name: self.name.clone(),
            points: self.surface_points(),
            weight_sum: self.surface_weight_sum(),
            ..Default::default()
        };
        result.converged = true;
        let deformed = sol.as_ref().map(|s| self.solver.deformed_field(s));
        let mut r = Vec::new();
        for t in &self.targets {
            match t {
                Target::ForceHistory {
                    direction,
                    measured,
                    ..
                } => {
                    let forces = histories.remove(0);
                    // relative errors against the history's peak: the force
                    // at rest is zero
                    let peak = measured.iter().fold(0.0f64, |m, f| m.max(f.abs()));
                    for (entry, (f, m)) in forces.iter().zip(measured).enumerate() {
                        let simulated = dot(f, direction);
                        let e = simulated - m;
                        result.force_errors.push(e);
                        result.history.push(HistoryForce {
                            entry,
                            simulated,
                            measured: *m,
                        });
                        r.push(if weights.relative_force {
                            e / peak.max(1e-300)
                        } else {
                            e
                        });
                    }
                }
                Target::Surface {
                    points,
                    weights: w,
                    faces,
                } => {
                    let deformed = deformed.as_ref().expect("solved with a surface target");
                    let d = signed_distances(deformed, faces, points);
                    let (sum, wsum) = match w {
                        Some(w) => d
                            .iter()
                            .zip(w)
                            .fold((0.0, 0.0), |(s, n), (d, w)| (s + w * d * d, n + w)),
                        None => (d.iter().map(|v| v * v).sum::<f64>(), d.len() as f64),
                    };
                    let rms = if wsum > 0.0 { (sum / wsum).sqrt() } else { 0.0 };
                    // the largest distance of a fitted point (weight > 0)
                    let max = d
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| w.as_ref().is_none_or(|w| w[*i] > 0.0))
                        .fold(0.0f64, |m, (_, v)| m.max(v.abs()));
                    result.rms_mm = Some(rms);
                    result.max_mm = Some(max);
                    r.extend(d);
                }
                Target::Force {
                    faces,
                    direction,
                    measured,
                } => {
                    let sol = sol.as_ref().expect("solved with a force target");
                    let f = self.solver.reaction(sol, faces);
                    let along = f[0] * direction[0] + f[1] * direction[1] + f[2] * direction[2];
                    result.force_simulated = Some(along);
                    result.force_measured = Some(*measured);
                    let e = along - measured;
                    result.force_errors.push(e);
                    r.push(if weights.relative_force {
                        e / measured.abs().max(1e-300)
                    } else {
                        e
                    });
                }
            }
        }
        (r, result, sol)
    }

    /// The static solve (none when every target is a force history) and the
    /// force histories, with `law`.
    fn solve_all(
        &mut self,
        law: &Arc<dyn Law>,
        warm: Option<&Solution>,
    ) -> Result<(Option<Solution>, Histories), pennate_mech::MechError> {
        self.solver.set_law(law.clone())?;
        let statics = self
            .targets
            .iter()
            .any(|t| !matches!(t, Target::ForceHistory { .. }));
        let sol = match (statics, warm) {
            (false, _) => None,
            (true, Some(w)) => Some(self.solver.solve_warm(w, &self.options)?),
            (true, None) => Some(self.solver.solve(&self.options)?),
        };
        Ok((sol, self.solve_histories()?))
    }

    /// The reaction forces (N) of every force history at each of its levels,
    /// in target order.
    fn solve_histories(&mut self) -> Result<Histories, pennate_mech::MechError> {
        let mut all = Vec::new();
        for t in &self.targets {
            let Target::ForceHistory { faces, levels, .. } = t else {
                continue;
            };
            let mut forces = Vec::with_capacity(levels.len());
            let mut previous: Option<Solution> = None;
            for &level in levels {
                let s = match &previous {
                    None => self.solver.solve_to(level, &self.options)?,
                    Some(p) => self.solver.solve_next(p, level, &self.options)?,
                };
                forces.push(self.solver.reaction(&s, faces));
                previous = Some(s);
            }
            all.push(forces);
        }
        Ok(all)
    }
}

/// Reaction forces (N) per force-history target, per level.
type Histories = Vec<Vec<[f64; 3]>>;

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Evaluates all positions in parallel. With `update_warm`, each position keeps its
/// new solution as the next warm start; otherwise (finite-difference columns) the
/// stored solutions are left alone.
pub fn evaluate(
    positions: &mut [Position],
    law: &Arc<dyn Law>,
    weights: &Weights,
    update_warm: bool,
) -> Evaluation {
    let scales = Scales::new(positions, weights);
    let outs: Vec<(Vec<f64>, PositionResult)> = positions
        .par_iter_mut()
        .map(|p| {
            let warm = p.last.take();
            let (r, res, sol) = p.measure(law, warm.as_ref(), weights);
            // restore or replace the warm start
            p.last = match (update_warm, sol) {
                (true, Some(s)) => Some(s),
                _ => warm,
            };
            (scales.apply(p, &r), res)
        })
        .collect();
    gather(outs)
}

/// The evaluation where no position could be tried (the law refused the
/// parameter values, `message` says why): every position penalised.
pub fn refused(positions: &[Position], message: &str, weights: &Weights) -> Evaluation {
    let scales = Scales::new(positions, weights);
    let outs = positions
        .iter()
        .map(|p| {
            let (r, res) = p.failed(message, weights);
            (scales.apply(p, &r), res)
        })
        .collect();
    gather(outs)
}

/// Residual scales by kind: surface distances by `surface_weight` · √(w / Σw)
/// with w the point's weight (1 without weights) and Σw over every position's
/// points, so Σr² is the combined weighted RMS² for `surface_weight` 1;
/// forces by their weight.
struct Scales {
    surface: f64,
    force: f64,
}

impl Scales {
    fn new(positions: &[Position], weights: &Weights) -> Scales {
        let total: f64 = positions.iter().map(|p| p.surface_weight_sum()).sum();
        let total = if total > 0.0 { total } else { 1.0 };
        Scales {
            surface: weights.surface / total.sqrt(),
            force: weights.force,
        }
    }

    fn apply(&self, p: &Position, r: &[f64]) -> Vec<f64> {
        let mut scaled = Vec::with_capacity(r.len());
        let mut k = 0;
        for t in &p.targets {
            match t {
                Target::Surface {
                    points, weights, ..
                } => {
                    for i in 0..points.len() {
                        let w = weights.as_ref().map_or(1.0, |w| w[i].sqrt());
                        scaled.push(r[k] * self.surface * w);
                        k += 1;
                    }
                }
                t => {
                    for _ in 0..t.count() {
                        scaled.push(r[k] * self.force);
                        k += 1;
                    }
                }
            }
        }
        scaled
    }
}

fn gather(outs: Vec<(Vec<f64>, PositionResult)>) -> Evaluation {
    let mut ev = Evaluation::default();
    for (r, res) in outs {
        if !res.converged {
            ev.failures += 1;
        }
        ev.residuals.extend(r);
        ev.positions.push(res);
    }
    ev.cost = ev.residuals.iter().map(|v| v * v).sum();
    ev
}
