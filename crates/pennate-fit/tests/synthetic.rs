//! The synthetic data are what they claim: points on the analytic curved
//! ellipsoid (the shape the Belly generator discretises), noise of the stated σ.

use pennate_fit::synthetic::{Bipennate, CurvedEllipsoid, Lcg};
use pennate_fit::{FaceSelection, distance};
use pennate_mesh::{Belly, BellyProfile};

#[test]
fn curved_ellipsoid_points_lie_on_the_generated_bowed_belly() {
    let shape = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 6.0],
        bow: 5.0,
    };
    let fine = Belly {
        length: 50.0,
        radii: [8.0, 6.0],
        bow: 5.0,
        elements: [24, 1, 24],
        profile: BellyProfile::Ellipsoid,
    }
    .generate();
    let pts = shape.sample(3000, 1);
    let d = distance(
        &fine.mesh,
        &fine.coordinates,
        &FaceSelection::Group("surface".into()),
        &pts,
    )
    .unwrap();
    eprintln!("analytic points to a 24×1×24 Hermite discretisation: {d:?}");
    assert!(d.rms < 2e-3 && d.max < 0.05, "{d:?}");
    // normals are unit and outward
    for (u, t) in [(0.3, 0.2), (0.5, 2.0), (0.8, 4.0)] {
        let p = shape.point(u, t);
        let n = shape.normal(u, t);
        assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-12);
        let xc = 5.0 * (std::f64::consts::PI * p[2] / 50.0).sin();
        assert!(n[0] * (p[0] - xc) + n[1] * p[1] > 0.0);
    }
}

#[test]
fn sampled_noise_has_the_requested_deviation() {
    let shape = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 0.0,
    };
    let (noisy, clean) = shape.sample_noisy(20000, 0.3, 5);
    let n = 3.0 * noisy.len() as f64;
    let s2: f64 = noisy
        .iter()
        .zip(&clean)
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).powi(2)))
        .sum();
    let sigma = (s2 / n).sqrt();
    assert!((sigma - 0.3).abs() < 0.005, "{sigma}");
    // and the generator is deterministic
    assert_eq!(
        shape.sample_noisy(10, 0.3, 5).0,
        shape.sample_noisy(10, 0.3, 5).0
    );
    let mut a = Lcg(1);
    let mean: f64 = (0..100000).map(|_| a.uniform()).sum::<f64>() / 1e5;
    assert!((mean - 0.5).abs() < 0.005);
}

#[test]
fn bipennate_families_are_mirror_images_about_the_plane() {
    let f = Bipennate {
        plane_y: 10.0,
        angle_deg: 20.0,
    };
    let up = f.direction(&[0.0, 12.0, 0.0]);
    let down = f.direction(&[0.0, 8.0, 0.0]);
    assert!((up[1] + down[1]).abs() < 1e-15 && (up[0] - down[0]).abs() < 1e-15);
    assert!((up[1].atan2(up[0]).to_degrees() + 20.0).abs() < 1e-12);
}
