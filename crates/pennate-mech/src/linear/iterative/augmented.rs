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
//! geometric stiffness), so A_γ is closer to definite and the AMG meant for
//! it. By the Sherman–Morrison–Woodbury identity the new Schur complement
//! (K_pp = 0) is S_γ⁻¹ = S⁻¹ − Γ, approximated by Ŝ⁻¹ − Γ with the pressure
//! mass Ŝ of [`super::Blocks`]. W = −diag Ŝ (mm³/MPa, the pressure Schur
//! diagonal): then K_up W⁻¹ K_pu is of A's size (entries of K_up ~ h², of
//! W ~ h³/μ) and γ is dimensionless. The Gram term is built with K_upᵀ for
//! K_pu (the symmetric part, as the AMG's A is).

use super::{Blocks, FactorIndex, Layout, SymbolicSparseColMat, column};
use crate::linear::amg::Csr;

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

    /// A_γ = A + K_up Γ K_upᵀ (the AMG's operator; A's rows are sorted).
    pub(super) fn augment_block(&self, a: &Csr, k_up: &Csr) -> Csr {
        let mut kw = k_up.clone();
        kw.v.iter_mut()
            .zip(&kw.ci)
            .for_each(|(v, &c)| *v *= self.weight[c as usize]);
        a.add(&kw.matmul(&k_up.transpose()))
    }

    /// y += K_up Γ K_upᵀ x (the finest level's extra term, applied
    /// without holding A_γ).
    pub(super) fn add_gram(&self, k_up: &Csr, x: &[f64], y: &mut [f64]) {
        let mut t = k_up.mul_transpose(x);
        t.iter_mut().zip(&self.weight).for_each(|(t, w)| *t *= w);
        y.iter_mut().zip(k_up.mul(&t)).for_each(|(y, k)| *y += k);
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
    use super::super::{DofGeometry, IterativeOptions, IterativeSolver};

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
