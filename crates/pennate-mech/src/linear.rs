//! Linear solves of the Newton systems.
//!
//! The tangent of the mixed u–p problem is a saddle-point matrix, symmetric except
//! for the load stiffness of follower pressures. Two strategies, measured on Land
//! et al.'s beam (Q2/Q1, 20 465 unknowns, 3.6 M nonzeros, 2 cores):
//!
//! - faer's sparse LU with partial pivoting (its COLAMD ordering works on the
//!   AᵀA structure): robust, but 2.9 s per factorisation there;
//! - faer's supernodal LDLᵀ of the symmetric part, AMD-ordered, without
//!   pivoting, with dynamic regularisation of the pivots by their expected sign
//!   (+ for displacements, − for pressures; δ = 1e-10 of the largest entry):
//!   0.34 s per factorisation. Its inexactness (the skew load stiffness,
//!   regularised pivots) is removed by right-preconditioned GMRES with the true
//!   matrix, to 1e-12 relative residual.
//!
//! Forcing the signs is exact only while the matrix is quasi-definite, i.e. the
//! displacement block is positive definite; in the mixed u–p formulation that
//! block carries the pressure's geometric term p ∂²J/∂u² and is indefinite at
//! some states although the whole saddle system is not singular (Land problem 2
//! at 16×12×4: one tangent with 12 negative displacement and 9 positive pressure
//! pivots). A forced pivot there replaces a large negative value by a tiny
//! positive one, the entries below it grow by 1/δ, and the factorisation ends
//! in a non-finite pivot (`ZeroPivot`). Such a tangent is refactorised with
//! pivots of their own sign (`Pivots::OwnSign`): the zero pressure block is
//! shifted by −δ, so a pressure eliminated before its displacements has a
//! pivot of the right sign, and only pivots below 1e-14 of the largest entry
//! are replaced, by ±δ of their own sign (static pivoting, Li & Demmel 1998,
//! as in SuperLU_DIST and MUMPS's null pivots). Forced signs stay the first
//! try so that every problem that never broke down keeps its results bit for
//! bit. Before, such a tangent went to the LU: 30–45 s and 2.3 GB there
//! (docs/notes/mech.md, issue 17 fourth session).
//!
//! The default is LDLᵀ + GMRES, falling back to LU for the rest of the solve if
//! GMRES stalls (an indefinite displacement block, e.g. near buckling). faer's
//! sparse LBLᵀ was also tried: it returns NaN on the zero pressure block unless
//! that block is perturbed (measured by the project earlier).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::prelude::Solve;
use faer::sparse::linalg::cholesky::{
    LdltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Par, Side};

use crate::error::MechError;

mod amg;
pub mod iterative;

/// Which factorisation the solver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinearStrategy {
    /// LDLᵀ of the symmetric part + GMRES, LU fallback.
    LdltGmres,
    /// Sparse LU only.
    Lu,
}

/// Statistics of the last solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinearStats {
    /// GMRES iterations (0 for a direct LU solve).
    pub gmres_iterations: usize,
    /// ‖b − Ax‖/‖b‖.
    pub relative_residual: f64,
    /// Whether the LU fallback solved it.
    pub used_lu: bool,
}

/// The linear solver of the Newton systems: pattern, pivot signs, factorisations kept between solves.
pub struct LinearSolver {
    /// The strategy in use.
    pub strategy: LinearStrategy,
    pattern: SymbolicSparseColMat<usize>,
    /// Expected pivot signs (+1 displacement, −1 pressure).
    signs: Vec<i8>,
    upper: Option<UpperPart>,
    lu_symbolic: Option<SymbolicLu<usize>>,
    /// Bytes the factor and its scratch may take (None: no limit but the
    /// allocator's).
    memory_budget: Option<u64>,
    /// Statistics of the last solve.
    pub last: LinearStats,
    /// The iterative path (`None`: the direct one), [`LinearSolver::set_iterative`].
    iterative: Option<Box<iterative::IterativeSolver>>,
}

/// How the LDLᵀ treats a pivot of unexpected sign (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pivots {
    /// Displacement pivots ≤ ε become +δ, pressure pivots ≥ −ε become −δ:
    /// exact for a quasi-definite tangent, breaks down on an indefinite
    /// displacement block.
    Forced,
    /// The pressure diagonal shifted by −δ, pivots below ε become ±δ of
    /// their own sign, none is flipped (static pivoting).
    OwnSign,
}

struct UpperPart {
    /// Whether `l_values` holds a factorisation that may precondition the next solve.
    factored: bool,
    pattern: SymbolicSparseColMat<usize>,
    /// For each upper entry, positions of (i, j) and (j, i) in the full values.
    /// u32, not usize: half the memory (45 MB at 58 k unknowns), and the
    /// assembly's element positions are u32 already.
    pairs: Vec<(u32, u32)>,
    /// Position of each column's diagonal in the upper values (`usize::MAX`
    /// where the pattern has none).
    diagonal: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    /// GMRES iterations a reused factor may take before it is refactorised
    /// ([`reuse_budget`]).
    reuse_iterations: usize,
}

/// Floating-point operations of one numeric LDLᵀ factorisation (Σ over the
/// factor's columns of (entries in the column)²) and of one solve with it
/// (4 per factor entry: two triangular sweeps), from the symbolic structure.
fn factor_costs(symbolic: &SymbolicCholesky<usize>) -> (f64, f64) {
    let mut factor = 0.0;
    match symbolic.raw() {
        SymbolicCholeskyRaw::Supernodal(sn) => {
            let rows = sn.col_ptr_for_row_idx();
            for (s, (&b, &e)) in sn
                .supernode_begin()
                .iter()
                .zip(sn.supernode_end())
                .enumerate()
            {
                let below = (rows[s + 1] - rows[s]) as f64;
                for k in 0..(e - b) {
                    let count = (e - b - k) as f64 + below;
                    factor += count * count;
                }
            }
        }
        SymbolicCholeskyRaw::Simplicial(sp) => {
            for w in sp.col_ptr().windows(2) {
                factor += ((w[1] - w[0]) as f64).powi(2);
            }
        }
    }
    (factor, 4.0 * symbolic.len_val() as f64)
}

/// How many GMRES iterations preconditioned by an old factor cost as much as
/// refactorising: half the ratio of a factorisation's time to a GMRES
/// iteration's (a solve with the factor and a product with the tangent),
/// predicted from their operation counts. The factorisation runs dense
/// supernodal blocks at `RATE` times the flop rate of the memory-bound
/// triangular sweeps or more (measured on 2 cores: 16×4×4 bipennate block,
/// flop ratio 76, time ratio 0.10 s / 18 ms ≈ 5.5, so 14; Land ellipsoid
/// 16×12×4, flop ratio 238, time ratio 1.25 s / 46 ms ≈ 27, so 9; a little
/// below the lower one is taken). Half, because an attempt that fails wastes its iterations
/// and the refactorisation follows anyway. Deterministic (counts, not
/// clocks), so results do not depend on the machine's load.
fn reuse_budget(factor_flops: f64, solve_flops: f64, matrix_nnz: usize) -> usize {
    const RATE: f64 = 8.0;
    let iteration = solve_flops + 2.0 * matrix_nnz as f64;
    let ratio = factor_flops / (RATE * iteration.max(1.0));
    (0.5 * ratio).clamp(2.0, 40.0) as usize
}

fn par() -> Par {
    faer::get_global_parallelism()
}

impl LinearSolver {
    /// A solver for matrices of `pattern`; `is_pressure` flags the pressure unknowns (negative pivots).
    pub fn new(
        pattern: SymbolicSparseColMat<usize>,
        is_pressure: Vec<bool>,
        strategy: LinearStrategy,
    ) -> LinearSolver {
        LinearSolver {
            strategy,
            pattern,
            signs: is_pressure
                .iter()
                .map(|&p| if p { -1 } else { 1 })
                .collect(),
            upper: None,
            lu_symbolic: None,
            memory_budget: None,
            last: LinearStats::default(),
            iterative: None,
        }
    }

    /// Limits the factor and its scratch to `bytes`: the first solve refuses,
    /// before the numeric factorisation, a factor that would need more (on
    /// Linux a large allocation succeeds and the process is killed later when
    /// it is touched, so a fallible allocation alone does not protect).
    pub fn set_memory_budget(&mut self, bytes: Option<u64>) {
        self.memory_budget = bytes;
    }

    fn build_upper(&self) -> Result<UpperPart, MechError> {
        let n = self.pattern.nrows();
        let cp = self.pattern.col_ptr();
        let ri = self.pattern.row_idx();
        let mut ncp = Vec::with_capacity(n + 1);
        ncp.push(0usize);
        let mut nri = Vec::new();
        if cp[n] > u32::MAX as usize {
            return Err(MechError::Linear(format!(
                "the tangent has {} nonzeros, more than the {} this solver indexes; use fewer or \
                 lower-order elements",
                cp[n],
                u32::MAX
            )));
        }
        let mut pairs = Vec::new();
        for c in 0..n {
            for k in cp[c]..cp[c + 1] {
                let r = ri[k];
                if r <= c {
                    let kt = cp[r]
                        + ri[cp[r]..cp[r + 1]].binary_search(&c).map_err(|_| {
                            MechError::Linear(
                                "tangent pattern is not structurally symmetric".into(),
                            )
                        })?;
                    nri.push(r);
                    pairs.push((k as u32, kt as u32));
                }
            }
            ncp.push(nri.len());
        }
        // rows are sorted and r ≤ c, so a column's diagonal is its last entry
        let diagonal = (0..n)
            .map(|c| {
                if ncp[c + 1] > ncp[c] && nri[ncp[c + 1] - 1] == c {
                    ncp[c + 1] - 1
                } else {
                    usize::MAX
                }
            })
            .collect();
        let pattern = SymbolicSparseColMat::new_checked(n, n, ncp, None, nri);
        let t0 = std::time::Instant::now();
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Upper,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map_err(|e| MechError::Linear(format!("symbolic LDLᵀ failed: {e:?}")))?;
        // The factor's size is known only now (after AMD): allocate it
        // fallibly, so a problem too large for the machine is an error that
        // says how much it needed, not "memory allocation of N bytes failed"
        // and an abort (issue 16 §3).
        let len = symbolic.len_val();
        let (factor_flops, solve_flops) = factor_costs(&symbolic);
        let reuse_iterations = reuse_budget(factor_flops, solve_flops, cp[n]);
        tracing::debug!(
            factor_entries = len,
            factor_flops,
            solve_flops,
            reuse_iterations,
            ms = t0.elapsed().as_secs_f64() * 1e3,
            "LDLᵀ symbolic analysis"
        );
        let too_large = |bytes: usize| {
            MechError::Linear(format!(
                "the LDLᵀ factor of the tangent ({} unknowns) needs {:.1} GB, more than this machine can \
                 give; use fewer or lower-order elements",
                n,
                bytes as f64 / 1e9
            ))
        };
        let req = symbolic
            .factorize_numeric_ldlt_scratch::<f64>(par(), Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, par()));
        let needed = len.saturating_mul(8).saturating_add(req.size_bytes());
        if let Some(budget) = self.memory_budget
            && needed as u64 > budget
        {
            return Err(MechError::Linear(format!(
                "the LDLᵀ factor of the tangent ({n} unknowns, {len} factor entries after AMD \
                 ordering) needs {:.2} GB with its scratch; {:.2} GB are available; use fewer or \
                 lower-order elements",
                needed as f64 / 1e9,
                budget as f64 / 1e9
            )));
        }
        let mut l_values: Vec<f64> = Vec::new();
        l_values
            .try_reserve_exact(len)
            .map_err(|_| too_large(len.saturating_mul(8)))?;
        l_values.resize(len, 0.0);
        let mem = MemBuffer::try_new(req).map_err(|_| too_large(req.size_bytes()))?;
        Ok(UpperPart {
            factored: false,
            pattern,
            pairs,
            diagonal,
            symbolic,
            l_values,
            mem,
            reuse_iterations,
        })
    }

    /// Solves every later system with `solver` (FGMRES with a block
    /// preconditioner, [`iterative`]); `None` returns to the direct path.
    pub fn set_iterative(&mut self, solver: Option<iterative::IterativeSolver>) {
        self.iterative = solver.map(Box::new);
    }

    /// Solves A x = b for the matrix with the solver's pattern and `values`
    /// (GMRES to 1e-12 relative residual).
    pub fn solve(&mut self, values: &[f64], b: &[f64]) -> Result<Vec<f64>, MechError> {
        self.solve_to(values, b, 1e-12)
    }

    /// As [`LinearSolver::solve`], GMRES stopping at `tolerance` relative
    /// residual (clamped to 1e-12 … 1e-4): a Newton step needs no more than
    /// its forcing term (inexact Newton; docs/notes/mech.md, issue 17 fifth session).
    pub fn solve_to(
        &mut self,
        values: &[f64],
        b: &[f64],
        tolerance: f64,
    ) -> Result<Vec<f64>, MechError> {
        let tolerance = tolerance.clamp(1e-12, 1e-4);
        if let Some(it) = self.iterative.as_mut() {
            // the iterative path stops at the larger of its own tolerance
            // ([solver] linear_tolerance) and Newton's forcing term
            let is_pressure: Vec<bool> = self.signs.iter().map(|&s| s < 0).collect();
            let (x, stats) = it.solve(&self.pattern, values, b, &is_pressure, tolerance)?;
            self.last = stats;
            return Ok(x);
        }
        if self.strategy == LinearStrategy::LdltGmres
            && let Some(x) = self.solve_ldlt_gmres(values, b, tolerance)?
        {
            return Ok(x);
        }
        let x = self.solve_lu(values, b)?;
        self.last = LinearStats {
            gmres_iterations: 0,
            relative_residual: relative_residual(&self.pattern, values, &x, b),
            used_lu: true,
        };
        Ok(x)
    }

    fn solve_lu(&mut self, values: &[f64], b: &[f64]) -> Result<Vec<f64>, MechError> {
        let mat = SparseColMatRef::new(self.pattern.as_ref(), values);
        if self.lu_symbolic.is_none() {
            self.lu_symbolic = Some(
                SymbolicLu::try_new(self.pattern.as_ref())
                    .map_err(|e| MechError::Linear(format!("symbolic LU failed: {e:?}")))?,
            );
        }
        let lu = Lu::try_new_with_symbolic(self.lu_symbolic.clone().unwrap(), mat).map_err(|e| {
            MechError::Linear(format!(
                "LU factorisation failed (singular system — check that the boundary conditions remove rigid motions): {e:?}"
            ))
        })?;
        let rhs = faer::col::Col::<f64>::from_fn(b.len(), |i| b[i]);
        let sol = lu.solve(&rhs);
        let x: Vec<f64> = (0..b.len()).map(|i| sol[i]).collect();
        if x.iter().any(|v| !v.is_finite()) {
            return Err(MechError::Linear(
                "the linear solve returned non-finite values (singular tangent: check the boundary conditions)".into(),
            ));
        }
        Ok(x)
    }

    /// `None` when GMRES does not reach the tolerance (caller falls back to LU).
    ///
    /// The previous factorisation is tried first as the preconditioner (the
    /// tangent changes little between Newton iterations and GMRES makes up the
    /// difference); it is refactorised when GMRES needs more than the factor's
    /// reuse budget ([`reuse_budget`]) or stalls.
    fn solve_ldlt_gmres(
        &mut self,
        values: &[f64],
        b: &[f64],
        tolerance: f64,
    ) -> Result<Option<Vec<f64>>, MechError> {
        // a reused factor's answer is taken down to 1e-9 (it was asked for
        // 1e-12); a looser target is taken as it is
        let accept = tolerance.max(1e-9);
        if self.upper.is_none() {
            self.upper = Some(self.build_upper()?);
        }
        let pattern = &self.pattern;
        let apply = |v: &[f64]| matvec(pattern, values, v);
        let up = self.upper.as_mut().unwrap();
        if up.factored {
            let budget = up.reuse_iterations;
            let mut history = Vec::new();
            let (x, its, rel) = up.gmres(&apply, b, tolerance, budget, 1, &mut |_, r| {
                history.push(r);
                true
            });
            tracing::debug!(
                iterations = its,
                relative_residual = rel,
                ?history,
                "gmres with the reused factor"
            );
            if rel <= accept && x.iter().all(|v| v.is_finite()) {
                self.last = LinearStats {
                    gmres_iterations: its,
                    relative_residual: rel,
                    used_lu: false,
                };
                return Ok(Some(x));
            }
        }
        // δ = 1e-10 of the largest entry, pivots below 1e-14 of it replaced;
        // signs forced first (the results of every problem that never
        // breaks down stay bit for bit), pivots of their own sign where that
        // breaks down (module docs)
        if up.factorise(values, &self.signs, 1e-10, 1e-14, Pivots::Forced)
            || up.factorise(values, &self.signs, 1e-10, 1e-14, Pivots::OwnSign)
        {
            let (x, its, rel) = up.gmres(&apply, b, tolerance, 60, 4, &mut |_, _| true);
            tracing::debug!(iterations = its, relative_residual = rel, "gmres");
            self.last = LinearStats {
                gmres_iterations: its,
                relative_residual: rel,
                used_lu: false,
            };
            // the direct LU reaches ~1e-10 on these badly scaled saddle systems too
            if rel <= accept && x.iter().all(|v| v.is_finite()) {
                return Ok(Some(x));
            }
        }
        up.factored = false;
        Ok(None)
    }
}

impl UpperPart {
    /// Factorises the symmetric part of `values`, its pressure diagonal
    /// (`signs` −1) shifted by −`delta` and pivots below `epsilon` replaced by
    /// ±`delta` of their sign (both relative to the largest entry); false when
    /// the factorisation breaks down.
    fn factorise(
        &mut self,
        values: &[f64],
        signs: &[i8],
        delta: f64,
        epsilon: f64,
        pivots: Pivots,
    ) -> bool {
        let mut uv: Vec<f64> = self
            .pairs
            .iter()
            .map(|&(k, kt)| 0.5 * (values[k as usize] + values[kt as usize]))
            .collect();
        let scale = uv.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        if pivots == Pivots::OwnSign {
            // the pressure block's diagonal shifted by −δ
            for (&s, &d) in signs.iter().zip(&self.diagonal) {
                if s < 0 && d != usize::MAX {
                    uv[d] -= delta * scale;
                }
            }
        }
        let reg = LdltRegularization {
            dynamic_regularization_signs: match pivots {
                Pivots::Forced => Some(signs),
                Pivots::OwnSign => None,
            },
            dynamic_regularization_delta: delta * scale,
            dynamic_regularization_epsilon: epsilon * scale,
        };
        self.factored = false;
        let t0 = std::time::Instant::now();
        let factor = self.symbolic.factorize_numeric_ldlt(
            &mut self.l_values,
            SparseColMatRef::new(self.pattern.as_ref(), &uv),
            Side::Upper,
            reg,
            par(),
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        if let Err(e) = factor {
            tracing::debug!(error = ?e, ?pivots, "LDLᵀ factorisation failed");
            return false;
        }
        self.factored = true;
        let (negative_u, positive_p) = self.wrong_sign_pivots(signs);
        tracing::debug!(
            negative_u,
            positive_p,
            factor_entries = self.l_values.len(),
            ms = t0.elapsed().as_secs_f64() * 1e3,
            "LDLᵀ factorised"
        );
        true
    }

    /// Pivots of the factor whose sign is not the expected one: displacement
    /// pivots ≤ 0 and pressure pivots ≥ 0 (the matrix is quasi-definite only
    /// when both are zero).
    fn wrong_sign_pivots(&self, signs: &[i8]) -> (usize, usize) {
        let SymbolicCholeskyRaw::Supernodal(sn) = self.symbolic.raw() else {
            return (0, 0);
        };
        let Some(perm) = self.symbolic.perm() else {
            return (0, 0);
        };
        let (fwd, _) = perm.arrays();
        let rows = sn.col_ptr_for_row_idx();
        let vals = sn.col_ptr_for_val();
        let (mut nu, mut pp) = (0, 0);
        for (s, (&b, &e)) in sn
            .supernode_begin()
            .iter()
            .zip(sn.supernode_end())
            .enumerate()
        {
            let nrows = (e - b) + (rows[s + 1] - rows[s]);
            for k in 0..(e - b) {
                let d = self.l_values[vals[s] + k * nrows + k];
                match signs[fwd[b + k]] {
                    1 if d <= 0.0 => nu += 1,
                    -1 if d >= 0.0 => pp += 1,
                    _ => {}
                }
            }
        }
        (nu, pp)
    }

    /// GMRES on the true matrix (`apply`), right-preconditioned by the
    /// factor, to `tolerance` relative residual ([`gmres_watched`]).
    fn gmres(
        &mut self,
        apply: &dyn Fn(&[f64]) -> Vec<f64>,
        b: &[f64],
        tolerance: f64,
        restart: usize,
        max_restarts: usize,
        go_on: &mut dyn FnMut(usize, f64) -> bool,
    ) -> (Vec<f64>, usize, f64) {
        let n = b.len();
        let ldlt = LdltRef::new(&self.symbolic, &self.l_values);
        let mem = &mut self.mem;
        let mut precond = |v: &[f64]| -> Vec<f64> {
            let mut m = faer::Mat::<f64>::from_fn(n, 1, |i, _| v[i]);
            ldlt.solve_in_place_with_conj(Conj::No, m.as_mut(), par(), MemStack::new(mem));
            (0..n).map(|i| m[(i, 0)]).collect()
        };
        gmres_watched(
            apply,
            &mut precond,
            b,
            tolerance,
            restart,
            max_restarts,
            go_on,
        )
    }
}

fn matvec(pattern: &SymbolicSparseColMat<usize>, values: &[f64], x: &[f64]) -> Vec<f64> {
    let n = pattern.nrows();
    let cp = pattern.col_ptr();
    let ri = pattern.row_idx();
    let mut y = vec![0.0; n];
    for c in 0..n {
        let xc = x[c];
        if xc == 0.0 {
            continue;
        }
        for k in cp[c]..cp[c + 1] {
            y[ri[k]] += values[k] * xc;
        }
    }
    y
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

fn relative_residual(
    pattern: &SymbolicSparseColMat<usize>,
    values: &[f64],
    x: &[f64],
    b: &[f64],
) -> f64 {
    let ax = matvec(pattern, values, x);
    let r: Vec<f64> = b.iter().zip(&ax).map(|(a, c)| a - c).collect();
    norm(&r) / norm(b).max(1e-300)
}

/// Right-preconditioned restarted GMRES (Saad & Schultz 1986) with modified
/// Gram–Schmidt and Givens rotations. Returns (x, iterations, relative residual).
/// Written by hand: a few dozen lines, and no well-kept Rust crate offers GMRES on
/// faer's sparse matrices with a user preconditioner.
pub fn gmres(
    apply: &dyn Fn(&[f64]) -> Vec<f64>,
    precond: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    b: &[f64],
    tol: f64,
    restart: usize,
    max_restarts: usize,
) -> (Vec<f64>, usize, f64) {
    gmres_watched(
        apply,
        precond,
        b,
        tol,
        restart,
        max_restarts,
        &mut |_, _| true,
    )
}

/// [`gmres`], with `go_on(iterations, estimated relative residual)` asked
/// after each iteration: false ends the cycle there (x is updated with the
/// iterations so far and the true residual returned).
fn gmres_watched(
    apply: &dyn Fn(&[f64]) -> Vec<f64>,
    precond: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    b: &[f64],
    tol: f64,
    restart: usize,
    max_restarts: usize,
    go_on: &mut dyn FnMut(usize, f64) -> bool,
) -> (Vec<f64>, usize, f64) {
    let n = b.len();
    let bn = norm(b).max(1e-300);
    let mut x = vec![0.0; n];
    let mut total = 0usize;
    let mut rel;
    let mut stopped = false;
    for _ in 0..max_restarts {
        let ax = apply(&x);
        let r: Vec<f64> = b.iter().zip(&ax).map(|(a, c)| a - c).collect();
        let beta = norm(&r);
        rel = beta / bn;
        if rel <= tol {
            return (x, total, rel);
        }
        let mut v: Vec<Vec<f64>> = vec![r.iter().map(|a| a / beta).collect()];
        let mut z: Vec<Vec<f64>> = Vec::new();
        let mut h = vec![vec![0.0; restart]; restart + 1];
        let mut cs = vec![0.0; restart];
        let mut sn = vec![0.0; restart];
        let mut g = vec![0.0; restart + 1];
        g[0] = beta;
        let mut k_used = 0;
        for k in 0..restart {
            let zk = precond(&v[k]);
            let mut w = apply(&zk);
            z.push(zk);
            for i in 0..=k {
                let hik: f64 = w.iter().zip(&v[i]).map(|(a, b)| a * b).sum();
                h[i][k] = hik;
                for (wj, vj) in w.iter_mut().zip(&v[i]) {
                    *wj -= hik * vj;
                }
            }
            let hn = norm(&w);
            h[k + 1][k] = hn;
            for i in 0..k {
                let t = cs[i] * h[i][k] + sn[i] * h[i + 1][k];
                h[i + 1][k] = -sn[i] * h[i][k] + cs[i] * h[i + 1][k];
                h[i][k] = t;
            }
            let d = (h[k][k] * h[k][k] + h[k + 1][k] * h[k + 1][k]).sqrt();
            if d == 0.0 {
                k_used = k;
                break;
            }
            cs[k] = h[k][k] / d;
            sn[k] = h[k + 1][k] / d;
            h[k][k] = d;
            h[k + 1][k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            total += 1;
            k_used = k + 1;
            rel = g[k + 1].abs() / bn;
            if rel <= tol || hn == 0.0 {
                break;
            }
            if !go_on(total, rel) {
                stopped = true;
                break;
            }
            v.push(w.iter().map(|a| a / hn).collect());
        }
        // back substitution for y, then x += Z y
        let m = k_used;
        let mut y = vec![0.0; m];
        for i in (0..m).rev() {
            let mut s = g[i];
            for j in (i + 1)..m {
                s -= h[i][j] * y[j];
            }
            y[i] = s / h[i][i];
        }
        for (j, yj) in y.iter().enumerate() {
            for (xi, zi) in x.iter_mut().zip(&z[j]) {
                *xi += yj * zi;
            }
        }
        // the recurrence's residual estimate can drift from the true residual
        // when the preconditioner is inexact: the next cycle starts from the
        // true residual and stops at once if it is small enough
        if stopped {
            break;
        }
    }
    let ax = apply(&x);
    let r: Vec<f64> = b.iter().zip(&ax).map(|(a, c)| a - c).collect();
    (x, total, norm(&r) / bn)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small saddle system: a tridiagonal displacement block with a skew
    /// part (the follower-load form), pressures each coupled to six
    /// displacements, a zero pressure block; `scale` perturbs the values as a
    /// later Newton iteration's tangent would.
    fn saddle(scale: f64) -> (SymbolicSparseColMat<usize>, Vec<f64>, Vec<bool>) {
        let (nu, np) = (36, 6);
        let n = nu + np;
        let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        for i in 0..nu {
            let w = 1.0 + scale * (0.7 * i as f64).sin();
            cols[i].push((i, 2.5 * w));
            if i + 1 < nu {
                cols[i].push((i + 1, -w + 0.05));
                cols[i + 1].push((i, -w - 0.05));
            }
        }
        for p in 0..np {
            for k in 0..6 {
                let (u, b) = (6 * p + k, 1.0 + 0.1 * k as f64);
                cols[nu + p].push((u, b));
                cols[u].push((nu + p, b));
            }
        }
        let (mut cp, mut ri, mut vals) = (vec![0usize], Vec::new(), Vec::new());
        for c in cols.iter_mut() {
            c.sort_by_key(|e| e.0);
            ri.extend(c.iter().map(|e| e.0));
            vals.extend(c.iter().map(|e| e.1));
            cp.push(ri.len());
        }
        let pattern = SymbolicSparseColMat::new_checked(n, n, cp, None, ri);
        (pattern, vals, (0..n).map(|i| i >= nu).collect())
    }

    #[test]
    fn solve_to_at_1e_12_is_solve_bit_for_bit() {
        let (pattern, values, is_p) = saddle(0.0);
        let b: Vec<f64> = (0..42).map(|i| (i as f64).cos()).collect();
        let mut a = LinearSolver::new(pattern.clone(), is_p.clone(), LinearStrategy::LdltGmres);
        let mut c = LinearSolver::new(pattern, is_p, LinearStrategy::LdltGmres);
        assert_eq!(
            a.solve(&values, &b).unwrap(),
            c.solve_to(&values, &b, 1e-12).unwrap()
        );
    }

    #[test]
    fn a_loose_tolerance_is_met_on_the_true_matrix() {
        let (pattern, v0, is_p) = saddle(0.0);
        let b: Vec<f64> = (0..42).map(|i| (0.3 * i as f64).cos()).collect();
        for scale in [0.02, 0.3] {
            let (_, v1, _) = saddle(scale);
            for tolerance in [1e-12, 1e-5, 1e-4] {
                let mut s =
                    LinearSolver::new(pattern.clone(), is_p.clone(), LinearStrategy::LdltGmres);
                s.solve(&v0, &b).unwrap();
                // the factor of v0 is tried first on v1
                let x = s.solve_to(&v1, &b, tolerance).unwrap();
                let rel = relative_residual(&pattern, &v1, &x, &b);
                assert!(rel <= tolerance.max(1e-11), "{scale} {tolerance}: {rel}");
                assert!(!s.last.used_lu);
            }
        }
    }
}
