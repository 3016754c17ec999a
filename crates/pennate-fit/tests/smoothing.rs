//! Sobolev term matrices against direct quadrature and closed forms.

use pennate_fit::smoothing::{
    FaceSmoothing, VolumeSmoothing, basis_derivative, face_term_matrices, volume_term_matrices,
};
use pennate_fit::synthetic::Lcg;
use pennate_mesh::basis::{Basis, Basis1D, BasisFactor};
use pennate_mesh::quadrature::gauss_legendre;

fn quad_form(m: &[f64], p: &[f64]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i] * (0..n).map(|j| m[i * n + j] * p[j]).sum::<f64>())
        .sum()
}

fn bases() -> Vec<Basis> {
    vec![
        Basis::uniform(Basis1D::LinearLagrange, 3),
        Basis::uniform(Basis1D::QuadraticLagrange, 3),
        Basis::uniform(Basis1D::CubicHermite, 3),
        Basis::tensor(&[
            Basis1D::CubicHermite,
            Basis1D::LinearLagrange,
            Basis1D::CubicLagrange,
        ]),
        Basis::new(vec![BasisFactor::HermiteSerendipity { dims: 3 }]),
    ]
}

/// ∂^m u at ξ for u = Σ p_f φ_f: orders ≤ 2 in total through the basis's own
/// evaluation; the third mixed derivative by a central difference in ξ3 of
/// ∂²u/∂ξ1∂ξ2 (an independent route).
fn derivative(basis: &Basis, p: &[f64], xi: [f64; 3], m: [u8; 3]) -> f64 {
    let total: u8 = m.iter().sum();
    let eval = |x: [f64; 3]| basis.evaluate(&x, 2);
    if total == 3 {
        let h = 1e-4;
        let up = eval([xi[0], xi[1], xi[2] + h]);
        let dn = eval([xi[0], xi[1], xi[2] - h]);
        return (0..p.len())
            .map(|f| p[f] * (up.d2[f][0][1] - dn.d2[f][0][1]) / (2.0 * h))
            .sum();
    }
    let v = eval(xi);
    let dirs: Vec<usize> = (0..3)
        .flat_map(|d| std::iter::repeat_n(d, m[d] as usize))
        .collect();
    (0..p.len())
        .map(|f| {
            p[f] * match dirs.len() {
                0 => v.values[f],
                1 => v.d1[f][dirs[0]],
                _ => v.d2[f][dirs[0]][dirs[1]],
            }
        })
        .sum()
}

const VOLUME_ORDERS: [[u8; 3]; 10] = [
    [1, 0, 0],
    [0, 1, 0],
    [0, 0, 1],
    [2, 0, 0],
    [0, 2, 0],
    [0, 0, 2],
    [1, 1, 0],
    [1, 0, 1],
    [0, 1, 1],
    [1, 1, 1],
];

#[test]
fn volume_term_matrices_match_direct_quadrature() {
    let mut rng = Lcg(1);
    let (gx, gw) = gauss_legendre(6);
    for basis in bases() {
        let t = volume_term_matrices(&basis);
        let nf = basis.function_count();
        let p: Vec<f64> = (0..nf).map(|_| rng.uniform() - 0.5).collect();
        for (k, m) in VOLUME_ORDERS.iter().enumerate() {
            let mut direct = 0.0;
            for (z, wz) in gx.iter().zip(&gw) {
                for (y, wy) in gx.iter().zip(&gw) {
                    for (x, wx) in gx.iter().zip(&gw) {
                        direct += wx * wy * wz * derivative(&basis, &p, [*x, *y, *z], *m).powi(2);
                    }
                }
            }
            let fast = quad_form(&t.terms[k], &p);
            let tol = 1e-10 * direct.abs().max(1e-3) + if k == 9 { 1e-6 * direct } else { 0.0 };
            assert!(
                (fast - direct).abs() <= tol,
                "{}: α{} {fast} vs {direct}",
                basis.ex_name(),
                k + 1
            );
        }
    }
}

#[test]
fn face_term_matrices_match_direct_quadrature_on_every_face() {
    let mut rng = Lcg(2);
    let (gx, gw) = gauss_legendre(6);
    let orders: [[u8; 2]; 5] = [[1, 0], [0, 1], [2, 0], [0, 2], [1, 1]];
    for basis in bases() {
        let nf = basis.function_count();
        let p: Vec<f64> = (0..nf).map(|_| rng.uniform() - 0.5).collect();
        for face in 0..6u8 {
            let t = face_term_matrices(&basis, face);
            let axis = (face / 2) as usize;
            let free: Vec<usize> = (0..3).filter(|&a| a != axis).collect();
            for (k, o) in orders.iter().enumerate() {
                let mut m = [0u8; 3];
                m[free[0]] = o[0];
                m[free[1]] = o[1];
                let mut direct = 0.0;
                for (s, ws) in gx.iter().zip(&gw) {
                    for (tt, wt) in gx.iter().zip(&gw) {
                        let mut xi = [0.0; 3];
                        xi[axis] = (face % 2) as f64;
                        xi[free[0]] = *s;
                        xi[free[1]] = *tt;
                        direct += ws * wt * derivative(&basis, &p, xi, m).powi(2);
                    }
                }
                let fast = quad_form(&t.terms[k], &p);
                assert!(
                    (fast - direct).abs() <= 1e-10 * direct.abs().max(1e-3),
                    "{} face {face}: α{} {fast} vs {direct}",
                    basis.ex_name(),
                    k + 1
                );
            }
        }
    }
}

#[test]
fn closed_forms_on_lagrange_bases() {
    // u = ξ1² on triquadratic Lagrange: ∫|u_1|² = ∫ 4ξ1² = 4/3, ∫|u_11|² = 4
    let b = Basis::uniform(Basis1D::QuadraticLagrange, 3);
    let p: Vec<f64> = (0..b.node_count())
        .map(|n| b.node_xi(n)[0].powi(2))
        .collect();
    let t = volume_term_matrices(&b);
    assert!((quad_form(&t.terms[0], &p) - 4.0 / 3.0).abs() < 1e-13);
    assert!((quad_form(&t.terms[3], &p) - 4.0).abs() < 1e-12);
    assert!(quad_form(&t.terms[1], &p).abs() < 1e-14);
    // u = ξ1 ξ2 ξ3 on trilinear: ∂³u/∂ξ1∂ξ2∂ξ3 = 1, ∫|u_12|² = ∫ ξ3² = 1/3
    let b = Basis::uniform(Basis1D::LinearLagrange, 3);
    let p: Vec<f64> = (0..8)
        .map(|n| {
            let x = b.node_xi(n);
            x[0] * x[1] * x[2]
        })
        .collect();
    let t = volume_term_matrices(&b);
    assert!((quad_form(&t.terms[9], &p) - 1.0).abs() < 1e-13);
    assert!((quad_form(&t.terms[6], &p) - 1.0 / 3.0).abs() < 1e-13);
    // on the face ξ3 = 1 the same u is ξ1 ξ2: the area term ∫|u_st|² = 1
    let f = face_term_matrices(&b, 5);
    assert!((quad_form(&f.terms[4], &p) - 1.0).abs() < 1e-13);
    // and on ξ3 = 0 it vanishes
    let f0 = face_term_matrices(&b, 4);
    assert!(quad_form(&f0.terms[4], &p).abs() < 1e-15);
}

#[test]
fn constants_cost_nothing_and_matrices_are_symmetric_positive_semidefinite() {
    let mut rng = Lcg(3);
    for basis in bases() {
        let nf = basis.function_count();
        // a constant field: value parameters 1, derivative parameters 0
        let c: Vec<f64> = basis
            .functions()
            .iter()
            .map(|f| {
                if f.label == pennate_mesh::ValueLabel::Value {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let v = volume_term_matrices(&basis);
        let f = face_term_matrices(&basis, 3);
        for t in v.terms.iter().chain(&f.terms) {
            assert!(quad_form(t, &c).abs() < 1e-12, "{}", basis.ex_name());
            for i in 0..nf {
                for j in 0..nf {
                    assert!((t[i * nf + j] - t[j * nf + i]).abs() < 1e-14);
                }
            }
            for _ in 0..20 {
                let p: Vec<f64> = (0..nf).map(|_| rng.uniform() - 0.5).collect();
                assert!(quad_form(t, &p) >= -1e-14);
            }
        }
    }
}

#[test]
fn third_mixed_derivative_of_a_product_basis() {
    // ∂³/∂ξ1∂ξ2∂ξ3 of trilinear node 7's function ξ1 ξ2 ξ3 is 1 everywhere
    let b = Basis::uniform(Basis1D::LinearLagrange, 3);
    let mut d = Vec::new();
    basis_derivative(&b, [0.3, 0.6, 0.2], [1, 1, 1], &mut d);
    assert!((d[7] - 1.0).abs() < 1e-15 && (d[0] + 1.0).abs() < 1e-15);
    assert!((d.iter().sum::<f64>()).abs() < 1e-15, "partition of unity");
}

#[test]
fn weight_lists_round_trip_in_the_thesis_order() {
    let a = [1.0, 2.0, 3.0, 4.0, 5.0];
    let f = FaceSmoothing::from_alphas(a);
    assert_eq!(f.arc_length, [1.0, 2.0]);
    assert_eq!(f.curvature, [3.0, 4.0]);
    assert_eq!(f.area, 5.0);
    assert_eq!(f.alphas(), a);
    let b: [f64; 10] = std::array::from_fn(|i| i as f64 + 1.0);
    let v = VolumeSmoothing::from_alphas(b);
    assert_eq!(v.arc_length, [1.0, 2.0, 3.0]);
    assert_eq!(v.area, [7.0, 8.0, 9.0]);
    assert_eq!(v.volume, 10.0);
    assert_eq!(v.alphas(), b);
    assert!(FaceSmoothing::NONE.is_zero() && VolumeSmoothing::NONE.is_zero());
}
