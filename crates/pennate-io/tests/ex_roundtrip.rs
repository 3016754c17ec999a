//! pennate → EX → pennate for generated meshes: boxes of every basis, muscle bellies
//! with collapsed ends (versions and zero terms), flat ends, an ellipsoid, arc-length
//! scale factors, several fields and data points. Values agree to the 16 significant
//! digits EX files carry (relative 1e-15); a second write is byte-identical.

use pennate_io::ex;
use pennate_mesh::generate::{Belly, BellyProfile, BoxBasis, Generated, generate_box};
use pennate_mesh::scale::{ScaleFactorMode, normalise_scale_factors};
use pennate_mesh::{FieldKind, PointField, PointSet, Region, ValueLabel};

mod common;
use common::{assert_regions_identical, assert_same_model};

fn region(g: Generated) -> Region {
    Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    }
}

fn round_trip(r: &Region) -> Region {
    let text = ex::region_to_string(r).unwrap();
    let back = ex::read_str("generated.exf", &text).unwrap_or_else(|e| panic!("{e}"));
    assert_same_model(r, &back, 1e-15);
    let text2 = ex::region_to_string(&back).unwrap();
    let back2 = ex::read_str("generated2.exf", &text2).unwrap();
    assert_regions_identical(&back, &back2, 0.0);
    assert_eq!(text2, ex::region_to_string(&back2).unwrap());
    back
}

#[test]
fn boxes_of_every_basis_round_trip() {
    for b in [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicLagrange,
        BoxBasis::CubicHermite,
    ] {
        let r = region(generate_box([3.0, 2.0, 1.5], [3, 2, 2], b));
        let back = round_trip(&r);
        // face groups become face elements (one per group face) in a 2-D mesh
        let faces: usize = r.mesh.groups.iter().map(|g| g.faces.len()).sum();
        assert_eq!(back.mesh.lower.len(), 1, "{b:?}");
        assert_eq!(back.mesh.lower[0].dimension, 2);
        assert_eq!(back.mesh.lower[0].elements.len(), faces, "{b:?}");
    }
}

#[test]
fn bellies_with_versions_and_zero_terms_round_trip() {
    let base = Belly {
        length: 60.0,
        radii: [9.0, 6.0],
        bow: 4.0,
        elements: [4, 2, 6],
        profile: BellyProfile::Spindle { end_fraction: 0.0 },
    };
    for profile in [
        BellyProfile::Spindle { end_fraction: 0.0 },
        BellyProfile::Spindle { end_fraction: 0.3 },
        BellyProfile::Ellipsoid,
    ] {
        let g = Belly { profile, ..base }.generate();
        let f = &g.coordinates;
        // the collapsed axis gives versions; collapsed edges give zero terms
        let versions = (0..g.mesh.node_count())
            .filter_map(|n| f.node_template(n))
            .any(|t| t.components[0].iter().any(|(_, v)| *v > 1));
        let zeros = (0..g.mesh.element_count())
            .filter_map(|e| f.element_def(e))
            .any(|d| d.templates[0].functions.iter().any(|t| t.is_empty()));
        assert!(
            versions && zeros,
            "{profile:?}: versions {versions}, zero terms {zeros}"
        );
        round_trip(&region(g));
    }
}

#[test]
fn arc_length_scale_factors_round_trip() {
    let mut g = Belly {
        length: 50.0,
        radii: [7.0, 5.0],
        bow: 2.0,
        elements: [3, 2, 4],
        profile: BellyProfile::Spindle { end_fraction: 0.0 },
    }
    .generate();
    normalise_scale_factors(
        &g.mesh,
        &mut g.coordinates,
        ScaleFactorMode::AveragedArcLength,
        5,
    )
    .unwrap();
    let r = region(g);
    assert!(r.fields[0].element_def(0).unwrap().scale_factors.len() > 10);
    let back = round_trip(&r);
    let ev = |r: &Region| r.fields[0].evaluate(3, &[0.3, 0.7, 0.2], 1).unwrap();
    let (a, b) = (ev(&r), ev(&back));
    for c in 0..3 {
        assert!((a.value[c] - b.value[c]).abs() < 1e-12 * 50.0);
    }
}

#[test]
fn several_fields_and_datapoints_round_trip() {
    let g = generate_box([2.0, 2.0, 2.0], [2, 1, 1], BoxBasis::LinearLagrange);
    let mut pressure = pennate_mesh::Field::new(
        "pressure",
        FieldKind::General,
        pennate_mesh::CoordinateSystem::RectangularCartesian,
        &["p"],
    );
    let t = std::sync::Arc::new(pennate_mesh::NodeFieldTemplate::uniform(
        1,
        &[ValueLabel::Value],
    ));
    for n in 0..g.mesh.node_count() {
        pressure.define_node(n, t.clone());
        pressure.set_node_value(n, 0, ValueLabel::Value, 0, n as f64 * 0.25 - 1.0);
    }
    let basis = std::sync::Arc::new(pennate_mesh::Basis::uniform(
        pennate_mesh::Basis1D::LinearLagrange,
        3,
    ));
    let eft = std::sync::Arc::new(pennate_mesh::ElementFieldTemplate::standard(basis));
    for e in 0..g.mesh.element_count() {
        pressure
            .define_element(
                &g.mesh,
                e,
                pennate_mesh::ElementFieldDef::uniform(eft.clone(), 1),
            )
            .unwrap();
    }
    let mut r = region(g);
    r.fields.push(pressure);
    r.datapoints = Some(PointSet {
        ids: vec![1, 2, 7],
        fields: vec![
            PointField {
                name: "coordinates".into(),
                kind: FieldKind::Coordinate,
                component_names: vec!["x".into(), "y".into(), "z".into()],
                values: vec![0.1, 0.2, 0.3, 1.0, 1.5, -2.0, 3.25, 0.0, 1e-3],
            },
            PointField {
                name: "fibre".into(),
                kind: FieldKind::General,
                component_names: vec!["1".into(), "2".into(), "3".into()],
                values: vec![1.0, 0.0, 0.0, 0.0, 0.6, 0.8, 0.0, 0.0, 1.0],
            },
        ],
    });
    let back = round_trip(&r);
    assert_eq!(back.fields[1].name, "pressure");
    assert_eq!(back.datapoints, r.datapoints);
}

#[test]
fn datapoints_alone_round_trip() {
    let p = PointSet {
        ids: vec![3, 4],
        fields: vec![PointField {
            name: "coordinates".into(),
            kind: FieldKind::Coordinate,
            component_names: vec!["x".into(), "y".into(), "z".into()],
            values: vec![1.0, 2.0, 3.0, -0.5, 0.25, 1e5],
        }],
    };
    let text = ex::datapoints_to_string(&p).unwrap();
    assert!(text.contains("!#nodeset datapoints"));
    let back = ex::read_str("dp.exf", &text).unwrap();
    assert_eq!(back.datapoints.as_ref(), Some(&p));
    assert_eq!(back.mesh.node_count(), 0);
}
