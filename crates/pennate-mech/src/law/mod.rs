//! Strain-energy laws W(E), written once in fibre axes, and open to new laws.
//!
//! Every law is a function of the six independent Green–Lagrange strain
//! components in fibre/sheet/normal axes, ordered `[E11, E22, E33, E12, E13, E23]`
//! (tensor components; each shear component counted once). With W a function of
//! the six independent components, the second Piola–Kirchhoff stress is
//! `S_ab = ∂W/∂E_ab` on the diagonal and `S_ab = ½ ∂W/∂E_ab` off it (mechanics
//! reference notes). Stresses in MPa when material constants are in MPa.
//!
//! # The design: three traits, one of them written by hand
//!
//! A law's energy is written once, generically over [`DualNum`], so exact first
//! and second derivatives come from hyper-dual automatic differentiation
//! (`num-dual`). A generic method cannot be called through a trait object, yet
//! the solver must hold a law chosen at run time (from a problem file, or a
//! user's own crate). So the work is split:
//!
//! - [`StrainEnergy`] — `energy<D: DualNum>(&self, e) -> D`, the one formula a
//!   new law writes. Generic, so not object-safe; never stored.
//! - [`EnergyEval`] — the energy at the concrete number types this crate
//!   evaluates (`f64`, and [`HyperDual6`] for [`derivatives_by_ad`]) and a boxed
//!   clone. Object-safe; implemented by a blanket impl for every
//!   `StrainEnergy + Law + Clone` type, so nobody writes it by hand. (Only
//!   wrappers around a `dyn Law`, like [`Isochoric`], implement it themselves.)
//! - [`Law`] — object-safe: name, parameters by name and index, the rules the
//!   parameters must obey, the pole check, and the derivatives the solver uses
//!   (default: automatic; a law may override them with a hand derivation, which
//!   the tests check against [`derivatives_by_ad`]).
//!
//! The solver holds an `Arc<dyn Law>`; calibration clones it with
//! [`EnergyEval::clone_law`], sets values by [`ParameterId`] (names are parsed
//! once, never split at each evaluation) and calls [`Law::validate`].
//!
//! ```
//! use pennate_mech::law::{DualNum, Law, ParameterId, StrainEnergy, derivatives_by_ad};
//!
//! /// W = c (I1 − 3) = 2c tr E: a neo-Hookean law written as a user would.
//! #[derive(Clone, Debug)]
//! struct Soft { c: f64 }
//! impl StrainEnergy for Soft {
//!     fn energy<D: DualNum<Primitive = f64> + Copy>(&self, e: &[D; 6]) -> D {
//!         (e[0] + e[1] + e[2]) * (2.0 * self.c)
//!     }
//! }
//! impl Law for Soft {
//!     fn name(&self) -> &str { "soft" }
//!     fn parameter_names(&self) -> &[&'static str] { &["c"] }
//!     fn parameter(&self, _: ParameterId) -> f64 { self.c }
//!     fn set_parameter(&mut self, _: ParameterId, value: f64) { self.c = value }
//! }
//! let d = derivatives_by_ad(&Soft { c: 0.01 }, &[0.1, 0.0, 0.0, 0.0, 0.0, 0.0]);
//! assert!((d.gradient[0] - 0.02).abs() < 1e-15);
//! ```

/// The dual-number trait laws are generic over (re-exported so a law written in
/// another crate needs no `num-dual` dependency of its own, nor a matching version).
pub use num_dual::DualNum;

mod guccione;
mod isochoric;
mod isotropic;
mod pole_zero;

pub use guccione::Guccione;
pub use isochoric::{Isochoric, isochoric_strain};
pub use isotropic::{MooneyRivlin, NeoHookean};
pub use pole_zero::{PoleZero, PoleZeroForm, UnknownPreset};

/// Names of the strain components, for messages.
pub const COMPONENT_NAMES: [&str; 6] = ["E11", "E22", "E33", "E12", "E13", "E23"];

/// The hyper-dual number type of [`derivatives_by_ad`]: value, gradient and
/// Hessian with respect to the six strain components.
pub type HyperDual6 = num_dual::Dual2SVec64<6>;

/// First-order dual numbers in six variables (value and gradient), 7 numbers
/// per operation against the hyper-dual's 43: [`gradient_by_ad`], a
/// reference for the gradient alone (the laws' residual gradients are by hand).
pub type Dual6 = num_dual::DualSVec64<6>;

/// W, its gradient g_i = ∂W/∂E_i and Hessian H_ij = ∂²W/∂E_i∂E_j with respect to the
/// six independent components.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawDerivatives {
    /// W (MPa when the constants are in MPa).
    pub energy: f64,
    /// ∂W/∂E_i.
    pub gradient: [f64; 6],
    /// ∂²W/∂E_i∂E_j.
    pub hessian: [[f64; 6]; 6],
}

/// A strain component reached or passed its pole (pole-zero law).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoleViolation {
    /// Index into [`COMPONENT_NAMES`].
    pub component: usize,
    /// The strain of that component.
    pub strain: f64,
    /// The pole it reached (negative for the compressive pole of the symmetric form).
    pub pole: f64,
}

impl std::fmt::Display for PoleViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "strain {} = {:.6} reached its pole a = {:.6}",
            COMPONENT_NAMES[self.component], self.strain, self.pole
        )
    }
}

/// The index of one of a law's parameters, parsed once from its name with
/// [`Law::parameter_id`] (e.g. `a11` of the pole-zero law).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ParameterId(usize);

impl ParameterId {
    /// The id of the parameter at `index` in [`Law::parameter_names`].
    pub fn new(index: usize) -> ParameterId {
        ParameterId(index)
    }

    /// Position in [`Law::parameter_names`].
    pub fn index(self) -> usize {
        self.0
    }
}

/// A parameter value a law refuses, with the rule it breaks.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{law} parameter `{parameter}` = {value}: {rule}")]
pub struct ParameterError {
    /// The law's name.
    pub law: String,
    /// The parameter's name.
    pub parameter: String,
    /// The refused value.
    pub value: f64,
    /// The rule, in words.
    pub rule: String,
}

impl ParameterError {
    /// Refuses `value` of `parameter` of `law` by `rule`.
    pub fn new(law: &str, parameter: &str, value: f64, rule: &str) -> ParameterError {
        ParameterError {
            law: law.to_string(),
            parameter: parameter.to_string(),
            value,
            rule: rule.to_string(),
        }
    }
}

/// The strain energy of a law, generic over dual numbers: the one formula a new
/// law writes. `e` is `[E11, E22, E33, E12, E13, E23]` in fibre axes.
pub trait StrainEnergy {
    /// W(E) for any (dual) number type.
    fn energy<D: DualNum<Primitive = f64> + Copy>(&self, e: &[D; 6]) -> D;
}

/// The energy at the number types this crate evaluates it in, and a boxed
/// clone: the object-safe face of [`StrainEnergy`]. Implemented for every
/// `StrainEnergy + Law + Clone` type; write it by hand only for a law that wraps
/// another `dyn Law` (as [`Isochoric`] does).
pub trait EnergyEval {
    /// W(E) in plain numbers.
    fn energy_f64(&self, e: &[f64; 6]) -> f64;
    /// W(E) in hyper-dual numbers (value, gradient and Hessian at once).
    fn energy_hyperdual(&self, e: &[HyperDual6; 6]) -> HyperDual6;
    /// W(E) in first-order dual numbers (value and gradient).
    fn energy_dual(&self, e: &[Dual6; 6]) -> Dual6;
    /// A boxed copy (for changing parameters of a shared law).
    fn clone_law(&self) -> Box<dyn Law>;
}

impl<T: StrainEnergy + Law + Clone + 'static> EnergyEval for T {
    fn energy_f64(&self, e: &[f64; 6]) -> f64 {
        self.energy(e)
    }
    fn energy_hyperdual(&self, e: &[HyperDual6; 6]) -> HyperDual6 {
        self.energy(e)
    }
    fn energy_dual(&self, e: &[Dual6; 6]) -> Dual6 {
        self.energy(e)
    }
    fn clone_law(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn Law> {
    fn clone(&self) -> Self {
        self.clone_law()
    }
}

/// A strain-energy law as the solver holds it (`Arc<dyn Law>`): see the module
/// documentation for how a new law implements it.
pub trait Law: EnergyEval + std::fmt::Debug + Send + Sync {
    /// Short name, as in problem files (`pole-zero`).
    fn name(&self) -> &str;

    /// Names of the scalar parameters, in index order (listed once, here).
    fn parameter_names(&self) -> &[&'static str];

    /// The value of a parameter.
    fn parameter(&self, id: ParameterId) -> f64;

    /// Sets a parameter. Nothing is checked here: call [`Law::validate`] once all
    /// values of a change are set (some rules involve several parameters).
    fn set_parameter(&mut self, id: ParameterId, value: f64);

    /// Checks the parameter values against the law's physical rules; the error
    /// names the parameter and the rule. The default asks only for finite values.
    fn validate(&self) -> Result<(), ParameterError> {
        for (name, v) in self.parameters() {
            if !v.is_finite() {
                return Err(ParameterError::new(
                    self.name(),
                    name,
                    v,
                    "must be a finite number",
                ));
            }
        }
        Ok(())
    }

    /// `Err` where a strain component has reached a pole of the energy (the
    /// pole-zero law); the default has no poles.
    fn check_strain(&self, _e: &[f64; 6]) -> Result<(), PoleViolation> {
        Ok(())
    }

    /// Energy, gradient and Hessian at `e`; `Err` at or past a pole. The default
    /// checks the poles and differentiates [`StrainEnergy::energy`] automatically;
    /// laws override it with hand derivatives for speed. The Hessian must be
    /// symmetric (it is a second derivative; [`Isochoric`]'s chain rule reads
    /// h's rows as its columns).
    fn derivatives(&self, e: &[f64; 6]) -> Result<LawDerivatives, PoleViolation> {
        self.check_strain(e)?;
        Ok(derivatives_by_ad(self, e))
    }

    /// The gradient ∂W/∂e alone (a residual needs no Hessian); `Err` at or
    /// past a pole. The default takes it from [`Law::derivatives`], so a law
    /// with hand derivatives gives the same numbers in residual and tangent.
    /// [`Guccione`] and [`Isochoric`] override it by hand without the Hessian
    /// (the isochoric wrapper: the chain rule through Ē on the inner law's
    /// gradient, the same formula as its tangent's gradient; issue 17 ninth
    /// session), so the residual assembly skips the Hessian's cost.
    fn gradient(&self, e: &[f64; 6]) -> Result<[f64; 6], PoleViolation> {
        self.derivatives(e).map(|d| d.gradient)
    }

    /// Whether the law is evaluated on the volume-free strain Ē ([`Isochoric`]).
    fn is_isochoric(&self) -> bool {
        false
    }

    /// The id of the parameter called `name`, if the law has one.
    fn parameter_id(&self, name: &str) -> Option<ParameterId> {
        self.parameter_names()
            .iter()
            .position(|n| *n == name)
            .map(ParameterId)
    }

    /// Every parameter with its value, in index order.
    fn parameters(&self) -> Vec<(&'static str, f64)> {
        let names = self.parameter_names();
        (0..names.len())
            .map(|i| (names[i], self.parameter(ParameterId(i))))
            .collect()
    }

    /// The value of the parameter called `name`.
    fn parameter_by_name(&self, name: &str) -> Option<f64> {
        self.parameter_id(name).map(|id| self.parameter(id))
    }

    /// Sets the parameter called `name`; false if the law has no such parameter.
    fn set_parameter_by_name(&mut self, name: &str, value: f64) -> bool {
        match self.parameter_id(name) {
            Some(id) => {
                self.set_parameter(id, value);
                true
            }
            None => false,
        }
    }
}

/// Exact derivatives of any law by hyper-dual automatic differentiation (the
/// default of [`Law::derivatives`], and the reference the hand derivations are
/// tested against). No pole check.
pub fn derivatives_by_ad<L: EnergyEval + ?Sized>(law: &L, e: &[f64; 6]) -> LawDerivatives {
    use nalgebra::SVector;
    use num_dual::hessian;
    let x = SVector::<f64, 6>::from_column_slice(e);
    let (w, g, h) = hessian(
        |v: SVector<HyperDual6, 6>| {
            let arr: [HyperDual6; 6] = std::array::from_fn(|i| v[i]);
            law.energy_hyperdual(&arr)
        },
        &x,
    );
    let mut out = LawDerivatives {
        energy: w,
        gradient: [0.0; 6],
        hessian: [[0.0; 6]; 6],
    };
    for i in 0..6 {
        out.gradient[i] = g[i];
        for j in 0..6 {
            out.hessian[i][j] = h[(i, j)];
        }
    }
    out
}

/// The gradient of any law by first-order dual numbers. No pole check.
pub fn gradient_by_ad<L: EnergyEval + ?Sized>(law: &L, e: &[f64; 6]) -> [f64; 6] {
    use nalgebra::SVector;
    let x = SVector::<f64, 6>::from_column_slice(e);
    let (_, g) = num_dual::gradient(
        |v: SVector<Dual6, 6>| {
            let arr: [Dual6; 6] = std::array::from_fn(|i| v[i]);
            law.energy_dual(&arr)
        },
        &x,
    );
    std::array::from_fn(|i| g[i])
}

/// Refuses a value that is not finite or not above `min` (`strict`) / at least `min`.
pub(crate) fn require(
    law: &str,
    name: &str,
    value: f64,
    min: f64,
    strict: bool,
    why: &str,
) -> Result<(), ParameterError> {
    let ok = value.is_finite() && if strict { value > min } else { value >= min };
    if ok {
        Ok(())
    } else {
        Err(ParameterError::new(law, name, value, why))
    }
}
