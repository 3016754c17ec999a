//! Bases: partition of unity, polynomial reproduction, derivative consistency.

use pennate_mesh::basis::{Basis, Basis1D, BasisFactor};
use pennate_mesh::labels::ValueLabel;

fn all_bases() -> Vec<Basis> {
    use Basis1D::*;
    let mut v = Vec::new();
    for b in [
        LinearLagrange,
        QuadraticLagrange,
        CubicLagrange,
        CubicHermite,
        LagrangeHermite,
        HermiteLagrange,
    ] {
        for d in 1..=3 {
            v.push(Basis::uniform(b, d));
        }
    }
    v.push(Basis::tensor(&[CubicHermite, CubicHermite, LinearLagrange]));
    v.push(Basis::tensor(&[
        QuadraticLagrange,
        CubicHermite,
        LinearLagrange,
    ]));
    v.push(Basis::new(vec![BasisFactor::HermiteSerendipity {
        dims: 3,
    }]));
    v.push(Basis::new(vec![BasisFactor::HermiteSerendipity {
        dims: 2,
    }]));
    v.push(Basis::new(vec![
        BasisFactor::HermiteSerendipity { dims: 2 },
        BasisFactor::One(LinearLagrange),
    ]));
    v
}

fn sample_points(dim: usize) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    let s = [0.0, 0.13, 0.5, 0.77, 1.0];
    for &a in &s {
        for &b in &s {
            for &c in &s {
                let p = [
                    a,
                    if dim > 1 { b } else { 0.0 },
                    if dim > 2 { c } else { 0.0 },
                ];
                if !pts.contains(&p) {
                    pts.push(p);
                }
            }
        }
    }
    pts
}

#[test]
fn value_functions_form_a_partition_of_unity() {
    for b in all_bases() {
        for p in sample_points(b.dimension()) {
            let v = b.evaluate(&p, 2);
            let mut s = 0.0;
            let mut ds = [0.0; 3];
            for (f, func) in b.functions().iter().enumerate() {
                if func.label == ValueLabel::Value {
                    s += v.values[f];
                    for i in 0..3 {
                        ds[i] += v.d1[f][i];
                    }
                }
            }
            assert!((s - 1.0).abs() < 1e-13, "{}: sum {s} at {p:?}", b.ex_name());
            assert!(
                ds.iter().all(|d| d.abs() < 1e-12),
                "{}: grad {ds:?}",
                b.ex_name()
            );
        }
    }
}

#[test]
fn function_counts_match_the_zinc_bases() {
    use Basis1D::*;
    assert_eq!(Basis::uniform(CubicHermite, 3).function_count(), 64);
    assert_eq!(Basis::uniform(QuadraticLagrange, 3).function_count(), 27);
    assert_eq!(
        Basis::new(vec![BasisFactor::HermiteSerendipity { dims: 3 }]).function_count(),
        32
    );
    assert_eq!(
        Basis::tensor(&[CubicHermite, CubicHermite, LinearLagrange]).function_count(),
        32
    );
    // canonical label order inside a tricubic Hermite node
    let h = Basis::uniform(CubicHermite, 3);
    let labels: Vec<ValueLabel> = h.functions()[..8].iter().map(|f| f.label).collect();
    assert_eq!(labels, ValueLabel::ALL.to_vec());
    assert!(h.functions()[..8].iter().all(|f| f.node == 0));
    assert!(h.functions()[8..16].iter().all(|f| f.node == 1));
}

#[test]
fn ex_names_round_trip() {
    for b in all_bases() {
        let name = b.ex_name();
        let back = Basis::from_ex_name(&name).unwrap_or_else(|| panic!("cannot parse {name}"));
        assert_eq!(back, b, "{name}");
    }
    let s =
        Basis::from_ex_name("c.HermiteSerendipity(2;3)*c.HermiteSerendipity*c.HermiteSerendipity")
            .unwrap();
    assert_eq!(s.function_count(), 32);
    assert!(Basis::from_ex_name("c.Hermite*banana").is_none());
}

/// A cubic in each variable with all mixed terms: f = Π (a_i + b_i x + c_i x² + d_i x³)
/// summed with a non-separable part x y² z.
fn cubic(p: [f64; 3]) -> [f64; 8] {
    // returns value and the 7 mixed derivatives in label-bit order, by exact algebra
    // for f = g(x) h(y) k(z) + x y^2 z
    let g = |x: f64| {
        [
            1.0 + 0.5 * x - 2.0 * x * x + 0.7 * x * x * x,
            0.5 - 4.0 * x + 2.1 * x * x,
        ]
    };
    let h = |y: f64| [0.3 - y + 0.2 * y * y * y, -1.0 + 0.6 * y * y];
    let k = |z: f64| [2.0 + z * z - z * z * z, 2.0 * z - 3.0 * z * z];
    let (gx, hy, kz) = (g(p[0]), h(p[1]), k(p[2]));
    let mut out = [0.0; 8];
    for (m, o) in out.iter_mut().enumerate() {
        let a = gx[m & 1];
        let b = hy[(m >> 1) & 1];
        let c = kz[(m >> 2) & 1];
        *o = a * b * c;
    }
    // + x y² z: derivatives by bits
    let (x, y, z) = (p[0], p[1], p[2]);
    let extra = [
        x * y * y * z,
        y * y * z,
        2.0 * x * y * z,
        2.0 * y * z,
        x * y * y,
        y * y,
        2.0 * x * y,
        2.0 * y,
    ];
    for m in 0..8 {
        out[m] += extra[m];
    }
    out
}

#[test]
fn tricubic_hermite_reproduces_any_tricubic_exactly() {
    let b = Basis::uniform(Basis1D::CubicHermite, 3);
    // element [0,1]^3 with unit scaling: parameters are the mixed derivatives
    let params: Vec<f64> = b
        .functions()
        .iter()
        .map(|f| cubic(b.node_xi(f.node))[f.label.bits() as usize])
        .collect();
    for p in sample_points(3) {
        let v = b.evaluate(&p, 1);
        let u: f64 = params.iter().zip(&v.values).map(|(a, b)| a * b).sum();
        let exact = cubic(p);
        assert!(
            (u - exact[0]).abs() < 1e-12,
            "value at {p:?}: {u} vs {}",
            exact[0]
        );
        for i in 0..3 {
            let du: f64 = params.iter().zip(&v.d1).map(|(a, d)| a * d[i]).sum();
            assert!((du - exact[1 << i]).abs() < 1e-11, "d{i} at {p:?}");
        }
    }
}

#[test]
fn lagrange_bases_reproduce_polynomials_of_their_degree() {
    use Basis1D::*;
    for (b1, deg) in [
        (LinearLagrange, 1),
        (QuadraticLagrange, 2),
        (CubicLagrange, 3),
    ] {
        let b = Basis::uniform(b1, 3);
        let f = |p: [f64; 3]| -> f64 {
            let mut s = 0.0;
            for i in 0..=deg {
                for j in 0..=deg {
                    for k in 0..=deg {
                        s += (1.0 + i as f64 + 2.0 * j as f64 - 0.5 * k as f64)
                            * p[0].powi(i)
                            * p[1].powi(j)
                            * p[2].powi(k);
                    }
                }
            }
            s
        };
        let params: Vec<f64> = b.functions().iter().map(|g| f(b.node_xi(g.node))).collect();
        for p in sample_points(3) {
            let v = b.evaluate(&p, 0);
            let u: f64 = params.iter().zip(&v.values).map(|(a, b)| a * b).sum();
            assert!((u - f(p)).abs() < 1e-11, "{} at {p:?}", b.ex_name());
        }
    }
}

#[test]
fn serendipity_reproduces_complete_cubics() {
    // every monomial of total degree ≤ 3 in 3 variables
    let b = Basis::new(vec![BasisFactor::HermiteSerendipity { dims: 3 }]);
    let monos: Vec<[i32; 3]> = (0..4)
        .flat_map(|i| (0..4).flat_map(move |j| (0..4).map(move |k| [i, j, k])))
        .filter(|m| m[0] + m[1] + m[2] <= 3)
        .collect();
    for m in monos {
        let f = |p: [f64; 3], bits: u8| -> f64 {
            let mut v = 1.0;
            for d in 0..3 {
                let e = m[d];
                if (bits >> d) & 1 == 1 {
                    v *= if e == 0 {
                        0.0
                    } else {
                        e as f64 * p[d].powi(e - 1)
                    };
                } else {
                    v *= p[d].powi(e);
                }
            }
            v
        };
        let params: Vec<f64> = b
            .functions()
            .iter()
            .map(|g| f(b.node_xi(g.node), g.label.bits()))
            .collect();
        for p in sample_points(3) {
            let v = b.evaluate(&p, 0);
            let u: f64 = params.iter().zip(&v.values).map(|(a, b)| a * b).sum();
            assert!((u - f(p, 0)).abs() < 1e-12, "monomial {m:?} at {p:?}");
        }
    }
}

#[test]
fn derivatives_match_finite_differences() {
    let h = 1e-6;
    for b in all_bases() {
        let d = b.dimension();
        let p = [0.31, 0.62, 0.47];
        let v = b.evaluate(&p[..d], 2);
        for i in 0..d {
            let mut pp = p;
            pp[i] += h;
            let mut pm = p;
            pm[i] -= h;
            let vp = b.evaluate(&pp[..d], 1);
            let vm = b.evaluate(&pm[..d], 1);
            for f in 0..b.function_count() {
                let fd = (vp.values[f] - vm.values[f]) / (2.0 * h);
                assert!((fd - v.d1[f][i]).abs() < 1e-8, "{} f{f} d{i}", b.ex_name());
                for j in 0..d {
                    let fd2 = (vp.d1[f][j] - vm.d1[f][j]) / (2.0 * h);
                    assert!(
                        (fd2 - v.d2[f][i][j]).abs() < 1e-7,
                        "{} f{f} d{i}{j}",
                        b.ex_name()
                    );
                }
            }
        }
    }
}
