//! Parameters to estimate: a named law parameter, its bounds and start value, and
//! the other law parameters tied to it (`a33 = a22`).

use pennate_mech::Material;

use crate::error::CalibError;

#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// The law parameter it sets (e.g. `k11`, `a22`, `C`, `bf`).
    pub name: String,
    pub lower: f64,
    pub upper: f64,
    pub start: f64,
    /// Law parameters that take the same value (ties).
    pub tied: Vec<String>,
}

impl Parameter {
    pub fn new(name: &str, lower: f64, upper: f64, start: f64) -> Parameter {
        Parameter {
            name: name.to_string(),
            lower,
            upper,
            start,
            tied: Vec::new(),
        }
    }

    pub fn tie(mut self, other: &str) -> Parameter {
        self.tied.push(other.to_string());
        self
    }

    /// Checks bounds and that the law has the parameter (and its ties).
    pub fn validate(&self, material: &Material) -> Result<(), CalibError> {
        let err = |m: String| CalibError::Parameter {
            name: self.name.clone(),
            message: m,
        };
        if !(self.lower.is_finite() && self.upper.is_finite() && self.lower < self.upper) {
            return Err(err(format!(
                "bounds must be finite with lower < upper, got [{}, {}]",
                self.lower, self.upper
            )));
        }
        if !(self.start >= self.lower && self.start <= self.upper) {
            return Err(err(format!(
                "start {} is outside the bounds [{}, {}]",
                self.start, self.lower, self.upper
            )));
        }
        let names: Vec<String> = material.parameters().into_iter().map(|(n, _)| n).collect();
        for n in std::iter::once(&self.name).chain(&self.tied) {
            if !names.contains(n) {
                return Err(err(format!(
                    "the {} law has no parameter `{n}` (it has {})",
                    material.law_name(),
                    names.join(", ")
                )));
            }
        }
        Ok(())
    }

    /// Maps the value to [0, 1] within the bounds.
    pub fn to_unit(&self, v: f64) -> f64 {
        (v - self.lower) / (self.upper - self.lower)
    }

    pub fn from_unit(&self, u: f64) -> f64 {
        self.lower + u.clamp(0.0, 1.0) * (self.upper - self.lower)
    }
}

/// A copy of `base` with the parameter values applied (ties included).
pub fn apply(base: &Material, params: &[Parameter], values: &[f64]) -> Material {
    let mut m = base.clone();
    for (p, v) in params.iter().zip(values) {
        m.set_parameter(&p.name, *v);
        for t in &p.tied {
            m.set_parameter(t, *v);
        }
    }
    m
}
