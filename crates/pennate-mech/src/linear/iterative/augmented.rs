//! The augmented-Lagrangian variant of the block preconditioner (Benzi &
//! Olshanskii 2006, *An augmented Lagrangian-based approach to the Oseen
//! problem*, SIAM J. Sci. Comput. 28(6), 2095–2113; for Stokes-like saddle
//! points with a pressure-mass Schur approximation).
//!
//! The tangent K = [A K_up; K_pu K_pp] is multiplied from the left by
//! T = [I K_up Γ; 0 I], Γ = γ W⁻¹ diagonal, which adds Γ-weighted pressure
//! rows to the displacement rows: T K x = T b has K's solution, and its
//! displacement block A_γ = A + K_up Γ K_pu is A plus a positive
//! semidefinite term that penalises the volumetric displacements — where the
//! stretched incompressible block's indefiniteness lies (the pressure's
//! geometric stiffness), so A_γ is closer to definite and suits the AMG
//! better; the AMG is A_γ's hierarchy built on A with the Gram term held as
//! its factor ([`Gram`]: the formed A_γ has 5–7.5× A's entries), never
//! A_γ formed. By the Sherman–Morrison–Woodbury
//! identity the new Schur complement (K_pp = 0) is S_γ⁻¹ = S⁻¹ − Γ,
//! approximated by Ŝ⁻¹ − Γ with the pressure mass Ŝ of [`super::Blocks`].
//! W = −diag Ŝ (mm³/MPa, the pressure Schur diagonal): then K_up W⁻¹ K_pu
//! is of A's size (entries of K_up ~ h², of W ~ h³/μ) and γ is
//! dimensionless. The Gram term is built with K_upᵀ for K_pu (the symmetric
//! part, as the AMG's A is).

use super::{Blocks, FactorIndex, Layout, SymbolicSparseColMat, column};
use crate::linear::amg::{Csr, Gram};

/// The augmentation's weights and the pressure block it needs.
pub(super) struct Augmentation {
    /// Γ_ii = γ / w_i, per pressure of the block numbering.
    weight: Vec<f64>,
    /// K_pp in the pressure block's numbering (rows: pressures).
    k_pp: Csr,
}

impl Augmentation {
    /// The augmentation of weight `gamma` for the system of `values`.
    pub(super) fn new(
        gamma: f64,
        pattern: &SymbolicSparseColMat<FactorIndex>,
        values: &[f64],
        layout: &Layout,
        blocks: &Blocks,
    ) -> Augmentation {
        let weight = blocks.schur.iter().map(|s| gamma / -s).collect();
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        let mut rp = vec![0usize];
        let (mut ci, mut v) = (Vec::new(), Vec::new());
        for &c in &layout.p_free {
            // row c of K is column c of the symmetric pattern
            for k in column(cp, c) {
                let r = ri[k] as usize;
                if layout.is_pressure[r] {
                    ci.push(layout.local[r]);
                    v.push(values[layout.transpose[k] as usize]);
                }
            }
            rp.push(ci.len());
        }
        let k_pp = Csr {
            n_cols: layout.p_free.len(),
            rp,
            ci,
            v,
        };
        Augmentation { weight, k_pp }
    }

    /// A_γ = A + K_up Γ K_upᵀ formed (A's rows are sorted): the tests' and
    /// the rate study's reference; the solver never forms it ([`Self::gram`]).
    #[cfg(test)]
    pub(super) fn augment_block(&self, a: &Csr, k_up: &Csr) -> Csr {
        let mut kw = k_up.clone();
        kw.v.iter_mut()
            .zip(&kw.ci)
            .for_each(|(v, &c)| *v *= self.weight[c as usize]);
        a.add(&kw.matmul(&k_up.transpose()))
    }

    /// The Gram term K_up Γ K_upᵀ held as its factor: the AMG builds on
    /// A + it without forming it, and the finest level applies it.
    pub(super) fn gram<'a>(&'a self, k_up: &'a Csr) -> Gram<'a> {
        Gram {
            k: k_up,
            weight: &self.weight,
        }
    }

    /// y += K_up Γ K_upᵀ x (the finest level's extra term, applied
    /// without holding A_γ).
    pub(super) fn add_gram(&self, k_up: &Csr, x: &[f64], y: &mut [f64]) {
        self.gram(k_up).add_to(x, y);
    }

    /// y ← T y: y_u += K_up Γ y_p (free numbering).
    pub(super) fn apply_t(&self, k_up: &Csr, layout: &Layout, y: &mut [f64]) {
        let yp: Vec<f64> = layout
            .p_free
            .iter()
            .zip(&self.weight)
            .map(|(&f, w)| w * y[f])
            .collect();
        for (&f, k) in layout.u_free.iter().zip(k_up.mul(&yp)) {
            y[f] += k;
        }
    }

    /// z_p = Ŝ_γ⁻¹ v_p from z_p = Ŝ⁻¹ v_p: z_p −= Γ v_p.
    pub(super) fn correct_schur(&self, vp: &[f64], zp: &mut [f64]) {
        zp.iter_mut()
            .zip(vp)
            .zip(&self.weight)
            .for_each(|((z, v), w)| *z -= w * v);
    }

    /// The augmented upper block K_up' = K_up + K_up Γ K_pp: kz += K_up Γ
    /// K_pp z_p (nothing when K_pp is empty, the incompressible case).
    pub(super) fn add_upper(&self, k_up: &Csr, zp: &[f64], kz: &mut [f64]) {
        if self.k_pp.v.iter().all(|v| *v == 0.0) {
            return;
        }
        let mut t = self.k_pp.mul(zp);
        t.iter_mut().zip(&self.weight).for_each(|(t, w)| *t *= w);
        kz.iter_mut().zip(k_up.mul(&t)).for_each(|(z, k)| *z += k);
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{StretchedSystem, narrow, stretched_system};
    use super::super::{
        Blocks, DofGeometry, IterativeOptions, IterativeSolver, Layout, Reuse, SchurApproximation,
        fine_product, rigid_body_modes,
    };
    use super::Augmentation;
    use crate::linear::amg::{Amg, AmgOptions, Csr, spectral_radius};

    /// `m` as a dense row-major matrix (the comparisons below are small).
    fn dense(m: &Csr) -> Vec<f64> {
        let mut d = vec![0.0; m.n_rows() * m.n_cols];
        for i in 0..m.n_rows() {
            for k in m.rp[i]..m.rp[i + 1] {
                d[i * m.n_cols + m.ci[k] as usize] += m.v[k];
            }
        }
        d
    }

    fn max_abs(v: &[f64]) -> f64 {
        v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// At the stretched 12 × 3 × 3 neo-Hookean block (γ = 1), the hierarchy
    /// built on A with the Gram term K_up Γ K_upᵀ held as its factor
    /// ([`Amg::with_gram`]) against the formed A_γ = A + K_up Γ K_upᵀ:
    /// (1) its first coarse operator P₀ᵀ A P₀ + (K_upᵀP₀)ᵀ Γ (K_upᵀP₀) is the
    /// Galerkin product P₀ᵀ A_γ P₀ of the formed matrix (same P₀) to
    /// round-off (1e-12 of its largest entry); (2) its finest smoother is
    /// A_γ's: D⁻¹ = 1/diag(A_γ) to 1e-14 relative, and ρ is the estimate
    /// [`spectral_radius`] makes on the formed A_γ (same fixed start vector,
    /// so it differs only by the products' summation order: 1e-12
    /// relative); (3) its V-cycle with the finest products from the
    /// preconditioner's own [`fine_product`] (A through the tangent's
    /// values plus the Gram term) is the V-cycle of the same hierarchy
    /// holding the formed A_γ at the finest level, to 1e-12 of the result.
    #[test]
    fn the_gram_coarse_operator_is_the_formed_galerkin_product_and_the_finest_smoother_sees_a_plus_g()
     {
        let st = stretched_system([12, 3, 3]);
        let pattern = narrow(&st.s);
        // the rate study's DOF geometry of the same stretched system
        let geometry = || super::super::rate::geometry(&st.s);
        let layout = Layout::new(&pattern, &st.is_pressure, &geometry()).unwrap();
        let mut blocks = Blocks::new(
            &pattern,
            &st.values,
            &layout,
            SchurApproximation::PressureMass,
            Reuse::Build,
        )
        .unwrap();
        let a = blocks.a.take().unwrap();
        let al = Augmentation::new(1.0, &pattern, &st.values, &layout, &blocks);
        let gram = al.gram(&blocks.k_up);
        let formed = al.augment_block(&a, &blocks.k_up);
        let build = || {
            let nns = rigid_body_modes(&layout, &geometry());
            Amg::with_gram(a.clone(), Some(gram), nns, AmgOptions::default()).unwrap()
        };
        let amg = build();
        assert!(amg.sizes.len() >= 2, "levels {:?}", amg.sizes);
        // (1) the coarse operator
        let p0 = amg.prolongator(0);
        let galerkin = p0.transpose().matmul(&formed.matmul(p0));
        let (want, got) = (dense(&galerkin), dense(amg.operator(1)));
        let scale = max_abs(&want);
        let diff: Vec<f64> = want.iter().zip(&got).map(|(w, g)| w - g).collect();
        assert!(
            max_abs(&diff) <= 1e-12 * scale,
            "{:e} of {scale:e}",
            max_abs(&diff)
        );
        // (2) the finest smoother
        let (inv_diag, rho) = amg.finest_smoother();
        let want_inv: Vec<f64> = formed.diagonal().iter().map(|d| 1.0 / d).collect();
        for (i, (got, want)) in inv_diag.iter().zip(&want_inv).enumerate() {
            assert!(
                (got - want).abs() <= 1e-14 * want.abs(),
                "{i}: {got} against {want}"
            );
        }
        let want_rho = spectral_radius(&formed, &want_inv);
        assert!(
            (rho - want_rho).abs() <= 1e-12 * want_rho,
            "ρ {rho} against {want_rho}"
        );
        // (3) the preconditioner's action
        let fine = |x: &[f64]| fine_product(&pattern, &st.values, &layout, &blocks, Some(&al), x);
        let b: Vec<f64> = (0..a.n_rows()).map(|i| (i as f64 * 0.413).cos()).collect();
        let unformed = amg.vcycle_with(&b, &fine);
        let reference = build().with_finest(formed.clone()).vcycle(&b);
        let scale = max_abs(&reference);
        let diff: Vec<f64> = unformed
            .iter()
            .zip(&reference)
            .map(|(u, r)| u - r)
            .collect();
        assert!(
            max_abs(&diff) <= 1e-12 * scale,
            "{:e} of {scale:e}",
            max_abs(&diff)
        );
        // the formed block has far more entries than A: what is not stored
        eprintln!(
            "levels {:?}; A {} entries, formed A_γ {}, A₁ {}; ρ {rho} against {want_rho}",
            amg.sizes,
            a.v.len(),
            formed.v.len(),
            amg.operator(1).v.len()
        );
    }

    /// At the converged, stretched 12 × 3 × 3 neo-Hookean block (3 435
    /// unknowns, two AMG levels) the augmented solve (γ = 1 and 10) gives
    /// the plain iterative solve's solution and the direct one's: the true
    /// residual ‖b − K x‖/‖b‖ is below 1e-10 (T's residual is not the one
    /// asked) and the solutions agree to 1e-8 of the largest entry.
    #[test]
    fn the_augmented_solve_gives_the_unaugmented_solution() {
        let StretchedSystem {
            s,
            values,
            b,
            direct,
            is_pressure,
        } = stretched_system([12, 3, 3]);
        let n = s.pattern.n_free;
        let pattern = narrow(&s);
        let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut counts = Vec::new();
        for gamma in [None, Some(1.0), Some(10.0)] {
            let geometry =
                DofGeometry::new(&s.spaces.elements, &s.pattern.free, n, s.reference.values());
            let mut it = IterativeSolver::new(IterativeOptions::default(), geometry)
                .with_augmentation(gamma);
            let (x, stats) = it
                .solve(&pattern, &values, &b, &is_pressure, 1e-12)
                .unwrap();
            let diff = x
                .iter()
                .zip(&direct)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(stats.relative_residual <= 1e-10, "γ {gamma:?}: {stats:?}");
            assert!(diff <= 1e-8 * scale, "γ {gamma:?}: {diff:e} of {scale:e}");
            counts.push((gamma, stats.gmres_iterations, diff / scale));
        }
        eprintln!("(γ, FGMRES iterations, difference from direct / max): {counts:?}");
    }
}
