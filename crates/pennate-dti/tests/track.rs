//! Streamlines of known fields: a uniform field gives straight lines of the
//! predicted length; a helical field is followed; the stopping rules hold.

// Component loops index several arrays in step.
#![allow(clippy::needless_range_loop)]

use pennate_dti::eig3::compose_sym3;
use pennate_dti::track::{TensorField, TrackOptions, seeds_in_mask, seeds_on_grid};

fn field(dims: [usize; 3], vs: [f64; 3], dir: impl Fn([f64; 3]) -> [f64; 3]) -> TensorField {
    let n = dims.iter().product::<usize>();
    let mut tensors = Vec::with_capacity(n);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = [i as f64 * vs[0], j as f64 * vs[1], k as f64 * vs[2]];
                let e1 = dir(p);
                let t = if e1[0].abs() < 0.9 {
                    [1.0, 0.0, 0.0]
                } else {
                    [0.0, 1.0, 0.0]
                };
                let mut e2 = [
                    e1[1] * t[2] - e1[2] * t[1],
                    e1[2] * t[0] - e1[0] * t[2],
                    e1[0] * t[1] - e1[1] * t[0],
                ];
                let n2 = (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]).sqrt();
                e2 = [e2[0] / n2, e2[1] / n2, e2[2] / n2];
                let e3 = [
                    e1[1] * e2[2] - e1[2] * e2[1],
                    e1[2] * e2[0] - e1[0] * e2[2],
                    e1[0] * e2[1] - e1[1] * e2[0],
                ];
                tensors.push(compose_sym3(&[2e-3, 0.5e-3, 0.4e-3], &[e1, e2, e3]));
            }
        }
    }
    TensorField {
        dims,
        voxel_size: vs,
        tensors,
        mask: vec![true; n],
    }
}

#[test]
fn uniform_field_gives_straight_lines_through_the_volume() {
    let f = field([5, 5, 21], [1.0, 1.0, 2.0], |_| [0.0, 0.0, 1.0]);
    let o = TrackOptions {
        step_mm: 0.5,
        min_length_mm: 1.0,
        ..Default::default()
    };
    let lines = f.track(&[[2.0, 2.0, 10.0]], &o);
    assert_eq!(lines.len(), 1);
    let l = &lines[0];
    for p in l {
        assert!((p[0] - 2.0).abs() < 1e-12 && (p[1] - 2.0).abs() < 1e-12);
    }
    // the volume spans k in [-0.5, 20.5] = 42 mm; the line stops at the edge
    let len = 0.5 * (l.len() - 1) as f64;
    assert!((len - 41.0).abs() <= 1.0, "length {len}");
    // a seed-mask grid of 2 mm gives seeds at every other voxel along k
    let seeds = seeds_on_grid(&f.mask, f.dims, f.voxel_size, 2.0);
    assert_eq!(seeds.len(), 3 * 3 * 21);
    assert_eq!(seeds_in_mask(&f.mask, f.dims, 2).len(), 8 * 5 * 5 * 21);
}

#[test]
fn helix_is_followed_by_rk4() {
    // e1 = tangent of circles about the z axis through the centre (c, c):
    // streamlines must stay at their starting radius.
    let c = 10.0;
    let f = field([21, 21, 3], [1.0, 1.0, 1.0], |p| {
        let (x, y) = (p[0] - c, p[1] - c);
        let r = (x * x + y * y).sqrt().max(1e-9);
        [-y / r, x / r, 0.0]
    });
    let o = TrackOptions {
        step_mm: 0.2,
        min_length_mm: 1.0,
        max_angle_deg: 30.0,
        max_length_mm: 20.0,
        ..Default::default()
    };
    let lines = f.track(&[[c + 6.0, c, 1.0]], &o);
    assert_eq!(lines.len(), 1);
    let worst = lines[0]
        .iter()
        .map(|p| (((p[0] - c).powi(2) + (p[1] - c).powi(2)).sqrt() - 6.0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "radius drift {worst} mm");
}

#[test]
fn stops_on_fa_mask_and_angle() {
    let mut f = field([5, 5, 21], [1.0; 3], |p| {
        if p[2] < 10.0 {
            [0.0, 0.0, 1.0]
        } else {
            [1.0, 0.0, 0.0]
        }
    });
    let o = TrackOptions {
        step_mm: 0.5,
        min_length_mm: 0.0,
        max_angle_deg: 30.0,
        ..Default::default()
    };
    let l = &f.track(&[[2.0, 2.0, 5.0]], &o)[0];
    assert!(l.iter().all(|p| p[2] < 10.5), "must stop at the 90° turn");
    // mask: cut the volume at k = 7
    for k in 8..21 {
        for j in 0..5 {
            for i in 0..5 {
                f.mask[i + 5 * (j + 5 * k)] = false;
            }
        }
    }
    let l = &f.track(&[[2.0, 2.0, 3.0]], &o)[0];
    assert!(l.iter().all(|p| p[2] <= 7.5), "must stop at the mask");
    // FA: isotropic tensors stop the line (and do not seed)
    let iso = TensorField {
        tensors: vec![[1e-3, 0.0, 1e-3, 0.0, 0.0, 1e-3]; 125],
        mask: vec![true; 125],
        dims: [5, 5, 5],
        voxel_size: [1.0; 3],
    };
    assert!(iso.track(&[[2.0, 2.0, 2.0]], &o).is_empty());
}

/// Along z with FA 0.35 below k = 10 and 0.74 from k = 10 (tensors built
/// from their eigenvalues): an upper FA stop of 0.5 ends the line where the
/// interpolated FA crosses it, between the two voxel planes, and a seed above
/// it is not tracked; with the default (1) the line runs through.
#[test]
fn an_upper_fa_stop_ends_the_line_where_fa_rises_above_it() {
    let dims = [5, 5, 21];
    let mut tensors = Vec::new();
    for k in 0..dims[2] {
        let l = if k < 10 {
            [1.4e-3, 0.9e-3, 0.7e-3]
        } else {
            [2.0e-3, 0.5e-3, 0.4e-3]
        };
        for _ in 0..dims[0] * dims[1] {
            let axes = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
            tensors.push(compose_sym3(&l, &axes));
        }
    }
    let n = tensors.len();
    let f = TensorField {
        dims,
        voxel_size: [1.0; 3],
        tensors,
        mask: vec![true; n],
    };
    let o = TrackOptions {
        step_mm: 0.25,
        min_length_mm: 0.0,
        fa_max: 0.5,
        ..Default::default()
    };
    let l = &f.track(&[[2.0, 2.0, 3.0]], &o)[0];
    let top = l.iter().map(|p| p[2]).fold(f64::MIN, f64::max);
    assert!(top > 9.0 && top < 10.0, "stopped at z = {top}");
    assert!(f.track(&[[2.0, 2.0, 15.0]], &o).is_empty());
    let free = TrackOptions { fa_max: 1.0, ..o };
    let top = f.track(&[[2.0, 2.0, 3.0]], &free)[0]
        .iter()
        .map(|p| p[2])
        .fold(f64::MIN, f64::max);
    assert!(top > 19.5, "runs through without an upper stop: {top}");
}

/// A region (here the half-space z < 6.3, standing for a mesh) ends every
/// line before its first point outside; seeds outside give no line.
#[test]
fn tracking_within_a_region_stops_at_its_boundary() {
    let f = field([5, 5, 21], [1.0; 3], |_| [0.0, 0.0, 1.0]);
    let o = TrackOptions {
        step_mm: 0.5,
        min_length_mm: 0.0,
        ..Default::default()
    };
    let inside = |p: [f64; 3]| p[2] < 6.3;
    let lines = f.track_within(&[[2.0, 2.0, 3.0], [2.0, 2.0, 12.0]], &o, &inside);
    assert_eq!(lines.len(), 1, "the seed at z = 12 is outside");
    let top = lines[0].iter().map(|p| p[2]).fold(f64::MIN, f64::max);
    assert!((6.0 - 1e-12..6.3).contains(&top), "stopped at z = {top}");
    assert!(lines[0].iter().all(|p| inside(*p)));
}
