//! A block of pole-zero muscle stretched along its fibres, solved by the finite
//! element method and compared with the closed form — then stretched past the
//! fibre pole, which the law forbids.
//!
//! Run it with `cargo run -p pennate-mech --example uniaxial_pole_zero`.
//!
//! The pole-zero law (Nash & Hunter 2000) is
//! `W = Σ k_ab E_ab² / (a_ab − E_ab)^b_ab` over the six fibre-axis strains: each
//! term stiffens without bound as its strain approaches its pole a_ab. For a
//! homogeneous incompressible stretch λ along the fibres with free sides,
//! F = diag(λ, λ^-½, λ^-½), so E11 = (λ² − 1)/2 and E22 = E33 = (1/λ − 1)/2, and
//! the traction-free sides give the nominal (first Piola–Kirchhoff) stress
//! `P11 = λ ∂W/∂E11 − ∂W/∂E22 / λ²`, with the per-term derivative
//! `f'(E) = k E (2d + bE) / d^(b+1)`, d = a − E.
//!
//! The finite element model uses a quarter of the symmetry: the planes x = 0,
//! y = 0 and z = 0 are held in their own normal direction only, so the block
//! contracts freely sideways while its end x = L is pulled.

use std::sync::Arc;

use pennate_mech::law::COMPONENT_NAMES;
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, MechError, PoleZero, Problem, Rejection, Solver,
    SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

/// Block size (mm): length along the fibres, then the two sides.
const SIZE: [f64; 3] = [10.0, 2.0, 2.0];

/// The thesis's human subject 3: k = 0.1 MPa, fibre pole a11 = 0.3047, b = 1.
fn law() -> PoleZero {
    PoleZero::human(3)
}

/// The closed-form nominal stress (MPa) at fibre stretch λ.
fn closed_form(pz: &PoleZero, lambda: f64) -> f64 {
    let e11 = 0.5 * (lambda * lambda - 1.0);
    let e22 = 0.5 * (1.0 / lambda - 1.0);
    let term = |i: usize, e: f64| {
        let d = pz.a[i] - e;
        pz.k[i] * e * (2.0 * d + pz.b[i] * e) / d.powf(pz.b[i] + 1.0)
    };
    lambda * term(0, e11) - term(1, e22) / (lambda * lambda)
}

/// The block with its symmetry planes and the end x = L moved to stretch λ.
fn problem(g: &Generated, lambda: f64) -> Problem {
    let faces = |name: &str| Target::Faces(g.mesh.group(name).unwrap().faces.clone());
    let hold = |name: &str, c: usize, u: f64| {
        let mut displacement = [None; 3];
        displacement[c] = Some(u);
        Constraint {
            target: faces(name),
            displacement,
        }
    };
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: Arc::new(law()),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![
            hold("x0", 0, 0.0),
            hold("y0", 1, 0.0),
            hold("z0", 2, 0.0),
            hold("x1", 0, (lambda - 1.0) * SIZE[0]),
        ],
        loads: Vec::new(),
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    }
}

fn main() -> Result<(), MechError> {
    // triquadratic displacement, trilinear pressure (Taylor–Hood Q2/Q1)
    let g = generate_box(SIZE, [2, 1, 1], BoxBasis::QuadraticLagrange);
    let end = g.mesh.group("x1").unwrap().faces.clone();
    let area = SIZE[1] * SIZE[2];
    let options = SolverOptions {
        load_steps: 4,
        ..Default::default()
    };
    println!(
        "Pole-zero block {} × {} × {} mm, fibres along x, fibre pole a11 = {}",
        SIZE[0],
        SIZE[1],
        SIZE[2],
        law().a[0]
    );
    println!("  stretch   E11     P11 FEM (MPa)   P11 closed form   relative error");
    for lambda in [1.05, 1.10, 1.15, 1.20, 1.25] {
        let mut solver = Solver::new(problem(&g, lambda))?;
        let sol = solver.solve(&options)?;
        // the end's reaction over its reference area is the nominal stress
        let p_fem = solver.reaction(&sol, &end)[0] / area;
        let p_exact = closed_form(&law(), lambda);
        println!(
            "  {lambda:.2}     {:.4}  {p_fem:.8}      {p_exact:.8}        {:.1e}",
            0.5 * (lambda * lambda - 1.0),
            ((p_fem - p_exact) / p_exact).abs()
        );
    }
    println!(
        "The homogeneous stretch is represented exactly by the elements, so the FEM\n\
         stress matches the closed form to the solver tolerance; it rises ever more\n\
         steeply as E11 approaches the pole."
    );

    // E11 = 0.345 > a11: no finite energy state exists. The solver cuts its load
    // steps, then reports the pole with where and at what load it was reached.
    let lambda = 1.3;
    println!(
        "\nStretch {lambda} asks for E11 = {:.3}, past the pole:",
        0.5 * (lambda * lambda - 1.0)
    );
    let mut solver = Solver::new(problem(&g, lambda))?;
    let Err(err) = solver.solve(&options) else {
        panic!("a stretch past the pole must be refused");
    };
    // the reason is typed: a calibration can tell a pole from an inversion
    if let MechError::StepFailed {
        load,
        reason:
            Rejection::Pole {
                component,
                pole,
                at,
                ..
            },
        ..
    } = &err
    {
        println!(
            "  refused as it must be: {} reached its pole {pole} at element {}, reference \
             position {:.2?} mm, after load fraction {load:.3}",
            COMPONENT_NAMES[*component], at.element, at.position
        );
    }
    println!("  the message a user sees:\n  {err}");
    Ok(())
}
