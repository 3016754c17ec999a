//! Issue 13 §2: the deformed host of a host-mesh fit drives the primitive's
//! mechanics. Independent truth: landmarks moved by an affine isochoric map
//! x = A X + b are reproduced exactly by a trilinear host; the host's
//! displacement prescribed on every face of a triquadratic primitive inside it
//! must give the exact homogeneous solution (every node at A X + b, a constant
//! pressure).

use std::sync::Arc;

use pennate_fit::synthetic::PennatePrimitive;
use pennate_fit::{
    HostMeshFit, HostMeshOptions, VolumeSmoothing, box_host, host_displacements, padded_bounds,
};
use pennate_mech::bc::{face_nodes, field_displacement, node_positions};
use pennate_mech::{FibreSource, Incompressibility, NeoHookean, Problem, Solver, SolverOptions};
use pennate_mesh::ValueLabel;
use pennate_mesh::generate::{BOX_FACE_GROUPS, BoxBasis};

/// det A = 1 (upper triangular, diagonal product 1).
const A: [[f64; 3]; 3] = [[1.06, 0.02, 0.0], [0.0, 1.0 / 1.06, 0.03], [0.0, 0.0, 1.0]];
const B: [f64; 3] = [0.5, -0.3, 0.2];

fn affine(p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|j| A[i][j] * p[j]).sum::<f64>() + B[i])
}

#[test]
fn an_affine_host_motion_on_every_face_gives_the_homogeneous_solution() {
    let c = PennatePrimitive::thesis_like().case(&[1.0], 0.0, 7);
    let (lo, hi) = padded_bounds(&c.landmarks, 3.0);
    let host = box_host(lo, hi, [3, 1, 1], BoxBasis::LinearLagrange).unwrap();
    let opts = HostMeshOptions {
        smoothing: VolumeSmoothing::uniform(0.0, 0.0, 1e-3, 1e-3),
        ..HostMeshOptions::thesis()
    };
    let mut fit =
        HostMeshFit::new(&host.mesh, &host.coordinates, &c.landmarks, None, opts).unwrap();
    let targets: Vec<[f64; 3]> = c.landmarks.iter().map(|p| affine(*p)).collect();
    let stage = fit.fit(&targets, None).unwrap();
    assert!(stage.rms_mm < 1e-10, "host fit rms {:e}", stage.rms_mm);

    // the primitive: a triquadratic block inside the host
    let prim = box_host(
        [10.0, -8.0, -4.0],
        [50.0, 8.0, 4.0],
        // 2×2×2: enough interior velocity nodes for the pressure (Q2/Q1 with
        // every boundary node prescribed)
        [2, 2, 2],
        BoxBasis::QuadraticLagrange,
    )
    .unwrap();
    let faces: Vec<_> = BOX_FACE_GROUPS
        .iter()
        .flat_map(|g| prim.mesh.group(g).unwrap().faces.clone())
        .collect();
    let nodes = face_nodes(&prim.mesh, &prim.coordinates, &faces);
    assert!(
        nodes.len() < prim.mesh.node_count(),
        "interior nodes stay free"
    );
    let rest = node_positions(&prim.mesh, &prim.coordinates, &nodes).unwrap();
    let u = host_displacements(&host.mesh, &host.coordinates, &stage.geometry, &rest).unwrap();
    let constraints = field_displacement(&prim.mesh, &nodes, &u).unwrap();
    let problem = Problem {
        mesh: prim.mesh.clone(),
        reference: prim.coordinates.clone(),
        law: Arc::new(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints,
        loads: vec![],
        quadrature: None,
        // every boundary node is prescribed: the pressure needs a datum
        pressure_datum: Some(0.0),
        volumetric_stabilisation: None,
    };
    let sol = Solver::new(problem)
        .unwrap()
        .solve(&SolverOptions::default())
        .unwrap();
    let all: Vec<usize> = (0..prim.mesh.node_count()).collect();
    let x0 = node_positions(&prim.mesh, &prim.coordinates, &all).unwrap();
    let mut worst = 0.0f64;
    for (n, x) in x0.iter().enumerate() {
        let want = affine(*x);
        for (i, w) in want.iter().enumerate() {
            let d = prim.coordinates.dof(n, i, ValueLabel::Value, 0).unwrap();
            worst = worst.max((sol.x[d] - w).abs());
        }
    }
    assert!(worst < 1e-9, "largest nodal error {worst:e} mm");
    let p0 = sol.p[0];
    assert!(
        sol.p.iter().all(|p| (p - p0).abs() < 1e-9),
        "pressure not constant: {:?}",
        sol.p
    );
    // a node outside the host is refused naming its index
    let e = host_displacements(&host.mesh, &host.coordinates, &stage.geometry, &[[1e3; 3]]);
    assert!(e.is_err());
    assert!(field_displacement(&prim.mesh, &nodes[..1], &[[f64::NAN, 0.0, 0.0]]).is_err());
}
