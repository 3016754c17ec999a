//! Issue 17: the positions of one mesh and boundary-condition layout share one
//! element geometry, pattern and symbolic LDLᵀ analysis
//! ([`pennate_calib::Setups`]); the calibration is bit for bit that of
//! separate solvers.

mod common;

use common::*;
use pennate_calib::{
    Calibration, CalibrationOptions, CalibrationResult, Position, Setups, Target, distinct_setups,
};
use pennate_mech::Solver;

/// The noisy shape calibration of `tests/common` (4 tendon forces, σ =
/// 0.1 mm) with a fifth position at 10 % stretch measured by its force, its
/// solvers built by `make`.
fn calibration(make: &mut dyn FnMut(pennate_mech::Problem) -> Solver) -> Calibration {
    let g = mesh();
    let faces = surface_faces(&g);
    let start = start_material();
    let mut rng = 12u64.wrapping_add(0x9E3779B97F4A7C15);
    let mut positions: Vec<Position> = [1.0, 2.0, 3.5, 5.0]
        .iter()
        .map(|&n| {
            let mut s = solver(&g, &truth(), &End::Force(n));
            let sol = s.solve(&opts()).unwrap();
            let mut points = sample_surface(&s.deformed_field(&sol), &faces);
            for c in points.iter_mut().flatten() {
                *c += 0.1 * gaussian(&mut rng);
            }
            Position {
                name: format!("force {n} N"),
                solver: make(problem(&g, &start, &End::Force(n))),
                targets: vec![Target::Surface {
                    points,
                    weights: None,
                    faces: faces.clone(),
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    // the stretched position prescribes x = 10 too: another layout
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let mut s = solver(&g, &truth(), &End::Stretch(1.1));
    let sol = s.solve(&opts()).unwrap();
    let measured = s.reaction(&sol, &x1)[0];
    positions.push(Position {
        name: "stretch 1.1".into(),
        solver: make(problem(&g, &start, &End::Stretch(1.1))),
        targets: vec![Target::Force {
            faces: x1,
            direction: [1.0, 0.0, 0.0],
            measured,
        }],
        options: opts(),
        last: None,
    });
    Calibration::new(start, params(), positions)
}

fn run(cal: &mut Calibration) -> CalibrationResult {
    cal.run(&CalibrationOptions::default()).unwrap()
}

#[test]
fn shared_setups_give_the_calibration_of_separate_solvers_bit_for_bit() {
    let mut separate = calibration(&mut |p| Solver::new(p).unwrap());
    let mut setups = Setups::new();
    let mut shared = calibration(&mut |p| setups.solver(p).unwrap());
    let (a, b) = (run(&mut separate), run(&mut shared));
    assert_eq!(a.values, b.values, "parameters");
    assert_eq!(a.evaluations, b.evaluations);
    assert_eq!(a.evaluation.cost, b.evaluation.cost);
    assert_eq!(a.evaluation.surface_rms(), b.evaluation.surface_rms());
    assert_eq!(a.evaluation.residuals, b.evaluation.residuals);
    let (ua, ub) = (a.uncertainty().unwrap(), b.uncertainty().unwrap());
    assert_eq!(ua.standard_errors, ub.standard_errors, "standard errors");
    // the fit is a real one: the truth (0.1, 0.3) within 4 standard errors
    for (k, truth) in [0.1, 0.3].into_iter().enumerate() {
        let z = (a.values[k] - truth) / ua.standard_errors[k];
        assert!(
            z.abs() < 4.0,
            "{k}: {:?} ± {:?}",
            a.values,
            ua.standard_errors
        );
    }
}

#[test]
fn one_symbolic_analysis_per_mesh_and_boundary_layout() {
    let mut setups = Setups::new();
    let mut shared = calibration(&mut |p| setups.solver(p).unwrap());
    assert_eq!(setups.setups().len(), 2, "force positions + the stretch");
    let before: Vec<usize> = distinct_setups(&shared.positions)
        .iter()
        .map(|s| s.symbolic_analyses())
        .collect();
    assert_eq!(before, [0, 0], "nothing analysed before the first solve");
    let result = run(&mut shared);
    assert!(result.evaluations > 10, "{}", result.evaluations);
    let after: Vec<usize> = distinct_setups(&shared.positions)
        .iter()
        .map(|s| s.symbolic_analyses())
        .collect();
    assert_eq!(after, [1, 1], "one analysis per layout over the whole run");
    for p in &shared.positions {
        assert_eq!(p.solver.symbolic_analyses(), 1, "{}", p.name);
    }
    // separate solvers: one analysis each
    let mut separate = calibration(&mut |p| Solver::new(p).unwrap());
    run(&mut separate);
    assert_eq!(distinct_setups(&separate.positions).len(), 5);
    for p in &separate.positions {
        assert_eq!(p.solver.symbolic_analyses(), 1, "{}", p.name);
    }
}

#[test]
fn positions_solved_in_parallel_give_the_serial_calibration_bit_for_bit() {
    // evaluate() solves the positions on rayon's threads, each on its own
    // numeric factor, and gathers them in position order: one thread or two
    // must give the same bits
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut setups = Setups::new();
                let mut cal = calibration(&mut |p| setups.solver(p).unwrap());
                run(&mut cal)
            })
    };
    let (serial, parallel) = (in_pool(1), in_pool(2));
    assert_eq!(serial.values, parallel.values);
    assert_eq!(serial.evaluations, parallel.evaluations);
    assert_eq!(serial.evaluation.residuals, parallel.evaluation.residuals);
    assert_eq!(
        serial.uncertainty().unwrap().standard_errors,
        parallel.uncertainty().unwrap().standard_errors
    );
}
