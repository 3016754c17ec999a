//! Box-bounded Levenberg–Marquardt with finite-difference Jacobians.
//!
//! Written here because argmin 0.11 has no bounded LM and a second nalgebra
//! version would come with the alternatives. Variables are scaled to the unit box
//! [0, 1]ⁿ of their bounds; steps are projected onto it (a variable held at a bound
//! by the gradient does not move); the damping follows Nielsen's update
//! (Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*,
//! 2004, alg. 3.16) with Marquardt's diagonal scaling.

use nalgebra::{DMatrix, DVector};

/// Controls of the Levenberg–Marquardt iteration.
#[derive(Clone, Debug)]
pub struct LmOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when the relative decrease of the cost in an iteration is below this.
    pub cost_tolerance: f64,
    /// Stop when the step (in unit-box coordinates) is below this.
    pub step_tolerance: f64,
    /// Forward-difference step in unit-box coordinates (default 1e-4: at 1e-5
    /// the objective's own noise, ~1e-7 of the residuals on a fitted belly,
    /// corrupted the demo's gradient along its k11–a11 valley).
    pub fd_step: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 40,
            cost_tolerance: 1e-12,
            step_tolerance: 1e-10,
            fd_step: 1e-4,
        }
    }
}

/// Why the iteration stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct LmOutcome {
    /// Final point (unit box).
    pub u: Vec<f64>,
    /// Σr² there.
    pub cost: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Residual evaluations used.
    pub evaluations: usize,
    /// Whether a convergence test was met (not the iteration limit).
    pub converged: bool,
    /// Why it stopped.
    pub reason: String,
    /// Jacobian of the residuals (unit-box columns) at the start of the last
    /// iteration.
    pub jacobian: Option<DMatrix<f64>>,
}

/// What an evaluation is for: an accepted/trial point (warm starts may move) or a
/// finite-difference column (they must not).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalKind {
    /// An accepted or trial point.
    Point,
    /// A finite-difference column.
    Difference,
}

/// The residual function: `None` where the model cannot be evaluated.
pub type ResidualFn<'a> = dyn FnMut(&[f64], EvalKind) -> Option<Vec<f64>> + 'a;

/// Forward-difference Jacobian of the residuals at `u` (residuals `r`),
/// stepping inward at the upper bound; a column whose step cannot be evaluated
/// is tried on the other side, then left zero.
fn fd_jacobian(
    residual: &mut ResidualFn<'_>,
    u: &[f64],
    r: &[f64],
    opts: &LmOptions,
    evaluations: &mut usize,
) -> DMatrix<f64> {
    let n = u.len();
    let m = r.len();
    let mut jac = DMatrix::<f64>::zeros(m, n);
    for k in 0..n {
        let h = if u[k] + opts.fd_step <= 1.0 {
            opts.fd_step
        } else {
            -opts.fd_step
        };
        let mut uk = u.to_vec();
        uk[k] += h;
        *evaluations += 1;
        match residual(&uk, EvalKind::Difference) {
            Some(rk) if rk.len() == m => {
                for i in 0..m {
                    jac[(i, k)] = (rk[i] - r[i]) / h;
                }
            }
            _ => {
                // the other side, then give up on this column
                let mut uk = u.to_vec();
                uk[k] -= h;
                *evaluations += 1;
                if let Some(rk) = residual(&uk, EvalKind::Difference).filter(|rk| rk.len() == m) {
                    for i in 0..m {
                        jac[(i, k)] = (r[i] - rk[i]) / h;
                    }
                }
            }
        }
    }
    jac
}

/// Central-difference Jacobian of the residuals at `u` (residuals `r`) with
/// step `h` in unit-box coordinates, one-sided where the box ends within `h`:
/// truncation error O(h²), and the objective's own noise (Newton and
/// projection tolerances, ~1e-7 of the residuals) divided by h rather than by
/// LM's small forward step. `None` when a column cannot be evaluated on either
/// side.
pub(crate) fn central_jacobian(
    residual: &mut ResidualFn<'_>,
    u: &[f64],
    r: &[f64],
    h: f64,
) -> Option<DMatrix<f64>> {
    let (n, m) = (u.len(), r.len());
    let mut jac = DMatrix::<f64>::zeros(m, n);
    let at = |k: usize, d: f64, residual: &mut ResidualFn<'_>| {
        let mut uk = u.to_vec();
        uk[k] += d;
        residual(&uk, EvalKind::Difference).filter(|rk| rk.len() == m)
    };
    for k in 0..n {
        let up = (u[k] + h <= 1.0).then(|| at(k, h, residual)).flatten();
        let down = (u[k] - h >= 0.0).then(|| at(k, -h, residual)).flatten();
        let column: Vec<f64> = match (up, down) {
            (Some(a), Some(b)) => (0..m).map(|i| (a[i] - b[i]) / (2.0 * h)).collect(),
            (Some(a), None) => (0..m).map(|i| (a[i] - r[i]) / h).collect(),
            (None, Some(b)) => (0..m).map(|i| (r[i] - b[i]) / h).collect(),
            (None, None) => return None,
        };
        for (i, c) in column.into_iter().enumerate() {
            jac[(i, k)] = c;
        }
    }
    Some(jac)
}

/// Nielsen's damping state: μ (negative until the first Jacobian sets it) and
/// its growth factor ν.
struct Damping {
    mu: f64,
    nu: f64,
}

impl Damping {
    fn reject(&mut self) {
        self.mu *= self.nu;
        self.nu *= 2.0;
    }
}

/// The outcome of one damped step.
enum Step {
    /// A point with a lower cost.
    Accepted {
        u: Vec<f64>,
        r: Vec<f64>,
        cost: f64,
        relative_decrease: f64,
    },
    /// The step fell below the step tolerance (converged).
    TooSmall,
    /// No damping in 30 tries lowered the cost.
    Failed,
}

/// Solves (JᵀJ + μ diag(JᵀJ)) δ = −Jᵀr, projects onto the box and accepts
/// the step by the gain ratio ρ, raising μ until one is accepted (Madsen,
/// Nielsen & Tingleff 2004, alg. 3.16).
fn damped_step(
    residual: &mut ResidualFn<'_>,
    u: &[f64],
    r: &[f64],
    cost: f64,
    g: &DVector<f64>,
    a: &DMatrix<f64>,
    opts: &LmOptions,
    damping: &mut Damping,
    evaluations: &mut usize,
) -> Step {
    let n = u.len();
    for _ in 0..30 {
        let mut lhs = a.clone();
        for k in 0..n {
            lhs[(k, k)] += damping.mu * a[(k, k)].max(1e-12 * (1.0 + a[(k, k)]));
        }
        let Some(delta) = lhs.clone().cholesky().map(|c| c.solve(&(-g))) else {
            damping.reject();
            continue;
        };
        let unew: Vec<f64> = (0..n).map(|k| (u[k] + delta[k]).clamp(0.0, 1.0)).collect();
        let s = DVector::from_iterator(n, (0..n).map(|k| unew[k] - u[k]));
        if s.amax() < opts.step_tolerance {
            return Step::TooSmall;
        }
        *evaluations += 1;
        let Some(rn) = residual(&unew, EvalKind::Point).filter(|rn| rn.len() == r.len()) else {
            damping.reject();
            continue;
        };
        let cost_new = rn.iter().map(|v| v * v).sum::<f64>();
        let predicted = -(g.dot(&s) + 0.5 * s.dot(&(a * &s))) * 2.0;
        let actual = cost - cost_new;
        let rho = if predicted > 0.0 {
            actual / predicted
        } else {
            -1.0
        };
        if actual > 0.0 && rho > 0.0 {
            damping.mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            damping.nu = 2.0;
            return Step::Accepted {
                u: unew,
                r: rn,
                cost: cost_new,
                relative_decrease: actual / cost.max(1e-300),
            };
        }
        damping.reject();
    }
    Step::Failed
}

/// Minimises ½‖r(u)‖² over the unit box. `residual` returns `None` when the model
/// cannot be evaluated (treated as an infinitely bad point). `on_iteration` gets
/// (iteration, u, cost) after every accepted step.
pub fn levenberg_marquardt(
    residual: &mut ResidualFn<'_>,
    u0: &[f64],
    opts: &LmOptions,
    on_iteration: &mut dyn FnMut(usize, &[f64], f64),
) -> LmOutcome {
    let n = u0.len();
    let mut u: Vec<f64> = u0.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    let mut evaluations = 0usize;
    let cost_of = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let Some(mut r) = residual(&u, EvalKind::Point) else {
        return LmOutcome {
            u,
            cost: f64::INFINITY,
            iterations: 0,
            evaluations: 1,
            converged: false,
            reason: "the model cannot be evaluated at the start point".into(),
            jacobian: None,
        };
    };
    evaluations += 1;
    let mut cost = cost_of(&r);
    let mut damping = Damping { mu: -1.0, nu: 2.0 };
    let mut reason = String::from("iteration limit reached");
    let mut converged = false;
    let mut last_j: Option<DMatrix<f64>> = None;
    let mut iterations = 0;
    for it in 1..=opts.max_iterations {
        iterations = it;
        let jac = fd_jacobian(residual, &u, &r, opts, &mut evaluations);
        let rv = DVector::from_column_slice(&r);
        let g = jac.transpose() * &rv;
        let a = jac.transpose() * &jac;
        last_j = Some(jac);
        // projected gradient: components pushing out of the box at a bound vanish
        let pg: f64 = (0..n)
            .map(|k| {
                if (u[k] <= 0.0 && g[k] > 0.0) || (u[k] >= 1.0 && g[k] < 0.0) {
                    0.0
                } else {
                    g[k].abs()
                }
            })
            .fold(0.0, f64::max);
        if pg <= 1e-14 * (1.0 + cost) {
            converged = true;
            reason = "gradient vanished".into();
            break;
        }
        if damping.mu < 0.0 {
            let amax = (0..n).map(|k| a[(k, k)]).fold(0.0, f64::max);
            damping.mu = 1e-3 * amax.max(1e-300);
        }
        match damped_step(
            residual,
            &u,
            &r,
            cost,
            &g,
            &a,
            opts,
            &mut damping,
            &mut evaluations,
        ) {
            Step::Accepted {
                u: unew,
                r: rn,
                cost: cost_new,
                relative_decrease,
            } => {
                u = unew;
                r = rn;
                cost = cost_new;
                on_iteration(it, &u, cost);
                if relative_decrease < opts.cost_tolerance {
                    converged = true;
                    reason = "cost decrease below tolerance".into();
                    break;
                }
            }
            Step::TooSmall => {
                converged = true;
                reason = "step below tolerance".into();
                break;
            }
            Step::Failed => {
                reason = "no step reduced the cost".into();
                converged = cost.sqrt() < 1e-12;
                break;
            }
        }
    }
    LmOutcome {
        u,
        cost,
        iterations,
        evaluations,
        converged,
        reason,
        jacobian: last_j,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosenbrock_in_a_box() {
        // residuals of Rosenbrock, parameters x = 4u − 2 ∈ [−2, 2]
        let mut f = |u: &[f64], _: EvalKind| {
            let (x, y) = (4.0 * u[0] - 2.0, 4.0 * u[1] - 2.0);
            Some(vec![10.0 * (y - x * x), 1.0 - x])
        };
        let out = levenberg_marquardt(
            &mut f,
            &[0.2, 0.9],
            &LmOptions {
                max_iterations: 200,
                ..Default::default()
            },
            &mut |_, _, _| {},
        );
        let (x, y) = (4.0 * out.u[0] - 2.0, 4.0 * out.u[1] - 2.0);
        assert!(
            (x - 1.0).abs() < 1e-6 && (y - 1.0).abs() < 1e-6,
            "{x} {y} ({})",
            out.reason
        );
    }

    #[test]
    fn a_minimum_outside_the_box_stops_at_the_bound() {
        // minimum at x = 2 but the box is [0, 1]
        let mut f = |u: &[f64], _: EvalKind| Some(vec![u[0] - 2.0, 0.1 * (u[1] - 0.3)]);
        let out = levenberg_marquardt(
            &mut f,
            &[0.5, 0.5],
            &LmOptions::default(),
            &mut |_, _, _| {},
        );
        assert!(
            (out.u[0] - 1.0).abs() < 1e-12 && (out.u[1] - 0.3).abs() < 1e-6,
            "{:?}",
            out.u
        );
    }
}
