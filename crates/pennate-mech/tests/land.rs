//! Land et al. 2015 (Proc. R. Soc. A 471:20150641), problem 1: a 10 × 1 × 1 mm
//! Guccione beam clamped at x = 0 under a follower pressure of 0.004 kPa on its
//! bottom face. Published consensus for the deformed z of (10, 0.5, 1): 4.17 mm,
//! accepted range 4.14–4.20 mm.

mod common;
use common::law;

use common::faces;
use pennate_mech::{
    Constraint, FibreSource, Guccione, Incompressibility, Load, Problem, Solver, SolverOptions,
    Target,
};
use pennate_mesh::generate::{BoxBasis, generate_box};

pub fn land_beam(basis: BoxBasis, counts: [usize; 3]) -> (f64, usize, f64) {
    let g = generate_box([10.0, 1.0, 1.0], counts, basis);
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(Guccione {
            c: 0.002,
            bf: 8.0,
            bt: 2.0,
            bfs: 4.0,
        }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Target::Faces(faces(&g, "x0")),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![Load::Pressure {
            faces: faces(&g, "z0"),
            pressure: 0.004e-3,
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let t0 = std::time::Instant::now();
    let mut s = Solver::new(problem).unwrap();
    eprintln!("setup {:.2} s", t0.elapsed().as_secs_f64());
    let n = s.unknowns();
    let t = std::time::Instant::now();
    let sol = s
        .solve(&SolverOptions {
            load_steps: std::env::var("LAND_STEPS")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(1),
            ..Default::default()
        })
        .unwrap();
    let t1 = std::time::Instant::now();
    let z = s.deformed_position(&sol, [10.0, 0.5, 1.0]).unwrap()[2];
    eprintln!("probe {:.3} s", t1.elapsed().as_secs_f64());
    eprintln!(
        "Land beam {basis:?} {counts:?}: z = {z:.5} mm, {n} unknowns, {} Newton iterations, {:.2} s",
        sol.history.len(),
        t.elapsed().as_secs_f64()
    );
    (z, n, t.elapsed().as_secs_f64())
}

#[test]
fn land_problem_1_q2q1_10x1x1_and_20x2x2() {
    // beside the published band, FEniCSx's numbers for the same Q2/Q1 meshes
    // (issue 4; ../shared/peers/land_beam_dolfinx.py): same discretisation,
    // so the same answer to the solvers' tolerance
    for (counts, fenicsx) in [([10, 1, 1], 4.1575), ([20, 2, 2], 4.1695)] {
        let (z, _, _) = land_beam(BoxBasis::QuadraticLagrange, counts);
        assert!((4.14..=4.20).contains(&z), "{counts:?}: z = {z}");
        assert!(
            (z - fenicsx).abs() < 5e-4,
            "{counts:?}: z = {z} vs FEniCSx {fenicsx}"
        );
    }
}

#[test]
fn land_problem_1_tricubic_hermite() {
    let (z, _, _) = land_beam(BoxBasis::CubicHermite, [10, 1, 1]);
    assert!((4.14..=4.20).contains(&z), "z = {z}");
}

#[test]
fn land_problem_1_q2q1_40x4x4() {
    let (z, _, _) = land_beam(BoxBasis::QuadraticLagrange, [40, 4, 4]);
    assert!((4.14..=4.20).contains(&z), "z = {z}");
    assert!((z - 4.1690).abs() < 5e-4, "z = {z} vs FEniCSx 4.1690");
}
