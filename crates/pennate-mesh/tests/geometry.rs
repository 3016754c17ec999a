//! Volumes, Jacobians, deformation gradients and convergence under refinement.

use pennate_mesh::generate::{Belly, BellyProfile, BoxBasis, generate_box};
use pennate_mesh::geometry::{deformation_gradient, jacobian, mesh_volume, nonpositive_jacobians};

const ALL_BOX: [BoxBasis; 4] = [
    BoxBasis::LinearLagrange,
    BoxBasis::QuadraticLagrange,
    BoxBasis::CubicLagrange,
    BoxBasis::CubicHermite,
];

#[test]
fn box_volume_is_exact_for_every_basis() {
    for b in ALL_BOX {
        let g = generate_box([10.0, 2.0, 3.5], [3, 2, 2], b);
        let v = mesh_volume(&g.mesh, &g.coordinates, 2);
        assert!((v - 70.0).abs() < 1e-11, "{b:?}: {v}");
        // Jacobian is the element size on the diagonal
        let j = jacobian(&g.coordinates, 0, &[0.3, 0.4, 0.5]).unwrap();
        assert!((j[(0, 0)] - 10.0 / 3.0).abs() < 1e-12 && (j[(1, 1)] - 1.0).abs() < 1e-12);
        assert!(j[(0, 1)].abs() < 1e-12);
    }
}

#[test]
fn deformation_gradient_of_an_affine_map_is_exact() {
    let r = generate_box([1.0, 1.0, 1.0], [2, 1, 1], BoxBasis::CubicHermite);
    let mut c = r.coordinates.clone();
    let f = [[1.2, 0.1, 0.0], [0.0, 0.9, 0.3], [-0.2, 0.0, 1.1]];
    // apply x = F X to every nodal parameter (values and derivatives are all linear)
    for n in 0..r.mesh.node_count() {
        let params = r.coordinates.node_parameters(n);
        for (_, comp, label, version) in &params {
            if *comp != 0 {
                continue;
            }
            let x: Vec<f64> = (0..3)
                .map(|k| r.coordinates.node_value(n, k, *label, *version).unwrap())
                .collect();
            for (i, fi) in f.iter().enumerate() {
                let v = fi[0] * x[0] + fi[1] * x[1] + fi[2] * x[2];
                c.set_node_value(n, i, *label, *version, v);
            }
        }
    }
    let fg = deformation_gradient(&r.coordinates, &c, 1, &[0.2, 0.7, 0.4]).unwrap();
    for i in 0..3 {
        for j in 0..3 {
            assert!((fg[(i, j)] - f[i][j]).abs() < 1e-12);
        }
    }
}

fn observed_order(errors: &[(f64, f64)]) -> f64 {
    // least-squares slope of log(error) against log(h)
    let n = errors.len() as f64;
    let (sx, sy, sxx, sxy) = errors.iter().fold((0.0, 0.0, 0.0, 0.0), |a, (h, e)| {
        let (x, y) = (h.ln(), e.ln());
        (a.0 + x, a.1 + y, a.2 + x * x, a.3 + x * y)
    });
    (n * sxy - sx * sy) / (n * sxx - sx * sx)
}

#[test]
fn spindle_volume_converges_at_fourth_order() {
    let mut errs = Vec::new();
    for n in [2usize, 4, 8] {
        let belly = Belly {
            length: 60.0,
            radii: [8.0, 5.0],
            bow: 6.0,
            elements: [2 * n, n, 2 * n],
            profile: BellyProfile::Spindle { end_fraction: 0.3 },
        };
        let g = belly.generate();
        assert!(nonpositive_jacobians(&g.mesh, &g.coordinates, 3).is_empty());
        let v = mesh_volume(&g.mesh, &g.coordinates, 6);
        let exact = belly.analytic_volume();
        errs.push((1.0 / n as f64, (v - exact).abs() / exact));
        eprintln!(
            "spindle n={n}: volume {v:.6} exact {exact:.6} rel.err {:.3e}",
            (v - exact).abs() / exact
        );
    }
    let p = observed_order(&errs);
    eprintln!("spindle observed order {p:.2}");
    assert!(p > 3.5, "observed order {p}");
    assert!(errs.last().unwrap().1 < 1e-4);
}

#[test]
fn collapsed_spindle_and_ellipsoid_converge_to_analytic_volume() {
    for profile in [
        BellyProfile::Spindle { end_fraction: 0.0 },
        BellyProfile::Ellipsoid,
    ] {
        let mut errs = Vec::new();
        for n in [2usize, 4, 8] {
            let belly = Belly {
                length: 50.0,
                radii: [8.0, 8.0],
                bow: 0.0,
                elements: [2 * n, n, 2 * n],
                profile,
            };
            let g = belly.generate();
            let v = mesh_volume(&g.mesh, &g.coordinates, 6);
            let exact = belly.analytic_volume();
            errs.push((1.0 / n as f64, (v - exact).abs() / exact));
            eprintln!("{profile:?} n={n}: volume {v:.6} exact {exact:.6}");
        }
        let p = observed_order(&errs);
        eprintln!("{profile:?} observed order {p:.2}");
        assert!(p > 3.0, "{profile:?}: observed order {p}");
    }
}

#[test]
fn land_ellipsoid_wall_volume_converges_for_q2_and_hermite() {
    use pennate_mesh::generate::land_ellipsoid;
    // volume below z = 5 of the ellipsoid (r_s, r_l): π r_s² [(5 + r_l) − (125 + r_l³)/(3 r_l²)]
    let v = |rs: f64, rl: f64| {
        std::f64::consts::PI * rs * rs * ((5.0 + rl) - (125.0 + rl.powi(3)) / (3.0 * rl * rl))
    };
    let exact = v(10.0, 20.0) - v(7.0, 17.0);
    for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicHermite] {
        let mut errs = Vec::new();
        for n in [1usize, 2, 4] {
            let g = land_ellipsoid([4 * n, 3 * n, n], basis);
            assert!(
                nonpositive_jacobians(&g.mesh, &g.coordinates, 3).is_empty(),
                "{basis:?} n={n}"
            );
            let vol = mesh_volume(&g.mesh, &g.coordinates, 5);
            errs.push((1.0 / n as f64, (vol - exact).abs() / exact));
            eprintln!("Land ellipsoid {basis:?} n={n}: {vol:.4} vs {exact:.4}");
            assert_eq!(g.mesh.group("apex_endocardium").unwrap().nodes.len(), 1);
        }
        let p = observed_order(&errs);
        eprintln!("Land ellipsoid {basis:?}: observed order {p:.2}");
        assert!(p > 2.5 && errs[2].1 < 1e-3, "{basis:?}: {errs:?}");
    }
}

/// The O-grid apex cap: no element has a vanishing or negative Jacobian
/// anywhere (the collapsed mesh's apex elements have J = 0 on the axis), the
/// wall volume converges to the analytic one, the surfaces' nodes lie on
/// their ellipsoids, and the smallest Jacobian at the apex is a fair share of
/// the mesh's average (a regular element, not a degenerate one).
#[test]
fn capped_land_ellipsoid_has_regular_apex_elements_and_converges() {
    use pennate_mesh::generate::{land_ellipsoid, land_ellipsoid_capped};
    let v = |rs: f64, rl: f64| {
        std::f64::consts::PI * rs * rs * ((5.0 + rl) - (125.0 + rl.powi(3)) / (3.0 * rl * rl))
    };
    let exact = v(10.0, 20.0) - v(7.0, 17.0);
    let mut errs = Vec::new();
    for n in [1usize, 2, 4] {
        let counts = [8 * n, 3 * n, n];
        let g = land_ellipsoid_capped(counts, BoxBasis::QuadraticLagrange).unwrap();
        let m = 2 * n;
        assert_eq!(g.mesh.element_count(), 24 * n * n * n + m * m * n);
        let vol = mesh_volume(&g.mesh, &g.coordinates, 5);
        errs.push((1.0 / n as f64, (vol - exact).abs() / exact));
        eprintln!("capped Land ellipsoid n={n}: {vol:.4} vs {exact:.4}");
        // min det J over a 5×5×5 grid including the element corners, per element,
        // relative to the element's mean: the collapsed mesh reaches 0
        let worst = |g: &pennate_mesh::generate::Generated| {
            let mut w = f64::INFINITY;
            for e in 0..g.mesh.element_count() {
                let mut dets = Vec::new();
                for i in 0..5 {
                    for j in 0..5 {
                        for k in 0..5 {
                            let xi = [i as f64 / 4.0, j as f64 / 4.0, k as f64 / 4.0];
                            dets.push(jacobian(&g.coordinates, e, &xi).unwrap().determinant());
                        }
                    }
                }
                let mean = dets.iter().sum::<f64>() / dets.len() as f64;
                w = w.min(dets.iter().cloned().fold(f64::INFINITY, f64::min) / mean);
            }
            w
        };
        let (capped, collapsed) = (
            worst(&g),
            worst(&land_ellipsoid(counts, BoxBasis::QuadraticLagrange)),
        );
        eprintln!("  smallest det J / element mean: capped {capped:.3}, collapsed {collapsed:.3}");
        assert!(capped > 0.3, "capped: {capped}");
        assert!(collapsed.abs() < 1e-12, "collapsed: {collapsed}");
        for (grp, rs, rl) in [("endocardium", 7.0, 17.0), ("epicardium", 10.0, 20.0)] {
            let nodes = &g.mesh.group(grp).unwrap().nodes;
            assert_eq!(g.mesh.group(grp).unwrap().faces.len(), 24 * n * n + m * m);
            for &node in nodes {
                let x: [f64; 3] = std::array::from_fn(|c| {
                    g.coordinates
                        .node_value(node, c, pennate_mesh::ValueLabel::Value, 0)
                        .unwrap()
                });
                let r = (x[0] * x[0] + x[1] * x[1]) / (rs * rs) + x[2] * x[2] / (rl * rl);
                assert!((r - 1.0).abs() < 1e-12, "{grp} node {node} at {x:?}");
            }
        }
        for grp in ["apex_endocardium", "apex_epicardium"] {
            assert_eq!(g.mesh.group(grp).unwrap().nodes.len(), 1, "{grp}");
        }
    }
    let p = observed_order(&errs);
    eprintln!("capped Land ellipsoid: observed order {p:.2}");
    assert!(p > 2.5 && errs[2].1 < 1e-3, "{errs:?}");
    // refused: Hermite, and counts around that the square cannot meet
    assert!(land_ellipsoid_capped([8, 3, 1], BoxBasis::CubicHermite).is_err());
    let e = land_ellipsoid_capped([6, 3, 1], BoxBasis::QuadraticLagrange).unwrap_err();
    assert!(e.to_string().contains("mesh.elements[0] = 6"), "{e}");
}

#[test]
fn sampled_bounding_box_holds_what_the_elements_draw() {
    use pennate_mesh::geometry::{bounding_box, sampled_bounding_box};
    let g = generate_box([10.0, 4.0, 3.0], [3, 2, 1], BoxBasis::CubicHermite);
    let (lo, hi) = sampled_bounding_box(&g.mesh, &g.coordinates, 5);
    assert_eq!((lo, hi), ([0.0; 3], [10.0, 4.0, 3.0]));
    // an ellipsoidal belly of semi-axes 10 × 7 × 30 mm: the sampled box lies
    // between the nodal one and the analytic one, within 1 % of the latter
    let belly = Belly {
        length: 60.0,
        radii: [10.0, 7.0],
        bow: 0.0,
        elements: [6, 1, 8],
        profile: BellyProfile::Ellipsoid,
    }
    .generate();
    let (lo, hi) = sampled_bounding_box(&belly.mesh, &belly.coordinates, 5);
    let (nlo, nhi) = bounding_box(&belly.mesh, &belly.coordinates);
    for c in 0..3 {
        assert!(lo[c] <= nlo[c] + 1e-12 && hi[c] >= nhi[c] - 1e-12);
    }
    for (got, want) in [
        (hi[0], 10.0),
        (-lo[0], 10.0),
        (hi[1], 7.0),
        (-lo[1], 7.0),
        (hi[2], 60.0),
    ] {
        assert!((got - want).abs() < 0.01 * want, "{got} vs {want}");
    }
}
