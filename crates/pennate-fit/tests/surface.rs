//! Surface (geometry) fitting: exactness, monotone RMS, smoothing behaviour, the
//! noisy curved ellipsoid, fixed parameters, refusal of inverted fits, bad input.

use pennate_fit::synthetic::{CurvedEllipsoid, Lcg};
use pennate_fit::{
    FaceSelection, FaceSmoothing, FitError, FixedParameter, GroupWeights, SmoothingForm,
    StopReason, SurfaceFit, SurfaceFitOptions, VolumeSmoothing, distance,
};
use pennate_mesh::faces::FaceRef;
use pennate_mesh::field::Field;
use pennate_mesh::labels::ValueLabel;
use pennate_mesh::mesh::Mesh;
use pennate_mesh::template::ElementFieldDef;
use pennate_mesh::{Belly, BellyProfile, BoxBasis, ScaleFactorMode, generate_box};

fn group(name: &str) -> FaceSelection {
    FaceSelection::Group(name.to_string())
}

fn straight_ellipsoid() -> pennate_mesh::Generated {
    Belly {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 0.0,
        elements: [6, 2, 8],
        profile: BellyProfile::Ellipsoid,
    }
    .generate()
}

/// Points on the tilted plane z = 1 + 0.1 x − 0.05 y over the top of a
/// 3 × 2 × 1 mm box: every basis represents the plane, so an unsmoothed fit of
/// the top faces reproduces it to rounding in one iteration.
#[test]
fn points_on_a_plane_are_fitted_exactly_by_every_basis() {
    let mut rng = Lcg(5);
    let pts: Vec<[f64; 3]> = (0..400)
        .map(|_| {
            let (x, y) = (3.0 * rng.uniform(), 2.0 * rng.uniform());
            [x, y, 1.0 + 0.1 * x - 0.05 * y]
        })
        .collect();
    for basis in [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicLagrange,
        BoxBasis::CubicHermite,
    ] {
        let g = generate_box([3.0, 2.0, 1.0], [3, 2, 1], basis);
        let fit = SurfaceFit::new(
            &g.mesh,
            &g.coordinates,
            &group("z1"),
            SurfaceFitOptions::unsmoothed(),
        )
        .unwrap();
        let r = fit.fit(&pts, None).unwrap();
        let first = &r.report.iterations[0];
        eprintln!(
            "{basis:?}: initial rms {:.3e}, after 1 iteration rms {:.3e} max {:.3e}",
            r.report.initial.rms, first.rms, first.max
        );
        assert!(r.report.initial.rms > 0.05);
        assert!(first.max < 1e-10, "{basis:?}: max {}", first.max);
        assert_eq!(r.report.stop, StopReason::Converged);
        // the plane is reproduced between the points too
        let check: Vec<[f64; 3]> = (0..50)
            .map(|i| {
                let (x, y) = (0.06 * i as f64, 0.04 * i as f64);
                [x, y, 1.0 + 0.1 * x - 0.05 * y]
            })
            .collect();
        let d = distance(&g.mesh, &r.geometry, &group("z1"), &check).unwrap();
        assert!(d.max < 1e-10, "{basis:?}: between points {}", d.max);
    }
}

/// Applies x ↦ A x + t to every nodal parameter (values get t, derivatives not):
/// an exactly representable change of a Hermite surface.
fn affine(mesh: &Mesh, field: &Field, a: [[f64; 3]; 3], t: [f64; 3]) -> Field {
    let mut out = field.clone();
    for n in 0..mesh.node_count() {
        for (_, comp, label, version) in field.node_parameters(n) {
            if comp != 0 {
                continue;
            }
            let x: Vec<f64> = (0..3)
                .map(|k| field.node_value(n, k, label, version).unwrap())
                .collect();
            for i in 0..3 {
                let mut v = a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2];
                if label == ValueLabel::Value {
                    v += t[i];
                }
                out.set_node_value(n, i, label, version, v);
            }
        }
    }
    out
}

/// Points on a bicubic Hermite patch — the top of a 2×2×1 tricubic Hermite box
/// whose top nodes got random heights, slopes and twists — are recovered by the
/// projection loop: the RMS falls by orders of magnitude per few iterations
/// (linear convergence: the parametrisation slides tangentially) to 1e-6 mm.
#[test]
fn points_on_a_hermite_patch_are_fitted_exactly() {
    let g = generate_box([10.0, 10.0, 4.0], [2, 2, 1], BoxBasis::CubicHermite);
    let mut target = g.coordinates.clone();
    let mut rng = Lcg(41);
    for &n in &g.mesh.group("z1").unwrap().nodes {
        for (label, amp) in [
            (ValueLabel::Value, 0.5),
            (ValueLabel::D1, 0.3),
            (ValueLabel::D2, 0.3),
            (ValueLabel::D12, 0.1),
        ] {
            let v = target.node_value(n, 2, label, 0).unwrap();
            target.set_node_value(n, 2, label, 0, v + amp * (2.0 * rng.uniform() - 1.0));
        }
    }
    let faces = g.mesh.group("z1").unwrap().faces.clone();
    let mut sample = |n: usize| -> Vec<[f64; 3]> {
        (0..n)
            .map(|_| {
                let f = faces[(rng.uniform() * faces.len() as f64) as usize];
                let xi = f.xi(3, &[rng.uniform(), rng.uniform()]);
                let v = target.evaluate(f.element, &xi, 0).unwrap().value;
                [v[0], v[1], v[2]]
            })
            .collect()
    };
    let pts = sample(2000);
    let check = sample(400);
    let opts = SurfaceFitOptions {
        max_iterations: 40,
        min_improvement: 0.0,
        ..SurfaceFitOptions::unsmoothed()
    };
    let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("z1"), opts)
        .unwrap()
        .fit(&pts, None)
        .unwrap();
    let rms: Vec<f64> = r.report.iterations.iter().map(|i| i.rms).collect();
    eprintln!("initial {:.3e}, iterations {rms:?}", r.report.initial.rms);
    assert!(r.report.initial.rms > 0.1);
    // round-off: measured ~3e-14 mm after the first iteration
    assert!(
        r.report.final_stats.rms < 1e-10,
        "{}",
        r.report.final_stats.rms
    );
    // the whole patch, not just the points, is reproduced
    let d = distance(&g.mesh, &r.geometry, &group("z1"), &check).unwrap();
    assert!(d.max < 1e-9, "{d:?}");
}

/// The same on a closed surface with collapsed tips (versions of the tip
/// derivatives): an affine image of the straight ellipsoid. A deformation-form
/// volume smoothing of 1e-9 lets the interior follow without measurable bias.
/// Here the unsmoothed projection loop converges slowly — the parametrisation
/// around the near-axisymmetric surface is barely determined and slides a little
/// each iteration — so the test asserts a steady 100-fold fall, not exactness
/// (see the notes).
#[test]
fn points_on_a_collapsed_hermite_ellipsoid_are_approached_steadily() {
    let g = straight_ellipsoid();
    let target = affine(
        &g.mesh,
        &g.coordinates,
        [[1.05, 0.02, 0.0], [0.0, 0.97, 0.0], [0.01, 0.0, 1.0]],
        [0.2, -0.1, 0.1],
    );
    let faces = g.mesh.group("surface").unwrap().faces.clone();
    let mut rng = Lcg(17);
    let mut sample = |n: usize| -> Vec<[f64; 3]> {
        (0..n)
            .map(|_| {
                let f = faces[(rng.uniform() * faces.len() as f64) as usize];
                let xi = f.xi(3, &[rng.uniform(), rng.uniform()]);
                let v = target.evaluate(f.element, &xi, 0).unwrap().value;
                [v[0], v[1], v[2]]
            })
            .collect()
    };
    let pts = sample(4000);
    let check = sample(500);
    let opts = SurfaceFitOptions {
        max_iterations: 40,
        min_improvement: 0.0,
        volume_smoothing: Some(GroupWeights::global(VolumeSmoothing::uniform(
            1e-9, 1e-9, 1e-9, 1e-9,
        ))),
        ..SurfaceFitOptions::unsmoothed()
    };
    let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("surface"), opts)
        .unwrap()
        .fit(&pts, None)
        .unwrap();
    let rms: Vec<f64> = r.report.iterations.iter().map(|i| i.rms).collect();
    eprintln!("initial {:.3e}, iterations {rms:?}", r.report.initial.rms);
    assert!(r.report.initial.rms > 0.1);
    assert!(r.report.iterations.iter().all(|i| i.accepted));
    assert!(
        r.report.final_stats.rms < 0.01 * r.report.initial.rms,
        "{}",
        r.report.final_stats.rms
    );
    let d = distance(&g.mesh, &r.geometry, &group("surface"), &check).unwrap();
    assert!(d.rms < 0.01 * r.report.initial.rms, "{d:?}");
}

/// The noisy curved ellipsoid of the benchmark: 3000 points, σ = 0.3 mm, a 5 mm
/// bow, fitted from the straight ellipsoid with the default smoothing and the
/// point-to-point data term (sliding 1, for which J provably never increases).
/// RMS is non-increasing over the iterations, and the fitted surface is much
/// closer to the noise-free surface than the noise.
#[test]
fn noisy_curved_ellipsoid_is_fitted_well_below_the_noise() {
    let g = straight_ellipsoid();
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 5.0,
    };
    let (noisy, _) = target.sample_noisy(3000, 0.3, 42);
    let truth = target.sample(20000, 7);
    for sf in [None, Some(ScaleFactorMode::AveragedArcLength)] {
        let opts = SurfaceFitOptions {
            max_iterations: 8,
            min_improvement: 0.0,
            scale_factors: sf,
            sliding: 1.0,
            ..Default::default()
        };
        let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("surface"), opts)
            .unwrap()
            .fit(&noisy, None)
            .unwrap();
        let to_truth = distance(&g.mesh, &r.geometry, &group("surface"), &truth).unwrap();
        let rms: Vec<f64> = r.report.iterations.iter().map(|i| i.rms).collect();
        eprintln!(
            "scale factors {sf:?}: initial rms {:.4}, iterations {rms:.5?}; to the noise-free \
             surface rms {:.4} max {:.4}; volume {:.1} -> {:.1} (analytic {:.1})",
            r.report.initial.rms,
            to_truth.rms,
            to_truth.max,
            r.report.initial_volume,
            r.report.final_volume,
            2.0 / 3.0 * std::f64::consts::PI * 64.0 * 50.0
        );
        assert_eq!(r.report.iterations.len(), 8);
        assert!(r.report.iterations.iter().all(|i| i.accepted));
        for w in r.report.iterations.windows(2) {
            assert!(w[1].rms <= w[0].rms, "RMS increased: {rms:?}");
            if sf.is_none() {
                assert!(w[1].objective <= w[0].objective * (1.0 + 1e-12));
            }
        }
        assert!(r.report.initial.rms > 2.0);
        assert!(
            r.report.final_stats.rms < 0.31,
            "{}",
            r.report.final_stats.rms
        );
        assert!(to_truth.rms < 0.1, "to truth {}", to_truth.rms);
        let v = 2.0 / 3.0 * std::f64::consts::PI * 64.0 * 50.0;
        assert!((r.report.final_volume - v).abs() / v < 0.01);
    }
}

/// Mean of κ1² + κ2² (1/mm²) over the top faces of a box (ξ3 = 1), by 4×4 Gauss
/// points per face and the shape operator S = I⁻¹ II.
fn mean_squared_curvature(mesh: &Mesh, geometry: &Field, faces: &[FaceRef]) -> f64 {
    let (gx, gw) = pennate_mesh::gauss_legendre(4);
    let (mut num, mut den) = (0.0, 0.0);
    let _ = mesh;
    for f in faces {
        for (s, ws) in gx.iter().zip(&gw) {
            for (t, wt) in gx.iter().zip(&gw) {
                let xi = f.xi(3, &[*s, *t]);
                let ev = geometry.evaluate(f.element, &xi, 2).unwrap();
                let (a0, a1) = (0, 1);
                let xs: Vec<f64> = (0..3).map(|c| ev.dxi[c][a0]).collect();
                let xt: Vec<f64> = (0..3).map(|c| ev.dxi[c][a1]).collect();
                let dot = |a: &[f64], b: &[f64]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
                let n = [
                    xs[1] * xt[2] - xs[2] * xt[1],
                    xs[2] * xt[0] - xs[0] * xt[2],
                    xs[0] * xt[1] - xs[1] * xt[0],
                ];
                let area = dot(&n, &n).sqrt();
                let n: Vec<f64> = n.iter().map(|v| v / area).collect();
                let d2 =
                    |i: usize, j: usize| -> Vec<f64> { (0..3).map(|c| ev.d2xi[c][i][j]).collect() };
                let (e, ff, g) = (dot(&xs, &xs), dot(&xs, &xt), dot(&xt, &xt));
                let (l, m, nn) = (
                    dot(&d2(a0, a0), &n),
                    dot(&d2(a0, a1), &n),
                    dot(&d2(a1, a1), &n),
                );
                let det = e * g - ff * ff;
                // S = I⁻¹ II
                let s11 = (g * l - ff * m) / det;
                let s12 = (g * m - ff * nn) / det;
                let s21 = (e * m - ff * l) / det;
                let s22 = (e * nn - ff * m) / det;
                let tr_s2 = s11 * s11 + 2.0 * s12 * s21 + s22 * s22;
                num += ws * wt * area * tr_s2;
                den += ws * wt * area;
            }
        }
    }
    num / den
}

/// Higher curvature weights (absolute form) give a smoother surface: the measured
/// mean squared principal curvature of the fitted surface falls, while the data
/// RMS rises — the trade-off, measured on noisy points of a smooth bump.
#[test]
fn higher_curvature_weights_give_smoother_surfaces() {
    let g = generate_box([20.0, 20.0, 4.0], [4, 4, 1], BoxBasis::CubicHermite);
    let mut rng = Lcg(23);
    let pts: Vec<[f64; 3]> = (0..2000)
        .map(|_| {
            let (x, y) = (20.0 * rng.uniform(), 20.0 * rng.uniform());
            let z = 4.0
                + 0.5
                    * (std::f64::consts::PI * x / 10.0).sin()
                    * (std::f64::consts::PI * y / 10.0).cos();
            [x, y, z + 0.1 * rng.normal()]
        })
        .collect();
    let faces = g.mesh.group("z1").unwrap().faces.clone();
    let mut last: Option<(f64, f64)> = None;
    for alpha in [0.0, 1e-4, 1e-2, 1.0] {
        let opts = SurfaceFitOptions {
            face_smoothing: GroupWeights::global(FaceSmoothing {
                arc_length: [0.0; 2],
                curvature: [alpha; 2],
                area: 0.0,
            }),
            face_form: SmoothingForm::Absolute,
            volume_smoothing: None,
            max_iterations: 4,
            ..Default::default()
        };
        let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("z1"), opts)
            .unwrap()
            .fit(&pts, None)
            .unwrap();
        let k2 = mean_squared_curvature(&g.mesh, &r.geometry, &faces);
        let rms = r.report.final_stats.rms;
        eprintln!("α3 = α4 = {alpha:e}: mean κ1²+κ2² = {k2:.4e} /mm², data rms {rms:.4} mm");
        if let Some((k_prev, rms_prev)) = last {
            assert!(
                k2 < 0.9 * k_prev,
                "curvature did not fall: {k_prev} -> {k2}"
            );
            assert!(rms >= rms_prev, "rms fell: {rms_prev} -> {rms}");
        }
        last = Some((k2, rms));
    }
}

/// With data on half of the top of a box only, the absolute arc-length penalty
/// drags the unconstrained half towards the data (it pulls arc lengths to zero);
/// the deformation form keeps it in place.
#[test]
fn deformation_form_keeps_unconstrained_parts_in_place() {
    let g = generate_box([20.0, 20.0, 4.0], [4, 4, 1], BoxBasis::CubicHermite);
    let mut rng = Lcg(29);
    let pts: Vec<[f64; 3]> = (0..1000)
        .map(|_| [9.0 * rng.uniform(), 20.0 * rng.uniform(), 4.5])
        .collect();
    let top = g.mesh.group("z1").unwrap().nodes.clone();
    let far: Vec<usize> = top
        .iter()
        .copied()
        .filter(|&n| {
            g.coordinates
                .node_value(n, 0, ValueLabel::Value, 0)
                .unwrap()
                > 14.0
        })
        .collect();
    assert!(!far.is_empty());
    let mut moved = Vec::new();
    for form in [SmoothingForm::Absolute, SmoothingForm::Deformation] {
        let opts = SurfaceFitOptions {
            face_smoothing: GroupWeights::global(FaceSmoothing::uniform(1e-2, 1e-2, 1e-2)),
            face_form: form,
            volume_smoothing: None,
            max_iterations: 3,
            ..Default::default()
        };
        let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("z1"), opts)
            .unwrap()
            .fit(&pts, None)
            .unwrap();
        let d = far
            .iter()
            .map(|&n| {
                (0..2)
                    .map(|c| {
                        let a = g
                            .coordinates
                            .node_value(n, c, ValueLabel::Value, 0)
                            .unwrap();
                        let b = r.geometry.node_value(n, c, ValueLabel::Value, 0).unwrap();
                        (a - b).abs()
                    })
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        eprintln!(
            "{form:?}: largest in-plane move of the far nodes {d:.4} mm, data rms {:.4}",
            r.report.final_stats.rms
        );
        moved.push(d);
    }
    assert!(moved[0] > 0.5, "absolute form moved them only {}", moved[0]);
    assert!(moved[1] < 0.05 && moved[1] < 0.05 * moved[0], "{moved:?}");
}

#[test]
fn fixed_parameters_keep_their_values() {
    let g = straight_ellipsoid();
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 3.0,
    };
    let (noisy, _) = target.sample_noisy(2000, 0.2, 3);
    let tip = g.mesh.group("origin").unwrap().nodes[0];
    let some_surface = g.mesh.group("surface").unwrap().nodes[7];
    let ids = [g.mesh.node_id(tip), g.mesh.node_id(some_surface)];
    let opts = SurfaceFitOptions {
        max_iterations: 3,
        fixed: vec![
            FixedParameter::node(ids[0]),
            FixedParameter::derivative(ids[1], ValueLabel::D1),
        ],
        ..Default::default()
    };
    let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("surface"), opts)
        .unwrap()
        .fit(&noisy, None)
        .unwrap();
    for (dof, _, label, _) in g.coordinates.node_parameters(tip) {
        assert_eq!(
            g.coordinates.values()[dof],
            r.geometry.values()[dof],
            "{label}"
        );
    }
    for (dof, _, label, _) in g.coordinates.node_parameters(some_surface) {
        let (a, b) = (g.coordinates.values()[dof], r.geometry.values()[dof]);
        if label == ValueLabel::D1 {
            assert_eq!(a, b);
        } else if label == ValueLabel::Value {
            assert_ne!(a, b, "the unfixed position should move");
        }
    }
    assert!(r.report.final_stats.rms < 0.25);
}

/// Data below the bottom of a box pull its top faces through it: the fit is
/// refused, naming an element.
#[test]
fn a_fit_that_inverts_elements_is_refused() {
    let g = generate_box([10.0, 10.0, 2.0], [2, 2, 1], BoxBasis::CubicHermite);
    let mut rng = Lcg(31);
    let pts: Vec<[f64; 3]> = (0..400)
        .map(|_| [10.0 * rng.uniform(), 10.0 * rng.uniform(), -1.0])
        .collect();
    let err = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &group("z1"),
        SurfaceFitOptions::unsmoothed(),
    )
    .unwrap()
    .fit(&pts, None)
    .err()
    .unwrap();
    match &err {
        FitError::NonPositiveJacobian {
            iteration,
            element,
            det,
            initial,
            ..
        } => {
            assert_eq!(*iteration, 1);
            assert!((1..=4).contains(element));
            assert!(*det <= 0.0 && *initial > 0.0);
        }
        e => panic!("unexpected {e}"),
    }
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(msg.contains("element") && msg.contains("refused"));
}

#[test]
fn per_group_weights_apply_to_their_faces_only() {
    // a huge absolute arc-length weight on group x0's faces... which are not
    // fitted (z1 only) so it changes nothing; on z1 itself it changes the fit
    let g = generate_box([20.0, 20.0, 4.0], [4, 4, 1], BoxBasis::CubicHermite);
    let mut rng = Lcg(37);
    let pts: Vec<[f64; 3]> = (0..800)
        .map(|_| {
            let (x, y) = (20.0 * rng.uniform(), 20.0 * rng.uniform());
            [x, y, 4.0 + 0.02 * x * y / 20.0]
        })
        .collect();
    let run = |groups: Vec<(String, FaceSmoothing)>| {
        let opts = SurfaceFitOptions {
            face_smoothing: GroupWeights {
                global: FaceSmoothing::NONE,
                groups,
            },
            volume_smoothing: None,
            max_iterations: 2,
            ..Default::default()
        };
        SurfaceFit::new(&g.mesh, &g.coordinates, &group("z1"), opts)
            .unwrap()
            .fit(&pts, None)
            .unwrap()
            .report
            .final_stats
            .rms
    };
    let none = run(vec![]);
    let other = run(vec![(
        "x0".into(),
        FaceSmoothing::uniform(10.0, 10.0, 10.0),
    )]);
    let own = run(vec![(
        "z1".into(),
        FaceSmoothing::uniform(10.0, 10.0, 10.0),
    )]);
    eprintln!("rms: none {none:.3e}, other group {other:.3e}, own group {own:.3e}");
    assert_eq!(none, other);
    assert!(own > 10.0 * none.max(1e-12));
}

#[test]
fn volume_smoothing_lets_the_interior_follow_the_surface() {
    // bowing the ellipsoid 5 mm: with volume smoothing (deformation form) the axis
    // nodes move sideways with the surface; without it they stay
    let g = straight_ellipsoid();
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 5.0,
    };
    let pts = target.sample(3000, 11);
    // the axis node at mid-length (bow there is ~5 mm)
    let axis = (0..g.mesh.node_count())
        .min_by(|&a, &b| {
            let d = |n: usize| {
                let v: Vec<f64> = (0..3)
                    .map(|c| {
                        g.coordinates
                            .node_value(n, c, ValueLabel::Value, 0)
                            .unwrap()
                    })
                    .collect();
                v[0].abs() + v[1].abs() + (v[2] - 25.0).abs()
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let moved = |vol: Option<GroupWeights<VolumeSmoothing>>| {
        let opts = SurfaceFitOptions {
            volume_smoothing: vol,
            max_iterations: 3,
            ..Default::default()
        };
        match SurfaceFit::new(&g.mesh, &g.coordinates, &group("surface"), opts)
            .unwrap()
            .fit(&pts, None)
        {
            Ok(r) => Some(
                r.geometry
                    .node_value(axis, 0, ValueLabel::Value, 0)
                    .unwrap(),
            ),
            Err(FitError::NonPositiveJacobian { .. }) => None,
            Err(e) => panic!("{e}"),
        }
    };
    // ξ-space smoothing spreads the surface displacement like a harmonic
    // extension in ξ, so the axis follows part of the way (see the notes)
    let with = moved(SurfaceFitOptions::default().volume_smoothing).unwrap();
    eprintln!("axis node x after the fit: with volume smoothing {with:.3} (surface moved 5)");
    assert!(with > 0.5 && with < 5.5, "{with}");
    // without volume smoothing the axis node is not an unknown: it stays at 0 (or
    // the fit is refused because the elements invert)
    if let Some(without) = moved(None) {
        assert_eq!(without, 0.0);
    }
}

// ---- bad input ----

fn box_fit() -> pennate_mesh::Generated {
    generate_box([2.0, 2.0, 1.0], [2, 2, 1], BoxBasis::CubicHermite)
}

fn fit_err(points: &[[f64; 3]], weights: Option<&[f64]>) -> FitError {
    let g = box_fit();
    SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &FaceSelection::External,
        Default::default(),
    )
    .unwrap()
    .fit(points, weights)
    .err()
    .unwrap()
}

#[test]
fn empty_and_non_finite_points_are_errors() {
    assert_eq!(fit_err(&[], None), FitError::NoPoints);
    let e = fit_err(&[[0.5, 0.5, 1.0], [0.1, f64::NAN, 1.0]], None);
    assert!(
        matches!(e, FitError::NonFinitePoint { index: 1, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("point 1"));
    let e = fit_err(&[[0.5, 0.5, f64::INFINITY]], None);
    assert!(matches!(e, FitError::NonFinitePoint { index: 0, .. }));
    // one point used to give "RMS 0, converged"
    let e = fit_err(&[[0.5, 0.5, 1.0]], None);
    assert_eq!(
        e,
        FitError::TooFewPoints {
            points: 1,
            needed: 4
        }
    );
}

/// A flat (zero-volume) start mesh is refused before fitting: the fit would
/// write inverted elements (issue 16 §4).
#[test]
fn a_flat_start_mesh_is_refused() {
    let g = generate_box([2.0, 2.0, 1.0], [2, 2, 1], BoxBasis::LinearLagrange);
    let mut flat = g.coordinates.clone();
    for n in 0..g.mesh.node_count() {
        for (dof, c, _, _) in flat.node_parameters(n) {
            if c == 2 {
                flat.values_mut()[dof] = 0.0;
            }
        }
    }
    let e = SurfaceFit::new(&g.mesh, &flat, &FaceSelection::External, Default::default())
        .err()
        .expect("refused");
    assert!(matches!(e, FitError::InvertedStart { count: 4, .. }), "{e}");
    assert!(e.to_string().contains("flat or inverted"), "{e}");
}

#[test]
fn bad_weights_are_errors() {
    let p = [[0.5, 0.5, 1.0], [1.5, 0.5, 1.0]];
    assert!(matches!(
        fit_err(&p, Some(&[1.0])),
        FitError::WeightCount {
            points: 2,
            weights: 1
        }
    ));
    assert!(matches!(
        fit_err(&p, Some(&[1.0, -2.0])),
        FitError::BadWeight { index: 1, .. }
    ));
    assert!(matches!(
        fit_err(&p, Some(&[f64::NAN, 1.0])),
        FitError::BadWeight { index: 0, .. }
    ));
    assert_eq!(fit_err(&p, Some(&[0.0, 0.0])), FitError::ZeroWeights);
}

#[test]
fn points_far_outside_are_an_error() {
    let e = fit_err(
        &[
            [0.5, 0.5, 1.0],
            [1000.0, 0.0, 0.0],
            [0.0, 2000.0, 0.0],
            [1.5, 0.5, 1.0],
        ],
        None,
    );
    match &e {
        FitError::PointTooFar { index, count, .. } => {
            assert_eq!((*index, *count), (1, 2));
        }
        e => panic!("{e}"),
    }
    eprintln!("{e}");
    assert!(e.to_string().contains("mm"));
}

#[test]
fn missing_groups_and_faceless_meshes_are_errors() {
    let g = straight_ellipsoid();
    let opts = SurfaceFitOptions::default();
    let e = SurfaceFit::new(&g.mesh, &g.coordinates, &group("skin"), opts.clone())
        .err()
        .unwrap();
    eprintln!("{e}");
    assert!(
        matches!(&e, FitError::UnknownGroup { name, available } if name == "skin" && available.contains("surface"))
    );
    // the collapsed tips have nodes but no faces
    let e = SurfaceFit::new(&g.mesh, &g.coordinates, &group("origin"), opts.clone())
        .err()
        .unwrap();
    assert!(matches!(e, FitError::GroupWithoutFaces { .. }), "{e}");
    let e = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &FaceSelection::Faces(vec![]),
        opts.clone(),
    )
    .err()
    .unwrap();
    assert_eq!(e, FitError::NoFaces);
    // smoothing weights naming a missing group
    let bad = SurfaceFitOptions {
        face_smoothing: GroupWeights {
            global: FaceSmoothing::NONE,
            groups: vec![("nope".into(), FaceSmoothing::NONE)],
        },
        ..opts.clone()
    };
    let e = SurfaceFit::new(&g.mesh, &g.coordinates, &group("surface"), bad)
        .err()
        .unwrap();
    assert!(matches!(e, FitError::UnknownGroup { .. }));

    // a mesh without external faces: two coincident elements share every face
    let b = generate_box([1.0, 1.0, 1.0], [1, 1, 1], BoxBasis::LinearLagrange);
    let mut mesh = b.mesh.clone();
    let nodes = mesh.element(0).nodes.clone();
    let e2 = mesh.add_element(2, nodes).unwrap();
    let mut field = b.coordinates.clone();
    let def: ElementFieldDef = field.element_def(0).unwrap().clone();
    field.define_element(&mesh, e2, def).unwrap();
    let e = SurfaceFit::new(&mesh, &field, &FaceSelection::External, opts)
        .err()
        .unwrap();
    eprintln!("{e}");
    assert_eq!(e, FitError::NoExternalFaces);
}

#[test]
fn bad_options_are_errors() {
    let g = box_fit();
    let sel = FaceSelection::External;
    let e = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &sel,
        SurfaceFitOptions {
            max_iterations: 0,
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(matches!(
        e,
        FitError::BadOption {
            name: "max_iterations",
            ..
        }
    ));
    let e = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &sel,
        SurfaceFitOptions {
            face_smoothing: GroupWeights::global(FaceSmoothing::uniform(-1.0, 0.0, 0.0)),
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(
        matches!(e, FitError::BadSmoothingWeight { alpha: 1, .. }),
        "{e}"
    );
    let e = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &sel,
        SurfaceFitOptions {
            volume_smoothing: Some(GroupWeights::global(VolumeSmoothing::uniform(
                0.0,
                0.0,
                0.0,
                f64::NAN,
            ))),
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(
        matches!(e, FitError::BadSmoothingWeight { alpha: 10, .. }),
        "{e}"
    );
    let e = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &sel,
        SurfaceFitOptions {
            fixed: vec![FixedParameter::node(999)],
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert_eq!(e, FitError::UnknownNode(999));
    for sliding in [-0.1, 1.5, f64::NAN] {
        let e = SurfaceFit::new(
            &g.mesh,
            &g.coordinates,
            &sel,
            SurfaceFitOptions {
                sliding,
                ..Default::default()
            },
        )
        .err()
        .unwrap();
        assert!(
            matches!(
                e,
                FitError::BadOption {
                    name: "sliding",
                    ..
                }
            ),
            "{e}"
        );
    }
    // a Lagrange box has no derivative parameters
    let lg = generate_box([2.0, 2.0, 1.0], [2, 2, 1], BoxBasis::LinearLagrange);
    let e = SurfaceFit::new(
        &lg.mesh,
        &lg.coordinates,
        &sel,
        SurfaceFitOptions {
            fixed: vec![FixedParameter::derivative(1, ValueLabel::D1)],
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(
        matches!(e, FitError::UnknownParameter { node: 1, .. }),
        "{e}"
    );
}

#[test]
fn too_little_data_without_smoothing_is_a_clear_error() {
    // four points cannot determine a bicubic Hermite face without smoothing
    let g = box_fit();
    let e = SurfaceFit::new(
        &g.mesh,
        &g.coordinates,
        &group("z1"),
        SurfaceFitOptions::unsmoothed(),
    )
    .unwrap()
    .fit(
        &[
            [0.5, 0.5, 1.1],
            [1.5, 0.5, 1.1],
            [0.5, 1.5, 1.1],
            [1.5, 1.5, 1.1],
        ],
        None,
    )
    .err()
    .unwrap();
    eprintln!("{e}");
    assert!(matches!(e, FitError::Singular(_)), "{e}");
    // with the default smoothing the same data are fine
    let r = SurfaceFit::new(&g.mesh, &g.coordinates, &group("z1"), Default::default())
        .unwrap()
        .fit(
            &[
                [0.5, 0.5, 1.1],
                [1.5, 0.5, 1.1],
                [0.5, 1.5, 1.1],
                [1.5, 1.5, 1.1],
            ],
            None,
        )
        .unwrap();
    assert!(
        r.report.final_stats.rms < 0.01,
        "{}",
        r.report.final_stats.rms
    );
}

/// The sliding data term (tangential residual weighted by s < 1) converges to the
/// same fitted surface as the point-to-point term in far fewer iterations: on the
/// noisy bowed ellipsoid with the default smoothing, 6 sliding iterations reach
/// the objective J that point-to-point reaches only after 60 (both minimise the
/// same J; at a fixed point the residuals are normal to the surface either way).
#[test]
fn sliding_converges_faster_to_the_same_fit() {
    let g = straight_ellipsoid();
    let curved = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 5.0,
    };
    let (noisy, _) = curved.sample_noisy(3000, 0.3, 42);
    let noisy_fit = |sliding: f64, iterations: usize| {
        let opts = SurfaceFitOptions {
            max_iterations: iterations,
            min_improvement: 0.0,
            sliding,
            ..Default::default()
        };
        SurfaceFit::new(&g.mesh, &g.coordinates, &group("surface"), opts)
            .unwrap()
            .fit(&noisy, None)
            .unwrap()
            .report
    };
    let j = |r: &pennate_fit::FitReport| r.iterations.last().unwrap().objective;
    let (p6, p60, s6) = (noisy_fit(1.0, 6), noisy_fit(1.0, 60), noisy_fit(0.1, 6));
    eprintln!(
        "noisy target: objective (mm²) point-to-point 6 it. {:.6e}, 60 it. {:.6e}; sliding 6 it. \
         {:.6e}; RMS {:.5} / {:.5} / {:.5} mm",
        j(&p6),
        j(&p60),
        j(&s6),
        p6.final_stats.rms,
        p60.final_stats.rms,
        s6.final_stats.rms
    );
    assert!(j(&s6) < j(&p6));
    assert!(
        j(&s6) <= j(&p60) * (1.0 + 1e-3),
        "{} vs {}",
        j(&s6),
        j(&p60)
    );
    assert!((s6.final_stats.rms - p60.final_stats.rms).abs() < 1e-3);
}
