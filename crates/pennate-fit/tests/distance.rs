//! Point-to-surface distances.

use pennate_fit::{DistanceStats, FaceSelection, FitError, distance};
use pennate_mesh::{BoxBasis, generate_box};

#[test]
fn distances_to_a_box_are_exact() {
    let g = generate_box([4.0, 2.0, 1.0], [2, 2, 1], BoxBasis::CubicHermite);
    // above the top, outside a side, inside near the bottom
    let pts = [
        [1.0, 1.0, 1.5],
        [5.0, 1.0, 0.5],
        [2.0, 1.0, 0.1],
        [0.5, 0.5, 1.0],
    ];
    let d = distance(&g.mesh, &g.coordinates, &FaceSelection::External, &pts).unwrap();
    let want = [0.5, 1.0, 0.1, 0.0];
    let expect = DistanceStats::from_distances(&want);
    eprintln!("{d:?}");
    assert_eq!(d.points, 4);
    assert!((d.rms - expect.rms).abs() < 1e-12 && (d.mean - expect.mean).abs() < 1e-12);
    assert!((d.max - 1.0).abs() < 1e-12 && d.max_index == 1);
    // only the top faces: the point beside the box is farther from them
    let top = distance(
        &g.mesh,
        &g.coordinates,
        &FaceSelection::Group("z1".into()),
        &pts[1..2],
    )
    .unwrap();
    assert!(
        (top.max - (1.0f64 + 0.25).sqrt()).abs() < 1e-9,
        "{}",
        top.max
    );
}

#[test]
fn bad_distance_input_is_an_error() {
    let g = generate_box([1.0, 1.0, 1.0], [1, 1, 1], BoxBasis::LinearLagrange);
    let sel = FaceSelection::External;
    assert_eq!(
        distance(&g.mesh, &g.coordinates, &sel, &[]).err().unwrap(),
        FitError::NoPoints
    );
    assert!(matches!(
        distance(&g.mesh, &g.coordinates, &sel, &[[0.0, f64::NAN, 0.0]])
            .err()
            .unwrap(),
        FitError::NonFinitePoint { index: 0, .. }
    ));
    let e = distance(
        &g.mesh,
        &g.coordinates,
        &FaceSelection::Group("top".into()),
        &[[0.0; 3]],
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("x0"), "{e}");
}
