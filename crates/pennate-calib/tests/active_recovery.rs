//! Active parameters are calibrated like the law's: a Hill-type muscle's
//! peak isometric stress σ_max and optimal fibre stretch λ_opt are recovered
//! from the isometric forces of a block held at four lengths (the thesis's
//! four dorsiflexion positions, whose peak rigor forces stand for the
//! maximum active force), from a start 40 % / 14 % off, the passive law known.
//!
//! The synthetic forces are checked against independent truth where there is
//! one: at the reference length the clamped block stays in its reference
//! state (uniform S = T e₁⊗e₁, p = 0, free lateral faces carry no traction), so
//! the end reaction is σ_max f_L(1) · A exactly.

use std::sync::Arc;

use pennate_calib::{Calibration, CalibrationOptions, Parameter, Position, Target};
use pennate_mech::{
    ActiveModel, Constraint, FibreSource, HillMuscle, Incompressibility, Law, Problem, Solver,
    Target as Where,
};

mod common;
use common::{End, mesh, opts, solver, truth};

const SIGMA_MAX: f64 = 0.25;
const OPTIMAL_STRETCH: f64 = 1.05;
/// The block's cross-section (mm²): 4 × 4.
const AREA: f64 = 16.0;

fn hill(sigma_max: f64, optimal_stretch: f64) -> ActiveModel {
    HillMuscle {
        sigma_max,
        optimal_stretch,
        ..Default::default()
    }
    .into()
}

/// The common block (clamped at x = 0, the end x = 10 mm held at `stretch`)
/// with the active model `active`.
fn active_solver(law: &Arc<dyn Law>, stretch: f64, active: ActiveModel) -> Solver {
    let g = mesh();
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    Solver::new(Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law.clone(),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: Some(active),
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![
            Constraint {
                target: Where::Faces(f("x0")),
                displacement: [Some(0.0); 3],
            },
            Constraint {
                target: Where::Faces(f("x1")),
                displacement: [Some((stretch - 1.0) * 10.0), Some(0.0), Some(0.0)],
            },
        ],
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    })
    .unwrap()
}

#[test]
fn isometric_forces_at_four_lengths_recover_sigma_max_and_the_optimal_stretch() {
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let truth_model = hill(SIGMA_MAX, OPTIMAL_STRETCH);
    let start = (0.15, 0.9);
    let positions: Vec<Position> = [0.95, 1.0, 1.05, 1.1]
        .iter()
        .map(|&l| {
            let mut s = active_solver(&truth(), l, truth_model);
            let sol = s.solve(&opts()).unwrap();
            let measured = s.reaction(&sol, &x1)[0];
            if l == 1.0 {
                let ActiveModel::Hill(h) = truth_model else {
                    unreachable!()
                };
                let exact = SIGMA_MAX * h.force_length(1.0).0 * AREA;
                assert!(
                    (measured - exact).abs() < 1e-9 * exact,
                    "reference-length force {measured} N vs σ_max f_L(1) A = {exact} N"
                );
            }
            Position {
                name: format!("stretch {l}"),
                solver: active_solver(&truth(), l, hill(start.0, start.1)),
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
        base_law: truth(),
        parameters: vec![
            Parameter::new("sigma_max", 0.01, 1.0, start.0),
            Parameter::new("optimal_stretch", 0.7, 1.4, start.1),
        ],
        positions,
        on_iteration: None,
        on_progress: None,
    };
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "active: {:?} = {:?} after {} evaluations, {:.1} s",
        res.names, res.values, res.evaluations, res.seconds
    );
    assert_eq!(res.names, ["sigma_max", "optimal_stretch"]);
    for (v, truth) in res.values.iter().zip([SIGMA_MAX, OPTIMAL_STRETCH]) {
        assert!(((v - truth) / truth).abs() < 1e-6, "{v} vs truth {truth}");
    }
}

#[test]
fn an_active_parameter_needs_an_active_model() {
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let mut cal = Calibration {
        base_law: truth(),
        parameters: vec![Parameter::new("t_ref", 0.01, 1.0, 0.1)],
        positions: vec![Position {
            name: "passive".into(),
            solver: solver(&g, &truth(), &End::Stretch(1.1)),
            targets: vec![Target::Force {
                faces: x1,
                direction: [1.0, 0.0, 0.0],
                measured: 1.0,
            }],
            options: opts(),
            last: None,
        }],
        on_iteration: None,
        on_progress: None,
    };
    let e = cal
        .run(&CalibrationOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("t_ref") && e.contains("[active]"), "{e}");
}

/// Issue 11 §3: calibration against force histories over time. A twitch
/// `a(t) = (t/T) e^(1 − t/T)` (T = 0.05 s; Fuglevand, Winter & Patla 1993) on
/// the block held at two lengths: σ_max and λ_opt are recovered from the two
/// isometric force histories (five times each) from a start 40 % / 14 % off.
/// Independent check of the synthetic data: at the reference length the block
/// stays in its reference state, so every force of that history is
/// σ_max a(t) f_L(1) · A exactly (and zero at rest).
#[test]
fn isometric_twitch_force_histories_recover_sigma_max_and_the_optimal_stretch() {
    use pennate_mech::Level;
    use pennate_mech::history::Waveform;
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let twitch = Waveform::Twitch {
        peak: 1.0,
        peak_time: 0.05,
    };
    let levels: Vec<Level> = [0.0, 0.025, 0.05, 0.1, 0.15]
        .iter()
        .map(|&t| Level {
            load: 1.0,
            activation: twitch.value(t),
        })
        .collect();
    let truth_model = hill(SIGMA_MAX, OPTIMAL_STRETCH);
    let ActiveModel::Hill(h) = truth_model else {
        unreachable!()
    };
    let start = (0.15, 0.9);
    let positions: Vec<Position> = [1.0, 1.1]
        .iter()
        .map(|&l| {
            let mut s = active_solver(&truth(), l, truth_model);
            let mut measured = Vec::new();
            let mut previous = None;
            for &level in &levels {
                let sol = match &previous {
                    None => s.solve_to(level, &opts()).unwrap(),
                    Some(p) => s.solve_next(p, level, &opts()).unwrap(),
                };
                measured.push(s.reaction(&sol, &x1)[0]);
                previous = Some(sol);
            }
            if l == 1.0 {
                for (m, lv) in measured.iter().zip(&levels) {
                    let exact = SIGMA_MAX * lv.activation * h.force_length(1.0).0 * AREA;
                    assert!(
                        (m - exact).abs() < 1e-9 * exact.max(1e-3),
                        "force {m} N vs σ_max a f_L(1) A = {exact} N"
                    );
                }
            }
            Position {
                name: format!("twitch at stretch {l}"),
                solver: active_solver(&truth(), l, hill(start.0, start.1)),
                targets: vec![Target::ForceHistory {
                    faces: x1.clone(),
                    direction: [1.0, 0.0, 0.0],
                    levels: levels.clone(),
                    measured,
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    let mut cal = Calibration {
        base_law: truth(),
        parameters: vec![
            Parameter::new("sigma_max", 0.01, 1.0, start.0),
            Parameter::new("optimal_stretch", 0.7, 1.4, start.1),
        ],
        positions,
        on_iteration: None,
        on_progress: None,
    };
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "twitch histories: {:?} = {:?} after {} evaluations, {:.1} s",
        res.names, res.values, res.evaluations, res.seconds
    );
    for (v, truth) in res.values.iter().zip([SIGMA_MAX, OPTIMAL_STRETCH]) {
        assert!(((v - truth) / truth).abs() < 1e-6, "{v} vs truth {truth}");
    }
}
