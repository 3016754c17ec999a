//! Parameters to estimate: a named law parameter — or a parameter of the
//! active tension model (`t_ref`, `beta`, `c50`, `sigma_max`,
//! `optimal_stretch`, …, [`pennate_mech::ActiveModel::parameter_names`]) —
//! its bounds and start value, and the other parameters tied to it
//! (`a33 = a22`).

use std::sync::Arc;

use pennate_mech::{ActiveModel, Law, ParameterError, ParameterId};

use crate::error::CalibError;

/// One estimated parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// The law parameter it sets (e.g. `k11`, `a22`, `C`, `bf`).
    pub name: String,
    /// Lower bound (the parameter's unit).
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Start value, within the bounds.
    pub start: f64,
    /// Law parameters that take the same value (ties).
    pub tied: Vec<String>,
}

impl Parameter {
    /// A parameter without ties.
    pub fn new(name: &str, lower: f64, upper: f64, start: f64) -> Parameter {
        Parameter {
            name: name.to_string(),
            lower,
            upper,
            start,
            tied: Vec::new(),
        }
    }

    /// Whether `value` sits on a bound: within 1e-9 of the bound interval's
    /// width. A fitted value there is limited by the bound, not by the data, so
    /// its linearised standard error does not describe it.
    pub fn is_at_bound(&self, value: f64) -> bool {
        let tol = 1e-9 * (self.upper - self.lower);
        (value - self.lower).abs() <= tol || (self.upper - value).abs() <= tol
    }

    /// Ties another law parameter to this one (`a33 = a22`).
    pub fn tie(mut self, other: &str) -> Parameter {
        self.tied.push(other.to_string());
        self
    }

    /// Checks bounds and that the law has the parameter (and its ties).
    pub fn validate(&self, law: &dyn Law) -> Result<(), CalibError> {
        self.validate_with(law, None)
    }

    /// Checks bounds and that the law or the active model has the parameter
    /// (and its ties).
    pub fn validate_with(
        &self,
        law: &dyn Law,
        active: Option<&ActiveModel>,
    ) -> Result<(), CalibError> {
        self.check_bounds()?;
        self.slots(law, active).map(|_| ())
    }

    /// Checks the bounds and the start alone (no law needed): finite bounds
    /// with lower < upper and the start between them.
    pub fn check_bounds(&self) -> Result<(), CalibError> {
        if !(self.lower.is_finite() && self.upper.is_finite() && self.lower < self.upper) {
            return Err(self.error(format!(
                "bounds must be finite with lower < upper, got [{}, {}]",
                self.lower, self.upper
            )));
        }
        if !(self.start >= self.lower && self.start <= self.upper) {
            return Err(self.error(format!(
                "start {} is outside the bounds [{}, {}]",
                self.start, self.lower, self.upper
            )));
        }
        Ok(())
    }

    /// Where this parameter and its ties go: law parameters by id, else the
    /// active model's parameters by name (the law's names come first).
    pub fn slots(
        &self,
        law: &dyn Law,
        active: Option<&ActiveModel>,
    ) -> Result<Vec<Slot>, CalibError> {
        std::iter::once(&self.name)
            .chain(&self.tied)
            .map(|n| {
                if let Some(id) = law.parameter_id(n) {
                    return Ok(Slot::Law(id));
                }
                if let Some(c) = active.and_then(|a| a.canonical_name(n)) {
                    return Ok(Slot::Active(c));
                }
                let act = match active {
                    Some(a) => format!(
                        "; its {} active model has {}",
                        a.name(),
                        a.parameter_names().join(", ")
                    ),
                    None => {
                        "; active parameters (t_ref, sigma_max, …) need an [active] model".into()
                    }
                };
                Err(self.error(format!(
                    "the {} law has no parameter `{n}` (it has {}{act})",
                    law.name(),
                    law.parameter_names().join(", ")
                )))
            })
            .collect()
    }

    /// The law parameters this one sets (itself and its ties), parsed once.
    pub fn ids(&self, law: &dyn Law) -> Result<Vec<ParameterId>, CalibError> {
        std::iter::once(&self.name)
            .chain(&self.tied)
            .map(|n| {
                law.parameter_id(n).ok_or_else(|| {
                    self.error(format!(
                        "the {} law has no parameter `{n}` (it has {})",
                        law.name(),
                        law.parameter_names().join(", ")
                    ))
                })
            })
            .collect()
    }

    fn error(&self, message: String) -> CalibError {
        CalibError::Parameter {
            name: self.name.clone(),
            message,
        }
    }

    /// Maps the value to [0, 1] within the bounds.
    pub fn to_unit(&self, v: f64) -> f64 {
        (v - self.lower) / (self.upper - self.lower)
    }

    /// The value at `u` ∈ [0, 1] (clamped) within the bounds.
    pub fn from_unit(&self, u: f64) -> f64 {
        self.lower + u.clamp(0.0, 1.0) * (self.upper - self.lower)
    }
}

/// Where one calibrated value goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// A parameter of the strain-energy law.
    Law(ParameterId),
    /// A parameter of the active tension model, by its name.
    Active(&'static str),
}

/// Where each calibrated value goes in the law: the ids of every parameter and
/// its ties, resolved from their names once per calibration run.
#[derive(Clone, Debug)]
pub struct ParameterMap {
    targets: Vec<Vec<Slot>>,
}

impl ParameterMap {
    /// Resolves the names of `params` in `law` (an error names an unknown one).
    pub fn new(law: &dyn Law, params: &[Parameter]) -> Result<ParameterMap, CalibError> {
        ParameterMap::with_active(law, None, params)
    }

    /// Resolves the names of `params` in `law`, else in the `active` model.
    pub fn with_active(
        law: &dyn Law,
        active: Option<&ActiveModel>,
        params: &[Parameter],
    ) -> Result<ParameterMap, CalibError> {
        let targets = params
            .iter()
            .map(|p| p.slots(law, active))
            .collect::<Result<_, _>>()?;
        Ok(ParameterMap { targets })
    }

    /// Whether any value goes to the active model.
    pub fn has_active(&self) -> bool {
        self.targets
            .iter()
            .flatten()
            .any(|s| matches!(s, Slot::Active(_)))
    }

    /// A copy of the active model `base` with the values of its parameters
    /// applied, checked by the model's rules.
    pub fn apply_active(
        &self,
        base: &ActiveModel,
        values: &[f64],
    ) -> Result<ActiveModel, ParameterError> {
        let mut m = *base;
        for (slots, v) in self.targets.iter().zip(values) {
            for s in slots {
                if let Slot::Active(name) = s {
                    m.set_parameter(name, *v);
                }
            }
        }
        m.validate()?;
        Ok(m)
    }

    /// A copy of `base` with the values applied (ties included), checked by the
    /// law's rules ([`Law::validate`]): calibrated values obey them like the
    /// values of a problem file.
    pub fn apply(&self, base: &dyn Law, values: &[f64]) -> Result<Arc<dyn Law>, ParameterError> {
        let mut law = base.clone_law();
        for (slots, v) in self.targets.iter().zip(values) {
            for s in slots {
                if let Slot::Law(id) = s {
                    law.set_parameter(*id, *v);
                }
            }
        }
        law.validate()?;
        Ok(Arc::from(law))
    }
}

#[cfg(test)]
mod tests {
    use super::Parameter;

    #[test]
    fn a_value_is_at_a_bound_only_within_a_billionth_of_the_interval() {
        let p = Parameter::new("k11", 0.5, 2.5, 1.0);
        // the interval is 2 wide: the tolerance is 2e-9
        assert!(p.is_at_bound(0.5));
        assert!(p.is_at_bound(0.5 + 1.5e-9));
        assert!(!p.is_at_bound(0.5 + 3e-9));
        assert!(p.is_at_bound(2.5 - 1.5e-9));
        assert!(!p.is_at_bound(2.5 - 3e-9));
        assert!(!p.is_at_bound(1.0));
    }
}
