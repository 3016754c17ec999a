//! The assembled Newton tangent equals the finite-difference derivative of the
//! residual at deformed states, for every law (the isochoric wrapper
//! included), with follower pressure, active tension and the pressure unknowns.

use std::sync::Arc;

use pennate_mech::{
    ActiveModel, ActiveTension, Constraint, FibreSource, Guccione, HillMuscle, Incompressibility,
    Isochoric, Law, Load, MooneyRivlin, NeoHookean, PoleZero, Problem, Solver, Target,
};
use pennate_mesh::generate::{BoxBasis, generate_box, land_ellipsoid};

fn deformed_state(s: &Solver, amp: f64) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = s
        .reference()
        .values()
        .iter()
        .enumerate()
        .map(|(i, v)| v + amp * (((i * 37) % 11) as f64 / 10.0 - 0.5))
        .collect();
    let p: Vec<f64> = (0..s.spaces().n_p)
        .map(|i| 0.001 * (((i * 13) % 7) as f64 - 3.0))
        .collect();
    (x, p)
}

fn check(problem: Problem, amp: f64) {
    let s = Solver::new(problem).unwrap();
    let (x, p) = deformed_state(&s, amp);
    let n = s.unknowns();
    let cols: Vec<usize> = (0..n).step_by((n / 25).max(1)).chain([n - 1]).collect();
    let err = s.tangent_error(&x, &p, 0.7, &cols, 1e-6);
    assert!(err < 1e-6, "relative tangent error {err:.3e}");
}

fn box_problem(basis: BoxBasis, material: Arc<dyn Law>, active: Option<ActiveModel>) -> Problem {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], basis);
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: material,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.3, 0.1],
            sheet: [0.0, 1.0, 0.0],
        },
        active,
        incompressibility: if basis == BoxBasis::LinearLagrange {
            Incompressibility::ElementPressure
        } else {
            Incompressibility::TrilinearPressure
        },
        constraints: vec![Constraint {
            target: Target::Faces(f("x0")),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![
            Load::Pressure {
                faces: f("z0"),
                pressure: 0.01,
            },
            Load::Pressure {
                faces: f("y1"),
                pressure: 0.005,
            },
        ],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    }
}

#[test]
fn tangent_matches_finite_differences_on_boxes() {
    let laws = [
        law(MooneyRivlin {
            c1: 0.01,
            c2: 0.004,
        }),
        law(Guccione {
            c: 0.002,
            bf: 8.0,
            bt: 2.0,
            bfs: 4.0,
        }),
        law(PoleZero::human(2)),
        // the isochoric wrapper's hand chain rule through Ē (Land problem 2's
        // Guccione constants, and an isotropic inner law)
        law(Isochoric::new(Box::new(Guccione {
            c: 0.01,
            bf: 1.0,
            bt: 1.0,
            bfs: 1.0,
        }))),
        law(Isochoric::new(Box::new(NeoHookean { c1: 0.0123 }))),
    ];
    for basis in [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicHermite,
    ] {
        for m in &laws {
            check(
                box_problem(basis, m.clone(), Some(ActiveTension::default().into())),
                0.02,
            );
        }
    }
}

/// The Hill-type muscle's tension depends on the stretch through the
/// force–length curve (here on its descending and ascending limbs: λ_opt
/// below and above the states' stretches), which enters the tangent as
/// dT/dλ; at the check's load 0.7 the activation is 0.7.
#[test]
fn tangent_with_the_hill_muscle_matches_finite_differences() {
    for optimal_stretch in [0.9, 1.1] {
        let hill = HillMuscle {
            sigma_max: 0.3,
            optimal_stretch,
            ..Default::default()
        };
        for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicHermite] {
            let m = law(NeoHookean { c1: 0.01 });
            check(box_problem(basis, m, Some(hill.into())), 0.02);
        }
    }
}

/// With a force–velocity factor the tension also depends on the stretch
/// through the backward-Euler velocity (λ − λ_prev)/Δt, which adds
/// σ a f_L f_V'/(Δt λ_opt v_max) to dT/dλ; the previous state here is another
/// deformed state, so the Gauss points see shortening and lengthening
/// (both branches of f_V, |v̂| < 1).
#[test]
fn tangent_with_hill_force_velocity_matches_finite_differences() {
    let hill = HillMuscle {
        sigma_max: 0.3,
        optimal_stretch: 1.05,
        max_velocity: Some(10.0),
        ..Default::default()
    };
    for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicHermite] {
        let m = law(NeoHookean { c1: 0.01 });
        let mut s = Solver::new(box_problem(basis, m, Some(hill.into()))).unwrap();
        let (x, p) = deformed_state(&s, 0.02);
        let (previous, _) = deformed_state(&s, -0.015);
        let n = s.unknowns();
        let cols: Vec<usize> = (0..n).step_by((n / 25).max(1)).chain([n - 1]).collect();
        let err = s.tangent_error_timed(previous, 0.01, &x, &p, 0.7, &cols, 1e-6);
        assert!(err < 1e-6, "{basis:?}: relative tangent error {err:.3e}");
    }
}

/// The volumetric penalty beside the pressure adds κ_s J² C⁻¹⊗C⁻¹ to the
/// material tangent (the stress's pressure is p − κ_s (J − 1)).
#[test]
fn tangent_with_volumetric_stabilisation_matches_finite_differences() {
    for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicHermite] {
        let m = law(NeoHookean { c1: 0.01 });
        let mut s = Solver::new(box_problem(basis, m, None)).unwrap();
        s.set_volumetric_stabilisation(0.5);
        let (x, p) = deformed_state(&s, 0.02);
        let n = s.unknowns();
        let cols: Vec<usize> = (0..n).step_by((n / 25).max(1)).chain([n - 1]).collect();
        let err = s.tangent_error(&x, &p, 0.7, &cols, 1e-6);
        assert!(err < 1e-6, "{basis:?}: relative tangent error {err:.3e}");
    }
}

#[test]
fn tangent_matches_finite_differences_on_the_collapsed_ellipsoid() {
    let g = land_ellipsoid([6, 3, 1], BoxBasis::QuadraticLagrange);
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(Guccione {
            c: 0.01,
            bf: 1.0,
            bt: 1.0,
            bfs: 1.0,
        }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Target::Faces(f("base")),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![Load::Pressure {
            faces: f("endocardium"),
            pressure: 0.01,
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    check(problem, 0.05);
}

/// A law as the solver holds it.
fn law(l: impl Law + 'static) -> Arc<dyn Law> {
    Arc::new(l)
}
