//! Criterion benches of the fit kernel (per-voxel cost without file I/O) and of
//! its parts: the closed-form eigensolver and the fast log.
//! Run: `cargo bench -p pennate-dti --bench fit_kernel`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pennate_dti::eig3::{compose_sym3, eig_sym3};
use pennate_dti::fastmath::fast_ln;
use pennate_dti::gradient_table::GradientTable;
use pennate_dti::synth::{Rng, synthetic_muscle};
use pennate_dti::{DwiSamples, FitMethod, TensorModel};
use pennate_io::gradients::VectorConvention;
use std::hint::black_box;

fn kernel(c: &mut Criterion) {
    // 64 x 64 x 16 voxels x 21 volumes: the thesis table, Rician noise, SNR 20.
    let m = synthetic_muscle([64, 64, 16], 40.0, 1234);
    let gtab = GradientTable::new(
        &m.bvals,
        &m.bvecs,
        50.0,
        1e-3,
        VectorConvention::FslImage,
        "thesis",
    )
    .unwrap();
    let n = 64 * 64 * 16;
    let mask = vec![true; n];
    let dwi = DwiSamples {
        dims: m.dims,
        data: &m.data,
    };
    let mut g = c.benchmark_group("fit_kernel_1_thread");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(20);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for method in [FitMethod::Ols, FitMethod::Wls, FitMethod::Thesis] {
        let model = TensorModel::new(gtab.clone(), method).unwrap();
        g.bench_function(method.name(), |b| {
            b.iter(|| pool.install(|| black_box(model.fit(&dwi, &mask).unwrap())))
        });
    }
    g.finish();
}

fn parts(c: &mut Criterion) {
    let mut rng = Rng::new(1);
    let t: Vec<[f64; 6]> = (0..4096)
        .map(|_| {
            let l = [
                2.2e-3 + 1e-4 * rng.normal(),
                1.2e-3 + 1e-4 * rng.normal(),
                1e-3 + 1e-4 * rng.normal(),
            ];
            let a = rng.uniform() * 3.0;
            let (s, co) = a.sin_cos();
            compose_sym3(&l, &[[co, s, 0.0], [-s, co, 0.0], [0.0, 0.0, 1.0]])
        })
        .collect();
    let mut g = c.benchmark_group("parts");
    g.throughput(Throughput::Elements(4096));
    g.bench_function("eig_sym3", |b| {
        b.iter(|| {
            t.iter()
                .map(|d| eig_sym3(black_box(d)).values[0])
                .sum::<f64>()
        })
    });
    let x: Vec<f64> = (0..4096).map(|i| 1.0 + i as f64).collect();
    g.bench_function("fast_ln", |b| {
        b.iter(|| black_box(&x).iter().map(|&v| fast_ln(v)).sum::<f64>())
    });
    g.bench_function("std_ln", |b| {
        b.iter(|| black_box(&x).iter().map(|&v| v.ln()).sum::<f64>())
    });
    g.finish();
}

criterion_group!(benches, kernel, parts);
criterion_main!(benches);
