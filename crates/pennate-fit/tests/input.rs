//! Resolving faces, points and fixed parameters.

use pennate_fit::{FaceSelection, FitError, points_from_point_set};
use pennate_mesh::field::FieldKind;
use pennate_mesh::region::{PointField, PointSet};
use pennate_mesh::{BoxBasis, FaceRef, generate_box};

#[test]
fn face_selections_resolve_to_the_right_faces() {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::CubicHermite);
    let all = FaceSelection::External
        .resolve(&g.mesh, &g.coordinates)
        .unwrap();
    assert_eq!(all.len(), 10);
    let top = FaceSelection::Group("z1".into())
        .resolve(&g.mesh, &g.coordinates)
        .unwrap();
    assert_eq!(top, vec![FaceRef::new(0, 2, 1), FaceRef::new(1, 2, 1)]);
    let bad = FaceSelection::Faces(vec![FaceRef {
        element: 0,
        face: 7,
    }]);
    assert!(matches!(
        bad.resolve(&g.mesh, &g.coordinates).err().unwrap(),
        FitError::BadFace {
            element: 1,
            face: 7
        }
    ));
}

#[test]
fn data_points_come_from_an_ex_point_set_with_optional_weights() {
    let set = PointSet {
        ids: vec![1, 2],
        fields: vec![
            PointField {
                name: "coordinates".into(),
                kind: FieldKind::Coordinate,
                component_names: vec!["x".into(), "y".into(), "z".into()],
                values: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            },
            PointField {
                name: "weight".into(),
                kind: FieldKind::General,
                component_names: vec!["1".into()],
                values: vec![0.5, 2.0],
            },
        ],
    };
    let wp = points_from_point_set(&set).unwrap();
    assert_eq!(wp.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    assert_eq!(wp.weights, Some(vec![0.5, 2.0]));
    let none = PointSet::default();
    assert!(matches!(
        points_from_point_set(&none).err().unwrap(),
        FitError::Unsupported(_)
    ));
}
