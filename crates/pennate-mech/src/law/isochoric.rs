//! The isochoric (decoupled) form of any law: W(Ē) with the volume-free strain
//! `Ē = (J^(−2/3) C − I)/2` instead of E.
//!
//! In the continuum with J = 1 the two give the same motion (they differ by a
//! multiple of C⁻¹, which the pressure absorbs); discretely, where J = 1 holds
//! only weakly, the plain form can soften and localise (Land problem 2 stalls
//! with it, in pennate and in FEniCSx alike). Derivatives by automatic
//! differentiation through Ē.

use num_dual::DualNum;

use super::{
    Dual6, EnergyEval, HyperDual6, Law, LawDerivatives, ParameterError, ParameterId, PoleViolation,
    derivatives_by_ad, gradient_by_ad,
};

/// `Ē = (J^(−2/3) C − I)/2` from `E` (components 11 22 33 12 13 23 as
/// tensor components), for any dual number type; `J = √det C`.
pub fn isochoric_strain<D: DualNum<Primitive = f64> + Copy>(e: &[D; 6]) -> [D; 6] {
    let one = D::one();
    let two = D::from(2.0);
    let (c11, c22, c33) = (e[0] * two + one, e[1] * two + one, e[2] * two + one);
    let (c12, c13, c23) = (e[3] * two, e[4] * two, e[5] * two);
    let det = c11 * (c22 * c33 - c23 * c23) - c12 * (c12 * c33 - c23 * c13)
        + c13 * (c12 * c23 - c22 * c13);
    let s = det.powf(-1.0 / 3.0);
    let half = D::from(0.5);
    [
        (s * c11 - one) * half,
        (s * c22 - one) * half,
        (s * c33 - one) * half,
        s * c12 * half,
        s * c13 * half,
        s * c23 * half,
    ]
}

/// A law evaluated on Ē: it has the inner law's name, parameters and rules.
///
/// ```
/// use pennate_mech::law::{Isochoric, Law, NeoHookean};
/// let law = Isochoric::new(Box::new(NeoHookean { c1: 0.01 }));
/// assert!(law.is_isochoric() && law.name() == "neo-hookean");
/// ```
#[derive(Clone, Debug)]
pub struct Isochoric {
    inner: Box<dyn Law>,
}

impl Isochoric {
    /// Wraps `inner`.
    pub fn new(inner: Box<dyn Law>) -> Isochoric {
        Isochoric { inner }
    }

    /// The wrapped law.
    pub fn inner(&self) -> &dyn Law {
        self.inner.as_ref()
    }
}

impl EnergyEval for Isochoric {
    fn energy_f64(&self, e: &[f64; 6]) -> f64 {
        self.inner.energy_f64(&isochoric_strain(e))
    }
    fn energy_hyperdual(&self, e: &[HyperDual6; 6]) -> HyperDual6 {
        self.inner.energy_hyperdual(&isochoric_strain(e))
    }
    fn energy_dual(&self, e: &[Dual6; 6]) -> Dual6 {
        self.inner.energy_dual(&isochoric_strain(e))
    }
    fn clone_law(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}

impl Law for Isochoric {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn parameter_names(&self) -> &[&'static str] {
        self.inner.parameter_names()
    }
    fn parameter_id(&self, name: &str) -> Option<ParameterId> {
        self.inner.parameter_id(name)
    }
    fn parameter(&self, id: ParameterId) -> f64 {
        self.inner.parameter(id)
    }
    fn set_parameter(&mut self, id: ParameterId, value: f64) {
        self.inner.set_parameter(id, value);
    }
    fn validate(&self) -> Result<(), ParameterError> {
        self.inner.validate()
    }
    fn is_isochoric(&self) -> bool {
        true
    }
    /// The inner law's poles, on Ē.
    fn check_strain(&self, e: &[f64; 6]) -> Result<(), PoleViolation> {
        self.inner.check_strain(&isochoric_strain(e))
    }
    fn derivatives(&self, e: &[f64; 6]) -> Result<LawDerivatives, PoleViolation> {
        let ebar = isochoric_strain(e);
        if ebar.iter().any(|v| !v.is_finite()) {
            // det C ≤ 0 (inverted): the solver rejects the state before this
            // (det F ≤ 0); NaN is caught as non-finite
            return Ok(LawDerivatives {
                energy: f64::NAN,
                gradient: [f64::NAN; 6],
                hessian: [[f64::NAN; 6]; 6],
            });
        }
        // the inner law's own guard (pole-zero poles) on Ē
        self.inner.check_strain(&ebar)?;
        Ok(derivatives_by_ad(self, e))
    }
    /// By first-order dual numbers (the residual's share; 7 numbers per
    /// operation against the hyper-dual's 43).
    fn gradient(&self, e: &[f64; 6]) -> Result<[f64; 6], PoleViolation> {
        let ebar = isochoric_strain(e);
        if ebar.iter().any(|v| !v.is_finite()) {
            return Ok([f64::NAN; 6]);
        }
        self.inner.check_strain(&ebar)?;
        Ok(gradient_by_ad(self, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::{Guccione, PoleZero};

    /// The residual's gradient (first-order duals) is the tangent's
    /// (hyper-duals) to round-off, for a smooth and a pole law.
    #[test]
    fn gradient_by_first_order_duals_matches_the_hyper_dual_one() {
        let laws: [Box<dyn Law>; 2] = [
            Box::new(Guccione {
                c: 0.01,
                bf: 8.0,
                bt: 2.0,
                bfs: 4.0,
            }),
            Box::new(PoleZero::preset("rabbit").unwrap()),
        ];
        let strains = [
            [0.01, -0.02, 0.005, 0.003, -0.004, 0.002],
            [0.05, -0.03, -0.015, 0.01, 0.02, -0.01],
        ];
        for inner in laws {
            let law = Isochoric::new(inner);
            for e in &strains {
                let g = law.gradient(e).unwrap();
                let d = law.derivatives(e).unwrap().gradient;
                let scale = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(scale > 0.0);
                for k in 0..6 {
                    assert!(
                        (g[k] - d[k]).abs() <= 1e-13 * scale,
                        "{}: {g:?} vs {d:?}",
                        law.name()
                    );
                }
            }
        }
    }
}
