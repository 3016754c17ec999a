//! Active fibre tension (Hill/Hunter type, steady state).
//!
//! `T_a = T_ref (1 + β(λ − 1)) · Ca^h / (Ca^h + C50^h)` with λ the fibre stretch
//! √(2E11 + 1), added to the fibre component of the second Piola–Kirchhoff stress,
//! `S += T_a f₀⊗f₀` (the convention of OpenCMISS-Iron and fenicsx-pulse; Hunter,
//! McCulloch & ter Keurs 1998 for the length dependence). The activation level Ca is
//! ramped with the load parameter, like a load.

/// Parameters of the active tension model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveTension {
    /// Tension at full activation and reference length (MPa).
    pub t_ref: f64,
    /// Length dependence β (dimensionless; 0 = length independent).
    pub beta: f64,
    /// Hill coefficient h.
    pub hill: f64,
    /// Calcium for half activation (same units as `ca`).
    pub c50: f64,
    /// Activation level reached at the end of the load ramp.
    pub ca: f64,
}

impl Default for ActiveTension {
    /// Defaults: T_ref = 0.1 MPa (a typical peak isometric stress of skeletal
    /// muscle, ~100 kPa), β = 1.45 (Hunter et al. 1998), h = 3, C50 = 0.5, Ca = 1
    /// (an activation of 1/(1 + 0.5³) ≈ 0.89).
    fn default() -> Self {
        ActiveTension {
            t_ref: 0.1,
            beta: 1.45,
            hill: 3.0,
            c50: 0.5,
            ca: 1.0,
        }
    }
}

impl ActiveTension {
    /// A length-independent tension `t` (MPa) at full activation (β = 0 and an
    /// activation factor of exactly 1), as used by Land et al. problem 3.
    pub fn constant(t: f64) -> ActiveTension {
        ActiveTension {
            t_ref: t,
            beta: 0.0,
            hill: 1.0,
            c50: 0.0,
            ca: 1.0,
        }
    }

    /// Activation factor Ca^h/(Ca^h + C50^h) at load fraction `load` (Ca = load·ca).
    pub fn activation(&self, load: f64) -> f64 {
        let ca = (load * self.ca).max(0.0);
        if ca == 0.0 {
            return 0.0;
        }
        let a = ca.powf(self.hill);
        a / (a + self.c50.max(0.0).powf(self.hill))
    }

    /// Tension and its derivative with respect to the fibre stretch, at stretch
    /// `lambda` and activation factor `act`.
    pub fn tension(&self, lambda: f64, act: f64) -> (f64, f64) {
        let t = self.t_ref * (1.0 + self.beta * (lambda - 1.0)) * act;
        let dt = self.t_ref * self.beta * act;
        (t, dt)
    }
}
