//! The iterative path for the u–p Newton systems (issue 17): flexible GMRES
//! on the true tangent, right-preconditioned by a block upper-triangular
//! preconditioner
//!
//! ```text
//!   P = [ Â   K_up ]      Â⁻¹: one V-cycle of smoothed-aggregation AMG on the
//!       [ 0    Ŝ   ]           symmetric part of the displacement block, with
//!                              the six rigid-body modes as near-nullspace (amg.rs)
//!                         Ŝ:   −W^½ M W^½, M the consistent pressure mass matrix,
//!                              W_ii = −Ŝ_ii / M_ii with Ŝ_ii = (K_pp − K_pu D_A⁻¹ K_up)_ii
//! ```
//!
//! (Elman, Silvester & Wathen, *Finite Elements and Fast Iterative Solvers*,
//! 2nd ed. 2014, ch. 9: with exact blocks GMRES converges in two iterations;
//! with the pressure mass matrix for the Schur complement the count is
//! bounded independently of h.) Ŝ stands for S = K_pp − K_pu A⁻¹ K_up: the
//! textbook choice is the pressure mass matrix over the shear modulus; the
//! diagonal W, read from the tangent (entries of K_pu ~ h², of D_A ~ μ h, so
//! diag(K_pu D_A⁻¹ K_up) ~ h³/μ like M's diagonal over μ), carries the law's
//! current tangent stiffness at each pressure node without asking the law for
//! a shear modulus. M⁻¹ is applied by Jacobi-preconditioned CG. FGMRES (the
//! crate's [`super::gmres`], which keeps the preconditioned vectors) tolerates
//! the inexact blocks.
//!
//! From one Newton system to the next — also across the solves of one solver
//! (load steps, sequence states, calibration trials) — the AMG hierarchy is
//! kept while it converges and refreshed on its aggregates when it slows
//! ([`Reuse`]); each
//! solve stops at the larger of the linear tolerance and Newton's forcing term.
//!
//! With `augmentation` γ > 0 (the default, γ = 1) the system is solved in its
//! augmented-Lagrangian form (iterative/augmented.rs; Benzi & Olshanskii
//! 2006), which on the stretched bipennate block needs 2.3–2.7× fewer
//! iterations (docs/notes/iterative.md, iter3). Its displacement block
//! A_γ = A + K_up Γ K_upᵀ is never formed (5–7.5× A's entries, iter17): the
//! AMG takes the Gram term as its factor ([`super::amg::Gram`]; amg17).
//!
//! Memory: the tangent and its u32 pattern (the direct path's), a transpose
//! map, the AMG hierarchy (its finest level applied through the tangent's own
//! values: [`DisplacementBlock`]), K_up, the pressure mass matrix and
//! 2 × `restart` + 1 Krylov vectors in one buffer (iterative/krylov.rs); no
//! factor. Contact problems rebuild the linear
//! solver with their couplings and use the direct path.

use faer::sparse::SymbolicSparseColMat;
use rayon::prelude::*;

use super::amg::{Amg, AmgOptions, Csr, NearNullspace};
use super::{FactorIndex, LinearStats};
use crate::assembly::global::CONSTRAINED;
use crate::error::MechError;
use crate::space::ElementSpace;
use augmented::Augmentation;
use krylov::{fgmres, krylov_bytes};

mod augmented;
mod krylov;
#[cfg(test)]
mod rate;

/// Controls of the iterative linear solver (problem file `[solver]`
/// `linear = "iterative"`, docs/problem-file.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterativeOptions {
    /// Relative residual ‖b − Kx‖/‖b‖ at which FGMRES stops (default 1e-10).
    pub tolerance: f64,
    /// Most FGMRES iterations per linear solve (default 1000); a solve that
    /// does not reach the tolerance within them is an error.
    pub max_iterations: usize,
    /// Krylov vectors kept before a restart (default 40; each restart cycle
    /// holds 2 × restart vectors of the system's size).
    pub restart: usize,
    /// γ of the augmented-Lagrangian preconditioner (dimensionless: the
    /// system is multiplied by T = [I K_up Γ; 0 I], Γ = γ/|Ŝ_ii|, Benzi &
    /// Olshanskii 2006; iterative/augmented.rs); 0 turns it off.
    pub augmentation: f64,
}

impl Default for IterativeOptions {
    fn default() -> Self {
        IterativeOptions {
            tolerance: 1e-10,
            max_iterations: 1000,
            restart: 40,
            augmentation: DEFAULT_AUGMENTATION,
        }
    }
}

/// The augmentation γ by default: on the stretched bipennate block γ = 1
/// cut the FGMRES iterations 2.3× at 3.7 k unknowns where 10 and 100 did
/// less or worse (docs/notes/iterative.md, iter3).
const DEFAULT_AUGMENTATION: f64 = 1.0;

/// Where each free displacement unknown sits: its node, and the node's
/// reference position (mm) — what the rigid-body modes need.
#[derive(Clone, Debug)]
pub struct DofGeometry {
    /// Per free unknown: its node (`u32::MAX` for a pressure).
    node: Vec<u32>,
    /// Per free unknown: its component (0, 1, 2).
    component: Vec<u8>,
    /// Per node: reference coordinates (mm).
    coords: Vec<[f64; 3]>,
    /// The consistent pressure mass matrix M_ij = ∫ ψ_i ψ_j dV over the
    /// reference volume (mm³) between free pressure unknowns (free indices),
    /// sorted by (row, column), each pair once.
    pressure_mass: Vec<(u32, u32, f64)>,
}

impl DofGeometry {
    /// From the elements' displacement dofs (local node k of an element has
    /// the dofs `u_dofs[c][k]`, c = x, y, z), the unknowns' free numbering
    /// (`free`, [`CONSTRAINED`] for a constrained one) and the reference
    /// geometry parameters. For Lagrange bases each dof is a nodal value; for
    /// Hermite bases the derivative dofs get their derivative values as
    /// "coordinates", a poorer near-nullspace (the solver still converges,
    /// more slowly).
    pub fn new(
        elements: &[ElementSpace],
        free: &[usize],
        n_free: usize,
        reference: &[f64],
    ) -> DofGeometry {
        let mut node_of_x = vec![u32::MAX; reference.len()];
        let mut node = vec![u32::MAX; n_free];
        let mut component = vec![0u8; n_free];
        let mut coords = Vec::new();
        for el in elements {
            for k in 0..el.nloc() {
                let dx = el.u_dofs[0][k];
                if node_of_x[dx] == u32::MAX {
                    node_of_x[dx] = coords.len() as u32;
                    coords.push([0, 1, 2].map(|c| reference[el.u_dofs[c][k]]));
                }
                for c in 0..3 {
                    let f = free[el.u_dofs[c][k]];
                    if f != CONSTRAINED {
                        node[f] = node_of_x[dx];
                        component[f] = c as u8;
                    }
                }
            }
        }
        DofGeometry {
            node,
            component,
            coords,
            pressure_mass: pressure_mass(elements, free, reference.len()),
        }
    }
}

/// The consistent pressure mass matrix between free pressures (pressure k of
/// the pressure vector is unknown `n_u + k` of the free numbering `free`),
/// from each element's Gauss points: M_e,ab = Σ_g w_g ψ_a(ξ_g) ψ_b(ξ_g) with
/// w_g the reference volume the point stands for (exact for Q1 pressures at
/// the quadratic elements' 3 × 3 × 3 rule on affine elements).
fn pressure_mass(elements: &[ElementSpace], free: &[usize], n_u: usize) -> Vec<(u32, u32, f64)> {
    let mut triplets: Vec<(u32, u32, f64)> = elements
        .par_iter()
        .flat_map_iter(|el| {
            let f: Vec<usize> = el.p_dofs.iter().map(|&k| free[n_u + k]).collect();
            let mut out = Vec::with_capacity(f.len() * f.len());
            for (a, &fa) in f.iter().enumerate() {
                for (b, &fb) in f.iter().enumerate() {
                    if fa != CONSTRAINED && fb != CONSTRAINED {
                        let m: f64 = el
                            .gauss
                            .iter()
                            .map(|g| g.weight * g.psi[a] * g.psi[b])
                            .sum();
                        out.push((fa as u32, fb as u32, m));
                    }
                }
            }
            out
        })
        .collect();
    triplets.par_sort_unstable_by_key(|t| (t.0, t.1));
    let mut merged: Vec<(u32, u32, f64)> = Vec::with_capacity(triplets.len() / 4);
    for t in triplets {
        match merged.last_mut() {
            Some(last) if (last.0, last.1) == (t.0, t.1) => last.2 += t.2,
            _ => merged.push(t),
        }
    }
    merged
}

/// The tangent's pattern split into its displacement and pressure blocks
/// (built once per pattern).
struct Layout {
    /// Free index of each displacement unknown, then of each pressure.
    u_free: Vec<usize>,
    p_free: Vec<usize>,
    /// Per free unknown: whether it is a pressure.
    is_pressure: Vec<bool>,
    /// Per free unknown: its index within its block (displacement or pressure).
    local: Vec<u32>,
    /// For each position k of the CSC values (row r, column c), the position
    /// of (c, r): the transposed entry.
    transpose: Vec<u32>,
    /// The pressure mass matrix in the pressure block's numbering.
    mass: Csr,
}

/// How the pressure Schur complement S = K_pp − K_pu A⁻¹ K_up is approximated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum SchurApproximation {
    /// Ŝ = diag(K_pp) − diag(K_pu D_A⁻¹ K_up) (the first branch's; kept
    /// for the tests' before/after comparison).
    #[cfg_attr(not(test), allow(dead_code))]
    Diagonal,
    /// Ŝ = −W^½ M W^½, M the consistent pressure mass matrix and W the
    /// diagonal that gives Ŝ the diagonal above: w_i = −Ŝ_ii / M_ii. With a
    /// uniform law w_i = 1/(c μ) (entries of K_up ~ h², of D_A ~ μ h), so Ŝ is
    /// the textbook −M/μ (Elman, Silvester & Wathen 2014, §9.2: the pressure
    /// mass matrix is spectrally equivalent to the Schur complement, with
    /// bounds set by the inf–sup constant, independent of h); W carries the
    /// law's current tangent stiffness per pressure node instead of one
    /// scalar. Applied with Jacobi-preconditioned CG ([`MASS_CG_TOLERANCE`]):
    /// D_M⁻¹M has its spectrum in [1/8, 27/8] for trilinear hexahedra
    /// (Wathen 1987), so a few iterations suffice at any h.
    PressureMass,
}

/// Relative residual at which the pressure-mass CG stops (a few iterations:
/// FGMRES tolerates the inexact, slightly nonlinear inner solve).
const MASS_CG_TOLERANCE: f64 = 1e-4;
/// Most pressure-mass CG iterations per application.
const MASS_CG_MAX: usize = 40;

/// FGMRES with the block preconditioner (module docs).
pub struct IterativeSolver {
    options: IterativeOptions,
    geometry: DofGeometry,
    layout: Option<Layout>,
    schur: SchurApproximation,
    /// The hierarchy of an earlier Newton system (of this or an earlier solve
    /// of the same solver), kept while it still converges ([`Reuse`]).
    kept: Option<Kept>,
    /// γ of the augmented-Lagrangian variant ([`Augmentation`]); `None`:
    /// the plain block preconditioner.
    augmentation: Option<f64>,
    amg_options: AmgOptions,
}

/// A kept AMG hierarchy and the convergence it gave when it was built.
struct Kept {
    amg: Amg,
    /// ln(relative residual) per FGMRES iteration in the first solve with it.
    rate: f64,
    /// Whether a later solve converged markedly more slowly with it: the
    /// next system refreshes it.
    stale: bool,
}

/// What the next Newton system does with the kept hierarchy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reuse {
    /// No hierarchy yet: strength, aggregation, tentative prolongators, all.
    Build,
    /// Same aggregates and tentative prolongators, new smoothed prolongators
    /// and Galerkin products ([`Amg::refresh`]).
    Refresh,
    /// The kept hierarchy as it is (only the pressure blocks are new).
    Keep,
}

/// A kept hierarchy is refreshed once its convergence rate per iteration
/// (ln of the relative residual over the iterations) falls below this
/// fraction of the rate it gave when built (at most 1/0.6 ≈ 1.7× the
/// iterations of a fresh hierarchy).
const KEEP_RATE_FRACTION: f64 = 0.6;

impl IterativeSolver {
    /// A solver with `options` for the unknowns described by `geometry`.
    pub fn new(options: IterativeOptions, geometry: DofGeometry) -> IterativeSolver {
        IterativeSolver {
            options,
            geometry,
            layout: None,
            schur: SchurApproximation::PressureMass,
            kept: None,
            augmentation: (options.augmentation > 0.0).then_some(options.augmentation),
            amg_options: AmgOptions::default(),
        }
    }

    /// Solves the augmented-Lagrangian system with weight `gamma`
    /// (dimensionless, [`Augmentation`]); `None`: the plain system.
    pub fn with_augmentation(mut self, gamma: Option<f64>) -> IterativeSolver {
        self.augmentation = gamma;
        self
    }

    /// The AMG's controls (the rate study varies them).
    #[cfg(test)]
    pub(crate) fn with_amg_options(mut self, options: AmgOptions) -> IterativeSolver {
        self.amg_options = options;
        self
    }

    /// Chooses the Schur complement approximation (tests compare them).
    #[cfg(test)]
    pub(crate) fn with_schur(mut self, schur: SchurApproximation) -> IterativeSolver {
        self.schur = schur;
        self
    }

    /// Solves K x = b for the tangent of `pattern` with `values` to the
    /// larger of the options' tolerance and `forcing` (Newton's forcing term,
    /// [`crate::newton`]; 1e-12 when Newton wants an exact step);
    /// `is_pressure` flags the pressure unknowns. The AMG hierarchy of an
    /// earlier system is kept while it converges ([`Reuse`]); a kept one that
    /// fails is refreshed and the solve repeated once.
    pub(crate) fn solve(
        &mut self,
        pattern: &SymbolicSparseColMat<FactorIndex>,
        values: &[f64],
        b: &[f64],
        is_pressure: &[bool],
        forcing: f64,
    ) -> Result<(Vec<f64>, LinearStats), MechError> {
        if self.layout.is_none() {
            self.layout = Some(Layout::new(pattern, is_pressure, &self.geometry)?);
        }
        let tolerance = self.options.tolerance.max(forcing);
        let reuse = match &self.kept {
            None => Reuse::Build,
            Some(k) if k.stale => Reuse::Refresh,
            Some(_) => Reuse::Keep,
        };
        match self.attempt(pattern, values, b, tolerance, reuse)? {
            Ok(done) => Ok(done),
            Err(_) if reuse == Reuse::Keep => {
                match self.attempt(pattern, values, b, tolerance, Reuse::Refresh)? {
                    Ok(done) => Ok(done),
                    Err(e) => Err(e),
                }
            }
            Err(e) => Err(e),
        }
    }

    /// One FGMRES solve with the hierarchy `reuse` says; the inner error is
    /// a solve that did not reach `tolerance`.
    fn attempt(
        &mut self,
        pattern: &SymbolicSparseColMat<FactorIndex>,
        values: &[f64],
        b: &[f64],
        tolerance: f64,
        reuse: Reuse,
    ) -> Result<Result<(Vec<f64>, LinearStats), MechError>, MechError> {
        let t0 = std::time::Instant::now();
        let layout = self.layout.as_ref().expect("layout built");
        let mut blocks = Blocks::new(pattern, values, layout, self.schur, reuse)?;
        let aug = self
            .augmentation
            .map(|gamma| Augmentation::new(gamma, pattern, values, layout, &blocks));
        // the AMG sees A + K_up Γ K_upᵀ through its factor (amg::Gram): the
        // formed sum has 5–7.5× A's entries (docs/notes/iterative.md, iter17)
        let a = blocks.a.take();
        let gram = aug.as_ref().map(|al| al.gram(&blocks.k_up));
        let kept = match (reuse, self.kept.take()) {
            (Reuse::Keep, Some(mut k)) => {
                let fine =
                    |x: &[f64]| fine_product(pattern, values, layout, &blocks, aug.as_ref(), x);
                k.amg.retune_finest(&fine);
                k
            }
            (Reuse::Refresh, Some(k)) => {
                let a = a.expect("displacement block built");
                fresh(
                    k.amg
                        .refresh(a, gram)
                        .map_err(MechError::Linear)?
                        .release_finest(),
                )
            }
            (_, _) => {
                let a = a.expect("displacement block built");
                let nns = rigid_body_modes(layout, &self.geometry);
                let amg = Amg::with_gram(a, gram, nns, self.amg_options);
                fresh(amg.map_err(MechError::Linear)?.release_finest())
            }
        };
        let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
        let amg = &kept.amg;
        let system = System {
            pattern,
            values,
            layout,
            blocks: &blocks,
            amg,
            aug: aug.as_ref(),
        };
        let o = self.options;
        let restart = o.restart.clamp(1, o.max_iterations.max(1));
        let (x, iterations, rel) = system.solve(b, tolerance, restart, o.max_iterations.max(1));
        if reuse != Reuse::Keep {
            tracing::debug!(
                bytes = %self.memory(pattern, &blocks, amg, restart),
                "iterative solver memory (bytes per part)"
            );
        }
        tracing::debug!(
            iterations,
            relative_residual = rel,
            tolerance,
            reuse = ?reuse,
            levels = ?amg.sizes,
            amg_bytes = amg.bytes(),
            setup_ms,
            ms = t0.elapsed().as_secs_f64() * 1e3,
            "iterative solve (FGMRES, AMG + pressure Schur approximation)"
        );
        if !(rel <= tolerance) || x.iter().any(|v| !v.is_finite()) {
            self.kept = Some(Kept {
                stale: true,
                ..kept
            });
            return Ok(Err(MechError::Linear(format!(
                "the iterative linear solve reached a relative residual of {rel:.3e} after \
                 {iterations} FGMRES iterations, not the {tolerance:e} asked (the larger of \
                 solver.linear_tolerance = {:e} and Newton's forcing term); raise \
                 solver.linear_max_iterations or use solver.linear = \"direct\"",
                o.tolerance
            ))));
        }
        self.kept = Some(kept.after(reuse, rel, iterations));
        Ok(Ok((
            x,
            LinearStats {
                gmres_iterations: iterations,
                relative_residual: rel,
                used_lu: false,
            },
        )))
    }
}

impl IterativeSolver {
    /// What the iterative path holds for one system, by part, in bytes
    /// ("part=bytes" pairs; docs/notes/iterative.md, iter3): the tangent's
    /// values and its u32 pattern (shared with the direct path's
    /// [`super::LinearSolver`]), the transpose map and block numbering, K_up,
    /// the pressure mass matrix, the AMG hierarchy by part and the Krylov
    /// buffers. The assembly's own tables (its usize pattern, element
    /// positions) and the element geometry are outside this solver.
    fn memory(
        &self,
        pattern: &SymbolicSparseColMat<FactorIndex>,
        blocks: &Blocks,
        amg: &Amg,
        restart: usize,
    ) -> String {
        let layout = self.layout.as_ref().expect("layout built");
        let csr = |m: &Csr| m.rp.len() * 8 + m.ci.len() * 4 + m.v.len() * 8;
        let n = pattern.nrows();
        let nnz = pattern.row_idx().len();
        let mut parts = vec![
            ("values".to_string(), nnz * 8),
            ("pattern".into(), (nnz + n + 1) * 4),
            ("transpose".into(), layout.transpose.len() * 4),
            (
                "numbering".into(),
                (layout.u_free.len() + layout.p_free.len()) * 8 + n * 5,
            ),
            ("K_up".into(), csr(&blocks.k_up)),
            ("mass".into(), csr(&layout.mass)),
        ];
        parts.extend(amg.bytes_by_part());
        parts.push(("krylov".into(), krylov_bytes(n, restart)));
        let total: usize = parts.iter().map(|p| p.1).sum();
        let mut out: Vec<String> = parts.iter().map(|(k, b)| format!("{k}={b}")).collect();
        out.push(format!("total={total} per_unknown={}", total / n.max(1)));
        out.join(" ")
    }
}

fn fresh(amg: Amg) -> Kept {
    Kept {
        amg,
        rate: 0.0,
        stale: false,
    }
}

impl Kept {
    /// After a converged solve: a new or refreshed hierarchy records its
    /// rate; a kept one whose rate fell below [`KEEP_RATE_FRACTION`] of it
    /// is marked stale.
    fn after(mut self, reuse: Reuse, rel: f64, iterations: usize) -> Kept {
        // ln(residual reduction) per iteration: negative, larger = slower
        let rate = rel.max(1e-300).ln() / iterations.max(1) as f64;
        if reuse == Reuse::Keep {
            self.stale = rate > KEEP_RATE_FRACTION * self.rate;
        } else {
            self.rate = rate;
            self.stale = false;
        }
        self
    }
}

impl Layout {
    fn new(
        pattern: &SymbolicSparseColMat<FactorIndex>,
        is_pressure: &[bool],
        geometry: &DofGeometry,
    ) -> Result<Layout, MechError> {
        let n = pattern.nrows();
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        // the pattern's u32 positions bound the transpose map's (the direct
        // path narrows it to FactorIndex or refuses the solve)
        let transpose: Vec<u32> = (0..n)
            .into_par_iter()
            .flat_map_iter(|c| {
                column(cp, c).map(move |k| {
                    let r = ri[k] as usize;
                    let kt = ri[column(cp, r)]
                        .binary_search(&(c as FactorIndex))
                        .map(|p| cp[r] + p as u32);
                    kt.unwrap_or(u32::MAX)
                })
            })
            .collect();
        if transpose.contains(&u32::MAX) {
            return Err(MechError::Linear(
                "tangent pattern is not structurally symmetric".into(),
            ));
        }
        let u_free: Vec<usize> = (0..n).filter(|&i| !is_pressure[i]).collect();
        let p_free: Vec<usize> = (0..n).filter(|&i| is_pressure[i]).collect();
        let mut local = vec![0u32; n];
        for (i, &f) in u_free.iter().enumerate() {
            local[f] = i as u32;
        }
        for (i, &f) in p_free.iter().enumerate() {
            local[f] = i as u32;
        }
        let mass = mass_block(&geometry.pressure_mass, &p_free, n);
        Ok(Layout {
            u_free,
            p_free,
            is_pressure: is_pressure.to_vec(),
            local,
            transpose,
            mass,
        })
    }
}

/// The pressure mass matrix (free-index triplets, sorted) renumbered into
/// the pressure block (`p_free`: the free index of each pressure).
fn mass_block(triplets: &[(u32, u32, f64)], p_free: &[usize], n_free: usize) -> Csr {
    let mut local = vec![u32::MAX; n_free];
    for (i, &f) in p_free.iter().enumerate() {
        local[f] = i as u32;
    }
    let mut rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); p_free.len()];
    for &(r, c, m) in triplets {
        let (lr, lc) = (local[r as usize], local[c as usize]);
        if lr != u32::MAX && lc != u32::MAX {
            rows[lr as usize].push((lc, m));
        }
    }
    // free indices ascend with the block's, so each row is already sorted
    let mut rp = vec![0usize];
    let (mut ci, mut v) = (Vec::new(), Vec::new());
    for row in rows {
        for (c, m) in row {
            ci.push(c);
            v.push(m);
        }
        rp.push(ci.len());
    }
    Csr {
        n_cols: p_free.len(),
        rp,
        ci,
        v,
    }
}

/// The blocks the preconditioner needs, from one tangent's values.
struct Blocks {
    /// Symmetric part of the displacement block (`None` when the kept
    /// hierarchy is used as it is).
    a: Option<Csr>,
    /// Whether the displacement block is exactly symmetric (dead loads): its
    /// symmetric part is then its own values ([`DisplacementBlock`]).
    symmetric: bool,
    /// K_up: displacement rows, pressure columns.
    k_up: Csr,
    /// Ŝ's diagonal (negative).
    schur: Vec<f64>,
    /// How Ŝ is applied.
    kind: SchurApproximation,
    /// For [`SchurApproximation::PressureMass`]: diag(M) and W^½.
    m_diag: Vec<f64>,
    w_half: Vec<f64>,
}

impl Blocks {
    fn new(
        pattern: &SymbolicSparseColMat<FactorIndex>,
        values: &[f64],
        layout: &Layout,
        kind: SchurApproximation,
        reuse: Reuse,
    ) -> Result<Blocks, MechError> {
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        let local = &layout.local;
        let is_p = |f: usize| layout.is_pressure[f];
        // row i of a block = column i of the CSC (symmetric pattern); the
        // entry K[i, r] sits at the transposed position
        let t = &layout.transpose;
        let symmetric = layout.u_free.par_iter().all(|&c| {
            column(cp, c).all(|k| is_p(ri[k] as usize) || values[k] == values[t[k] as usize])
        });
        let block = |rows: &[usize], want_p: bool, sym: bool| {
            let mut rp = vec![0usize];
            let (mut ci, mut v) = (Vec::new(), Vec::new());
            for &c in rows {
                for k in column(cp, c) {
                    let r = ri[k] as usize;
                    if is_p(r) == want_p {
                        ci.push(local[r]);
                        let kt = t[k] as usize;
                        v.push(if sym {
                            0.5 * (values[k] + values[kt])
                        } else {
                            values[kt]
                        });
                    }
                }
                rp.push(ci.len());
            }
            (rp, ci, v)
        };
        // the displacement block's diagonal, read in place
        let diag_a: Vec<f64> = layout
            .u_free
            .iter()
            .map(|&c| {
                column(cp, c)
                    .find(|&k| ri[k] as usize == c)
                    .map_or(0.0, |k| values[k])
            })
            .collect();
        let a = (reuse != Reuse::Keep).then(|| {
            let (rp, ci, v) = block(&layout.u_free, false, true);
            Csr {
                n_cols: layout.u_free.len(),
                rp,
                ci,
                v,
            }
        });
        let (rp, ci, v) = block(&layout.u_free, true, false);
        let k_up = Csr {
            n_cols: layout.p_free.len(),
            rp,
            ci,
            v,
        };
        let mut schur = Vec::with_capacity(layout.p_free.len());
        for &c in &layout.p_free {
            let mut s = 0.0;
            for k in column(cp, c) {
                let r = ri[k] as usize;
                if r == c {
                    s += values[k];
                } else if !is_p(r) {
                    let d = diag_a[local[r] as usize];
                    if d > 0.0 {
                        s -= values[k] * values[t[k] as usize] / d;
                    }
                }
            }
            if !(s < 0.0) {
                return Err(MechError::Linear(format!(
                    "pressure unknown {c} has no coupling to the displacements (Schur diagonal \
                     {s:e}); the iterative solver needs every pressure to act on a displacement"
                )));
            }
            schur.push(s);
        }
        let m_diag = layout.mass.diagonal();
        let w_half = schur
            .iter()
            .zip(&m_diag)
            .map(|(s, m)| (-s / m).sqrt())
            .collect();
        if kind == SchurApproximation::PressureMass && m_diag.iter().any(|m| !(*m > 0.0)) {
            return Err(MechError::Linear(
                "a free pressure has no pressure mass (no Gauss point of its elements sees \
                 it); use solver.linear = \"direct\""
                    .into(),
            ));
        }
        Ok(Blocks {
            a,
            symmetric,
            k_up,
            schur,
            kind,
            m_diag,
            w_half,
        })
    }

    /// z_p = Ŝ⁻¹ v_p ([`SchurApproximation`]).
    fn schur_solve(&self, mass: &Csr, v: &[f64]) -> Vec<f64> {
        match self.kind {
            SchurApproximation::Diagonal => v.iter().zip(&self.schur).map(|(x, s)| x / s).collect(),
            SchurApproximation::PressureMass => {
                // Ŝ = −W^½ M W^½, W_ii = −s_i / M_ii: Ŝ⁻¹ v = −W^-½ M⁻¹ W^-½ v
                let rhs: Vec<f64> = v.iter().zip(&self.w_half).map(|(x, w)| x / w).collect();
                let y = jacobi_cg(mass, &self.m_diag, &rhs, MASS_CG_TOLERANCE, MASS_CG_MAX);
                y.iter().zip(&self.w_half).map(|(x, w)| -x / w).collect()
            }
        }
    }
}

/// Jacobi-preconditioned conjugate gradients for the SPD `m` (diagonal
/// `diag`) from zero to relative residual `tol` or `max` iterations
/// (Saad, *Iterative Methods*, Alg. 9.1).
fn jacobi_cg(m: &Csr, diag: &[f64], b: &[f64], tol: f64, max: usize) -> Vec<f64> {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let b_norm = dot(b, b).sqrt();
    if b_norm == 0.0 {
        return x;
    }
    let mut z: Vec<f64> = r.iter().zip(diag).map(|(a, d)| a / d).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    for _ in 0..max {
        let mp = m.mul(&p);
        let alpha = rz / dot(&p, &mp);
        x.iter_mut().zip(&p).for_each(|(xi, pi)| *xi += alpha * pi);
        r.iter_mut().zip(&mp).for_each(|(ri, a)| *ri -= alpha * a);
        if dot(&r, &r).sqrt() <= tol * b_norm {
            break;
        }
        z = r.iter().zip(diag).map(|(a, d)| a / d).collect();
        let rz_new = dot(&r, &z);
        p.iter_mut()
            .zip(&z)
            .for_each(|(pi, zi)| *pi = zi + rz_new / rz * *pi);
        rz = rz_new;
    }
    x
}

/// The six rigid-body modes (3 translations, 3 rotations about the centroid)
/// at the free displacement unknowns.
fn rigid_body_modes(layout: &Layout, g: &DofGeometry) -> NearNullspace {
    let n_nodes = g.coords.len();
    let mut centre = [0.0; 3];
    for x in &g.coords {
        (0..3).for_each(|c| centre[c] += x[c] / n_nodes.max(1) as f64);
    }
    let mut basis = Vec::with_capacity(layout.u_free.len() * 6);
    let mut node = Vec::with_capacity(layout.u_free.len());
    for &f in &layout.u_free {
        let nd = g.node[f];
        let p = g.coords[nd as usize];
        let (x, y, z) = (p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]);
        let row = match g.component[f] {
            0 => [1.0, 0.0, 0.0, 0.0, z, -y],
            1 => [0.0, 1.0, 0.0, -z, 0.0, x],
            _ => [0.0, 0.0, 1.0, y, -x, 0.0],
        };
        basis.extend_from_slice(&row);
        node.push(nd);
    }
    NearNullspace {
        node,
        n_nodes,
        basis,
        k: 6,
    }
}

/// One Newton system with its preconditioner's parts, ready for FGMRES.
struct System<'a> {
    pattern: &'a SymbolicSparseColMat<FactorIndex>,
    values: &'a [f64],
    layout: &'a Layout,
    blocks: &'a Blocks,
    amg: &'a Amg,
    aug: Option<&'a Augmentation>,
}

impl System<'_> {
    /// K x, or T K x for the augmented system ([`Augmentation`]).
    fn apply(&self, x: &[f64]) -> Vec<f64> {
        let mut y = full_product(self.pattern, self.values, &self.layout.transpose, x);
        if let Some(al) = self.aug {
            al.apply_t(&self.blocks.k_up, self.layout, &mut y);
        }
        y
    }

    /// The finest level's operator: the displacement block through the
    /// tangent's values, plus the augmentation's K_up Γ K_upᵀ (Γ = γ W⁻¹).
    fn fine(&self, x: &[f64]) -> Vec<f64> {
        fine_product(
            self.pattern,
            self.values,
            self.layout,
            self.blocks,
            self.aug,
            x,
        )
    }

    /// z = P⁻¹ v, P = [Â K_up; 0 Ŝ] (module docs; with the augmentation
    /// [Â_γ K_up'; 0 Ŝ_γ]): first the pressure, then the displacement.
    fn precondition(&self, v: &[f64]) -> Vec<f64> {
        let (layout, blocks) = (self.layout, self.blocks);
        let vp: Vec<f64> = layout.p_free.iter().map(|&f| v[f]).collect();
        let mut zp = blocks.schur_solve(&layout.mass, &vp);
        if let Some(al) = self.aug {
            al.correct_schur(&vp, &mut zp);
        }
        let mut kz = blocks.k_up.mul(&zp);
        if let Some(al) = self.aug {
            al.add_upper(&blocks.k_up, &zp, &mut kz);
        }
        let vu: Vec<f64> = layout
            .u_free
            .iter()
            .zip(&kz)
            .map(|(&f, k)| v[f] - k)
            .collect();
        let fine = |x: &[f64]| self.fine(x);
        let zu = self.amg.vcycle_with(&vu, &fine);
        let mut z = vec![0.0; v.len()];
        for (&f, x) in layout.u_free.iter().zip(zu) {
            z[f] = x;
        }
        for (&f, x) in layout.p_free.iter().zip(zp) {
            z[f] = x;
        }
        z
    }

    /// FGMRES on K x = b to `tol` (x, iterations, true relative residual).
    /// The augmented system T K x = T b has K's solution; its residual is
    /// T's, so the true one is checked and the correction solved again
    /// (iterative refinement) until it is below `tol`; `max_iterations`
    /// bounds all rounds together (a round that takes no iteration ends
    /// them: it cannot improve on the last).
    fn solve(
        &self,
        b: &[f64],
        tol: f64,
        restart: usize,
        max_iterations: usize,
    ) -> (Vec<f64>, usize, f64) {
        let apply = |x: &[f64]| self.apply(x);
        let mut precond = |v: &[f64]| self.precondition(v);
        let Some(al) = self.aug else {
            let cycles = max_iterations.div_ceil(restart).max(1);
            return fgmres(&apply, &mut precond, b, tol, restart, cycles);
        };
        let b_norm = norm2(b).max(1e-300);
        let mut x = vec![0.0; b.len()];
        let mut r = b.to_vec();
        let (mut total, mut rel) = (0, 1.0);
        loop {
            let mut tr = r.clone();
            al.apply_t(&self.blocks.k_up, self.layout, &mut tr);
            let goal = tol * b_norm / norm2(&r).max(1e-300);
            let left = max_iterations.saturating_sub(total);
            if left == 0 {
                break;
            }
            let round_restart = restart.min(left);
            let cycles = left / round_restart;
            let (dx, its, _) = fgmres(&apply, &mut precond, &tr, goal, round_restart, cycles);
            total += its;
            x.iter_mut().zip(&dx).for_each(|(a, d)| *a += d);
            let kx = full_product(self.pattern, self.values, &self.layout.transpose, &x);
            r = b.iter().zip(&kx).map(|(a, c)| a - c).collect();
            rel = norm2(&r) / b_norm;
            if rel <= tol || !rel.is_finite() || its == 0 {
                break;
            }
        }
        (x, total, rel)
    }
}

/// The AMG's finest operator applied to `x` ([`System::fine`]).
fn fine_product(
    pattern: &SymbolicSparseColMat<FactorIndex>,
    values: &[f64],
    layout: &Layout,
    blocks: &Blocks,
    aug: Option<&Augmentation>,
    x: &[f64],
) -> Vec<f64> {
    let fine = DisplacementBlock {
        pattern,
        values,
        layout,
        symmetric: blocks.symmetric,
    };
    let mut y = fine.mul(x);
    if let Some(al) = aug {
        al.add_gram(&blocks.k_up, x, &mut y);
    }
    y
}

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

/// The symmetric part ½(K_uu + K_uuᵀ) of the tangent's displacement block,
/// applied through the tangent's own CSC values: the AMG's finest level uses
/// it instead of a copy of the block ([`Amg::release_finest`]; the copy was
/// ≈ 2 kB per unknown, docs/notes/iterative.md, iter3). The sums run in the
/// copy's order (the column's entries, pressures skipped), so the products
/// are the copy's bit for bit; with an exactly symmetric block (dead loads)
/// the entry itself is ½(a + a) = a.
struct DisplacementBlock<'a> {
    pattern: &'a SymbolicSparseColMat<FactorIndex>,
    values: &'a [f64],
    layout: &'a Layout,
    symmetric: bool,
}

impl DisplacementBlock<'_> {
    /// y = ½(K_uu + K_uuᵀ) x, x and y in the displacement block's numbering.
    fn mul(&self, x: &[f64]) -> Vec<f64> {
        let (cp, ri) = (self.pattern.col_ptr(), self.pattern.row_idx());
        let (l, v) = (self.layout, self.values);
        l.u_free
            .par_iter()
            .with_min_len(256)
            .map(|&c| {
                let mut s = 0.0;
                for k in column(cp, c) {
                    let r = ri[k] as usize;
                    if !l.is_pressure[r] {
                        let a = if self.symmetric {
                            v[k]
                        } else {
                            0.5 * (v[k] + v[l.transpose[k] as usize])
                        };
                        s += a * x[l.local[r] as usize];
                    }
                }
                s
            })
            .collect()
    }
}

/// The positions of column `c` in a CSC pattern with u32 column pointers.
fn column(cp: &[FactorIndex], c: usize) -> std::ops::Range<usize> {
    cp[c] as usize..cp[c + 1] as usize
}

/// K x with K's CSC values, rows in parallel (row i of K is column i of the
/// symmetric pattern, its values at the transposed positions).
fn full_product(
    pattern: &SymbolicSparseColMat<FactorIndex>,
    values: &[f64],
    transpose: &[u32],
    x: &[f64],
) -> Vec<f64> {
    let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
    (0..pattern.nrows())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            column(cp, i)
                .map(|k| values[transpose[k] as usize] * x[ri[k] as usize])
                .sum()
        })
        .collect()
}

#[cfg(test)]
pub(super) mod tests {
    use std::sync::Arc;

    use pennate_mesh::generate::{BoxBasis, generate_box};

    use super::*;
    use crate::law::NeoHookean;
    use crate::{Constraint, FibreSource, Incompressibility, Level, Load, Problem, Solver, Target};

    /// A Q2/Q1 block 4 × 1 × 1 mm on symmetry planes x = 0, y = 0, z = 0
    /// (nodes with one or two constrained components), stretched to λ = 1.2
    /// along x, with a 1e-3 N lateral tug on x = 4 so the state is not
    /// symmetric (neo-Hookean c1 = 0.01 MPa).
    pub(super) fn block(counts: [usize; 3]) -> Solver {
        let g = generate_box([4.0, 1.0, 1.0], counts, BoxBasis::QuadraticLagrange);
        let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
        let plane = |n: &str, c: usize, d: f64| {
            let mut displacement = [None; 3];
            displacement[c] = Some(d);
            Constraint {
                target: Target::Faces(faces(n)),
                displacement,
            }
        };
        let problem = Problem {
            mesh: g.mesh.clone(),
            reference: g.coordinates.clone(),
            law: Arc::new(NeoHookean { c1: 0.01 }),
            fibres: FibreSource::Uniform {
                fibre: [1.0, 0.0, 0.0],
                sheet: [0.0, 1.0, 0.0],
            },
            active: None,
            incompressibility: Incompressibility::TrilinearPressure,
            constraints: vec![
                plane("x0", 0, 0.0),
                plane("y0", 1, 0.0),
                plane("z0", 2, 0.0),
                plane("x1", 0, 0.8),
            ],
            loads: vec![Load::FaceForce {
                faces: faces("x1"),
                force: [0.0, 1e-3, 0.0],
            }],
            quadrature: None,
            pressure_datum: None,
            volumetric_stabilisation: None,
        };
        Solver::new(problem).unwrap()
    }

    /// The linear solver holds the assembly's pattern itself (one
    /// allocation, no u32 copy; docs/notes/mech.md, issue 17 ninth session).
    #[test]
    fn the_linear_solver_shares_the_assembly_pattern() {
        let s = block([2, 1, 1]);
        assert!(Arc::ptr_eq(&s.pattern.symbolic, s.linear.pattern_arc()));
    }

    /// The solver's tangent pattern with the direct path's u32 indices (what
    /// [`crate::linear::LinearSolver`] hands the iterative path).
    pub(super) fn narrow(s: &Solver) -> SymbolicSparseColMat<FactorIndex> {
        crate::linear::narrow_pattern(&s.pattern.symbolic).expect("pattern fits u32")
    }

    /// The tangent at a deformed state (the converged cantilever), solved
    /// directly (LDLᵀ + GMRES to 1e-12) and iteratively (to 1e-10): the
    /// solutions agree to 1e-8 relative (the tolerance times the system's
    /// condition, which the direct residual bounds here).
    /// The tangent of a neo-Hookean block (`counts` elements) at its
    /// converged, stretched state (load 1), a fixed right-hand side, the
    /// direct solve of it (LDLᵀ + GMRES to 1e-12) and the pressure flags:
    /// what the iterative solvers are checked against.
    pub(super) struct StretchedSystem {
        pub s: Solver,
        pub values: Vec<f64>,
        pub b: Vec<f64>,
        pub direct: Vec<f64>,
        pub is_pressure: Vec<bool>,
    }

    pub(super) fn stretched_system(counts: [usize; 3]) -> StretchedSystem {
        let mut s = block(counts);
        let sol = s.solve(&Default::default()).unwrap();
        let level = Level {
            load: 1.0,
            activation: 0.0,
        };
        let sys = s.assemble(&sol.x, &sol.p, level, true, true, None).unwrap();
        let n = s.pattern.n_free;
        let b: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.731).sin()).collect();
        let direct = s.linear.solve(&sys.values, &b).unwrap();
        let is_pressure = crate::solver::pressure_flags(&s.pattern, s.spaces.n_u);
        StretchedSystem {
            s,
            values: sys.values,
            b,
            direct,
            is_pressure,
        }
    }

    #[test]
    fn the_preconditioned_solver_agrees_with_the_direct_solve_on_an_assembled_tangent() {
        let StretchedSystem {
            s,
            values,
            b,
            direct,
            is_pressure,
        } = stretched_system([8, 2, 2]);
        let n = s.pattern.n_free;
        let geometry =
            DofGeometry::new(&s.spaces.elements, &s.pattern.free, n, s.reference.values());
        let mut it = IterativeSolver::new(IterativeOptions::default(), geometry);
        let (x, stats) = it
            .solve(&narrow(&s), &values, &b, &is_pressure, 1e-12)
            .unwrap();
        let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = x
            .iter()
            .zip(&direct)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(stats.relative_residual <= 1e-10, "{stats:?}");
        assert!(
            diff <= 1e-8 * scale,
            "difference {diff:e} of {scale:e}, {stats:?}"
        );
        eprintln!("{stats:?}");
        assert!(stats.gmres_iterations < 200, "{stats:?}");
    }
}

#[cfg(test)]
mod refinement {
    use super::tests::{block, narrow};
    use super::*;
    use crate::{Level, Solver};

    /// The block's tangent at the reference state, a fixed right-hand side
    /// and the pressure flags.
    fn reference_system(s: &Solver) -> (Vec<f64>, Vec<f64>, Vec<bool>) {
        let level = Level {
            load: 1.0,
            activation: 0.0,
        };
        let (x0, p0) = (s.reference.values().to_vec(), vec![0.0; s.spaces.n_p]);
        let sys = s.assemble(&x0, &p0, level, true, true, None).unwrap();
        let n = s.pattern.n_free;
        let b: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.731).sin()).collect();
        let is_pressure = crate::solver::pressure_flags(&s.pattern, s.spaces.n_u);
        (sys.values, b, is_pressure)
    }

    fn geometry(s: &Solver) -> DofGeometry {
        DofGeometry::new(
            &s.spaces.elements,
            &s.pattern.free,
            s.pattern.n_free,
            s.reference.values(),
        )
    }

    /// FGMRES iterations to 1e-10 on the tangent at the reference state of
    /// the block at three mesh sizes (h = 1/2, 1/3, 1/4 mm), with the
    /// pressure-mass Schur approximation (the default) and the diagonal one
    /// of the first branch: the mass matrix needs fewer iterations at every
    /// size and they grow more slowly than 1/h (a mesh-independent
    /// preconditioner keeps them flat; Jacobi or ILU(0) would make them grow
    /// like 1/h, n^(1/3) here).
    #[test]
    fn iteration_counts_stay_bounded_under_refinement() {
        let mut counts = Vec::new();
        for c in [[8usize, 2, 2], [12, 3, 3], [16, 4, 4]] {
            let s = block(c);
            let (values, b, is_pressure) = reference_system(&s);
            let mut its = [0usize; 2];
            for (slot, kind) in [
                SchurApproximation::PressureMass,
                SchurApproximation::Diagonal,
            ]
            .into_iter()
            .enumerate()
            {
                // without the augmentation: the Schur approximations alone
                let mut it = IterativeSolver::new(IterativeOptions::default(), geometry(&s))
                    .with_schur(kind)
                    .with_augmentation(None);
                let (_, stats) = it
                    .solve(&narrow(&s), &values, &b, &is_pressure, 1e-12)
                    .unwrap();
                its[slot] = stats.gmres_iterations;
            }
            counts.push((s.pattern.n_free, its[0], its[1]));
        }
        eprintln!("unknowns, FGMRES iterations to 1e-10 (pressure mass, diagonal): {counts:?}");
        for &(_, mass, diagonal) in &counts {
            assert!(mass < diagonal, "{counts:?}");
        }
        let growth = (counts[2].1 as f64 / counts[1].1 as f64).ln()
            / (counts[2].0 as f64 / counts[1].0 as f64).ln();
        assert!(growth < 0.2, "{counts:?}: iterations ∝ n^{growth:.2}");
    }

    /// The exact pressure Schur complement S = K_pp − K_pu A⁻¹ K_up of the
    /// block's reference tangent (dense, h = 1/2 and 1/3 mm) against its two
    /// approximations: the generalised eigenvalues of (S, Ŝ) lie in a band
    /// [λ_min, λ_max] whose ratio κ is what the block-triangular
    /// preconditioner's GMRES count follows (Elman et al. 2014, Thm 9.7).
    /// The pressure mass matrix's κ is smaller than the diagonal's and does
    /// not grow under refinement (spectral equivalence). At the block's
    /// stretched state S is indefinite (see the assertion's comment).
    #[test]
    fn the_pressure_mass_schur_approximation_is_spectrally_closer_and_mesh_independent() {
        let mut kappas = Vec::new();
        for c in [[8usize, 2, 2], [12, 3, 3]] {
            let s = block(c);
            let (values, _, is_pressure) = reference_system(&s);
            let g = geometry(&s);
            let layout = Layout::new(&narrow(&s), &is_pressure, &g).unwrap();
            let exact = exact_schur(&narrow(&s), &values, &layout);
            let mut k = [0.0; 2];
            for (slot, kind) in [
                SchurApproximation::PressureMass,
                SchurApproximation::Diagonal,
            ]
            .into_iter()
            .enumerate()
            {
                let blocks = Blocks::new(&narrow(&s), &values, &layout, kind, Reuse::Keep).unwrap();
                let approx = dense_approximation(&blocks, &layout.mass);
                let (lo, hi) = generalised_range(&exact, &approx);
                assert!(lo > 0.0, "{kind:?}: S and Ŝ of one sign");
                k[slot] = hi / lo;
            }
            kappas.push((s.pattern.n_free, k[0], k[1]));
        }
        // the deformed state (the converged, stretched 8 × 2 × 2 block)
        let mut s = block([8, 2, 2]);
        let sol = s.solve(&Default::default()).unwrap();
        let level = Level {
            load: 1.0,
            activation: 0.0,
        };
        let sys = s.assemble(&sol.x, &sol.p, level, true, true, None).unwrap();
        let is_pressure = crate::solver::pressure_flags(&s.pattern, s.spaces.n_u);
        let layout = Layout::new(&narrow(&s), &is_pressure, &geometry(&s)).unwrap();
        let exact = exact_schur(&narrow(&s), &sys.values, &layout);
        let mut deformed = Vec::new();
        for kind in [
            SchurApproximation::PressureMass,
            SchurApproximation::Diagonal,
        ] {
            let blocks = Blocks::new(&narrow(&s), &sys.values, &layout, kind, Reuse::Keep).unwrap();
            deformed.push(generalised_range(
                &exact,
                &dense_approximation(&blocks, &layout.mass),
            ));
        }
        eprintln!(
            "unknowns, κ(Ŝ⁻¹S) (pressure mass, diagonal): reference {kappas:?}; deformed \
             (8 × 2 × 2, λ = 1.2) eigenvalue ranges (pressure mass, diagonal) {deformed:?}"
        );
        for &(_, mass, diagonal) in &kappas {
            assert!(mass < diagonal, "{kappas:?}");
        }
        // measured: at the stretched state S is indefinite — eigenvalues of
        // both signs against either definite Ŝ (the symmetric displacement
        // block there is not positive definite) — so no definite Ŝ is
        // spectrally equivalent to it: why the deformed states need 3–5× the
        // reference state's iterations (docs/notes/iterative.md, iter2)
        for &(lo, hi) in &deformed {
            assert!(lo < 0.0 && hi > 0.0, "{deformed:?}");
        }
        assert!(kappas[1].1 < 1.25 * kappas[0].1, "{kappas:?}");
    }

    /// −S, dense (n_p × n_p).
    fn exact_schur(
        pattern: &SymbolicSparseColMat<FactorIndex>,
        values: &[f64],
        layout: &Layout,
    ) -> nalgebra::DMatrix<f64> {
        let (nu, np) = (layout.u_free.len(), layout.p_free.len());
        let n = pattern.nrows();
        let mut local = vec![0usize; n];
        layout
            .u_free
            .iter()
            .enumerate()
            .for_each(|(i, &f)| local[f] = i);
        layout
            .p_free
            .iter()
            .enumerate()
            .for_each(|(i, &f)| local[f] = i);
        let mut a = faer::Mat::<f64>::zeros(nu, nu);
        let mut kup = faer::Mat::<f64>::zeros(nu, np);
        let mut kpp = nalgebra::DMatrix::<f64>::zeros(np, np);
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        for c in 0..n {
            for k in column(cp, c) {
                let r = ri[k] as usize;
                let (lr, lc) = (local[r], local[c]);
                match (layout.is_pressure[r], layout.is_pressure[c]) {
                    (false, false) => a[(lr, lc)] += 0.5 * values[k],
                    (false, true) => kup[(lr, lc)] = values[k],
                    (true, true) => kpp[(lr, lc)] = values[k],
                    (true, false) => {}
                }
            }
        }
        for i in 0..nu {
            for j in 0..i {
                let m = a[(i, j)] + a[(j, i)];
                a[(i, j)] = m;
                a[(j, i)] = m;
            }
            a[(i, i)] *= 2.0;
        }
        use faer::prelude::Solve;
        let x = a.as_ref().partial_piv_lu().solve(&kup);
        let prod = kup.transpose() * &x;
        nalgebra::DMatrix::from_fn(np, np, |i, j| prod[(i, j)] - kpp[(i, j)])
    }

    /// −Ŝ, dense.
    fn dense_approximation(blocks: &Blocks, mass: &Csr) -> nalgebra::DMatrix<f64> {
        let np = blocks.schur.len();
        let mut m = nalgebra::DMatrix::<f64>::zeros(np, np);
        match blocks.kind {
            SchurApproximation::Diagonal => (0..np).for_each(|i| m[(i, i)] = -blocks.schur[i]),
            SchurApproximation::PressureMass => {
                for i in 0..np {
                    for k in mass.rp[i]..mass.rp[i + 1] {
                        let j = mass.ci[k] as usize;
                        m[(i, j)] = blocks.w_half[i] * mass.v[k] * blocks.w_half[j];
                    }
                }
            }
        }
        m
    }

    /// The smallest and largest λ of S x = λ Ŝ x (both given negated, Ŝ SPD).
    fn generalised_range(
        s: &nalgebra::DMatrix<f64>,
        approx: &nalgebra::DMatrix<f64>,
    ) -> (f64, f64) {
        let e = approx.clone().symmetric_eigen();
        let inv_half = &e.eigenvectors
            * nalgebra::DMatrix::from_diagonal(&e.eigenvalues.map(|l| 1.0 / l.sqrt()))
            * e.eigenvectors.transpose();
        let c = &inv_half * s * &inv_half;
        let c = 0.5 * (&c + c.transpose());
        let l = c.symmetric_eigen().eigenvalues;
        (l.min(), l.max())
    }

    /// A hierarchy kept from the reference tangent still solves the tangent
    /// of a deformed state (the converged, stretched block) to the direct
    /// solution, but slowly — so the policy marks it stale — and the
    /// hierarchy refreshed on the kept aggregates converges as fast as a
    /// fresh one (measured at 12 × 3 × 3: kept 583, refreshed 149, fresh 156
    /// iterations to 1e-10).
    #[test]
    fn a_kept_or_refreshed_hierarchy_solves_a_later_newton_system() {
        let mut s = block([12, 3, 3]);
        let (values0, b, is_pressure) = reference_system(&s);
        let sol = s.solve(&Default::default()).unwrap();
        let level = Level {
            load: 1.0,
            activation: 0.0,
        };
        let sys = s.assemble(&sol.x, &sol.p, level, true, true, None).unwrap();
        let direct = s.linear.solve(&sys.values, &b).unwrap();
        let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let pattern = &narrow(&s);
        let mut it =
            IterativeSolver::new(IterativeOptions::default(), geometry(&s)).with_augmentation(None);
        it.solve(pattern, &values0, &b, &is_pressure, 1e-12)
            .unwrap();
        let mut runs = Vec::new();
        for reuse in [Reuse::Keep, Reuse::Refresh] {
            let (x, stats) = it
                .attempt(pattern, &sys.values, &b, 1e-10, reuse)
                .unwrap()
                .unwrap();
            let diff = x
                .iter()
                .zip(&direct)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(diff <= 1e-8 * scale, "{reuse:?}: {diff:e} of {scale:e}");
            let stale = it.kept.as_ref().unwrap().stale;
            runs.push((reuse, stats.gmres_iterations, stale));
        }
        let mut fresh =
            IterativeSolver::new(IterativeOptions::default(), geometry(&s)).with_augmentation(None);
        let (_, stats) = fresh
            .solve(pattern, &sys.values, &b, &is_pressure, 1e-12)
            .unwrap();
        eprintln!(
            "(reuse, iterations, stale after): {runs:?}, fresh: {}",
            stats.gmres_iterations
        );
        assert!(
            runs[0].2,
            "the slowed kept hierarchy is marked stale: {runs:?}"
        );
        assert!(!runs[1].2, "the refreshed one is not: {runs:?}");
        assert!(
            runs[1].1 as f64 <= 1.2 * stats.gmres_iterations as f64 + 5.0,
            "{runs:?}, fresh {}",
            stats.gmres_iterations
        );
    }

    /// The pressure mass matrix of one box element 4 × 1 × 1 mm (Q2
    /// displacements, Q1 pressure, 3 × 3 × 3 Gauss points) against the closed
    /// form: the trilinear element mass is the tensor product of the 1-D
    /// linear ones, (h/6) [[2, 1], [1, 2]] per axis, so its eigenvalues are
    /// V/216 · {27, 9, 9, 9, 3, 3, 3, 1}; the entries of a 2-element mesh sum
    /// to its volume (the constants are reproduced).
    #[test]
    fn the_pressure_mass_matrix_is_the_trilinear_element_mass() {
        let s = block([1, 1, 1]);
        let n = s.pattern.n_free;
        let is_pressure = crate::solver::pressure_flags(&s.pattern, s.spaces.n_u);
        let p_free: Vec<usize> = (0..n).filter(|&i| is_pressure[i]).collect();
        assert_eq!(p_free.len(), 8, "every pressure of the element is free");
        let m = mass_block(&geometry(&s).pressure_mass, &p_free, n);
        let dense = nalgebra::DMatrix::from_fn(8, 8, |i, j| {
            (m.rp[i]..m.rp[i + 1])
                .find(|&k| m.ci[k] as usize == j)
                .map_or(0.0, |k| m.v[k])
        });
        let mut eig: Vec<f64> = dense
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .copied()
            .collect();
        eig.sort_by(f64::total_cmp);
        let volume = 4.0;
        let expected = [1.0, 3.0, 3.0, 3.0, 9.0, 9.0, 9.0, 27.0].map(|k| k * volume / 216.0);
        for (got, want) in eig.iter().zip(expected) {
            assert!(
                (got - want).abs() <= 1e-12 * volume,
                "{eig:?} against {expected:?}"
            );
        }
        let s2 = block([2, 1, 1]);
        let total: f64 = geometry(&s2).pressure_mass.iter().map(|t| t.2).sum();
        assert!((total - volume).abs() <= 1e-12 * volume, "{total}");
    }
}
