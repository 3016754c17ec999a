//! The nonlinear solver: load stepping with automatic step halving around
//! Newton's method with a non-monotone, admissibility-guarded backtracking line
//! search (a trial state past a pole, inverted or non-finite is cut back, never
//! accepted). The linear systems are solved by [`crate::linear`].
//!
//! Convergence (per increment): the force residual below `tolerance` times a
//! force scale — the largest of the external load, the reactions seen so far
//! and a floor of 1 % of the force of a displacement L against the mean
//! stiffness — and the volume residual below `tolerance` times the volume.

use std::sync::Arc;
use std::time::Instant;

use crate::assembly::CONSTRAINED;
use crate::assembly::global::Assembled;
use crate::error::{MechError, Rejection};
use crate::solver::{Level, NewtonRecord, Solution, Solver, SolverOptions};
use crate::stability::UnstableState;

/// The outcome of one load increment.
pub(crate) enum Attempt {
    Converged(Vec<NewtonRecord>),
    Failed(Rejection, Vec<NewtonRecord>),
}

/// The tolerances of one Newton pass ([`Solver::increment`]): `opts` (the
/// solve's own, `opts.tolerance` its full tolerance) and `stop`, the relative
/// residual at which the pass ends — `opts.tolerance`, or the Uzawa loop's
/// looser `UZAWA_PASS_TOLERANCE` (`contact/solve.rs`) for a pass whose
/// multipliers are about to move.
#[derive(Clone, Copy)]
pub(crate) struct Pass<'a> {
    pub opts: &'a SolverOptions,
    pub stop: f64,
}

impl<'a> Pass<'a> {
    /// A pass to the solve's own tolerance.
    pub fn full(opts: &'a SolverOptions) -> Self {
        Pass {
            opts,
            stop: opts.tolerance,
        }
    }
}

/// An accepted line-search trial state.
struct Trial {
    x: Vec<f64>,
    p: Vec<f64>,
    /// The residual at the trial state (no tangent).
    system: Assembled,
    pending: Vec<f64>,
    force_scale: f64,
    residual_force: f64,
    residual_volume: f64,
    alpha: f64,
}

/// What one Newton iteration starts from.
struct Iterate<'a> {
    x: &'a [f64],
    p: &'a [f64],
    delta: &'a [f64],
    pending: &'a [f64],
    targets: &'a [(usize, f64)],
    residual: &'a [f64],
    force_scale: f64,
}

/// The relative residual a Newton step's linear solve must reach, from the
/// state's relative residual `relative` (force and volume residuals over
/// their scales, as the convergence test): η = 10⁻² · relative, between 1e-12
/// and 1e-3. A forcing term η_k = O(‖F_k‖) keeps Newton's q-quadratic
/// convergence (Dembo, Eisenstat & Steihaug 1982, Thm 3.3; Eisenstat &
/// Walker 1996), while the early iterations of a load step, far from the
/// solution, stop GMRES after a few iterations instead of at 1e-12 (issue 17,
/// fifth session: the reused factor's GMRES was half the 16×12×4 ellipsoid's
/// time). The cap 1e-3 (eighth session; 1e-4 before) bounds the first steps
/// of a load increment, where a reused factor's GMRES converges at 0.3–0.6
/// per iteration; 1e-2 cost the ellipsoid two Newton iterations (perf5).
pub(crate) fn forcing_term(relative: f64) -> f64 {
    if relative.is_finite() {
        (1e-2 * relative).clamp(1e-12, crate::linear::FORCING_CAP)
    } else {
        1e-12
    }
}

fn any_pending(pending: &[f64]) -> bool {
    pending.iter().any(|v| *v != 0.0)
}

/// How the load and the activation move along one continuation, s ∈ [0, 1].
#[derive(Clone, Copy, Debug)]
enum Path {
    /// A static ramp from the reference state: load s, and the activation the
    /// active model reaches at s ([`crate::ActiveModel::static_activation`]).
    Ramp,
    /// A straight line from one level to another.
    Line(Level, Level),
}

impl Path {
    fn at(&self, solver: &Solver, s: f64) -> Level {
        match *self {
            Path::Ramp => solver.ramp_level(s),
            Path::Line(_, b) if s >= 1.0 => b,
            Path::Line(a, b) => Level {
                load: a.load + s * (b.load - a.load),
                activation: a.activation + s * (b.activation - a.activation),
            },
        }
    }
}

impl Solver {
    /// Solves from the reference configuration, ramping all loads from 0 to 1
    /// (and the activation with them, [`crate::ActiveModel::static_activation`]).
    pub fn solve(&mut self, opts: &SolverOptions) -> Result<Solution, MechError> {
        let (x0, p0) = self.reference_state();
        self.contact.reset();
        self.inexact(|s| s.continuation(x0, p0, Path::Ramp, opts.load_steps, opts))
    }

    /// Runs `solve` with each Newton step's linear solve stopped at its
    /// forcing term ([`forcing_term`]) — for solves from the reference state
    /// only: a warm-started state ([`Solver::solve_next`], sequences, their
    /// restarts) keeps the 1e-12 solves, so that a series restarted from a
    /// state file (which starts without the previous factor) reproduces the
    /// continuous run bit for bit.
    fn inexact<T>(&mut self, solve: impl FnOnce(&mut Solver) -> T) -> T {
        self.inexact_newton = true;
        let result = solve(self);
        self.inexact_newton = false;
        result
    }

    /// Solves from the reference configuration (load 0, no activation) to
    /// `target`, load and activation moving together in `opts.load_steps`
    /// equal increments (halved on failure).
    pub fn solve_to(&mut self, target: Level, opts: &SolverOptions) -> Result<Solution, MechError> {
        let (x0, p0) = self.reference_state();
        self.contact.reset();
        let path = Path::Line(Level::default(), target);
        self.inexact(|s| s.continuation(x0, p0, path, opts.load_steps, opts))
    }

    /// Solves the state at `target` from the converged state `previous` (a
    /// warm start, the next state of a quasi-static sequence): load and
    /// activation move linearly from `previous.level` to `target` in one
    /// increment, halved on failure.
    pub fn solve_next(
        &mut self,
        previous: &Solution,
        target: Level,
        opts: &SolverOptions,
    ) -> Result<Solution, MechError> {
        let path = Path::Line(previous.level, target);
        self.continuation(previous.x.clone(), previous.p.clone(), path, 1, opts)
    }

    /// As [`Solver::solve_next`], a time `time_step` (s) after `previous`: an
    /// active tension that depends on the fibre velocity
    /// ([`crate::ActiveModel::is_rate_dependent`]) sees the backward-Euler
    /// velocity `(λ − λ_prev)/Δt` at each point, λ_prev from `previous`.
    /// Along the increment's continuation (and its halvings) Δt stays the
    /// whole step, so only the end point is the backward-Euler state. For any
    /// other model this is exactly `solve_next`.
    pub fn solve_next_timed(
        &mut self,
        previous: &Solution,
        target: Level,
        time_step: f64,
        opts: &SolverOptions,
    ) -> Result<Solution, MechError> {
        if !self.active.as_ref().is_some_and(|a| a.is_rate_dependent()) {
            return self.solve_next(previous, target, opts);
        }
        if !(time_step.is_finite() && time_step > 0.0) {
            return Err(MechError::Setup(format!(
                "a velocity-dependent state needs a positive time step after the previous state (got {time_step} s): the solve times must increase"
            )));
        }
        self.rate = Some(Arc::new(crate::solver::RateOrigin {
            x: previous.x.clone(),
            time_step,
        }));
        let solved = self.solve_next(previous, target, opts);
        self.rate = None;
        solved
    }

    /// The state (x, p) at `level` as a solution, with its internal forces
    /// (reactions) — a state read back from a file to restart from. Its
    /// residual is not checked.
    pub fn state_at(&self, x: Vec<f64>, p: Vec<f64>, level: Level) -> Result<Solution, MechError> {
        if x.len() != self.reference.values().len() || p.len() != self.spaces.n_p {
            return Err(MechError::Setup(format!(
                "the state has {} geometry and {} pressure unknowns; this problem has {} and {}",
                x.len(),
                p.len(),
                self.reference.values().len(),
                self.spaces.n_p
            )));
        }
        self.finish(x, p, level, Vec::new(), Vec::new(), Instant::now())
    }

    fn reference_state(&self) -> (Vec<f64>, Vec<f64>) {
        let x0 = self.reference.values().to_vec();
        let mut p0 = vec![0.0; self.spaces.n_p];
        if let Some(v) = self.pressure_datum {
            p0[0] = v;
        }
        (x0, p0)
    }

    /// Solves at full load starting from a previous solution (warm start, e.g. in a
    /// calibration after a small parameter change); falls back to a full ramp from
    /// the reference configuration if that fails.
    pub fn solve_warm(
        &mut self,
        previous: &Solution,
        opts: &SolverOptions,
    ) -> Result<Solution, MechError> {
        let t0 = Instant::now();
        let mut x = previous.x.clone();
        let mut p = previous.p.clone();
        let level = self.ramp_level(1.0);
        if let Attempt::Converged(history) =
            self.contact_increment(&mut x, &mut p, 1.0, level, 1, opts)?
        {
            return self.finish(x, p, level, history, Vec::new(), t0);
        }
        self.solve(opts)
    }

    /// Continuation along `path` from s = 0 to 1, starting with `steps` equal
    /// increments: an increment that fails is retried at half the size, a
    /// converged one lets the step grow back to its base size.
    fn continuation(
        &mut self,
        mut x: Vec<f64>,
        mut p: Vec<f64>,
        path: Path,
        steps: usize,
        opts: &SolverOptions,
    ) -> Result<Solution, MechError> {
        let t0 = Instant::now();
        let mut load = 0.0;
        let base = 1.0 / steps.max(1) as f64;
        let mut step = base;
        let mut history = Vec::new();
        let mut cut_reasons = Vec::new();
        let mut number = 0;
        while !at_path_end(load) {
            let target = (load + step).min(1.0);
            number += 1;
            let (xs, ps) = (x.clone(), p.clone());
            let level = path.at(self, target);
            match self.contact_increment(&mut x, &mut p, target, level, number, opts)? {
                Attempt::Converged(rec) => {
                    history.extend(rec);
                    load = target;
                    step = (step * 2.0).min(base);
                }
                Attempt::Failed(reason, rec) => {
                    history.extend(rec);
                    x = xs;
                    p = ps;
                    step *= 0.5;
                    if step < opts.min_step {
                        let level = path.at(self, load);
                        let unstable = self.unstable_end(&x, &p, load, level, number, opts)?;
                        return Err(MechError::StepFailed {
                            load,
                            step,
                            attempted: target,
                            reason,
                            unstable,
                        });
                    }
                    cut_reasons.push(reason);
                }
            }
        }
        let level = path.at(self, 1.0);
        self.finish(x, p, level, history, cut_reasons, t0)
    }

    /// [`Self::unstable_state`] of the last converged state (x, p) at `load`
    /// of a continuation that gave up. With an augmented-Lagrangian pair that
    /// state may have ended at the Uzawa loop's loose pass tolerance (1e-2
    /// relative: only the end of the path is taken to the full one), too far
    /// from equilibrium for the stability check to mean anything; it is first
    /// brought to the full tolerance with its multipliers (the full pass the
    /// end of the path makes), and a state that cannot be is not checked.
    fn unstable_end(
        &mut self,
        x: &[f64],
        p: &[f64],
        load: f64,
        level: Level,
        number: usize,
        opts: &SolverOptions,
    ) -> Result<Option<Box<UnstableState>>, MechError> {
        if load == 0.0 || self.contact.augmented().is_none() || !self.checks_failed_state() {
            return Ok(self.unstable_state(x, p, level));
        }
        // `increment` holds the multipliers fixed
        let (mut xf, mut pf) = (x.to_vec(), p.to_vec());
        let full = self.increment(&mut xf, &mut pf, load, level, number, Pass::full(opts))?;
        Ok(match full {
            Attempt::Converged(_) => self.unstable_state(&xf, &pf, level),
            Attempt::Failed(..) => None,
        })
    }

    /// The solution at (x, p) and `level`, with its internal forces (reactions).
    fn finish(
        &self,
        x: Vec<f64>,
        p: Vec<f64>,
        level: Level,
        history: Vec<NewtonRecord>,
        cut_reasons: Vec<Rejection>,
        t0: Instant,
    ) -> Result<Solution, MechError> {
        let internal = self
            .assemble(&x, &p, level, false, false, None)
            .map_err(|e| MechError::Setup(format!("final state not admissible: {e:#}")))?;
        Ok(Solution {
            internal_force: internal.residual[..self.spaces.n_u].to_vec(),
            x,
            p,
            history,
            cuts: cut_reasons.len(),
            cut_reasons,
            seconds: t0.elapsed().as_secs_f64(),
            level,
            rate: self.rate.clone(),
        })
    }

    /// Newton iterations for one increment, from (x, p) at the previous
    /// level to `level` (at fraction `load` of the continuation), until the
    /// relative residuals are below `pass.stop`.
    pub(crate) fn increment(
        &mut self,
        x: &mut Vec<f64>,
        p: &mut Vec<f64>,
        load: f64,
        level: Level,
        number: usize,
        pass: Pass<'_>,
    ) -> Result<Attempt, MechError> {
        let opts = pass.opts;
        let mut records = Vec::new();
        let targets = self.prescribed_values(level.load);
        let mut pending = vec![0.0; self.pattern.n_total];
        for (d, v) in &targets {
            pending[*d] = v - x[*d];
        }
        let mut sys = match self.assemble(x, p, level, true, true, Some(&pending)) {
            Ok(s) => s,
            Err(e) => return Ok(Attempt::Failed(e.into(), records)),
        };
        // reference force: external loads (and, below, the largest reaction seen)
        let ext = self.external_force_norm(x, level.load);
        let mut f_ref = ext.max(self.force_floor(&sys)).max(1e-300);
        let v_ref = self.reference_volume;
        let mut growth = 0usize;
        for it in 1..=opts.max_iterations {
            // the line search accepts a state on its residual alone; the
            // tangent is assembled here, only for a state Newton goes on from
            // (a residual costs 1/9 of a tangent assembly: issue 17 §2)
            if sys.values.is_empty() {
                let increment = any_pending(&pending).then_some(pending.as_slice());
                sys = match self.assemble(x, p, level, true, true, increment) {
                    Ok(s) => s,
                    Err(e) => return Ok(Attempt::Failed(e.into(), records)),
                };
            }
            let eta = if self.inexact_newton && !any_pending(&pending) {
                let (ru, rp) = self.norms(&sys.residual);
                forcing_term(((ru / f_ref).powi(2) + (rp / v_ref).powi(2)).sqrt())
            } else {
                1e-12
            };
            let delta = self.linear_solve(&sys.values, &self.newton_rhs(&sys), eta)?;
            let from = Iterate {
                x,
                p,
                delta: &delta,
                pending: &pending,
                targets: &targets,
                residual: &sys.residual,
                force_scale: f_ref,
            };
            let mut rejected = Vec::new();
            let trial = match self.line_search(&from, level, opts, &mut growth, &mut rejected) {
                Ok(t) => t,
                Err(why) => return Ok(Attempt::Failed(why, records)),
            };
            if growth > 6 {
                let why = Rejection::Diverged {
                    iterations: growth,
                    relative_residual: trial.residual_force / trial.force_scale,
                };
                return Ok(Attempt::Failed(why, records));
            }
            let n_u = self.spaces.n_u;
            let update = trial.alpha * delta.iter().take(n_u).map(|v| v * v).sum::<f64>().sqrt();
            let (ru, rp) = (trial.residual_force, trial.residual_volume);
            *x = trial.x;
            *p = trial.p;
            self.recycle(std::mem::replace(&mut sys, trial.system));
            pending = trial.pending;
            f_ref = trial.force_scale;
            let rec = NewtonRecord {
                increment: number,
                load,
                iteration: it,
                residual_force: ru,
                residual_volume: rp,
                update,
                step_length: trial.alpha,
                rejected,
            };
            if let Some(cb) = self.progress.as_mut() {
                cb(&rec);
            }
            records.push(rec);
            // a stagnated update (round-off) is accepted within 1e3 × the
            // solve's own tolerance, not the pass's: a loose Uzawa pass stops
            // at 1e-2 relative, and 1e3 × that (10 × the force scale) would
            // accept and hand on an essentially unconverged state
            let converged =
                !any_pending(&pending) && ru <= pass.stop * f_ref && rp <= pass.stop * v_ref
                    || (update <= 1e-14 * self.length_scale && ru <= 1e3 * opts.tolerance * f_ref);
            if converged {
                return Ok(Attempt::Converged(records));
            }
        }
        let last = records.last().map(|r| r.residual_force).unwrap_or(f64::NAN);
        let why = Rejection::IterationLimit {
            iterations: opts.max_iterations,
            residual_force: last,
            relative_residual: last / f_ref,
        };
        Ok(Attempt::Failed(why, records))
    }

    /// The force-scale floor: 1 % of the force of a displacement L against the
    /// mean stiffness, so unloaded problems converge at round-off (tolerance ×
    /// floor ≈ 1e-12 L k).
    fn force_floor(&self, sys: &Assembled) -> f64 {
        let n_u = self.spaces.n_u;
        let (mut dsum, mut dn) = (0.0, 0usize);
        for (u, &f) in self.pattern.free.iter().enumerate() {
            if f != CONSTRAINED && u < n_u {
                dsum += sys.values[self.pattern.diagonal[f]].abs();
                dn += 1;
            }
        }
        1e-2 * self.length_scale * dsum / dn.max(1) as f64
    }

    /// The Newton right-hand side −R − K_fc·Δx_c on the free unknowns.
    fn newton_rhs(&self, sys: &Assembled) -> Vec<f64> {
        let mut rhs = vec![0.0; self.pattern.n_free];
        for (u, &f) in self.pattern.free.iter().enumerate() {
            if f != CONSTRAINED {
                rhs[f] = -sys.residual[u]
                    - if sys.predictor.is_empty() {
                        0.0
                    } else {
                        sys.predictor[f]
                    };
            }
        }
        rhs
    }

    /// Backtracking from the full Newton step. Non-monotone acceptance: a full
    /// Newton step may raise the residual for a while on geometrically nonlinear
    /// problems (the first step of a bending beam overshoots), so the step is only
    /// shortened when the state is inadmissible (pole, inversion, NaN: recorded in
    /// `rejected`) or the residual grows by more than `GROWTH`; `growth` counts
    /// the iterations in a row whose residual grew (divergence past 6).
    fn line_search(
        &self,
        from: &Iterate,
        level: Level,
        opts: &SolverOptions,
        growth: &mut usize,
        rejected: &mut Vec<Rejection>,
    ) -> Result<Trial, Rejection> {
        const GROWTH: f64 = 1e6;
        let v_ref = self.reference_volume;
        let (ru0, rp0) = self.norms(from.residual);
        let merit0 = (ru0 / from.force_scale).powi(2) + (rp0 / v_ref).powi(2);
        let had_pending = any_pending(from.pending);
        let mut alpha = 1.0;
        let mut last = None;
        for _ in 0..=opts.line_search_steps {
            let (xt, pt, pend_t) = self.trial_state(from, alpha);
            // the residual alone: the caller assembles the tangent of the
            // accepted state only if Newton goes on from it
            match self.assemble(&xt, &pt, level, false, true, None) {
                Ok(s) => {
                    // reactions enter the force scale
                    let f_ref_t = from.force_scale.max(self.reaction_norm(&s.residual));
                    let (ru, rp) = self.norms(&s.residual);
                    let merit = (ru / f_ref_t).powi(2) + (rp / v_ref).powi(2);
                    let merit0_t = (ru0 / f_ref_t).powi(2) + (rp0 / v_ref).powi(2);
                    if merit.is_finite()
                        && (had_pending
                            || merit < merit0_t
                            || merit < 1e-28
                            || merit0 < 1e-28
                            || merit < GROWTH * merit0_t)
                    {
                        if !(merit < merit0_t) && !had_pending {
                            *growth += 1;
                        } else {
                            *growth = 0;
                        }
                        return Ok(Trial {
                            x: xt,
                            p: pt,
                            system: s,
                            pending: pend_t,
                            force_scale: f_ref_t,
                            residual_force: ru,
                            residual_volume: rp,
                            alpha,
                        });
                    }
                    self.recycle(s);
                    last = Some(Rejection::NoDescent {
                        relative_residual: merit.sqrt(),
                    });
                }
                Err(e) => {
                    let why = Rejection::from(e);
                    rejected.push(why.clone());
                    last = Some(why);
                }
            }
            alpha *= 0.5;
        }
        Err(last.expect("the line search tries at least once"))
    }

    /// The state a fraction `alpha` along the Newton step, and the part of the
    /// prescribed increment still pending there.
    fn trial_state(&self, from: &Iterate, alpha: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n_u = self.spaces.n_u;
        let mut xt = from.x.to_vec();
        let mut pt = from.p.to_vec();
        for (u, &f) in self.pattern.free.iter().enumerate() {
            if f != CONSTRAINED {
                if u < n_u {
                    xt[u] += alpha * from.delta[f];
                } else {
                    pt[u - n_u] += alpha * from.delta[f];
                }
            }
        }
        for (d, _) in from.targets {
            xt[*d] += alpha * from.pending[*d];
        }
        let pend_t: Vec<f64> = from.pending.iter().map(|v| v * (1.0 - alpha)).collect();
        (xt, pt, pend_t)
    }

    /// Norm of the reactions (N): the residual at constrained displacement unknowns.
    fn reaction_norm(&self, residual: &[f64]) -> f64 {
        let n_u = self.spaces.n_u;
        residual
            .iter()
            .enumerate()
            .filter(|(u, _)| *u < n_u && self.pattern.free[*u] == CONSTRAINED)
            .map(|(_, r)| r * r)
            .sum::<f64>()
            .sqrt()
    }

    /// Force (N) and volume (mm³) residual norms over the free unknowns.
    fn norms(&self, residual: &[f64]) -> (f64, f64) {
        let n_u = self.spaces.n_u;
        let mut ru = 0.0;
        let mut rp = 0.0;
        for (i, r) in residual.iter().enumerate() {
            if self.pattern.free[i] == CONSTRAINED {
                continue;
            }
            if i < n_u {
                ru += r * r;
            } else {
                rp += r * r;
            }
        }
        (ru.sqrt(), rp.sqrt())
    }

    fn linear_solve(
        &mut self,
        values: &[f64],
        rhs: &[f64],
        tolerance: f64,
    ) -> Result<Vec<f64>, MechError> {
        let t0 = Instant::now();
        let r = self.linear.solve_to(values, rhs, tolerance);
        tracing::debug!(
            unknowns = rhs.len(),
            nonzeros = values.len(),
            ms = t0.elapsed().as_secs_f64() * 1e3,
            stats = ?self.linear.last,
            "linear solve"
        );
        r
    }
}

/// Whether continuation fraction `load` is the end of its path (s = 1, the
/// state `Solver::continuation` returns; a sum of increments may miss 1
/// by round-off). Only that state is returned and written: the end of an
/// increment before it is the next increment's start, and of it only its
/// Newton records reach the output (the solution's history, result.json's
/// Newton history; with an augmented pair they may end at the Uzawa loop's
/// loose 1e-2). A continuation that gives up there checks that state's
/// stability after taking it to the full tolerance (`unstable_end`).
pub(crate) fn at_path_end(load: f64) -> bool {
    load >= 1.0 - 1e-14
}

#[cfg(test)]
mod forcing_tests {
    use super::forcing_term;

    #[test]
    fn the_forcing_term_is_a_hundredth_of_the_residual_within_its_bounds() {
        assert_eq!(forcing_term(1e-6), 1e-2 * 1e-6);
        assert_eq!(forcing_term(0.5), 1e-3);
        assert_eq!(forcing_term(0.05), 1e-2 * 0.05);
        assert_eq!(forcing_term(1e-13), 1e-12);
        assert_eq!(forcing_term(f64::NAN), 1e-12);
    }
}
