//! What contact costs (issue 12): a 40 × 10 × 10 mm Q2/Q1 block (8 × 2 × 2
//! elements, neo-Hookean; symmetry planes x0, y0, top z1 held in z)
//! stretched 10 % along x in 2 load steps, solved
//! without contact, with a pair whose master never reaches the body (an
//! analytic plane, and a meshed slab of 64 × 64 faces, 5 mm below), and with
//! the block's underside pressed 0.2 mm by a rising floor (analytic plane
//! against the meshed slab), all through [`Solver::solve`]; and the search
//! alone, 1000 gap queries on the 64 × 64 slab. Group `body pair pattern`:
//! two deformable blocks (144 slave against 128 master faces), touching and
//! 5 mm apart, with the reach-limited pattern and the full one.
//!
//! Run: `cargo bench -p pennate-mech --bench contact` (or with
//! `--profile dev` to reuse the test build).

use std::sync::Arc;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use pennate_mech::{
    BodyPair, Constraint, ContactMethod, ContactPair, FibreSource, Incompressibility, MeshMaster,
    MeshSurface, NeoHookean, Problem, RigidSurface, Solver, SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};
use pennate_mesh::union::{UnionPart, disjoint_union};

fn held(faces: &[pennate_mesh::FaceRef], d: [Option<f64>; 3]) -> Constraint {
    Constraint {
        target: Target::Faces(faces.to_vec()),
        displacement: d,
    }
}

fn block() -> (Generated, Problem) {
    let g = generate_box([40.0, 10.0, 10.0], [8, 2, 2], BoxBasis::QuadraticLagrange);
    let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: Arc::new(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![
            held(&faces("x0"), [Some(0.0), None, None]),
            held(&faces("y0"), [None, Some(0.0), None]),
            held(&faces("z1"), [None, None, Some(0.0)]),
            held(&faces("x1"), [Some(4.0), None, None]),
        ],
        loads: Vec::new(),
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g, problem)
}

/// A slab [−10, 50] × [−10, 20] × [−1, 0] mm of n × n trilinear elements
/// whose top faces (z = `top`) are the master.
fn slab(n: usize, top: f64) -> RigidSurface {
    let mut g = generate_box([60.0, 30.0, 1.0], [n, n, 1], BoxBasis::LinearLagrange);
    for node in 0..g.mesh.node_count() {
        let p = g.coordinates.node_parameters(node);
        let v = g.coordinates.values_mut();
        v[p[0].0] -= 10.0;
        v[p[1].0] -= 10.0;
        v[p[2].0] += top - 1.0;
    }
    let faces = g.mesh.group("z1").unwrap().faces.clone();
    let s = MeshSurface::new(&g.mesh, &g.coordinates, &faces).unwrap();
    RigidSurface::Mesh(MeshMaster(Arc::new(s)))
}

fn solve(surface: Option<RigidSurface>, lift: f64) -> usize {
    let (g, problem) = block();
    let mut s = Solver::new(problem).unwrap();
    if let Some(surface) = surface {
        s.add_contact(ContactPair {
            name: "floor".into(),
            faces: g.mesh.group("z0").unwrap().faces.clone(),
            surface,
            motion: [0.0, 0.0, lift],
            penalty: 0.1,
            method: ContactMethod::augmented(),
            tolerance: 1e-3,
            quadrature: None,
        })
        .unwrap();
    }
    let opts = SolverOptions {
        load_steps: 2,
        ..Default::default()
    };
    s.solve(&opts).unwrap().history.len()
}

fn plane(z: f64) -> RigidSurface {
    RigidSurface::Plane {
        point: [0.0, 0.0, z],
        normal: [0.0, 0.0, 1.0],
    }
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("contact");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("no pair", |b| b.iter(|| solve(None, 0.0)));
    group.bench_function("distant plane", |b| {
        b.iter(|| solve(Some(plane(-5.0)), 0.0))
    });
    let far = slab(64, -5.0);
    group.bench_function("distant meshed slab 64x64", |b| {
        b.iter(|| solve(Some(far.clone()), 0.0))
    });
    group.bench_function("pressed by a plane", |b| {
        b.iter(|| solve(Some(plane(-0.0)), 0.2))
    });
    let near = slab(64, 0.0);
    group.bench_function("pressed by a meshed slab 64x64", |b| {
        b.iter(|| solve(Some(near.clone()), 0.2))
    });
    // the search alone: 1000 closest-point queries on the 64 × 64 slab, at
    // points 5 mm off it and 0.01 mm off it
    let (far, near) = (slab(64, -5.0), slab(64, 0.0));
    let points: Vec<[f64; 3]> = (0..1000)
        .map(|k| {
            [
                (k as f64 * 0.618_034) % 40.0,
                (k as f64 * 0.414_213) % 10.0,
                0.01,
            ]
        })
        .collect();
    for (name, surface) in [
        ("1000 gaps, 5 mm off", far),
        ("1000 gaps, 0.01 mm off", near),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                points
                    .iter()
                    .map(|&x| surface.gap(x, [0.0; 3]).gap)
                    .sum::<f64>()
            })
        });
    }
    group.finish();
}

/// Two trilinear blocks, one mesh: `lower` [0, 20] × [0, 10] × [0, 2] mm
/// (16 × 8 × 1 elements) and `upper` [5, 15] × [0, 10] × [2 + gap, 4 + gap]
/// (12 × 12 × 1), the upper block's top pressed 0.05 mm down (touching
/// blocks, `gap` = 0) or held (`gap` = 5: never in contact); the upper
/// block's bottom is the slave, the lower block's top the master.
fn two_blocks(gap: f64, reach: Option<f64>) -> Solver {
    let a = generate_box([20.0, 10.0, 2.0], [16, 8, 1], BoxBasis::LinearLagrange);
    let mut b = generate_box([10.0, 10.0, 2.0], [12, 12, 1], BoxBasis::LinearLagrange);
    for node in 0..b.mesh.node_count() {
        for (dof, c, label, _) in b.coordinates.node_parameters(node) {
            if label == pennate_mesh::ValueLabel::Value {
                b.coordinates.values_mut()[dof] += [5.0, 0.0, 2.0 + gap][c];
            }
        }
    }
    let parts = [
        UnionPart {
            name: "lower",
            mesh: &a.mesh,
            coordinates: &a.coordinates,
        },
        UnionPart {
            name: "upper",
            mesh: &b.mesh,
            coordinates: &b.coordinates,
        },
    ];
    let g = disjoint_union(&parts).unwrap().0;
    let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let top = if gap == 0.0 { -0.05 } else { 0.0 };
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: Arc::new(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::ElementPressure,
        constraints: vec![
            held(&faces("lower.z0"), [Some(0.0); 3]),
            held(&faces("upper.z1"), [Some(0.0), Some(0.0), Some(top)]),
        ],
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let mut s = Solver::new(problem).unwrap();
    s.add_body_contact(BodyPair {
        name: "interface".into(),
        slave_body: "upper".into(),
        master_body: "lower".into(),
        slave: faces("upper.z0"),
        master: faces("lower.z1"),
        penalty: 1.0,
        method: ContactMethod::Penalty,
        tolerance: 1e-3,
        quadrature: None,
        reach,
    })
    .unwrap();
    s
}

/// The reach-limited pattern of a body pair against the full one (every
/// slave element with every master element: the reach of the sessions
/// before), touching and distant blocks: set-up (pattern, symbolic
/// analysis) and solve.
fn body_pair_pattern(c: &mut Criterion) {
    let mut group = c.benchmark_group("body pair pattern");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    let opts = SolverOptions {
        load_steps: 1,
        ..Default::default()
    };
    for (gap, case) in [(0.0, "touching"), (5.0, "distant")] {
        for (reach, name) in [(None, "reach-limited"), (Some(1e9), "full")] {
            eprintln!(
                "{case}, {name}: {} nonzeros",
                two_blocks(gap, reach).nonzeros()
            );
            group.bench_function(format!("{case}, {name}"), |b| {
                b.iter(|| {
                    let mut s = two_blocks(gap, reach);
                    s.solve(&opts).unwrap().history.len()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench, body_pair_pattern);
criterion_main!(benches);
