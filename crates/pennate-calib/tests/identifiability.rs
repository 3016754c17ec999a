//! Identifiability on the block against the closed form of the pole-zero law.
//! The fibre term is W₁₁ = k₁₁E₁₁²/(a₁₁ − E₁₁) (b = 1), so at strains small
//! against the pole the fibre stress 2k₁₁E₁₁/a₁₁ · (1 + O(E₁₁/a₁₁)) depends on
//! k₁₁/a₁₁ alone: in ln θ the two Jacobian columns are c and −c(1 + E₁₁/a₁₁),
//! the weak direction is ln k₁₁ − e ln a₁₁ with e − 1 ∝ E₁₁/a₁₁ ∝ load, and the
//! collinearity index γ = 1/√λ_min grows as 1/load. The check must name the
//! ratio k11/a11 at small loads, and both e − 1 and 1/γ must scale with the
//! load.

use pennate_calib::{Calibration, CalibrationOptions, Identifiability, Position, Target};

mod common;
use common::*;

/// One position under a tendon force `force` N (shape targets from the truth).
fn at_load(force: f64) -> Calibration {
    let g = mesh();
    let faces = surface_faces(&g);
    let mut s = solver(&g, &truth(), &End::Force(force));
    let sol = s.solve(&opts()).unwrap();
    let points = sample_surface(&s.deformed_field(&sol), &faces);
    let position = Position {
        name: format!("force {force} N"),
        solver: solver(&g, &truth(), &End::Force(force)),
        targets: vec![Target::Surface {
            points,
            weights: None,
            faces,
        }],
        options: opts(),
        last: None,
    };
    Calibration::new(truth(), params(), vec![position])
}

fn check(force: f64) -> Identifiability {
    let mut cal = at_load(force);
    cal.identifiability_at(&[0.1, 0.3], &CalibrationOptions::default())
        .unwrap()
        .unwrap()
}

/// The exponent e of the weak direction ln k₁₁ − e ln a₁₁ (the eigenvector
/// of the normalised matrix back in ln θ: component / column length).
fn exponent(id: &Identifiability) -> f64 {
    let v = &id.eigenvectors[0];
    let u = [v[0] / id.sensitivity[0], v[1] / id.sensitivity[1]];
    u[0] / u[1]
}

#[test]
fn at_small_loads_only_k11_over_a11_is_determined() {
    let (small, double) = (check(0.025), check(0.05));
    for (f, id) in [(0.025, &small), (0.05, &double)] {
        eprintln!(
            "{f} N: eigenvalues {:?}, γ {:.1}, e {:.5}, notes {:?}",
            id.eigenvalues,
            id.collinearity_index,
            exponent(id),
            id.unidentified
        );
    }
    // the sentence names the ratio and its value at the point
    assert_eq!(small.unidentified.len(), 1, "{:?}", small.unidentified);
    let u = &small.unidentified[0];
    assert_eq!(u.parameters, ["k11", "a11"]);
    assert!(
        u.note
            .starts_with("k11 and a11 are determined only as k11/a11 ≈ 0.3333"),
        "{}",
        u.note
    );
    // the exact valley: e → 1 and 1/γ → 0 linearly in the load (measured:
    // γ·F = 8.39 and 8.30 N, (e − 1)/F = 0.601 and 0.578 /N at 0.025 and
    // 0.05 N; the first-order regime ends near 0.1 N, above which the pole's
    // curvature separates the two parameters more slowly: γ 37 at 0.8 N)
    let (e1, e2) = (exponent(&small) - 1.0, exponent(&double) - 1.0);
    assert!(e1 > 0.0 && e1 < 0.05, "e − 1 = {e1}");
    assert!(
        (e2 / e1 - 2.0).abs() < 0.2,
        "e − 1: {e1} at 0.025 N, {e2} at 0.05 N"
    );
    let (g1, g2) = (small.collinearity_index, double.collinearity_index);
    assert!(
        (g1 / g2 - 2.0).abs() < 0.2,
        "γ: {g1} at 0.025 N, {g2} at 0.05 N"
    );
    // the estimates' correlation follows (0.99996 at 0.05 N, the issue's
    // rabbit-set value)
    let rho = double.correlation.as_ref().unwrap()[(0, 1)];
    assert!(rho > 0.9999, "{rho}");
}
