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

#[test]
fn stretched_spindle_against_a_rigid_cylinder_balances_and_keeps_volume() {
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
    let mut s = Solver::new(problem).unwrap();
    let tolerance = 1e-3;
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
