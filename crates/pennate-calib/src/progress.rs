//! Progress of long calibration work, reported after every objective
//! evaluation through [`crate::Calibration::on_progress`]: what is being done,
//! how many evaluations so far, the objective of the last one, the best so
//! far, the time, and an estimate of the time left.
//!
//! The estimate: while Levenberg–Marquardt runs, its steps shrink about
//! geometrically near the optimum, so the iterations left are
//! ln(tolerance / last step) / ln(last step / step before), at the run's
//! seconds per iteration (capped by the iteration limit); for profile
//! intervals, the sides left at the mean time of a side done. `None` until
//! there is something to estimate from.

use std::time::Instant;

/// What the calibration is doing.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// Screening multi-start points.
    Screening,
    /// Levenberg–Marquardt from start `run` (1-based) of `runs`.
    Fitting {
        /// This run.
        run: usize,
        /// Runs in all.
        runs: usize,
    },
    /// The Jacobian for standard errors and identifiability.
    Jacobian,
    /// The profile-likelihood interval of a parameter.
    Profile {
        /// The parameter.
        parameter: String,
    },
}

/// One progress report.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// What is being done.
    pub phase: Phase,
    /// Objective evaluations so far (every solve of all positions).
    pub evaluations: usize,
    /// The objective √Σr² of this evaluation (infinite where a position failed).
    pub objective: f64,
    /// The lowest objective so far.
    pub best: f64,
    /// Seconds since the start.
    pub elapsed_s: f64,
    /// Estimated seconds left, where there is a basis for an estimate.
    pub left_s: Option<f64>,
}

/// Called after every objective evaluation.
pub type ProgressCallback = Box<dyn FnMut(&Progress) + Send>;

/// Counts evaluations and reports them to the callback.
pub(crate) struct Tracker {
    t0: Instant,
    pub(crate) evaluations: usize,
    best: f64,
    phase: Phase,
    left_s: Option<f64>,
    callback: Option<ProgressCallback>,
    // the current LM run: start time, evaluations at its start, last two steps
    run_t0: f64,
    run_evals: usize,
    steps: Vec<f64>,
}

impl Tracker {
    pub(crate) fn new(callback: Option<ProgressCallback>) -> Tracker {
        Tracker {
            t0: Instant::now(),
            evaluations: 0,
            best: f64::INFINITY,
            phase: Phase::Screening,
            left_s: None,
            callback,
            run_t0: 0.0,
            run_evals: 0,
            steps: Vec::new(),
        }
    }

    /// Hands the callback back (to the calibration it was taken from).
    pub(crate) fn into_callback(self) -> Option<ProgressCallback> {
        self.callback
    }

    pub(crate) fn elapsed(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    /// A new phase; the estimate starts afresh.
    pub(crate) fn phase(&mut self, phase: Phase) {
        self.phase = phase;
        self.left_s = None;
        self.run_t0 = self.elapsed();
        self.run_evals = self.evaluations;
        self.steps.clear();
    }

    pub(crate) fn set_left(&mut self, left_s: Option<f64>) {
        self.left_s = left_s;
    }

    /// An accepted LM step of length `step` (unit-box ∞-norm) at iteration
    /// `iteration` of at most `max_iterations`, stopping below `tolerance`;
    /// `runs_after` runs of about this one's length follow.
    pub(crate) fn lm_step(
        &mut self,
        step: f64,
        iteration: usize,
        max_iterations: usize,
        tolerance: f64,
        runs_after: usize,
    ) {
        self.steps.push(step);
        let n = self.steps.len();
        let per_iteration = (self.elapsed() - self.run_t0) / iteration.max(1) as f64;
        let left_here = if n >= 2 && self.steps[n - 2] > 0.0 {
            let ratio = self.steps[n - 1] / self.steps[n - 2];
            let cap = max_iterations.saturating_sub(iteration) as f64;
            if ratio > 0.0 && ratio < 1.0 && step > tolerance {
                Some(((tolerance / step).ln() / ratio.ln()).clamp(1.0, cap.max(1.0)))
            } else if ratio >= 1.0 {
                None
            } else {
                Some(1.0)
            }
        } else {
            None
        };
        self.left_s = left_here.map(|it| {
            it * per_iteration + runs_after as f64 * per_iteration * (iteration as f64 + it)
        });
    }

    /// One evaluation with cost Σr² (infinite when a position failed).
    pub(crate) fn evaluated(&mut self, cost: f64) {
        self.evaluations += 1;
        let objective = cost.sqrt();
        if objective < self.best {
            self.best = objective;
        }
        let report = Progress {
            phase: self.phase.clone(),
            evaluations: self.evaluations,
            objective,
            best: self.best,
            elapsed_s: self.elapsed(),
            left_s: self.left_s,
        };
        if let Some(cb) = self.callback.as_mut() {
            cb(&report);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    #[test]
    fn every_evaluation_is_reported_with_the_best_so_far_and_an_estimate() {
        let seen: Arc<Mutex<Vec<Progress>>> = Arc::default();
        let s = seen.clone();
        let mut t = Tracker::new(Some(Box::new(move |p| s.lock().unwrap().push(p.clone()))));
        t.phase(Phase::Fitting { run: 1, runs: 1 });
        for cost in [4.0, 1.0, f64::INFINITY, 0.25] {
            t.evaluated(cost);
        }
        // one step: nothing to estimate from; two shrinking ones: an estimate
        t.lm_step(0.1, 1, 40, 1e-10, 0);
        assert_eq!(t.left_s, None);
        t.lm_step(0.01, 2, 40, 1e-10, 0);
        let left = t.left_s.expect("an estimate after two shrinking steps");
        assert!(left.is_finite() && left >= 0.0, "{left}");
        // a growing step: no estimate
        t.lm_step(0.05, 3, 40, 1e-10, 0);
        assert_eq!(t.left_s, None);
        t.evaluated(1.0);
        let seen = seen.lock().unwrap();
        let best: Vec<f64> = seen.iter().map(|p| p.best).collect();
        assert_eq!(best, [2.0, 1.0, 1.0, 0.5, 0.5]);
        assert_eq!(seen[2].objective, f64::INFINITY);
        assert_eq!(seen.last().unwrap().evaluations, 5);
        assert!(
            seen.iter()
                .all(|p| p.phase == Phase::Fitting { run: 1, runs: 1 })
        );
    }

    /// ln(tolerance/step)/ln(ratio) iterations at the run's pace: steps
    /// 0.1 → 0.01 with tolerance 1e-10 leave 8 iterations, capped by the
    /// iteration limit.
    #[test]
    fn the_estimate_counts_the_iterations_a_geometric_decay_needs() {
        let mut t = Tracker::new(None);
        t.phase(Phase::Fitting { run: 1, runs: 1 });
        std::thread::sleep(std::time::Duration::from_millis(20));
        t.lm_step(0.1, 1, 40, 1e-10, 0);
        t.lm_step(0.01, 2, 40, 1e-10, 0);
        let per_iteration = (t.elapsed() - t.run_t0) / 2.0;
        let left = t.left_s.unwrap();
        assert!(
            (left / per_iteration - 8.0).abs() < 0.1,
            "{left} vs {per_iteration}"
        );
        t.lm_step(0.001, 3, 4, 1e-10, 0);
        let per_iteration = (t.elapsed() - t.run_t0) / 3.0;
        assert!((t.left_s.unwrap() / per_iteration - 1.0).abs() < 0.1);
    }
}
