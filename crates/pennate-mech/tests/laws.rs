//! Hand-derived stresses and tangents agree with hyper-dual automatic
//! differentiation of W(E) for every law.

use pennate_mech::law::{Law, derivatives_by_ad};
use pennate_mech::{Guccione, Isochoric, MooneyRivlin, NeoHookean, PoleZero, PoleZeroForm};

fn laws() -> Vec<Box<dyn Law>> {
    let mut sym = PoleZero::rabbit();
    sym.form = PoleZeroForm::Symmetric;
    let mut pz = PoleZero::human(2);
    pz.b = [1.0, 1.5, 2.0, 1.0, 0.7, 1.2];
    vec![
        Box::new(NeoHookean { c1: 0.0123 }),
        Box::new(MooneyRivlin {
            c1: 0.01,
            c2: 0.004,
        }),
        Box::new(Guccione {
            c: 0.002,
            bf: 8.0,
            bt: 2.0,
            bfs: 4.0,
        }),
        Box::new(PoleZero::rabbit()),
        Box::new(pz),
        Box::new(sym),
    ]
}

#[test]
fn hand_derivatives_match_automatic_differentiation() {
    let strains = [
        [0.05, -0.02, -0.03, 0.01, -0.015, 0.02],
        [-0.1, 0.04, 0.05, -0.03, 0.02, -0.01],
        [0.2, -0.08, -0.07, 0.0, 0.0, 0.0],
        [0.0; 6],
    ];
    for m in laws() {
        for e in &strains {
            let Ok(h) = m.derivatives(e) else {
                continue;
            };
            let ad = derivatives_by_ad(m.as_ref(), e);
            let scale = 1e-12 * (1.0 + ad.gradient.iter().map(|v| v.abs()).fold(0.0, f64::max));
            assert!((h.energy - ad.energy).abs() < scale, "{}: energy", m.name());
            for i in 0..6 {
                assert!(
                    (h.gradient[i] - ad.gradient[i]).abs() < scale,
                    "{} g{i}: {} vs {}",
                    m.name(),
                    h.gradient[i],
                    ad.gradient[i]
                );
                for j in 0..6 {
                    let s = 1e-11 * (1.0 + ad.hessian[i][j].abs());
                    assert!(
                        (h.hessian[i][j] - ad.hessian[i][j]).abs() < s,
                        "{} H{i}{j}: {} vs {}",
                        m.name(),
                        h.hessian[i][j],
                        ad.hessian[i][j]
                    );
                }
            }
        }
    }
}

/// The residual's gradient ([`Law::gradient`], by hand without the Hessian
/// for Guccione and the isochoric wrapper) is the tangent's
/// ([`Law::derivatives`]), bit for bit, for every built-in law plain and
/// isochoric; both refuse the same pole strains.
#[test]
fn the_residual_gradient_is_the_tangent_gradient() {
    let strains = [
        [0.05, -0.02, -0.03, 0.01, -0.015, 0.02],
        [-0.1, 0.04, 0.05, -0.03, 0.02, -0.01],
        [0.2, -0.08, -0.07, 0.0, 0.0, 0.0],
        [0.0, 0.2, 0.0, 0.0, 0.0, 0.0],
        [0.0; 6],
    ];
    let isochoric = laws()
        .into_iter()
        .map(|m| Box::new(Isochoric::new(m)) as Box<dyn Law>);
    let (mut compared, mut refused) = (0, 0);
    for m in laws().into_iter().chain(isochoric) {
        for e in &strains {
            match (m.derivatives(e), m.gradient(e)) {
                (Ok(d), Ok(g)) => {
                    assert_eq!(g, d.gradient, "{} at {e:?}", m.name());
                    compared += 1;
                }
                (Err(a), Err(b)) => {
                    assert_eq!(a.component, b.component, "{} at {e:?}", m.name());
                    refused += 1;
                }
                (d, g) => panic!(
                    "{} at {e:?}: {d:?} vs {g:?}",
                    m.name(),
                    d = d.is_ok(),
                    g = g.is_ok()
                ),
            }
        }
    }
    assert!(
        compared > 40 && refused > 0,
        "{compared} compared, {refused} refused"
    );
}

#[test]
fn pole_zero_rejects_strains_at_or_past_the_pole() {
    let m = PoleZero::rabbit();
    let err = m
        .derivatives(&[0.0, 0.097, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert_eq!(err.component, 1);
    assert!(err.to_string().contains("E22"));
    // compression is soft in the standard form but a pole in the symmetric one
    assert!(m.derivatives(&[0.0, -0.5, 0.0, 0.0, 0.0, 0.0]).is_ok());
    let mut s = PoleZero::rabbit();
    s.form = PoleZeroForm::Symmetric;
    let e = s.derivatives(&[0.0, -0.1, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(e.pole < 0.0);
}

#[test]
fn parameters_round_trip_by_name() {
    let mut m = PoleZero::rabbit();
    assert!(m.set_parameter_by_name("a22", 0.2));
    assert_eq!(m.parameter_by_name("a22"), Some(0.2));
    assert!(!m.set_parameter_by_name("zz", 1.0));
    let mut g = Guccione {
        c: 1.0,
        bf: 1.0,
        bt: 1.0,
        bfs: 1.0,
    };
    assert!(g.set_parameter_by_name("bf", 8.0));
    assert_eq!(g.parameter_by_name("bf"), Some(8.0));
}

#[test]
fn each_law_refuses_parameters_that_break_its_rules_and_names_them() {
    let refused = |law: &dyn Law, name: &str| {
        let e = law.validate().unwrap_err();
        assert_eq!(e.parameter, name, "{e}");
        e.to_string()
    };
    // a Mooney–Rivlin bar with c1 = c2 = −0.01 would shorten when pulled
    let mr = MooneyRivlin {
        c1: -0.01,
        c2: -0.01,
    };
    assert!(refused(&mr, "c1").contains("negative"));
    let mr = MooneyRivlin { c1: 0.0, c2: 0.0 };
    assert!(refused(&mr, "c1").contains("c1 + c2"));
    assert!(MooneyRivlin { c1: 0.0, c2: 0.01 }.validate().is_ok());
    assert!(refused(&NeoHookean { c1: 0.0 }, "c1").contains("positive"));
    let g = Guccione {
        c: 0.002,
        bf: 8.0,
        bt: 0.0,
        bfs: 4.0,
    };
    refused(&g, "bt");
    let mut pz = PoleZero::human(1);
    pz.a[4] = 0.0;
    assert!(refused(&pz, "a13").contains("pole"));
    let mut pz = PoleZero::human(1);
    pz.k[1] = f64::NAN;
    refused(&pz, "k22");
    for name in PoleZero::PRESETS {
        assert!(PoleZero::preset(name).unwrap().validate().is_ok(), "{name}");
    }
}

#[test]
fn pole_zero_parameter_ids_follow_the_listed_names() {
    let mut pz = PoleZero::rabbit();
    for (i, name) in pz.parameter_names().iter().enumerate() {
        assert_eq!(pz.parameter_id(name).unwrap().index(), i);
    }
    let id = pz.parameter_id("b23").unwrap();
    pz.set_parameter(id, 2.5);
    assert_eq!(pz.b[5], 2.5);
    assert_eq!(pz.parameter(pz.parameter_id("k11").unwrap()), 0.01);
    assert_eq!(pz.parameter(pz.parameter_id("a22").unwrap()), 0.097);
}
