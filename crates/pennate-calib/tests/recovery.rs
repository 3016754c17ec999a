//! Calibration recovers the parameters used to make synthetic measurements, from
//! a start 50 % off, for shape targets and for force targets; a start where no
//! position can be solved is rescued by the multi-start option.

use pennate_calib::objective::Weights;
use pennate_calib::{
    CalibError, Calibration, CalibrationOptions, GlobalStrategy, Parameter, Position, Target,
    sensitivity,
};

mod common;
use common::*;

#[test]
fn shape_targets_recover_the_parameters_to_one_percent() {
    let mut cal = shape_calibration(start_material(), params());
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "shape: {:?} after {} evaluations, {:.1} s, rms {:?}",
        res.values,
        res.evaluations,
        res.seconds,
        res.evaluation.surface_rms()
    );
    assert!(
        ((res.values[0] - 0.1) / 0.1).abs() < 0.01,
        "k11 = {}",
        res.values[0]
    );
    assert!(
        ((res.values[1] - 0.3) / 0.3).abs() < 0.01,
        "a11 = {}",
        res.values[1]
    );
    assert!(res.evaluation.surface_rms().unwrap() < 1e-4);
    // sensitivity: at the optimum, ±10 % moves the objective up
    let rows = sensitivity(&mut cal, &res.values, 0.1, &Weights::default());
    for r in &rows {
        assert!(r.minus > r.base && r.plus > r.base, "{r:?}");
    }
}

/// With noise the truth is not recoverable exactly; the test reports the error
/// and checks it against the standard errors the calibration itself reports
/// (Gauss–Newton covariance), for several noise draws. 0.1 mm is the digitising
/// noise of a good surface scan; the tendon end moves 2–9 mm here. The residual
/// RMS at the optimum must match the noise's normal component (≈ σ: tangential
/// noise is projected away).
#[test]
fn with_noisy_shape_targets_the_recovered_error_is_reported_and_within_its_standard_error() {
    let sigma = 0.1;
    for seed in [11, 12, 13] {
        let mut cal = noisy_shape_calibration(start_material(), params(), sigma, seed);
        let res = cal.run(&CalibrationOptions::default()).unwrap();
        let u = res.uncertainty().expect("standard errors");
        let rms = res.evaluation.surface_rms().unwrap();
        let truth = [0.1, 0.3];
        for k in 0..2 {
            let z = (res.values[k] - truth[k]) / u.standard_errors[k];
            eprintln!(
                "σ = {sigma} mm, seed {seed}: {} = {:.5} ({:+.2} % off truth, SE {:.5}, z = {z:+.2}), RMS {rms:.4} mm, corr {:.3}",
                res.names[k],
                res.values[k],
                100.0 * (res.values[k] - truth[k]) / truth[k],
                u.standard_errors[k],
                u.correlation[(0, 1)]
            );
            assert!(z.abs() < 4.0, "error beyond 4 standard errors");
            assert!(
                ((res.values[k] - truth[k]) / truth[k]).abs() < 0.2,
                "{:?}",
                res.values
            );
        }
        assert!(
            rms > 0.7 * sigma && rms < 1.3 * sigma,
            "RMS {rms} against noise {sigma}"
        );
    }
}

#[test]
fn force_targets_recover_the_parameters_to_one_percent() {
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let positions = [1.04, 1.08, 1.12, 1.16]
        .iter()
        .map(|&l| {
            let mut s = solver(&g, &truth(), &End::Stretch(l));
            let sol = s.solve(&opts()).unwrap();
            let measured = s.reaction(&sol, &x1)[0];
            Position {
                name: format!("stretch {l}"),
                solver: solver(&g, &start_material(), &End::Stretch(l)),
                targets: vec![Target::Force {
                    faces: x1.clone(),
                    direction: [1.0, 0.0, 0.0],
                    measured,
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    let mut cal = Calibration {
        base_law: start_material(),
        parameters: params(),
        positions,
        on_iteration: None,
        on_progress: None,
    };
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "force: {:?} after {} evaluations, {:.1} s",
        res.values, res.evaluations, res.seconds
    );
    assert!(
        ((res.values[0] - 0.1) / 0.1).abs() < 0.01,
        "k11 = {}",
        res.values[0]
    );
    assert!(
        ((res.values[1] - 0.3) / 0.3).abs() < 0.01,
        "a11 = {}",
        res.values[1]
    );
    for p in &res.evaluation.positions {
        let e =
            (p.force_simulated.unwrap() - p.force_measured.unwrap()) / p.force_measured.unwrap();
        assert!(e.abs() < 1e-3, "{}: force error {e}", p.name);
    }
}

/// A fibre pole a11 below the fibre strain every position imposes (stretch
/// 1.10 already gives E11 = 0.105 > 0.08) makes all positions unsolvable by
/// physics, not by luck: the pole-zero energy is unbounded there. (Local
/// descent survives starts where only some positions fail — those are
/// penalised — but with none solved it cannot begin.) The multi-start screen
/// discards such points and recovers the truth.
#[test]
fn a_start_where_positions_pass_the_pole_is_rescued_by_multistart() {
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let mut start = truth().clone_law();
    start.set_parameter_by_name("k11", 0.05);
    start.set_parameter_by_name("a11", 0.08);
    let start: std::sync::Arc<dyn pennate_mech::Law> = std::sync::Arc::from(start);
    let params = vec![
        Parameter::new("k11", 0.01, 1.0, 0.05),
        Parameter::new("a11", 0.05, 1.5, 0.08),
    ];
    let make = || -> Calibration {
        let positions = [1.10, 1.12, 1.14, 1.16]
            .iter()
            .map(|&l| {
                let mut s = solver(&g, &truth(), &End::Stretch(l));
                let sol = s.solve(&opts()).unwrap();
                let measured = s.reaction(&sol, &x1)[0];
                Position {
                    name: format!("stretch {l}"),
                    solver: solver(&g, &start, &End::Stretch(l)),
                    targets: vec![Target::Force {
                        faces: x1.clone(),
                        direction: [1.0, 0.0, 0.0],
                        measured,
                    }],
                    options: opts(),
                    last: None,
                }
            })
            .collect();
        Calibration {
            base_law: start.clone(),
            parameters: params.clone(),
            positions,
            on_iteration: None,
            on_progress: None,
        }
    };
    let local = make().run(&CalibrationOptions::default());
    match local {
        Err(CalibError::StartFailed(reason)) => eprintln!("local descent: {reason}"),
        other => panic!(
            "local descent from a start past the pole must fail to start: {:?}",
            other.map(|r| r.values)
        ),
    }
    let res = make()
        .run(&CalibrationOptions {
            global: GlobalStrategy::MultiStart {
                starts: 8,
                keep: 2,
                seed: 7,
            },
            ..Default::default()
        })
        .unwrap();
    assert!(
        ((res.values[0] - 0.1) / 0.1).abs() < 0.01,
        "k11 {:?}",
        res.values
    );
    assert!(
        ((res.values[1] - 0.3) / 0.3).abs() < 0.01,
        "a11 {:?}",
        res.values
    );
}
