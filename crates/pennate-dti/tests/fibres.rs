//! Fibre selection, sign consistency and sign-free neighbourhood averaging.

use pennate_dti::fibres::{FibreMaps, FibreOptions, Orientation, fibre_samples};
use pennate_dti::mask::S0Threshold;
use pennate_dti::sign::{dominant_axis, orient_to_axis};
use pennate_dti::smooth::{Neighbourhood, average_dyadic};
use pennate_dti::world::Frame;
use pennate_io::gradients::VectorConvention;

#[test]
fn averaging_is_sign_free_and_removes_an_outlier() {
    let dims = [3, 3, 3];
    let mut d: Vec<Option<[f64; 3]>> = (0..27)
        .map(|v| {
            Some(if v % 2 == 0 {
                [0.0, 0.0, 1.0]
            } else {
                [0.0, 0.0, -1.0]
            })
        })
        .collect();
    d[13] = Some([1.0, 0.0, 0.0]); // centre voxel is an outlier
    d[0] = None;
    let a = average_dyadic(&d, dims, [1.0; 3], Neighbourhood::Cube(1));
    let c = a[13].unwrap();
    assert!((c[2].abs() - 1.0).abs() < 1e-12, "{c:?}");
    assert!(a[0].is_none());
    // radius 1 mm on a 1 mm grid: the 6-neighbourhood plus the centre
    let r = average_dyadic(&d, dims, [1.0; 3], Neighbourhood::Radius(1.0));
    assert!((r[13].unwrap()[2].abs() - 1.0).abs() < 1e-12);
}

#[test]
fn orientation_to_an_axis_and_the_dominant_axis() {
    let mut v = vec![[0.0, 0.1, 1.0], [0.0, -0.1, -1.0], [0.1, 0.0, -0.99]];
    let ax = dominant_axis(&v).unwrap();
    assert!(ax[2] > 0.99);
    let flips = orient_to_axis(&mut v, [0.0, 0.0, 1.0]);
    assert_eq!(flips, 2);
    assert!(v.iter().all(|x| x[2] > 0.0));
}

#[test]
fn thresholds_are_applied_in_order_and_counted() {
    let dims = [4, 1, 1];
    let e1 = vec![[1.0, 0.0, 0.0]; 4];
    let fa = vec![0.5, 0.2, 0.6, 0.7];
    let md = vec![1e-3; 4];
    let s0 = vec![100.0, 100.0, 10.0, 90.0];
    let fitted = vec![true, true, true, false];
    let maps = FibreMaps {
        dims,
        e1: &e1,
        fa: &fa,
        md: &md,
        s0: &s0,
        fitted: &fitted,
    };
    let frame = Frame::new(
        nalgebra::Matrix4::new_scaling(2.0),
        VectorConvention::FslImage,
    );
    let opts = FibreOptions {
        s0_threshold: S0Threshold::FractionOfMax(0.5),
        orientation: Orientation::Axis([-1.0, 0.0, 0.0]),
        ..Default::default()
    };
    let s = fibre_samples(&maps, &frame, &opts);
    assert_eq!(
        (s.counts.fitted, s.counts.after_s0, s.counts.after_fa),
        (3, 2, 1)
    );
    assert_eq!(s.s0_cutoff, Some(50.0));
    assert_eq!(s.ijk, vec![[0, 0, 0]]);
    assert_eq!(s.points, vec![[0.0, 0.0, 0.0]]);
    // diagonal affine, det > 0, FSL convention: x is flipped, then oriented to -x
    assert_eq!(s.directions, vec![[-1.0, 0.0, 0.0]]);
    assert_eq!(s.flips, 0);
    let abs = fibre_samples(
        &maps,
        &frame,
        &FibreOptions {
            s0_threshold: S0Threshold::Absolute(5.0),
            ..Default::default()
        },
    );
    assert_eq!(abs.counts.after_s0, 3);
    assert_eq!(abs.counts.after_fa, 2);
}
