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
//!   reference length); optionally times a force–velocity factor f_V
//!   ([`HillMuscle::force_velocity`]) of the fibre velocity between two
//!   states of a timed sequence ([`FibreRate`], backward Euler).
//!
//! The passive part is the strain-energy law's. Both tensions depend on the
//! strain only through λ (and, with a force–velocity factor, on the fixed
//! stretch of the previous state), so `S_a = T_a(λ) f₀⊗f₀` derives from the
//! energy `∫ T_a(λ) λ dλ` of E11 alone and the tangent stays symmetric.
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
    /// Maximum shortening velocity v_max (optimal fibre lengths per second);
    /// `None` (the default) leaves velocity out, f_V = 1.
    pub max_velocity: Option<f64>,
    /// Curvature k = a/F₀ of Hill's hyperbola (Hill 1938: 0.25).
    pub curvature: f64,
    /// Eccentric plateau f_ecc: the force ratio approached at fast
    /// lengthening (1.8, the plateau of Zajac 1989's normalised curve).
    pub eccentric_force: f64,
}

/// The fibre stretch of the previous state of a timed sequence and the time
/// step to the current one: the backward-Euler fibre velocity is
/// `(λ − λ_prev) / Δt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FibreRate {
    /// Fibre stretch at the same material point in the previous state.
    pub previous_stretch: f64,
    /// Time from the previous state to this one (s, > 0).
    pub time_step: f64,
}

impl Default for HillMuscle {
    /// σ_max = 0.3 MPa (a peak isometric stress of mammalian skeletal muscle,
    /// 0.2–0.35 MPa), λ_opt = 1, γ = 0.45 (Thelen 2003), a = 1; no velocity
    /// dependence (k = 0.25, f_ecc = 1.8 once `max_velocity` is set).
    fn default() -> Self {
        HillMuscle {
            sigma_max: 0.3,
            optimal_stretch: 1.0,
            gamma: 0.45,
            activation: 1.0,
            max_velocity: None,
            curvature: 0.25,
            eccentric_force: 1.8,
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
    /// stretch `lambda` and activation `act` (isometric: f_V = 1).
    pub fn tension(&self, lambda: f64, act: f64) -> (f64, f64) {
        let (f, df) = self.force_length(lambda);
        (self.sigma_max * act * f, self.sigma_max * act * df)
    }

    /// The force–velocity factor f_V(v̂) and df_V/dv̂ at the normalised fibre
    /// velocity v̂ = (dλ/dt) / (λ_opt v_max) (negative shortening), k the
    /// curvature, f_ecc the eccentric plateau:
    ///
    /// - shortening, −1 ≤ v̂ ≤ 0: Hill's (1938) hyperbola
    ///   (F + a)(v + b) = (F₀ + a) b with a/F₀ = b/v_max = k, solved for the
    ///   force, `f_V = (1 + v̂)/(1 − v̂/k)`; faster than v_max (v̂ < −1) the
    ///   fibre carries no active force, f_V = 0;
    /// - lengthening, v̂ > 0: `f_V = f_ecc − (f_ecc − 1)/(1 + s v̂)`, a
    ///   hyperbola rising to the plateau f_ecc (Zajac 1989's normalised
    ///   curve has 1.8; Katz 1939 measured the plateau), with
    ///   `s = (1 + 1/k)/(f_ecc − 1)` chosen so the slope at v̂ = 0 is the
    ///   concentric one, 1 + 1/k: f_V is C¹ there and Newton's tangent is
    ///   continuous. (Katz found the lengthening slope steeper than the
    ///   shortening one; Millard et al. 2013's curve is a Bézier spline with
    ///   a plateau of 1.4 — this form keeps a closed-form inverse instead.)
    pub fn force_velocity(&self, v: f64) -> (f64, f64) {
        let k = self.curvature;
        if v < -1.0 {
            (0.0, 0.0)
        } else if v <= 0.0 {
            let d = 1.0 - v / k;
            ((1.0 + v) / d, (1.0 + 1.0 / k) / (d * d))
        } else {
            let fe = self.eccentric_force;
            let s = (1.0 + 1.0 / k) / (fe - 1.0);
            let d = 1.0 + s * v;
            (fe - (fe - 1.0) / d, (fe - 1.0) * s / (d * d))
        }
    }

    /// Tension and dT/dλ at stretch `lambda`, activation `act` and, when
    /// `rate` is given and `max_velocity` is set, the backward-Euler fibre
    /// velocity v̂ = (λ − λ_prev)/(Δt λ_opt v_max):
    /// `T = σ_max a f_L(λ) f_V(v̂)`, `dT/dλ = σ_max a (f_L' f_V + f_L f_V' /(Δt λ_opt v_max))`.
    /// Without either, exactly [`HillMuscle::tension`].
    pub fn tension_at_rate(&self, lambda: f64, act: f64, rate: Option<FibreRate>) -> (f64, f64) {
        let (Some(vmax), Some(r)) = (self.max_velocity, rate) else {
            return self.tension(lambda, act);
        };
        let scale = 1.0 / (r.time_step * self.optimal_stretch * vmax);
        let (fv, dfv) = self.force_velocity((lambda - r.previous_stretch) * scale);
        let (fl, dfl) = self.force_length(lambda);
        let sa = self.sigma_max * act;
        (sa * fl * fv, sa * (dfl * fv + fl * dfv * scale))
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
/// Hill with a force–velocity factor: the velocity parameters follow (a
/// model without `max_velocity` lists and writes exactly the four above).
const HILL_VELOCITY_PARAMETERS: [&str; 7] = [
    "sigma_max",
    "optimal_stretch",
    "gamma",
    "activation",
    "max_velocity",
    "curvature",
    "eccentric_force",
];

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
    /// factor `act` (isometric).
    pub fn tension(&self, lambda: f64, act: f64) -> (f64, f64) {
        match self {
            ActiveModel::Hunter(a) => a.tension(lambda, act),
            ActiveModel::Hill(h) => h.tension(lambda, act),
        }
    }

    /// Tension and dT_a/dλ with the fibre velocity `rate` where the model has
    /// a force–velocity factor ([`HillMuscle::tension_at_rate`]); otherwise
    /// [`ActiveModel::tension`].
    pub fn tension_at_rate(&self, lambda: f64, act: f64, rate: Option<FibreRate>) -> (f64, f64) {
        match self {
            ActiveModel::Hunter(a) => a.tension(lambda, act),
            ActiveModel::Hill(h) => h.tension_at_rate(lambda, act, rate),
        }
    }

    /// Whether the tension depends on the fibre velocity (Hill with
    /// `max_velocity`): a timed sequence then needs the previous state.
    pub fn is_rate_dependent(&self) -> bool {
        matches!(self, ActiveModel::Hill(h) if h.max_velocity.is_some())
    }

    /// The activation factor of a calcium level (Hunter only).
    pub fn calcium_activation(&self, ca: f64) -> Option<f64> {
        match self {
            ActiveModel::Hunter(a) => Some(a.calcium_activation(ca)),
            ActiveModel::Hill(_) => None,
        }
    }

    /// Names of the parameters, in order (Hunter: `t_ref beta hill c50 ca`;
    /// Hill: `sigma_max optimal_stretch gamma activation`, then
    /// `max_velocity curvature eccentric_force` where `max_velocity` is set).
    pub fn parameter_names(&self) -> &'static [&'static str] {
        match self {
            ActiveModel::Hunter(_) => &HUNTER_PARAMETERS,
            ActiveModel::Hill(h) if h.max_velocity.is_some() => &HILL_VELOCITY_PARAMETERS,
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
            (ActiveModel::Hill(h), "max_velocity") => h.max_velocity?,
            (ActiveModel::Hill(h), "curvature") => h.curvature,
            (ActiveModel::Hill(h), "eccentric_force") => h.eccentric_force,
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
            (ActiveModel::Hill(h), "max_velocity") => h.max_velocity.get_or_insert(value),
            (ActiveModel::Hill(h), "curvature") => &mut h.curvature,
            (ActiveModel::Hill(h), "eccentric_force") => &mut h.eccentric_force,
            (ActiveModel::Hill(h), _) => &mut h.activation,
        };
        *slot = value;
        true
    }

    /// Checks the parameters: Hunter t_ref ≥ 0, β finite, h > 0, C50 ≥ 0,
    /// Ca ≥ 0; Hill σ_max ≥ 0, λ_opt > 0, γ > 0, 0 ≤ a ≤ 1, and with
    /// `max_velocity`: v_max > 0, k > 0, f_ecc > 1. The error names the
    /// parameter and the rule.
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
                )?;
                let Some(v) = h.max_velocity else {
                    return Ok(());
                };
                let why = "must be positive (optimal fibre lengths per second)";
                rule("max_velocity", v, v > 0.0, why)?;
                rule(
                    "curvature",
                    h.curvature,
                    h.curvature > 0.0,
                    "must be positive",
                )?;
                let fe = h.eccentric_force;
                rule(
                    "eccentric_force",
                    fe,
                    fe > 1.0,
                    "must be > 1 (a force ratio)",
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
    fn force_velocity_is_hills_hyperbola_and_c1_at_rest() {
        let h = HillMuscle {
            max_velocity: Some(5.0),
            ..Default::default()
        };
        let k = h.curvature;
        // Hill 1938: (f + k)(u + k) = (1 + k) k at shortening speed u = −v̂
        for v in [-1.0, -0.7, -0.3, -0.05, 0.0] {
            let (f, _) = h.force_velocity(v);
            assert!(((f + k) * (-v + k) - (1.0 + k) * k).abs() < 1e-15, "v̂ {v}");
        }
        assert_eq!(h.force_velocity(-1.5), (0.0, 0.0));
        // the eccentric plateau, approached from below
        let (f_fast, _) = h.force_velocity(1e9);
        assert!((f_fast - h.eccentric_force).abs() < 1e-8);
        // value and slope continuous at v̂ = 0; slopes match differences
        let (f0, d_short) = h.force_velocity(-1e-300);
        let (f1, d_long) = h.force_velocity(1e-300);
        assert!((f0 - 1.0).abs() < 1e-15 && (f1 - 1.0).abs() < 1e-15);
        assert!((d_short - d_long).abs() < 1e-12 && (d_short - (1.0 + 1.0 / k)).abs() < 1e-12);
        for v in [-0.8, -0.2, 0.1, 0.9] {
            let e = 1e-6;
            let fd = (h.force_velocity(v + e).0 - h.force_velocity(v - e).0) / (2.0 * e);
            assert!((h.force_velocity(v).1 - fd).abs() < 1e-7, "v̂ {v}");
        }
        // dT/dλ with the velocity term, against differences in λ
        let rate = Some(FibreRate {
            previous_stretch: 1.02,
            time_step: 0.01,
        });
        for lambda in [0.99, 1.01, 1.03, 1.06] {
            let e = 1e-7;
            let t = |l: f64| h.tension_at_rate(l, 0.8, rate).0;
            let fd = (t(lambda + e) - t(lambda - e)) / (2.0 * e);
            assert!(
                (h.tension_at_rate(lambda, 0.8, rate).1 - fd).abs() < 1e-6,
                "λ {lambda}"
            );
        }
        // no max_velocity, or no rate: exactly the isometric tension
        let iso = HillMuscle::default();
        assert_eq!(iso.tension_at_rate(1.03, 0.8, rate), iso.tension(1.03, 0.8));
        assert_eq!(h.tension_at_rate(1.03, 0.8, None), h.tension(1.03, 0.8));
    }

    #[test]
    fn velocity_parameters_are_named_only_with_max_velocity() {
        let mut m = ActiveModel::from(HillMuscle::default());
        assert_eq!(m.parameter_names().len(), 4);
        assert!(!m.set_parameter("max_velocity", 3.0));
        let mut v = ActiveModel::from(HillMuscle {
            max_velocity: Some(8.0),
            ..Default::default()
        });
        assert_eq!(v.parameter("max_velocity"), Some(8.0));
        assert!(v.set_parameter("max_velocity", 3.0) && v.parameter("max_velocity") == Some(3.0));
        assert!(v.is_rate_dependent() && !m.is_rate_dependent());
        v.set_parameter("eccentric_force", 1.0);
        assert_eq!(v.validate().unwrap_err().parameter, "eccentric_force");
        v.set_parameter("eccentric_force", 1.8);
        v.set_parameter("max_velocity", 0.0);
        assert_eq!(v.validate().unwrap_err().parameter, "max_velocity");
        m.set_parameter("gamma", 0.3);
        assert!(m.validate().is_ok());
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
