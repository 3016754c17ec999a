//! A calibration: positions, parameters, weights; local (LM) and global
//! (multi-start) estimation; iteration records for progress and checkpoints.

use std::cell::{Cell, RefCell};
use std::sync::Arc;

use nalgebra::DMatrix;
use pennate_mech::{ActiveModel, Law, ParameterError};

use crate::error::CalibError;
use crate::identifiability::{Identifiability, identifiability};
use crate::lm::{EvalKind, LmOptions, central_jacobian, levenberg_marquardt};
use crate::objective::{Evaluation, Position, Target, Weights, evaluate, refused};
use crate::parameters::{Parameter, ParameterMap};
use crate::progress::{Phase, ProgressCallback, Tracker};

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
    /// The measurement noise, where the user states it (the lack-of-fit check).
    pub noise: Noise,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            lm: LmOptions::default(),
            global: GlobalStrategy::None,
            weights: Weights::default(),
            resume: None,
            noise: Noise::default(),
        }
    }
}

/// The stated standard deviation of the measurements, for the lack-of-fit
/// check ([`lack_of_fit`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Noise {
    /// Of a surface point along the surface normal (mm): for isotropic noise,
    /// the σ of each coordinate.
    pub surface_mm: Option<f64>,
    /// Of a measured force (N).
    pub force_n: Option<f64>,
}

/// The residual RMS is "far above" the noise when it exceeds σ by this factor
/// and by the 99.9 % point of noise alone (√(χ²₀.₉₉₉(ν)/ν), which matters for
/// a handful of forces).
pub const LACK_OF_FIT_RATIO: f64 = 1.5;

/// Warnings when the residual RMS is far above the stated noise (see
/// [`LACK_OF_FIT_RATIO`]): the residuals are then systematic — the model, the
/// geometry or the fibres cannot reproduce the measurements — and intervals
/// computed as if they were noise understate the error of the values.
pub fn lack_of_fit(ev: &Evaluation, noise: &Noise, parameters: usize) -> Vec<String> {
    let mut w = Vec::new();
    let points: usize = ev.positions.iter().map(|p| p.points).sum();
    let forces: usize = ev.positions.iter().map(|p| p.force_errors.len()).sum();
    let checks = [
        ("surface", "mm", noise.surface_mm, ev.surface_rms(), points),
        ("force", "N", noise.force_n, ev.force_rms(), forces),
    ];
    for (what, unit, sigma, rms, n) in checks {
        let (Some(sigma), Some(rms)) = (sigma, rms) else {
            continue;
        };
        let nu = (n.saturating_sub(parameters)).max(1) as f64;
        let bound =
            LACK_OF_FIT_RATIO.max((crate::stats::chi_square_quantile(0.999, nu) / nu).sqrt());
        if rms > bound * sigma {
            w.push(format!(
                "the {what} residual RMS {rms:.4} {unit} is {:.1} × the stated measurement noise \
                 {sigma} {unit} (noise alone stays below {bound:.2} ×): the residuals are \
                 systematic, not noise — the model, geometry or fibres cannot reproduce the \
                 measurements — and the intervals understate the error of the values",
                rms / sigma
            ));
        }
    }
    w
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
    /// Residuals that take part in the fit (forces, and surface points of
    /// non-zero weight): the m of s² = cost / (m − p).
    pub observations: usize,
    /// Which parameters the data determine, at the fitted values (from
    /// `jacobian`).
    pub identifiability: Option<Identifiability>,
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
        let (m, p) = (self.observations.min(j.nrows()), j.ncols());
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

/// Step (in unit-box coordinates: a fraction of each parameter's range) of the
/// central differences of the Jacobian for standard errors, intervals and
/// identifiability. LM's forward step (1e-5) is fine for descent but not here:
/// on the demo's fitted belly the objective carries noise of ~1e-7 of its
/// residuals (Newton and projection tolerances), and JᵀJ from steps of 1e-5
/// and 1e-6 came out 1.8× and 13× too large on the diagonal, with the
/// correlation 0.09 and −0.85 instead of 0.99 — standard errors 8× too small.
/// Steps 1e-4 and 1e-3 agree to 0.5 % (docs/notes/calib.md).
pub const UNCERTAINTY_FD_STEP: f64 = 1e-3;

/// Called after every accepted iteration.
pub type IterationCallback = Box<dyn FnMut(&IterationRecord) + Send>;

/// The residual function of LM over `u` (unit-box coordinates of the free
/// parameters): `values` maps it to the full parameter vector. Every evaluation
/// is counted and reported by `tracker`; an accepted or trial point's combined
/// surface RMS is left in `last_rms`.
pub(crate) fn residual_fn<'a>(
    positions: &'a mut [Position],
    map: &'a ParameterMap,
    base: &'a Arc<dyn Law>,
    weights: Weights,
    tracker: &'a RefCell<Tracker>,
    last_rms: &'a Cell<Option<f64>>,
    values: impl Fn(&[f64]) -> Vec<f64> + 'a,
) -> impl FnMut(&[f64], EvalKind) -> Option<Vec<f64>> + 'a {
    move |u: &[f64], kind: EvalKind| {
        let ev = evaluate_values(
            positions,
            map,
            base,
            &values(u),
            &weights,
            kind == EvalKind::Point,
        );
        let usable = ev.failures < ev.positions.len();
        tracker.borrow_mut().evaluated(if ev.failures == 0 {
            ev.cost
        } else {
            f64::INFINITY
        });
        if kind == EvalKind::Point {
            last_rms.set(ev.surface_rms());
        }
        // every failed position is penalised; a point where all fail is unusable
        usable.then_some(ev.residuals)
    }
}

/// A calibration problem: the law to start from, the parameters to estimate and
/// the positions whose measurements they must explain.
pub struct Calibration {
    /// The law whose parameters are estimated (the others keep these values).
    pub base_law: Arc<dyn Law>,
    /// The estimated parameters.
    pub parameters: Vec<Parameter>,
    /// The experimental positions.
    pub positions: Vec<Position>,
    /// Called after every accepted iteration (checkpoints).
    pub on_iteration: Option<IterationCallback>,
    /// Called after every objective evaluation (progress displays): the count,
    /// the objective, the best so far, the time and an estimate of what is left.
    pub on_progress: Option<ProgressCallback>,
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

/// Checks a surface target's weights: one per point, finite and ≥ 0, not all 0.
fn check_weights(position: &Position) -> Result<(), CalibError> {
    for t in &position.targets {
        let Target::Surface {
            points,
            weights: Some(w),
            ..
        } = t
        else {
            continue;
        };
        let bad = |message: String| CalibError::Position {
            position: position.name.clone(),
            message,
        };
        if w.len() != points.len() {
            return Err(bad(format!(
                "{} weights for {} surface points",
                w.len(),
                points.len()
            )));
        }
        if let Some(i) = w.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(bad(format!(
                "point {} has weight {}; weights must be finite and ≥ 0",
                i + 1,
                w[i]
            )));
        }
        if !w.iter().any(|v| *v > 0.0) {
            return Err(bad("every surface point has weight 0".into()));
        }
    }
    Ok(())
}

impl Calibration {
    /// A calibration without callbacks.
    pub fn new(
        base_law: Arc<dyn Law>,
        parameters: Vec<Parameter>,
        positions: Vec<Position>,
    ) -> Calibration {
        Calibration {
            base_law,
            parameters,
            positions,
            on_iteration: None,
            on_progress: None,
        }
    }

    /// Limits the memory of every position's factorisation so that all the
    /// positions solved at once fit in `total_bytes` together: positions are
    /// solved in parallel (one per rayon thread), so each gets
    /// `total / min(positions, threads)`. A position whose factor would need
    /// more is refused before its numeric factorisation, with both sizes
    /// (issue 16 §3), instead of the process being killed later.
    pub fn set_memory_budget(&mut self, total_bytes: Option<u64>) {
        let at_once = self
            .positions
            .len()
            .min(rayon::current_num_threads())
            .max(1);
        for p in &mut self.positions {
            p.solver
                .set_memory_budget(total_bytes.map(|t| t / at_once as u64));
        }
    }

    /// Checks the parameters (bounds, names, and the law's rules at the start
    /// values and at each bound) and that every position has a target (with
    /// one finite weight ≥ 0 per surface point, where weights are given).
    pub fn validate(&self) -> Result<(), CalibError> {
        for p in &self.parameters {
            p.validate_with(self.base_law.as_ref(), self.active_model().as_ref())?;
        }
        self.check_each_law_parameter_set_once()?;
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
            check_weights(pos)?;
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
    pub(crate) fn map(&self) -> Result<ParameterMap, CalibError> {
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

    /// Refuses weights under which no residual counts (`force_weight = 0`
    /// with only force targets): the optimiser would return the start as the
    /// result (issue 16 §4).
    fn check_something_is_weighted(&self, weights: &Weights) -> Result<(), CalibError> {
        let (mut surface, mut force) = (false, false);
        for t in self.positions.iter().flat_map(|p| &p.targets) {
            match t {
                Target::Surface { .. } => surface = true,
                _ => force = true,
            }
        }
        if (surface && weights.surface > 0.0) || (force && weights.force > 0.0) {
            return Ok(());
        }
        let what = match (surface, force) {
            (true, true) => "both surface_weight and force_weight are 0",
            (true, false) => "the targets are surfaces and surface_weight is 0",
            _ => "the targets are forces and force_weight is 0",
        };
        Err(CalibError::NothingToFit(format!(
            "{what}; give the targets' weight a positive value ([objective])"
        )))
    }

    /// A law parameter named by two `[[parameter]]` entries (or by one and a
    /// tie of another) is refused: the second would silently win (issue 16 §4).
    fn check_each_law_parameter_set_once(&self) -> Result<(), CalibError> {
        let mut seen: Vec<(&str, &str)> = Vec::new();
        for p in &self.parameters {
            for n in std::iter::once(&p.name).chain(&p.tied) {
                if let Some((_, first)) = seen.iter().find(|(m, _)| *m == n.as_str()) {
                    return Err(CalibError::Parameter {
                        name: n.clone(),
                        message: format!(
                            "set twice (by parameter `{first}` and by parameter `{}`): name each law parameter once",
                            p.name
                        ),
                    });
                }
                seen.push((n.as_str(), p.name.as_str()));
            }
        }
        Ok(())
    }

    /// Checks values given by a user (predict, sensitivity) as the law's rules
    /// would check them in a problem file, so that values the law refuses are
    /// an error naming the parameter rather than positions that silently fail
    /// to solve (issue 16 §4).
    pub fn check_values(&self, values: &[f64]) -> Result<(), CalibError> {
        let refused = |e: ParameterError| CalibError::Parameter {
            name: e.parameter.clone(),
            message: format!("{} = {}: {}", e.law, e.value, e.rule),
        };
        let map = self.map()?;
        map.apply(self.base_law.as_ref(), values).map_err(refused)?;
        if let Some(active) = self.active_model() {
            map.apply_active(&active, values).map_err(refused)?;
        }
        Ok(())
    }

    /// The names of the estimated parameters, in order.
    pub fn names(&self) -> Vec<String> {
        self.parameters.iter().map(|p| p.name.clone()).collect()
    }

    pub(crate) fn values_of(&self, u: &[f64]) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(u)
            .map(|(p, x)| p.from_unit(*x))
            .collect()
    }

    /// Residuals that take part in the fit (see [`CalibrationResult::observations`]).
    pub fn observations(&self) -> usize {
        self.positions
            .iter()
            .map(|p| p.fitted_residual_count())
            .sum()
    }

    /// Whether any position has a force target (for advice).
    fn has_force_target(&self) -> bool {
        self.positions
            .iter()
            .any(|p| p.targets.iter().any(Target::is_force))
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

    /// The residual Jacobian at `values` (rows residuals, columns parameters in
    /// their own units) by central differences of [`UNCERTAINTY_FD_STEP`] of
    /// each parameter's range (one-sided at a bound); the warm starts are left
    /// at `values`. `None` when the objective cannot be evaluated there.
    pub(crate) fn jacobian_with(
        &mut self,
        values: &[f64],
        options: &CalibrationOptions,
        tracker: &RefCell<Tracker>,
    ) -> Option<DMatrix<f64>> {
        let map = self.map().ok()?;
        let params = self.parameters.clone();
        let u: Vec<f64> = params
            .iter()
            .zip(values)
            .map(|(p, v)| p.to_unit(*v))
            .collect();
        let last_rms = Cell::new(None);
        let p2 = params.clone();
        let mut residual = residual_fn(
            &mut self.positions,
            &map,
            &self.base_law,
            options.weights,
            tracker,
            &last_rms,
            move |u: &[f64]| p2.iter().zip(u).map(|(p, x)| p.from_unit(*x)).collect(),
        );
        let r = residual(&u, EvalKind::Point)?;
        let mut j = central_jacobian(&mut residual, &u, &r, UNCERTAINTY_FD_STEP)?;
        for (k, p) in params.iter().enumerate() {
            j.column_mut(k).scale_mut(1.0 / (p.upper - p.lower));
        }
        Some(j)
    }

    /// The residual Jacobian at `values` (rows residuals, columns parameters in
    /// their own units) by central differences of [`UNCERTAINTY_FD_STEP`] of
    /// each parameter's range; `None` when the objective cannot be evaluated
    /// there.
    pub fn jacobian(
        &mut self,
        values: &[f64],
        options: &CalibrationOptions,
    ) -> Option<DMatrix<f64>> {
        self.with_tracker(|cal, tracker| {
            tracker.borrow_mut().phase(Phase::Jacobian);
            cal.jacobian_with(values, options, tracker)
        })
    }

    /// Runs `f` with a progress tracker that owns the user's callback for the
    /// duration, and gives the callback back afterwards.
    pub(crate) fn with_tracker<R>(
        &mut self,
        f: impl FnOnce(&mut Self, &RefCell<Tracker>) -> R,
    ) -> R {
        let tracker = RefCell::new(Tracker::new(self.on_progress.take()));
        let out = f(self, &tracker);
        self.on_progress = tracker.into_inner().into_callback();
        out
    }

    /// Which parameters the measurements determine at `values` (the start of
    /// `pennate calibrate --check`), without fitting: one evaluation and one
    /// finite-difference column per parameter. `None` when the objective cannot
    /// be evaluated there.
    pub fn identifiability_at(
        &mut self,
        values: &[f64],
        options: &CalibrationOptions,
    ) -> Result<Option<Identifiability>, CalibError> {
        self.validate()?;
        let j = self.jacobian(values, options);
        let force = self.has_force_target();
        Ok(j.map(|j| identifiability(&self.parameters, values, &j, force)))
    }

    fn run_lm(
        &mut self,
        u0: &[f64],
        options: &CalibrationOptions,
        run: (usize, usize),
        tracker: &RefCell<Tracker>,
        history: &mut Vec<IterationRecord>,
    ) -> crate::lm::LmOutcome {
        let params = self.parameters.clone();
        let map = self.map().expect("validated before the run");
        let on_it = &mut self.on_iteration;
        let last_rms = Cell::new(None);
        let p2 = params.clone();
        let mut residual = residual_fn(
            &mut self.positions,
            &map,
            &self.base_law,
            options.weights,
            tracker,
            &last_rms,
            move |u: &[f64]| p2.iter().zip(u).map(|(p, x)| p.from_unit(*x)).collect(),
        );
        tracker.borrow_mut().phase(Phase::Fitting {
            run: run.0,
            runs: run.1,
        });
        let mut previous = u0.to_vec();
        let mut record = |it: usize, u: &[f64], cost: f64| {
            let step = u
                .iter()
                .zip(&previous)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            previous = u.to_vec();
            let mut t = tracker.borrow_mut();
            t.lm_step(
                step,
                it,
                options.lm.max_iterations,
                options.lm.step_tolerance,
                run.1 - run.0,
            );
            let values: Vec<f64> = params.iter().zip(u).map(|(p, x)| p.from_unit(*x)).collect();
            // the accepted point was the last one evaluated
            let rec = IterationRecord {
                run: run.0,
                iteration: it,
                values,
                cost,
                rms_mm: last_rms.get(),
                seconds: t.elapsed(),
            };
            drop(t);
            if let Some(cb) = on_it.as_mut() {
                cb(&rec);
            }
            history.push(rec);
        };
        levenberg_marquardt(&mut residual, u0, &options.lm, &mut record)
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
        tracker: &RefCell<Tracker>,
        history: &mut Vec<IterationRecord>,
    ) -> Result<Vec<Vec<f64>>, CalibError> {
        let mut scored: Vec<(f64, Vec<f64>)> = Vec::new();
        candidates.push(u_start);
        let total = candidates.len();
        tracker.borrow_mut().phase(Phase::Screening);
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
            let mut t = tracker.borrow_mut();
            let per = t.elapsed() / (i + 1) as f64;
            t.set_left(Some(per * (total - i - 1) as f64));
            t.evaluated(cost);
            history.push(IterationRecord {
                run: 0,
                iteration: i,
                values,
                cost,
                rms_mm: ev.surface_rms(),
                seconds: t.elapsed(),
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

    /// The start points of the LM runs in unit coordinates (the start values or
    /// the resumed ones, or the multi-start screen's best).
    fn starts(
        &mut self,
        options: &CalibrationOptions,
        tracker: &RefCell<Tracker>,
        history: &mut Vec<IterationRecord>,
    ) -> Result<Vec<Vec<f64>>, CalibError> {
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
        match options.global {
            GlobalStrategy::None => Ok(vec![u_start]),
            GlobalStrategy::MultiStart {
                starts: k,
                keep,
                seed,
            } => {
                let candidates = latin_hypercube(k.max(1), self.parameters.len(), seed);
                self.screen(candidates, u_start, keep, options, tracker, history)
            }
        }
    }

    /// LM's reason for an unusable start, with each position's own reason
    /// (a solve that failed, a factor above the memory budget), found by
    /// solving the positions once more at that point: this is the error path,
    /// and LM's residual callback keeps only the residuals.
    fn why_unsolved(&mut self, out: &crate::lm::LmOutcome) -> String {
        let values = self.values_of(&out.u);
        let ev = self.evaluate(&values, &Weights::default());
        let reasons: Vec<String> = ev
            .positions
            .iter()
            .filter_map(|p| {
                p.message
                    .as_ref()
                    .map(|m| format!("position {}: {m}", p.name))
            })
            .collect();
        if reasons.is_empty() {
            out.reason.clone()
        } else {
            format!("{} ({})", out.reason, reasons.join("; "))
        }
    }

    /// Runs the calibration: LM from each start, the best kept; at its values
    /// the Jacobian (recomputed when LM's last one was taken before its last
    /// step), the identifiability, and the warnings (not converged, on a
    /// bound, not determined, lack of fit).
    pub fn run(&mut self, options: &CalibrationOptions) -> Result<CalibrationResult, CalibError> {
        self.validate()?;
        self.check_something_is_weighted(&options.weights)?;
        self.with_tracker(|cal, tracker| cal.run_tracked(options, tracker))
    }

    fn run_tracked(
        &mut self,
        options: &CalibrationOptions,
        tracker: &RefCell<Tracker>,
    ) -> Result<CalibrationResult, CalibError> {
        let mut history = Vec::new();
        let starts = self.starts(options, tracker, &mut history)?;
        let mut best: Option<crate::lm::LmOutcome> = None;
        for (run, u0) in starts.iter().enumerate() {
            for p in self.positions.iter_mut() {
                p.last = None;
            }
            let out = self.run_lm(u0, options, (run + 1, starts.len()), tracker, &mut history);
            if best.as_ref().is_none_or(|b| out.cost < b.cost) {
                best = Some(out);
            }
        }
        let out = best.expect("at least one start");
        if !out.cost.is_finite() {
            return Err(CalibError::StartFailed(self.why_unsolved(&out)));
        }
        let values = self.values_of(&out.u);
        for p in self.positions.iter_mut() {
            p.last = None;
        }
        tracker.borrow_mut().phase(Phase::Jacobian);
        // not LM's last forward-difference Jacobian: its step is too small for
        // standard errors (see UNCERTAINTY_FD_STEP)
        let jacobian = self.jacobian_with(&values, options, tracker);
        // the evaluation (and the warm starts, for the meshes) at the values
        let evaluation = self.evaluate(&values, &options.weights);
        tracker.borrow_mut().evaluated(evaluation.cost);
        let mut warnings = warnings(&self.parameters, &values, &out, &options.lm);
        let force = self.has_force_target();
        let identifiability = jacobian
            .as_ref()
            .map(|j| identifiability(&self.parameters, &values, j, force));
        if let Some(id) = &identifiability {
            warnings.extend(id.unidentified.iter().map(|u| u.note.clone()));
        }
        warnings.extend(lack_of_fit(
            &evaluation,
            &options.noise,
            self.parameters.len(),
        ));
        let t = tracker.borrow();
        Ok(CalibrationResult {
            names: self.names(),
            values,
            evaluation,
            history,
            evaluations: t.evaluations,
            warnings,
            converged: out.converged,
            reason: out.reason,
            seconds: t.elapsed(),
            jacobian,
            observations: self.observations(),
            identifiability,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::PositionResult;

    /// Four force positions with errors of about `error` N.
    fn forces(error: f64) -> Evaluation {
        Evaluation {
            positions: [1.0, -1.2, 0.9, -0.8]
                .iter()
                .map(|s| PositionResult {
                    force_errors: vec![s * error],
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    /// The force branch: errors at the stated σ pass (ν = 2: noise alone may
    /// reach √(χ²₀.₉₉₉(2)/2) ≈ 2.6 σ); errors ten times σ are systematic.
    #[test]
    fn force_errors_far_above_the_stated_noise_are_called_systematic() {
        let noise = Noise {
            surface_mm: None,
            force_n: Some(0.05),
        };
        assert!(lack_of_fit(&forces(0.05), &noise, 2).is_empty());
        assert!(lack_of_fit(&forces(0.12), &noise, 2).is_empty());
        let w = lack_of_fit(&forces(0.5), &noise, 2);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with(
                "the force residual RMS 0.4931 N is 9.9 × the stated measurement noise 0.05 N"
            ) && w[0].contains("systematic"),
            "{}",
            w[0]
        );
        // no stated noise, no check
        assert!(lack_of_fit(&forces(0.5), &Noise::default(), 2).is_empty());
    }
}
