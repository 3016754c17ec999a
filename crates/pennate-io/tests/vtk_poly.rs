//! VTP point clouds and polylines: structure of the XML.

use pennate_io::vtk_poly::{PointArray, PolyData, write_vtp};

#[test]
fn point_cloud_and_polylines() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("c.vtp");
    let pd = PolyData {
        points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        lines: vec![],
        point_data: vec![
            PointArray {
                name: "fibre".into(),
                components: 3,
                values: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            },
            PointArray {
                name: "fa".into(),
                components: 1,
                values: vec![0.1, 0.2, 0.3],
            },
        ],
        comment: "frame: scanner mm".into(),
    };
    write_vtp(&p, &pd).unwrap();
    let t = std::fs::read_to_string(&p).unwrap();
    assert!(t.contains("<!-- frame: scanner mm -->"));
    assert!(t.contains("NumberOfPoints=\"3\" NumberOfVerts=\"3\" NumberOfLines=\"0\""));
    assert!(t.contains("<PointData Vectors=\"fibre\" Scalars=\"fa\">"));
    let l = PolyData {
        lines: vec![vec![0, 1, 2], vec![2, 0]],
        point_data: vec![],
        ..pd.clone()
    };
    write_vtp(&p, &l).unwrap();
    let t = std::fs::read_to_string(&p).unwrap();
    assert!(t.contains("NumberOfVerts=\"0\" NumberOfLines=\"2\""));
    assert!(t.contains("Name=\"offsets\" format=\"ascii\">\n3 5 \n"));
    let bad = PolyData {
        lines: vec![vec![0, 7]],
        ..pd
    };
    assert!(write_vtp(&d.path().join("bad.vtp"), &bad).is_err());
    assert!(!d.path().join("bad.vtp").exists());
}
