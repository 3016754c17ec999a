//! Legacy CMGUI `.exnode`/`.exelem` files (no version line, `Value index=`,
//! `#Versions=`, `Value indices:`, per-element scale factor sets named by their
//! basis) against cmlibs.zinc 4.2.1: the coordinates Zinc evaluates, and the file
//! Zinc writes after reading them (`data/legacy_hermite_versions.zinc.exf`).

use std::path::PathBuf;

use pennate_io::ex;
use pennate_mesh::ValueLabel;
use pennate_mesh::geometry::mesh_volume;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn read_pair() -> pennate_mesh::Region {
    ex::read_files(&[
        data("legacy_hermite_versions.exnode"),
        data("legacy_hermite_versions.exelem"),
    ])
    .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn legacy_versions_and_scale_factors_evaluate_as_zinc() {
    let r = read_pair();
    assert_eq!(r.mesh.node_count(), 12);
    assert_eq!(r.mesh.element_count(), 2);
    let f = r.coordinates().unwrap();
    // node 2 carries two versions of every label (legacy `#Versions=2`)
    let n2 = r.mesh.node_index(2).unwrap();
    let t = f.node_template(n2).unwrap();
    assert_eq!(t.components[0][1], (ValueLabel::D1, 2));
    // element 2 takes version 2 (half d/ds1) scaled by its scale factor 2
    let e2 = &f.element_def(1).unwrap();
    assert_eq!(e2.scale_factors.len(), 64);
    assert_eq!(
        e2.scale_factor_sets[0].name,
        "c.Hermite*c.Hermite*c.Hermite"
    );
    // Zinc 4.2.1: Fieldcache.setMeshLocation + evaluateReal (10 significant digits)
    let cases = [
        (1u32, [0.3, 0.6, 0.2], [0.3563469666, 0.6025968, 0.2018]),
        (2, [0.7, 0.1, 0.9], [1.709969847, 0.1761976, 0.9578]),
        (2, [0.0, 0.5, 0.5], [1.04781977, 0.525, 0.52]),
    ];
    for (id, xi, want) in cases {
        let e = r.mesh.element_index(id).unwrap();
        let v = f.evaluate(e, &xi, 0).unwrap().value;
        for c in 0..3 {
            assert!(
                (v[c] - want[c]).abs() <= 1e-9 * want[c].abs(),
                "element {id} ξ {xi:?} component {c}: {} vs Zinc {}",
                v[c],
                want[c]
            );
        }
    }
    let vol = mesh_volume(&r.mesh, f, 4);
    assert!((vol - 1.99624143).abs() <= 1e-8 * vol, "volume {vol}");
    let g = r.mesh.group("block").unwrap();
    assert_eq!((g.nodes.len(), g.elements.len()), (12, 2));
}

#[test]
fn legacy_pair_is_rewritten_exactly_as_zinc_writes_it() {
    let r = read_pair();
    let ours = ex::region_to_string(&r).unwrap();
    let zinc = std::fs::read_to_string(data("legacy_hermite_versions.zinc.exf")).unwrap();
    if ours != zinc {
        for (i, (a, b)) in ours.lines().zip(zinc.lines()).enumerate() {
            assert_eq!(a, b, "first difference at line {}", i + 1);
        }
        assert_eq!(ours.lines().count(), zinc.lines().count(), "line count");
    }
    // Zinc's own file reads back to the same model
    let back = ex::read_str("zinc.exf", &zinc).unwrap();
    let f = back.coordinates().unwrap();
    let v = f.evaluate(0, &[0.3, 0.6, 0.2], 0).unwrap().value;
    assert!((v[0] - 0.3563469666).abs() < 1e-9);
}

#[test]
fn ex_version_2_file_is_rewritten_exactly_as_zinc_writes_it() {
    // EX version 2 layout (top-level `Shape.`/`#Fields=`, group members listed as
    // `Node:`/`Element:` under `#Fields=0` headers), mixed bases per component,
    // a second field and per-element scale factors
    let r =
        ex::read_file(&data("ex2_hermite_lagrange_group.exf")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((r.mesh.node_count(), r.mesh.element_count()), (12, 2));
    assert_eq!(r.fields.len(), 2);
    let g = r.mesh.group("right").unwrap();
    assert_eq!((g.nodes.len(), g.elements.len()), (4, 1));
    let ours = ex::region_to_string(&r).unwrap();
    let zinc = std::fs::read_to_string(data("ex2_hermite_lagrange_group.zinc.exf")).unwrap();
    assert_eq!(ours, zinc);
    // Zinc 4.2.1 (peers/zinc_check.py): centroids and the 4×4×4-Gauss volume
    let f = r.coordinates().unwrap();
    for (e, want) in [
        (0, [1.05, 0.85, 0.2525]),
        (1, [3.11328125, 1.05625, 0.2575]),
    ] {
        let v = f.evaluate(e, &[0.5; 3], 0).unwrap().value;
        for c in 0..3 {
            assert!(
                (v[c] - want[c]).abs() < 1e-12,
                "element {} centroid {v:?}",
                e + 1
            );
        }
    }
    let vol = mesh_volume(&r.mesh, f, 4);
    assert!((vol - 2.979992813).abs() < 1e-9 * vol, "volume {vol}");
}

#[test]
fn legacy_exdata_reads_as_data_points() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("surface.exdata");
    std::fs::write(
        &path,
        " Group name: digitised\n #Fields=2\n 1) coordinates, coordinate, rectangular cartesian, #Components=3\n   x.  Value index=1, #Derivatives=0\n   y.  Value index=2, #Derivatives=0\n   z.  Value index=3, #Derivatives=0\n 2) weight, field, rectangular cartesian, #Components=1\n   1.  Value index=4, #Derivatives=0\n Node: 1\n 1.5 2 3 1\n Node: 7\n -4 5e1 6\n 0.5\n",
    )
    .unwrap();
    let r = ex::read_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        r.mesh.node_count(),
        0,
        "an .exdata file holds data points, not nodes"
    );
    let p = r.datapoints.expect("data points");
    assert_eq!(p.ids, vec![1, 7]);
    assert_eq!(
        p.coordinates().unwrap(),
        vec![[1.5, 2.0, 3.0], [-4.0, 50.0, 6.0]]
    );
    assert_eq!(p.field("weight").unwrap().values, vec![1.0, 0.5]);
    // the group of data points only is not kept (PointSet has no groups)
    assert!(r.mesh.groups.is_empty());
    assert_eq!(ex::read_datapoints(&path).unwrap(), p);
}
