//! Issue 13 §3 (library level): the host-mesh stages drive a pole-zero
//! primitive whose fibre pole a11 (bounds 0.01–5; k11 = 0.1 MPa and b11 = 1
//! fixed) is fitted to the muscle force at each stage. Independent truth: forces
//! made with a known a11 through the same host stages are fitted back to it.

use std::sync::Arc;

use pennate_calib::{Calibration, CalibrationOptions, Parameter, Position, Target};
use pennate_fit::synthetic::PennatePrimitive;
use pennate_fit::{HostMeshFit, HostMeshOptions, box_host, host_displacements, padded_bounds};
use pennate_mech::bc::{face_nodes, field_displacement, node_positions};
use pennate_mech::{FibreSource, Incompressibility, Law, PoleZero, Problem, Solver, SolverOptions};
use pennate_mesh::Field;
use pennate_mesh::generate::{BoxBasis, Generated};

const TRUE_A11: f64 = 0.6;

fn law(a11: f64) -> Arc<dyn Law> {
    let mut pz = PoleZero::human(1);
    pz.k[0] = 0.1;
    pz.b[0] = 1.0;
    pz.a[0] = a11;
    Arc::new(pz)
}

/// The deformed host of each stretch stage, fitted to noise-free landmarks of
/// the thesis-like phantom (thesis weights, volume kept).
fn host_stages() -> (Generated, Vec<Field>) {
    let c = PennatePrimitive::thesis_like().case(&[0.25, 0.5, 0.75, 1.0], 0.0, 7);
    let (lo, hi) = padded_bounds(&c.landmarks, 3.0);
    let host = box_host(lo, hi, [3, 1, 1], BoxBasis::QuadraticLagrange).unwrap();
    let mut fit = HostMeshFit::new(
        &host.mesh,
        &host.coordinates,
        &c.landmarks,
        None,
        HostMeshOptions::thesis(),
    )
    .unwrap();
    let stages = fit.fit_sequence(&c.truth).unwrap();
    (host, stages.into_iter().map(|s| s.geometry).collect())
}

/// The primitive (a Q2/Q1 block inside the host, fibres along x) with both ends
/// moved by the host of one stage; the sides are free.
fn solver(prim: &Generated, host: &Generated, stage: &Field, law: Arc<dyn Law>) -> Solver {
    let mut constraints = Vec::new();
    for end in ["x0", "x1"] {
        let faces = prim.mesh.group(end).unwrap().faces.clone();
        let nodes = face_nodes(&prim.mesh, &prim.coordinates, &faces);
        let rest = node_positions(&prim.mesh, &prim.coordinates, &nodes).unwrap();
        let u = host_displacements(&host.mesh, &host.coordinates, stage, &rest).unwrap();
        constraints.extend(field_displacement(&prim.mesh, &nodes, &u).unwrap());
    }
    Solver::new(Problem {
        mesh: prim.mesh.clone(),
        reference: prim.coordinates.clone(),
        law,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints,
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    })
    .unwrap()
}

fn options() -> SolverOptions {
    SolverOptions {
        load_steps: 2,
        ..Default::default()
    }
}

#[test]
fn a11_is_recovered_from_forces_made_with_it_through_the_host_stages() {
    let (host, stages) = host_stages();
    let prim = box_host(
        [6.0, -8.0, -4.0],
        [54.0, 8.0, 4.0],
        [3, 1, 1],
        BoxBasis::QuadraticLagrange,
    )
    .unwrap();
    let x1 = prim.mesh.group("x1").unwrap().faces.clone();
    let mut positions = Vec::new();
    let mut measured = Vec::new();
    for (k, stage) in stages.iter().enumerate() {
        let mut s = solver(&prim, &host, stage, law(TRUE_A11));
        let sol = s.solve(&options()).unwrap();
        let force = s.reaction(&sol, &x1)[0];
        measured.push(force);
        positions.push(Position {
            name: format!("stage {}", k + 1),
            solver: solver(&prim, &host, stage, law(1.5)),
            targets: vec![Target::Force {
                faces: x1.clone(),
                direction: [1.0, 0.0, 0.0],
                measured: force,
            }],
            options: options(),
            last: None,
        });
    }
    // the stretch grows stage by stage, and so does the force
    assert!(
        measured.windows(2).all(|w| w[1] > w[0] && w[0] > 0.0),
        "{measured:?}"
    );
    let mut cal = Calibration {
        base_law: law(1.5),
        parameters: vec![Parameter::new("a11", 0.01, 5.0, 1.5)],
        positions,
        on_iteration: None,
        on_progress: None,
    };
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "forces {measured:?} N; a11 {} after {} evaluations ({:.2} s)",
        res.values[0], res.evaluations, res.seconds
    );
    assert!(
        ((res.values[0] - TRUE_A11) / TRUE_A11).abs() < 1e-4,
        "a11 = {}",
        res.values[0]
    );
    for p in &res.evaluation.positions {
        let (s, m) = (p.force_simulated.unwrap(), p.force_measured.unwrap());
        assert!(((s - m) / m).abs() < 1e-4, "{}: {s} vs {m} N", p.name);
    }
}
