//! Stability of a solved state: the spectrum of the tangent restricted to the
//! discrete incompressible subspace (the kernel of the pressure rows).
//!
//! A state of the mixed (u, p) form is a stable equilibrium when the reduced
//! Hessian Zᵀ K_uu Z is positive definite, Z a basis of ker B (B the
//! pressure–displacement block): the saddle-point tangent [K Bᵀ; B 0] itself
//! is indefinite by construction (its inertia is that of Zᵀ K Z plus n_p
//! positive and n_p negative eigenvalues, Gould 1985), so its own smallest
//! eigenvalue says nothing. A reduced eigenvalue passing through zero along a
//! load path is a limit point or a bifurcation (loss of stability, e.g. the
//! descending limb of a force–length relation or a buckling mode under
//! contact): no load-controlled Newton method passes it. Newton cycling with a
//! positive-definite reduced tangent is a numerical failure instead.
//!
//! The eigenvalues are given twice: raw (N/mm per unit parameter, which for
//! Hermite derivative parameters is not a length) and Jacobi-scaled
//! (D^{-1/2} K D^{-1/2}, D = |diag K_uu|: dimensionless, comparable between
//! Lagrange node values and Hermite derivatives). Their signs are the same
//! (Sylvester's law of inertia).
//!
//! Dense (nalgebra's symmetric eigensolver, O(n³)): a diagnostic for small
//! problems, refused above [`STABILITY_MAX_UNKNOWNS`] free unknowns.

use nalgebra::{DMatrix, SVD, SymmetricEigen};

use crate::assembly::CONSTRAINED;
use crate::error::MechError;
use crate::solver::{Level, Solver, pressure_flags};

/// The most free unknowns [`Solver::stability`] takes (a dense eigensolve of
/// this size takes seconds).
pub const STABILITY_MAX_UNKNOWNS: usize = 3000;

/// The most free unknowns for which a failed continuation checks its last
/// converged state ([`MechError::StepFailed`]'s `stability`): a dense
/// eigensolve of 1000 unknowns takes well under a second.
const FAILURE_CHECK_MAX_UNKNOWNS: usize = 1000;

/// An eigenvalue of the scaled reduced tangent counts as negative below
/// −1e-8 times the largest: the Hermite cross-derivative modes of a stable
/// state lie near +1e-7 of the largest (raw), so round-off must not count.
const NEGATIVE_RELATIVE: f64 = 1e-8;

/// The reduced spectrum of a state ([`Solver::stability`]).
#[derive(Clone, Debug)]
pub struct Stability {
    /// The smallest eigenvalues of Zᵀ K_uu Z, ascending (at most 8; N/mm per
    /// unit parameter).
    pub smallest: Vec<f64>,
    /// The largest eigenvalue of Zᵀ K_uu Z.
    pub largest: f64,
    /// The smallest eigenvalues of the Jacobi-scaled reduced tangent,
    /// ascending (at most 8; dimensionless).
    pub smallest_scaled: Vec<f64>,
    /// The largest eigenvalue of the Jacobi-scaled reduced tangent.
    pub largest_scaled: f64,
    /// How many eigenvalues of the reduced tangent are negative (0 for a
    /// stable equilibrium).
    pub negative: usize,
    /// The dimension of the incompressible subspace (free displacement
    /// unknowns minus the rank of B).
    pub dimension: usize,
    /// The eigenvector of the smallest scaled eigenvalue, unscaled, over the
    /// geometry unknowns (0 at constrained ones), unit Euclidean norm.
    pub softest_mode: Vec<f64>,
}

/// A converged state that is not a stable equilibrium, as a failed
/// continuation reports it ([`MechError::StepFailed`]).
#[derive(Clone, Debug, PartialEq)]
pub struct UnstableState {
    /// Its load fraction.
    pub load: f64,
    /// Negative eigenvalues of its reduced tangent ([`Stability::negative`]).
    pub negative: usize,
    /// The smallest, Jacobi-scaled.
    pub smallest_scaled: f64,
}

impl std::fmt::Display for UnstableState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "The last converged state (load {:.4}) is not a stable equilibrium: its tangent on \
             the incompressible subspace has {} negative eigenvalue(s) (smallest {:.3e}, \
             Jacobi-scaled), so it is a saddle of the discrete energy and Newton may cycle past \
             it. If the law is not isochoric, an isochoric law (`isochoric = true`) or a \
             volumetric stabilisation (`solver.volumetric_stabilisation`) makes the discrete \
             problem stable; else the loading itself may be past a limit point",
            self.load, self.negative, self.smallest_scaled
        )
    }
}

impl Stability {
    /// Whether the reduced tangent is positive definite.
    pub fn is_stable(&self) -> bool {
        self.negative == 0
    }
}

impl Solver {
    /// The reduced spectrum (module doc) of the tangent at the state (x, p)
    /// and `level`, contact included with the current multipliers. Refused
    /// above [`STABILITY_MAX_UNKNOWNS`] free unknowns, for a state that is
    /// not admissible, and for a problem without pressure unknowns (the whole
    /// tangent is then the Hessian: use `smallest` of that — not built here).
    pub fn stability(&self, x: &[f64], p: &[f64], level: Level) -> Result<Stability, MechError> {
        self.spectrum(x, p, level, true)
    }

    /// [`Solver::stability`]; without `raw`, only the scaled spectrum is
    /// computed (`smallest` empty, `largest` NaN): one dense eigensolve,
    /// what a failed step's check needs.
    fn spectrum(
        &self,
        x: &[f64],
        p: &[f64],
        level: Level,
        raw: bool,
    ) -> Result<Stability, MechError> {
        let n = self.pattern.n_free;
        if n > STABILITY_MAX_UNKNOWNS {
            return Err(MechError::Setup(format!(
                "the stability check is dense: {n} free unknowns is more than {STABILITY_MAX_UNKNOWNS}"
            )));
        }
        let a = self
            .assemble(x, p, level, true, true, None)
            .map_err(|e| MechError::Setup(format!("state not admissible: {e:#}")))?;
        let dense = self.dense_free(&a.values);
        let is_p = pressure_flags(&self.pattern, self.spaces.n_u);
        let iu: Vec<usize> = (0..n).filter(|&i| !is_p[i]).collect();
        let ip: Vec<usize> = (0..n).filter(|&i| is_p[i]).collect();
        let k = dense.select_rows(&iu).select_columns(&iu);
        let b = dense.select_rows(&ip).select_columns(&iu);
        let raw = raw.then(|| reduced_spectrum(&k, &b, None));
        let d: Vec<f64> = (0..iu.len())
            .map(|i| {
                let v = k[(i, i)].abs();
                if v > 0.0 { 1.0 / v.sqrt() } else { 1.0 }
            })
            .collect();
        let scaled = reduced_spectrum(&k, &b, Some(&d));
        let mut softest_mode = vec![0.0; self.spaces.n_u];
        let norm = scaled
            .mode
            .iter()
            .zip(&d)
            .map(|(v, s)| (v * s).powi(2))
            .sum::<f64>()
            .sqrt();
        for (u, &f) in self.pattern.free.iter().enumerate().take(self.spaces.n_u) {
            if f != CONSTRAINED
                && let Ok(j) = iu.binary_search(&f)
            {
                softest_mode[u] = scaled.mode[j] * d[j] / norm.max(1e-300);
            }
        }
        Ok(Stability {
            negative: {
                let top = scaled.values.last().copied().unwrap_or(0.0).abs();
                scaled
                    .values
                    .iter()
                    .filter(|v| **v < -NEGATIVE_RELATIVE * top)
                    .count()
            },
            dimension: scaled.values.len(),
            smallest: (raw.iter().flat_map(|r| r.values.iter().take(8)).copied()).collect(),
            largest: (raw.as_ref().and_then(|r| r.values.last().copied())).unwrap_or(f64::NAN),
            smallest_scaled: scaled.values.iter().take(8).copied().collect(),
            largest_scaled: scaled.values.last().copied().unwrap_or(f64::NAN),
            softest_mode,
        })
    }

    /// Whether [`Self::unstable_state`] checks anything here: mixed form, at
    /// most [`FAILURE_CHECK_MAX_UNKNOWNS`] free unknowns.
    pub(crate) fn checks_failed_state(&self) -> bool {
        self.spaces.n_p > 0 && self.pattern.n_free <= FAILURE_CHECK_MAX_UNKNOWNS
    }

    /// The last converged state of a failed continuation
    /// ([`MechError::StepFailed`]'s `unstable`) when it is checkable (mixed
    /// form, at most [`FAILURE_CHECK_MAX_UNKNOWNS`] free unknowns) and not a
    /// stable equilibrium; else `None`, so a failure on a stable state reads
    /// as before.
    pub(crate) fn unstable_state(
        &self,
        x: &[f64],
        p: &[f64],
        level: Level,
    ) -> Option<Box<UnstableState>> {
        if !self.checks_failed_state() {
            return None;
        }
        match self.spectrum(x, p, level, false) {
            Ok(st) if !st.is_stable() => Some(Box::new(UnstableState {
                load: level.load,
                negative: st.negative,
                smallest_scaled: st.smallest_scaled[0],
            })),
            _ => None,
        }
    }

    /// The free–free tangent as a dense symmetric matrix.
    fn dense_free(&self, values: &[f64]) -> DMatrix<f64> {
        let n = self.pattern.n_free;
        let pattern = &self.pattern;
        let mut m = DMatrix::<f64>::zeros(n, n);
        for c in 0..n {
            for q in pattern.column_range(c) {
                m[(pattern.row_of(q), c)] = values[q];
            }
        }
        // the tangent is symmetric; a stored half is mirrored
        let lower_only = (0..n).all(|c| pattern.column_range(c).all(|q| pattern.row_of(q) >= c));
        if lower_only {
            m.fill_upper_triangle_with_lower_triangle();
        }
        (&m + m.transpose()) * 0.5
    }
}

/// Ascending eigenvalues of Zᵀ K Z on ker B, and the eigenvector of the
/// smallest (in the scaled coordinates).
struct Reduced {
    values: Vec<f64>,
    mode: Vec<f64>,
}

/// The spectrum of K on ker B (K scaled by diag(d) on both sides, B on the
/// right, when `d` is given). With P = I − QQᵀ the projector on ker B (Q an
/// orthonormal basis of B's row space from its SVD), the matrix
/// P K P + σ (I − P), σ above K's spectrum, has the reduced eigenvalues and σ
/// rank(B) times: the smallest n − rank(B) are the reduced spectrum.
fn reduced_spectrum(k: &DMatrix<f64>, b: &DMatrix<f64>, d: Option<&[f64]>) -> Reduced {
    let n = k.nrows();
    let (mut k, mut b) = (k.clone(), b.clone());
    if let Some(d) = d {
        for i in 0..n {
            for j in 0..n {
                k[(i, j)] *= d[i] * d[j];
            }
            for r in 0..b.nrows() {
                b[(r, i)] *= d[i];
            }
        }
    }
    let mut q_rows = Vec::new();
    if b.nrows() > 0 {
        let svd = SVD::new(b.clone(), false, true);
        let vt = svd.v_t.expect("requested");
        let top = svd.singular_values.max();
        for (i, s) in svd.singular_values.iter().enumerate() {
            if *s > 1e-10 * top {
                q_rows.push(vt.row(i).transpose());
            }
        }
    }
    let rank = q_rows.len();
    let mut proj = DMatrix::<f64>::identity(n, n);
    for q in &q_rows {
        proj -= q * q.transpose();
    }
    let sigma = 10.0 * k.abs().max().max(1e-300) * n as f64;
    let h = &proj * &k * &proj + (DMatrix::<f64>::identity(n, n) - &proj) * sigma;
    let eig = SymmetricEigen::new((&h + h.transpose()) * 0.5);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
    order.truncate(n - rank);
    Reduced {
        values: order.iter().map(|&i| eig.eigenvalues[i]).collect(),
        mode: order
            .first()
            .map(|&i| eig.eigenvectors.column(i).iter().copied().collect())
            .unwrap_or_default(),
    }
}
