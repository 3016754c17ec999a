//! The normal equations: pattern reuse, shared factorisations, singular systems.

use pennate_fit::FitError;
use pennate_fit::system::{ElementTerm, NormalEquations};
use pennate_mesh::{BoxBasis, generate_box};

/// Element terms of a plain L² fit to a constant target: M = mass matrix by
/// 3-point Gauss (exact for up to quadratic bases), r = ∫ φ · target.
fn mass_terms(g: &pennate_mesh::Generated, target: [f64; 3]) -> Vec<ElementTerm> {
    let (gx, gw) = pennate_mesh::gauss_legendre(3);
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
