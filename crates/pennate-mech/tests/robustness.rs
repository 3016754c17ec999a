//! Pole crossing, inverted elements and Newton divergence: each is provoked, then
//! recovered by step cutting, or reported clearly when it cannot be.

mod common;
use common::law;

use common::faces;
use std::sync::Arc;

use pennate_mech::{
    Constraint, FibreSource, Guccione, Incompressibility, Law, Load, MechError, NeoHookean,
    PoleZero, Problem, Solver, SolverOptions, Target,
};
use pennate_mesh::ValueLabel;
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

/// A 2×1×1 block with symmetry planes x0, y0, z0 and either a prescribed end
/// displacement or a total end force on x1 (fibres along x).
fn block(material: Arc<dyn Law>, end: Result<f64, f64>) -> (Generated, Problem) {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::QuadraticLagrange);
    let mut constraints = vec![
        Constraint {
            target: Target::Faces(faces(&g, "x0")),
            displacement: [Some(0.0), None, None],
        },
        Constraint {
            target: Target::Faces(faces(&g, "y0")),
            displacement: [None, Some(0.0), None],
        },
        Constraint {
            target: Target::Faces(faces(&g, "z0")),
            displacement: [None, None, Some(0.0)],
        },
    ];
    let mut loads = vec![];
    match end {
        Ok(disp) => constraints.push(Constraint {
            target: Target::Faces(faces(&g, "x1")),
            displacement: [Some(disp), None, None],
        }),
        Err(force) => loads.push(Load::FaceForce {
            faces: faces(&g, "x1"),
            force: [force, 0.0, 0.0],
        }),
    }
    let p = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: material,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints,
        loads,
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g, p)
}

fn nominal_stress(m: &Arc<dyn Law>, lambda: f64) -> f64 {
    let e11 = 0.5 * (lambda * lambda - 1.0);
    let e22 = 0.5 * (1.0 / lambda - 1.0);
    let d = m.derivatives(&[e11, e22, e22, 0.0, 0.0, 0.0]).unwrap();
    lambda * d.gradient[0] - d.gradient[1] / (lambda * lambda)
}

fn end_stretch(g: &Generated, x: &[f64]) -> f64 {
    let n = g.mesh.group("x1").unwrap().nodes[0];
    x[g.coordinates.dof(n, 0, ValueLabel::Value, 0).unwrap()] / 2.0
}

/// Why trial states were rejected by the line search and why increments
/// were halved, in the order they happened.
fn reasons(sol: &pennate_mech::Solution) -> Vec<String> {
    sol.history
        .iter()
        .flat_map(|r| r.rejected.iter())
        .chain(sol.cut_reasons.iter())
        .map(|r| r.to_string())
        .collect()
}

fn one_step(max_iterations: usize) -> SolverOptions {
    SolverOptions {
        load_steps: 1,
        max_iterations,
        ..Default::default()
    }
}

#[test]
fn pole_crossing_iterate_is_rejected_and_the_step_recovers() {
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.2;
    let m = law(pz);
    // the force that holds E11 = 0.18, close to the pole 0.2; the reference
    // tangent's linear prediction overshoots the pole by far
    let lambda = (1.0f64 + 2.0 * 0.18).sqrt();
    let force = nominal_stress(&m, lambda) * 1.0;
    let (g, p) = block(m, Err(force));
    let mut s = Solver::new(p).unwrap();
    let sol = s.solve(&one_step(25)).unwrap();
    let why = reasons(&sol);
    assert!(
        why.iter().any(|r| r.contains("pole")),
        "the overshoot past the pole must have been cut back, for the pole: {why:?}"
    );
    let got = end_stretch(&g, &sol.x);
    assert!((got - lambda).abs() < 1e-8, "stretch {got} vs {lambda}");
}

#[test]
fn an_unreachable_pole_is_reported_with_element_point_component_and_pole() {
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.1;
    // prescribed stretch 1.2 needs E11 = 0.22 > a11 = 0.1: no solution exists
    let (_, p) = block(law(pz), Ok(0.4));
    let mut s = Solver::new(p).unwrap();
    let err = s.solve(&one_step(25)).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, MechError::StepFailed { .. }), "{msg}");
    for needle in ["element", "Gauss point", "E11", "pole", "a = 0.100000"] {
        assert!(msg.contains(needle), "message lacks `{needle}`: {msg}");
    }
}

#[test]
fn an_inverted_trial_state_is_cut_back_and_recovered() {
    let m = law(NeoHookean { c1: 0.01 });
    // compressive force for λ = 0.5: the linear predictor (initial modulus 6c1)
    // asks for λ ≈ −0.17, an inverted element
    let force = nominal_stress(&m, 0.5);
    let (g, p) = block(m, Err(force));
    let mut s = Solver::new(p).unwrap();
    let sol = s.solve(&one_step(40)).unwrap();
    let why = reasons(&sol);
    assert!(
        why.iter().any(|r| r.contains("inverted")),
        "the inverted trial state must have been cut back, as inverted: {why:?}"
    );
    let got = end_stretch(&g, &sol.x);
    assert!((got - 0.5).abs() < 1e-8, "stretch {got}");
}

#[test]
fn newton_that_cannot_converge_in_time_is_recovered_by_step_halving() {
    let m = law(Guccione {
        c: 0.002,
        bf: 30.0,
        bt: 2.0,
        bfs: 4.0,
    });
    let lambda = 1.25;
    let force = nominal_stress(&m, lambda);
    let (g, p) = block(m, Err(force));
    let mut s = Solver::new(p).unwrap();
    // four iterations are not enough for the exponential law in one step
    let sol = s.solve(&one_step(4)).unwrap();
    assert!(sol.cuts > 0, "expected halved load steps");
    assert!(
        sol.cut_reasons
            .iter()
            .all(|r| r.to_string().contains("did not converge in 4 iterations")),
        "{:?}",
        sol.cut_reasons
    );
    let got = end_stretch(&g, &sol.x);
    assert!((got - lambda).abs() < 1e-7, "stretch {got}");
}

#[test]
fn a_mechanism_is_reported_as_missing_boundary_conditions() {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::QuadraticLagrange);
    let p = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        // only x is held: the block can slide in y and z
        constraints: vec![Constraint {
            target: Target::Faces(faces(&g, "x0")),
            displacement: [Some(0.0), None, None],
        }],
        loads: vec![Load::FaceForce {
            faces: faces(&g, "x1"),
            force: [0.01, 0.0, 0.0],
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let msg = Solver::new(p)
        .err()
        .expect("must refuse a mechanism")
        .to_string();
    assert!(msg.contains("boundary conditions"), "{msg}");
    assert!(
        msg.contains("translation in y") && msg.contains("translation in z"),
        "{msg}"
    );
}

#[test]
fn a_warm_start_after_a_parameter_change_finds_the_new_solution() {
    let (g, p) = block(law(NeoHookean { c1: 0.01 }), Err(0.01));
    let mut s = Solver::new(p).unwrap();
    let first = s.solve(&one_step(25)).unwrap();
    s.set_law(law(NeoHookean { c1: 0.012 })).unwrap();
    let warm = s.solve_warm(&first, &one_step(25)).unwrap();
    let cold = s.solve(&one_step(25)).unwrap();
    let (lw, lc) = (end_stretch(&g, &warm.x), end_stretch(&g, &cold.x));
    assert!((lw - lc).abs() < 1e-10, "warm {lw} vs cold {lc}");
    assert!(
        (lw - end_stretch(&g, &first.x)).abs() > 1e-4,
        "the stiffer law must stretch less"
    );
    assert!(warm.history.len() < cold.history.len() + 2);
}

#[test]
fn an_unreachable_pole_is_a_typed_reason_with_position_and_load() {
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.1;
    let (_, p) = block(law(pz), Ok(0.4));
    let mut s = Solver::new(p).unwrap();
    let err = s.solve(&one_step(25)).unwrap_err();
    let msg = err.to_string();
    let MechError::StepFailed {
        reason:
            pennate_mech::Rejection::Pole {
                at,
                component,
                pole,
                ..
            },
        attempted,
        ..
    } = &err
    else {
        panic!("expected a pole: {msg}");
    };
    assert_eq!((*component, *pole), (0, 0.1));
    assert!(at.position.iter().all(|v| v.is_finite()), "{at:?}");
    // the message says where in mm and which load was tried
    let pos = format!(
        "at {:.3}, {:.3}, {:.3} mm",
        at.position[0], at.position[1], at.position[2]
    );
    assert!(msg.contains(&pos), "{msg}");
    assert!(
        msg.contains(&format!("towards load {attempted:.4}")),
        "{msg}"
    );
}

/// A factor larger than the memory budget is refused before the numeric
/// factorisation, saying what it needed and what was available (issue 16
/// §3); the same problem solves within a generous budget, and without one.
#[test]
fn a_factor_above_the_memory_budget_is_refused_with_the_size_it_needs() {
    let m = law(PoleZero::human(1));
    let (_, p) = block(m.clone(), Err(0.01));
    let mut s = Solver::new(p).unwrap();
    s.set_memory_budget(Some(1000));
    let e = s.solve(&one_step(25)).unwrap_err().to_string();
    assert!(
        e.contains("needs") && e.contains("GB") && e.contains("0.00 GB are available"),
        "{e}"
    );
    let (_, p) = block(m, Err(0.01));
    let mut s = Solver::new(p).unwrap();
    s.set_memory_budget(Some(1 << 30));
    assert!(s.solve(&one_step(25)).is_ok());
}
