//! The ultrasound muscle primitive's force calibration, subject by subject
//! (thesis ch. 6; issue 13 §3): the per-stage force errors of a fit, their
//! summary across subjects, and the fitted strain-energy curves the thesis
//! plots (Fig. 6-6).

use std::sync::Arc;

use pennate_mech::Law;

use crate::calibration::{Calibration, CalibrationResult};
use crate::error::CalibError;
use crate::objective::Evaluation;
use crate::parameters::ParameterMap;

/// One subject's fit as the primitive report shows it.
#[derive(Clone, Debug)]
pub struct SubjectSummary {
    /// Measured and computed force per stage.
    pub stages: Vec<StageForce>,
    /// [`rms_error_percent`] of the stages.
    pub rms_error_percent: Option<f64>,
    /// Linearised standard error of each fitted parameter (s² (JᵀJ)⁻¹;
    /// `None` without redundancy or when the data do not determine them).
    pub standard_errors: Option<Vec<f64>>,
    /// The law with the fitted values.
    pub law: Arc<dyn Law>,
}

/// The summary of a finished calibration `res` of `cal`.
pub fn summarise(cal: &Calibration, res: &CalibrationResult) -> Result<SubjectSummary, CalibError> {
    let map = ParameterMap::new(&*cal.base_law, &cal.parameters)?;
    let law = map
        .apply(&*cal.base_law, &res.values)
        .map_err(|e| CalibError::Parameter {
            name: e.parameter.to_string(),
            message: e.to_string(),
        })?;
    let stages = stage_forces(&res.evaluation);
    Ok(SubjectSummary {
        rms_error_percent: rms_error_percent(&stages),
        standard_errors: res.uncertainty().map(|u| u.standard_errors.clone()),
        stages,
        law,
    })
}

/// Measured and computed muscle force at one stretch stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageForce {
    /// The stage's (position's) name.
    pub name: String,
    /// Measured force (N).
    pub measured_n: f64,
    /// Computed force (N); NaN-free: `None` when the stage's solve failed.
    pub computed_n: Option<f64>,
}

impl StageForce {
    /// 100 (computed − measured) / |measured| (%); `None` when the solve failed.
    pub fn error_percent(&self) -> Option<f64> {
        self.computed_n
            .map(|c| 100.0 * (c - self.measured_n) / self.measured_n.abs())
    }
}

/// The stages of an evaluation whose positions carry a force target.
pub fn stage_forces(ev: &Evaluation) -> Vec<StageForce> {
    ev.positions
        .iter()
        .filter_map(|p| {
            Some(StageForce {
                name: p.name.clone(),
                measured_n: p.force_measured?,
                computed_n: p.force_simulated.filter(|_| p.converged),
            })
        })
        .collect()
}

/// The RMS of the stages' relative force errors (%): one subject's fit error.
/// `None` when a stage failed or there is none.
pub fn rms_error_percent(stages: &[StageForce]) -> Option<f64> {
    let e: Option<Vec<f64>> = stages.iter().map(StageForce::error_percent).collect();
    let e = e.filter(|e| !e.is_empty())?;
    Some((e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt())
}

/// Mean and sample standard deviation (n − 1; 0 for one value) of `values` —
/// the thesis's "0.58 ± 0.19 %" across subjects. `None` for no values.
pub fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = if values.len() > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    Some((mean, var.sqrt()))
}

/// W against strain along the fibre (E11 alone) and across it (E22 alone,
/// E33 alone), the other strain components zero (thesis Fig. 6-6).
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyCurves {
    /// The strain samples, from 0 up.
    pub strain: Vec<f64>,
    /// W(E11 = e) (MPa, i.e. mJ/mm³).
    pub w11: Vec<f64>,
    /// W(E22 = e) (MPa).
    pub w22: Vec<f64>,
    /// W(E33 = e) (MPa).
    pub w33: Vec<f64>,
}

/// The largest strain the curves of `laws` share: 0.8 of the smallest pole
/// a11, a22, a33 of any of them (pole-zero laws), at most `cap`.
pub fn curve_strain_limit(laws: &[&dyn Law], cap: f64) -> f64 {
    laws.iter()
        .flat_map(|l| ["a11", "a22", "a33"].map(|n| l.parameter_by_name(n)))
        .flatten()
        .filter(|a| a.is_finite() && *a > 0.0)
        .fold(cap, |m, a| m.min(0.8 * a))
}

/// `samples` (≥ 2) strains evenly from 0 to `max_strain` and the law's W at each
/// (a strain at or past a pole gives `None`).
pub fn energy_curves(law: &dyn Law, max_strain: f64, samples: usize) -> Option<EnergyCurves> {
    let n = samples.max(2);
    let strain: Vec<f64> = (0..n)
        .map(|i| max_strain * i as f64 / (n - 1) as f64)
        .collect();
    let along = |k: usize| -> Option<Vec<f64>> {
        strain
            .iter()
            .map(|&e| {
                let mut v = [0.0; 6];
                v[k] = e;
                law.check_strain(&v).ok()?;
                Some(law.energy_f64(&v)).filter(|w| w.is_finite())
            })
            .collect()
    };
    Some(EnergyCurves {
        w11: along(0)?,
        w22: along(1)?,
        w33: along(2)?,
        strain,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pennate_mech::PoleZero;

    #[test]
    fn energy_curves_follow_the_pole_zero_closed_form() {
        let mut pz = PoleZero::human(1);
        pz.k[0] = 0.1;
        pz.a[0] = 0.6;
        pz.b[0] = 1.0;
        let (k22, a22, b22) = (pz.k[1], pz.a[1], pz.b[1]);
        let lim = curve_strain_limit(&[&pz], 0.5);
        assert_eq!(lim, 0.5f64.min(0.8 * 0.6).min(0.8 * a22).min(0.8 * pz.a[2]));
        let c = energy_curves(&pz, lim, 11).unwrap();
        for (i, &e) in c.strain.iter().enumerate() {
            let w11 = 0.1 * e * e / (0.6 - e);
            let w22 = k22 * e * e / (a22 - e).powf(b22);
            assert!(
                (c.w11[i] - w11).abs() <= 1e-14 * (1.0 + w11),
                "{e}: {} vs {w11}",
                c.w11[i]
            );
            assert!((c.w22[i] - w22).abs() <= 1e-14 * (1.0 + w22), "{e}");
        }
        // past the pole there is no curve
        assert!(energy_curves(&pz, 0.61, 3).is_none());
    }

    #[test]
    fn errors_are_summarised_per_stage_and_across_subjects() {
        let s = |m: f64, c: Option<f64>| StageForce {
            name: "s".into(),
            measured_n: m,
            computed_n: c,
        };
        let stages = [s(2.0, Some(2.02)), s(4.0, Some(3.96))];
        assert!((stages[0].error_percent().unwrap() - 1.0).abs() < 1e-12);
        assert!((rms_error_percent(&stages).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(rms_error_percent(&[s(1.0, None)]), None);
        let (m, sd) = mean_sd(&[0.4, 0.6, 0.8]).unwrap();
        assert!((m - 0.6).abs() < 1e-12 && (sd - 0.2).abs() < 1e-12);
        assert_eq!(mean_sd(&[]), None);
    }
}
