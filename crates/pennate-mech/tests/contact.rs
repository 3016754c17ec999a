//! Frictionless contact against rigid analytic surfaces: the consistent
//! tangent against finite differences, a block pressed onto a rigid plane
//! (uniform state, exact reaction, zero penetration with the augmented
//! Lagrangian, penetration p/ε with the penalty), refusal of bad pairs.

mod common;

use common::{faces, law, reaction};
use pennate_mech::{
    Constraint, ContactMethod, ContactPair, ContactRelaxation, FibreSource, Load, NeoHookean,
    Problem, Rejection, RigidSurface, Solver, SolverOptions, Target,
};
use pennate_mesh::ValueLabel::Value;
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

const C1: f64 = 0.01;

fn block(counts: [usize; 3], basis: BoxBasis) -> (Generated, Problem) {
    let g = generate_box([1.0, 1.0, 1.0], counts, basis);
    let constraints = vec![
        Constraint {
            target: Target::Faces(faces(&g, "x0")),
            displacement: [Some(0.0), None, None],
        },
        Constraint {
            target: Target::Faces(faces(&g, "y0")),
            displacement: [None, Some(0.0), None],
        },
        Constraint {
            target: Target::Faces(faces(&g, "z1")),
            displacement: [None, None, Some(0.0)],
        },
    ];
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: C1 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: common::incompressibility_for(basis),
        constraints,
        loads: Vec::<Load>::new(),
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g, problem)
}

fn plane_pair(g: &Generated, lift: f64, penalty: f64, method: ContactMethod) -> ContactPair {
    ContactPair {
        name: "floor".into(),
        faces: faces(g, "z0"),
        surface: RigidSurface::Plane {
            point: [0.0, 0.0, 0.0],
            normal: [0.0, 0.0, 1.0],
        },
        motion: [0.0, 0.0, lift],
        penalty,
        method,
        tolerance: 1e-10,
        quadrature: None,
    }
}

/// Nominal stress (MPa) of incompressible neo-Hookean uniaxial stretch λ:
/// P = μ (λ − λ⁻²), μ = 2 c1.
fn nominal_stress(stretch: f64) -> f64 {
    2.0 * C1 * (stretch - stretch.powi(-2))
}

fn options(steps: usize) -> SolverOptions {
    SolverOptions {
        load_steps: steps,
        ..Default::default()
    }
}

/// The bottom of the block is lifted by 0.2 mm by a rigid frictionless plane:
/// uniaxial compression λ = 0.8 exactly (no penetration), lateral stretch
/// λ^-1/2 everywhere, reaction and contact force = μ(λ − λ⁻²)·A₀.
#[test]
fn block_on_plane_augmented_lagrangian_is_exact() {
    for basis in [BoxBasis::LinearLagrange, BoxBasis::QuadraticLagrange] {
        let (g, problem) = block([2, 2, 2], basis);
        let mut s = Solver::new(problem).unwrap();
        s.add_contact(plane_pair(&g, 0.2, 1.0, ContactMethod::augmented()))
            .unwrap();
        let sol = s.solve(&options(2)).unwrap();
        let r = &s.contact_report(&sol)[0];
        assert!(
            r.max_penetration < 1e-9,
            "{basis:?}: penetration {:.3e} mm",
            r.max_penetration
        );
        let exact = -nominal_stress(0.8); // N over A₀ = 1 mm²
        assert!(
            (r.force[2] - exact).abs() < 1e-8 * exact,
            "{basis:?}: contact force {} vs {exact}",
            r.force[2]
        );
        assert!(r.force[0].abs() < 1e-12 && r.force[1].abs() < 1e-12);
        let top = reaction(&g, &sol, "z1", 2);
        assert!((top + exact).abs() < 1e-8 * exact, "reaction {top}");
        // uniform state: every node at X scaled by (λ^-1/2, λ^-1/2) laterally and
        // z ↦ 1 − λ (1 − Z)
        let lateral = 0.8f64.powf(-0.5);
        let reference = s.reference();
        let x0 = reference.values();
        for node in 0..g.mesh.node_count() {
            let dof = |c: usize| reference.node_parameters(node)[c].0;
            let (dx, dz) = (dof(0), dof(2));
            let z = 1.0 - 0.8 * (1.0 - x0[dz]);
            assert!(
                (sol.x[dx] - lateral * x0[dx]).abs() < 1e-8,
                "x at node {node}"
            );
            assert!((sol.x[dz] - z).abs() < 1e-8, "z at node {node}");
        }
        // the Cauchy pressure on the current area: P·A₀/a = |P| λ
        for p in &r.points {
            let cauchy = exact * 0.8;
            assert!((p.pressure - cauchy).abs() < 1e-7 * cauchy);
        }
        assert!((r.contact_area - lateral * lateral).abs() < 1e-8);
        // the tangent at the converged state (multipliers > 0) is consistent
        let n_free = s.unknowns();
        let cols: Vec<usize> = (0..n_free).step_by(3).collect();
        let err = s.tangent_error(&sol.x, &sol.p, 1.0, &cols, 1e-7);
        assert!(err < 1e-6, "{basis:?}: tangent error {err:.3e}");
    }
}

/// The pure penalty lets the block penetrate by p/ε: the stretch is
/// (1 − 0.2 + g) and the penetration the stress over ε, to round-off, and it
/// falls as 1/ε.
#[test]
fn block_on_plane_penalty_penetrates_by_pressure_over_penalty() {
    let mut depths = Vec::new();
    for penalty in [1.0, 10.0, 100.0] {
        let (g, problem) = block([1, 1, 2], BoxBasis::LinearLagrange);
        let mut s = Solver::new(problem).unwrap();
        s.add_contact(plane_pair(&g, 0.2, penalty, ContactMethod::Penalty))
            .unwrap();
        let sol = s.solve(&options(2)).unwrap();
        let r = &s.contact_report(&sol)[0];
        let depth = r.max_penetration;
        let stretch = 0.8 + depth;
        let stress = -nominal_stress(stretch);
        assert!(
            (depth - stress / penalty).abs() < 1e-10,
            "ε = {penalty}: penetration {depth} vs p/ε = {}",
            stress / penalty
        );
        assert!((r.force[2] - stress).abs() < 1e-9 * stress);
        let top = reaction(&g, &sol, "z1", 2);
        assert!((top + r.force[2]).abs() < 1e-9 * stress);
        depths.push(depth);
    }
    // first order in 1/ε: ×10 penalty → ~÷10 penetration
    for w in depths.windows(2) {
        let ratio = w[0] / w[1];
        assert!(ratio > 8.0 && ratio < 10.5, "ratio {ratio}");
    }
}

/// The contact tangent (ε n nᵀ and the curvature term −p ∂²g/∂x²) matches the
/// finite-difference derivative of the residual at perturbed, penetrating
/// states, for plane, cylinder and sphere, trilinear, triquadratic and
/// Hermite faces.
#[test]
fn contact_tangent_matches_finite_differences() {
    let surfaces = [
        RigidSurface::Plane {
            point: [0.0, 0.0, -0.05],
            normal: [0.0, 0.0, 1.0],
        },
        RigidSurface::Cylinder {
            point: [0.0, 0.5, -2.05],
            axis: [1.0, 0.0, 0.0],
            radius: 2.0,
        },
        RigidSurface::Sphere {
            centre: [1.0, 0.5, -10.05],
            radius: 10.0,
        },
    ];
    let bases = [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicHermite,
    ];
    for basis in bases {
        for surface in &surfaces {
            let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], basis);
            let problem = Problem {
                mesh: g.mesh.clone(),
                reference: g.coordinates.clone(),
                law: law(NeoHookean { c1: C1 }),
                fibres: FibreSource::Uniform {
                    fibre: [1.0, 0.0, 0.0],
                    sheet: [0.0, 1.0, 0.0],
                },
                active: None,
                incompressibility: common::incompressibility_for(basis),
                constraints: vec![Constraint {
                    target: Target::Faces(faces(&g, "x0")),
                    displacement: [Some(0.0); 3],
                }],
                loads: vec![],
                quadrature: None,
                pressure_datum: None,
                volumetric_stabilisation: None,
            };
            let mut s = Solver::new(problem).unwrap();
            s.add_contact(ContactPair {
                name: "bone".into(),
                faces: faces(&g, "z0"),
                surface: surface.clone(),
                motion: [0.0, 0.0, 0.2],
                penalty: 0.1,
                method: ContactMethod::Penalty,
                tolerance: 1e-6,
                quadrature: None,
            })
            .unwrap();
            let x: Vec<f64> = s
                .reference()
                .values()
                .iter()
                .enumerate()
                .map(|(i, v)| v + 0.01 * (((i * 37) % 11) as f64 / 10.0 - 0.5))
                .collect();
            let p: Vec<f64> = (0..s.spaces().n_p).map(|i| 1e-3 * (i % 3) as f64).collect();
            let n = s.unknowns();
            let cols: Vec<usize> = (0..n).collect();
            let err = s.tangent_error(&x, &p, 0.7, &cols, 1e-6);
            assert!(
                err < 1e-6,
                "{basis:?} {}: tangent error {err:.3e}",
                surface.kind()
            );
            // the contact is active at the perturbed state
            let sol = s.state_at(x, p, s.ramp_level(0.7)).unwrap();
            let r = &s.contact_report(&sol)[0];
            assert!(r.force[2] > 0.0 && r.points.iter().all(|q| q.gap < 0.0));
        }
    }
}

/// Bad pairs are refused before the solve, naming the pair and the key.
#[test]
fn bad_contact_pairs_are_refused() {
    let (g, problem) = block([1, 1, 1], BoxBasis::LinearLagrange);
    let mut s = Solver::new(problem).unwrap();
    let ok = plane_pair(&g, 0.2, 1.0, ContactMethod::augmented());
    let refuse = |s: &mut Solver, pair: ContactPair| s.add_contact(pair).unwrap_err().to_string();
    let mut p = ok.clone();
    p.surface = RigidSurface::Cylinder {
        point: [0.0, f64::NAN, 0.0],
        axis: [1.0, 0.0, 0.0],
        radius: 1.0,
    };
    let e = refuse(&mut s, p);
    assert!(e.contains("'floor'") && e.contains("point"), "{e}");
    let mut p = ok.clone();
    p.penalty = 0.0;
    assert!(refuse(&mut s, p).contains("penalty"));
    let mut p = ok.clone();
    p.faces.clear();
    assert!(refuse(&mut s, p).contains("no faces"));
    // the plane 0.1 mm inside the body at the start
    let mut p = ok.clone();
    p.surface = RigidSurface::Plane {
        point: [0.0, 0.0, 0.1],
        normal: [0.0, 0.0, 1.0],
    };
    let e = refuse(&mut s, p);
    assert!(e.contains("overlaps the plane by 1.0000e-1 mm"), "{e}");
    // an interior face (two elements share it)
    let (g2, problem2) = block([1, 1, 2], BoxBasis::LinearLagrange);
    let mut s2 = Solver::new(problem2).unwrap();
    let mut p = plane_pair(&g2, 0.2, 1.0, ContactMethod::Penalty);
    p.faces = vec![pennate_mesh::FaceRef::new(0, 2, 1)];
    assert!(refuse(&mut s2, p).contains("not on the boundary"));
    assert!(s.contact_pairs().is_empty());
    s.add_contact(ok).unwrap();
    assert_eq!(s.contact_pairs().len(), 1);
}

/// A pair whose surface never reaches the body changes nothing: the solution
/// is the one without the pair, bit for bit.
#[test]
fn distant_pair_changes_nothing() {
    let (g, problem) = block([2, 1, 1], BoxBasis::LinearLagrange);
    let pull = Constraint {
        target: Target::Faces(faces(&g, "x1")),
        displacement: [Some(0.2), None, None],
    };
    let mut problem = problem;
    problem.constraints.push(pull);
    let mut plain = Solver::new(problem.clone()).unwrap();
    let a = plain.solve(&options(1)).unwrap();
    let mut with = Solver::new(problem).unwrap();
    let mut pair = plane_pair(&g, 0.0, 1.0, ContactMethod::augmented());
    pair.surface = RigidSurface::Plane {
        point: [0.0, 0.0, -5.0],
        normal: [0.0, 0.0, 1.0],
    };
    with.add_contact(pair).unwrap();
    let b = with.solve(&options(1)).unwrap();
    assert_eq!(a.x, b.x);
    assert_eq!(a.history.len(), b.history.len());
    let r = &with.contact_report(&b)[0];
    assert_eq!(r.force, [0.0; 3]);
    assert_eq!(r.contact_area, 0.0);
}

/// An increment whose multipliers do not settle within `max_updates` is cut
/// and retried like any failed increment, the reason recorded; with no
/// update allowed at all the solve fails naming the contact. Three plain
/// Uzawa updates do not reach the 1e-6 mm tolerance here (so the plain
/// update is set); Aitken's relaxation (the default) does — the uniform
/// block's gap error is one mode, which the second relaxed update removes
/// (`relax.rs`) — so the same pair then solves with no cut.
#[test]
fn unsettled_augmentation_cuts_the_step_and_says_why() {
    let (g, problem) = block([1, 1, 1], BoxBasis::LinearLagrange);
    let mut pair = plane_pair(
        &g,
        0.2,
        1.0,
        ContactMethod::AugmentedLagrangian { max_updates: 3 },
    );
    pair.tolerance = 1e-6;
    let mut relaxed = Solver::new(problem.clone()).unwrap();
    relaxed.add_contact(pair.clone()).unwrap();
    let sol = relaxed.solve(&options(1)).unwrap();
    assert_eq!(sol.cuts, 0, "{:?}", sol.cut_reasons);
    assert!(relaxed.contact_report(&sol)[0].max_penetration <= 1e-6);
    let mut s = Solver::new(problem.clone()).unwrap();
    s.set_contact_relaxation(ContactRelaxation::Plain);
    s.add_contact(pair.clone()).unwrap();
    let sol = s.solve(&options(1)).unwrap();
    assert!(!sol.cut_reasons.is_empty());
    for why in &sol.cut_reasons {
        assert!(
            matches!(why, Rejection::ContactUpdates { updates: 3, .. }),
            "{why:?}"
        );
        assert!(why.to_string().contains("augmented-Lagrangian updates"));
    }
    let r = &s.contact_report(&sol)[0];
    assert!(r.max_penetration <= 1e-6, "{}", r.max_penetration);
    // no update allowed: every increment fails, the error says why
    let mut s = Solver::new(problem).unwrap();
    pair.method = ContactMethod::AugmentedLagrangian { max_updates: 0 };
    s.add_contact(pair).unwrap();
    let e = s.solve(&options(1)).unwrap_err().to_string();
    assert!(e.contains("contact not settled"), "{e}");
}

/// The contact fields of the solution region on the penalty block (uniform
/// state): `contact_gap` at every slave node is the uniform penetration −p/ε,
/// at the top nodes the distance 1 − lift of the top to the lifted plane;
/// `contact_pressure` is the Cauchy pressure |P|λ at every slave node and 0
/// on the nodes off the slave faces; trilinear, triquadratic and Hermite.
#[test]
fn contact_fields_carry_the_uniform_gap_and_pressure() {
    let penalty = 10.0;
    for basis in [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicHermite,
    ] {
        let (g, problem) = block([1, 1, 2], basis);
        let mut s = Solver::new(problem).unwrap();
        s.add_contact(plane_pair(&g, 0.2, penalty, ContactMethod::Penalty))
            .unwrap();
        let sol = s.solve(&options(2)).unwrap();
        let depth = s.contact_report(&sol)[0].max_penetration;
        let nominal = -nominal_stress(0.8 + depth);
        assert!((depth - nominal / penalty).abs() < 1e-9, "{basis:?}");
        let cauchy = nominal * (0.8 + depth);
        let region = s.solution_region(&sol).unwrap();
        let field = |name: &str| region.fields.iter().find(|f| f.name == name).unwrap();
        let (gap, pressure) = (field("contact_gap"), field("contact_pressure"));
        assert_eq!(gap.component_names(), ["floor"]);
        let (mut slave, mut top) = (0, 0);
        let x0 = s.reference();
        for node in 0..g.mesh.node_count() {
            if !gap.is_defined_at_node(node) {
                continue;
            }
            let value = |f: &pennate_mesh::Field, c| f.node_value(node, c, Value, 0).unwrap();
            let (z0, g_n, p_n) = (value(x0, 2), value(gap, 0), value(pressure, 0));
            if z0.abs() < 1e-12 {
                slave += 1;
                assert!(
                    (g_n + depth).abs() < 1e-9,
                    "{basis:?}: gap {g_n} at node {node}"
                );
                assert!(
                    (p_n - cauchy).abs() < 1e-7 * cauchy,
                    "{basis:?}: pressure {p_n} vs {cauchy} at node {node}"
                );
            } else {
                assert_eq!(p_n, 0.0, "{basis:?}: pressure off the slave faces");
                if (z0 - 1.0).abs() < 1e-12 {
                    top += 1;
                    assert!((g_n - 0.8).abs() < 1e-9, "{basis:?}: top gap {g_n}");
                }
            }
        }
        assert_eq!((slave, top), (4, 4), "{basis:?}: corner nodes");
    }
}
