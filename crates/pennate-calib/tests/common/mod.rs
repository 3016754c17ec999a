//! The synthetic calibration problem shared by the recovery tests and the
//! calibration benchmark: a 10 × 4 × 4 mm Q2/Q1 block (3 × 1 × 1 elements) of
//! pole-zero muscle with fibres along x, clamped at x = 0 and loaded at x = 10
//! by a tendon force (shape targets) or a prescribed stretch (force targets).
#![allow(dead_code)]

use pennate_calib::{Calibration, Parameter, Position, Target};
use std::sync::Arc;

use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Law, Load, PoleZero, Problem, Solver,
    SolverOptions, Target as Where,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};
use pennate_mesh::{FaceRef, Field};

pub fn truth() -> Arc<dyn Law> {
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.3;
    Arc::new(pz)
}

pub fn mesh() -> Generated {
    generate_box([10.0, 4.0, 4.0], [3, 1, 1], BoxBasis::QuadraticLagrange)
}

pub enum End {
    Force(f64),
    Stretch(f64),
}

pub fn solver(g: &Generated, m: &Arc<dyn Law>, end: &End) -> Solver {
    Solver::new(problem(g, m, end)).unwrap()
}

/// The block's problem with law `m` and the tendon end `end`.
pub fn problem(g: &Generated, m: &Arc<dyn Law>, end: &End) -> Problem {
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let mut constraints = vec![Constraint {
        target: Where::Faces(f("x0")),
        displacement: [Some(0.0); 3],
    }];
    let mut loads = vec![];
    match end {
        // the tendon pulls along the fibres and a little sideways (bending)
        End::Force(n) => loads.push(Load::FaceForce {
            faces: f("x1"),
            force: [*n, 0.0, 0.05 * n],
        }),
        End::Stretch(l) => constraints.push(Constraint {
            target: Where::Faces(f("x1")),
            displacement: [Some((l - 1.0) * 10.0), Some(0.0), Some(0.0)],
        }),
    }
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: m.clone(),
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
    }
}

pub fn surface_faces(g: &Generated) -> Vec<FaceRef> {
    ["y0", "y1", "z0", "z1", "x1"]
        .iter()
        .flat_map(|n| g.mesh.group(n).unwrap().faces.clone())
        .collect()
}

/// Points on the deformed surface: a 5×5 grid on every surface face.
pub fn sample_surface(deformed: &Field, faces: &[FaceRef]) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    for f in faces {
        for j in 0..5 {
            for i in 0..5 {
                let st = [0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64];
                let v = deformed
                    .evaluate(f.element, &f.xi(3, &st), 0)
                    .unwrap()
                    .value;
                pts.push([v[0], v[1], v[2]]);
            }
        }
    }
    pts
}

pub fn opts() -> SolverOptions {
    SolverOptions {
        load_steps: 2,
        ..Default::default()
    }
}

pub fn shape_calibration(start: Arc<dyn Law>, params: Vec<Parameter>) -> Calibration {
    noisy_shape_calibration(start, params, 0.0, 0)
}

/// Gaussian samples (Box–Muller on a 64-bit LCG): deterministic, no dependency.
pub fn gaussian(state: &mut u64) -> f64 {
    let mut uniform = || {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let (u1, u2) = (uniform(), uniform());
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Shape targets measured on the truth with isotropic Gaussian noise of
/// standard deviation `sigma_mm` on every coordinate of every point.
pub fn noisy_shape_calibration(
    start: Arc<dyn Law>,
    params: Vec<Parameter>,
    sigma_mm: f64,
    seed: u64,
) -> Calibration {
    let mut rng = seed.wrapping_add(0x9E3779B97F4A7C15);
    let g = mesh();
    let faces = surface_faces(&g);
    let positions = [1.0, 2.0, 3.5, 5.0]
        .iter()
        .map(|&n| {
            let mut s = solver(&g, &truth(), &End::Force(n));
            let sol = s.solve(&opts()).unwrap();
            let mut points = sample_surface(&s.deformed_field(&sol), &faces);
            for p in points.iter_mut() {
                for c in p.iter_mut() {
                    *c += sigma_mm * gaussian(&mut rng);
                }
            }
            Position {
                name: format!("force {n} N"),
                solver: solver(&g, &start, &End::Force(n)),
                targets: vec![Target::Surface {
                    points,
                    weights: None,
                    faces: faces.clone(),
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    Calibration {
        base_law: start,
        parameters: params,
        positions,
        on_iteration: None,
        on_progress: None,
    }
}

pub fn start_material() -> Arc<dyn Law> {
    let mut m = truth().clone_law();
    m.set_parameter_by_name("k11", 0.15); // truth 0.1
    m.set_parameter_by_name("a11", 0.45); // truth 0.3
    Arc::from(m)
}

pub fn params() -> Vec<Parameter> {
    vec![
        Parameter::new("k11", 0.01, 1.0, 0.15),
        Parameter::new("a11", 0.05, 1.5, 0.45),
    ]
}
