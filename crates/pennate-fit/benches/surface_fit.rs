//! Geometry fit benchmark: 3000 noisy points (σ = 0.3 mm, fixed seed) on an
//! analytic curved ellipsoid (semi-axes 8, 8, 25 mm, centre line bowed 5 mm),
//! fitted from the straight tricubic Hermite ellipsoid in 4 iterations with the
//! default options — the problem scaffoldfitter solves in 12–23 s on this kind of
//! machine (its own 56-element ellipsoid; see docs/notes/fit.md).
//!
//! Run `RAYON_NUM_THREADS=1 cargo bench -p pennate-fit` and with 2 threads. The
//! fit's figures (RMS to the noisy points and to the noise-free surface) are
//! printed once per mesh before timing. A fibre-fit benchmark (8000 samples of a
//! bipennate field) is included for reference.

use criterion::{Criterion, criterion_group, criterion_main};
use pennate_fit::synthetic::{Bipennate, CurvedEllipsoid, grid_samples};
use pennate_fit::{FaceSelection, FibreFit, SurfaceFit, SurfaceFitOptions, distance};
use pennate_mesh::{Belly, BellyProfile, BoxBasis, generate_box};

fn ellipsoid_fit(c: &mut Criterion) {
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 5.0,
    };
    let (noisy, _) = target.sample_noisy(3000, 0.3, 42);
    let truth = target.sample(20000, 7);
    let threads = rayon::current_num_threads();
    let surface = FaceSelection::Group("surface".into());
    let mut group = c.benchmark_group("surface_fit");
    group.sample_size(20);
    for elements in [[7usize, 1, 8], [6, 2, 8]] {
        let g = Belly {
            length: 50.0,
            radii: [8.0, 8.0],
            bow: 0.0,
            elements,
            profile: BellyProfile::Ellipsoid,
        }
        .generate();
        let opts = SurfaceFitOptions {
            max_iterations: 4,
            min_improvement: 0.0,
            ..Default::default()
        };
        let fit = SurfaceFit::new(&g.mesh, &g.coordinates, &surface, opts).unwrap();
        let r = fit.fit(&noisy, None).unwrap();
        let to_truth = distance(&g.mesh, &r.geometry, &surface, &truth).unwrap();
        let rms: Vec<String> = r
            .report
            .iterations
            .iter()
            .map(|i| format!("{:.4}", i.rms))
            .collect();
        eprintln!(
            "ellipsoid {elements:?} ({} elements, {} nodes, {} parameters; {threads} threads): \
             initial RMS {:.4} mm, per iteration [{}] mm; final max {:.4} mm; RMS to the \
             noise-free surface {:.4} mm (max {:.4}); one fit {:.3} s",
            g.mesh.element_count(),
            g.mesh.node_count(),
            g.coordinates.dof_count(),
            r.report.initial.rms,
            rms.join(", "),
            r.report.final_stats.max,
            to_truth.rms,
            to_truth.max,
            r.report.seconds
        );
        group.bench_function(
            format!(
                "ellipsoid_{}x{}x{}_3000pts_4it",
                elements[0], elements[1], elements[2]
            ),
            |b| b.iter(|| fit.fit(&noisy, None).unwrap()),
        );
    }
    group.finish();
}

fn fibre_fit(c: &mut Criterion) {
    let g = generate_box([40.0, 20.0, 10.0], [8, 8, 2], BoxBasis::CubicHermite);
    let field = Bipennate {
        plane_y: 10.0,
        angle_deg: 20.0,
    };
    let samples = grid_samples(
        [0.0; 3],
        [40.0, 20.0, 10.0],
        1.0,
        &|p| field.direction(p),
        3.0,
        1,
    );
    let fit = FibreFit::new(&g.mesh, &g.coordinates, Default::default()).unwrap();
    let r = fit.fit(&samples).unwrap();
    eprintln!(
        "fibre fit, {} samples, 128 elements: vector median {:.2}°, angle median {:.2}°, {:.3} s",
        r.report.inside,
        r.report.vector_error.median,
        r.report.angle_error.median,
        r.report.seconds
    );
    let mut group = c.benchmark_group("fibre_fit");
    group.sample_size(20);
    group.bench_function("bipennate_box_8000_samples", |b| {
        b.iter(|| fit.fit(&samples).unwrap())
    });
    group.finish();
}

criterion_group!(benches, ellipsoid_fit, fibre_fit);
criterion_main!(benches);
