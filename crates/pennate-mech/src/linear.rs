//! Linear solves of the Newton systems.
//!
//! The tangent of the mixed u–p problem is a saddle-point matrix, symmetric except
//! for the load stiffness of follower pressures. Two strategies, measured on Land
//! et al.'s beam (Q2/Q1, 20 465 unknowns, 3.6 M nonzeros, 2 cores):
//!
//! - faer's sparse LU with partial pivoting (its COLAMD ordering works on the
//!   AᵀA structure): robust, but 2.9 s per factorisation there;
//! - faer's supernodal LDLᵀ of the symmetric part, AMD-ordered (nested
//!   dissection on large meshes: [`ordering`]), without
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
use faer::perm::PermRef;
use faer::prelude::Solve;
use faer::sparse::linalg::cholesky::{
    LdltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Par, Side};

use std::sync::{Arc, Mutex};

use crate::error::MechError;

mod amg;
pub mod iterative;
pub mod ordering;

pub use ordering::Ordering;

/// Index type of the direct path's sparse structures: the tangent pattern
/// (the assembly's, shared with the solver), its upper (symmetric) part and
/// the symbolic LDLᵀ. u32, not usize: half their memory (4 bytes × nonzeros
/// less per structure, ≈ 90 MB at 111 k unknowns; docs/notes/mech.md, issue
/// 17 sixth session). The assembly's pattern ([`crate::assembly::Pattern`])
/// is built in this type and the solver shares it instead of copying it
/// ([`LinearSolver::with_shared_pattern`]; ninth session): a block past
/// u32::MAX nonzeros or i32::MAX unknowns is refused when that pattern is
/// built. Other callers hand the solver a usize pattern
/// ([`LinearSolver::new`]), which is converted and refused at its first solve
/// if past u32::MAX nonzeros.
pub type FactorIndex = u32;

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
    /// The tangent's pattern in [`FactorIndex`] (empty when it does not fit:
    /// `oversize`), possibly shared with the assembly.
    pattern: Arc<SymbolicSparseColMat<FactorIndex>>,
    /// Nonzeros of a pattern too large for [`FactorIndex`] (every solve refuses).
    oversize: Option<usize>,
    /// Expected pivot signs (+1 displacement, −1 pressure).
    signs: Vec<i8>,
    upper: Option<UpperPart>,
    lu_symbolic: Option<SymbolicLu<FactorIndex>>,
    /// Bytes the factor and its scratch may take (None: no limit but the
    /// allocator's).
    memory_budget: Option<u64>,
    /// Statistics of the last solve.
    pub last: LinearStats,
    /// The iterative path (`None`: the direct one), [`LinearSolver::set_iterative`].
    iterative: Option<Box<iterative::IterativeSolver>>,
    /// The LDLᵀ's symbolic structure, possibly shared with other solvers of
    /// the same pattern ([`LinearSolver::set_structure`]).
    structure: SymbolicStructure,
    /// The fill-reducing ordering of the LDLᵀ ([`LinearSolver::set_ordering`]).
    ordering: Ordering,
    /// Each unknown's reference position (mm), for nested dissection's
    /// coordinate cuts ([`LinearSolver::set_positions`]).
    positions: Option<Arc<Vec<[f64; 3]>>>,
}

/// The symbolic LDLᵀ analysis of one tangent pattern (upper part, AMD
/// ordering, faer's supernodal structure), built on the first solve of any
/// solver holding it and then shared by all of them: the positions and
/// finite-difference columns of a calibration have one pattern and differ
/// only in values (issue 17). Cloning shares; only the numeric factor is each
/// solver's own. Holding the structure through this type keeps faer's index
/// type out of the callers.
#[derive(Clone, Default)]
pub struct SymbolicStructure(Arc<Mutex<SharedStructure>>);

#[derive(Default)]
struct SharedStructure {
    built: Option<Arc<UpperStructure>>,
    analyses: usize,
}

impl SymbolicStructure {
    /// Symbolic analyses run for this structure so far (0 before the first
    /// solve, then 1 however many solvers share it).
    pub fn analyses(&self) -> usize {
        self.0.lock().map_or(0, |s| s.analyses)
    }

    /// Whether `self` and `other` are one shared structure.
    pub fn same(&self, other: &SymbolicStructure) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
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

/// What every solver of one pattern shares: the upper part's pattern, the
/// map from the full values and the symbolic factorisation.
struct UpperStructure {
    /// Rows and stored entries of the full pattern it was built from (the
    /// check that a shared structure fits: [`LinearSolver::set_structure`]).
    n: usize,
    full_nnz: usize,
    /// [`fingerprint`] of that pattern: a pattern of the same size but other
    /// entries is refused too (its upper part was never checked symmetric).
    fingerprint: u64,
    pattern: SymbolicSparseColMat<FactorIndex>,
    /// Position of each column's diagonal in the upper values (`usize::MAX`
    /// where the pattern has none).
    diagonal: Vec<usize>,
    symbolic: SymbolicCholesky<FactorIndex>,
    /// GMRES iterations a reused factor may take before it is refactorised
    /// ([`reuse_budget`]).
    reuse_iterations: usize,
}

/// A solver's own numeric LDLᵀ on a (possibly shared) [`UpperStructure`].
struct UpperPart {
    /// Whether `l_values` holds a factorisation that may precondition the next solve.
    factored: bool,
    s: Arc<UpperStructure>,
    l_values: Vec<f64>,
    mem: MemBuffer,
}

/// Floating-point operations of one numeric LDLᵀ factorisation (Σ over the
/// factor's columns of (entries in the column)²) and of one solve with it
/// (4 per factor entry: two triangular sweeps), from the symbolic structure.
fn factor_costs(symbolic: &SymbolicCholesky<FactorIndex>) -> (f64, f64) {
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
                let below = (rows[s + 1] as usize - rows[s] as usize) as f64;
                let width = e as usize - b as usize;
                for k in 0..width {
                    let count = (width - k) as f64 + below;
                    factor += count * count;
                }
            }
        }
        SymbolicCholeskyRaw::Simplicial(sp) => {
            for w in sp.col_ptr().windows(2) {
                factor += ((w[1] as usize - w[0] as usize) as f64).powi(2);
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

/// Whether a GMRES preconditioned by a reused factor, at the estimated
/// relative residuals `history` (one per iteration), will miss `target`
/// within `budget` iterations: at the mean reduction per iteration of the
/// last two, reaching it would take more than 1.5 × `budget` iterations (or
/// the last two made no progress). Asked from the third iteration on (the
/// first ones are not yet a rate). Such an attempt is stopped and the tangent
/// refactorised at once instead of after the whole budget: the iterations of
/// a failed attempt are wasted either way (Land p2 16×12×4: 6 attempts ran
/// all 14 iterations, then refactorised). The margin 1.5 is because GMRES
/// often speeds up late (superlinear convergence): replayed on that solve's
/// 40 residual histories, a margin of 1.0 would have stopped 2–3 attempts
/// that went on to succeed (each costing a needless refactorisation, ≈ 27
/// iterations' worth), 1.5 stops none and saves 30–63 of the 84 wasted
/// iterations (docs/notes/mech.md, issue 17 sixth session). A misjudged stop
/// costs time, not accuracy: the new factor's solve meets the same tolerance.
fn predicted_to_miss(history: &[f64], target: f64, budget: usize) -> bool {
    const MARGIN: f64 = 1.5;
    let k = history.len();
    if k < 3 || k >= budget {
        return false;
    }
    let last = history[k - 1];
    if last <= target {
        return false;
    }
    let rate = (last / history[k - 3]).sqrt();
    if !(rate < 1.0) {
        // no decrease over two iterations: stalled on this factor
        return true;
    }
    let needed = (target / last).ln() / rate.ln();
    k as f64 + needed > MARGIN * budget as f64
}

/// A hash of a pattern's column pointers and row indices (std's SipHash: a
/// collision between two real patterns is not a concern; once per solver, at
/// its first solve, ≈ 0.1 s at 22 M nonzeros).
fn fingerprint(pattern: &SymbolicSparseColMat<FactorIndex>) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    pattern.nrows().hash(&mut h);
    pattern.col_ptr().hash(&mut h);
    pattern.row_idx().hash(&mut h);
    h.finish()
}

fn par() -> Par {
    faer::get_global_parallelism()
}

/// The loosest relative residual a Newton step's direct-path GMRES is asked
/// for (inexact Newton's forcing term cap; `newton::forcing_term`; 1e-4
/// before the eighth session, docs/notes/mech.md).
pub(crate) const FORCING_CAP: f64 = 1e-3;

/// The iterative path's cap on the forcing term: it keeps the 1e-4 its
/// rate study was measured with (docs/notes/iterative.md).
pub(crate) const ITERATIVE_FORCING_CAP: f64 = 1e-4;

impl LinearSolver {
    /// A solver for matrices of `pattern`; `is_pressure` flags the pressure unknowns (negative pivots).
    pub fn new(
        pattern: SymbolicSparseColMat<usize>,
        is_pressure: Vec<bool>,
        strategy: LinearStrategy,
    ) -> LinearSolver {
        let (narrow, oversize) = match narrow_pattern(&pattern) {
            Some(p) => (p, None),
            None => (
                SymbolicSparseColMat::new_checked(0, 0, vec![0], None, Vec::new()),
                Some(pattern.row_idx().len()),
            ),
        };
        // the usize pattern is dropped here: only the narrow copy stays
        drop(pattern);
        let mut solver = LinearSolver::with_shared_pattern(Arc::new(narrow), is_pressure, strategy);
        solver.oversize = oversize;
        solver
    }

    /// As [`LinearSolver::new`], on a pattern already in [`FactorIndex`],
    /// shared and not copied (the assembly's own: [`crate::assembly::Pattern`]'s
    /// `symbolic`; 4 bytes a nonzero less than a copy, ≈ 228 MiB at 295 k
    /// unknowns).
    pub fn with_shared_pattern(
        pattern: Arc<SymbolicSparseColMat<FactorIndex>>,
        is_pressure: Vec<bool>,
        strategy: LinearStrategy,
    ) -> LinearSolver {
        LinearSolver {
            strategy,
            pattern,
            oversize: None,
            signs: is_pressure
                .iter()
                .map(|&p| if p { -1 } else { 1 })
                .collect(),
            upper: None,
            lu_symbolic: None,
            memory_budget: None,
            last: LinearStats::default(),
            iterative: None,
            structure: SymbolicStructure::default(),
            ordering: Ordering::default(),
            positions: None,
        }
    }

    /// The LDLᵀ's fill-reducing ordering (default [`Ordering::Auto`]: AMD
    /// below [`ordering::AUTO_NESTED_DISSECTION_UNKNOWNS`] unknowns, nested
    /// dissection from there when [`LinearSolver::set_positions`] gave the
    /// unknowns' positions, AMD without them). Set it before the first solve: it is used by
    /// the symbolic analysis, which runs once per structure, so a structure
    /// already analysed — by this solver or by another sharing it
    /// ([`LinearSolver::set_structure`]) — keeps the ordering it was
    /// analysed with.
    pub fn set_ordering(&mut self, ordering: Ordering) {
        self.ordering = ordering;
    }

    /// The fill-reducing ordering this solver's next analysis uses.
    pub fn ordering(&self) -> Ordering {
        self.ordering
    }

    /// Each unknown's reference position (mm; one per row of the pattern),
    /// with which nested dissection cuts by coordinate planes
    /// ([`ordering::nested_dissection`]); `None` (or a wrong length): by the
    /// graph's breadth-first levels. Like the ordering, used at the first
    /// analysis only.
    pub fn set_positions(&mut self, positions: Option<Arc<Vec<[f64; 3]>>>) {
        self.positions = positions;
    }

    /// The positions given by [`LinearSolver::set_positions`].
    pub fn positions(&self) -> Option<Arc<Vec<[f64; 3]>>> {
        self.positions.clone()
    }

    /// This solver's symbolic structure (a handle: clones share it).
    pub fn structure(&self) -> SymbolicStructure {
        self.structure.clone()
    }

    /// Uses `structure` (another solver's, of the same pattern) for the
    /// LDLᵀ: its symbolic analysis is then run once for all of them. A
    /// structure built from another pattern is refused at the first solve
    /// (its size and a hash of its entries are checked), never used.
    pub fn set_structure(&mut self, structure: SymbolicStructure) {
        self.structure = structure;
        self.upper = None;
    }

    /// Limits the factor and its scratch to `bytes`: the first solve refuses,
    /// before the numeric factorisation, a factor that would need more (on
    /// Linux a large allocation succeeds and the process is killed later when
    /// it is touched, so a fallible allocation alone does not protect).
    pub fn set_memory_budget(&mut self, bytes: Option<u64>) {
        self.memory_budget = bytes;
    }

    /// The pattern this solver factors (tests: that it is the assembly's,
    /// not a copy).
    #[cfg(test)]
    pub(crate) fn pattern_arc(&self) -> &Arc<SymbolicSparseColMat<FactorIndex>> {
        &self.pattern
    }

    /// The memory budget set (so a rebuilt solver keeps it).
    pub(crate) fn memory_budget(&self) -> Option<u64> {
        self.memory_budget
    }

    /// The error of a pattern too large for [`FactorIndex`].
    fn oversize_error(&self) -> Option<MechError> {
        self.oversize.map(|nnz| {
            crate::assembly::global::too_many(&format!("{nnz} nonzeros"), FactorIndex::MAX as usize)
        })
    }

    /// The shared structure, analysed here if no solver holding it has yet
    /// (the lock is held meanwhile, so it is analysed once).
    fn shared_structure(&self) -> Result<Arc<UpperStructure>, MechError> {
        let mut shared =
            self.structure.0.lock().map_err(|_| {
                MechError::Linear("a solver sharing this structure panicked".into())
            })?;
        let s = match &shared.built {
            Some(s) => s.clone(),
            None => {
                let s = Arc::new(self.analyse()?);
                shared.analyses += 1;
                shared.built = Some(s.clone());
                s
            }
        };
        let n = self.pattern.nrows();
        let nnz = self.pattern.col_ptr()[n] as usize;
        if s.n != n || s.full_nnz != nnz || s.fingerprint != fingerprint(&self.pattern) {
            return Err(MechError::Linear(format!(
                "the shared LDLᵀ structure is of another tangent ({} unknowns, {} nonzeros; this \
                 one has {n}, {nnz}): give each mesh and boundary-condition layout its own set-up",
                s.n, s.full_nnz
            )));
        }
        Ok(s)
    }

    /// The upper pattern, its map from the full values and the symbolic
    /// analysis (AMD or nested-dissection ordering: [`Ordering`]) of this
    /// solver's pattern.
    fn analyse(&self) -> Result<UpperStructure, MechError> {
        let n = self.pattern.nrows();
        let cp = self.pattern.col_ptr();
        let ri = self.pattern.row_idx();
        let mut ncp: Vec<FactorIndex> = Vec::with_capacity(n + 1);
        ncp.push(0);
        let mut nri: Vec<FactorIndex> = Vec::new();
        // the upper values are symmetrised by a walk that needs the pattern
        // structurally symmetric ([`symmetric_upper`]): checked once here
        for c in 0..n {
            for k in cp[c] as usize..cp[c + 1] as usize {
                let r = ri[k] as usize;
                if r <= c {
                    let col_r = &ri[cp[r] as usize..cp[r + 1] as usize];
                    if col_r.binary_search(&(c as FactorIndex)).is_err() {
                        return Err(MechError::Linear(
                            "tangent pattern is not structurally symmetric".into(),
                        ));
                    }
                    nri.push(r as FactorIndex);
                }
            }
            ncp.push(nri.len() as FactorIndex);
        }
        // rows are sorted and r ≤ c, so a column's diagonal is its last entry
        let diagonal = (0..n)
            .map(|c| {
                let (b, e) = (ncp[c] as usize, ncp[c + 1] as usize);
                if e > b && nri[e - 1] as usize == c {
                    e - 1
                } else {
                    usize::MAX
                }
            })
            .collect();
        let pattern = SymbolicSparseColMat::new_checked(n, n, ncp, None, nri);
        let t0 = std::time::Instant::now();
        // Auto takes nested dissection only with positions: its level-set
        // cuts alone give more fill than AMD on a mesh (ordering.rs tests)
        let nested = self.ordering.uses_nested_dissection(n)
            && (self.ordering == Ordering::NestedDissection || self.positions.is_some());
        let perm: Option<(Vec<FactorIndex>, Vec<FactorIndex>)> = nested.then(|| {
            let forward = ordering::nested_dissection(
                pattern.as_ref(),
                self.positions.as_deref().map(|p| &p[..]),
            );
            let inverse = ordering::inverse(&forward);
            let narrow = |v: Vec<usize>| v.into_iter().map(|k| k as FactorIndex).collect();
            (narrow(forward), narrow(inverse))
        });
        let ms_ordering = t0.elapsed().as_secs_f64() * 1e3;
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Upper,
            match &perm {
                Some((f, i)) => SymmetricOrdering::Custom(PermRef::new_checked(f, i, n)),
                None => SymmetricOrdering::Amd,
            },
            Default::default(),
        )
        .map_err(|e| {
            // with u32 indices, a factor past u32::MAX entries (≈ 34 GB of
            // values) ends here rather than at the allocation below
            MechError::Linear(format!(
                "symbolic LDLᵀ of the tangent ({n} unknowns) failed: {e:?}; a factor this large \
                 needs the iterative path ([solver] linear = \"iterative\") or fewer elements"
            ))
        })?;
        let len = symbolic.len_val();
        let (factor_flops, solve_flops) = factor_costs(&symbolic);
        let reuse_iterations = reuse_budget(factor_flops, solve_flops, cp[n] as usize);
        tracing::debug!(
            ordering = if nested { "nested dissection" } else { "AMD" },
            ms_ordering,
            factor_entries = len,
            factor_flops,
            solve_flops,
            reuse_iterations,
            ms = t0.elapsed().as_secs_f64() * 1e3,
            "LDLᵀ symbolic analysis"
        );
        Ok(UpperStructure {
            n,
            full_nnz: cp[n] as usize,
            fingerprint: fingerprint(&self.pattern),
            pattern,
            diagonal,
            symbolic,
            reuse_iterations,
        })
    }

    /// This solver's numeric factor and scratch on `s`, allocated fallibly
    /// within the memory budget.
    fn build_upper(&self, s: Arc<UpperStructure>) -> Result<UpperPart, MechError> {
        let (n, symbolic, len) = (s.n, &s.symbolic, s.symbolic.len_val());
        // The factor's size is known only now (after the ordering): allocate it
        // fallibly, so a problem too large for the machine is an error that
        // says how much it needed, not "memory allocation of N bytes failed"
        // and an abort (issue 16 §3).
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
                "the LDLᵀ factor of the tangent ({n} unknowns, {len} factor entries after its \
                 fill-reducing ordering) needs {:.2} GB with its scratch; {:.2} GB are available; use fewer or \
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
            s,
            l_values,
            mem,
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
    /// residual (clamped to 1e-12 … 1e-3): a Newton step needs no more than
    /// its forcing term (inexact Newton; docs/notes/mech.md, issue 17 fifth
    /// and eighth sessions). The iterative path keeps its 1e-4 bound.
    pub fn solve_to(
        &mut self,
        values: &[f64],
        b: &[f64],
        tolerance: f64,
    ) -> Result<Vec<f64>, MechError> {
        let tolerance = tolerance.clamp(1e-12, FORCING_CAP);
        if let Some(e) = self.oversize_error() {
            return Err(e);
        }
        if let Some(it) = self.iterative.as_mut() {
            // the iterative path stops at the larger of its own tolerance
            // ([solver] linear_tolerance) and Newton's forcing term
            let is_pressure: Vec<bool> = self.signs.iter().map(|&s| s < 0).collect();
            let forcing = tolerance.min(ITERATIVE_FORCING_CAP);
            let (x, stats) = it.solve(&self.pattern, values, b, &is_pressure, forcing)?;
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
        let mat = SparseColMatRef::new(SymbolicSparseColMat::as_ref(&self.pattern), values);
        if self.lu_symbolic.is_none() {
            self.lu_symbolic = Some(
                SymbolicLu::try_new(SymbolicSparseColMat::as_ref(&self.pattern))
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
            let s = self.shared_structure()?;
            self.upper = Some(self.build_upper(s)?);
        }
        let pattern = &self.pattern;
        let apply = |v: &[f64]| matvec(pattern, values, v);
        let up = self.upper.as_mut().unwrap();
        if up.factored {
            let budget = up.s.reuse_iterations;
            let mut history = Vec::new();
            let (x, its, rel) = up.gmres(&apply, b, tolerance, budget, 1, &mut |_, r| {
                history.push(r);
                !predicted_to_miss(&history, accept, budget)
            });
            tracing::debug!(
                iterations = its,
                relative_residual = rel,
                accept,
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
        if up.factorise(pattern, values, &self.signs, 1e-10, 1e-14, Pivots::Forced)
            || up.factorise(pattern, values, &self.signs, 1e-10, 1e-14, Pivots::OwnSign)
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
        full: &SymbolicSparseColMat<FactorIndex>,
        values: &[f64],
        signs: &[i8],
        delta: f64,
        epsilon: f64,
        pivots: Pivots,
    ) -> bool {
        let mut uv = symmetric_upper(full, values, self.s.pattern.row_idx().len());
        let scale = uv.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        if pivots == Pivots::OwnSign {
            // the pressure block's diagonal shifted by −δ
            for (&s, &d) in signs.iter().zip(&self.s.diagonal) {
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
        let factor = self.s.symbolic.factorize_numeric_ldlt(
            &mut self.l_values,
            SparseColMatRef::new(self.s.pattern.as_ref(), &uv),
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
        let SymbolicCholeskyRaw::Supernodal(sn) = self.s.symbolic.raw() else {
            return (0, 0);
        };
        let Some(perm) = self.s.symbolic.perm() else {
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
            let (b, width) = (b as usize, e as usize - b as usize);
            let nrows = width + (rows[s + 1] as usize - rows[s] as usize);
            for k in 0..width {
                let d = self.l_values[vals[s] as usize + k * nrows + k];
                match signs[fwd[b + k] as usize] {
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
        let ldlt = LdltRef::new(&self.s.symbolic, &self.l_values);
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

/// The pattern (of any faer index type) with [`FactorIndex`] indices;
/// `None` when it has more nonzeros than that type counts.
fn narrow_pattern<I: faer::Index>(
    pattern: &SymbolicSparseColMat<I>,
) -> Option<SymbolicSparseColMat<FactorIndex>> {
    let n = pattern.nrows();
    let cp = pattern.col_ptr();
    // faer's new_checked asserts n ≤ I::Signed::MAX (i32::MAX for u32)
    let max_n = i32::MAX as usize;
    if cp[n].zx() > FactorIndex::MAX as usize || n > max_n {
        return None;
    }
    let ncp = cp.iter().map(|&k| k.zx() as FactorIndex).collect();
    let nri = pattern
        .row_idx()
        .iter()
        .map(|&r| r.zx() as FactorIndex)
        .collect();
    Some(SymbolicSparseColMat::new_checked(n, n, ncp, None, nri))
}

/// The upper triangle of the symmetric part ½(A + Aᵀ) of `values` (on the
/// structurally symmetric `full` pattern), in the upper pattern's order:
/// column by column, rows r ≤ c. The partner (c, r) of each entry (r, c) is
/// found by a cursor per column r instead of a stored map: the entries of
/// column r at rows ≥ r are exactly the columns c ≥ r that hold row r, met in
/// increasing c by this walk, so each cursor only moves forward. (perf3 kept
/// a map of both positions per upper entry: 8 bytes each, 90 MB at 111 k
/// unknowns.)
fn symmetric_upper(
    full: &SymbolicSparseColMat<FactorIndex>,
    values: &[f64],
    upper_len: usize,
) -> Vec<f64> {
    let n = full.nrows();
    let cp = full.col_ptr();
    let ri = full.row_idx();
    // each column's first entry at a row ≥ its own index
    let mut cursor: Vec<usize> = (0..n)
        .map(|c| {
            let col = &ri[cp[c] as usize..cp[c + 1] as usize];
            cp[c] as usize + col.partition_point(|&r| (r as usize) < c)
        })
        .collect();
    let mut uv = Vec::with_capacity(upper_len);
    for c in 0..n {
        for k in cp[c] as usize..cp[c + 1] as usize {
            let r = ri[k] as usize;
            if r > c {
                break;
            }
            let kt = cursor[r];
            debug_assert_eq!(ri[kt] as usize, c);
            cursor[r] += 1;
            uv.push(0.5 * (values[k] + values[kt]));
        }
    }
    debug_assert_eq!(uv.len(), upper_len);
    uv
}

fn matvec(pattern: &SymbolicSparseColMat<FactorIndex>, values: &[f64], x: &[f64]) -> Vec<f64> {
    let n = pattern.nrows();
    let cp = pattern.col_ptr();
    let ri = pattern.row_idx();
    let mut y = vec![0.0; n];
    for c in 0..n {
        let xc = x[c];
        if xc == 0.0 {
            continue;
        }
        for k in cp[c] as usize..cp[c + 1] as usize {
            y[ri[k] as usize] += values[k] * xc;
        }
    }
    y
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

fn relative_residual(
    pattern: &SymbolicSparseColMat<FactorIndex>,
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
    fn the_upper_values_are_the_symmetric_part_entry_by_entry() {
        // the cursor walk against a binary search for each partner (c, r)
        let (pattern, values, _) = saddle(0.3);
        let narrow = narrow_pattern(&pattern).unwrap();
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        let mut expected = Vec::new();
        for c in 0..pattern.ncols() {
            for k in cp[c]..cp[c + 1] {
                let r = ri[k];
                if r <= c {
                    let kt = cp[r] + ri[cp[r]..cp[r + 1]].binary_search(&c).unwrap();
                    expected.push(0.5 * (values[k] + values[kt]));
                }
            }
        }
        assert_eq!(symmetric_upper(&narrow, &values, expected.len()), expected);
        // the skew part is really there, so the walk pairs the right entries
        assert!(expected.iter().any(|&v| v != 0.0));
        let skew = (0..pattern.ncols()).any(|c| {
            (cp[c]..cp[c + 1]).any(|k| {
                let r = ri[k];
                let kt = cp[r] + ri[cp[r]..cp[r + 1]].binary_search(&c).unwrap();
                values[k] != values[kt]
            })
        });
        assert!(skew);
    }

    #[test]
    fn a_reused_factor_is_given_up_only_when_its_rate_misses_the_target_by_far() {
        // 0.5 per iteration from 1e-1: 1e-9 needs ≈ 27 iterations, past 1.5 × 14
        let slow = [1e-1, 5e-2, 2.5e-2];
        assert!(predicted_to_miss(&slow, 1e-9, 14));
        // the same rate reaches 1e-6 in ≈ 17 iterations, within 1.5 × 14
        assert!(!predicted_to_miss(&slow, 1e-6, 14));
        // 0.1 per iteration: on course
        assert!(!predicted_to_miss(&[1e-1, 1e-2, 1e-3], 1e-9, 14));
        // no decrease over two iterations: stalled
        assert!(predicted_to_miss(&[1e-1, 1e-2, 1e-2, 1e-2], 1e-9, 14));
        // too early to tell, or already there
        assert!(!predicted_to_miss(&slow[..2], 1e-9, 14));
        assert!(!predicted_to_miss(&[1e-1, 1e-5, 1e-10], 1e-9, 14));
    }

    #[test]
    fn the_narrow_pattern_holds_the_same_entries() {
        let (pattern, _, _) = saddle(0.0);
        let narrow = narrow_pattern(&pattern).unwrap();
        let widen = |v: &[FactorIndex]| v.iter().map(|&k| k as usize).collect::<Vec<_>>();
        assert_eq!(widen(narrow.col_ptr()), pattern.col_ptr());
        assert_eq!(widen(narrow.row_idx()), pattern.row_idx());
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
            for tolerance in [1e-12, 1e-5, 1e-4, 1e-3] {
                let mut s =
                    LinearSolver::new(pattern.clone(), is_p.clone(), LinearStrategy::LdltGmres);
                s.solve(&v0, &b).unwrap();
                // the factor of v0 is tried first on v1
                let x = s.solve_to(&v1, &b, tolerance).unwrap();
                let rel = relative_residual(&narrow_pattern(&pattern).unwrap(), &v1, &x, &b);
                assert!(rel <= tolerance.max(1e-11), "{scale} {tolerance}: {rel}");
                assert!(!s.last.used_lu);
            }
        }
    }

    #[test]
    fn a_nested_dissection_solve_matches_amds() {
        // a 12×6×6 grid of hexahedra, 3 unknowns a node (2 k unknowns, past
        // a leaf), values: a diagonally dominant matrix with a skew part
        let (nx, ny, nz) = (12, 6, 6);
        let pattern = ordering::tests::grid_pattern(nx, ny, nz, 3);
        let n = pattern.nrows();
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        let mut values = vec![0.0; ri.len()];
        for c in 0..n {
            for k in cp[c]..cp[c + 1] {
                let r = ri[k];
                values[k] = if r == c {
                    (cp[c + 1] - cp[c]) as f64 + 1.0
                } else {
                    -0.9 + 0.05 * (r as f64 - c as f64).signum() + 0.01 * ((r + c) % 7) as f64
                };
            }
        }
        let b: Vec<f64> = (0..n).map(|i| (0.37 * i as f64).sin() + 0.5).collect();
        let mut amd = LinearSolver::new(pattern.clone(), vec![false; n], LinearStrategy::LdltGmres);
        amd.set_ordering(Ordering::Amd);
        let mut nd = LinearSolver::new(pattern.clone(), vec![false; n], LinearStrategy::LdltGmres);
        nd.set_ordering(Ordering::NestedDissection);
        nd.set_positions(Some(Arc::new(ordering::tests::grid_positions(
            nx, ny, 3, n,
        ))));
        let xa = amd.solve(&values, &b).unwrap();
        let xn = nd.solve(&values, &b).unwrap();
        let scale = xa.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = xa
            .iter()
            .zip(&xn)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(scale > 0.0 && diff <= 1e-10 * scale, "{diff} of {scale}");
        // and the two analyses did use different orderings
        let (sa, sn) = (
            amd.shared_structure().unwrap(),
            nd.shared_structure().unwrap(),
        );
        let perm = |s: &UpperStructure| s.symbolic.perm().unwrap().arrays().0.to_vec();
        assert_ne!(perm(&sa), perm(&sn));
    }
}
