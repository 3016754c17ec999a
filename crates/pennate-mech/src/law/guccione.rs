//! Guccione's transversely isotropic law (Guccione, McCulloch & Waldman 1991), as
//! in the Land et al. 2015 benchmark:
//! `W = C/2 (e^Q − 1)`, `Q = b_f E11² + b_t (E22² + E33² + 2 E23²) + 2 b_fs (E12² + E13²)`.

use num_dual::DualNum;

use super::{
    Law, LawDerivatives, ParameterError, ParameterId, PoleViolation, StrainEnergy, require,
};

#[derive(Clone, Copy, Debug, PartialEq)]
/// The Guccione law's constants.
pub struct Guccione {
    /// C (MPa).
    pub c: f64,
    /// Fibre exponent coefficient b_f (dimensionless).
    pub bf: f64,
    /// Transverse coefficient b_t.
    pub bt: f64,
    /// Fibre–sheet shear coefficient b_fs.
    pub bfs: f64,
}

impl StrainEnergy for Guccione {
    fn energy<D: DualNum<Primitive = f64> + Copy>(&self, e: &[D; 6]) -> D {
        let q = self.q();
        let mut s = e[0] * e[0] * q[0];
        for i in 1..6 {
            s += e[i] * e[i] * q[i];
        }
        (s.exp() - 1.0) * (self.c / 2.0)
    }
}

impl Law for Guccione {
    fn name(&self) -> &str {
        "guccione"
    }
    fn parameter_names(&self) -> &[&'static str] {
        &["C", "bf", "bt", "bfs"]
    }
    /// `C` (also accepted as `c`), `bf`, `bt`, `bfs`.
    fn parameter_id(&self, name: &str) -> Option<ParameterId> {
        let name = if name == "c" { "C" } else { name };
        self.parameter_names()
            .iter()
            .position(|n| *n == name)
            .map(ParameterId::new)
    }
    fn parameter(&self, id: ParameterId) -> f64 {
        [self.c, self.bf, self.bt, self.bfs][id.index()]
    }
    fn set_parameter(&mut self, id: ParameterId, value: f64) {
        *[&mut self.c, &mut self.bf, &mut self.bt, &mut self.bfs][id.index()] = value;
    }
    /// C > 0 and bf, bt, bfs > 0: Q must be a positive definite form of E, or
    /// some deformation (a transverse shear for bt = 0, a fibre–sheet shear
    /// for bfs = 0) costs no energy and the tangent is singular at rest; C ≤ 0
    /// turns the law's stiffness upside down.
    fn validate(&self) -> Result<(), ParameterError> {
        let n = self.name();
        require(n, "C", self.c, 0.0, true, "must be positive (MPa)")?;
        let why = "must be positive (Q positive definite)";
        require(n, "bf", self.bf, 0.0, true, why)?;
        require(n, "bt", self.bt, 0.0, true, why)?;
        require(n, "bfs", self.bfs, 0.0, true, why)
    }
    fn derivatives(&self, e: &[f64; 6]) -> Result<LawDerivatives, PoleViolation> {
        Ok(self.hand_derivatives(e))
    }
    /// The tangent's gradient formula without its Hessian (the residual's share).
    fn gradient(&self, e: &[f64; 6]) -> Result<[f64; 6], PoleViolation> {
        let q = self.q();
        let big_q: f64 = (0..6).map(|i| q[i] * e[i] * e[i]).sum();
        let ex = big_q.exp();
        let half_c = 0.5 * self.c;
        Ok(std::array::from_fn(|i| half_c * ex * (2.0 * q[i] * e[i])))
    }
}

impl Guccione {
    /// Coefficients q_i of Q = Σ q_i E_i².
    fn q(&self) -> [f64; 6] {
        [
            self.bf,
            self.bt,
            self.bt,
            2.0 * self.bfs,
            2.0 * self.bfs,
            2.0 * self.bt,
        ]
    }

    /// The hand derivation (tested against [`super::derivatives_by_ad`]).
    fn hand_derivatives(&self, e: &[f64; 6]) -> LawDerivatives {
        let q = self.q();
        let big_q: f64 = (0..6).map(|i| q[i] * e[i] * e[i]).sum();
        let ex = big_q.exp();
        let dq: [f64; 6] = std::array::from_fn(|i| 2.0 * q[i] * e[i]);
        let half_c = 0.5 * self.c;
        let mut h = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                h[i][j] = half_c * ex * (dq[i] * dq[j] + if i == j { 2.0 * q[i] } else { 0.0 });
            }
        }
        LawDerivatives {
            energy: half_c * (ex - 1.0),
            gradient: std::array::from_fn(|i| half_c * ex * dq[i]),
            hessian: h,
        }
    }
}
