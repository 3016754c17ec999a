//! Recovering two pole-zero parameters — the fibre stiffness k11 and the fibre
//! pole a11 — from synthetic shape measurements made with known values.
//!
//! Run it with `cargo run -p pennate-calib --example two_parameter_calibration`.
//!
//! The "experiment": a 10 × 4 × 4 mm block of muscle, fibres along x, clamped
//! at x = 0 and pulled at x = 10 by a tendon force that also pushes a little
//! sideways (so the block bends as well as stretches). At each of three forces
//! the deformed surface is sampled (a 5 × 5 grid on every free face): these
//! points are the measurements, made with k11 = 0.1 MPa, a11 = 0.3.
//!
//! The calibration starts 50 % off (k11 = 0.15, a11 = 0.45) and minimises the
//! RMS distance from the measured points to the simulated surfaces with a
//! bounded Levenberg–Marquardt method. The data are noise-free, so the truth is
//! recovered to the optimiser's tolerance, the linearised standard errors are
//! tiny, and at the optimum the objective is ~0: the sensitivity table then
//! reports absolute, not relative, changes (a relative change of a zero
//! objective means nothing).

use std::sync::Arc;

use pennate_calib::objective::Weights;
use pennate_calib::{
    Calibration, CalibrationOptions, Parameter, Position, Target, sensitivity_table,
};
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Law, Load, PoleZero, Problem, Solver,
    SolverOptions, Target as Where,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};
use pennate_mesh::{FaceRef, Field};

/// Tendon forces (N) of the three positions.
const FORCES: [f64; 3] = [1.0, 2.5, 4.0];

/// Human subject 1 of the thesis with the fibre pole moved to `a11`, and k11.
fn law(k11: f64, a11: f64) -> Arc<dyn Law> {
    let mut pz = PoleZero::human(1);
    pz.k[0] = k11;
    pz.a[0] = a11;
    Arc::new(pz)
}

fn faces(g: &Generated, names: &[&str]) -> Vec<FaceRef> {
    names
        .iter()
        .flat_map(|n| g.mesh.group(n).unwrap().faces.clone())
        .collect()
}

/// The block clamped at x0 with the tendon force on x1.
fn solver(g: &Generated, law: Arc<dyn Law>, force: f64) -> Solver {
    Solver::new(Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Where::Faces(faces(g, &["x0"])),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![Load::FaceForce {
            faces: faces(g, &["x1"]),
            force: [force, 0.0, 0.05 * force],
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    })
    .expect("a well-posed problem")
}

/// Points on the deformed surface: a 5 × 5 grid on every face.
fn sample(deformed: &Field, faces: &[FaceRef]) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    for f in faces {
        for j in 0..5 {
            for i in 0..5 {
                let st = [0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64];
                let v = deformed
                    .evaluate(f.element, &f.xi(3, &st), 0)
                    .unwrap()
                    .value;
                pts.push([v[0], v[1], v[2]]);
            }
        }
    }
    pts
}

fn main() {
    let g = generate_box([10.0, 4.0, 4.0], [3, 1, 1], BoxBasis::QuadraticLagrange);
    let surface = faces(&g, &["y0", "y1", "z0", "z1", "x1"]);
    let options = SolverOptions {
        load_steps: 2,
        ..Default::default()
    };
    let (k_true, a_true) = (0.1, 0.3);
    let (k_start, a_start) = (0.15, 0.45);

    // 1. measurements, made with the true parameters
    let positions: Vec<Position> = FORCES
        .iter()
        .map(|&force| {
            let mut truth = solver(&g, law(k_true, a_true), force);
            let sol = truth.solve(&options).expect("the truth solves");
            let points = sample(&truth.deformed_field(&sol), &surface);
            Position {
                name: format!("{force} N"),
                // each position solves with the trial parameters
                solver: solver(&g, law(k_start, a_start), force),
                targets: vec![Target::Surface {
                    points,
                    weights: None,
                    faces: surface.clone(),
                }],
                options: options.clone(),
                last: None,
            }
        })
        .collect();
    println!(
        "{} positions, {} measured surface points each",
        positions.len(),
        positions[0].residual_count()
    );

    // 2. the calibration: k11 in [0.01, 1] MPa, a11 in [0.05, 1.5]
    let mut cal = Calibration {
        base_law: law(k_start, a_start),
        parameters: vec![
            Parameter::new("k11", 0.01, 1.0, k_start),
            Parameter::new("a11", 0.05, 1.5, a_start),
        ],
        positions,
        on_iteration: Some(Box::new(|r| {
            println!(
                "  iteration {:2}: k11 = {:.6} MPa, a11 = {:.6}, objective {:.3e} mm",
                r.iteration,
                r.values[0],
                r.values[1],
                r.cost.sqrt()
            )
        })),
        on_progress: None,
    };
    println!("start: k11 = {k_start} MPa, a11 = {a_start}");
    let res = cal
        .run(&CalibrationOptions::default())
        .expect("a valid calibration");
    let se = res.uncertainty().map(|u| u.standard_errors);
    for (k, (name, truth)) in [("k11", k_true), ("a11", a_true)].iter().enumerate() {
        println!(
            "{name}: recovered {:.6} (truth {truth}, error {:.1e}, standard error {:.1e})",
            res.values[k],
            (res.values[k] - truth).abs(),
            se.as_ref().map_or(f64::NAN, |s| s[k])
        );
    }
    println!(
        "{} evaluations in {:.1} s, stopped: {}; warnings: {:?}",
        res.evaluations, res.seconds, res.reason, res.warnings
    );

    // 3. sensitivity at the optimum: ±10 % of each parameter
    let table = sensitivity_table(&mut cal, &res.values, 0.1, &Weights::default());
    println!("sensitivity (changes are {:?}):", table.changes);
    for r in &table.rows {
        println!(
            "  {}: objective {:.3e} → {:.3e} (−10 %), {:.3e} (+10 %)",
            r.name, r.base, r.minus, r.plus
        );
    }
    for w in &table.warnings {
        println!("  warning: {w}");
    }
}
