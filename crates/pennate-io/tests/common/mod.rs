//! Field-by-field comparison of two regions for the round-trip tests.
#![allow(dead_code)]

use pennate_mesh::Region;

fn close(a: f64, b: f64, tol: f64, scale: f64) -> bool {
    a == b || (a - b).abs() <= tol * a.abs().max(b.abs()).max(scale)
}

/// Everything equal: topology, face/line meshes, groups, every nodal parameter
/// (to relative `tol`; 0 = bit-identical), every element template and scale factor.
pub fn assert_regions_identical(a: &Region, b: &Region, tol: f64) {
    compare(a, b, tol, true);
}

/// As [`assert_regions_identical`] but face/line meshes, element face lists and
/// scale factor set names are not compared (a generated region gains face elements
/// for its face groups when written; its groups' faces must still match).
pub fn assert_same_model(a: &Region, b: &Region, tol: f64) {
    compare(a, b, tol, false);
}

fn compare(a: &Region, b: &Region, tol: f64, full: bool) {
    assert_eq!(a.path, b.path, "region path");
    let (ma, mb) = (&a.mesh, &b.mesh);
    assert_eq!(ma.dimension(), mb.dimension(), "dimension");
    assert_eq!(ma.node_ids(), mb.node_ids(), "node identifiers");
    assert_eq!(ma.element_count(), mb.element_count(), "element count");
    for e in 0..ma.element_count() {
        let (ea, eb) = (ma.element(e), mb.element(e));
        assert_eq!(ea.id, eb.id, "element id at index {e}");
        assert_eq!(ea.nodes, eb.nodes, "element {} nodes", ea.id);
        if full {
            assert_eq!(ea.faces, eb.faces, "element {} faces", ea.id);
        }
    }
    if full {
        assert_eq!(ma.lower, mb.lower, "face/line meshes");
    }
    let mut ga: Vec<_> = ma.groups.iter().collect();
    let mut gb: Vec<_> = mb.groups.iter().collect();
    ga.sort_by(|x, y| x.name.cmp(&y.name));
    gb.sort_by(|x, y| x.name.cmp(&y.name));
    assert_eq!(
        ga.iter().map(|g| &g.name).collect::<Vec<_>>(),
        gb.iter().map(|g| &g.name).collect::<Vec<_>>(),
        "group names"
    );
    for (x, y) in ga.iter().zip(&gb) {
        let sorted = |v: &Vec<usize>| {
            let mut v = v.clone();
            v.sort_unstable();
            v
        };
        assert_eq!(sorted(&x.nodes), sorted(&y.nodes), "group {} nodes", x.name);
        assert_eq!(
            sorted(&x.elements),
            sorted(&y.elements),
            "group {} elements",
            x.name
        );
        let mut fx = x.faces.clone();
        let mut fy = y.faces.clone();
        fx.sort_unstable();
        fy.sort_unstable();
        assert_eq!(fx, fy, "group {} faces", x.name);
        if full {
            let norm = |v: &Vec<(usize, Vec<u32>)>| {
                let mut out: Vec<(usize, Vec<u32>)> = v
                    .iter()
                    .map(|(d, ids)| {
                        let mut ids = ids.clone();
                        ids.sort_unstable();
                        (*d, ids)
                    })
                    .collect();
                out.sort();
                out
            };
            assert_eq!(
                norm(&x.lower_ids),
                norm(&y.lower_ids),
                "group {} lower ids",
                x.name
            );
        }
    }
    assert_eq!(a.fields.len(), b.fields.len(), "field count");
    for (fa, fb) in a.fields.iter().zip(&b.fields) {
        let name = &fa.name;
        assert_eq!(fa.name, fb.name);
        assert_eq!(fa.kind, fb.kind, "field {name} kind");
        assert_eq!(
            fa.coordinate_system, fb.coordinate_system,
            "field {name} cs"
        );
        assert_eq!(
            fa.component_names(),
            fb.component_names(),
            "field {name} components"
        );
        let scale = fa.values().iter().fold(0.0f64, |m, v| m.max(v.abs())) * 1e-12;
        for n in 0..ma.node_count() {
            assert_eq!(
                fa.node_template(n).map(|t| &**t),
                fb.node_template(n).map(|t| &**t),
                "field {name} node {} template",
                ma.node_id(n)
            );
            let (ra, rb) = (fa.node_dofs(n), fb.node_dofs(n));
            for (x, y) in fa.values()[ra].iter().zip(&fb.values()[rb]) {
                assert!(
                    close(*x, *y, tol, scale),
                    "field {name} node {}: {x} vs {y}",
                    ma.node_id(n)
                );
            }
        }
        for e in 0..ma.element_count() {
            let (da, db) = (fa.element_def(e), fb.element_def(e));
            assert_eq!(
                da.is_some(),
                db.is_some(),
                "field {name} defined on element {e}"
            );
            let (Some(da), Some(db)) = (da, db) else {
                continue;
            };
            assert_eq!(da.templates.len(), db.templates.len());
            for (c, (ta, tb)) in da.templates.iter().zip(&db.templates).enumerate() {
                assert_eq!(
                    **ta,
                    **tb,
                    "field {name} element {} component {c} template",
                    ma.element(e).id
                );
            }
            assert_eq!(
                da.scale_factors.len(),
                db.scale_factors.len(),
                "scale factor count"
            );
            for (x, y) in da.scale_factors.iter().zip(&db.scale_factors) {
                assert!(
                    close(*x, *y, tol, 0.0),
                    "field {name} element {e} scale factor {x} vs {y}"
                );
            }
            if full {
                assert_eq!(
                    da.scale_factor_sets, db.scale_factor_sets,
                    "scale factor sets"
                );
            }
        }
    }
    assert_eq!(a.datapoints, b.datapoints, "data points");
}
