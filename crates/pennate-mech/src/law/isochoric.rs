//! The isochoric (decoupled) form of any law: W(Ē) with the volume-free strain
//! `Ē = (J^(−2/3) C − I)/2` instead of E.
//!
//! In the continuum with J = 1 the two give the same motion (they differ by a
//! multiple of C⁻¹, which the pressure absorbs); discretely, where J = 1 holds
//! only weakly, the plain form can soften and localise (Land problem 2 stalls
//! with it, in pennate and in FEniCSx alike). Derivatives by the chain rule
//! through Ē, written by hand (`chain_rule`) on the inner law's own
//! derivatives; the hyper-dual automatic differentiation of the composite,
//! which they replace (the saving measured on the Land problem 2 solve at
//! 16×12×4: docs/notes/mech.md, issue 17 ninth session), stays as the tests'
//! reference.

use num_dual::DualNum;

use super::{
    Dual6, EnergyEval, HyperDual6, Law, LawDerivatives, ParameterError, ParameterId, PoleViolation,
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
        // the inner law's own guard (pole-zero poles) is in its derivatives
        let inner = self.inner.derivatives(&ebar)?;
        let map = ScaleDerivatives::at(e);
        Ok(LawDerivatives {
            energy: inner.energy,
            gradient: map.gradient(&inner.gradient),
            hessian: chain_rule(&map, &inner.gradient, &inner.hessian),
        })
    }
    /// The chain rule on the inner law's gradient alone (the residual's
    /// share): the same formula as the tangent's gradient.
    fn gradient(&self, e: &[f64; 6]) -> Result<[f64; 6], PoleViolation> {
        let ebar = isochoric_strain(e);
        if ebar.iter().any(|v| !v.is_finite()) {
            return Ok([f64::NAN; 6]);
        }
        let g = self.inner.gradient(&ebar)?;
        Ok(ScaleDerivatives::at(e).gradient(&g))
    }
}

/// The scale s = (det C)^(−1/3) of `Ē = (s C − I)/2` and its first and
/// second derivatives with respect to the six independent strain components
/// e (C = I + 2E as components `c = δ + 2e`, δ = (1, 1, 1, 0, 0, 0)).
///
/// With d = det C, d_i = ∂d/∂c_i, d_ij = ∂²d/∂c_i∂c_j (the cofactor
/// polynomial differentiated term by term) and a_i = d_i / d:
/// `s_i = −(2/3) s a_i`, `s_ij = s ((16/9) a_i a_j − (4/3) d_ij / d)`
/// (∂c/∂e = 2). Written by hand, as [`chain_rule`] is, because it is a few
/// lines of closed form where the hyper-dual numbers cost 43 numbers per
/// operation.
struct ScaleDerivatives {
    c: [f64; 6],
    s: f64,
    ds: [f64; 6],
    d2s: [[f64; 6]; 6],
}

impl ScaleDerivatives {
    fn at(e: &[f64; 6]) -> ScaleDerivatives {
        let c: [f64; 6] = std::array::from_fn(|i| 2.0 * e[i] + if i < 3 { 1.0 } else { 0.0 });
        let [c11, c22, c33, c12, c13, c23] = c;
        let det = c11 * (c22 * c33 - c23 * c23) - c12 * (c12 * c33 - c23 * c13)
            + c13 * (c12 * c23 - c22 * c13);
        let dd = [
            c22 * c33 - c23 * c23,
            c11 * c33 - c13 * c13,
            c11 * c22 - c12 * c12,
            2.0 * (c13 * c23 - c12 * c33),
            2.0 * (c12 * c23 - c22 * c13),
            2.0 * (c12 * c13 - c11 * c23),
        ];
        // ∂²d/∂c_i∂c_j, order 11 22 33 12 13 23
        let d2d = [
            [0.0, c33, c22, 0.0, 0.0, -2.0 * c23],
            [c33, 0.0, c11, 0.0, -2.0 * c13, 0.0],
            [c22, c11, 0.0, -2.0 * c12, 0.0, 0.0],
            [0.0, 0.0, -2.0 * c12, -2.0 * c33, 2.0 * c23, 2.0 * c13],
            [0.0, -2.0 * c13, 0.0, 2.0 * c23, -2.0 * c22, 2.0 * c12],
            [-2.0 * c23, 0.0, 0.0, 2.0 * c13, 2.0 * c12, -2.0 * c11],
        ];
        let s = det.powf(-1.0 / 3.0);
        let a: [f64; 6] = std::array::from_fn(|i| dd[i] / det);
        let ds = a.map(|ai| -2.0 / 3.0 * s * ai);
        let d2s = std::array::from_fn(|i| {
            std::array::from_fn(|j| s * (16.0 / 9.0 * a[i] * a[j] - 4.0 / 3.0 * d2d[i][j] / det))
        });
        ScaleDerivatives { c, s, ds, d2s }
    }

    /// ∂W/∂e_i = Σ_k g_k ∂Ē_k/∂e_i with ∂Ē_k/∂e_i = ½ s_i c_k + s δ_ki, i.e.
    /// `s g_i + ½ s_i (g·c)` (g = ∂W/∂Ē).
    fn gradient(&self, g: &[f64; 6]) -> [f64; 6] {
        let gc = dot(g, &self.c);
        std::array::from_fn(|i| self.s * g[i] + 0.5 * self.ds[i] * gc)
    }
}

fn dot(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    (0..6).map(|i| a[i] * b[i]).sum()
}

/// ∂²W/∂e_i∂e_j from the inner law's g = ∂W/∂Ē and h = ∂²W/∂Ē²:
/// `Aᵀ h A + Σ_k g_k ∂²Ē_k/∂e_i∂e_j` with `A = s I + ½ c s'ᵀ` (A_ki =
/// ∂Ē_k/∂e_i) and `∂²Ē_k/∂e_i∂e_j = ½ s_ij c_k + s_i δ_kj + s_j δ_ki`, i.e.
/// `s² h_ij + ½ s (s_i (hc)_j + (hc)_i s_j) + ¼ (c·hc) s_i s_j
///  + ½ (g·c) s_ij + s_i g_j + s_j g_i`.
fn chain_rule(m: &ScaleDerivatives, g: &[f64; 6], h: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
    let hc: [f64; 6] = std::array::from_fn(|i| dot(&h[i], &m.c));
    let chc = dot(&m.c, &hc);
    let gc = dot(g, &m.c);
    let (s, ds) = (m.s, &m.ds);
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            s * s * h[i][j]
                + 0.5 * s * (ds[i] * hc[j] + hc[i] * ds[j])
                + 0.25 * chc * ds[i] * ds[j]
                + 0.5 * gc * m.d2s[i][j]
                + ds[i] * g[j]
                + ds[j] * g[i]
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::{
        Guccione, MooneyRivlin, NeoHookean, PoleZero, PoleZeroForm, derivatives_by_ad,
        gradient_by_ad,
    };

    fn inner_laws() -> Vec<Box<dyn Law>> {
        let mut sym = PoleZero::preset("rabbit").unwrap();
        sym.form = PoleZeroForm::Symmetric;
        vec![
            // Land et al. 2015 problem 2's constants, and a strongly anisotropic set
            Box::new(Guccione {
                c: 0.01,
                bf: 1.0,
                bt: 1.0,
                bfs: 1.0,
            }),
            Box::new(Guccione {
                c: 0.002,
                bf: 8.0,
                bt: 2.0,
                bfs: 4.0,
            }),
            Box::new(NeoHookean { c1: 0.0123 }),
            Box::new(MooneyRivlin {
                c1: 0.01,
                c2: 0.004,
            }),
            Box::new(PoleZero::preset("rabbit").unwrap()),
            Box::new(sym),
        ]
    }

    /// Deterministic deformation gradients `I + amplitude · R`, R's entries
    /// uniform in (−1, 1) (splitmix64), those with det F ≤ 0.1 left out.
    fn random_strains(count: usize, amplitude: f64, seed: u64) -> Vec<[f64; 6]> {
        let mut state = seed;
        let mut uniform = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            2.0 * (z >> 11) as f64 / (1u64 << 53) as f64 - 1.0
        };
        let mut out = Vec::new();
        while out.len() < count {
            let f: [[f64; 3]; 3] = std::array::from_fn(|a| {
                std::array::from_fn(|b| amplitude * uniform() + if a == b { 1.0 } else { 0.0 })
            });
            let det = f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1])
                - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
                + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]);
            if det <= 0.1 {
                continue;
            }
            let c = |a: usize, b: usize| (0..3).map(|k| f[k][a] * f[k][b]).sum::<f64>();
            out.push([
                0.5 * (c(0, 0) - 1.0),
                0.5 * (c(1, 1) - 1.0),
                0.5 * (c(2, 2) - 1.0),
                0.5 * c(0, 1),
                0.5 * c(0, 2),
                0.5 * c(1, 2),
            ]);
        }
        out
    }

    fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
        v.into_iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// How far Ē(`e`) lies inside the rabbit pole-zero poles (both forms'
    /// inner law in [`inner_laws`]): min over components of a_i − |Ē_i|.
    fn pole_margin(e: &[f64; 6]) -> f64 {
        let (ebar, a) = (isochoric_strain(e), PoleZero::rabbit().a);
        (0..6)
            .map(|i| a[i] - ebar[i].abs())
            .fold(f64::INFINITY, f64::min)
    }

    /// The hand chain rule through Ē agrees with hyper-dual automatic
    /// differentiation of the composite W(Ē(E)) (the derivatives it
    /// replaced) to 1e-12 of the largest entry, on random deformation
    /// gradients (small and large) for every built-in inner law; the energy
    /// is the plain f64 energy's to 1e-12 of |W| + max|g| max|e| (its
    /// round-off scale: W is second order in the deviatoric strain, so
    /// |W| alone is near the noise floor); the residual's gradient is the
    /// tangent's, bit for bit. Pole-zero strains past a pole of Ē are
    /// refused by both paths (some of the large set are); admissible ones
    /// within 1e-2 of a pole are skipped, where the energy's own
    /// conditioning (k/(a − Ē)^b) amplifies round-off in both evaluations
    /// past 1e-12, whatever the chain rule does.
    #[test]
    fn the_hand_chain_rule_matches_automatic_differentiation() {
        let (mut checked, mut refused) = (0, 0);
        for inner in inner_laws() {
            let law = Isochoric::new(inner);
            let pole_zero = law.name() == "pole-zero";
            let strains = [random_strains(40, 0.05, 1), random_strains(40, 0.3, 2)].concat();
            for e in &strains {
                let Ok(hand) = law.derivatives(e) else {
                    // a pole of the inner law: the residual's path refuses it too
                    assert!(pole_zero && law.gradient(e).is_err());
                    refused += 1;
                    continue;
                };
                if pole_zero && pole_margin(e) < 1e-2 {
                    continue;
                }
                let ad = derivatives_by_ad(&law, e);
                let (gs, hs) = (max_abs(&ad.gradient), max_abs(ad.hessian.iter().flatten()));
                assert!(gs > 0.0 && hs > 0.0);
                let name = law.name();
                let w = law.energy_f64(e);
                let dw = (hand.energy - w).abs();
                assert!(
                    dw <= 1e-12 * (w.abs() + gs * max_abs(e)),
                    "{name}: W {} vs {w} at {e:?}",
                    hand.energy
                );
                for i in 0..6 {
                    let dg = (hand.gradient[i] - ad.gradient[i]).abs();
                    assert!(dg <= 1e-12 * gs, "{name} g{i}: {hand:?} vs {ad:?} at {e:?}");
                    for j in 0..6 {
                        let dh = (hand.hessian[i][j] - ad.hessian[i][j]).abs();
                        assert!(
                            dh <= 1e-12 * hs,
                            "{name} H{i}{j}: {hand:?} vs {ad:?} at {e:?}"
                        );
                    }
                }
                let g = law.gradient(e).unwrap();
                assert_eq!(g, hand.gradient, "{name}: residual and tangent gradients");
                let g_ad = gradient_by_ad(&law, e);
                for i in 0..6 {
                    assert!(
                        (g[i] - g_ad[i]).abs() <= 1e-12 * gs,
                        "{name} g{i} (first-order duals)"
                    );
                }
                checked += 1;
            }
        }
        // most strains are admissible for every law; the pole branch ran
        assert!(checked > 6 * 50, "{checked} strains checked");
        assert!(refused > 0, "no strain reached a pole");
    }

    /// E22 = 0.2 puts Ē22 ≈ 0.126 past the rabbit set's transverse pole
    /// 0.097 (Ē11 = Ē33 ≈ −0.053 inside it): both the tangent's and the
    /// residual's paths refuse it, naming component 22.
    #[test]
    fn a_strain_past_a_pole_of_the_isochoric_strain_is_refused() {
        let e: [f64; 6] = [0.0, 0.2, 0.0, 0.0, 0.0, 0.0];
        let ebar = isochoric_strain(&e);
        assert!((ebar[1] - 0.1258).abs() < 1e-3, "{ebar:?}");
        for form in [PoleZeroForm::Standard, PoleZeroForm::Symmetric] {
            let mut inner = PoleZero::rabbit();
            inner.form = form;
            let law = Isochoric::new(Box::new(inner));
            let v = law.derivatives(&e).expect_err("past the pole");
            assert_eq!((v.component, v.pole), (1, 0.097), "{form:?}");
            assert!((v.strain - ebar[1]).abs() < 1e-15);
            let v = law.gradient(&e).expect_err("past the pole");
            assert_eq!((v.component, v.pole), (1, 0.097), "{form:?}");
        }
    }

    /// An inverted state (det C ≤ 0) gives non-finite values, which the
    /// solver refuses, not a panic.
    #[test]
    fn an_inverted_strain_is_not_finite() {
        let law = Isochoric::new(Box::new(NeoHookean { c1: 0.01 }));
        let e = [-0.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(law.derivatives(&e).unwrap().energy.is_nan());
        assert!(law.gradient(&e).unwrap().iter().all(|v| v.is_nan()));
    }
}
