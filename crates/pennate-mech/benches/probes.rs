//! Probe location (issue 17): 425 reference points on the bipennate block at
//! 16×4×4 and 32×8×8 Q2 elements, located one by one
//! ([`Solver::deformed_position`], which builds the locator and the deformed
//! field for each point, as `pennate solve` did) and all at once
//! ([`Solver::deformed_positions`]). The state is the reference one (x = X):
//! location does not depend on the displacement.
//!
//! Run: `cargo bench -p pennate-mech --bench probes`.

use std::sync::Arc;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, PoleZero, Problem, Solution, Solver, Target,
};
use pennate_mesh::generate::{BoxBasis, generate_box};

fn block(counts: [usize; 3]) -> (Solver, Solution) {
    let g = generate_box([40.0, 10.0, 10.0], counts, BoxBasis::QuadraticLagrange);
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: Arc::new(PoleZero::rabbit()),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Target::Faces(g.mesh.group("x0").unwrap().faces.clone()),
            displacement: [Some(0.0); 3],
        }],
        loads: Vec::new(),
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let s = Solver::new(problem).unwrap();
    let sol = Solution {
        x: s.reference().values().to_vec(),
        p: vec![0.0; s.spaces().n_p],
        internal_force: Vec::new(),
        history: Vec::new(),
        cuts: 0,
        cut_reasons: Vec::new(),
        seconds: 0.0,
        level: Default::default(),
        rate: None,
    };
    (s, sol)
}

/// 425 points on the block's surface (17 × 25 on the faces y = 0 and y = 10,
/// alternating), like the surface probe file.
fn surface_points() -> Vec<[f64; 3]> {
    (0..425)
        .map(|i| {
            let (a, b) = (i % 17, i / 17);
            let y = if i % 2 == 0 { 0.0 } else { 10.0 };
            [40.0 * a as f64 / 16.0, y, 10.0 * b as f64 / 24.0]
        })
        .collect()
}

fn probes(c: &mut Criterion) {
    let mut g = c.benchmark_group("probes_425");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    let pts = surface_points();
    for counts in [[16, 4, 4], [32, 8, 8]] {
        let (s, sol) = block(counts);
        let name = format!("{}x{}x{}", counts[0], counts[1], counts[2]);
        g.bench_function(format!("one_by_one_{name}"), |b| {
            b.iter(|| {
                let moved: Vec<[f64; 3]> = pts
                    .iter()
                    .map(|&p| s.deformed_position(&sol, p).unwrap())
                    .collect();
                moved.len()
            })
        });
        g.bench_function(format!("all_at_once_{name}"), |b| {
            b.iter(|| s.deformed_positions(&sol, &pts).len())
        });
    }
    g.finish();
}

criterion_group!(benches, probes);
criterion_main!(benches);
