//! Aitken's dynamic relaxation of the Uzawa multiplier update.
//!
//! The augmented Lagrangian's update λ ← ⟨λ − ε g(λ)⟩ is a fixed-point
//! iteration λ ← U(λ). About a fixed active set it is linear: with A the
//! compliance that maps contact pressure to gap (positive semi-definite),
//! the error contracts by (I + ε A)⁻¹ per update, so modes the body resists
//! stiffly — here the incompressible ones — contract slowly and uniformly
//! (the contracted spindle's gap falls by ≈ 0.35 per update,
//! docs/notes/contact.md, seventh session). Aitken's Δ² rule in the vector
//! form of Irons & Tuck (1969, "A version of the Aitken accelerator for
//! computer iteration", Int. J. Numer. Meth. Eng. 1, 275–277), as Küttler &
//! Wall (2008, "Fixed-point fluid–structure interaction solvers with dynamic
//! relaxation", Comput. Mech. 43, 61–72, eq. 44) use it for the same kind of
//! fixed point, relaxes each update by a factor ω_k taken from the last two
//! update residuals r = U(λ) − λ:
//!
//!   ω_k = −ω_{k−1} ⟨r_{k−1}, r_k − r_{k−1}⟩ / |r_k − r_{k−1}|²,
//!   λ_{k+1} = ⟨λ_k + ω_k r_k⟩,
//!
//! which for one dominant mode of contraction ρ gives ω = 1/(1 − ρ) and
//! removes that mode in one update (exact for a scalar linear map: the
//! tests). The bracket keeps the multipliers ≥ 0 (the projection of
//! Uzawa's update). The first update of an increment is the plain one
//! (ω = 1). The relaxation changes only how the multipliers approach the
//! fixed point, not the fixed point or its test (every pressed point's gap
//! within the pair's tolerance after a converged Newton pass), so the
//! solution meets the same tolerances as plain Uzawa.

/// Bounds on ω: below 1 the rule under-relaxes an update that overshot
/// (an alternating residual, e.g. a point leaving and re-entering
/// contact); above 1 it extrapolates a slowly contracting one. A mode
/// contracting by ρ needs ω = 1/(1 − ρ): 10 covers ρ ≤ 0.9; past it (or
/// a residual that grew, giving ω < 0) the secant estimate is not to be
/// trusted that far.
const OMEGA_MIN: f64 = 0.1;
const OMEGA_MAX: f64 = 10.0;

/// The relaxation's state within one load increment.
#[derive(Clone, Debug)]
pub(crate) struct Aitken {
    /// The last update's residual r = U(λ) − λ, flattened pair after pair.
    previous: Option<Vec<f64>>,
    /// The last update's factor.
    omega: f64,
}

impl Default for Aitken {
    fn default() -> Aitken {
        Aitken {
            previous: None,
            omega: 1.0,
        }
    }
}

impl Aitken {
    /// The relaxed multipliers from `before` (λ_k) and the plain update
    /// `plain` (U(λ_k)), both pair after pair of the same sizes.
    pub(crate) fn relax(&mut self, before: &[Vec<f64>], plain: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        let residual: Vec<f64> = before
            .iter()
            .zip(&plain)
            .flat_map(|(b, u)| b.iter().zip(u).map(|(b, u)| u - b))
            .collect();
        if residual.iter().all(|&r| r == 0.0) {
            // no rigid pair was updated: nothing to relax, and a zero
            // residual would make the next secant factor 0 — start afresh
            *self = Aitken::default();
            return before.to_vec();
        }
        if let Some(prev) = &self.previous
            && prev.len() == residual.len()
        {
            let (mut num, mut den) = (0.0, 0.0);
            for (p, r) in prev.iter().zip(&residual) {
                let d = r - p;
                num += p * d;
                den += d * d;
            }
            if den > 0.0 && num.is_finite() && den.is_finite() {
                self.omega = (-self.omega * num / den).clamp(OMEGA_MIN, OMEGA_MAX);
            }
        }
        let omega = self.omega;
        let mut r = residual.iter();
        let relaxed = before
            .iter()
            .map(|b| {
                b.iter()
                    .map(|&l| (l + omega * r.next().copied().unwrap_or(0.0)).max(0.0))
                    .collect()
            })
            .collect();
        self.previous = Some(residual);
        relaxed
    }

    /// The factor the last update used.
    #[cfg(test)]
    pub(crate) fn omega(&self) -> f64 {
        self.omega
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For a scalar linear map λ ← a λ + b (0 < a < 1, fixed point
    /// b / (1 − a)), the second relaxed update lands on the fixed point
    /// exactly (ω = 1/(1 − a)), where plain iteration is still off by a².
    #[test]
    fn a_scalar_linear_fixed_point_is_reached_at_the_second_update() {
        let (a, b) = (0.35, 2.0);
        let fixed = b / (1.0 - a);
        let mut relax = Aitken::default();
        let mut l = vec![vec![0.0]];
        for _ in 0..2 {
            let plain = vec![vec![a * l[0][0] + b]];
            l = relax.relax(&l, plain);
        }
        assert!((l[0][0] - fixed).abs() < 1e-12 * fixed, "{l:?}");
        assert!((relax.omega() - 1.0 / (1.0 - a)).abs() < 1e-12);
    }

    /// A linear map of two decoupled modes contracting by 0.35 and 0.05
    /// (the plain update's slow and fast modes): the relaxed error after
    /// five updates is far below the plain one's 0.35⁵ ≈ 5e-3.
    #[test]
    fn two_modes_converge_faster_than_plain_uzawa() {
        let rates = [0.35, 0.05];
        let fixed = [3.0, 1.0];
        let map = |l: &[f64]| -> Vec<f64> {
            (0..2)
                .map(|i| fixed[i] + rates[i] * (l[i] - fixed[i]))
                .collect()
        };
        let mut relax = Aitken::default();
        let mut l = vec![vec![0.0, 0.0]];
        let mut plain = vec![0.0, 0.0];
        for _ in 0..5 {
            let u = map(&l[0]);
            l = relax.relax(&l, vec![u]);
            plain = map(&plain);
        }
        let err = |v: &[f64]| ((v[0] - fixed[0]).powi(2) + (v[1] - fixed[1]).powi(2)).sqrt();
        assert!(err(&plain) > 1e-2, "{plain:?}");
        assert!(err(&l[0]) < 1e-2 * err(&plain), "{:?} vs {plain:?}", l[0]);
    }

    /// An update that changed nothing (every pair within tolerance) starts
    /// the relaxation afresh: the next update is the plain one (ω = 1), not
    /// one scaled by a factor computed against a zero residual.
    #[test]
    fn a_zero_residual_restarts_the_relaxation() {
        let mut relax = Aitken::default();
        let l = relax.relax(&[vec![1.0]], vec![vec![2.0]]);
        let l = relax.relax(&l, vec![l[0].clone()]);
        assert_eq!(l, vec![vec![2.0]]);
        let l = relax.relax(&l, vec![vec![3.0]]);
        assert_eq!(relax.omega(), 1.0);
        assert_eq!(l, vec![vec![3.0]]);
    }

    /// The multipliers stay ≥ 0 however far ω extrapolates.
    #[test]
    fn the_relaxed_multipliers_are_never_negative() {
        let mut relax = Aitken::default();
        let l = relax.relax(&[vec![1.0, 1.0]], vec![vec![0.5, 0.9]]);
        let l2 = relax.relax(&l, vec![vec![0.0, 0.85]]);
        assert!(l2[0].iter().all(|&v| v >= 0.0), "{l2:?}");
    }
}
