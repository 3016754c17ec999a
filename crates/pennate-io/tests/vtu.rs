//! VTU output checked structurally: counts, cell types, connectivity, the
//! positions of sample points against the geometry, point and cell data arrays
//! (decoded from the base64 binary blocks).

use base64::Engine as _;
use pennate_io::vtu::{self, VTK_HEXAHEDRON, VTK_QUAD, VTK_VERTEX, VtuOptions};
use pennate_mesh::generate::{Belly, BellyProfile, BoxBasis, generate_box};
use pennate_mesh::{
    Basis, Basis1D, ElementFieldDef, ElementFieldTemplate, Field, FieldKind, Mesh,
    NodeFieldTemplate, PointField, PointSet, Region, ValueLabel,
};
use std::sync::Arc;

/// The attribute `name` of the first tag containing `tag`.
fn attr(xml: &str, tag: &str, name: &str) -> String {
    let at = xml.find(tag).unwrap_or_else(|| panic!("no {tag}"));
    let rest = &xml[at..];
    let end = rest.find('>').unwrap();
    let t = &rest[..end];
    let key = format!("{name}=\"");
    let a = t.find(&key).unwrap_or_else(|| panic!("no {name} in {t}")) + key.len();
    t[a..a + t[a..].find('"').unwrap()].to_string()
}

/// Decoded payload of the DataArray named `name` (or the Points array for "").
fn array_bytes(xml: &str, name: &str) -> Vec<u8> {
    let at = if name.is_empty() {
        let p = xml.find("<Points>").unwrap();
        p + xml[p..].find("<DataArray").unwrap()
    } else {
        xml.find(&format!("Name=\"{name}\""))
            .unwrap_or_else(|| panic!("no array {name}"))
    };
    let body_start = at + xml[at..].find('>').unwrap() + 1;
    let body_end = body_start + xml[body_start..].find("</DataArray>").unwrap();
    let b = base64::engine::general_purpose::STANDARD
        .decode(xml[body_start..body_end].trim())
        .unwrap();
    let n = u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
    assert_eq!(n, b.len() - 8, "header byte count of {name}");
    b[8..].to_vec()
}

fn f64s(xml: &str, name: &str) -> Vec<f64> {
    array_bytes(xml, name)
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn i64s(xml: &str, name: &str) -> Vec<i64> {
    array_bytes(xml, name)
        .chunks(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn region(mesh: Mesh, fields: Vec<Field>) -> Region {
    Region {
        path: "/".into(),
        mesh,
        fields,
        datapoints: None,
    }
}

fn check_cells(xml: &str, np: usize, nc: usize, per_cell: usize, ty: u8) {
    assert_eq!(attr(xml, "<Piece", "NumberOfPoints"), np.to_string());
    assert_eq!(attr(xml, "<Piece", "NumberOfCells"), nc.to_string());
    let conn = i64s(xml, "connectivity");
    let off = i64s(xml, "offsets");
    let types = array_bytes(xml, "types");
    assert_eq!(conn.len(), nc * per_cell);
    assert!(conn.iter().all(|&c| c >= 0 && (c as usize) < np));
    assert_eq!(
        off,
        (1..=nc).map(|k| (k * per_cell) as i64).collect::<Vec<_>>()
    );
    assert!(types.len() == nc && types.iter().all(|&t| t == ty));
    assert_eq!(f64s(xml, "").len(), 3 * np);
}

#[test]
fn linear_box_is_written_exactly_as_hexahedra() {
    let g = generate_box([4.0, 2.0, 2.0], [2, 2, 2], BoxBasis::LinearLagrange);
    let r = region(g.mesh, vec![g.coordinates]);
    let (xml, s) = vtu::mesh_vtu_string(&r, &VtuOptions { resolution: 5 }).unwrap();
    assert_eq!((s.points, s.cells), (64, 8));
    check_cells(&xml, 64, 8, 8, VTK_HEXAHEDRON);
    // VTK hexahedron corners (0,0,0) (1,0,0) (1,1,0) (0,1,0) (0,0,1) …: cell 0 spans
    // [0,2]×[0,1]×[0,1]
    let pts = f64s(&xml, "");
    let conn = i64s(&xml, "connectivity");
    let corner = |k: usize| -> [f64; 3] {
        let p = conn[k] as usize;
        [pts[3 * p], pts[3 * p + 1], pts[3 * p + 2]]
    };
    let want = [
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [2.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [2.0, 0.0, 1.0],
        [2.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    for (k, w) in want.iter().enumerate() {
        assert_eq!(corner(k), *w, "corner {k}");
    }
    assert_eq!(i64s(&xml, "element_id"), (1..=8).collect::<Vec<_>>());
    // point data: coordinates as a 3-component vector equal to the points
    assert_eq!(
        attr(&xml, "Name=\"coordinates\"", "NumberOfComponents"),
        "3"
    );
    assert_eq!(f64s(&xml, "coordinates"), pts);
}

#[test]
fn hermite_belly_is_tessellated_on_the_geometry() {
    let belly = Belly {
        length: 40.0,
        radii: [6.0, 4.0],
        bow: 3.0,
        elements: [3, 2, 4],
        profile: BellyProfile::Spindle { end_fraction: 0.0 },
    };
    let g = belly.generate();
    let r = region(g.mesh, vec![g.coordinates]);
    let n = 3;
    let (xml, s) = vtu::mesh_vtu_string(&r, &VtuOptions { resolution: n }).unwrap();
    let ne = 3 * 2 * 4;
    assert_eq!(s.cells, ne * n * n * n);
    assert_eq!(s.points, ne * (n + 1) * (n + 1) * (n + 1));
    check_cells(&xml, s.points, s.cells, 8, VTK_HEXAHEDRON);
    let pts = f64s(&xml, "");
    // every sample point of element e lies where the field puts ξ = (i, j, k)/n
    let f = &r.fields[0];
    let per = (n + 1).pow(3);
    for e in [0usize, 7, ne - 1] {
        for (q, xi) in [
            (0usize, [0.0, 0.0, 0.0]),
            (per - 1, [1.0, 1.0, 1.0]),
            (
                1 + (n + 1) * (2 + (n + 1)),
                [1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0],
            ),
        ] {
            let p = e * per + q;
            let want = f.evaluate(e, &xi, 0).unwrap().value;
            for c in 0..3 {
                assert!(
                    (pts[3 * p + c] - want[c]).abs() < 1e-12,
                    "element {e} point {q}"
                );
            }
        }
    }
    let ids = i64s(&xml, "element_id");
    assert_eq!(ids.len(), s.cells);
    assert_eq!(ids[0], 1);
    assert_eq!(ids[s.cells - 1], ne as i64);
}

#[test]
fn fields_undefined_on_an_element_are_nan_and_groups_are_cell_arrays() {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::LinearLagrange);
    let mut mesh = g.mesh;
    let mut p = Field::new(
        "pressure",
        FieldKind::General,
        pennate_mesh::CoordinateSystem::RectangularCartesian,
        &["p"],
    );
    let t = Arc::new(NodeFieldTemplate::uniform(1, &[ValueLabel::Value]));
    for n in 0..mesh.node_count() {
        p.define_node(n, t.clone());
        p.set_node_value(n, 0, ValueLabel::Value, 0, 10.0 * n as f64);
    }
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        Basis1D::LinearLagrange,
        3,
    ))));
    p.define_element(&mesh, 1, ElementFieldDef::uniform(eft, 1))
        .unwrap();
    mesh.group_mut("second").elements = vec![1];
    let r = region(mesh, vec![g.coordinates, p]);
    let (xml, s) = vtu::mesh_vtu_string(&r, &VtuOptions::default()).unwrap();
    assert_eq!((s.points, s.cells), (16, 2));
    let pv = f64s(&xml, "pressure");
    assert_eq!(pv.len(), 16);
    assert!(pv[..8].iter().all(|v| v.is_nan()), "undefined on element 1");
    assert!(pv[8..].iter().all(|v| v.is_finite()));
    assert_eq!(array_bytes(&xml, "group:second"), vec![0, 1]);
}

#[test]
fn bilinear_surface_mesh_is_written_as_quads() {
    let mut mesh = Mesh::new(2);
    let mut f = Field::coordinates(3);
    let t = Arc::new(NodeFieldTemplate::uniform(3, &[ValueLabel::Value]));
    for (i, x) in [
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [0.0, 2.0, 1.0],
        [1.0, 2.0, 3.0],
    ]
    .iter()
    .enumerate()
    {
        let n = mesh.add_node(i as u32 + 1).unwrap();
        f.define_node(n, t.clone());
        for c in 0..3 {
            f.set_node_value(n, c, ValueLabel::Value, 0, x[c]);
        }
    }
    let e = mesh.add_element(1, vec![0, 1, 2, 3]).unwrap();
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        Basis1D::LinearLagrange,
        2,
    ))));
    f.define_element(&mesh, e, ElementFieldDef::uniform(eft, 3))
        .unwrap();
    let (xml, s) = vtu::mesh_vtu_string(&region(mesh, vec![f]), &VtuOptions::default()).unwrap();
    assert_eq!((s.points, s.cells), (4, 1));
    check_cells(&xml, 4, 1, 4, VTK_QUAD);
    // VTK quad order (0,0) (1,0) (1,1) (0,1)
    let pts = f64s(&xml, "");
    let conn = i64s(&xml, "connectivity");
    assert_eq!(
        &pts[3 * conn[2] as usize..3 * conn[2] as usize + 3],
        &[1.0, 2.0, 3.0]
    );
}

#[test]
fn point_cloud_is_vertices_with_point_data() {
    let p = PointSet {
        ids: vec![5, 6, 9],
        fields: vec![
            PointField {
                name: "coordinates".into(),
                kind: FieldKind::Coordinate,
                component_names: vec!["x".into(), "y".into(), "z".into()],
                values: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.5],
            },
            PointField {
                name: "fibre".into(),
                kind: FieldKind::General,
                component_names: vec!["1".into(), "2".into(), "3".into()],
                values: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            },
        ],
    };
    let xml = vtu::points_vtu_string(&p).unwrap();
    check_cells(&xml, 3, 3, 1, VTK_VERTEX);
    assert_eq!(i64s(&xml, "id"), vec![5, 6, 9]);
    assert_eq!(f64s(&xml, "fibre")[4], 1.0);
    assert_eq!(f64s(&xml, "")[8], 8.5);
}

#[test]
fn writer_is_atomic_and_reports_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("box.vtu");
    let g = generate_box([1.0, 1.0, 1.0], [1, 1, 1], BoxBasis::CubicHermite);
    let s = vtu::write_mesh_vtu(
        &path,
        &region(g.mesh, vec![g.coordinates]),
        &VtuOptions { resolution: 2 },
    )
    .unwrap();
    assert_eq!((s.points, s.cells), (27, 8));
    let xml = std::fs::read_to_string(&path).unwrap();
    assert!(xml.starts_with("<?xml"));
    // a region without geometry is refused and leaves nothing behind
    let bad = dir.path().join("bad.vtu");
    assert!(
        vtu::write_mesh_vtu(&bad, &region(Mesh::new(3), vec![]), &VtuOptions::default()).is_err()
    );
    assert!(!bad.exists());
}
