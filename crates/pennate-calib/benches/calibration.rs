//! Calibration benchmark (issue 6): the time of one objective evaluation (four
//! loaded positions solved, warm-started from the previous solution as the
//! optimiser's line search does, and cold from the reference shape) and of a
//! whole calibration of (k11, a11) from a start 50 % off, for shape targets.
//! The problem is the one of `tests/recovery.rs` (`tests/common`).
//!
//! Run: `cargo bench -p pennate-calib --bench calibration`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use pennate_calib::CalibrationOptions;
use pennate_calib::objective::Weights;
use std::time::Duration;

fn objective_evaluation(c: &mut Criterion) {
    let mut g = c.benchmark_group("calibration");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let mut cal = shape_calibration(start_material(), params());
    let truth = [0.1, 0.3];
    // warm: the positions keep their last solution between evaluations; the
    // values alternate slightly so every evaluation is a real solve
    let mut flip = false;
    g.bench_function("objective_4_positions_warm", |b| {
        b.iter(|| {
            flip = !flip;
            let v = if flip { [0.101, 0.301] } else { truth };
            let ev = cal.evaluate(&v, &Weights::default());
            assert_eq!(ev.failures, 0);
            ev.cost
        })
    });
    g.bench_function("objective_4_positions_cold", |b| {
        b.iter(|| {
            for p in cal.positions.iter_mut() {
                p.last = None;
            }
            let ev = cal.evaluate(&truth, &Weights::default());
            assert_eq!(ev.failures, 0);
            ev.cost
        })
    });
    g.bench_function("whole_shape_calibration_from_50pc_off", |b| {
        b.iter(|| {
            let mut cal = shape_calibration(start_material(), params());
            let r = cal.run(&CalibrationOptions::default()).unwrap();
            assert!((r.values[0] - 0.1).abs() < 1e-3);
            r.evaluations
        })
    });
    g.finish();
}

criterion_group!(benches, objective_evaluation);
criterion_main!(benches);
