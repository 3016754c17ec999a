//! What a calibration must tell its user: a run stopped by its iteration limit,
//! changes at an exact optimum that only read absolutely, and bounds the law
//! refuses.

use pennate_calib::objective::Weights;
use pennate_calib::{
    CalibError, CalibrationOptions, ChangeScale, LmOptions, Parameter, sensitivity_table,
};

mod common;
use common::*;

#[test]
fn a_run_stopped_by_its_iteration_limit_says_so() {
    let mut cal = shape_calibration(start_material(), params());
    let res = cal
        .run(&CalibrationOptions {
            lm: LmOptions {
                max_iterations: 1,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
    assert!(!res.converged);
    assert!(
        res.warnings
            .iter()
            .any(|w| w.contains("did not converge") && w.contains("limit 1")),
        "{:?}",
        res.warnings
    );
}

#[test]
fn at_an_exact_optimum_the_changes_are_absolute_with_a_warning() {
    let mut cal = shape_calibration(start_material(), params());
    let table = sensitivity_table(&mut cal, &[0.1, 0.3], 0.1, &Weights::default());
    assert_eq!(table.changes, ChangeScale::Absolute, "{:?}", table.rows);
    assert_eq!(table.warnings.len(), 1);
    for r in &table.rows {
        assert!(
            r.base < 1e-6 && r.change_minus > 0.0 && r.change_plus > 0.0,
            "{r:?}"
        );
        assert_eq!(r.change_plus, r.plus - r.base);
    }
    // away from it, relative as usual
    let table = sensitivity_table(&mut cal, &[0.15, 0.45], 0.1, &Weights::default());
    assert_eq!(table.changes, ChangeScale::Relative);
    assert!(table.warnings.is_empty());
}

#[test]
fn a_bound_the_law_refuses_is_an_error_naming_the_parameter() {
    let params = vec![
        Parameter::new("k11", 0.01, 1.0, 0.15),
        Parameter::new("a11", 0.0, 1.5, 0.45),
    ];
    let mut cal = shape_calibration(start_material(), params);
    let err = cal.run(&CalibrationOptions::default()).err().unwrap();
    let msg = err.to_string();
    assert!(matches!(err, CalibError::Parameter { .. }), "{msg}");
    assert!(
        msg.contains("a11") && msg.contains("lower bound 0") && msg.contains("pole"),
        "{msg}"
    );
}

#[test]
fn a_memory_budget_too_small_for_the_factor_refuses_the_run_with_the_size() {
    let mut cal = shape_calibration(start_material(), params());
    cal.set_memory_budget(Some(1000));
    let msg = cal
        .run(&CalibrationOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        msg.contains("needs") && msg.contains("GB are available"),
        "{msg}"
    );
    // the same calibration with room for its factor runs
    let mut cal = shape_calibration(start_material(), params());
    cal.set_memory_budget(Some(1 << 30));
    assert!(cal.run(&CalibrationOptions::default()).is_ok());
}
