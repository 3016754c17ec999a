//! Fitting a field to values at known locations: exact recovery through
//! collapsed nodes, versions and scale factors; fixed parameters; bad input.

use pennate_fit::synthetic::Lcg;
use pennate_fit::{
    FieldFitOptions, FitError, FixedParameter, GroupWeights, LocatedValue, SmoothingForm,
    VolumeSmoothing, fit_field,
};
use pennate_mesh::field::Field;
use pennate_mesh::mesh::Mesh;
use pennate_mesh::{Belly, BellyProfile, ScaleFactorMode, normalise_scale_factors};

fn ellipsoid() -> pennate_mesh::Generated {
    Belly {
        length: 50.0,
        radii: [8.0, 6.0],
        bow: 2.0,
        elements: [4, 2, 6],
        profile: BellyProfile::Ellipsoid,
    }
    .generate()
}

/// Values of `target` at `n` random locations in every element.
fn samples(mesh: &Mesh, target: &Field, n: usize, rng: &mut Lcg) -> Vec<LocatedValue> {
    let mut out = Vec::new();
    for e in 0..mesh.element_count() {
        for _ in 0..n {
            let xi = [rng.uniform(), rng.uniform(), rng.uniform()];
            let v = target.evaluate(e, &xi, 0).unwrap().value;
            out.push(LocatedValue {
                element: e,
                xi,
                weight: 0.5 + rng.uniform(),
                value: [v[0], v[1], v[2]],
            });
        }
    }
    out
}

fn max_difference(mesh: &Mesh, a: &Field, b: &Field, rng: &mut Lcg) -> f64 {
    let mut worst = 0.0f64;
    for e in 0..mesh.element_count() {
        for _ in 0..20 {
            let xi = [rng.uniform(), rng.uniform(), rng.uniform()];
            let (u, v) = (
                a.evaluate(e, &xi, 0).unwrap(),
                b.evaluate(e, &xi, 0).unwrap(),
            );
            for c in 0..3 {
                worst = worst.max((u.value[c] - v.value[c]).abs());
            }
        }
    }
    worst
}

/// Any nodal parameter vector is a valid field (shared parameters stay shared),
/// so a random one is exactly recoverable from enough samples — on the
/// ellipsoid's collapsed tips and axis (repeated nodes, derivative versions) with
/// unit and with averaged arc-length scale factors.
#[test]
fn a_random_field_is_recovered_exactly_through_collapsed_nodes_and_versions() {
    for mode in [None, Some(ScaleFactorMode::AveragedArcLength)] {
        let mut g = ellipsoid();
        if let Some(m) = mode {
            normalise_scale_factors(&g.mesh, &mut g.coordinates, m, 20).unwrap();
        }
        let mut rng = Lcg(7);
        let mut target = g.coordinates.clone();
        for v in target.values_mut() {
            *v += rng.uniform() - 0.5;
        }
        let data = samples(&g.mesh, &target, 120, &mut rng);
        let r = fit_field(&g.mesh, &g.coordinates, &data, &FieldFitOptions::default()).unwrap();
        let d = max_difference(&g.mesh, &r.field, &target, &mut rng);
        eprintln!(
            "{mode:?}: {} unknowns, data term {:.2e}, largest difference {d:.2e} mm",
            r.stats.free, r.data_term
        );
        assert!(d < 1e-8, "{d}");
        assert!(r.data_term < 1e-16);
        assert_eq!(
            r.stats.factorisations, 1,
            "x, y, z blocks share one factorisation"
        );
    }
}

#[test]
fn fixed_parameters_are_held_and_the_rest_still_fit_exactly() {
    let g = ellipsoid();
    let mut rng = Lcg(9);
    let mut target = g.coordinates.clone();
    for v in target.values_mut() {
        *v += rng.uniform() - 0.5;
    }
    // the initial field has the target's values at the fixed nodes
    let fixed_nodes = [0usize, 5, 11];
    let mut initial = g.coordinates.clone();
    for &n in &fixed_nodes {
        for d in g.coordinates.node_dofs(n) {
            initial.values_mut()[d] = target.values()[d];
        }
    }
    let data = samples(&g.mesh, &target, 100, &mut rng);
    let opts = FieldFitOptions {
        fixed: fixed_nodes
            .iter()
            .map(|&n| FixedParameter::node(g.mesh.node_id(n)))
            .collect(),
        ..Default::default()
    };
    let r = fit_field(&g.mesh, &initial, &data, &opts).unwrap();
    for &n in &fixed_nodes {
        for d in g.coordinates.node_dofs(n) {
            assert_eq!(r.field.values()[d], initial.values()[d]);
        }
    }
    assert!(max_difference(&g.mesh, &r.field, &target, &mut rng) < 1e-8);
    // x fixed but not y and z: the blocks differ, so more than one factorisation
    let opts = FieldFitOptions {
        fixed: vec![FixedParameter {
            node: g.mesh.node_id(5),
            component: Some(0),
            label: None,
        }],
        ..Default::default()
    };
    let r = fit_field(&g.mesh, &initial, &data, &opts).unwrap();
    assert_eq!(r.stats.factorisations, 2);
}

#[test]
fn smoothing_regularises_what_the_data_leave_open() {
    // ten data in one element cannot determine its 64 basis functions' parameters
    // without smoothing (parameters no datum touches are simply kept)
    let g = ellipsoid();
    let mut rng = Lcg(11);
    let data: Vec<LocatedValue> = samples(&g.mesh, &g.coordinates, 10, &mut rng)
        .into_iter()
        .filter(|d| d.element == 9)
        .map(|d| LocatedValue {
            value: [d.value[0] + 0.1, d.value[1], d.value[2]],
            ..d
        })
        .collect();
    let Err(e) = fit_field(&g.mesh, &g.coordinates, &data, &FieldFitOptions::default()) else {
        panic!("expected a singular system");
    };
    eprintln!("{e}");
    assert!(matches!(e, FitError::Singular(_)));
    let opts = FieldFitOptions {
        volume_smoothing: Some(GroupWeights::global(VolumeSmoothing::uniform(
            1e-3, 1e-3, 1e-3, 1e-3,
        ))),
        volume_form: SmoothingForm::Deformation,
        ..Default::default()
    };
    let r = fit_field(&g.mesh, &g.coordinates, &data, &opts).unwrap();
    // a uniform shift costs no deformation smoothing: the data element moves 0.1
    let moved = r.field.evaluate(9, &[0.5; 3], 0).unwrap().value[0]
        - g.coordinates.evaluate(9, &[0.5; 3], 0).unwrap().value[0];
    assert!((moved - 0.1).abs() < 0.01, "{moved}");
}

#[test]
fn bad_located_data_are_errors() {
    let g = ellipsoid();
    let f = &g.coordinates;
    let opts = FieldFitOptions::default();
    assert_eq!(
        fit_field(&g.mesh, f, &[], &opts).err().unwrap(),
        FitError::NoPoints
    );
    let d = LocatedValue {
        element: 0,
        xi: [0.5; 3],
        weight: 1.0,
        value: [0.0; 3],
    };
    let bad_w = LocatedValue { weight: -1.0, ..d };
    assert!(matches!(
        fit_field(&g.mesh, f, &[d, bad_w], &opts).err().unwrap(),
        FitError::BadWeight { index: 1, .. }
    ));
    let bad_v = LocatedValue {
        value: [f64::NAN, 0.0, 0.0],
        ..d
    };
    assert!(matches!(
        fit_field(&g.mesh, f, &[bad_v], &opts).err().unwrap(),
        FitError::NonFinitePoint { index: 0, .. }
    ));
    let bad_e = LocatedValue { element: 999, ..d };
    assert!(matches!(
        fit_field(&g.mesh, f, &[bad_e], &opts).err().unwrap(),
        FitError::Unsupported(_)
    ));
    let zero = LocatedValue { weight: 0.0, ..d };
    assert_eq!(
        fit_field(&g.mesh, f, &[zero], &opts).err().unwrap(),
        FitError::ZeroWeights
    );
}
