//! Active fibre tension, added to the fibre component of the second
//! Piola–Kirchhoff stress, `S += T_a f₀⊗f₀` (the convention of
//! OpenCMISS-Iron and fenicsx-pulse, and of Land et al. 2015 problem 3), with
//! λ = √(2E11 + 1) the fibre stretch. Two models of T_a:
//!
//! - [`ActiveTension`], the steady-state Hunter–McCulloch–ter Keurs relation
//!   (Hunter, McCulloch & ter Keurs 1998, *Prog. Biophys. Mol. Biol.* 69:289,
//!   the steady-state tension–length–calcium relation):
//!   `T_a = T_ref (1 + β(λ − 1)) · Ca^h / (Ca^h + C50^h)`;
//! - [`HillMuscle`], a Hill-type skeletal-muscle fibre:
//!   `T_a = σ_max · a · f_L(λ)` with the Gaussian active force–length curve of
//!   Thelen 2003 (*J. Biomech. Eng.* 125:70–77, eq. 2),
//!   `f_L = exp(−(λ/λ_opt − 1)² / γ)`, γ = 0.45 there, λ_opt the optimal
//!   fibre stretch (the fibre length at peak isometric force over the
//!   reference length); velocity dependence is left out (quasi-static).
//!
//! The passive part is the strain-energy law's. Both tensions depend on the
//! strain only through λ, so `S_a = T_a(λ) f₀⊗f₀` derives from the energy
//! `∫ T_a(λ) λ dλ` of E11 alone and the tangent stays symmetric.
//!
//! The activation factor (Ca^h/(Ca^h + C50^h) for Hunter, a ∈ [0, 1] for Hill)
//! either ramps with the load of a static solve ([`ActiveModel::static_activation`])
//! or follows a history over time ([`crate::history`]).

use crate::law::ParameterError;

/// Parameters of the Hunter–McCulloch–ter Keurs active tension.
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
    /// activation factor of exactly 1 at any load above 0: the tension is on
    /// in full from the first load step), as used by Land et al. problem 3.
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
        self.calcium_activation(load * self.ca)
    }

    /// Activation factor Ca^h/(Ca^h + C50^h) at calcium `ca` (0 for Ca ≤ 0).
    pub fn calcium_activation(&self, ca: f64) -> f64 {
        let ca = ca.max(0.0);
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

/// A Hill-type skeletal-muscle fibre: `T_a = σ_max · a · f_L(λ)`, with the
/// Gaussian active force–length curve of Thelen 2003,
/// `f_L = exp(−(λ/λ_opt − 1)² / γ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HillMuscle {
    /// Peak isometric stress σ_max at full activation and optimal stretch (MPa).
    pub sigma_max: f64,
    /// Optimal fibre stretch λ_opt (fibre length at peak force / reference length).
    pub optimal_stretch: f64,
    /// Shape factor γ of the force–length curve (Thelen 2003: 0.45).
    pub gamma: f64,
    /// Activation a ∈ [0, 1] reached at the end of a static load ramp.
    pub activation: f64,
}

impl Default for HillMuscle {
    /// σ_max = 0.3 MPa (a peak isometric stress of mammalian skeletal muscle,
    /// 0.2–0.35 MPa), λ_opt = 1, γ = 0.45 (Thelen 2003), a = 1.
    fn default() -> Self {
        HillMuscle {
            sigma_max: 0.3,
            optimal_stretch: 1.0,
            gamma: 0.45,
            activation: 1.0,
        }
    }
}

impl HillMuscle {
    /// The active force–length factor f_L(λ) and its derivative df_L/dλ.
    pub fn force_length(&self, lambda: f64) -> (f64, f64) {
        let r = lambda / self.optimal_stretch - 1.0;
        let f = (-r * r / self.gamma).exp();
        (f, -2.0 * r * f / (self.gamma * self.optimal_stretch))
    }

    /// Tension and its derivative with respect to the fibre stretch, at
    /// stretch `lambda` and activation `act`.
    pub fn tension(&self, lambda: f64, act: f64) -> (f64, f64) {
        let (f, df) = self.force_length(lambda);
        (self.sigma_max * act * f, self.sigma_max * act * df)
    }
}

/// The active tension model of a problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ActiveModel {
    /// Hunter–McCulloch–ter Keurs (calcium-driven, cardiac and the thesis).
    Hunter(ActiveTension),
    /// Hill-type skeletal muscle (activation-driven).
    Hill(HillMuscle),
}

impl From<ActiveTension> for ActiveModel {
    fn from(a: ActiveTension) -> ActiveModel {
        ActiveModel::Hunter(a)
    }
}

impl From<HillMuscle> for ActiveModel {
    fn from(h: HillMuscle) -> ActiveModel {
        ActiveModel::Hill(h)
    }
}

const HUNTER_PARAMETERS: [&str; 5] = ["t_ref", "beta", "hill", "c50", "ca"];
const HILL_PARAMETERS: [&str; 4] = ["sigma_max", "optimal_stretch", "gamma", "activation"];

impl ActiveModel {
    /// Short name, as in problem files (`hunter`, `hill`).
    pub fn name(&self) -> &'static str {
        match self {
            ActiveModel::Hunter(_) => "hunter",
            ActiveModel::Hill(_) => "hill",
        }
    }

    /// The activation factor at load fraction `load` of a static ramp: Hunter
    /// Ca = load·ca through the Hill equation of calcium binding, Hill a = load·activation.
    pub fn static_activation(&self, load: f64) -> f64 {
        match self {
            ActiveModel::Hunter(a) => a.activation(load),
            ActiveModel::Hill(h) => (load * h.activation).clamp(0.0, 1.0),
        }
    }

    /// Tension T_a (MPa) and dT_a/dλ at fibre stretch `lambda` and activation
    /// factor `act`.
    pub fn tension(&self, lambda: f64, act: f64) -> (f64, f64) {
        match self {
            ActiveModel::Hunter(a) => a.tension(lambda, act),
            ActiveModel::Hill(h) => h.tension(lambda, act),
        }
    }

    /// The activation factor of a calcium level (Hunter only).
    pub fn calcium_activation(&self, ca: f64) -> Option<f64> {
        match self {
            ActiveModel::Hunter(a) => Some(a.calcium_activation(ca)),
            ActiveModel::Hill(_) => None,
        }
    }

    /// Names of the parameters, in order (Hunter: `t_ref beta hill c50 ca`;
    /// Hill: `sigma_max optimal_stretch gamma activation`).
    pub fn parameter_names(&self) -> &'static [&'static str] {
        match self {
            ActiveModel::Hunter(_) => &HUNTER_PARAMETERS,
            ActiveModel::Hill(_) => &HILL_PARAMETERS,
        }
    }

    /// The model's own name of `name`: Hill's peak stress is also accepted as
    /// `t_ref`, Hunter's as `sigma_max`.
    pub fn canonical_name(&self, name: &str) -> Option<&'static str> {
        let name = match (self, name) {
            (ActiveModel::Hill(_), "t_ref") => "sigma_max",
            (ActiveModel::Hunter(_), "sigma_max") => "t_ref",
            _ => name,
        };
        self.parameter_names().iter().copied().find(|n| *n == name)
    }

    /// The value of the parameter called `name` (or its alias).
    pub fn parameter(&self, name: &str) -> Option<f64> {
        Some(match (self, self.canonical_name(name)?) {
            (ActiveModel::Hunter(a), "t_ref") => a.t_ref,
            (ActiveModel::Hunter(a), "beta") => a.beta,
            (ActiveModel::Hunter(a), "hill") => a.hill,
            (ActiveModel::Hunter(a), "c50") => a.c50,
            (ActiveModel::Hunter(a), _) => a.ca,
            (ActiveModel::Hill(h), "sigma_max") => h.sigma_max,
            (ActiveModel::Hill(h), "optimal_stretch") => h.optimal_stretch,
            (ActiveModel::Hill(h), "gamma") => h.gamma,
            (ActiveModel::Hill(h), _) => h.activation,
        })
    }

    /// Sets the parameter called `name` (or its alias); false if there is none.
    /// Nothing is checked: call [`ActiveModel::validate`] after a change.
    pub fn set_parameter(&mut self, name: &str, value: f64) -> bool {
        let Some(canonical) = self.canonical_name(name) else {
            return false;
        };
        let slot = match (self, canonical) {
            (ActiveModel::Hunter(a), "t_ref") => &mut a.t_ref,
            (ActiveModel::Hunter(a), "beta") => &mut a.beta,
            (ActiveModel::Hunter(a), "hill") => &mut a.hill,
            (ActiveModel::Hunter(a), "c50") => &mut a.c50,
            (ActiveModel::Hunter(a), _) => &mut a.ca,
            (ActiveModel::Hill(h), "sigma_max") => &mut h.sigma_max,
            (ActiveModel::Hill(h), "optimal_stretch") => &mut h.optimal_stretch,
            (ActiveModel::Hill(h), "gamma") => &mut h.gamma,
            (ActiveModel::Hill(h), _) => &mut h.activation,
        };
        *slot = value;
        true
    }

    /// Checks the parameters: Hunter t_ref ≥ 0, β finite, h > 0, C50 ≥ 0,
    /// Ca ≥ 0; Hill σ_max ≥ 0, λ_opt > 0, γ > 0, 0 ≤ a ≤ 1. The error names
    /// the parameter and the rule.
    pub fn validate(&self) -> Result<(), ParameterError> {
        let n = self.name();
        let rule = |name: &str, v: f64, ok: bool, why: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(ParameterError::new(n, name, v, why))
            }
        };
        match self {
            ActiveModel::Hunter(a) => {
                rule("t_ref", a.t_ref, a.t_ref >= 0.0, "must be ≥ 0 (MPa)")?;
                rule("beta", a.beta, true, "must be a finite number")?;
                rule("hill", a.hill, a.hill > 0.0, "must be positive")?;
                rule("c50", a.c50, a.c50 >= 0.0, "must be ≥ 0")?;
                rule("ca", a.ca, a.ca >= 0.0, "must be ≥ 0")
            }
            ActiveModel::Hill(h) => {
                rule(
                    "sigma_max",
                    h.sigma_max,
                    h.sigma_max >= 0.0,
                    "must be ≥ 0 (MPa)",
                )?;
                let why = "must be positive (a stretch)";
                rule(
                    "optimal_stretch",
                    h.optimal_stretch,
                    h.optimal_stretch > 0.0,
                    why,
                )?;
                rule("gamma", h.gamma, h.gamma > 0.0, "must be positive")?;
                let a = h.activation;
                rule(
                    "activation",
                    a,
                    (0.0..=1.0).contains(&a),
                    "must lie in [0, 1]",
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tension_derivatives_match_finite_differences() {
        let models = [
            ActiveModel::from(ActiveTension::default()),
            ActiveModel::from(HillMuscle {
                optimal_stretch: 1.1,
                ..Default::default()
            }),
        ];
        for m in models {
            for lambda in [0.7, 0.95, 1.0, 1.2] {
                let h = 1e-6;
                let (t, dt) = m.tension(lambda, 0.7);
                let fd = (m.tension(lambda + h, 0.7).0 - m.tension(lambda - h, 0.7).0) / (2.0 * h);
                assert!((dt - fd).abs() < 1e-8 * (1.0 + t.abs()), "{m:?} λ {lambda}");
            }
        }
    }

    #[test]
    fn the_hill_curve_peaks_at_the_optimal_stretch() {
        let h = HillMuscle {
            optimal_stretch: 1.15,
            ..Default::default()
        };
        assert_eq!(h.force_length(1.15), (1.0, 0.0));
        // Thelen 2003: at l/l_opt = 1 ± 0.5 the curve is exp(−0.25/0.45) ≈ 0.574
        let (f, _) = h.force_length(1.5 * 1.15);
        assert!((f - (-0.25f64 / 0.45).exp()).abs() < 1e-15);
    }

    #[test]
    fn parameters_by_name_with_aliases_and_rules() {
        let mut m = ActiveModel::from(HillMuscle::default());
        assert!(m.set_parameter("t_ref", 0.25));
        assert_eq!(m.parameter("sigma_max"), Some(0.25));
        assert!(!m.set_parameter("beta", 1.0));
        assert!(m.set_parameter("activation", 1.5));
        let e = m.validate().unwrap_err();
        assert_eq!(e.parameter, "activation");
        let mut h = ActiveModel::from(ActiveTension::default());
        assert!(h.set_parameter("sigma_max", 0.2));
        assert_eq!(h.parameter("t_ref"), Some(0.2));
        h.set_parameter("c50", f64::NAN);
        assert_eq!(h.validate().unwrap_err().parameter, "c50");
    }
}
