//! Shared builders for the mechanics tests.
#![allow(dead_code)]

use std::sync::Arc;

use pennate_mech::bc::face_dofs;
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Law, Load, Problem, Solution, Solver, Target,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

pub fn faces(g: &Generated, name: &str) -> Vec<pennate_mesh::FaceRef> {
    g.mesh.group(name).unwrap().faces.clone()
}

pub fn incompressibility_for(basis: BoxBasis) -> Incompressibility {
    match basis {
        BoxBasis::LinearLagrange => Incompressibility::ElementPressure,
        _ => Incompressibility::TrilinearPressure,
    }
}

/// A box along x with symmetry planes x0 (x), y0 (y), z0 (z) and the end x1 pulled
/// to stretch λ; fibres along x, sheets along y.
pub fn uniaxial_problem(
    basis: BoxBasis,
    counts: [usize; 3],
    size: [f64; 3],
    material: Arc<dyn Law>,
    stretch: f64,
) -> (Generated, Problem) {
    let g = generate_box(size, counts, basis);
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
            target: Target::Faces(faces(&g, "z0")),
            displacement: [None, None, Some(0.0)],
        },
        Constraint {
            target: Target::Faces(faces(&g, "x1")),
            displacement: [Some((stretch - 1.0) * size[0]), None, None],
        },
    ];
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: material,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: incompressibility_for(basis),
        constraints,
        loads: Vec::<Load>::new(),
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g, problem)
}

/// Total reaction (N) in component `c` over the value parameters of a face group.
pub fn reaction(g: &Generated, sol: &Solution, face_group: &str, c: usize) -> f64 {
    let mut dofs: Vec<usize> = faces(g, face_group)
        .iter()
        .flat_map(|f| face_dofs(&g.mesh, &g.coordinates, *f, c))
        .filter(|(_, is_value)| *is_value)
        .map(|(d, _)| d)
        .collect();
    dofs.sort_unstable();
    dofs.dedup();
    dofs.iter().map(|&d| sol.internal_force[d]).sum()
}

pub fn solve(problem: Problem, steps: usize) -> (Solver, Solution) {
    let mut s = Solver::new(problem).expect("setup");
    let opts = pennate_mech::SolverOptions {
        load_steps: steps,
        ..Default::default()
    };
    let sol = s.solve(&opts).expect("solve");
    (s, sol)
}

/// Deformed volume Σ w det F over the Gauss points.
pub fn deformed_volume(solver: &Solver, sol: &Solution) -> f64 {
    let mut v = 0.0;
    for el in &solver.spaces().elements {
        for gp in &el.gauss {
            let mut f = [[0.0; 3]; 3];
            for c in 0..3 {
                for (j, d) in el.u_dofs[c].iter().enumerate() {
                    for a in 0..3 {
                        f[c][a] += sol.x[*d] * gp.dndx[j][a];
                    }
                }
            }
            let det = f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1])
                - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
                + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]);
            v += gp.weight * det;
        }
    }
    v
}

/// A law as the solver holds it.
pub fn law(l: impl Law + 'static) -> Arc<dyn Law> {
    Arc::new(l)
}
