//! Arc-length scale factors: values, averaging, geometry preservation, convergence.

use pennate_mesh::generate::{Belly, BellyProfile, hermite_from_map};
use pennate_mesh::geometry::mesh_volume;
use pennate_mesh::hyperdual::HyperDual3;
use pennate_mesh::labels::ValueLabel;
use pennate_mesh::scale::{ScaleFactorMode, edge_arc_lengths, normalise_scale_factors};

/// A 3×1×1 box of 7.5 × 2 × 1 mm whose nodes along x sit at 0, 1.5, 4, 7.5 (uneven
/// element lengths 1.5, 2.5, 3.5) — straight edges, so every scaling keeps the box.
fn uneven_box() -> pennate_mesh::Generated {
    let map = |p: [HyperDual3; 3]| {
        let x = p[0] + p[0].powi(2) * 0.5;
        [x, p[1] * 2.0, p[2]]
    };
    hermite_from_map([3, 1, 1], [[0.0, 3.0], [0.0, 1.0], [0.0, 1.0]], &map, true)
}

#[test]
fn arc_length_scale_factors_are_element_lengths_and_keep_straight_geometry() {
    let mut g = uneven_box();
    let v0 = mesh_volume(&g.mesh, &g.coordinates, 4);
    assert!((v0 - 15.0).abs() < 1e-10);
    let rep = normalise_scale_factors(&g.mesh, &mut g.coordinates, ScaleFactorMode::ArcLength, 50)
        .unwrap();
    assert!(rep.last_change < 1e-10, "{rep:?}");
    let v1 = mesh_volume(&g.mesh, &g.coordinates, 4);
    assert!((v1 - 15.0).abs() < 1e-9, "volume {v1}");
    let lengths = edge_arc_lengths(&g.mesh, &g.coordinates);
    for (e, expect) in [1.5, 2.5, 3.5].iter().enumerate() {
        for edge in 0..4 {
            assert!(
                (lengths[e][0][edge] - expect).abs() < 1e-9,
                "element {e}: {}",
                lengths[e][0][edge]
            );
        }
    }
    // nodal d/ds1 are unit vectors
    for n in 0..g.mesh.node_count() {
        let v: Vec<f64> = (0..3)
            .map(|c| g.coordinates.node_value(n, c, ValueLabel::D1, 0).unwrap())
            .collect();
        let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
    }
    // element 1's scale factors for d/ds1 are its own length 2.5
    let def = g.coordinates.element_def(1).unwrap();
    assert!(def.scale_factors.iter().any(|s| (s - 2.5).abs() < 1e-9));
}

#[test]
fn averaged_arc_length_uses_the_mean_of_adjacent_elements() {
    let mut g = uneven_box();
    normalise_scale_factors(
        &g.mesh,
        &mut g.coordinates,
        ScaleFactorMode::AveragedArcLength,
        50,
    )
    .unwrap();
    let v1 = mesh_volume(&g.mesh, &g.coordinates, 4);
    assert!((v1 - 15.0).abs() < 1e-9, "volume {v1}");
    // the node between elements 0 (length 1.5) and 1 (length 2.5) gets S = 2 in both
    let x_of = |n: usize| {
        g.coordinates
            .node_value(n, 0, ValueLabel::Value, 0)
            .unwrap()
    };
    let shared = (0..g.mesh.node_count())
        .find(|&n| (x_of(n) - 1.5).abs() < 1e-12)
        .unwrap();
    let f0 = g.coordinates.element_map(0, 0).unwrap();
    let d1 = g.coordinates.dof(shared, 0, ValueLabel::D1, 0).unwrap();
    let local = f0.dofs.iter().position(|&d| d == d1).unwrap();
    let coefs: Vec<f64> = f0
        .entries
        .iter()
        .filter(|e| e.local_dof as usize == local)
        .map(|e| e.coef)
        .collect();
    assert!(coefs.iter().all(|c| (c - 2.0).abs() < 1e-9), "{coefs:?}");
}

#[test]
fn normalisation_converges_on_a_curved_belly_and_unit_mode_restores_it() {
    let belly = Belly {
        length: 50.0,
        radii: [8.0, 5.0],
        bow: 6.0,
        elements: [4, 2, 6],
        profile: BellyProfile::Spindle { end_fraction: 0.4 },
    };
    let mut g = belly.generate();
    let v0 = mesh_volume(&g.mesh, &g.coordinates, 4);
    let rep = normalise_scale_factors(
        &g.mesh,
        &mut g.coordinates,
        ScaleFactorMode::AveragedArcLength,
        100,
    )
    .unwrap();
    assert!(rep.last_change < 1e-10, "{rep:?}");
    let v1 = mesh_volume(&g.mesh, &g.coordinates, 4);
    eprintln!(
        "belly volume unit {v0:.4}, averaged arc length {v1:.4} after {} iterations",
        rep.iterations
    );
    assert!(((v1 - v0) / v0).abs() < 0.01);
    // back to unit scaling keeps the (averaged-arc-length) geometry exactly
    normalise_scale_factors(&g.mesh, &mut g.coordinates, ScaleFactorMode::Unit, 1).unwrap();
    let v2 = mesh_volume(&g.mesh, &g.coordinates, 4);
    assert!(((v2 - v1) / v1).abs() < 1e-12, "{v1} {v2}");
}
