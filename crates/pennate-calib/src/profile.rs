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
//! coincide (τ is then exactly (θ − θ̂)/SE); along a curved valley
//! (parameters the data determine only in combination) the profile one is
//! wider and lopsided, which is the point.
//!
//! Each end is found by stepping out from θ̂ (first step: the linearised
//! half-width), extrapolating τ by secants until it passes t, then regula
//! falsi on τ until within 2 % of t. An end the profile does not reach inside
//! the parameter's bounds is `None` (the data do not bound it on that side).
//!
//! [`least_squares_intervals`] does the same for any residual function (the
//! tests check it on problems with known answers); [`Calibration::intervals`]
//! for a calibration, with its warm starts and progress.

use std::cell::{Cell, RefCell};

use nalgebra::DMatrix;
use pennate_mech::Solution;

use crate::calibration::{Calibration, CalibrationOptions, CalibrationResult, UNCERTAINTY_FD_STEP};
use crate::lm::{EvalKind, LmOptions, central_jacobian, levenberg_marquardt};
use crate::parameters::Parameter;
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
            // S_k is needed to a small part of its rise at the ends, s²t²
            // (≈ 4/(m − p) of S_min: 1e-3 for a few thousand points), not
            // to the fit's own tolerances; at 1e-10 / 1e-8 LM chased the
            // objective's noise (~1e-7, Newton and projection tolerances) on
            // the demo, tens of evaluations per profile point
            lm: LmOptions {
                max_iterations: 20,
                cost_tolerance: 1e-7,
                step_tolerance: 1e-6,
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
}

impl Setting {
    fn tau(&self, s: f64) -> f64 {
        ((s - self.s_min).max(0.0) / self.s2).sqrt()
    }
}

/// S_k(θ) for one parameter k: the least Σr² with it at θ, the others
/// re-optimised from `others` (their unit coordinates, updated to the
/// optimum); `None` where the model cannot be evaluated.
type ProfileCost<'a> = dyn FnMut(f64, &mut [f64]) -> Option<f64> + 'a;

/// The linearised intervals (profile `None`) and t(ν; (1 + level)/2), with ν =
/// `observations` − p; `se` the standard errors where known.
fn linearised(
    params: &[Parameter],
    values: &[f64],
    se: Option<&[f64]>,
    observations: usize,
    level: f64,
) -> (Vec<Interval>, f64) {
    let nu = observations.saturating_sub(params.len());
    let t = if nu > 0 {
        student_t_quantile(0.5 + 0.5 * level, nu as f64)
    } else {
        f64::NAN
    };
    let out = params
        .iter()
        .enumerate()
        .map(|(k, p)| Interval {
            name: p.name.clone(),
            value: values[k],
            level,
            linearised: se.map(|se| [values[k] - t * se[k], values[k] + t * se[k]]),
            profile: None,
            points: Vec::new(),
            notes: Vec::new(),
        })
        .collect();
    (out, t)
}

/// The profile's setting, or (with a note on every interval) `None` when
/// there is no profile to compute.
fn setting(
    out: &mut [Interval],
    s_min: f64,
    nu: usize,
    t: f64,
    options: &IntervalOptions,
) -> Option<Setting> {
    if !options.profile {
        return None;
    }
    if nu == 0 || !(s_min > 0.0) {
        for i in out {
            i.notes.push(if nu == 0 {
                "no profile interval: no more residuals than parameters".into()
            } else {
                "no profile interval: the residuals are exactly zero".into()
            });
        }
        return None;
    }
    Some(Setting {
        s_min,
        s2: s_min / nu as f64,
        t,
        options: options.clone(),
    })
}

/// Standard errors √(s² [(JᵀJ)⁻¹]_kk), s² = `cost` / (m − p); `None` without
/// redundancy or with a singular JᵀJ.
fn standard_errors(j: &DMatrix<f64>, cost: f64, m: usize) -> Option<Vec<f64>> {
    let p = j.ncols();
    if m <= p {
        return None;
    }
    let inv = (j.transpose() * j).try_inverse()?;
    let s2 = cost / (m - p) as f64;
    let se: Vec<f64> = (0..p).map(|k| (s2 * inv[(k, k)]).sqrt()).collect();
    se.iter().all(|v| v.is_finite()).then_some(se)
}

/// Linearised and (with `options.profile`) profile-likelihood intervals of a
/// least-squares fit of any model: `residual` maps parameter values (in their
/// units) to residuals, `None` where it cannot be evaluated; `values` is its
/// minimum within the bounds of `params`. The Jacobian is taken by central
/// differences of [`UNCERTAINTY_FD_STEP`] of each range. `None` when the
/// residuals cannot be evaluated at `values`.
pub fn least_squares_intervals(
    residual: &mut dyn FnMut(&[f64]) -> Option<Vec<f64>>,
    params: &[Parameter],
    values: &[f64],
    options: &IntervalOptions,
) -> Option<Vec<Interval>> {
    let p = params.len();
    let r = residual(values)?;
    let (m, s_min) = (r.len(), r.iter().map(|v| v * v).sum::<f64>());
    let to_values =
        |u: &[f64]| -> Vec<f64> { params.iter().zip(u).map(|(q, x)| q.from_unit(*x)).collect() };
    let u: Vec<f64> = params
        .iter()
        .zip(values)
        .map(|(q, v)| q.to_unit(*v))
        .collect();
    let mut in_unit = |u: &[f64], _: EvalKind| residual(&to_values(u));
    let mut j = central_jacobian(&mut in_unit, &u, &r, UNCERTAINTY_FD_STEP)?;
    for (k, q) in params.iter().enumerate() {
        j.column_mut(k).scale_mut(1.0 / (q.upper - q.lower));
    }
    let se = standard_errors(&j, s_min, m);
    let (mut out, t) = linearised(params, values, se.as_deref(), m, options.level);
    let Some(setting) = setting(&mut out, s_min, m.saturating_sub(p), t, options) else {
        return Some(out);
    };
    for k in 0..p {
        let mut cost = |theta: f64, others: &mut [f64]| -> Option<f64> {
            let full = |o: &[f64]| -> Vec<f64> {
                let mut it = o.iter();
                (0..p)
                    .map(|i| {
                        if i == k {
                            theta
                        } else {
                            params[i].from_unit(*it.next().unwrap_or(&0.0))
                        }
                    })
                    .collect()
            };
            if others.is_empty() {
                return residual(&full(&[])).map(|r| r.iter().map(|v| v * v).sum());
            }
            let mut res = |o: &[f64], _: EvalKind| residual(&full(o));
            let lm = levenberg_marquardt(&mut res, others, &setting.options.lm, &mut |_, _, _| {});
            others.copy_from_slice(&lm.u);
            lm.cost.is_finite().then_some(lm.cost)
        };
        let first = se.as_ref().map(|se| t * se[k]);
        let sides = [-1.0, 1.0].map(|sign| {
            profile_end(
                &mut cost,
                params,
                values,
                k,
                sign,
                first,
                &setting,
                &mut out[k],
            )
        });
        out[k].profile = Some(sides);
    }
    Some(out)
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
        let se = result.uncertainty().map(|u| u.standard_errors);
        let params = self.parameters.clone();
        let (mut out, t) = linearised(
            &params,
            &result.values,
            se.as_deref(),
            result.observations,
            options.level,
        );
        let nu = result.observations.saturating_sub(p);
        let Some(setting) = setting(&mut out, result.evaluation.cost, nu, t, options) else {
            return out;
        };
        let saved: Vec<Option<Solution>> = self.positions.iter().map(|q| q.last.clone()).collect();
        let tracker = RefCell::new(Tracker::new(self.on_progress.take()));
        let t0 = tracker.borrow().elapsed();
        for k in 0..p {
            tracker.borrow_mut().phase(Phase::Profile {
                parameter: params[k].name.clone(),
            });
            let mut ends = [None, None];
            for (side, sign) in [-1.0, 1.0].into_iter().enumerate() {
                for (q, s) in self.positions.iter_mut().zip(&saved) {
                    q.last = s.clone();
                }
                let done = (2 * k + side) as f64;
                let per_side = (tracker.borrow().elapsed() - t0) / done.max(1.0);
                let left = (done > 0.0).then(|| per_side * ((2 * p) as f64 - done));
                tracker.borrow_mut().set_left(left);
                let first = se.as_ref().map(|se| t * se[k]);
                let mut cost = |theta: f64, others: &mut [f64]| {
                    self.profile_cost(k, theta, others, calibration, &setting.options.lm, &tracker)
                };
                ends[side] = profile_end(
                    &mut cost,
                    &params,
                    &result.values,
                    k,
                    sign,
                    first,
                    &setting,
                    &mut out[k],
                );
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
        calibration: &CalibrationOptions,
        lm: &LmOptions,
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
            calibration.weights,
            tracker,
            &last_rms,
            values,
        );
        if others.is_empty() {
            let r = residual(&[], EvalKind::Point)?;
            return Some(r.iter().map(|v| v * v).sum());
        }
        let out = levenberg_marquardt(&mut residual, others, lm, &mut |_, _, _| {});
        if !out.cost.is_finite() {
            return None;
        }
        others.copy_from_slice(&out.u);
        Some(out.cost)
    }
}

/// One end of parameter k's profile interval on the side `sign` (−1, +1),
/// from the fitted `values`; `first_step` the linearised half-width, where
/// known.
#[allow(clippy::too_many_arguments)]
fn profile_end(
    cost: &mut ProfileCost<'_>,
    params: &[Parameter],
    values: &[f64],
    k: usize,
    sign: f64,
    first_step: Option<f64>,
    setting: &Setting,
    interval: &mut Interval,
) -> Option<f64> {
    let par = &params[k];
    let theta_hat = values[k];
    let side = if sign < 0.0 { "lower" } else { "upper" };
    let bound = if sign < 0.0 { par.lower } else { par.upper };
    let mut others: Vec<f64> = (0..params.len())
        .filter(|j| *j != k)
        .map(|j| params[j].to_unit(values[j]))
        .collect();
    let target = setting.t;
    let mut h = first_step
        .filter(|h| h.is_finite() && *h > 0.0)
        .unwrap_or(0.05 * (par.upper - par.lower));
    let (mut prev_theta, mut prev_tau, mut prev_others) = (theta_hat, 0.0, others.clone());
    for _ in 0..setting.options.max_points {
        let theta = (theta_hat + sign * h).clamp(par.lower, par.upper);
        if theta == prev_theta {
            break;
        }
        let Some(s) = cost(theta, &mut others) else {
            interval.notes.push(format!(
                "{}: the model could not be evaluated at {theta} on the profile; the {side} end \
                 is not known",
                par.name
            ));
            return None;
        };
        let tau_here = setting.tau(s);
        interval.points.push((theta, sign * tau_here));
        if tau_here >= target {
            let bracket = [
                (prev_theta, prev_tau, prev_others),
                (theta, tau_here, others),
            ];
            return Some(refine(cost, bracket, setting, interval, sign));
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
        "{}: the profile stays below the {} % level up to {} (the {side} end is not determined \
         by the data within the bounds)",
        par.name,
        100.0 * setting.options.level,
        prev_theta
    ));
    None
}

/// Regula falsi on τ(θ) = t between a point below and one above.
fn refine(
    cost: &mut ProfileCost<'_>,
    bracket: [(f64, f64, Vec<f64>); 2],
    setting: &Setting,
    interval: &mut Interval,
    sign: f64,
) -> f64 {
    let target = setting.t;
    let [mut lo, mut hi] = bracket;
    let interpolate = |lo: &(f64, f64, Vec<f64>), hi: &(f64, f64, Vec<f64>)| {
        lo.0 + (target - lo.1) / (hi.1 - lo.1).max(1e-300) * (hi.0 - lo.0)
    };
    if (hi.1 - target).abs() <= setting.options.tolerance * target {
        return hi.0;
    }
    for _ in 0..4 {
        let theta = interpolate(&lo, &hi);
        let mut others = lo.2.clone();
        let Some(s) = cost(theta, &mut others) else {
            break;
        };
        let tau_here = setting.tau(s);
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
