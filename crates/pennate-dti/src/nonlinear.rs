//! Nonlinear tensor fits on the signal: DIPY's `nlls`, the positive-definite
//! fit in the Cholesky parametrisation, and DIPY's RESTORE.
//!
//! **Model** (DIPY's `nlls_fit_tensor`): the seven log-linear unknowns
//! `β = [Dxx, Dxy, Dyy, Dxz, Dyz, Dzz, −ln S0]` of [`crate::design`], the
//! predicted signal `Ŝ_n = exp(X_n · β)`, and the objective
//! `Σ_n w_n (S_n − Ŝ_n)²` over the samples `S_n` raised to `min_signal`
//! (unweighted, `w = 1`, except in RESTORE's reweighting). DIPY starts from the
//! OLS β; the fit kernel ([`crate::TensorModel`]) starts from the WLS β (one
//! reweighting of OLS, computed for the whole block at once), which is nearer
//! the minimum and saves steps, while the same minimum is reached (same
//! objective to 1e-12, tests/nonlinear.rs). The minimiser is
//! Levenberg–Marquardt with Marquardt's diagonal scaling
//! (`(JᵀJ + μ diag JᵀJ) δ = −Jᵀr`, `J_n = −√w_n Ŝ_n X_n`), which is what
//! DIPY's `scipy.optimize.leastsq` (MINPACK `lmder`) runs, taking the Newton
//! step on the full Hessian `Σ w Ŝ (2Ŝ − S) X Xᵀ` (closed form) where it is
//! positive definite; ours stops on a relative step below [`STEP_TOL`] or a
//! predicted decrease below [`DECREASE_TOL`] of the objective instead of
//! MINPACK's 1.5e-8, so it lands at least as close to the minimum.
//!
//! **Speed** ([`minimise_linear`], the per-voxel path of `nlls`): the
//! predictions `exp(X β)` of an accepted trial are kept for the next local
//! model (one pass of exponentials per step, not two), the Hessian is summed
//! from the design's precomputed row products `x xᵀ` (28 contiguous
//! multiply-adds per sample, vectorised), the Gauss–Newton matrix only where
//! the Hessian is not positive definite, and no voxel allocates
//! ([`LmWork`] is per worker). DIPY returns the eigenvalues of
//! `β[..6]` clipped at `1e-6 / −min(X)` and `S0 = exp(−β7)`: here the same
//! through [`crate::EigenRule::Dipy`].
//!
//! **Positive-definite fit** (`nlls-pd`): the same objective over `D = L Lᵀ`,
//! `L` lower triangular (the Cholesky parametrisation of Koay, Carew,
//! Alexander, Basser & Meyerand 2006, *Magn. Reson. Med.* 55:930–936; Wang,
//! Vemuri, Chen & Mareci 2004, *IEEE TMI* 23:930–939), so every tensor is
//! positive semi-definite by construction. Where the unconstrained NLLS
//! minimum is already positive definite it is also the constrained minimum and
//! is kept; the other voxels are refitted from the NLLS tensor with its
//! eigenvalues raised to the eigenvalue floor.
//!
//! **RESTORE** (Chang, Jones & Pierpaoli 2005, *Magn. Reson. Med.*
//! 53:1088–1095), as DIPY 1.12's `restore_fit_tensor` runs it: NLLS; if any
//! residual exceeds `3σ` (σ given, or per voxel `1.4826 √(N/(N−7)) MAD` of the
//! residuals), up to ten reweighted NLLS fits with Geman–McClure weights
//! `C² / (C² + r²)²`, `C` the MAD estimate of the previous residuals, each
//! started from the previous fit (the first from OLS), until β changes by less
//! than 0.1 %; then the samples with `|r| > 3C` are dropped and the tensor is
//! refitted (OLS start, unweighted NLLS) on the rest. DIPY's own quirk is kept
//! so the two agree: a given σ only decides whether to reweight; the weights
//! and the final outlier test use the MAD estimate.

use crate::fastmath::{fast_exp, fast_ln};

/// Relative step (per group: the six tensor unknowns, and the S0 unknown)
/// below which the minimisation has converged.
pub const STEP_TOL: f64 = 1e-10;
/// Relative decrease of the objective that the local (Gauss–Newton) model
/// predicts for the step, below which the minimisation has converged: the
/// objective is then flat to rounding (~1e-16 relative) and no step can be
/// told from noise.
pub const DECREASE_TOL: f64 = 1e-14;
/// Iterations (accepted and rejected steps) before a voxel is reported as not
/// converged (its last iterate is kept).
pub const MAX_ITERATIONS: usize = 200;
/// RESTORE's reweighting rounds (DIPY: 10).
pub const RESTORE_ROUNDS: usize = 10;

/// How the seven unknowns map to β.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parametrisation {
    /// `p = β`.
    Linear,
    /// `p = [l11, l21, l22, l31, l32, l33, β7]`, `D = L Lᵀ`.
    Cholesky,
}

/// The outcome of one minimisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmResult {
    /// The log-linear unknowns at the minimum.
    pub beta: [f64; 7],
    /// `Σ w (S − Ŝ)²` there.
    pub sse: f64,
    /// `false` when [`MAX_ITERATIONS`] ran out or the start was singular.
    pub converged: bool,
    /// Steps tried (accepted and rejected).
    pub iterations: usize,
    /// The unknowns of the parametrisation at the minimum.
    pub params: [f64; 7],
}

/// One voxel's signal and the design rows it is fitted with.
#[derive(Debug, Clone, Copy)]
pub struct VoxelProblem<'a> {
    /// Design rows ([`crate::design::design_row`]).
    pub rows: &'a [[f64; 7]],
    /// Samples (already raised to `min_signal`), one per row.
    pub signal: &'a [f64],
    /// Weights on the squared residuals (`None`: all 1).
    pub weights: Option<&'a [f64]>,
}

/// β of the parameters `p`.
fn beta_of(p: &[f64; 7], param: Parametrisation) -> [f64; 7] {
    match param {
        Parametrisation::Linear => *p,
        Parametrisation::Cholesky => {
            let [l11, l21, l22, l31, l32, l33, b7] = *p;
            [
                l11 * l11,
                l11 * l21,
                l21 * l21 + l22 * l22,
                l11 * l31,
                l21 * l31 + l22 * l32,
                l31 * l31 + l32 * l32 + l33 * l33,
                b7,
            ]
        }
    }
}

/// `∂β/∂p` (row = β index, column = p index).
fn dbeta_dp(p: &[f64; 7], param: Parametrisation) -> [[f64; 7]; 7] {
    let mut m = [[0.0; 7]; 7];
    match param {
        Parametrisation::Linear => {
            for (i, row) in m.iter_mut().enumerate() {
                row[i] = 1.0;
            }
        }
        Parametrisation::Cholesky => {
            let [l11, l21, l22, l31, l32, l33, _] = *p;
            m[0][0] = 2.0 * l11;
            m[1][0] = l21;
            m[1][1] = l11;
            m[2][1] = 2.0 * l21;
            m[2][2] = 2.0 * l22;
            m[3][0] = l31;
            m[3][3] = l11;
            m[4][1] = l31;
            m[4][2] = l32;
            m[4][3] = l21;
            m[4][4] = l22;
            m[5][3] = 2.0 * l31;
            m[5][4] = 2.0 * l32;
            m[5][5] = 2.0 * l33;
            m[6][6] = 1.0;
        }
    }
    m
}

fn dot7(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    let mut s = 0.0;
    for i in 0..7 {
        s += a[i] * b[i];
    }
    s
}

/// `Σ w (S − exp(X β))²`.
pub fn sse(problem: &VoxelProblem<'_>, beta: &[f64; 7]) -> f64 {
    let mut s = 0.0;
    for (n, (row, &y)) in problem.rows.iter().zip(problem.signal).enumerate() {
        let r = y - fast_exp(dot7(row, beta));
        let w = problem.weights.map_or(1.0, |w| w[n]);
        s += w * r * r;
    }
    s
}

/// The local model of `f/2` at `p`: the Gauss–Newton matrix `JᵀJ`, the full
/// Hessian `JᵀJ + Σ r ∇²r`, and the gradient `Jᵀr`.
///
/// In β: `JᵀJ = Σ w Ŝ² X Xᵀ` and, since `∇²r_n = −√w Ŝ X Xᵀ`, the Hessian is
/// `Σ w Ŝ (2Ŝ − S) X Xᵀ`. In the Cholesky unknowns `β(p)`: `Mᵀ (·) M` with
/// `M = ∂β/∂p`, plus `Σ_k (∂f/2∂β_k) ∇²β_k` in the Hessian (the `∇²β_k` are
/// constant: β is quadratic in `L`). The second-order term matters where the
/// residuals are large (low SNR): Gauss–Newton converges only linearly there.
struct LocalModel {
    gauss_newton: [[f64; 7]; 7],
    hessian: [[f64; 7]; 7],
    gradient: [f64; 7],
}

fn local_model(problem: &VoxelProblem<'_>, p: &[f64; 7], param: Parametrisation) -> LocalModel {
    let beta = beta_of(p, param);
    let mut a = [[0.0; 7]; 7];
    let mut h = [[0.0; 7]; 7];
    let mut g = [0.0; 7];
    for (n, (row, &y)) in problem.rows.iter().zip(problem.signal).enumerate() {
        let pred = fast_exp(dot7(row, &beta));
        let w = problem.weights.map_or(1.0, |w| w[n]);
        let (wa, wh, wg) = (
            w * pred * pred,
            w * pred * (2.0 * pred - y),
            -w * (y - pred) * pred,
        );
        for i in 0..7 {
            g[i] += wg * row[i];
            for k in 0..=i {
                let xx = row[i] * row[k];
                a[i][k] += wa * xx;
                h[i][k] += wh * xx;
            }
        }
    }
    for i in 0..7 {
        for k in i + 1..7 {
            a[i][k] = a[k][i];
            h[i][k] = h[k][i];
        }
    }
    if param != Parametrisation::Cholesky {
        return LocalModel {
            gauss_newton: a,
            hessian: h,
            gradient: g,
        };
    }
    let m = dbeta_dp(p, param);
    let mut hp = congruence(&m, &h);
    for (i, j, k, v) in CHOLESKY_SECOND_DERIVATIVES {
        hp[i][j] += g[k] * v;
        if i != j {
            hp[j][i] += g[k] * v;
        }
    }
    let gp = std::array::from_fn(|c| (0..7).map(|b| m[b][c] * g[b]).sum());
    LocalModel {
        gauss_newton: congruence(&m, &a),
        hessian: hp,
        gradient: gp,
    }
}

/// `Mᵀ A M`.
fn congruence(m: &[[f64; 7]; 7], a: &[[f64; 7]; 7]) -> [[f64; 7]; 7] {
    let mut am = [[0.0; 7]; 7];
    for i in 0..7 {
        for j in 0..7 {
            am[i][j] = (0..7).map(|k| a[i][k] * m[k][j]).sum();
        }
    }
    let mut out = [[0.0; 7]; 7];
    for i in 0..7 {
        for j in 0..7 {
            out[i][j] = (0..7).map(|k| m[k][i] * am[k][j]).sum();
        }
    }
    out
}

/// The non-zero `∂²β_k/∂p_i∂p_j` of the Cholesky parametrisation as
/// `(i, j, k, value)`, `i ≤ j`, p = `[l11, l21, l22, l31, l32, l33, β7]`.
const CHOLESKY_SECOND_DERIVATIVES: [(usize, usize, usize, f64); 11] = [
    (0, 0, 0, 2.0),
    (0, 1, 1, 1.0),
    (1, 1, 2, 2.0),
    (2, 2, 2, 2.0),
    (0, 3, 3, 1.0),
    (1, 3, 4, 1.0),
    (2, 4, 4, 1.0),
    (3, 3, 5, 2.0),
    (4, 4, 5, 2.0),
    (5, 5, 5, 2.0),
    (6, 6, 6, 0.0),
];

/// Solves `(A + μ diag A) δ = −g` by Cholesky on the Jacobi-scaled matrix
/// (unit diagonal before damping, which removes the 1 : b² spread between the
/// S0 and the tensor unknowns). `None` when it is not positive definite.
fn damped_step(a: &[[f64; 7]; 7], g: &[f64; 7], mu: f64, levenberg: bool) -> Option<[f64; 7]> {
    // Scales from the diagonal, floored at SCALE_FLOOR of its largest entry: an
    // unknown the residuals hardly depend on (l_ii ≈ 0 in the Cholesky
    // parametrisation) would otherwise get a scaled step so large that every
    // trial is rejected and the damping stalls all the other unknowns.
    let top = (0..7).map(|i| a[i][i]).fold(0.0, f64::max);
    if !(top > 0.0 && top.is_finite()) {
        return None;
    }
    let d: [f64; 7] = std::array::from_fn(|i| 1.0 / a[i][i].max(SCALE_FLOOR * top).sqrt());
    let mut l = [[0.0; 7]; 7];
    for i in 0..7 {
        for j in 0..=i {
            let mut s = a[i][j] * d[i] * d[j];
            if i == j {
                let w = if levenberg {
                    top
                } else {
                    a[i][i].max(SCALE_FLOOR * top)
                };
                s += mu * w * d[i] * d[i];
            }
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 1e-300) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut z = [0.0; 7];
    for i in 0..7 {
        let mut s = -g[i] * d[i];
        for k in 0..i {
            s -= l[i][k] * z[k];
        }
        z[i] = s / l[i][i];
    }
    let mut x = [0.0; 7];
    for i in (0..7).rev() {
        let mut s = z[i];
        for k in i + 1..7 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    for i in 0..7 {
        x[i] *= d[i];
    }
    Some(x)
}

/// `f(p) − ‖r + J δ‖²` = `−2 gᵀδ − δᵀ A δ`: the decrease the linearised
/// model promises for the step `δ`.
fn predicted_decrease(a: &[[f64; 7]; 7], g: &[f64; 7], step: &[f64; 7]) -> f64 {
    let mut q = 0.0;
    for i in 0..7 {
        let mut ai = 0.0;
        for k in 0..7 {
            ai += a[i][k] * step[k];
        }
        q += step[i] * ai;
    }
    -2.0 * dot7(g, step) - q
}

/// The step is negligible against the parameters, group by group.
fn small_step(p: &[f64; 7], step: &[f64; 7]) -> bool {
    let n6 = |v: &[f64; 7]| v[..6].iter().map(|x| x * x).sum::<f64>().sqrt();
    n6(step) <= STEP_TOL * n6(p) && step[6].abs() <= STEP_TOL * (1.0 + p[6].abs())
}

/// What the Levenberg–Marquardt driver ([`levenberg_marquardt`]) needs of an
/// objective `f(p) = Σ w (S − exp(X β(p)))²`: its value at trial points, and
/// the local model (full Hessian, gradient, on request the Gauss–Newton
/// matrix) at the current point, which is the last accepted trial.
trait Objective {
    /// `f` at `p`; `p` becomes the current point if [`Objective::accept`]
    /// follows.
    fn value(&mut self, p: &[f64; 7]) -> f64;
    /// The point of the last [`Objective::value`] is the current one.
    fn accept(&mut self);
    /// Full Hessian and gradient of `f/2` at the current point `p`.
    fn model(&mut self, p: &[f64; 7]) -> ([[f64; 7]; 7], [f64; 7]);
    /// Gauss–Newton matrix `JᵀJ` at the current point `p`.
    fn gauss_newton(&mut self, p: &[f64; 7]) -> [[f64; 7]; 7];
    /// Levenberg's damping `μ max(diag)` instead of Marquardt's `μ diag`
    /// (the Cholesky unknowns, whose diagonal can vanish at a saddle).
    fn levenberg(&self) -> bool {
        false
    }
}

/// Any parametrisation, recomputing the predictions at every call (the
/// reference path: positive-definite refits, RESTORE, the public
/// [`minimise`]).
struct General<'p, 'a> {
    problem: &'p VoxelProblem<'a>,
    param: Parametrisation,
}

impl Objective for General<'_, '_> {
    fn value(&mut self, p: &[f64; 7]) -> f64 {
        sse(self.problem, &beta_of(p, self.param))
    }
    fn accept(&mut self) {}
    fn model(&mut self, p: &[f64; 7]) -> ([[f64; 7]; 7], [f64; 7]) {
        let m = local_model(self.problem, p, self.param);
        (m.hessian, m.gradient)
    }
    fn gauss_newton(&mut self, p: &[f64; 7]) -> [[f64; 7]; 7] {
        local_model(self.problem, p, self.param).gauss_newton
    }
    fn levenberg(&self) -> bool {
        self.param == Parametrisation::Cholesky
    }
}

/// Work buffers of [`minimise_linear`], one set per worker (sized to the
/// number of volumes), so that no voxel allocates.
#[derive(Debug, Clone, Default)]
pub struct LmWork {
    /// `exp(X_n β)` at the current point.
    pred: Vec<f64>,
    /// The same at the trial point.
    trial: Vec<f64>,
    /// Per-sample weight of the Hessian (or Gauss–Newton) sum.
    wh: Vec<f64>,
}

impl LmWork {
    /// Buffers for `n` samples.
    pub fn new(n: usize) -> Self {
        LmWork {
            pred: vec![0.0; n],
            trial: vec![0.0; n],
            wh: vec![0.0; n],
        }
    }
}

/// The products `x_a x_b` (a ≤ b, row-major upper triangle, 28 per row) of
/// every design row, `out[n * 28 + e]`: what [`minimise_linear`] sums the
/// Hessian from.
pub fn row_products(rows: &[[f64; 7]]) -> Vec<f64> {
    let mut out = Vec::with_capacity(rows.len() * 28);
    for row in rows {
        for a in 0..7 {
            for b in a..7 {
                out.push(row[a] * row[b]);
            }
        }
    }
    out
}

/// The log-linear unknowns, the predictions kept from the accepted trial
/// (so each accepted step costs one pass of exponentials, not two), and the
/// Hessian summed as `Σ_n h_n (x xᵀ)_n` over precomputed row products — 28
/// multiply-adds per sample in one contiguous, vectorised loop.
struct Linear<'p, 'a, 'w> {
    problem: &'p VoxelProblem<'a>,
    products: &'p [f64],
    work: &'w mut LmWork,
}

impl Linear<'_, '_, '_> {
    /// `Σ_n c_n (x xᵀ)_n` for `c = work.wh`, as a full matrix.
    #[inline(always)]
    fn weighted_products(&self) -> [[f64; 7]; 7] {
        let mut acc = [0.0; 28];
        for (n, &c) in self.work.wh.iter().enumerate() {
            let xx: &[f64; 28] = self.products[n * 28..n * 28 + 28].try_into().unwrap();
            for e in 0..28 {
                acc[e] += c * xx[e];
            }
        }
        let mut m = [[0.0; 7]; 7];
        let mut e = 0;
        for a in 0..7 {
            for b in a..7 {
                m[a][b] = acc[e];
                m[b][a] = acc[e];
                e += 1;
            }
        }
        m
    }
}

impl Objective for Linear<'_, '_, '_> {
    #[inline(always)]
    fn value(&mut self, p: &[f64; 7]) -> f64 {
        let rows = self.problem.rows;
        let trial = &mut self.work.trial;
        for (t, row) in trial.iter_mut().zip(rows) {
            *t = dot7(row, p);
        }
        for t in trial.iter_mut() {
            *t = fast_exp(*t);
        }
        let mut s = 0.0;
        match self.problem.weights {
            None => {
                for (&y, &t) in self.problem.signal.iter().zip(trial.iter()) {
                    s += (y - t) * (y - t);
                }
            }
            Some(w) => {
                for ((&y, &t), &w) in self.problem.signal.iter().zip(trial.iter()).zip(w) {
                    s += w * (y - t) * (y - t);
                }
            }
        }
        s
    }
    #[inline(always)]
    fn accept(&mut self) {
        std::mem::swap(&mut self.work.pred, &mut self.work.trial);
    }
    #[inline(always)]
    fn model(&mut self, _p: &[f64; 7]) -> ([[f64; 7]; 7], [f64; 7]) {
        // ∂(f/2)/∂β = −Σ w (S − Ŝ) Ŝ x; ∂²(f/2)/∂β² = Σ w Ŝ (2Ŝ − S) x xᵀ.
        let mut g = [0.0; 7];
        let work = &mut *self.work;
        for n in 0..work.pred.len() {
            let (pred, y) = (work.pred[n], self.problem.signal[n]);
            let w = self.problem.weights.map_or(1.0, |w| w[n]);
            work.wh[n] = w * pred * (2.0 * pred - y);
            let wg = -w * (y - pred) * pred;
            let row = &self.problem.rows[n];
            for c in 0..7 {
                g[c] += wg * row[c];
            }
        }
        (self.weighted_products(), g)
    }
    #[inline(always)]
    fn gauss_newton(&mut self, _p: &[f64; 7]) -> [[f64; 7]; 7] {
        let work = &mut *self.work;
        for n in 0..work.pred.len() {
            let w = self.problem.weights.map_or(1.0, |w| w[n]);
            work.wh[n] = w * work.pred[n] * work.pred[n];
        }
        self.weighted_products()
    }
}

/// Levenberg–Marquardt from `start` (in the parametrisation's unknowns):
/// the minimum of `Σ w (S − exp(X β(p)))²`.
pub fn minimise(problem: &VoxelProblem<'_>, start: [f64; 7], param: Parametrisation) -> LmResult {
    let mut p = start;
    let f = levenberg_marquardt(&mut General { problem, param }, &mut p);
    LmResult {
        beta: beta_of(&p, param),
        sse: f.0,
        converged: f.1,
        iterations: f.2,
        params: p,
    }
}

/// [`minimise`] in the log-linear unknowns (`p = β`) with the design's
/// [`row_products`] and the caller's work buffers: the per-voxel path of the
/// `nlls` fit (no allocation; the predictions of an accepted trial are
/// reused). Same iterations and stopping rules as [`minimise`]; results agree
/// with it to rounding.
#[inline(always)]
pub fn minimise_linear(
    problem: &VoxelProblem<'_>,
    products: &[f64],
    start: [f64; 7],
    work: &mut LmWork,
) -> LmResult {
    let n = problem.rows.len();
    if work.pred.len() != n {
        *work = LmWork::new(n);
    }
    let mut p = start;
    let f = levenberg_marquardt(
        &mut Linear {
            problem,
            products,
            work,
        },
        &mut p,
    );
    LmResult {
        beta: p,
        sse: f.0,
        converged: f.1,
        iterations: f.2,
        params: p,
    }
}

/// The driver: Marquardt-scaled damping, Newton on the full Hessian where it
/// is positive definite once damped, else Gauss–Newton; stops on a small
/// step ([`STEP_TOL`]) or a negligible predicted decrease ([`DECREASE_TOL`])
/// taken with little damping, or when no damped step decreases `f`. Returns
/// `(f, converged, iterations)`; `p` holds the minimiser.
#[inline(always)]
fn levenberg_marquardt(obj: &mut impl Objective, p: &mut [f64; 7]) -> (f64, bool, usize) {
    let mut f = obj.value(p);
    obj.accept();
    let mut mu = 1e-3;
    let mut iterations = 0;
    let levenberg = obj.levenberg();
    let converged = 'outer: loop {
        if !f.is_finite() {
            break false;
        }
        let (hessian, g) = obj.model(p);
        let mut gauss_newton: Option<[[f64; 7]; 7]> = None;
        loop {
            iterations += 1;
            if iterations > MAX_ITERATIONS {
                break 'outer false;
            }
            let step = match damped_step(&hessian, &g, mu, levenberg) {
                Some(s) => Some((s, false)),
                None => {
                    let a = *gauss_newton.get_or_insert_with(|| obj.gauss_newton(p));
                    damped_step(&a, &g, mu, levenberg).map(|s| (s, true))
                }
            };
            let Some((step, used_gn)) = step else {
                // singular even when damped: no direction to improve along
                mu *= 10.0;
                if mu > 1e16 {
                    break 'outer true;
                }
                continue;
            };
            let a = if used_gn {
                gauss_newton.as_ref().expect("computed above")
            } else {
                &hessian
            };
            let mut trial = *p;
            for i in 0..7 {
                trial[i] += step[i];
            }
            let ft = obj.value(&trial);
            // A small step counts as convergence only when it is (nearly) the
            // Newton step; a heavily damped step is small because of the
            // damping (at a saddle of the Cholesky parametrisation, l_ii ≈ 0,
            // the undamped step is large and rejected a few times first).
            let tiny = mu <= 1e-2
                && (small_step(p, &step) || predicted_decrease(a, &g, &step) <= DECREASE_TOL * f);
            if tiny && !(ft < f) {
                break 'outer true;
            }
            if ft.is_finite() && ft < f {
                obj.accept();
                *p = trial;
                f = ft;
                mu = (mu * 0.1).max(1e-15);
                if tiny {
                    break 'outer true;
                }
                break;
            }
            mu *= 10.0;
            if mu > 1e16 {
                // no decrease along any damped step: at the minimum to rounding
                break 'outer true;
            }
        }
    };
    (f, converged, iterations)
}

/// Cholesky unknowns of the tensor `β[..6]` with its eigenvalues raised to
/// `floor` (> 0), and β7.
pub fn cholesky_start(beta: &[f64; 7], floor: f64) -> [f64; 7] {
    let e = crate::eig3::eig_sym3(&[beta[0], beta[1], beta[2], beta[3], beta[4], beta[5]]);
    let vals = e.values.map(|v| v.max(floor));
    let d = crate::eig3::compose_sym3(&vals, &e.vectors);
    // lower triangle [xx, xy, yy, xz, yz, zz]
    let l11 = d[0].sqrt();
    let l21 = d[1] / l11;
    let l22 = (d[2] - l21 * l21).max(floor * 1e-6).sqrt();
    let l31 = d[3] / l11;
    let l32 = (d[4] - l21 * l31) / l22;
    let l33 = (d[5] - l31 * l31 - l32 * l32).max(floor * 1e-6).sqrt();
    [l11, l21, l22, l31, l32, l33, beta[6]]
}

/// The smallest and the largest eigenvalue of the tensor part of β.
fn min_eigenvalue_and_max(beta: &[f64; 7]) -> (f64, f64) {
    let v = crate::eig3::eig_sym3(&[beta[0], beta[1], beta[2], beta[3], beta[4], beta[5]]).values;
    (v[2], v[0])
}

/// The smallest eigenvalue of the tensor part of β.
pub fn min_eigenvalue(beta: &[f64; 7]) -> f64 {
    crate::eig3::eig_sym3(&[beta[0], beta[1], beta[2], beta[3], beta[4], beta[5]]).values[2]
}

/// Positive-definite fit from the NLLS result: kept when positive definite
/// (it is then also the constrained minimum), else refitted over `D = L Lᵀ`
/// (the Cholesky parametrisation of Koay et al. 2006). Returns the result and
/// whether it was refitted.
///
/// The refit starts from the NLLS tensor with its eigenvalues raised to the
/// floor, to 1 % and to 10 % of the largest, and keeps the lowest objective:
/// the constrained problem has local minima, and the parametrisation has
/// saddles where an `l_ii` is 0.
pub fn positive_definite(
    problem: &VoxelProblem<'_>,
    nlls: LmResult,
    floor: f64,
) -> (LmResult, bool) {
    if min_eigenvalue(&nlls.beta) > 0.0 {
        return (nlls, false);
    }
    let (_, l1) = min_eigenvalue_and_max(&nlls.beta);
    let l1 = l1.max(floor);
    let best = [floor, 0.01 * l1, 0.1 * l1]
        .into_iter()
        .map(|raise| {
            let start = cholesky_start(&nlls.beta, raise.max(floor));
            minimise(problem, start, Parametrisation::Cholesky)
        })
        .min_by(|a, b| a.sse.total_cmp(&b.sse))
        .expect("three starts");
    (best, true)
}

/// Floor of the Marquardt scaling, relative to the largest diagonal entry of
/// `JᵀJ` (the S0 column of the log-linear unknowns is ~1e-6 of the tensor
/// columns at b = 1000 s/mm², well above it).
const SCALE_FLOOR: f64 = 1e-10;

/// Median of `v` (numpy's: the mean of the two middle values for even length).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `1.4826 √(N/(N−p)) MAD(r)`, DIPY's per-voxel σ for RESTORE.
fn mad_sigma(r: &[f64], factor: f64) -> f64 {
    let mut v = r.to_vec();
    let m = median(&mut v);
    let mut dev: Vec<f64> = r.iter().map(|x| (x - m).abs()).collect();
    factor * median(&mut dev)
}

fn residuals(problem: &VoxelProblem<'_>, beta: &[f64; 7]) -> Vec<f64> {
    problem
        .rows
        .iter()
        .zip(problem.signal)
        .map(|(row, &y)| y - fast_exp(dot7(row, beta)))
        .collect()
}

/// OLS on a subset of rows: the normal equations of `X β = ln S` (equal to
/// the pseudo-inverse solution for full rank). `None` when singular.
fn ols_rows(rows: &[[f64; 7]], signal: &[f64]) -> Option<[f64; 7]> {
    let mut a = [[0.0; 7]; 7];
    let mut g = [0.0; 7];
    for (row, &y) in rows.iter().zip(signal) {
        let ly = fast_ln(y);
        for i in 0..7 {
            g[i] -= row[i] * ly; // damped_step solves A δ = −g
            for k in 0..7 {
                a[i][k] += row[i] * row[k];
            }
        }
    }
    damped_step(&a, &g, 0.0, false)
}

/// The result of RESTORE in one voxel.
#[derive(Debug, Clone, PartialEq)]
pub struct RestoreResult {
    /// The final fit (its `sse` over the kept samples).
    pub fit: LmResult,
    /// Samples dropped as outliers (indices into the problem's rows).
    pub excluded: Vec<usize>,
}

/// RESTORE (see the module documentation) from the OLS β and the NLLS fit.
pub fn restore(
    problem: &VoxelProblem<'_>,
    ols: [f64; 7],
    nlls: LmResult,
    sigma: Option<f64>,
) -> RestoreResult {
    let n = problem.rows.len();
    let factor = 1.4826 * (n as f64 / (n as f64 - 7.0)).sqrt();
    let mut fit = nlls;
    let mut r = residuals(problem, &fit.beta);
    let mut c = sigma.unwrap_or_else(|| mad_sigma(&r, factor));
    // Residuals at rounding level (noise-free data) hold no outlier; DIPY
    // would reweight them (its MAD σ is then rounding noise too).
    let scale = problem.signal.iter().fold(0.0, |m: f64, &y| m.max(y.abs()));
    if mad_sigma(&r, factor) <= 1e-10 * scale || !r.iter().any(|x| x.abs() > 3.0 * c) {
        return RestoreResult {
            fit,
            excluded: Vec::new(),
        };
    }
    let mut start = ols;
    for _ in 0..RESTORE_ROUNDS {
        c = mad_sigma(&r, factor);
        let w: Vec<f64> = r
            .iter()
            .map(|x| {
                let den = (c * c + x * x).powi(2);
                if den != 0.0 { c * c / den } else { 0.0 }
            })
            .collect();
        let weighted = VoxelProblem {
            weights: Some(&w),
            ..*problem
        };
        fit = minimise(&weighted, start, Parametrisation::Linear);
        r = residuals(problem, &fit.beta);
        let change = norm7(&sub7(&fit.beta, &start)) / norm7(&fit.beta);
        start = fit.beta;
        if 100.0 * change < 0.1 {
            break;
        }
    }
    let excluded: Vec<usize> = (0..n).filter(|&i| r[i].abs() > 3.0 * c).collect();
    if excluded.is_empty() {
        return RestoreResult { fit, excluded };
    }
    refit_without(problem, fit, excluded)
}

/// The unweighted NLLS on the samples not in `excluded`, from their OLS fit;
/// with fewer than seven left (or a singular OLS) the reweighted fit stays, as
/// in DIPY (its `leastsq` refuses m < n and it falls back).
fn refit_without(problem: &VoxelProblem<'_>, fit: LmResult, excluded: Vec<usize>) -> RestoreResult {
    let keep: Vec<usize> = (0..problem.rows.len())
        .filter(|i| !excluded.contains(i))
        .collect();
    let rows: Vec<[f64; 7]> = keep.iter().map(|&i| problem.rows[i]).collect();
    let signal: Vec<f64> = keep.iter().map(|&i| problem.signal[i]).collect();
    let clean = VoxelProblem {
        rows: &rows,
        signal: &signal,
        weights: None,
    };
    let start = if rows.len() >= 7 {
        ols_rows(&rows, &signal)
    } else {
        None
    };
    let Some(start) = start else {
        return RestoreResult {
            fit: LmResult {
                converged: false,
                ..fit
            },
            excluded,
        };
    };
    RestoreResult {
        fit: minimise(&clean, start, Parametrisation::Linear),
        excluded,
    }
}

fn sub7(a: &[f64; 7], b: &[f64; 7]) -> [f64; 7] {
    std::array::from_fn(|i| a[i] - b[i])
}

fn norm7(a: &[f64; 7]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_derivative_matches_finite_differences() {
        let p = [0.04, 0.01, 0.03, -0.005, 0.002, 0.025, 6.5];
        let m = dbeta_dp(&p, Parametrisation::Cholesky);
        for c in 0..7 {
            let h = 1e-7;
            let (mut a, mut b) = (p, p);
            a[c] += h;
            b[c] -= h;
            let (ba, bb) = (
                beta_of(&a, Parametrisation::Cholesky),
                beta_of(&b, Parametrisation::Cholesky),
            );
            for r in 0..7 {
                let fd = (ba[r] - bb[r]) / (2.0 * h);
                assert!(
                    (fd - m[r][c]).abs() < 1e-8,
                    "dβ{r}/dp{c}: {fd} vs {}",
                    m[r][c]
                );
            }
        }
    }

    #[test]
    fn cholesky_start_reproduces_a_positive_definite_tensor() {
        let beta = [1.7e-3, 1e-4, 5e-4, -2e-4, 5e-5, 4e-4, -6.0];
        let p = cholesky_start(&beta, 1e-9);
        let b = beta_of(&p, Parametrisation::Cholesky);
        for i in 0..7 {
            assert!(
                (b[i] - beta[i]).abs() < 1e-15,
                "{i}: {} vs {}",
                b[i],
                beta[i]
            );
        }
    }

    #[test]
    fn median_is_numpys() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
    }
}
