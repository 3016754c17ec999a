//! Confidence intervals of the fitted parameters: the linearised ones
//! (θ̂ ± t · SE from s²(JᵀJ)⁻¹) and the profile-likelihood ones, which follow
//! the objective itself instead of its quadratic model.
//!
//! The profile of parameter k is S_k(θ) = min over the other parameters of
//! Σr² with θ_k = θ held fixed (re-optimised by the same bounded LM). With
//! s² = S_min / (m − p), the interval at level 1 − α is
//! { θ : S_k(θ) − S_min ≤ s² F(1, m − p; 1 − α) } (Bates & Watts 1988,
//! *Nonlinear Regression Analysis and Its Applications*, §6.1: the profile t
//! function τ(θ) = sign(θ − θ̂) √((S_k(θ) − S_min)/s²) crosses ±t(m − p; 1 −
//! α/2) at the ends, as F(1, ν) = t²(ν)). For a linear model both intervals
//! coincide; along a curved valley (parameters the data determine only in
//! combination) the profile one is wider and lopsided, which is the point.
//!
//! Each end is found by stepping out from θ̂ (first step: the linearised
//! half-width), extrapolating τ by secants until it passes t, then regula
//! falsi on τ until within 2 % of t. An end the profile does not reach inside
//! the parameter's bounds is `None` (the data do not bound it on that side).

use std::cell::{Cell, RefCell};

use pennate_mech::Solution;

use crate::calibration::{Calibration, CalibrationOptions, CalibrationResult};
use crate::lm::{EvalKind, LmOptions, levenberg_marquardt};
use crate::progress::{Phase, Tracker};
use crate::stats::student_t_quantile;

/// How intervals are computed.
#[derive(Clone, Debug)]
pub struct IntervalOptions {
    /// Confidence level (default 0.95).
    pub level: f64,
    /// Compute the profile-likelihood intervals (default true); the
    /// linearised ones cost nothing and are always given.
    pub profile: bool,
    /// Profile points tried per side at most (default 8).
    pub max_points: usize,
    /// The re-optimisation of the other parameters at each profile point.
    pub lm: LmOptions,
    /// τ is accepted within this fraction of t (default 0.02).
    pub tolerance: f64,
}

impl Default for IntervalOptions {
    fn default() -> Self {
        IntervalOptions {
            level: 0.95,
            profile: true,
            max_points: 8,
            lm: LmOptions {
                max_iterations: 20,
                cost_tolerance: 1e-10,
                step_tolerance: 1e-8,
                ..LmOptions::default()
            },
            tolerance: 0.02,
        }
    }
}

/// The intervals of one parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Interval {
    /// The parameter.
    pub name: String,
    /// Its fitted value.
    pub value: f64,
    /// Confidence level.
    pub level: f64,
    /// θ̂ ± t · SE; `None` without standard errors.
    pub linearised: Option<[f64; 2]>,
    /// The profile-likelihood interval; `None` when not computed, an end
    /// `None` when the profile stays below the level up to the bound.
    pub profile: Option<[Option<f64>; 2]>,
    /// The profile points (θ, τ) evaluated, in order.
    pub points: Vec<(f64, f64)>,
    /// Why an interval or an end is missing.
    pub notes: Vec<String>,
}

/// The profile's fixed data for one run.
struct Setting {
    s_min: f64,
    s2: f64,
    t: f64,
    options: IntervalOptions,
    calibration: CalibrationOptions,
}

impl Calibration {
    /// Linearised and (with `options.profile`) profile-likelihood intervals at
    /// the fitted values of `result`, which must come from this calibration.
    /// The positions' warm starts are back at the fitted values afterwards
    /// (their `last` solutions are the fitted ones, for writing meshes).
    pub fn intervals(
        &mut self,
        result: &CalibrationResult,
        calibration: &CalibrationOptions,
        options: &IntervalOptions,
    ) -> Vec<Interval> {
        let p = self.parameters.len();
        let nu = result.observations.saturating_sub(p);
        let se = result.uncertainty().map(|u| u.standard_errors);
        let t = if nu > 0 {
            student_t_quantile(0.5 + 0.5 * options.level, nu as f64)
        } else {
            f64::NAN
        };
        let mut out: Vec<Interval> = (0..p)
            .map(|k| Interval {
                name: self.parameters[k].name.clone(),
                value: result.values[k],
                level: options.level,
                linearised: se
                    .as_ref()
                    .map(|se| [result.values[k] - t * se[k], result.values[k] + t * se[k]]),
                profile: None,
                points: Vec::new(),
                notes: Vec::new(),
            })
            .collect();
        let s_min = result.evaluation.cost;
        if !options.profile {
            return out;
        }
        if nu == 0 || !(s_min > 0.0) {
            for i in &mut out {
                i.notes.push(if nu == 0 {
                    "no profile interval: no more residuals than parameters".into()
                } else {
                    "no profile interval: the residuals are exactly zero".into()
                });
            }
            return out;
        }
        let setting = Setting {
            s_min,
            s2: s_min / nu as f64,
            t,
            options: options.clone(),
            calibration: calibration.clone(),
        };
        let saved: Vec<Option<Solution>> = self.positions.iter().map(|q| q.last.clone()).collect();
        let tracker = RefCell::new(Tracker::new(self.on_progress.take()));
        let t0 = tracker.borrow().elapsed();
        for k in 0..p {
            tracker.borrow_mut().phase(Phase::Profile {
                parameter: self.parameters[k].name.clone(),
            });
            let mut ends = [None, None];
            for (side, sign) in [-1.0, 1.0].into_iter().enumerate() {
                for (q, s) in self.positions.iter_mut().zip(&saved) {
                    q.last = s.clone();
                }
                let done = (2 * k + side) as f64;
                let per_side = (tracker.borrow().elapsed() - t0) / done.max(1.0);
                let left = (done > 0.0).then(|| per_side * (2 * p) as f64 - per_side * done);
                tracker.borrow_mut().set_left(left);
                let first = se
                    .as_ref()
                    .map(|se| t * se[k])
                    .filter(|h| h.is_finite() && *h > 0.0);
                ends[side] =
                    self.profile_end(k, sign, first, result, &setting, &tracker, &mut out[k]);
            }
            out[k].profile = Some(ends);
        }
        for (q, s) in self.positions.iter_mut().zip(saved) {
            q.last = s;
        }
        self.on_progress = tracker.into_inner().into_callback();
        out
    }

    /// S_k(θ): the least Σr² with parameter k at `theta`, the others
    /// re-optimised from `others` (unit coordinates, updated to the optimum).
    /// `None` when no position can be solved.
    fn profile_cost(
        &mut self,
        k: usize,
        theta: f64,
        others: &mut [f64],
        setting: &Setting,
        tracker: &RefCell<Tracker>,
    ) -> Option<f64> {
        let map = self.map().ok()?;
        let params = self.parameters.clone();
        let last_rms = Cell::new(None);
        let values = move |u: &[f64]| -> Vec<f64> {
            let mut it = u.iter();
            (0..params.len())
                .map(|j| {
                    if j == k {
                        theta
                    } else {
                        params[j].from_unit(*it.next().unwrap_or(&0.0))
                    }
                })
                .collect()
        };
        let mut residual = crate::calibration::residual_fn(
            &mut self.positions,
            &map,
            &self.base_law,
            setting.calibration.weights,
            tracker,
            &last_rms,
            values,
        );
        if others.is_empty() {
            let r = residual(&[], EvalKind::Point)?;
            return Some(r.iter().map(|v| v * v).sum());
        }
        let out = levenberg_marquardt(
            &mut residual,
            others,
            &setting.options.lm,
            &mut |_, _, _| {},
        );
        if !out.cost.is_finite() {
            return None;
        }
        others.copy_from_slice(&out.u);
        Some(out.cost)
    }

    /// One end of parameter k's profile interval on the side `sign` (−1, +1).
    fn profile_end(
        &mut self,
        k: usize,
        sign: f64,
        first_step: Option<f64>,
        result: &CalibrationResult,
        setting: &Setting,
        tracker: &RefCell<Tracker>,
        interval: &mut Interval,
    ) -> Option<f64> {
        let par = self.parameters[k].clone();
        let theta_hat = result.values[k];
        let bound = if sign < 0.0 { par.lower } else { par.upper };
        let mut others: Vec<f64> = (0..self.parameters.len())
            .filter(|j| *j != k)
            .map(|j| self.parameters[j].to_unit(result.values[j]))
            .collect();
        let tau = |s: f64| ((s - setting.s_min).max(0.0) / setting.s2).sqrt();
        let target = setting.t;
        let mut h = first_step.unwrap_or(0.05 * (par.upper - par.lower));
        let (mut prev_theta, mut prev_tau, mut prev_others) = (theta_hat, 0.0, others.clone());
        for _ in 0..setting.options.max_points {
            let theta = (theta_hat + sign * h).clamp(par.lower, par.upper);
            if theta == prev_theta {
                break;
            }
            let Some(s) = self.profile_cost(k, theta, &mut others, setting, tracker) else {
                interval.notes.push(format!(
                    "{}: the positions could not be solved at {theta} on the profile; the {} end \
                     is not known",
                    par.name,
                    if sign < 0.0 { "lower" } else { "upper" }
                ));
                return None;
            };
            let tau_here = tau(s);
            interval.points.push((theta, sign * tau_here));
            if tau_here >= target {
                return Some(self.refine(
                    k,
                    [
                        (prev_theta, prev_tau, prev_others),
                        (theta, tau_here, others),
                    ],
                    setting,
                    tracker,
                    interval,
                    sign,
                ));
            }
            // secant extrapolation to τ = t, at least ×1.5 and at most ×4 further
            let dist = (theta - theta_hat).abs();
            let slope = (tau_here - prev_tau) / (theta - prev_theta).abs().max(1e-300);
            let want = if slope > 0.0 {
                dist + 1.1 * (target - tau_here) / slope
            } else {
                4.0 * dist
            };
            h = want.clamp(1.5 * dist, 4.0 * dist);
            (prev_theta, prev_tau, prev_others) = (theta, tau_here, others.clone());
            if theta == bound {
                break;
            }
        }
        interval.notes.push(format!(
            "{}: the profile stays below the {} % level up to {} (the {} end is not determined \
             by the data within the bounds)",
            par.name,
            100.0 * setting.options.level,
            prev_theta,
            if sign < 0.0 { "lower" } else { "upper" }
        ));
        None
    }

    /// Regula falsi on τ(θ) = t between a point below and one above.
    fn refine(
        &mut self,
        k: usize,
        bracket: [(f64, f64, Vec<f64>); 2],
        setting: &Setting,
        tracker: &RefCell<Tracker>,
        interval: &mut Interval,
        sign: f64,
    ) -> f64 {
        let target = setting.t;
        let [mut lo, mut hi] = bracket;
        let tau = |s: f64| ((s - setting.s_min).max(0.0) / setting.s2).sqrt();
        let interpolate = |lo: &(f64, f64, Vec<f64>), hi: &(f64, f64, Vec<f64>)| {
            lo.0 + (target - lo.1) / (hi.1 - lo.1).max(1e-300) * (hi.0 - lo.0)
        };
        if (hi.1 - target).abs() <= setting.options.tolerance * target {
            return hi.0;
        }
        for _ in 0..4 {
            let theta = interpolate(&lo, &hi);
            let mut others = lo.2.clone();
            let Some(s) = self.profile_cost(k, theta, &mut others, setting, tracker) else {
                break;
            };
            let tau_here = tau(s);
            interval.points.push((theta, sign * tau_here));
            if (tau_here - target).abs() <= setting.options.tolerance * target {
                return theta;
            }
            if tau_here < target {
                lo = (theta, tau_here, others);
            } else {
                hi = (theta, tau_here, others);
            }
        }
        interpolate(&lo, &hi)
    }
}
