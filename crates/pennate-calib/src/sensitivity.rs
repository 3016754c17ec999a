//! Sensitivity of the objective to each parameter: the change in the objective when
//! one parameter moves by ±δ (the thesis's Table 5-5 uses δ = 10 %), and the local
//! normalised sensitivity from the Jacobian.

use crate::calibration::Calibration;
use crate::objective::Weights;

#[derive(Clone, Debug, PartialEq)]
pub struct SensitivityRow {
    pub name: String,
    pub value: f64,
    /// Objective (√Σr²; the RMS in mm for surface targets) at −δ, at the value, at +δ.
    pub minus: f64,
    pub base: f64,
    pub plus: f64,
    /// Relative changes of the objective (%).
    pub change_minus_percent: f64,
    pub change_plus_percent: f64,
    /// Local normalised sensitivity (θ/f) ∂f/∂θ from central differences of ±δ.
    pub normalised: f64,
}

/// Perturbs each parameter by the fraction `delta` (e.g. 0.1) around `values`.
pub fn sensitivity(
    cal: &mut Calibration,
    values: &[f64],
    delta: f64,
    weights: &Weights,
) -> Vec<SensitivityRow> {
    let f = |cal: &mut Calibration, v: &[f64]| cal.evaluate(v, weights).cost.sqrt();
    let base = f(cal, values);
    let mut rows = Vec::new();
    for k in 0..values.len() {
        let mut vm = values.to_vec();
        let mut vp = values.to_vec();
        vm[k] *= 1.0 - delta;
        vp[k] *= 1.0 + delta;
        let minus = f(cal, &vm);
        let plus = f(cal, &vp);
        // return the warm starts to the base point for the next parameter
        let _ = f(cal, values);
        let pc = |x: f64| 100.0 * (x - base) / base.max(1e-300);
        rows.push(SensitivityRow {
            name: cal.parameters[k].name.clone(),
            value: values[k],
            minus,
            base,
            plus,
            change_minus_percent: pc(minus),
            change_plus_percent: pc(plus),
            normalised: (plus - minus) / (2.0 * delta) / base.max(1e-300),
        });
    }
    rows
}
