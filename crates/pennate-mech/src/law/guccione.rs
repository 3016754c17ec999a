//! Guccione's transversely isotropic law (Guccione, McCulloch & Waldman 1991), as
//! in the Land et al. 2015 benchmark:
//! `W = C/2 (e^Q − 1)`, `Q = b_f E11² + b_t (E22² + E33² + 2 E23²) + 2 b_fs (E12² + E13²)`.

use num_dual::DualNum;

use super::LawDerivatives;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guccione {
    /// C (MPa).
    pub c: f64,
    pub bf: f64,
    pub bt: f64,
    pub bfs: f64,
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

    pub fn energy<D: DualNum<Primitive = f64> + Copy>(&self, e: &[D; 6]) -> D {
        let q = self.q();
        let mut s = e[0] * e[0] * q[0];
        for i in 1..6 {
            s += e[i] * e[i] * q[i];
        }
        (s.exp() - 1.0) * (self.c / 2.0)
    }

    pub fn derivatives(&self, e: &[f64; 6]) -> LawDerivatives {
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
