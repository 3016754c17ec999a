//! Patch tests: a homogeneous isochoric deformation prescribed on the boundary of a
//! patch of distorted elements is reproduced exactly inside, with a constant
//! pressure; with no loads the reference configuration stays put.

mod common;
use common::law;

use common::incompressibility_for;
use std::sync::Arc;

use pennate_mech::{
    Constraint, FibreSource, Guccione, Law, NeoHookean, Problem, Solver, SolverOptions, Target,
};
use pennate_mesh::generate::{BOX_FACE_GROUPS, BoxBasis, generate_box};
use pennate_mesh::{Field, ValueLabel};

/// Moves every node that is not on the boundary of [0,2]³ by a fixed pseudo-random
/// offset (interior nodes of a 2×2×2 Lagrange patch): distorted elements.
fn distort_interior(f: &mut Field, nodes: usize, amount: f64) {
    for n in 0..nodes {
        let x: Vec<f64> = (0..3)
            .map(|c| f.node_value(n, c, ValueLabel::Value, 0).unwrap())
            .collect();
        let interior = x.iter().all(|v| *v > 1e-9 && *v < 2.0 - 1e-9);
        if interior {
            for c in 0..3 {
                let off = amount * (((n * 31 + c * 17) % 7) as f64 / 6.0 - 0.5);
                f.set_node_value(n, c, ValueLabel::Value, 0, x[c] + off);
            }
        }
    }
}

fn run_patch(basis: BoxBasis, material: Arc<dyn Law>) {
    let mut g = generate_box([2.0, 2.0, 2.0], [2, 2, 2], basis);
    distort_interior(&mut g.coordinates, g.mesh.node_count(), 0.1);
    // isochoric homogeneous deformation x = F X with det F = 1
    let f = [[1.1, 0.05, 0.0], [0.0, 1.0 / 1.1, 0.02], [0.0, 0.0, 1.0]];
    let mut constraints = Vec::new();
    for name in BOX_FACE_GROUPS {
        let grp = g.mesh.group(name).unwrap();
        // prescribe per node: u = (F − I) X at each boundary node
        for &n in &grp.nodes {
            let x: Vec<f64> = (0..3)
                .map(|c| {
                    g.coordinates
                        .node_value(n, c, ValueLabel::Value, 0)
                        .unwrap()
                })
                .collect();
            let u: Vec<f64> = (0..3)
                .map(|i| (0..3).map(|j| f[i][j] * x[j]).sum::<f64>() - x[i])
                .collect();
            constraints.push(Constraint {
                target: Target::Nodes(vec![n]),
                displacement: [Some(u[0]), Some(u[1]), Some(u[2])],
            });
        }
    }
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: material,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 1.0, 0.0],
            sheet: [0.0, 0.0, 1.0],
        },
        active: None,
        incompressibility: incompressibility_for(basis),
        constraints,
        loads: vec![],
        quadrature: None,
        // every boundary node is prescribed: the pressure needs a datum
        pressure_datum: Some(0.0),
        volumetric_stabilisation: None,
    };
    let mut s = Solver::new(problem).unwrap();
    let sol = s.solve(&SolverOptions::default()).unwrap();
    for n in 0..g.mesh.node_count() {
        let x: Vec<f64> = (0..3)
            .map(|c| {
                g.coordinates
                    .node_value(n, c, ValueLabel::Value, 0)
                    .unwrap()
            })
            .collect();
        for i in 0..3 {
            let expect: f64 = (0..3).map(|j| f[i][j] * x[j]).sum();
            let d = g.coordinates.dof(n, i, ValueLabel::Value, 0).unwrap();
            assert!(
                (sol.x[d] - expect).abs() < 1e-9,
                "{basis:?} node {n} comp {i}: {} vs {expect}",
                sol.x[d]
            );
        }
    }
    let p0 = sol.p[0];
    assert!(
        sol.p
            .iter()
            .all(|p| (p - p0).abs() < 1e-9 * (1.0 + p0.abs())),
        "pressure not constant: {:?}",
        sol.p
    );
}

/// Uniaxial patch: a distorted 3×3×3 block with symmetry planes and an end stretch
/// must deform homogeneously, F = diag(λ, λ^-½, λ^-½), whatever the distortion —
/// for trilinear (Q1/P0) elements the all-Dirichlet patch is over-constrained, so
/// this is the patch test that applies to them.
fn run_uniaxial_patch(basis: BoxBasis) {
    let mut g = generate_box([3.0, 3.0, 3.0], [3, 3, 3], basis);
    // interior nodes: strictly inside [0,3]³
    for n in 0..g.mesh.node_count() {
        let x: Vec<f64> = (0..3)
            .map(|c| {
                g.coordinates
                    .node_value(n, c, ValueLabel::Value, 0)
                    .unwrap()
            })
            .collect();
        if x.iter().all(|v| *v > 1e-9 && *v < 3.0 - 1e-9) {
            for c in 0..3 {
                let off = 0.15 * (((n * 31 + c * 17) % 7) as f64 / 6.0 - 0.5);
                g.coordinates
                    .set_node_value(n, c, ValueLabel::Value, 0, x[c] + off);
            }
        }
    }
    let lambda = 1.1;
    let face = |name: &str| g.mesh.group(name).unwrap().faces.clone();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: incompressibility_for(basis),
        constraints: vec![
            Constraint {
                target: Target::Faces(face("x0")),
                displacement: [Some(0.0), None, None],
            },
            Constraint {
                target: Target::Faces(face("y0")),
                displacement: [None, Some(0.0), None],
            },
            Constraint {
                target: Target::Faces(face("z0")),
                displacement: [None, None, Some(0.0)],
            },
            Constraint {
                target: Target::Faces(face("x1")),
                displacement: [Some(3.0 * (lambda - 1.0)), None, None],
            },
        ],
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let mut s = Solver::new(problem).unwrap();
    let sol = s.solve(&SolverOptions::default()).unwrap();
    let f = [lambda, lambda.powf(-0.5), lambda.powf(-0.5)];
    for n in 0..g.mesh.node_count() {
        for i in 0..3 {
            let x = g
                .coordinates
                .node_value(n, i, ValueLabel::Value, 0)
                .unwrap();
            let d = g.coordinates.dof(n, i, ValueLabel::Value, 0).unwrap();
            assert!(
                (sol.x[d] - f[i] * x).abs() < 1e-9,
                "{basis:?} node {n} comp {i}: {} vs {}",
                sol.x[d],
                f[i] * x
            );
        }
    }
    let p0 = sol.p[0];
    assert!(
        sol.p
            .iter()
            .all(|p| (p - p0).abs() < 1e-9 * (1.0 + p0.abs())),
        "pressure not constant"
    );
}

#[test]
fn distorted_trilinear_patch_reproduces_homogeneous_deformation() {
    run_uniaxial_patch(BoxBasis::LinearLagrange);
}

#[test]
fn distorted_triquadratic_uniaxial_patch() {
    run_uniaxial_patch(BoxBasis::QuadraticLagrange);
}

#[test]
fn distorted_triquadratic_patch_reproduces_homogeneous_deformation() {
    run_patch(BoxBasis::QuadraticLagrange, law(NeoHookean { c1: 0.01 }));
    run_patch(
        BoxBasis::QuadraticLagrange,
        law(Guccione {
            c: 0.002,
            bf: 8.0,
            bt: 2.0,
            bfs: 4.0,
        }),
    );
}

#[test]
fn stress_free_reference_stays_put() {
    // pole-zero has ∂W/∂E = 0 at E = 0, so p = 0; neo-Hookean has
    // ∂W/∂E = 2c1 I there, which only the pressure p = 2c1 balances
    // (S = 2c1 I − p C⁻¹ = 0): the solver must find it
    // (tolerance: round-off where the reference is already in equilibrium,
    // the solver's 1e-10 relative residual where Newton must find p)
    let laws = [
        (law(pennate_mech::PoleZero::rabbit()), 0.0, 1e-12),
        (law(pennate_mech::NeoHookean { c1: 0.01 }), 0.02, 1e-10),
    ];
    for (material, p_expected, tol) in laws {
        for basis in [
            BoxBasis::LinearLagrange,
            BoxBasis::QuadraticLagrange,
            BoxBasis::CubicHermite,
        ] {
            let g = generate_box([3.0, 1.0, 1.0], [3, 1, 1], basis);
            let problem = Problem {
                mesh: g.mesh.clone(),
                reference: g.coordinates.clone(),
                law: material.clone(),
                fibres: FibreSource::Uniform {
                    fibre: [1.0, 0.0, 0.0],
                    sheet: [0.0, 1.0, 0.0],
                },
                active: None,
                incompressibility: incompressibility_for(basis),
                constraints: vec![Constraint {
                    target: Target::Faces(g.mesh.group("x0").unwrap().faces.clone()),
                    displacement: [Some(0.0); 3],
                }],
                loads: vec![],
                quadrature: None,
                pressure_datum: None,
                volumetric_stabilisation: None,
            };
            let mut s = Solver::new(problem).unwrap();
            let sol = s.solve(&SolverOptions::default()).unwrap();
            let err = sol
                .x
                .iter()
                .zip(g.coordinates.values())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < tol, "{basis:?} moved by {err}");
            assert!(
                sol.p.iter().all(|p| (p - p_expected).abs() < tol),
                "{basis:?}: p {:?} vs {p_expected}",
                &sol.p[..2]
            );
            assert!(sol.internal_force.iter().all(|f| f.abs() < tol));
        }
    }
}
