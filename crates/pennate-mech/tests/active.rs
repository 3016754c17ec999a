//! Active fibre tension alone contracts a free-standing incompressible block
//! by the closed-form amount.
//!
//! With symmetry planes x = 0, y = 0, z = 0 and no load, fibres along x, the
//! block deforms homogeneously, `F = diag(λ, λ^-½, λ^-½)`, so
//! `E11 = (λ² − 1)/2`, `E22 = E33 = (1/λ − 1)/2`, `C⁻¹ = diag(λ⁻², λ, λ)`.
//! The stress is `S = ∂W/∂E − p C⁻¹ + T(λ) e₁⊗e₁`. The lateral faces are free:
//! `S22 = W₂₂ − p λ = 0`, so `p = W₂₂/λ` (W_ii = ∂W/∂E_ii, W₃₃ = W₂₂ for the
//! transversely isotropic laws here). The end faces are free: `S11 = 0`, so
//!
//! ```text
//! g(λ) = W₁₁(E11) − W₂₂(E22)/λ³ + T(λ) = 0,
//! ```
//!
//! one scalar equation for the fibre stretch, solved here by bisection to
//! round-off. Per law:
//!
//! - neo-Hookean `W = 2c₁ tr E`: W₁₁ = W₂₂ = 2c₁, and with λ-independent T,
//!   `2c₁(1 − λ⁻³) + T = 0` ⇒ `λ³ = 2c₁/(2c₁ + T)` (times λ, the nominal
//!   form `2c₁(λ − λ⁻²) + λT = 0`);
//! - Guccione `W = C/2 (e^Q − 1)`, `Q = b_f E11² + 2 b_t E22²` here:
//!   W₁₁ = C b_f E11 e^Q, W₂₂ = C b_t E22 e^Q, so
//!   `C e^Q (b_f E11 − b_t E22/λ³) + T = 0`;
//! - pole-zero, per term `w(E) = k E²/(a − E)^b`, `w' = k E (2(a − E) + bE)/(a − E)^(b+1)`:
//!   `w'₁₁(E11) − w'₂₂(E22)/λ³ + T = 0` (k, a, b of 22 and 33 equal).

mod common;
use common::law;

use common::incompressibility_for;
use pennate_mech::{
    ActiveModel, ActiveTension, Constraint, FibreSource, Guccione, HillMuscle, Law, Level,
    NeoHookean, PoleZero, PoleZeroForm, Problem, Solver, SolverOptions, Target,
};
use pennate_mesh::ValueLabel;
use pennate_mesh::generate::{BoxBasis, generate_box};

/// The fibre stretch of a free block under `act` (activation factor 1, ramped
/// linearly with `steps` increments), from the far end's x.
fn free_block(
    basis: BoxBasis,
    counts: [usize; 3],
    material: std::sync::Arc<dyn Law>,
    act: ActiveModel,
    activation: f64,
    steps: usize,
) -> f64 {
    let size = [2.0, 1.0, 1.0];
    let g = generate_box(size, counts, basis);
    let face = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let sym = |n: &str, c: usize| {
        let mut d = [None; 3];
        d[c] = Some(0.0);
        Constraint {
            target: Target::Faces(face(n)),
            displacement: d,
        }
    };
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: material,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: Some(act),
        incompressibility: incompressibility_for(basis),
        constraints: vec![sym("x0", 0), sym("y0", 1), sym("z0", 2)],
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let mut s = Solver::new(problem).unwrap();
    let opts = SolverOptions {
        load_steps: steps,
        ..Default::default()
    };
    let target = Level {
        load: 1.0,
        activation,
    };
    let sol = s.solve_to(target, &opts).unwrap();
    let n = g.mesh.group("x1").unwrap().nodes[0];
    let d = g.coordinates.dof(n, 0, ValueLabel::Value, 0).unwrap();
    sol.x[d] / size[0]
}

/// The root of `g` in (lo, hi) by bisection (g(lo) and g(hi) of opposite signs).
fn bisect(g: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    assert!(g(lo) * g(hi) < 0.0, "no sign change");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) * g(lo) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// E11 and E22 of the uniaxial state at stretch λ.
fn strains(l: f64) -> (f64, f64) {
    ((l * l - 1.0) / 2.0, (1.0 / l - 1.0) / 2.0)
}

#[test]
fn length_independent_tension_gives_the_cubic_root_law() {
    let c1 = 0.01;
    let act = ActiveTension {
        t_ref: 0.02,
        beta: 0.0,
        hill: 3.0,
        c50: 0.5,
        ca: 1.0,
    };
    let a = act.activation(1.0);
    let exact = (2.0 * c1 / (2.0 * c1 + act.t_ref * a)).cbrt();
    for basis in [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicHermite,
    ] {
        let lambda = free_block(basis, [2, 1, 1], law(NeoHookean { c1 }), act.into(), a, 4);
        assert!(
            ((lambda - exact) / exact).abs() < 1e-9,
            "{basis:?}: λ = {lambda} vs {exact}"
        );
    }
}

#[test]
fn length_dependent_tension_matches_the_scalar_equilibrium() {
    let c1 = 0.01;
    let act = ActiveTension::default();
    let a = act.activation(1.0);
    let t = |l: f64| act.t_ref * (1.0 + act.beta * (l - 1.0)) * a;
    let exact = bisect(|l| 2.0 * c1 * (1.0 - l.powi(-3)) + t(l), 0.3, 1.0);
    let lambda = free_block(
        BoxBasis::QuadraticLagrange,
        [2, 1, 1],
        law(NeoHookean { c1 }),
        act.into(),
        a,
        4,
    );
    assert!(
        ((lambda - exact) / exact).abs() < 1e-9,
        "λ = {lambda} vs {exact}"
    );
    assert!(lambda < 1.0, "activation must shorten the fibres");
}

/// One Q2/Q1 element, Guccione C = 2 kPa, b_f = 8, b_t = 2 (b_fs = 4 plays no
/// part) under T_a = 60 kPa: λ = 0.569465 (Land problem 3's material and
/// tension, issue 11).
#[test]
fn one_guccione_element_contracts_to_the_closed_form() {
    let g = Guccione {
        c: 0.002,
        bf: 8.0,
        bt: 2.0,
        bfs: 4.0,
    };
    let t = 0.06;
    let eq = |l: f64| {
        let (e11, e22) = strains(l);
        let q = g.bf * e11 * e11 + 2.0 * g.bt * e22 * e22;
        g.c * q.exp() * (g.bf * e11 - g.bt * e22 / l.powi(3)) + t
    };
    let exact = bisect(eq, 0.3, 1.0);
    assert!((exact - 0.569465).abs() < 5e-7, "closed form {exact}");
    let lambda = free_block(
        BoxBasis::QuadraticLagrange,
        [1, 1, 1],
        law(g),
        ActiveTension::constant(t).into(),
        1.0,
        8,
    );
    assert!(
        ((lambda - exact) / exact).abs() < 1e-9,
        "λ = {lambda} vs {exact}"
    );
}

#[test]
fn one_pole_zero_element_contracts_to_the_closed_form() {
    let pz = PoleZero {
        k: [0.05, 0.1, 0.1, 0.1, 0.1, 0.1],
        a: [0.25, 0.5, 0.5, 0.8, 0.8, 0.8],
        b: [1.0, 1.5, 1.5, 1.0, 1.0, 1.0],
        form: PoleZeroForm::Standard,
    };
    let w = |i: usize, e: f64| {
        let (k, a, b) = (pz.k[i], pz.a[i], pz.b[i]);
        let d = a - e;
        k * e * (2.0 * d + b * e) / d.powf(b + 1.0)
    };
    let t = 0.2;
    let eq = |l: f64| {
        let (e11, e22) = strains(l);
        w(0, e11) - w(1, e22) / l.powi(3) + t
    };
    // E22 = (1/λ − 1)/2 must stay below its pole a22 = 0.5: λ > 1/2
    let exact = bisect(eq, 0.51, 1.0);
    assert!(exact < 0.85 && exact > 0.6, "a real contraction: {exact}");
    let lambda = free_block(
        BoxBasis::QuadraticLagrange,
        [1, 1, 1],
        law(pz),
        ActiveTension::constant(t).into(),
        1.0,
        4,
    );
    assert!(
        ((lambda - exact) / exact).abs() < 1e-9,
        "λ = {lambda} vs {exact}"
    );
}

/// Hill model: `2c₁(1 − λ⁻³) + σ_max a f_L(λ) = 0` with Thelen's f_L.
#[test]
fn hill_muscle_contracts_by_its_force_length_curve() {
    let c1 = 0.01;
    let hill = HillMuscle {
        sigma_max: 0.03,
        optimal_stretch: 0.9,
        gamma: 0.45,
        activation: 1.0,
        ..Default::default()
    };
    let a = 0.6;
    let exact = bisect(
        |l| 2.0 * c1 * (1.0 - l.powi(-3)) + hill.tension(l, a).0,
        0.4,
        1.0,
    );
    for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicHermite] {
        let lambda = free_block(basis, [2, 1, 1], law(NeoHookean { c1 }), hill.into(), a, 4);
        assert!(
            ((lambda - exact) / exact).abs() < 1e-9,
            "{basis:?}: λ = {lambda} vs {exact}"
        );
    }
}
