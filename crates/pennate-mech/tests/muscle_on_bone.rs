//! Muscle on bone: a generated spindle (40 mm, belly radii 6 × 5 mm, tricubic
//! Hermite) stretched 10 % while a rigid cylinder standing for the tibia is
//! pushed into its side (the case of benches/contact/spindle_on_bone.toml):
//! no penetration beyond the tolerance, volume kept, and the contact force
//! balancing the end reactions. (The force's value itself is not checked:
//! on this coarse mesh it depends on ε by 10 % — docs/notes/contact.md.)

mod common;

use common::{deformed_volume, law, reaction};
use pennate_mech::{
    Constraint, ContactMethod, ContactPair, FibreSource, Incompressibility, NeoHookean, Problem,
    RigidSurface, Solver, SolverOptions, Target,
};
use pennate_mesh::generate::{Belly, BellyProfile};

/// The spindle stretched 10 % between its end faces (no contact yet).
fn stretched_spindle() -> (pennate_mesh::generate::Generated, Problem) {
    let g = Belly {
        length: 40.0,
        radii: [6.0, 5.0],
        bow: 0.0,
        elements: [4, 1, 4],
        profile: BellyProfile::Spindle { end_fraction: 0.3 },
    }
    .generate();
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [0.0, 0.0, 1.0],
            sheet: [1.0, 0.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![
            Constraint {
                target: Target::Faces(f("origin")),
                displacement: [Some(0.0); 3],
            },
            Constraint {
                target: Target::Faces(f("insertion")),
                displacement: [Some(0.0), Some(0.0), Some(4.0)],
            },
        ],
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g, problem)
}

/// The tibia: a rigid cylinder (R = 10 mm, axis along y) pushed 1.5 mm into
/// the spindle's side (starting 0.5 mm clear), augmented Lagrangian.
fn add_tibia(s: &mut Solver, g: &pennate_mesh::generate::Generated, tolerance: f64) {
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    s.add_contact(ContactPair {
        name: "tibia".into(),
        faces: f("surface"),
        surface: RigidSurface::Cylinder {
            point: [16.5, 0.0, 20.0],
            axis: [0.0, 1.0, 0.0],
            radius: 10.0,
        },
        motion: [-1.5, 0.0, 0.0],
        penalty: 0.05,
        method: ContactMethod::augmented(),
        tolerance,
        quadrature: None,
    })
    .unwrap();
}

#[test]
fn stretched_spindle_against_a_rigid_cylinder_balances_and_keeps_volume() {
    let (g, problem) = stretched_spindle();
    let mut s = Solver::new(problem).unwrap();
    let tolerance = 1e-3;
    add_tibia(&mut s, &g, tolerance);
    let opts = SolverOptions {
        load_steps: 2,
        ..Default::default()
    };
    let sol = s.solve(&opts).unwrap();
    let r = &s.contact_report(&sol)[0];
    assert!(
        r.force[0] < -0.01,
        "the cylinder pushes in −x: {:?}",
        r.force
    );
    assert!(r.contact_area > 0.0);
    assert!(
        r.max_penetration <= tolerance,
        "penetration {}",
        r.max_penetration
    );
    let v0 = s.reference_volume();
    let dv = (deformed_volume(&s, &sol) - v0) / v0;
    assert!(dv.abs() < 1e-9, "volume change {dv:e}");
    // reactions at both ends + contact force = 0 (measured ≤ 5e-12 N)
    for c in 0..3 {
        let ends = reaction(&g, &sol, "origin", c) + reaction(&g, &sol, "insertion", c);
        let balance = ends + r.force[c];
        assert!(
            balance.abs() < 1e-9,
            "component {c}: reactions {ends}, contact {}, balance {balance:e} N",
            r.force[c]
        );
    }
}

/// The cost criterion, in Newton iterations (deterministic, unlike
/// time): the spindle pressed by the tibia takes fewer than twice the
/// iterations of the same stretch without it. 11 against 9 (ninth
/// session: loose passes at 1e-2, no full pass on the intermediate step;
/// 16 against 9 with the fifth session's inexact passes, 22 against 9
/// before them; docs/notes/contact.md).
#[test]
fn contact_costs_less_than_twice_the_newton_iterations_of_the_free_solve() {
    let opts = SolverOptions {
        load_steps: 2,
        ..Default::default()
    };
    let (_, problem) = stretched_spindle();
    let free = Solver::new(problem).unwrap().solve(&opts).unwrap();
    let (g, problem) = stretched_spindle();
    let mut s = Solver::new(problem).unwrap();
    add_tibia(&mut s, &g, 1e-3);
    let pressed = s.solve(&opts).unwrap();
    let (n_free, n_contact) = (free.history.len(), pressed.history.len());
    eprintln!("{n_contact} Newton iterations with contact, {n_free} without");
    assert!(
        n_contact < 2 * n_free,
        "{n_contact} Newton iterations with contact, {n_free} without"
    );
    assert!(s.contact_report(&pressed)[0].max_penetration <= 1e-3);
}
