//! A calibration: positions, parameters, weights; local (LM) and global
//! (multi-start) estimation; iteration records for progress and checkpoints.

use std::sync::Arc;
use std::time::Instant;

use pennate_mech::{ActiveModel, Law, ParameterError};

use crate::error::CalibError;
use crate::lm::{EvalKind, LmOptions, levenberg_marquardt};
use crate::objective::{Evaluation, Position, Weights, evaluate, refused};
use crate::parameters::{Parameter, ParameterMap};

/// Strategy for a poor initial guess.
#[derive(Clone, Debug, PartialEq)]
pub enum GlobalStrategy {
    /// Levenberg–Marquardt from the start values only.
    None,
    /// Evaluate `starts` Latin-hypercube points in the bounds (and the given start),
    /// run LM from the `keep` best, return the best result.
    MultiStart {
        /// Latin-hypercube points screened.
        starts: usize,
        /// Best points LM starts from.
        keep: usize,
        /// Seed of the point generator.
        seed: u64,
    },
}

/// How a calibration runs.
#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// The local optimiser's controls.
    pub lm: LmOptions,
    /// Single or multi-start.
    pub global: GlobalStrategy,
    /// Residual weights.
    pub weights: Weights,
    /// Resume from these parameter values (a checkpoint) instead of the starts.
    pub resume: Option<Vec<f64>>,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            lm: LmOptions::default(),
            global: GlobalStrategy::None,
            weights: Weights::default(),
            resume: None,
        }
    }
}

/// One accepted LM step (or a multi-start probe).
#[derive(Clone, Debug, PartialEq)]
pub struct IterationRecord {
    /// Which LM run (0 for a single start).
    pub run: usize,
    /// Iteration within the run (candidate number for a probe).
    pub iteration: usize,
    /// Parameter values.
    pub values: Vec<f64>,
    /// Σr² and, for surface targets, the combined RMS (mm).
    pub cost: f64,
    /// Combined surface RMS (mm), where known.
    pub rms_mm: Option<f64>,
    /// Time since the start of the run (s).
    pub seconds: f64,
}

/// The outcome of a calibration.
#[derive(Clone, Debug)]
pub struct CalibrationResult {
    /// Parameter names.
    pub names: Vec<String>,
    /// Fitted values.
    pub values: Vec<f64>,
    /// The objective at the fitted values.
    pub evaluation: Evaluation,
    /// Every accepted iteration and probe.
    pub history: Vec<IterationRecord>,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Whether LM met a convergence test.
    pub converged: bool,
    /// Why LM stopped.
    pub reason: String,
    /// Wall time (s).
    pub seconds: f64,
    /// What the user must know before trusting the values: a run stopped
    /// without converging (by its iteration limit), a parameter on a bound.
    pub warnings: Vec<String>,
    /// Residual Jacobian at the solution with respect to the parameters (not unit
    /// coordinates): rows residuals, columns parameters.
    pub jacobian: Option<nalgebra::DMatrix<f64>>,
}

/// Asymptotic uncertainty of the fitted parameters.
#[derive(Clone, Debug)]
pub struct Uncertainty {
    /// Standard error of each parameter, in its own units.
    pub standard_errors: Vec<f64>,
    /// Correlation matrix of the parameters.
    pub correlation: nalgebra::DMatrix<f64>,
    /// Residual variance s² = cost / (m − p) the errors are scaled by.
    pub residual_variance: f64,
}

impl CalibrationResult {
    /// Standard errors and correlations from the Gauss–Newton covariance
    /// `s² (JᵀJ)⁻¹` with `s² = cost / (m − p)` (the linearised least-squares
    /// result, e.g. Seber & Wild 1989, *Nonlinear Regression*, §2.1). Meaningful
    /// when the residuals are comparable measurements (one kind of target, or
    /// weights that make them so) and no parameter sits on a bound; `None` when
    /// there is no Jacobian, no redundancy (m ≤ p) or JᵀJ is singular (a
    /// parameter the data do not determine).
    pub fn uncertainty(&self) -> Option<Uncertainty> {
        let j = self.jacobian.as_ref()?;
        let (m, p) = (j.nrows(), j.ncols());
        if m <= p {
            return None;
        }
        let jtj = j.transpose() * j;
        let inv = jtj.try_inverse()?;
        let s2 = self.evaluation.cost / (m - p) as f64;
        let se: Vec<f64> = (0..p).map(|k| (s2 * inv[(k, k)]).sqrt()).collect();
        if se.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let corr = nalgebra::DMatrix::from_fn(p, p, |a, b| {
            inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt()
        });
        Some(Uncertainty {
            standard_errors: se,
            correlation: corr,
            residual_variance: s2,
        })
    }
}

/// Called after every accepted iteration.
pub type IterationCallback = Box<dyn FnMut(&IterationRecord) + Send>;

/// A calibration problem: the law to start from, the parameters to estimate and
/// the positions whose measurements they must explain.
pub struct Calibration {
    /// The law whose parameters are estimated (the others keep these values).
    pub base_law: Arc<dyn Law>,
    /// The estimated parameters.
    pub parameters: Vec<Parameter>,
    /// The experimental positions.
    pub positions: Vec<Position>,
    /// Called after every accepted iteration (progress bars, checkpoints).
    pub on_iteration: Option<IterationCallback>,
}

/// The objective at `values`: every position solved with the law they make, or
/// all refused when the law refuses the values (the error names the parameter).
fn evaluate_values(
    positions: &mut [Position],
    map: &ParameterMap,
    base: &Arc<dyn Law>,
    values: &[f64],
    weights: &Weights,
    update_warm: bool,
) -> Evaluation {
    let applied = map
        .apply(base.as_ref(), values)
        .and_then(|law| apply_active(positions, map, values).map(|()| law));
    match applied {
        Ok(law) => evaluate(positions, &law, weights, update_warm),
        Err(e) => refused(positions, &e.to_string(), weights),
    }
}

/// Sets the active-model values on every position's solver (each keeps its
/// own model's other parameters), checked by the model's rules.
fn apply_active(
    positions: &mut [Position],
    map: &ParameterMap,
    values: &[f64],
) -> Result<(), ParameterError> {
    if !map.has_active() {
        return Ok(());
    }
    for p in positions.iter_mut() {
        if let Some(base) = p.solver.active().copied() {
            p.solver.set_active(map.apply_active(&base, values)?)?;
        }
    }
    Ok(())
}

/// Warnings on a finished run: not converged (the iteration limit, or no step
/// could lower the cost), and parameters that ended on a bound.
fn warnings(
    params: &[Parameter],
    values: &[f64],
    out: &crate::lm::LmOutcome,
    lm: &LmOptions,
) -> Vec<String> {
    let mut w = Vec::new();
    if !out.converged {
        w.push(format!(
            "the calibration did not converge ({} after {} iterations, limit {}): the values are \
             the best found so far, not an optimum; raise optimizer.max_iterations or start closer",
            out.reason, out.iterations, lm.max_iterations
        ));
    }
    for (p, v) in params.iter().zip(values) {
        let tol = 1e-9 * (p.upper - p.lower);
        for (side, b) in [("lower", p.lower), ("upper", p.upper)] {
            if (v - b).abs() <= tol {
                w.push(format!(
                    "{} = {v} is at its {side} bound {b}: the best fit may lie beyond it",
                    p.name
                ));
            }
        }
    }
    w
}

/// Deterministic 64-bit generator (SplitMix64) for the Latin hypercube.
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn latin_hypercube(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix(seed);
    let mut cols: Vec<Vec<f64>> = (0..dim)
        .map(|_| {
            let mut c: Vec<f64> = (0..n).map(|i| (i as f64 + rng.next()) / n as f64).collect();
            // Fisher–Yates
            for i in (1..n).rev() {
                let j = (rng.next() * (i + 1) as f64) as usize;
                c.swap(i, j.min(i));
            }
            c
        })
        .collect();
    (0..n)
        .map(|i| cols.iter_mut().map(|c| c[i]).collect())
        .collect()
}

impl Calibration {
    /// Checks the parameters (bounds, names, and the law's rules at the start
    /// values and at each bound) and that every position has a target.
    pub fn validate(&self) -> Result<(), CalibError> {
        for p in &self.parameters {
            p.validate_with(self.base_law.as_ref(), self.active_model().as_ref())?;
        }
        self.check_bounds_obey_the_law()?;
        if self.positions.is_empty() {
            return Err(CalibError::Position {
                position: "-".into(),
                message: "a calibration needs at least one position".into(),
            });
        }
        for pos in &self.positions {
            if pos.residual_count() == 0 {
                return Err(CalibError::Position {
                    position: pos.name.clone(),
                    message: "it has no target (surface points or a force)".into(),
                });
            }
        }
        Ok(())
    }

    /// The law's rules at the start values, and at each parameter's bounds with
    /// the others at their starts: a bound the law refuses (a pole-zero pole
    /// at 0) is an error before any solve, not a penalised evaluation later.
    fn check_bounds_obey_the_law(&self) -> Result<(), CalibError> {
        let map = self.map()?;
        let starts: Vec<f64> = self.parameters.iter().map(|p| p.start).collect();
        for (k, p) in self.parameters.iter().enumerate() {
            for (what, v) in [
                ("start", p.start),
                ("lower bound", p.lower),
                ("upper bound", p.upper),
            ] {
                let mut values = starts.clone();
                values[k] = v;
                let active = self.active_model();
                let checked = map
                    .apply(self.base_law.as_ref(), &values)
                    .map(|_| ())
                    .and_then(|()| match (&active, map.has_active()) {
                        (Some(a), true) => map.apply_active(a, &values).map(|_| ()),
                        _ => Ok(()),
                    });
                if let Err(e) = checked {
                    return Err(CalibError::Parameter {
                        name: p.name.clone(),
                        message: format!("{what} {v} breaks the law's rules: {e}"),
                    });
                }
            }
        }
        Ok(())
    }

    /// The parameters' names resolved in the law (or the active model), once
    /// per run or evaluation.
    fn map(&self) -> Result<ParameterMap, CalibError> {
        let active = self.active_model();
        ParameterMap::with_active(self.base_law.as_ref(), active.as_ref(), &self.parameters)
    }

    /// The positions' active model (the first position that has one), whose
    /// parameters may be calibrated like the law's.
    fn active_model(&self) -> Option<ActiveModel> {
        self.positions
            .iter()
            .find_map(|p| p.solver.active().copied())
    }

    /// Checks values given by a user (predict, sensitivity) as the law's rules
    /// would check them in a problem file, so that values the law refuses are
    /// an error naming the parameter rather than positions that silently fail
    /// to solve (issue 16 §4).
    pub fn check_values(&self, values: &[f64]) -> Result<(), CalibError> {
        self.map()?
            .apply(self.base_law.as_ref(), values)
            .map_err(|e| CalibError::Parameter {
                name: e.parameter.clone(),
                message: format!("{} = {}: {}", e.law, e.value, e.rule),
            })?;
        Ok(())
    }

    /// The names of the estimated parameters, in order.
    pub fn names(&self) -> Vec<String> {
        self.parameters.iter().map(|p| p.name.clone()).collect()
    }

    fn values_of(&self, u: &[f64]) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(u)
            .map(|(p, x)| p.from_unit(*x))
            .collect()
    }

    /// Evaluates the objective at parameter values (warm starts move on). Values
    /// the law refuses count as a failure of every position.
    pub fn evaluate(&mut self, values: &[f64], weights: &Weights) -> Evaluation {
        match self.map() {
            Ok(map) => evaluate_values(
                &mut self.positions,
                &map,
                &self.base_law,
                values,
                weights,
                true,
            ),
            Err(e) => refused(&self.positions, &e.to_string(), weights),
        }
    }

    fn run_lm(
        &mut self,
        u0: &[f64],
        options: &CalibrationOptions,
        run: usize,
        t0: Instant,
        history: &mut Vec<IterationRecord>,
    ) -> crate::lm::LmOutcome {
        let base = self.base_law.clone();
        let params = self.parameters.clone();
        let map = self.map().expect("validated before the run");
        let weights = options.weights;
        let positions = &mut self.positions;
        let on_it = &mut self.on_iteration;
        let mut last_rms: Option<f64> = None;
        let mut residual = |u: &[f64], kind: EvalKind| -> Option<Vec<f64>> {
            let values: Vec<f64> = params.iter().zip(u).map(|(p, x)| p.from_unit(*x)).collect();
            let ev = evaluate_values(
                positions,
                &map,
                &base,
                &values,
                &weights,
                kind == EvalKind::Point,
            );
            if kind == EvalKind::Point {
                last_rms = ev.surface_rms();
            }
            // every failed position is penalised; a point where all fail is unusable
            (ev.failures < ev.positions.len()).then_some(ev.residuals)
        };
        let mut record = |it: usize, u: &[f64], cost: f64| {
            let values: Vec<f64> = params.iter().zip(u).map(|(p, x)| p.from_unit(*x)).collect();
            let rec = IterationRecord {
                run,
                iteration: it,
                values,
                cost,
                rms_mm: None,
                seconds: t0.elapsed().as_secs_f64(),
            };
            if let Some(cb) = on_it.as_mut() {
                cb(&rec);
            }
            history.push(rec);
        };
        let out = levenberg_marquardt(&mut residual, u0, &options.lm, &mut record);
        // attach the RMS of the accepted point to the last record of this run
        if let Some(last) = history.iter_mut().rev().find(|r| r.run == run) {
            last.rms_mm = last_rms;
        }
        out
    }

    /// Multi-start: screens the Latin-hypercube `candidates` and the start by
    /// one evaluation each (cold starts: a probe far from the last solution
    /// should not warm-start) and returns the `keep` best that solved everywhere.
    fn screen(
        &mut self,
        mut candidates: Vec<Vec<f64>>,
        u_start: Vec<f64>,
        keep: usize,
        options: &CalibrationOptions,
        t0: Instant,
        history: &mut Vec<IterationRecord>,
    ) -> Result<Vec<Vec<f64>>, CalibError> {
        let mut scored: Vec<(f64, Vec<f64>)> = Vec::new();
        candidates.push(u_start);
        for (i, u) in candidates.into_iter().enumerate() {
            for p in self.positions.iter_mut() {
                p.last = None;
            }
            let values = self.values_of(&u);
            let ev = self.evaluate(&values, &options.weights);
            let cost = if ev.failures == 0 {
                ev.cost
            } else {
                f64::INFINITY
            };
            history.push(IterationRecord {
                run: 0,
                iteration: i,
                values,
                cost,
                rms_mm: ev.surface_rms(),
                seconds: t0.elapsed().as_secs_f64(),
            });
            scored.push((cost, u));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        let starts: Vec<Vec<f64>> = scored
            .into_iter()
            .filter(|(c, _)| c.is_finite())
            .take(keep.max(1))
            .map(|(_, u)| u)
            .collect();
        if starts.is_empty() {
            return Err(CalibError::StartFailed(
                "no multi-start point could be solved; widen or move the bounds".into(),
            ));
        }
        Ok(starts)
    }

    /// Runs the calibration.
    pub fn run(&mut self, options: &CalibrationOptions) -> Result<CalibrationResult, CalibError> {
        self.validate()?;
        let t0 = Instant::now();
        let n = self.parameters.len();
        let start_values: Vec<f64> = options
            .resume
            .clone()
            .unwrap_or_else(|| self.parameters.iter().map(|p| p.start).collect());
        let u_start: Vec<f64> = self
            .parameters
            .iter()
            .zip(&start_values)
            .map(|(p, v)| p.to_unit(*v))
            .collect();
        let mut history = Vec::new();
        let mut evaluations = 0usize;
        let starts = match options.global {
            GlobalStrategy::None => vec![u_start],
            GlobalStrategy::MultiStart {
                starts: k,
                keep,
                seed,
            } => {
                let candidates = latin_hypercube(k.max(1), n, seed);
                self.screen(candidates, u_start, keep, options, t0, &mut history)?
            }
        };
        evaluations += history.len();
        let mut best: Option<(crate::lm::LmOutcome, usize)> = None;
        for (run, u0) in starts.iter().enumerate() {
            for p in self.positions.iter_mut() {
                p.last = None;
            }
            let out = self.run_lm(u0, options, run + 1, t0, &mut history);
            evaluations += out.evaluations;
            if best.as_ref().is_none_or(|(b, _)| out.cost < b.cost) {
                best = Some((out, run + 1));
            }
        }
        let (out, _) = best.expect("at least one start");
        if !out.cost.is_finite() {
            return Err(CalibError::StartFailed(out.reason));
        }
        let values = self.values_of(&out.u);
        for p in self.positions.iter_mut() {
            p.last = None;
        }
        let evaluation = self.evaluate(&values, &options.weights);
        evaluations += 1;
        let warnings = warnings(&self.parameters, &values, &out, &options.lm);
        // Jacobian in parameter units: ∂r/∂θ = ∂r/∂u / (upper − lower)
        let jacobian = out.jacobian.map(|mut j| {
            for (k, p) in self.parameters.iter().enumerate() {
                let w = p.upper - p.lower;
                for i in 0..j.nrows() {
                    j[(i, k)] /= w;
                }
            }
            j
        });
        Ok(CalibrationResult {
            names: self.names(),
            values,
            evaluation,
            history,
            evaluations,
            warnings,
            converged: out.converged,
            reason: out.reason,
            seconds: t0.elapsed().as_secs_f64(),
            jacobian,
        })
    }
}
