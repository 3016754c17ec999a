//! The normal equations: pattern reuse, shared factorisations, singular systems.

use pennate_fit::FitError;
use pennate_fit::system::{ElementTerm, NormalEquations};
use pennate_mesh::{BoxBasis, generate_box};

/// Element terms of a plain L² fit to a constant target: M = mass matrix by
/// 3-point Gauss (exact for up to quadratic bases), r = ∫ φ · target.
fn mass_terms(g: &pennate_mesh::Generated, target: [f64; 3]) -> Vec<ElementTerm> {
    mass_terms_with(g, target, 3)
}

/// [`mass_terms`] with `points` Gauss points per direction.
fn mass_terms_with(
    g: &pennate_mesh::Generated,
    target: [f64; 3],
    points: usize,
) -> Vec<ElementTerm> {
    let (gx, gw) = pennate_mesh::gauss_legendre(points);
    (0..g.mesh.element_count())
        .map(|e| {
            let basis = &g.coordinates.element_def(e).unwrap().templates[0].basis;
            let nf = basis.function_count();
            let mut t = ElementTerm::zeros(e, nf, 3);
            for (z, wz) in gx.iter().zip(&gw) {
                for (y, wy) in gx.iter().zip(&gw) {
                    for (x, wx) in gx.iter().zip(&gw) {
                        let v = basis.evaluate(&[*x, *y, *z], 0);
                        let w = wx * wy * wz;
                        for f in 0..nf {
                            for h in 0..nf {
                                t.matrix[f * nf + h] += w * v.values[f] * v.values[h];
                            }
                            for c in 0..3 {
                                t.rhs[c][f] += w * v.values[f] * target[c];
                            }
                        }
                    }
                }
            }
            t
        })
        .collect()
}

#[test]
fn l2_projection_of_a_constant_is_exact_and_reuses_its_factorisation() {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::QuadraticLagrange);
    let mut field = g.coordinates.clone();
    let terms = mass_terms(&g, [1.0, -2.0, 3.0]);
    let fixed = vec![false; field.dof_count()];
    let mut ne = NormalEquations::new();
    let s1 = ne
        .solve(&g.mesh, &mut field, &[0, 1, 2], &terms, &fixed)
        .unwrap();
    assert!(!s1.symbolic_reused);
    assert_eq!(s1.free, field.dof_count());
    assert_eq!(s1.factorisations, 1);
    for n in 0..g.mesh.node_count() {
        for (c, want) in [1.0, -2.0, 3.0].iter().enumerate() {
            let v = field
                .node_value(n, c, pennate_mesh::ValueLabel::Value, 0)
                .unwrap();
            assert!((v - want).abs() < 1e-12);
        }
    }
    let s2 = ne
        .solve(&g.mesh, &mut field, &[0, 1, 2], &terms, &fixed)
        .unwrap();
    assert!(s2.symbolic_reused);
}

#[test]
fn fixed_parameters_move_to_the_right_hand_side() {
    // fix x of node 0 at 5: the L² fit of x ≡ 1 is then no longer 1 near it, and
    // the fixed value is kept exactly
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::LinearLagrange);
    let mut field = g.coordinates.clone();
    let d0 = field.dof(0, 0, pennate_mesh::ValueLabel::Value, 0).unwrap();
    field.values_mut()[d0] = 5.0;
    let mut fixed = vec![false; field.dof_count()];
    fixed[d0] = true;
    let terms = mass_terms(&g, [1.0, 1.0, 1.0]);
    let s = NormalEquations::new()
        .solve(&g.mesh, &mut field, &[0, 1, 2], &terms, &fixed)
        .unwrap();
    assert_eq!(s.free, field.dof_count() - 1);
    assert_eq!(s.factorisations, 2, "the x block differs from y and z");
    assert_eq!(field.values()[d0], 5.0);
    // the neighbours compensate (pulled below 1)
    let d1 = field.dof(1, 0, pennate_mesh::ValueLabel::Value, 0).unwrap();
    assert!(field.values()[d1] < 1.0);
    let dy = field.dof(0, 1, pennate_mesh::ValueLabel::Value, 0).unwrap();
    assert!((field.values()[dy] - 1.0).abs() < 1e-12);
}

#[test]
fn a_singular_system_is_reported() {
    // a rank-one element matrix cannot determine 8 parameters per component
    let g = generate_box([1.0, 1.0, 1.0], [1, 1, 1], BoxBasis::LinearLagrange);
    let mut field = g.coordinates.clone();
    let mut t = ElementTerm::zeros(0, 8, 3);
    let phi = g.coordinates.element_def(0).unwrap().templates[0]
        .basis
        .evaluate(&[0.3, 0.4, 0.5], 0)
        .values;
    for f in 0..8 {
        for h in 0..8 {
            t.matrix[f * 8 + h] = phi[f] * phi[h];
        }
    }
    let fixed = vec![false; field.dof_count()];
    let e = NormalEquations::new()
        .solve(&g.mesh, &mut field, &[0, 1, 2], &[t], &fixed)
        .err()
        .unwrap();
    eprintln!("{e}");
    assert!(matches!(e, FitError::Singular(_)));
}

/// Terms that couple the components (an anisotropic data weight
/// Σ_q w_q φ_q φ_qᵀ ⊗ n_q n_qᵀ on top of the mass terms) are solved as one system:
/// the result equals the minimiser of the same quadratic form assembled densely
/// from `ElementMap::parameters` (an independent path from the sparse map entries
/// the solver uses), on a tricubic Hermite box with a fixed parameter.
#[test]
fn coupled_terms_match_a_dense_solve() {
    use nalgebra::{DMatrix, DVector};
    use pennate_fit::synthetic::Lcg;
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], BoxBasis::CubicHermite);
    // 4 Gauss points per direction: the tricubic mass matrix is exact and regular
    let mut terms = mass_terms_with(&g, [0.5, -1.0, 2.0], 4);
    let mut rng = Lcg(3);
    let nf = terms[0].function_count();
    for t in &mut terms {
        let basis = &g.coordinates.element_def(t.element).unwrap().templates[0].basis;
        t.coupling = vec![0.0; 9 * nf * nf];
        for _ in 0..20 {
            let xi = [rng.uniform(), rng.uniform(), rng.uniform()];
            let v = basis.evaluate(&xi, 0).values;
            let n = [rng.normal(), rng.normal(), rng.normal()];
            let w = rng.uniform();
            for c in 0..3 {
                for c2 in 0..3 {
                    for f in 0..nf {
                        for h in 0..nf {
                            t.coupling[(c * nf + f) * 3 * nf + c2 * nf + h] +=
                                w * n[c] * n[c2] * v[f] * v[h];
                        }
                    }
                }
                for f in 0..nf {
                    t.rhs[c][f] += w * n[c] * v[f];
                }
            }
        }
    }
    let mut field = g.coordinates.clone();
    let nd = field.dof_count();
    let mut fixed = vec![false; nd];
    let d0 = field.dof(0, 1, pennate_mesh::ValueLabel::Value, 0).unwrap();
    field.values_mut()[d0] = 0.25;
    fixed[d0] = true;
    // dense: element parameters P_e U (all components stacked), quadratic form
    // Uᵀ K U − 2 bᵀ U with K = Σ Pᵀ (I ⊗ M + C) P
    let params = |e: usize, u: &[f64]| -> Vec<f64> {
        (0..3)
            .flat_map(|c| field.element_map(e, c).unwrap().parameters(u))
            .collect()
    };
    let mut k = DMatrix::<f64>::zeros(nd, nd);
    let mut b = DVector::<f64>::zeros(nd);
    for t in &terms {
        let cols: Vec<Vec<f64>> = (0..nd)
            .map(|j| {
                let mut u = vec![0.0; nd];
                u[j] = 1.0;
                params(t.element, &u)
            })
            .collect();
        let n = 3 * nf;
        let bmat = |r: usize, s: usize| -> f64 {
            let (c, f, c2, h) = (r / nf, r % nf, s / nf, s % nf);
            let m = if c == c2 { t.matrix[f * nf + h] } else { 0.0 };
            m + t.coupling[r * n + s]
        };
        let touched: Vec<usize> = (0..nd)
            .filter(|&j| cols[j].iter().any(|v| *v != 0.0))
            .collect();
        for &i in &touched {
            for r in 0..n {
                b[i] += cols[i][r] * t.rhs[r / nf][r % nf];
            }
            for &j in &touched {
                let mut s = 0.0;
                for r in 0..n {
                    if cols[i][r] == 0.0 {
                        continue;
                    }
                    for q in 0..n {
                        s += cols[i][r] * bmat(r, q) * cols[j][q];
                    }
                }
                k[(i, j)] += s;
            }
        }
    }
    let free: Vec<usize> = (0..nd).filter(|&j| !fixed[j]).collect();
    let kf = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let bf = DVector::from_fn(free.len(), |i, _| b[free[i]] - k[(free[i], d0)] * 0.25);
    let want = kf.cholesky().expect("SPD").solve(&bf);
    let s = NormalEquations::new()
        .solve(&g.mesh, &mut field, &[0, 1, 2], &terms, &fixed)
        .unwrap();
    assert_eq!(s.free, nd - 1);
    assert_eq!(s.factorisations, 1, "one coupled system");
    let scale = want.amax();
    let err = free
        .iter()
        .enumerate()
        .map(|(i, &d)| (field.values()[d] - want[i]).abs())
        .fold(0.0f64, f64::max);
    eprintln!("coupled solve vs dense: max difference {err:.2e} (solution scale {scale:.2e})");
    assert!(err < 1e-9 * scale.max(1.0), "{err}");
    assert_eq!(field.values()[d0], 0.25);
    // a zero coupling matrix gives the decoupled solution
    let plain = mass_terms_with(&g, [0.5, -1.0, 2.0], 4);
    let mut zero = plain.clone();
    for t in &mut zero {
        t.coupling = vec![0.0; 9 * nf * nf];
    }
    let mut a = g.coordinates.clone();
    let mut c = g.coordinates.clone();
    let none = vec![false; nd];
    NormalEquations::new()
        .solve(&g.mesh, &mut a, &[0, 1, 2], &plain, &none)
        .unwrap();
    NormalEquations::new()
        .solve(&g.mesh, &mut c, &[0, 1, 2], &zero, &none)
        .unwrap();
    let diff = a
        .values()
        .iter()
        .zip(c.values())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f64, f64::max);
    // (the Hermite mass matrix is ill-conditioned: derivative functions are small)
    assert!(diff < 1e-8, "{diff}");
}
