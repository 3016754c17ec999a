//! Homogeneous uniaxial fibre stretch against the closed form, for every law and
//! every element type, on one element and on a refined block.
//!
//! Closed form (incompressible, traction-free sides): F = diag(λ, λ^-½, λ^-½),
//! E11 = (λ² − 1)/2, E22 = E33 = (1/λ − 1)/2. S22 = 0 gives p = C22 ∂W/∂E22
//! = ∂W/∂E22 / λ, so the nominal stress is
//! P11 = λ S11 = λ ∂W/∂E11 − ∂W/∂E22 / λ².
//! (Neo-Hookean: 2c1(λ − λ⁻²); Mooney–Rivlin: 2(λ − λ⁻²)(c1 + c2/λ).)

mod common;

use common::*;
use pennate_mech::{Guccione, Material, MooneyRivlin, NeoHookean, PoleZero};
use pennate_mesh::generate::BoxBasis;

fn closed_form_nominal_stress(m: &Material, lambda: f64) -> f64 {
    let e11 = 0.5 * (lambda * lambda - 1.0);
    let e22 = 0.5 * (1.0 / lambda - 1.0);
    let d = m.derivatives(&[e11, e22, e22, 0.0, 0.0, 0.0]).unwrap();
    lambda * d.gradient[0] - d.gradient[1] / (lambda * lambda)
}

fn materials() -> Vec<(&'static str, Material)> {
    vec![
        ("neo-Hookean", Material::NeoHookean(NeoHookean { c1: 0.01 })),
        (
            "Mooney-Rivlin",
            Material::MooneyRivlin(MooneyRivlin {
                c1: 0.01,
                c2: 0.005,
            }),
        ),
        (
            "Guccione",
            Material::Guccione(Guccione {
                c: 0.002,
                bf: 8.0,
                bt: 2.0,
                bfs: 4.0,
            }),
        ),
        ("pole-zero rabbit", Material::PoleZero(PoleZero::rabbit())),
        ("pole-zero human 1", Material::PoleZero(PoleZero::human(1))),
        ("pole-zero human 2", Material::PoleZero(PoleZero::human(2))),
        ("pole-zero human 3", Material::PoleZero(PoleZero::human(3))),
        ("pole-zero human 4", Material::PoleZero(PoleZero::human(4))),
    ]
}

fn check(basis: BoxBasis, counts: [usize; 3], stretches: &[f64]) {
    let size = [2.0, 1.0, 1.5];
    for (name, m) in materials() {
        for &lambda in stretches {
            // the human subject 1 pole a11 = 0.12755 limits E11: λ < 1.12
            let e11 = 0.5 * (lambda * lambda - 1.0);
            if let Material::PoleZero(pz) = &m
                && e11 >= 0.95 * pz.a[0]
            {
                continue;
            }
            let (g, problem) = uniaxial_problem(basis, counts, size, m.clone(), lambda);
            let (solver, sol) = solve(problem, 2);
            let force = reaction(&g, &sol, "x1", 0);
            let nominal = force / (size[1] * size[2]);
            let exact = closed_form_nominal_stress(&m, lambda);
            let rel = ((nominal - exact) / exact).abs();
            assert!(
                rel < 1e-6,
                "{basis:?} {counts:?} {name} λ={lambda}: P11 {nominal:.10e} vs {exact:.10e} (rel {rel:.2e})"
            );
            let v = deformed_volume(&solver, &sol);
            let v0 = solver.reference_volume();
            assert!(
                ((v - v0) / v0).abs() < 1e-9,
                "{name}: volume change {}",
                (v - v0) / v0
            );
        }
    }
}

#[test]
fn one_trilinear_element_with_element_pressure() {
    check(BoxBasis::LinearLagrange, [1, 1, 1], &[1.1, 0.9]);
}

#[test]
fn one_triquadratic_element() {
    check(BoxBasis::QuadraticLagrange, [1, 1, 1], &[1.1, 0.9]);
}

#[test]
fn one_tricubic_hermite_element() {
    check(BoxBasis::CubicHermite, [1, 1, 1], &[1.1, 0.9]);
}

#[test]
fn refined_blocks_of_every_basis() {
    check(BoxBasis::LinearLagrange, [3, 2, 2], &[1.08]);
    check(BoxBasis::QuadraticLagrange, [3, 2, 2], &[1.08]);
    check(BoxBasis::CubicHermite, [2, 2, 2], &[1.08]);
}
