//! Fascicle length, pennation and curvature against closed forms: straight
//! tracts at known angles to a plane, a bipennate ±20° pair, circular arcs and
//! a helix of known curvature (noise-free and with noise on the points), an
//! aponeurosis given as points (a plane and a cylinder), the rejection
//! reasons, and whole phantoms tracked through tensors fitted to noisy DWI.

use pennate_dti::architecture::{
    Aponeurosis, ArchitectureOptions, Rejection, architecture, seeds_on_rectangle,
    surface_grid_points, tract_architecture,
};
use pennate_dti::eig3::compose_sym3;
use pennate_dti::synth::{Rng, signal, thesis_table};
use pennate_dti::track::{TensorField, TrackOptions};
use pennate_dti::{DwiSamples, FitMethod, GradientTable, TensorModel};
use pennate_io::gradients::VectorConvention;
use pennate_math::vec3::{Vec3, cross, dot, norm, normalised, sub};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// Points along `start + s t`, `s = 0, h, …, length`.
fn straight(start: Vec3, t: Vec3, length: f64, h: f64) -> Vec<Vec3> {
    let n = (length / h).round() as usize;
    (0..=n)
        .map(|i| {
            let s = length * i as f64 / n as f64;
            std::array::from_fn(|c| start[c] + s * t[c])
        })
        .collect()
}

fn xy_plane() -> Aponeurosis {
    Aponeurosis::plane([0.0, 0.0, 0.0], [0.0, 0.0, 2.0]).unwrap()
}

#[test]
fn straight_tracts_recover_length_and_pennation_to_rounding() {
    let o = ArchitectureOptions::default();
    for theta in [0.0, 5.0, 20.0, 35.0, 55.0] {
        for phi in [0.0, 40.0, 130.0] {
            let t = [
                deg(theta).cos() * deg(phi).cos(),
                deg(theta).cos() * deg(phi).sin(),
                deg(theta).sin(),
            ];
            let raw = straight([3.0, -2.0, 0.0], t, 40.0, 0.5);
            let a = tract_architecture(&raw, &xy_plane(), &o).unwrap();
            assert!(
                (a.length_mm - 40.0).abs() < 1e-9,
                "{theta}: {}",
                a.length_mm
            );
            assert!(
                (a.pennation_deg - theta).abs() < 1e-8,
                "{theta}: {}",
                a.pennation_deg
            );
            assert!(a.mean_curvature_per_m < 1e-6, "{}", a.mean_curvature_per_m);
            assert!(a.curvature_per_m.iter().all(|k| *k < 1e-6));
            assert!(!a.reversed && a.fit_rms_mm < 1e-10);
            // the same tract stored from its far end: reversed (unless it lies
            // in the plane), same numbers
            let back: Vec<Vec3> = raw.iter().rev().copied().collect();
            let b = tract_architecture(&back, &xy_plane(), &o).unwrap();
            assert_eq!(b.reversed, theta > 0.0);
            assert!((b.pennation_deg - theta).abs() < 1e-8);
            assert!((b.length_mm - 40.0).abs() < 1e-9);
        }
    }
}

#[test]
fn bipennate_plus_minus_20_degrees_with_noise_on_the_points() {
    // central aponeurosis x = 0; fibres leave it at +20° into x > 0 and at
    // −20° into x < 0, running along +z
    let apo = Aponeurosis::plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]).unwrap();
    let o = ArchitectureOptions::default();
    let mut rng = Rng::new(5);
    let sigma = 0.1; // mm, on every point
    let mut angles = Vec::new();
    for side in [1.0, -1.0] {
        for k in 0..20 {
            let t = [side * deg(20.0).sin(), 0.0, deg(20.0).cos()];
            let mut raw = straight([0.0, k as f64, 2.0 * k as f64], t, 50.0, 0.5);
            for p in raw.iter_mut() {
                for c in p.iter_mut() {
                    *c += sigma * rng.normal();
                }
            }
            let a = tract_architecture(&raw, &apo, &o).unwrap();
            // the noisy end points shorten or lengthen the fit by ~σ
            assert!((a.length_mm - 50.0).abs() < 0.5, "length {}", a.length_mm);
            assert!((a.pennation_deg - 20.0).abs() < 1.0, "{}", a.pennation_deg);
            assert!(a.initial_direction[0] * side > 0.0, "leaves on its side");
            angles.push(a.pennation_deg);
        }
    }
    let mean = angles.iter().sum::<f64>() / angles.len() as f64;
    assert!((mean - 20.0).abs() < 0.3, "mean pennation {mean}");
}

/// Points on a circle of radius `r` in the plane spanned by `a` and `b`,
/// centred at `c`, over `angle` radians, at arc spacing `h`.
fn arc(c: Vec3, a: Vec3, b: Vec3, r: f64, angle: f64, h: f64) -> Vec<Vec3> {
    let n = (r * angle / h).round() as usize;
    (0..=n)
        .map(|i| {
            let t = angle * i as f64 / n as f64;
            std::array::from_fn(|k| c[k] + r * (t.cos() * a[k] + t.sin() * b[k]))
        })
        .collect()
}

#[test]
fn circular_arcs_recover_curvature_and_converge_with_the_order() {
    let apo = Aponeurosis::plane([0.0, 0.0, -100.0], [0.0, 0.0, 1.0]).unwrap();
    let a = normalised([1.0, 0.2, 0.0]).unwrap();
    let b = normalised(cross([0.1, 0.3, 1.0], a)).unwrap();
    for r in [25.0, 50.0, 100.0] {
        let raw = arc([0.0, 0.0, 0.0], a, b, r, deg(60.0), 0.5);
        let kappa = 1000.0 / r;
        let length = r * deg(60.0);
        let mut last = f64::INFINITY;
        for order in [3, 4, 5, 6] {
            let o = ArchitectureOptions {
                polynomial_order: order,
                ..Default::default()
            };
            let t = tract_architecture(&raw, &apo, &o).unwrap();
            let mean_err = (t.mean_curvature_per_m - kappa).abs() / kappa;
            let max_err = t
                .curvature_per_m
                .iter()
                .map(|k| (k - kappa).abs() / kappa)
                .fold(0.0, f64::max);
            let len_err = (t.length_mm - length).abs() / length;
            eprintln!(
                "r {r} mm, order {order}: mean κ error {mean_err:.2e}, max pointwise {max_err:.2e}, length {len_err:.2e}"
            );
            // a 60° arc (the errors do not depend on r: same shape): order 3
            // within 3 % (mean) and 10 % (pointwise, at the ends)
            assert!(
                mean_err < 3e-2 && max_err < 0.1 && len_err < 1e-3,
                "order {order}"
            );
            if order >= 5 {
                // ~10× per order: order 5 gives 1.2e-4 (mean), 1.2e-3 (max)
                assert!(
                    mean_err < 2e-4 && max_err < 2e-3 && len_err < 2e-6,
                    "order {order}"
                );
            }
            assert!(max_err < last, "error falls with the order");
            last = max_err;
        }
    }
}

#[test]
fn helix_curvature_is_a_over_a2_plus_c2() {
    // r(t) = (a cos t, a sin t, c t): κ = a / (a² + c²), length √(a² + c²) T
    let (ra, c) = (30.0, 10.0);
    let tmax = 1.2;
    let n = 200;
    let raw: Vec<Vec3> = (0..=n)
        .map(|i| {
            let t = tmax * i as f64 / n as f64;
            [ra * t.cos(), ra * t.sin(), c * t]
        })
        .collect();
    let kappa = 1000.0 * ra / (ra * ra + c * c);
    let length = (ra * ra + c * c).sqrt() * tmax;
    let apo = Aponeurosis::plane([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]).unwrap();
    let o = ArchitectureOptions {
        polynomial_order: 6,
        ..Default::default()
    };
    let t = tract_architecture(&raw, &apo, &o).unwrap();
    assert!(
        (t.mean_curvature_per_m - kappa).abs() < 1e-4 * kappa,
        "{}",
        t.mean_curvature_per_m
    );
    assert!((t.length_mm - length).abs() < 1e-6 * length);
    // initial direction (0, a, c)/√(a²+c²): pennation asin(c/√(a²+c²))
    let pen = (c / (ra * ra + c * c).sqrt()).asin().to_degrees();
    assert!(
        (t.pennation_deg - pen).abs() < 1e-3,
        "{} vs {pen}",
        t.pennation_deg
    );
}

#[test]
fn noisy_arc_curvature_within_five_percent() {
    let apo = Aponeurosis::plane([0.0, 0.0, -100.0], [0.0, 0.0, 1.0]).unwrap();
    let mut rng = Rng::new(9);
    let r = 40.0;
    let mut raw = arc(
        [0.0; 3],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        r,
        deg(70.0),
        0.5,
    );
    for p in raw.iter_mut() {
        for c in p.iter_mut() {
            *c += 0.05 * rng.normal();
        }
    }
    let t = tract_architecture(&raw, &apo, &ArchitectureOptions::default()).unwrap();
    let kappa = 1000.0 / r;
    assert!(
        (t.mean_curvature_per_m - kappa).abs() < 0.05 * kappa,
        "{} vs {kappa}",
        t.mean_curvature_per_m
    );
}

#[test]
fn aponeurosis_as_points_plane_and_cylinder() {
    let o = ArchitectureOptions::default();
    // points on the plane z = 0 give the plane's answer
    let pts: Vec<Vec3> = (0..21)
        .flat_map(|i| (0..21).map(move |j| [i as f64 - 10.0, j as f64 - 10.0, 0.0]))
        .collect();
    let apo = Aponeurosis::points(pts, 12).unwrap();
    let t = [deg(25.0).cos(), 0.0, deg(25.0).sin()];
    let raw = straight([0.3, 0.2, 0.0], t, 30.0, 0.5);
    let a = tract_architecture(&raw, &apo, &o).unwrap();
    assert!((a.pennation_deg - 25.0).abs() < 1e-8, "{}", a.pennation_deg);
    // a cylinder of radius 40 mm about z: at (40, 0, z) the normal is x; a
    // fibre leaving at 30° to the surface, in the x–z plane
    let cyl: Vec<Vec3> = (0..72)
        .flat_map(|i| {
            let p = deg(5.0 * i as f64);
            (0..11).map(move |k| [40.0 * p.cos(), 40.0 * p.sin(), k as f64 * 2.0 - 10.0])
        })
        .collect();
    let apo = Aponeurosis::points(cyl, 11).unwrap();
    let t = [deg(30.0).sin(), 0.0, deg(30.0).cos()];
    let raw = straight([40.0, 0.0, 0.0], t, 30.0, 0.5);
    let a = tract_architecture(&raw, &apo, &o).unwrap();
    // the 11 nearest points (z = 0, ±2, ±4 at 0°; z = 0, ±2 at ±5°) are
    // symmetric about the radius: their plane's normal is radial
    assert!((a.pennation_deg - 30.0).abs() < 1e-6, "{}", a.pennation_deg);
    assert!(Aponeurosis::points(vec![[0.0; 3]; 2], 3).is_err());
    assert!(Aponeurosis::plane([0.0; 3], [0.0; 3]).is_err());
}

#[test]
fn implausible_tracts_are_rejected_with_the_reason_counted() {
    let o = ArchitectureOptions::default();
    let t = [deg(20.0).cos(), 0.0, deg(20.0).sin()];
    let mut zigzag = straight([0.0; 3], t, 30.0, 0.5);
    for (i, p) in zigzag.iter_mut().enumerate() {
        p[1] += if i % 2 == 0 { 2.0 } else { -2.0 };
    }
    let steep = [deg(75.0).cos(), 0.0, deg(75.0).sin()];
    let tracts = vec![
        straight([0.0; 3], t, 30.0, 0.5),                 // kept
        vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], // too few
        straight([0.0; 3], t, 5.0, 0.5),                  // too short
        arc([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 10.0, 2.0, 0.5), // 100 1/m
        straight([0.0; 3], steep, 30.0, 0.5),             // 75°
        zigzag,                                           // not smooth
        vec![[1.0; 3]; 10],                               // no length
    ];
    let r = architecture(&tracts, &xy_plane(), &o).unwrap();
    assert_eq!(r.accepted.len(), 1);
    assert_eq!(r.accepted[0].0, 0);
    let count = |why: Rejection| r.rejected.iter().find(|c| c.0 == why).unwrap().1;
    assert_eq!(count(Rejection::TooFewPoints), 2);
    assert_eq!(count(Rejection::TooShort), 1);
    assert_eq!(count(Rejection::TooCurved), 1);
    assert_eq!(count(Rejection::PennationTooLarge), 1);
    assert_eq!(count(Rejection::NotSmooth), 1);
    let bad = ArchitectureOptions {
        polynomial_order: 0,
        ..o
    };
    assert!(architecture(&tracts, &xy_plane(), &bad).is_err());
}

/// Tensors fitted (OLS) to noisy DWI of the field `e1(voxel)`, on a 1 mm grid
/// (world = voxel coordinates, the table in the voxel frame).
fn fitted_field(dims: [usize; 3], e1: impl Fn(Vec3) -> Vec3, sigma: f64) -> TensorField {
    let (bvals, bvecs) = thesis_table();
    let gtab = GradientTable::new(
        &bvals,
        &bvecs,
        50.0,
        1e-3,
        VectorConvention::FslImage,
        "thesis table",
    )
    .unwrap();
    let n: usize = dims.iter().product();
    let nt = bvals.len();
    let mut data = vec![0.0; n * nt];
    let mut rng = Rng::new(3);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let v = i + dims[0] * (j + dims[1] * k);
                let a = e1([i as f64, j as f64, k as f64]);
                let t = if a[2].abs() < 0.9 {
                    [0.0, 0.0, 1.0]
                } else {
                    [1.0, 0.0, 0.0]
                };
                let b = normalised(cross(a, t)).unwrap();
                let d = compose_sym3(&[2.1e-3, 1.1e-3, 0.9e-3], &[a, b, cross(a, b)]);
                for (vol, s) in signal(&d, 1000.0, &bvals, &bvecs).into_iter().enumerate() {
                    data[v + n * vol] = s + sigma * rng.normal();
                }
            }
        }
    }
    let fit = TensorModel::new(gtab, FitMethod::Ols)
        .unwrap()
        .fit(
            &DwiSamples {
                dims: [dims[0], dims[1], dims[2], nt],
                data: &data,
            },
            &vec![true; n],
        )
        .unwrap();
    TensorField {
        dims,
        voxel_size: [1.0; 3],
        tensors: fit
            .voxels
            .iter()
            .map(|t| compose_sym3(&t.evals, &t.evecs))
            .collect(),
        mask: vec![true; n],
    }
}

#[test]
fn tracked_phantom_at_30_degrees_recovers_pennation_and_length() {
    // fibres at 30° to the plane z = −0.5 (the volume's lower face), 20 mm thick
    let dims = [48, 12, 20];
    let t = [deg(30.0).cos(), 0.0, deg(30.0).sin()];
    let apo = Aponeurosis::plane([0.0, 0.0, -0.5], [0.0, 0.0, 1.0]).unwrap();
    for sigma in [0.0, 10.0] {
        let field = fitted_field(dims, |_| t, sigma);
        let seeds = seeds_on_rectangle(
            [2.0, 3.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [6.0, 5.0],
            1.0,
        );
        let o = TrackOptions {
            step_mm: 0.25,
            ..Default::default()
        };
        let tracts = field.track(&seeds, &o);
        assert_eq!(tracts.len(), seeds.len());
        let r = architecture(&tracts, &apo, &ArchitectureOptions::default()).unwrap();
        assert_eq!(r.accepted.len(), seeds.len(), "{:?}", r.rejected);
        for (_, a) in &r.accepted {
            // from face to face: 20 mm / sin 30° = 40 mm, less up to a step at
            // each end (noise makes the tract wander: up to 1 % longer)
            assert!(
                a.length_mm > 39.0 && a.length_mm <= if sigma == 0.0 { 40.0 + 1e-9 } else { 40.4 },
                "σ {sigma}: {}",
                a.length_mm
            );
            let tol = if sigma == 0.0 { 1e-6 } else { 1.5 };
            assert!(
                (a.pennation_deg - 30.0).abs() < tol,
                "σ {sigma}: {}",
                a.pennation_deg
            );
            assert!(a.mean_curvature_per_m < if sigma == 0.0 { 1e-3 } else { 5.0 });
        }
    }
}

#[test]
fn tracked_circular_field_recovers_curvature() {
    // e1 tangent to circles about the line (x, y) = (−10, −10): tracts are
    // circular arcs of radius = the seed's distance from it
    let dims = [44, 44, 4];
    let c = [-10.0, -10.0];
    let tangent = move |p: Vec3| normalised([-(p[1] - c[1]), p[0] - c[0], 0.0]).unwrap();
    let apo = Aponeurosis::plane([0.0, -0.5, 0.0], [0.0, 1.0, 0.0]).unwrap();
    for sigma in [0.0, 10.0] {
        let field = fitted_field(dims, tangent, sigma);
        let seeds: Vec<Vec3> = [30.0, 35.0, 40.0]
            .iter()
            .map(|r| [c[0] + r * deg(45.0).cos(), c[1] + r * deg(45.0).sin(), 1.5])
            .collect();
        let o = TrackOptions {
            step_mm: 0.25,
            ..Default::default()
        };
        let tracts = field.track(&seeds, &o);
        // circular fibres meet the plane steeply (~70°): no pennation limit
        let ao = ArchitectureOptions {
            polynomial_order: 4,
            max_pennation_deg: 90.0,
            ..Default::default()
        };
        let r = architecture(&tracts, &apo, &ao).unwrap();
        assert_eq!(r.accepted.len(), 3, "{:?}", r.rejected);
        for ((_, a), radius) in r.accepted.iter().zip([30.0, 35.0, 40.0]) {
            let kappa = 1000.0 / radius;
            eprintln!(
                "σ {sigma}, r {radius}: κ {:.3} 1/m (truth {kappa:.3}), length {:.2} mm",
                a.mean_curvature_per_m, a.length_mm
            );
            // measured: 0.1 % noise-free, 0.7 % with σ = 10
            let tol = if sigma == 0.0 { 0.005 } else { 0.02 };
            assert!((a.mean_curvature_per_m - kappa).abs() < tol * kappa);
        }
    }
}

#[test]
fn tracts_are_grouped_by_the_region_of_their_origin() {
    use pennate_dti::architecture::{RegionLabels, group_by_region};
    // 2 mm voxels, shifted by (−10, 0, 0): label 1 for x < 0 mm, 2 for x ≥ 0
    let dims = [10usize, 4, 4];
    let mut affine = nalgebra::Matrix4::<f64>::identity() * 2.0;
    affine[(3, 3)] = 1.0;
    affine[(0, 3)] = -9.0;
    let samples: Vec<f64> = (0..160)
        .map(|v| if v % 10 < 5 { 1.0 } else { 2.0 })
        .collect();
    let regions = RegionLabels::new(dims, &samples, affine).unwrap();
    assert_eq!(regions.label_at([-5.0, 2.0, 2.0]), 1);
    assert_eq!(regions.label_at([5.0, 2.0, 2.0]), 2);
    assert_eq!(regions.label_at([50.0, 2.0, 2.0]), 0, "outside");
    let t = [deg(20.0).cos(), 0.0, deg(20.0).sin()];
    let tracts = vec![
        straight([-6.0, 2.0, 0.0], t, 30.0, 0.5),
        straight([4.0, 2.0, 0.0], t, 30.0, 0.5),
        straight([-4.0, 2.0, 0.0], t, 30.0, 0.5),
        straight([60.0, 2.0, 0.0], t, 30.0, 0.5),
    ];
    let arch = architecture(&tracts, &xy_plane(), &ArchitectureOptions::default()).unwrap();
    let g = group_by_region(&arch, &regions);
    let got: Vec<(i64, Vec<usize>)> = g.into_iter().map(|r| (r.label, r.tracts)).collect();
    assert_eq!(got, vec![(0, vec![3]), (1, vec![0, 2]), (2, vec![1])]);
    assert!(RegionLabels::new(dims, &vec![0.5; 160], affine).is_err());
    assert!(RegionLabels::new(dims, &samples[..10], affine).is_err());
}

/// A bipennate DWI phantom: fibres at +20° on one side of the central
/// aponeurosis y = 9.5 and at −20° on the other, tensors fitted to noise-free
/// and noisy (σ = 10 on S0 = 1000) DWI, tracked from seeds beside the aponeurosis on each side and
/// kept on their side by a region (the tensors blend across the plane, so an
/// unbounded tract would bend into the other family). Each tract runs from
/// its seed 0.5 mm off the plane to the volume's face 9.5 mm away: 9.5 / sin 20°
/// = 27.78 mm, less up to a step (1 mm with noise); pennation 20° on both
/// sides (to 1e-6°, 1.5° with noise).
#[test]
fn bipennate_dwi_phantom_tracked_on_each_side_of_the_aponeurosis() {
    let dims = [40, 20, 8];
    let s = deg(20.0).sin();
    let c = deg(20.0).cos();
    let apo = Aponeurosis::plane([0.0, 9.5, 0.0], [0.0, 1.0, 0.0]).unwrap();
    for sigma in [0.0, 10.0] {
        let field = fitted_field(
            dims,
            |p| {
                if p[1] > 9.5 {
                    [c, s, 0.0]
                } else {
                    [c, -s, 0.0]
                }
            },
            sigma,
        );
        let o = TrackOptions {
            step_mm: 0.25,
            ..Default::default()
        };
        for (y, inside) in [
            (
                10.0,
                Box::new(|p: [f64; 3]| p[1] >= 10.0) as Box<dyn Fn([f64; 3]) -> bool + Sync>,
            ),
            (9.0, Box::new(|p: [f64; 3]| p[1] <= 9.0)),
        ] {
            let seeds: Vec<[f64; 3]> = (0..4)
                .flat_map(|i| (2..6).map(move |k| [4.0 + 2.0 * i as f64, y, k as f64]))
                .collect();
            let tracts = field.track_within(&seeds, &o, &*inside);
            assert_eq!(tracts.len(), seeds.len(), "σ {sigma}, side y = {y}");
            let r = architecture(&tracts, &apo, &ArchitectureOptions::default()).unwrap();
            assert_eq!(r.accepted.len(), seeds.len(), "{:?}", r.rejected);
            let tol = if sigma == 0.0 { 1e-6 } else { 1.5 };
            for (_, a) in &r.accepted {
                assert!(
                    (a.pennation_deg - 20.0).abs() < tol,
                    "σ {sigma}, y {y}: pennation {}",
                    a.pennation_deg
                );
                let full = 9.5 / s;
                // noise makes a tract wander and may end it a little early,
                // as in the 30° phantom (within 1 mm there)
                let (short, long) = if sigma == 0.0 {
                    (0.25 + 1e-6, 1e-6)
                } else {
                    (1.0, 0.3)
                };
                assert!(
                    a.length_mm > full - short && a.length_mm < full + long,
                    "σ {sigma}, y {y}: length {} against {full}",
                    a.length_mm
                );
            }
        }
    }
}

/// The grid over a triangle: n² points, the centroids of the n² similar
/// sub-triangles — for the right triangle (0,0,0), (3,0,0), (0,3,0) and
/// n = 3 exactly the points (i + 1/3, j + 1/3), i + j ≤ 2, and
/// (i + 2/3, j + 2/3), i + j ≤ 1; on any triangle all strictly inside, their
/// mean the triangle's centroid (equal areas), in its plane; a degenerate
/// triangle gives none.
#[test]
fn triangle_grid_points_are_the_centroids_of_the_sub_triangles() {
    use pennate_dti::architecture::triangle_grid_points;
    let right = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 3.0, 0.0]];
    let mut p = triangle_grid_points(&[right], 3);
    p.sort_by(|a, b| (a[0], a[1]).partial_cmp(&(b[0], b[1])).unwrap());
    let mut want = Vec::new();
    for j in 0..3 {
        for i in 0..3 - j {
            want.push([i as f64 + 1.0 / 3.0, j as f64 + 1.0 / 3.0]);
            if i + j < 2 {
                want.push([i as f64 + 2.0 / 3.0, j as f64 + 2.0 / 3.0]);
            }
        }
    }
    want.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(p.len(), 9);
    for (q, w) in p.iter().zip(&want) {
        assert!(
            (q[0] - w[0]).abs() < 1e-14 && (q[1] - w[1]).abs() < 1e-14 && q[2] == 0.0,
            "{q:?} vs {w:?}"
        );
    }
    let t = [[1.0, -2.0, 0.5], [4.0, 1.0, 2.0], [-1.0, 3.0, 5.0]];
    let degenerate = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]];
    for n in 1..=6 {
        let p = triangle_grid_points(&[t, degenerate], n);
        assert_eq!(p.len(), n * n);
        let e1 = sub(t[1], t[0]);
        let e2 = sub(t[2], t[0]);
        let normal = cross(e1, e2);
        let mut mean = [0.0; 3];
        for q in &p {
            let d = sub(*q, t[0]);
            assert!(dot(d, normal).abs() < 1e-12 * norm(normal), "in the plane");
            // barycentric coordinates, all > 0
            let (a11, a12, a22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
            let (b1, b2) = (dot(d, e1), dot(d, e2));
            let det = a11 * a22 - a12 * a12;
            let u = (a22 * b1 - a12 * b2) / det;
            let v = (a11 * b2 - a12 * b1) / det;
            assert!(u > 0.0 && v > 0.0 && u + v < 1.0, "inside: {u} {v}");
            for c in 0..3 {
                mean[c] += q[c] / (n * n) as f64;
            }
        }
        for c in 0..3 {
            let centroid = (t[0][c] + t[1][c] + t[2][c]) / 3.0;
            assert!((mean[c] - centroid).abs() < 1e-12, "n {n}: mean {mean:?}");
        }
    }
}

/// A rectangle `[x0, x0 + a] × [y0, y0 + b]` in z = 0 as a fan of triangles
/// about its centre (`k` triangles per side), then rotated by `rot`.
fn fan_rectangle(
    x0: f64,
    y0: f64,
    a: f64,
    b: f64,
    k: usize,
    rot: impl Fn(Vec3) -> Vec3,
) -> Vec<[Vec3; 3]> {
    let c = [x0 + a / 2.0, y0 + b / 2.0, 0.0];
    let corners = [
        [x0, y0],
        [x0 + a, y0],
        [x0 + a, y0 + b],
        [x0, y0 + b],
        [x0, y0],
    ];
    let mut out = Vec::new();
    for s in 0..4 {
        let (p, q) = (corners[s], corners[s + 1]);
        for t in 0..k {
            let at = |f: f64| [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), 0.0];
            let (f0, f1) = (t as f64 / k as f64, (t + 1) as f64 / k as f64);
            out.push([rot(c), rot(at(f0)), rot(at(f1))]);
        }
    }
    out
}

#[test]
fn surface_grid_points_are_a_square_grid_whatever_the_triangulation() {
    let id = |p: Vec3| p;
    // a 6 × 4 mm rectangle: two triangles, or a fan of 4 × 5 triangles; the
    // grid points (x0 + (i + ½)s, y0 + (j + ½)s) lie on the shared diagonal
    // and on the fan's spokes, and must be counted once
    let two = vec![
        [[3.0, 1.0, 0.0], [9.0, 1.0, 0.0], [3.0, 5.0, 0.0]],
        [[9.0, 1.0, 0.0], [9.0, 5.0, 0.0], [3.0, 5.0, 0.0]],
    ];
    for s in [1.0, 0.5, 2.0] {
        let want = (24.0 / (s * s)) as usize;
        let grid = surface_grid_points(&two, s).unwrap();
        assert_eq!(grid.len(), want, "area / spacing² at {s} mm");
        let fan = surface_grid_points(&fan_rectangle(3.0, 1.0, 6.0, 4.0, 5, id), s).unwrap();
        assert_eq!(fan.len(), want, "fan at {s} mm");
        for (g, f) in grid.iter().zip(&fan) {
            assert!(norm(sub(*g, *f)) < 1e-12, "{g:?} {f:?}");
        }
        for (k, g) in grid.iter().enumerate() {
            let per_row = (6.0 / s) as usize;
            let (i, j) = ((k % per_row) as f64, (k / per_row) as f64);
            let want = [3.0 + (i + 0.5) * s, 1.0 + (j + 0.5) * s, 0.0];
            assert!(norm(sub(*g, want)) < 1e-12, "{g:?} against {want:?}");
        }
    }
    // tilted 30° about x and turned 20° about z: the same number, every point
    // on the plane, nearest neighbours one spacing apart
    let (a, b) = (30f64.to_radians(), 20f64.to_radians());
    let rot = |p: Vec3| {
        let q = [
            p[0],
            p[1] * a.cos() - p[2] * a.sin(),
            p[1] * a.sin() + p[2] * a.cos(),
        ];
        [
            q[0] * b.cos() - q[1] * b.sin(),
            q[0] * b.sin() + q[1] * b.cos(),
            q[2] + 7.0,
        ]
    };
    let tilted = surface_grid_points(&fan_rectangle(3.0, 1.0, 6.0, 4.0, 3, rot), 1.0).unwrap();
    let n = normalised(cross(
        sub(rot([1.0, 0.0, 0.0]), rot([0.0; 3])),
        sub(rot([0.0, 1.0, 0.0]), rot([0.0; 3])),
    ))
    .unwrap();
    let near = |p: Vec3| {
        tilted
            .iter()
            .filter(|q| norm(sub(**q, p)) > 1e-9)
            .map(|q| norm(sub(*q, p)))
            .fold(f64::INFINITY, f64::min)
    };
    let origin = rot([0.0; 3]);
    let count = tilted.len() as f64;
    assert!(
        (count - 24.0).abs() <= 20.0,
        "{count}: area / s² within the boundary cells"
    );
    for p in &tilted {
        assert!(dot(sub(*p, origin), n).abs() < 1e-9, "in the plane");
        assert!((near(*p) - 1.0).abs() < 1e-9, "spacing {}", near(*p));
    }
    // a point count near area / s² for a spacing that does not divide the sides
    let odd = surface_grid_points(&two, 0.7).unwrap().len() as f64;
    assert!((odd - 24.0 / 0.49).abs() < 2.0 * (6.0 + 4.0) / 0.7, "{odd}");

    // refused: a closed surface, a spacing that is not positive, too many seeds
    let tet = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let closed = vec![
        [tet[0], tet[2], tet[1]],
        [tet[0], tet[1], tet[3]],
        [tet[0], tet[3], tet[2]],
        [tet[1], tet[2], tet[3]],
    ];
    let e = surface_grid_points(&closed, 0.1).unwrap_err().to_string();
    assert!(e.contains("no mean plane"), "{e}");
    for bad in [0.0, -1.0, f64::NAN] {
        let e = surface_grid_points(&two, bad).unwrap_err().to_string();
        assert!(e.contains("positive distance in mm"), "{e}");
    }
    let e = surface_grid_points(&two, 1e-4).unwrap_err().to_string();
    assert!(e.contains("more than 10000000 seeds"), "{e}");
}
