//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996) for
//! the displacement block of the u–p tangent, with the six rigid-body modes as
//! its near-nullspace, Chebyshev smoothing and a dense LU on the coarsest level.
//!
//! Written here, not taken from a crate: none of the Rust crates seen offers
//! smoothed aggregation with a user near-nullspace that is well kept and light —
//! `kryst` 4.3 (MIT, one maintainer, 125 k lines) maps its "GAMG agg" onto
//! classical HMIS coarsening with extended interpolation, and adding it
//! re-resolved faer's features and recompiled faer's dependencies here;
//! `scirs2-sparse` brings the whole scirs2 core; faer 0.24 has Krylov-free
//! matrix-free traits but no multigrid. The algorithm is the textbook one
//! (PyAMG's `smoothed_aggregation_solver` defaults: symmetric strength θ = 0.08
//! on node blocks, standard aggregation, tentative prolongator by local QR of
//! the near-nullspace, one Jacobi smoothing step of the prolongator with
//! ω = 4/(3ρ(D⁻¹A)), Chebyshev relaxation on [ρ/30, 1.1ρ]).

use rayon::prelude::*;

/// A compressed sparse row matrix (u32 column indices: half the memory of
/// usize, and the tangent's pattern is limited to u32 positions already).
#[derive(Clone, Debug)]
pub(crate) struct Csr {
    pub n_cols: usize,
    pub rp: Vec<usize>,
    pub ci: Vec<u32>,
    pub v: Vec<f64>,
}

impl Csr {
    pub fn n_rows(&self) -> usize {
        self.rp.len() - 1
    }

    /// y = A x, rows in parallel.
    pub fn mul(&self, x: &[f64]) -> Vec<f64> {
        (0..self.n_rows())
            .into_par_iter()
            .with_min_len(256)
            .map(|i| {
                let mut s = 0.0;
                for k in self.rp[i]..self.rp[i + 1] {
                    s += self.v[k] * x[self.ci[k] as usize];
                }
                s
            })
            .collect()
    }

    /// y = Aᵀ x without forming Aᵀ: eight fixed row chunks in parallel,
    /// each scattering into its own accumulator, summed in chunk order (the
    /// same sums in the same order on any thread count). The restriction
    /// Pᵀ is applied this way so the hierarchy does not hold R = Pᵀ, as
    /// large as P (a third of the hierarchy's bytes at 58 k unknowns).
    pub fn mul_transpose(&self, x: &[f64]) -> Vec<f64> {
        const CHUNKS: usize = 8;
        let m = self.n_rows();
        let chunk = m.div_ceil(CHUNKS).max(1);
        let parts: Vec<Vec<f64>> = (0..m.div_ceil(chunk))
            .into_par_iter()
            .map(|c| {
                let mut y = vec![0.0; self.n_cols];
                for i in c * chunk..((c + 1) * chunk).min(m) {
                    for k in self.rp[i]..self.rp[i + 1] {
                        y[self.ci[k] as usize] += self.v[k] * x[i];
                    }
                }
                y
            })
            .collect();
        let mut y = vec![0.0; self.n_cols];
        for part in parts {
            y.iter_mut().zip(part).for_each(|(a, b)| *a += b);
        }
        y
    }

    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n_rows())
            .map(|i| {
                (self.rp[i]..self.rp[i + 1])
                    .find(|&k| self.ci[k] as usize == i)
                    .map_or(0.0, |k| self.v[k])
            })
            .collect()
    }

    pub fn transpose(&self) -> Csr {
        let n = self.n_rows();
        let mut count = vec![0usize; self.n_cols + 1];
        for &c in &self.ci {
            count[c as usize + 1] += 1;
        }
        for j in 0..self.n_cols {
            count[j + 1] += count[j];
        }
        let rp = count.clone();
        let mut next = count;
        let mut ci = vec![0u32; self.ci.len()];
        let mut v = vec![0.0; self.v.len()];
        for i in 0..n {
            for k in self.rp[i]..self.rp[i + 1] {
                let c = self.ci[k] as usize;
                ci[next[c]] = i as u32;
                v[next[c]] = self.v[k];
                next[c] += 1;
            }
        }
        Csr {
            n_cols: n,
            rp,
            ci,
            v,
        }
    }

    /// self + other (same shape, rows sorted by column in both).
    pub fn add(&self, other: &Csr) -> Csr {
        let rows: Vec<Vec<(u32, f64)>> = (0..self.n_rows())
            .into_par_iter()
            .map(|i| {
                let (mut a, mut b) = (self.rp[i], other.rp[i]);
                let (ae, be) = (self.rp[i + 1], other.rp[i + 1]);
                let mut row = Vec::with_capacity(ae - a + be - b);
                while a < ae || b < be {
                    let ca = if a < ae { self.ci[a] } else { u32::MAX };
                    let cb = if b < be { other.ci[b] } else { u32::MAX };
                    if ca == cb {
                        row.push((ca, self.v[a] + other.v[b]));
                        (a, b) = (a + 1, b + 1);
                    } else if ca < cb {
                        row.push((ca, self.v[a]));
                        a += 1;
                    } else {
                        row.push((cb, other.v[b]));
                        b += 1;
                    }
                }
                row
            })
            .collect();
        from_rows(rows, self.n_cols)
    }

    /// self · other (Gustavson's row-by-row product), rows in parallel
    /// chunks, each chunk with its own dense marker over the result's columns.
    pub fn matmul(&self, other: &Csr) -> Csr {
        let m = self.n_rows();
        let chunk = m.div_ceil(64).max(1);
        let rows: Vec<Vec<(u32, f64)>> = (0..m.div_ceil(chunk))
            .into_par_iter()
            .flat_map_iter(|c| {
                let mut marker = vec![u32::MAX; other.n_cols];
                (c * chunk..((c + 1) * chunk).min(m))
                    .map(|i| {
                        let mut row = sparse_row_product(self, i, other, &mut marker);
                        row.sort_unstable_by_key(|e| e.0);
                        row
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        from_rows(rows, other.n_cols)
    }
}

/// A positive semidefinite Gram term G = K W Kᵀ (K: n × m sparse with m ≪ n,
/// W = diag(`weight`) ≥ 0) added to the finest operator and held only as its
/// factor: formed, G reaches two element rings further than A and has 5–7.5×
/// A's entries on Q2/Q1 meshes (docs/notes/iterative.md, iter17), while K and
/// the coarse product Kᵀ P are of A's and P's size or less.
#[derive(Clone, Copy)]
pub(crate) struct Gram<'a> {
    pub k: &'a Csr,
    pub weight: &'a [f64],
}

impl Gram<'_> {
    /// y += K W Kᵀ x.
    pub fn add_to(&self, x: &[f64], y: &mut [f64]) {
        let mut t = self.k.mul_transpose(x);
        t.iter_mut().zip(self.weight).for_each(|(t, w)| *t *= w);
        y.iter_mut().zip(self.k.mul(&t)).for_each(|(y, k)| *y += k);
    }

    /// diag G: G_ii = Σ_j K_ij² w_j.
    fn diagonal(&self) -> Vec<f64> {
        let k = self.k;
        (0..k.n_rows())
            .map(|i| {
                (k.rp[i]..k.rp[i + 1])
                    .map(|e| k.v[e] * k.v[e] * self.weight[k.ci[e] as usize])
                    .sum()
            })
            .collect()
    }

    /// Pᵀ G P = Cᵀ W C with C = Kᵀ P (m × n_c: the small product), so the
    /// Gram term enters the coarse level exactly without G being formed.
    fn coarse(&self, p: &Csr) -> Csr {
        let c = self.k.transpose().matmul(p);
        self.weighted_gram_of(&c)
    }

    /// G itself (for a one-level hierarchy's dense LU and the tests).
    pub fn formed(&self) -> Csr {
        self.weighted_gram_of(&self.k.transpose())
    }

    /// Cᵀ W C for C with one row per column of K.
    fn weighted_gram_of(&self, c: &Csr) -> Csr {
        let mut wc = c.clone();
        for (j, w) in self.weight.iter().enumerate() {
            wc.v[wc.rp[j]..wc.rp[j + 1]]
                .iter_mut()
                .for_each(|x| *x *= w);
        }
        c.transpose().matmul(&wc)
    }
}

/// One level of the hierarchy: its operator, the prolongator to it from the
/// next coarser level (its transpose applied by [`Csr::mul_transpose`]), and
/// the smoother's data.
struct Level {
    a: Csr,
    inv_diag: Vec<f64>,
    /// Estimate of ρ(D⁻¹A).
    rho: f64,
    p: Csr,
    /// The tentative prolongator (kept so that [`Amg::refresh`] can redo the
    /// smoothing and the Galerkin product for new values on the same aggregates).
    t: Csr,
}

/// The multigrid hierarchy; [`Amg::vcycle`] applies one V(2,2)-cycle.
pub(crate) struct Amg {
    levels: Vec<Level>,
    coarse: faer::linalg::solvers::PartialPivLu<f64>,
    coarse_n: usize,
    /// Whether level 0 still holds its operator ([`Amg::release_finest`]).
    finest_held: bool,
    /// Whether the finest operator is A + G ([`Amg::with_gram`]): level 0
    /// then holds A only, and cycles must come through [`Amg::vcycle_with`].
    finest_has_gram: bool,
    options: AmgOptions,
    /// Unknowns per level, finest first (diagnostics).
    pub sizes: Vec<usize>,
    /// The coarsest operator (its dense LU is what the cycles use).
    #[cfg(test)]
    coarsest: Csr,
}

/// The finest level's near-nullspace and node structure.
pub(crate) struct NearNullspace {
    /// Node of each unknown.
    pub node: Vec<u32>,
    /// Number of nodes.
    pub n_nodes: usize,
    /// Row-major n × k basis.
    pub basis: Vec<f64>,
    /// Vectors in the basis (6 for rigid-body modes).
    pub k: usize,
}

/// Controls of the hierarchy: PyAMG's defaults unless a study varies them
/// (the rate study of docs/notes/iterative.md, iter3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct AmgOptions {
    /// Strength threshold θ of [`strength`].
    pub strength_theta: f64,
    /// Degree of the Chebyshev smoother (matrix products per sweep).
    pub chebyshev_degree: usize,
}

impl Default for AmgOptions {
    fn default() -> Self {
        AmgOptions {
            strength_theta: STRENGTH_THETA,
            chebyshev_degree: CHEBYSHEV_DEGREE,
        }
    }
}

const STRENGTH_THETA: f64 = 0.08;
const COARSEST: usize = 1500;
const MAX_LEVELS: usize = 12;
const CHEBYSHEV_DEGREE: usize = 3;

impl Amg {
    /// Builds the hierarchy of the symmetric positive (semi)definite `a`.
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn new(a: Csr, nns: NearNullspace) -> Result<Amg, String> {
        Amg::with_options(a, nns, AmgOptions::default())
    }

    /// [`Amg::new`] with `options`.
    pub fn with_options(a: Csr, nns: NearNullspace, options: AmgOptions) -> Result<Amg, String> {
        Amg::with_gram(a, None, nns, options)
    }

    /// The hierarchy of A + G, `gram` = G held as its factor ([`Gram`]),
    /// without forming A + G: the finest level's strength, aggregation and
    /// smoothed prolongator P₀ come from `a` alone, its smoother's diagonal
    /// and ρ from A + G, and the first coarse operator is the exact Galerkin
    /// product P₀ᵀ A P₀ + P₀ᵀ G P₀ ([`Gram::coarse`]); the caller applies
    /// A + G at the finest level ([`Amg::vcycle_with`]). `None`: the
    /// hierarchy of `a`, as [`Amg::with_options`].
    pub fn with_gram(
        a: Csr,
        gram: Option<Gram>,
        mut nns: NearNullspace,
        options: AmgOptions,
    ) -> Result<Amg, String> {
        let mut levels = Vec::new();
        let mut a = a;
        let mut sizes = vec![a.n_rows()];
        while a.n_rows() > COARSEST && levels.len() + 1 < MAX_LEVELS {
            let aggregates = aggregate(&a, &nns, options.strength_theta);
            let (t, coarse_nns) = tentative(&nns, &aggregates);
            if t.n_cols as f64 > 0.8 * a.n_rows() as f64 {
                break; // coarsening stalled
            }
            let finest_gram = if levels.is_empty() { gram } else { None };
            let (level, ac) = Level::new(a, finest_gram, t)?;
            sizes.push(ac.n_rows());
            levels.push(level);
            a = ac;
            nns = coarse_nns;
        }
        Ok(Amg::finish_with_gram(levels, a, gram, sizes, options))
    }

    /// [`Amg::finish`] for the operator A + G: a one-level hierarchy's dense
    /// LU needs A + G itself (formed: small below [`COARSEST`]); otherwise the
    /// finest level holds A only ([`Amg::finest_has_gram`]).
    fn finish_with_gram(
        levels: Vec<Level>,
        a: Csr,
        gram: Option<Gram>,
        sizes: Vec<usize>,
        options: AmgOptions,
    ) -> Amg {
        let one_level = levels.is_empty();
        let a = match gram {
            Some(g) if one_level => a.add(&g.formed()),
            _ => a,
        };
        let mut amg = Amg::finish(levels, a, sizes, options);
        amg.finest_has_gram = gram.is_some() && !one_level;
        amg
    }

    /// The hierarchy of `a` (same pattern as the operator this one was built
    /// for, new values) on this hierarchy's aggregates and tentative
    /// prolongators: only the smoothed prolongators, the Galerkin products and
    /// the coarsest factor are redone — the strength graph, the aggregation and
    /// the local QRs (which depend only weakly on the values along a Newton
    /// solve) are kept (PyAMG's "reuse the aggregation" for a sequence of
    /// related matrices). With `gram` the operator is A + G ([`Amg::with_gram`]).
    pub fn refresh(&self, a: Csr, gram: Option<Gram>) -> Result<Amg, String> {
        let mut levels = Vec::with_capacity(self.levels.len());
        let mut a = a;
        let mut sizes = vec![a.n_rows()];
        for old in &self.levels {
            let finest_gram = if levels.is_empty() { gram } else { None };
            let (level, ac) = Level::new(a, finest_gram, old.t.clone())?;
            sizes.push(ac.n_rows());
            levels.push(level);
            a = ac;
        }
        Ok(Amg::finish_with_gram(levels, a, gram, sizes, self.options))
    }

    /// Bytes held by the hierarchy (operators, prolongators, tentatives and
    /// the coarsest dense factor; R = Pᵀ is not held), for the notes'
    /// per-unknown figures.
    pub fn bytes(&self) -> usize {
        self.bytes_by_part().iter().map(|(_, b)| b).sum()
    }

    /// [`Amg::bytes`] by part, finest level first: ("A0", …), ("P0", …),
    /// ("T0", …), … and ("coarse LU", …) (the smoother's diagonals go with
    /// their level's A).
    pub fn bytes_by_part(&self) -> Vec<(String, usize)> {
        let csr = |m: &Csr| m.rp.len() * 8 + m.ci.len() * 4 + m.v.len() * 8;
        let mut parts = Vec::new();
        for (l, lv) in self.levels.iter().enumerate() {
            parts.push((format!("A{l}"), csr(&lv.a) + lv.inv_diag.len() * 8));
            parts.push((format!("P{l}"), csr(&lv.p)));
            parts.push((format!("T{l}"), csr(&lv.t)));
        }
        parts.push(("coarse LU".into(), self.coarse_n * self.coarse_n * 8));
        parts
    }

    fn finish(levels: Vec<Level>, a: Csr, sizes: Vec<usize>, options: AmgOptions) -> Amg {
        let n = a.n_rows();
        let mut dense = faer::Mat::<f64>::zeros(n, n);
        for i in 0..n {
            for k in a.rp[i]..a.rp[i + 1] {
                dense[(i, a.ci[k] as usize)] = a.v[k];
            }
        }
        let coarse = dense.as_ref().partial_piv_lu();
        Amg {
            levels,
            coarse,
            coarse_n: n,
            finest_held: true,
            finest_has_gram: false,
            options,
            sizes,
            #[cfg(test)]
            coarsest: a,
        }
    }

    /// One V-cycle from a zero initial guess: an approximation of A⁻¹ b,
    /// a fixed symmetric linear operator (same smoother before and after).
    /// Needs the finest operator held ([`Amg::release_finest`] not called).
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn vcycle(&self, b: &[f64]) -> Vec<f64> {
        assert!(self.finest_held, "the finest operator was released");
        assert!(!self.finest_has_gram, "the finest level holds A, not A + G");
        self.cycle(0, b, &|x: &[f64]| self.levels[0].a.mul(x))
    }

    /// [`Amg::vcycle`] with the finest level's products y = A x taken by
    /// `fine` instead of the held copy: the caller applies A through the
    /// tangent's own values, so the hierarchy need not keep the finest
    /// operator (the largest single item of it: ≈ 2 kB per unknown for Q2
    /// displacements).
    pub fn vcycle_with(&self, b: &[f64], fine: &(dyn Fn(&[f64]) -> Vec<f64> + Sync)) -> Vec<f64> {
        self.cycle(0, b, fine)
    }

    /// Re-estimates the finest level's ρ(D⁻¹A) for the operator `fine`
    /// applies: a kept hierarchy smooths a later tangent, and a Chebyshev
    /// interval that does not cover the new spectrum amplifies its top
    /// (measured: a reference-state hierarchy on the stretched 12 × 3 × 3
    /// block stalled at 2.7e-2 after 1 000 iterations without this).
    pub fn retune_finest(&mut self, fine: &dyn Fn(&[f64]) -> Vec<f64>) {
        if let Some(l0) = self.levels.first_mut() {
            l0.rho = spectral_radius_of(fine, &l0.inv_diag);
        }
    }

    /// Drops the finest level's operator once the hierarchy is built (its
    /// diagonal, ρ, prolongators and coarser levels stay); later cycles must
    /// come through [`Amg::vcycle_with`].
    pub fn release_finest(mut self) -> Amg {
        if let Some(l0) = self.levels.first_mut() {
            l0.a = Csr {
                n_cols: 0,
                rp: vec![0],
                ci: Vec::new(),
                v: Vec::new(),
            };
            self.finest_held = false;
        }
        self
    }

    /// The operator of level `l` (the coarsest's too), for the tests.
    #[cfg(test)]
    pub fn operator(&self, l: usize) -> &Csr {
        self.levels.get(l).map_or(&self.coarsest, |lv| &lv.a)
    }

    /// The finest level's smoother data (D⁻¹'s entries, the ρ(D⁻¹A)
    /// estimate), for the tests.
    #[cfg(test)]
    pub fn finest_smoother(&self) -> (&[f64], f64) {
        (&self.levels[0].inv_diag, self.levels[0].rho)
    }

    /// The prolongator from level `l + 1` to level `l`, for the tests.
    #[cfg(test)]
    pub fn prolongator(&self, l: usize) -> &Csr {
        &self.levels[l].p
    }

    /// This hierarchy with `a` held as its finest operator (the tests
    /// compare the cycle of a formed A + G with [`Amg::vcycle_with`]'s).
    #[cfg(test)]
    pub fn with_finest(mut self, a: Csr) -> Amg {
        self.levels[0].a = a;
        self.finest_held = true;
        self.finest_has_gram = false;
        self
    }

    fn cycle(&self, l: usize, b: &[f64], fine: &(dyn Fn(&[f64]) -> Vec<f64> + Sync)) -> Vec<f64> {
        if l == self.levels.len() {
            use faer::prelude::Solve;
            let rhs = faer::Col::<f64>::from_fn(self.coarse_n, |i| b[i]);
            let x = self.coarse.solve(&rhs);
            return (0..self.coarse_n).map(|i| x[i]).collect();
        }
        let lv = &self.levels[l];
        let own = |x: &[f64]| lv.a.mul(x);
        let op: &dyn Fn(&[f64]) -> Vec<f64> = if l == 0 { fine } else { &own };
        let mut x = vec![0.0; b.len()];
        chebyshev(lv, op, self.options.chebyshev_degree, b, &mut x);
        let ax = op(&x);
        let res: Vec<f64> = b.iter().zip(&ax).map(|(bi, ai)| bi - ai).collect();
        let ec = self.cycle(l + 1, &lv.p.mul_transpose(&res), fine);
        for (xi, e) in x.iter_mut().zip(lv.p.mul(&ec)) {
            *xi += e;
        }
        chebyshev(lv, op, self.options.chebyshev_degree, b, &mut x);
        x
    }
}

impl Level {
    /// The level of operator `a` with tentative prolongator `t`, and the next
    /// coarser operator Pᵀ A P.
    /// With `gram` G the level's operator is A + G: P smoothed with A and
    /// A + G's diagonal D_γ (ω from ρ(D_γ⁻¹A)), the smoother's diagonal and ρ
    /// from A + G, and the coarse operator Pᵀ A P + Pᵀ G P (the Galerkin
    /// product of A + G, exactly). Only diag(A + G) need be positive: a
    /// stretched state's geometric stiffness can make some A_ii ≤ 0 where
    /// G_ii > 0 lifts it, and the formed A_γ's hierarchy took that.
    fn new(a: Csr, gram: Option<Gram>, t: Csr) -> Result<(Level, Csr), String> {
        let inv_diag = match gram {
            None => inverse_diagonal(&a)?,
            Some(g) => {
                let diag = a.diagonal().into_iter().zip(g.diagonal());
                positive_inverse(
                    diag.map(|(d, e)| d + e).collect(),
                    "the augmented displacement block A + K_up Γ K_upᵀ",
                )?
            }
        };
        let rho_a = spectral_radius(&a, &inv_diag);
        let p = smooth_prolongator(&a, &inv_diag, rho_a, &t);
        // R = Pᵀ only while the Galerkin product needs its rows
        let ac = galerkin(&p.transpose(), &a, &p);
        let (rho, ac) = match gram {
            None => (rho_a, ac),
            Some(g) => {
                let op = |x: &[f64]| {
                    let mut y = a.mul(x);
                    g.add_to(x, &mut y);
                    y
                };
                (spectral_radius_of(&op, &inv_diag), ac.add(&g.coarse(&p)))
            }
        };
        let level = Level {
            a,
            inv_diag,
            rho,
            p,
            t,
        };
        Ok((level, ac))
    }
}

/// R A P row by row (each coarse row i: the sparse row (R A)_i, then times P),
/// rows in parallel chunks with their own dense markers: the product A P —
/// for smoothed aggregation the largest intermediate, n × (about 150) entries —
/// is never held whole, only one row of R A per thread.
fn galerkin(r: &Csr, a: &Csr, p: &Csr) -> Csr {
    let m = r.n_rows();
    let (n, nc) = (a.n_cols, p.n_cols);
    let chunk = m.div_ceil(64).max(1);
    let rows: Vec<Vec<(u32, f64)>> = (0..m.div_ceil(chunk))
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut mark_fine = vec![u32::MAX; n];
            let mut mark_coarse = vec![u32::MAX; nc];
            let mut out = Vec::new();
            for i in c * chunk..((c + 1) * chunk).min(m) {
                let ra = sparse_row_product(r, i, a, &mut mark_fine);
                let mut row: Vec<(u32, f64)> = Vec::new();
                for &(j, x) in &ra {
                    for kk in p.rp[j as usize]..p.rp[j as usize + 1] {
                        let col = p.ci[kk];
                        let slot = &mut mark_coarse[col as usize];
                        if *slot == u32::MAX {
                            *slot = row.len() as u32;
                            row.push((col, x * p.v[kk]));
                        } else {
                            row[*slot as usize].1 += x * p.v[kk];
                        }
                    }
                }
                for &(col, _) in &row {
                    mark_coarse[col as usize] = u32::MAX;
                }
                row.sort_unstable_by_key(|e| e.0);
                out.push(row);
            }
            out
        })
        .collect();
    from_rows(rows, nc)
}

/// Row `i` of `left · right` (unsorted), with `marker` (all `u32::MAX` on
/// entry and on return) over the result's columns.
fn sparse_row_product(left: &Csr, i: usize, right: &Csr, marker: &mut [u32]) -> Vec<(u32, f64)> {
    let mut row: Vec<(u32, f64)> = Vec::new();
    for k in left.rp[i]..left.rp[i + 1] {
        let (j, x) = (left.ci[k] as usize, left.v[k]);
        for kk in right.rp[j]..right.rp[j + 1] {
            let col = right.ci[kk];
            let slot = &mut marker[col as usize];
            if *slot == u32::MAX {
                *slot = row.len() as u32;
                row.push((col, x * right.v[kk]));
            } else {
                row[*slot as usize].1 += x * right.v[kk];
            }
        }
    }
    for &(col, _) in &row {
        marker[col as usize] = u32::MAX;
    }
    row
}

/// A CSR matrix from its rows (each sorted by column).
fn from_rows(rows: Vec<Vec<(u32, f64)>>, n_cols: usize) -> Csr {
    let mut rp = Vec::with_capacity(rows.len() + 1);
    rp.push(0);
    let nnz: usize = rows.iter().map(Vec::len).sum();
    let (mut ci, mut v) = (Vec::with_capacity(nnz), Vec::with_capacity(nnz));
    for row in rows {
        for (c, x) in row {
            ci.push(c);
            v.push(x);
        }
        rp.push(ci.len());
    }
    Csr { n_cols, rp, ci, v }
}

fn inverse_diagonal(a: &Csr) -> Result<Vec<f64>, String> {
    positive_inverse(a.diagonal(), "the displacement block")
}

/// 1/d for each entry of `diagonal`, the diagonal of `what`; an error names
/// the first entry that is not positive.
fn positive_inverse(diagonal: Vec<f64>, what: &str) -> Result<Vec<f64>, String> {
    diagonal
        .into_iter()
        .enumerate()
        .map(|(i, d)| {
            if d > 0.0 && d.is_finite() {
                Ok(1.0 / d)
            } else {
                Err(format!(
                    "diagonal entry {i} of {what} is {d}, not positive (the AMG's \
                     smoother divides by it)"
                ))
            }
        })
        .collect()
}

/// ρ(D⁻¹A) by 15 power iterations from a fixed start (deterministic),
/// 5 % added as PyAMG does for a lower estimate's safety.
pub(crate) fn spectral_radius(a: &Csr, inv_diag: &[f64]) -> f64 {
    spectral_radius_of(&|x: &[f64]| a.mul(x), inv_diag)
}

/// [`spectral_radius`] of the operator `a` applies.
fn spectral_radius_of(a: &dyn Fn(&[f64]) -> Vec<f64>, inv_diag: &[f64]) -> f64 {
    let n = inv_diag.len();
    let mut x: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.618).sin() + 1.1).collect();
    let mut lambda = 1.0;
    for _ in 0..15 {
        let nx = x.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        x.iter_mut().for_each(|v| *v /= nx);
        let y: Vec<f64> = a(&x).iter().zip(inv_diag).map(|(v, d)| v * d).collect();
        lambda = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        x = y;
    }
    1.05 * lambda
}

/// Chebyshev relaxation of degree `degree` on D⁻¹A over
/// [1.1ρ/30, 1.1ρ] (Saad, Iterative Methods, Alg. 12.1), updating `x`;
/// `a` applies the level's operator.
fn chebyshev(lv: &Level, a: &dyn Fn(&[f64]) -> Vec<f64>, degree: usize, b: &[f64], x: &mut [f64]) {
    let hi = 1.1 * lv.rho;
    let lo = hi / 30.0;
    let (theta, delta) = (0.5 * (hi + lo), 0.5 * (hi - lo));
    let sigma = theta / delta;
    let mut rho = 1.0 / sigma;
    let ax = a(x);
    let mut r: Vec<f64> = (0..b.len())
        .map(|i| (b[i] - ax[i]) * lv.inv_diag[i])
        .collect();
    let mut d: Vec<f64> = r.iter().map(|v| v / theta).collect();
    for k in 0..degree {
        x.iter_mut().zip(&d).for_each(|(xi, di)| *xi += di);
        if k + 1 == degree {
            break;
        }
        let ad = a(&d);
        r.iter_mut()
            .zip(&ad)
            .zip(&lv.inv_diag)
            .for_each(|((ri, a), w)| *ri -= a * w);
        let rho_new = 1.0 / (2.0 * sigma - rho);
        d.iter_mut()
            .zip(&r)
            .for_each(|(di, ri)| *di = rho_new * rho * *di + 2.0 * rho_new / delta * ri);
        rho = rho_new;
    }
}

/// Strong node neighbours: ‖A_IJ‖_F ≥ θ √(‖A_II‖_F ‖A_JJ‖_F).
fn strength(a: &Csr, nns: &NearNullspace, theta: f64) -> Vec<Vec<u32>> {
    let mut dofs = vec![Vec::new(); nns.n_nodes];
    for (i, &nd) in nns.node.iter().enumerate() {
        dofs[nd as usize].push(i);
    }
    let block = |nd: usize, marker: &mut Vec<f64>, touched: &mut Vec<u32>| {
        for &i in &dofs[nd] {
            for k in a.rp[i]..a.rp[i + 1] {
                let j = nns.node[a.ci[k] as usize];
                if marker[j as usize] == 0.0 {
                    touched.push(j);
                }
                marker[j as usize] += a.v[k] * a.v[k] + f64::MIN_POSITIVE;
            }
        }
    };
    let self_norm: Vec<f64> = (0..nns.n_nodes)
        .into_par_iter()
        .map(|nd| {
            dofs[nd]
                .iter()
                .flat_map(|&i| a.rp[i]..a.rp[i + 1])
                .filter(|&k| nns.node[a.ci[k] as usize] as usize == nd)
                .map(|k| a.v[k] * a.v[k])
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    (0..nns.n_nodes)
        .into_par_iter()
        .map_init(
            || (vec![0.0; nns.n_nodes], Vec::new()),
            |(marker, touched), nd| {
                block(nd, marker, touched);
                let mut strong = Vec::new();
                for &j in touched.iter() {
                    let s = marker[j as usize].sqrt();
                    if j as usize != nd
                        && s >= theta * (self_norm[nd] * self_norm[j as usize]).sqrt()
                    {
                        strong.push(j);
                    }
                    marker[j as usize] = 0.0;
                }
                touched.clear();
                strong.sort_unstable();
                strong
            },
        )
        .collect()
}

/// Standard aggregation (Vaněk et al. 1996, phases 1–3) on the strong node
/// graph: the aggregate of each node (`u32::MAX` never remains).
fn aggregate(a: &Csr, nns: &NearNullspace, theta: f64) -> Vec<u32> {
    let strong = strength(a, nns, theta);
    let n = nns.n_nodes;
    let mut agg = vec![u32::MAX; n];
    let mut count = 0u32;
    // phase 1: a node whose strong neighbours are all free seeds an aggregate
    for i in 0..n {
        if agg[i] == u32::MAX && strong[i].iter().all(|&j| agg[j as usize] == u32::MAX) {
            agg[i] = count;
            for &j in &strong[i] {
                agg[j as usize] = count;
            }
            count += 1;
        }
    }
    // phase 2: the rest join a neighbouring aggregate of phase 1
    let phase1 = agg.clone();
    for i in 0..n {
        if agg[i] == u32::MAX
            && let Some(&j) = strong[i].iter().find(|&&j| phase1[j as usize] != u32::MAX)
        {
            agg[i] = phase1[j as usize];
        }
    }
    // phase 3: what is left forms aggregates with its free neighbours
    for i in 0..n {
        if agg[i] == u32::MAX {
            agg[i] = count;
            for &j in &strong[i] {
                if agg[j as usize] == u32::MAX {
                    agg[j as usize] = count;
                }
            }
            count += 1;
        }
    }
    agg
}

/// The tentative prolongator: on each aggregate, the near-nullspace's rows
/// orthonormalised (modified Gram–Schmidt, twice), B_agg = Q R; Q is the
/// prolongator's block, R the coarse near-nullspace (Vaněk et al. 1996 §3).
fn tentative(nns: &NearNullspace, agg_of_node: &[u32]) -> (Csr, NearNullspace) {
    let n = nns.node.len();
    let k = nns.k;
    let n_agg = agg_of_node
        .iter()
        .map(|&a| a as usize + 1)
        .max()
        .unwrap_or(0);
    let mut members = vec![Vec::new(); n_agg];
    for (i, &nd) in nns.node.iter().enumerate() {
        members[agg_of_node[nd as usize] as usize].push(i);
    }
    let mut rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    let mut coarse_node = Vec::new();
    let mut coarse_basis = Vec::new();
    let mut nc = 0u32;
    for (ag, dofs) in members.iter().enumerate() {
        let m = dofs.len();
        let mut q: Vec<Vec<f64>> = Vec::new();
        let mut r: Vec<Vec<f64>> = Vec::new();
        for c in 0..k {
            let mut w: Vec<f64> = dofs.iter().map(|&i| nns.basis[i * k + c]).collect();
            let norm0 = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut coef = vec![0.0; q.len()];
            for _ in 0..2 {
                for (j, qj) in q.iter().enumerate() {
                    let d: f64 = qj.iter().zip(&w).map(|(a, b)| a * b).sum();
                    coef[j] += d;
                    w.iter_mut().zip(qj).for_each(|(wi, qi)| *wi -= d * qi);
                }
            }
            for (j, cj) in coef.iter().enumerate() {
                r[j][c] = *cj;
            }
            let nw = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            if q.len() < m && nw > 1e-10 * norm0.max(1e-300) {
                w.iter_mut().for_each(|x| *x /= nw);
                q.push(w);
                let mut row = vec![0.0; k];
                row[c] = nw;
                r.push(row);
            }
        }
        for (j, qj) in q.iter().enumerate() {
            for (t, &i) in dofs.iter().enumerate() {
                rows[i].push((nc + j as u32, qj[t]));
            }
            coarse_node.push(ag as u32);
            coarse_basis.extend_from_slice(&r[j]);
        }
        nc += q.len() as u32;
    }
    let mut rp = vec![0usize];
    let (mut ci, mut v) = (Vec::new(), Vec::new());
    for row in rows {
        for (c, x) in row {
            ci.push(c);
            v.push(x);
        }
        rp.push(ci.len());
    }
    (
        Csr {
            n_cols: nc as usize,
            rp,
            ci,
            v,
        },
        NearNullspace {
            node: coarse_node,
            n_nodes: n_agg,
            basis: coarse_basis,
            k,
        },
    )
}

/// P = (I − ω D⁻¹A) T with ω = 4/(3ρ(D⁻¹A)).
fn smooth_prolongator(a: &Csr, inv_diag: &[f64], rho: f64, t: &Csr) -> Csr {
    let omega = 4.0 / (3.0 * rho);
    let mut at = a.matmul(t);
    for i in 0..at.n_rows() {
        let s = -omega * inv_diag[i];
        at.v[at.rp[i]..at.rp[i + 1]]
            .iter_mut()
            .for_each(|x| *x *= s);
    }
    // add T (same rows; merge the sorted rows)
    let mut rp = vec![0usize];
    let (mut ci, mut v) = (Vec::new(), Vec::new());
    for i in 0..at.n_rows() {
        let (mut ka, ea) = (at.rp[i], at.rp[i + 1]);
        let (mut kt, et) = (t.rp[i], t.rp[i + 1]);
        let mut trow: Vec<(u32, f64)> = (kt..et).map(|k| (t.ci[k], t.v[k])).collect();
        trow.sort_unstable_by_key(|e| e.0);
        kt = 0;
        let et2 = trow.len();
        let _ = et;
        while ka < ea || kt < et2 {
            let ca = if ka < ea { at.ci[ka] } else { u32::MAX };
            let ct = if kt < et2 { trow[kt].0 } else { u32::MAX };
            if ca == ct {
                ci.push(ca);
                v.push(at.v[ka] + trow[kt].1);
                ka += 1;
                kt += 1;
            } else if ca < ct {
                ci.push(ca);
                v.push(at.v[ka]);
                ka += 1;
            } else {
                ci.push(ct);
                v.push(trow[kt].1);
                kt += 1;
            }
        }
        rp.push(ci.len());
    }
    Csr {
        n_cols: t.n_cols,
        rp,
        ci,
        v,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Aᵀ x applied by scattering equals the product with the formed
    /// transpose (to rounding: the sums are associated differently), and
    /// the row-by-row Galerkin product equals R (A P) formed in two steps.
    #[test]
    fn the_transposed_product_and_the_row_galerkin_product_match_the_formed_ones() {
        // a 50 × 7 prolongator-like matrix and a 50 × 50 sparse symmetric one
        let entry = |i: usize, j: usize| ((i * 31 + j * 17) as f64 * 0.37).sin();
        let csr = |n_rows: usize, n_cols: usize, keep: &dyn Fn(usize, usize) -> bool| {
            let mut rp = vec![0];
            let (mut ci, mut v) = (Vec::new(), Vec::new());
            for i in 0..n_rows {
                for j in (0..n_cols).filter(|&j| keep(i, j)) {
                    ci.push(j as u32);
                    v.push(entry(i.min(j), i.max(j)));
                }
                rp.push(ci.len());
            }
            Csr { n_cols, rp, ci, v }
        };
        let p = csr(50, 7, &|i, j| (i / 8).abs_diff(j) <= 1);
        let a = csr(50, 50, &|i, j| i.abs_diff(j) <= 3);
        let x: Vec<f64> = (0..50).map(|i| (i as f64 * 0.9).cos()).collect();
        let formed = p.transpose().mul(&x);
        for (s, f) in p.mul_transpose(&x).iter().zip(&formed) {
            assert!((s - f).abs() <= 1e-14 * (1.0 + f.abs()), "{s} against {f}");
        }
        let two_step = p.transpose().matmul(&a.matmul(&p));
        let rows = galerkin(&p.transpose(), &a, &p);
        assert_eq!(
            (rows.rp.clone(), rows.ci.clone()),
            (two_step.rp, two_step.ci)
        );
        for (s, f) in rows.v.iter().zip(&two_step.v) {
            assert!((s - f).abs() <= 1e-13 * (1.0 + f.abs()), "{s} against {f}");
        }
    }

    /// The 1-D Laplacian with one diagonal entry made negative (A_ii = −0.5)
    /// and a Gram term G = k w kᵀ (k = e_i, w = 3) that lifts it
    /// (diag(A + G)_i = 2.5, A + G diagonally dominant): A alone is refused,
    /// naming the entry, while the hierarchy of A + G is built, its finest
    /// smoother's diagonal is 1/diag(A + G), and its V-cycle (A + G applied
    /// through G's factor) converges as a stationary iteration.
    #[test]
    fn the_gram_hierarchy_needs_only_a_positive_diagonal_of_a_plus_g() {
        let (n, bad) = (2000usize, 700usize);
        let mut rp = vec![0];
        let (mut ci, mut v) = (Vec::new(), Vec::new());
        for i in 0..n {
            for j in i.saturating_sub(1)..(i + 2).min(n) {
                ci.push(j as u32);
                v.push(match (i == j, i == bad) {
                    (true, true) => -0.5,
                    (true, false) => 2.0,
                    _ => -1.0,
                });
            }
            rp.push(ci.len());
        }
        let a = Csr {
            n_cols: n,
            rp,
            ci,
            v,
        };
        let k = Csr {
            n_cols: 1,
            rp: (0..=n).map(|i| usize::from(i > bad)).collect(),
            ci: vec![0],
            v: vec![1.0],
        };
        let weight = [3.0];
        let gram = Gram {
            k: &k,
            weight: &weight,
        };
        let nns = || NearNullspace {
            node: (0..n as u32).collect(),
            n_nodes: n,
            basis: vec![1.0; n],
            k: 1,
        };
        let err = Amg::new(a.clone(), nns())
            .err()
            .expect("A alone has A_ii < 0");
        assert!(err.contains(&format!("entry {bad} ")), "{err}");
        let amg = Amg::with_gram(a.clone(), Some(gram), nns(), AmgOptions::default()).unwrap();
        assert!(amg.sizes.len() >= 2, "{:?}", amg.sizes);
        let (inv_diag, _) = amg.finest_smoother();
        assert_eq!(inv_diag[bad], 1.0 / 2.5);
        let fine = |x: &[f64]| {
            let mut y = a.mul(x);
            gram.add_to(x, &mut y);
            y
        };
        let b: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.37).sin()).collect();
        let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let (mut x, mut res) = (vec![0.0; n], b.clone());
        for _ in 0..10 {
            let e = amg.vcycle_with(&res, &fine);
            x.iter_mut().zip(&e).for_each(|(xi, ei)| *xi += ei);
            res = b.iter().zip(fine(&x)).map(|(bi, ai)| bi - ai).collect();
        }
        let rate = (norm(&res) / norm(&b)).powf(0.1);
        assert!(rate < 0.7, "{rate}");
    }

    /// The 1-D Laplacian (one unknown per node, constants as the
    /// near-nullspace): one V-cycle reduces the residual by a factor that does not grow with
    /// the size (4 times the unknowns, one more level).
    #[test]
    fn a_vcycle_converges_on_a_laplacian_at_a_rate_independent_of_size() {
        let mut rates = Vec::new();
        for n in [8000usize, 32000] {
            let mut rp = vec![0];
            let (mut ci, mut v) = (Vec::new(), Vec::new());
            for i in 0..n {
                if i > 0 {
                    ci.push(i as u32 - 1);
                    v.push(-1.0);
                }
                ci.push(i as u32);
                v.push(2.0);
                if i + 1 < n {
                    ci.push(i as u32 + 1);
                    v.push(-1.0);
                }
                rp.push(ci.len());
            }
            let a = Csr {
                n_cols: n,
                rp,
                ci,
                v,
            };
            let nns = NearNullspace {
                node: (0..n as u32).collect(),
                n_nodes: n,
                basis: vec![1.0; n],
                k: 1,
            };
            let amg = Amg::new(a.clone(), nns).unwrap();
            assert!(amg.sizes.len() >= 3, "{:?}", amg.sizes);
            // stationary iteration x ← x + M⁻¹(b − A x)
            let b: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.37).sin()).collect();
            let mut x = vec![0.0; n];
            let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
            let mut res = b.clone();
            let r0 = norm(&res);
            for _ in 0..10 {
                let e = amg.vcycle(&res);
                x.iter_mut().zip(&e).for_each(|(xi, ei)| *xi += ei);
                let ax = a.mul(&x);
                res = b.iter().zip(&ax).map(|(bi, ai)| bi - ai).collect();
            }
            rates.push((norm(&res) / r0).powf(0.1));
        }
        // V(2,2) with degree-2 Chebyshev: about 0.6 per cycle at both sizes
        assert!(rates.iter().all(|&r| r < 0.7), "{rates:?}");
        assert!((rates[1] - rates[0]).abs() < 0.05, "{rates:?}");
    }
}
