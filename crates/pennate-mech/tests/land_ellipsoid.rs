//! Land et al. 2015 problems 2 (passive inflation) and 3 (inflation with active
//! contraction) on the truncated ellipsoid, against the published solutions.
//!
//! The benchmark has no closed form; its consensus numbers are those of the
//! benchmark code of S. Pezzuto, a co-author of the paper (`finsberg/mechbench`,
//! `summary_results.txt`; Taylor–Hood P2/P1, axisymmetric and full 3-D):
//!
//! | problem | mesh | endocardial apex z | epicardial apex z | cavity volume |
//! |---|---|---|---|---|
//! | 2 | converged (axisymmetric) | −26.612 | −28.279 | 10 734.3 mm³ |
//! | 3 | converged (axisymmetric) | −12.347 | −15.452 | 1 795.9 mm³ |
//! | 3 | finest full 3-D | −12.330 | −15.457 | |
//! | 3 | coarsest full 3-D (14 401 dofs) | −11.849 | −15.406 | |
//!
//! Problem 3's fibres are the transmural helix rule of
//! [`pennate_mech::fibres::helix`]; problem 2 needs the law in its decoupled
//! (isochoric) form: with W(E) the load-controlled Newton stalls at a third of
//! the pressure, in pennate and in FEniCSx alike (docs/notes/mech.md).

use std::sync::Arc;

use pennate_mech::fibres::{TruncatedEllipsoid, land_helix};
use pennate_mech::{
    ActiveTension, Constraint, FibreSource, Guccione, Incompressibility, Isochoric, Law, Level,
    Load, Problem, Solution, Solver, SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, Generated, land_ellipsoid, land_ellipsoid_capped};
use pennate_mesh::{Field, Quadrature};

/// Published apex z (mm) of problem 2, converged.
const P2: [f64; 2] = [-26.612, -28.279];
/// Published apex z (mm) of problem 3, converged.
const P3: [f64; 2] = [-12.347, -15.452];

/// Problem 2 or 3 on `counts` Q2/Q1 elements, with `fibres` (problem 3).
fn problem(problem3: bool, g: &Generated, fibres: FibreSource) -> Problem {
    let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let (material, pressure, fibres, active) = if problem3 {
        let l = law(Guccione {
            c: 0.002,
            bf: 8.0,
            bt: 2.0,
            bfs: 4.0,
        });
        (l, 0.015, fibres, Some(ActiveTension::constant(0.06).into()))
    } else {
        // decoupled (isochoric) form: with W(E) the discrete problem
        // softens and stalls at a third of the load (see the notes)
        let l = law(Isochoric::new(Box::new(Guccione {
            c: 0.01,
            bf: 1.0,
            bt: 1.0,
            bfs: 1.0,
        })));
        let uniform = FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        };
        (l, 0.010, uniform, None)
    };
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: material,
        fibres,
        active,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Target::Faces(faces("base")),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![Load::Pressure {
            faces: faces("endocardium"),
            pressure,
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    }
}

/// Apex z at the endocardium and epicardium (mm), ΔV/V of the wall and the
/// deformed cavity volume (mm³).
struct Outcome {
    endo: f64,
    epi: f64,
    dv: f64,
    cavity: f64,
}

fn run_with(problem3: bool, counts: [usize; 3], fibres: FibreSource) -> Outcome {
    let g = land_ellipsoid(counts, BoxBasis::QuadraticLagrange);
    let mut s = Solver::new(problem(problem3, &g, fibres)).unwrap();
    let sol = s
        .solve(&SolverOptions {
            load_steps: 8,
            ..Default::default()
        })
        .unwrap();
    outcome(&s, &sol, &g)
}

fn outcome(s: &Solver, sol: &Solution, g: &Generated) -> Outcome {
    let z = |grp: &str| {
        let n = g.mesh.group(grp).unwrap().nodes[0];
        sol.x[g
            .coordinates
            .dof(n, 2, pennate_mesh::ValueLabel::Value, 0)
            .unwrap()]
    };
    let dv = (s.deformed_volume(sol) - s.reference_volume()) / s.reference_volume();
    let cavity = cavity_volume(&s.deformed_field(sol), g);
    Outcome {
        endo: z("apex_endocardium"),
        epi: z("apex_epicardium"),
        dv,
        cavity,
    }
}

fn run(problem3: bool, counts: [usize; 3]) -> Outcome {
    run_with(problem3, counts, land_helix())
}

/// The cavity volume (mm³) enclosed by the deformed endocardium and the base
/// plane z = 5 mm: V = |⅓ ∮ (x − c)·n dA| over the endocardium with c on the
/// base plane, where the cap contributes nothing ((x − c)·n = 0 on it).
fn cavity_volume(x: &Field, g: &Generated) -> f64 {
    let q = Quadrature::gauss_uniform(2, 4);
    let mut v = 0.0;
    for f in &g.mesh.group("endocardium").unwrap().faces {
        let free = f.free_axes(3);
        for (p, w) in q.points.iter().zip(&q.weights) {
            let mut xi = [0.0; 3];
            xi[f.axis()] = f.side() as f64;
            xi[free[0]] = p[0];
            xi[free[1]] = p[1];
            let ev = x.evaluate(f.element, &xi, 1).unwrap();
            let ts: [f64; 3] = std::array::from_fn(|c| ev.dxi[c][free[0]]);
            let tt: [f64; 3] = std::array::from_fn(|c| ev.dxi[c][free[1]]);
            let n = [
                ts[1] * tt[2] - ts[2] * tt[1],
                ts[2] * tt[0] - ts[0] * tt[2],
                ts[0] * tt[1] - ts[1] * tt[0],
            ];
            let r = [ev.value[0], ev.value[1], ev.value[2] - 5.0];
            v += w * (r[0] * n[0] + r[1] * n[1] + r[2] * n[2]) / 3.0;
        }
    }
    v.abs()
}

fn report(what: &str, o: &Outcome) {
    eprintln!(
        "{what}: apex z endocardium {:.3} mm, epicardium {:.3} mm, cavity {:.1} mm³, ΔV/V {:.1e}",
        o.endo, o.epi, o.cavity, o.dv
    );
}

#[test]
fn land_problem_3_active_contraction() {
    let o = run(true, [8, 6, 2]);
    report("Land problem 3 (Q2/Q1 8×6×2)", &o);
    assert!(o.dv.abs() < 1e-8);
    // The ventricle shortens: the apex rises from −17 / −20 mm. Coarse meshes
    // lie above the converged endocardial apex — mechbench's coarsest 3-D mesh
    // by 0.50 mm, its coarsest axisymmetric one by 0.42 mm — and near the
    // converged epicardial one (0.05 mm). This 8×6×2 mesh gives −11.913 /
    // −15.440 mm: within 0.5 / 0.05 mm of the converged values, and within
    // 0.07 / 0.04 mm of the coarsest mechbench mesh (−11.849 / −15.406).
    assert!((o.endo - P3[0]).abs() < 0.5, "endocardial apex {}", o.endo);
    assert!((o.epi - P3[1]).abs() < 0.05, "epicardial apex {}", o.epi);
    assert!(
        (o.cavity - 1795.9).abs() < 0.01 * 1795.9,
        "cavity {}",
        o.cavity
    );
}

/// The mirrored helix (f = cos α e_c − sin α e_l, as mechbench's code rotates
/// its frame) is the image of the field in the plane y = 0, which maps the
/// mesh onto itself: the apex, on the mirror plane, moves the same.
#[test]
fn land_problem_3_mirrored_helix_moves_the_apex_alike() {
    let e = TruncatedEllipsoid::land_2015();
    let mirrored = FibreSource::Function(Arc::new(move |x| {
        let w = e.frame(x);
        let a = (90.0 - 180.0 * w.t.clamp(0.0, 1.0)).to_radians();
        let f =
            std::array::from_fn(|i| a.cos() * w.circumferential[i] - a.sin() * w.longitudinal[i]);
        (f, w.normal)
    }));
    let (a, b) = (run(true, [8, 6, 2]), run_with(true, [8, 6, 2], mirrored));
    assert!((a.endo - b.endo).abs() < 1e-7, "{} vs {}", a.endo, b.endo);
    assert!((a.epi - b.epi).abs() < 1e-7, "{} vs {}", a.epi, b.epi);
}

/// The activation ramp does not matter: the tension on in full from the first
/// load step (as the benchmark is run here) and the tension ramped linearly
/// with the pressure (`solve_to`, as the FEniCSx peer script ramps by
/// default) reach the same equilibrium.
#[test]
fn land_problem_3_does_not_depend_on_the_activation_ramp() {
    let g = land_ellipsoid([8, 6, 2], BoxBasis::QuadraticLagrange);
    let opts = SolverOptions {
        load_steps: 8,
        ..Default::default()
    };
    let mut s = Solver::new(problem(true, &g, land_helix())).unwrap();
    let from_start = s.solve(&opts).unwrap();
    let full = Level {
        load: 1.0,
        activation: 1.0,
    };
    let ramped = s.solve_to(full, &opts).unwrap();
    let (a, b) = (outcome(&s, &from_start, &g), outcome(&s, &ramped, &g));
    eprintln!(
        "from the start {:.6} / {:.6} mm, ramped {:.6} / {:.6} mm",
        a.endo, a.epi, b.endo, b.epi
    );
    assert!((a.endo - b.endo).abs() < 1e-6, "{} vs {}", a.endo, b.endo);
    assert!((a.epi - b.epi).abs() < 1e-6, "{} vs {}", a.epi, b.epi);
}

/// Problem 3 on `counts` with the activation ramped linearly with the
/// pressure (`solve_to`), printing every Newton iteration (`--nocapture`).
fn run_ramped(counts: [usize; 3]) -> Outcome {
    run_ramped_on(&land_ellipsoid(counts, BoxBasis::QuadraticLagrange))
}

/// Problem 3 on the mesh `g`, ramped as [`run_ramped`].
fn run_ramped_on(g: &Generated) -> Outcome {
    let mut s = Solver::new(problem(true, g, land_helix())).unwrap();
    s.set_progress(Box::new(|r| {
        eprintln!(
            "  increment {} at {:.5}: iteration {} |R| {:.3e} N, step length {}",
            r.increment, r.load, r.iteration, r.residual_force, r.step_length
        )
    }));
    let opts = SolverOptions {
        load_steps: 8,
        ..Default::default()
    };
    let full = Level {
        load: 1.0,
        activation: 1.0,
    };
    let sol = s.solve_to(full, &opts).unwrap();
    outcome(&s, &sol, g)
}

/// The O-grid apex cap (`land_ellipsoid_capped`) on the coarse mesh: every
/// element regular, the same benchmark. Measured −12.029 / −15.486 mm (the
/// collapsed 8×6×2 mesh −11.913 / −15.440): the endocardial apex 0.12 mm
/// nearer the converged −12.347, within the coarse meshes' spread.
#[test]
fn land_problem_3_with_a_capped_apex() {
    let g = land_ellipsoid_capped([8, 6, 2], BoxBasis::QuadraticLagrange).unwrap();
    let o = run_ramped_on(&g);
    report("Land problem 3 (Q2/Q1 8×6×2, capped apex)", &o);
    assert!(o.dv.abs() < 1e-8);
    assert!((o.endo - P3[0]).abs() < 0.5, "endocardial apex {}", o.endo);
    assert!((o.epi - P3[1]).abs() < 0.05, "epicardial apex {}", o.epi);
}

/// Refined meshes 12×9×3 and 16×12×3 (≈ 1 and 3 min on 2 busy cores;
/// ignored in the quick suite, `.ci/run` runs it: `cargo test -p pennate-mech
/// --test land_ellipsoid -- --ignored --nocapture`), the activation ramped
/// with the pressure.
///
/// Not 16×12×4: with four elements through the wall, the collapsed apex
/// elements of the outer layer (t ∈ [0.75, 1], fibres within 45° of the
/// meridian) flatten along the axis until a Gauss point next to it inverts
/// at 32–37 % of the load, ramped or not, with Gauss-point or nodal fibres;
/// 12×9×4 fails the same way and 16×12×3 converges (docs/notes/active.md).
/// The O-grid apex (`land_ellipsoid_capped`, no degenerate element) gets
/// 16×12×4 to 43 % of the load and no further: the flattening Gauss points
/// then lie in regular cap elements 0.07 mm from the axis in the outer layer,
/// where the helix field's longitudinal part turns radial about the pole.
#[test]
#[ignore = "≈ 4 min; .ci/run runs it with --ignored"]
fn land_problem_3_refined() {
    // measured −12.324 / −15.505 mm (12×9×3) and −12.384 / −15.497 mm
    // (16×12×3): within 0.06 mm of the converged values
    for (counts, tol) in [([12, 9, 3], 0.1), ([16, 12, 3], 0.3)] {
        let t = std::time::Instant::now();
        let o = run_ramped(counts);
        report(&format!("Land problem 3 (Q2/Q1 {counts:?})"), &o);
        eprintln!("  {:.1} s", t.elapsed().as_secs_f64());
        assert!((o.endo - P3[0]).abs() < tol, "endocardial apex {}", o.endo);
        assert!((o.epi - P3[1]).abs() < tol, "epicardial apex {}", o.epi);
        assert!(
            (o.cavity - 1795.9).abs() < 0.005 * 1795.9,
            "cavity {}",
            o.cavity
        );
    }
}

/// Problem 3 on the capped mesh `g` with the volumetric penalty κ_s (MPa)
/// beside the pressure ([`Solver::set_volumetric_stabilisation`]), ramped as
/// [`run_ramped`].
fn run_stabilised(g: &Generated, kappa: f64) -> Outcome {
    let mut s = Solver::new(problem(true, g, land_helix())).unwrap();
    s.set_volumetric_stabilisation(kappa);
    let full = Level {
        load: 1.0,
        activation: 1.0,
    };
    let opts = SolverOptions {
        load_steps: 8,
        ..Default::default()
    };
    let sol = s.solve_to(full, &opts).unwrap();
    outcome(&s, &sol, g)
}

/// κ_s = T_a = 0.06 MPa (30 C), the value that lets four layers converge
/// (below): on the coarse capped mesh it moves the apex by 0.080 / 0.058 mm
/// (−12.109 / −15.544 against −12.029 / −15.486 without), less than the
/// coarse mesh's own distance from the converged values.
#[test]
fn land_problem_3_volumetric_stabilisation_moves_the_coarse_apex_little() {
    let g = land_ellipsoid_capped([8, 6, 2], BoxBasis::QuadraticLagrange).unwrap();
    let plain = run_stabilised(&g, 0.0);
    let o = run_stabilised(&g, P3_STABILISATION);
    report("Land problem 3 (Q2/Q1 8×6×2 capped, κ_s 0.06 MPa)", &o);
    assert!(o.dv.abs() < 1e-8);
    assert!(
        (o.endo - plain.endo).abs() < 0.1,
        "{} vs {}",
        o.endo,
        plain.endo
    );
    assert!(
        (o.epi - plain.epi).abs() < 0.1,
        "{} vs {}",
        o.epi,
        plain.epi
    );
    // towards the converged endocardial apex, not away from it
    assert!((o.endo - P3[0]).abs() < (plain.endo - P3[0]).abs());
}

/// The volumetric penalty of problem 3 on four layers (MPa): the active
/// tension T_a itself.
const P3_STABILISATION: f64 = 0.06;

/// Problem 3 on four elements through the wall (issue 11): 16×12×4 with the
/// O-grid apex and κ_s = 0.06 MPa beside the pressure converges without a
/// step cut (39 Newton iterations, 105 s on 2 busy cores) to −12.308 /
/// −15.472 mm, 0.039 / 0.020 mm from the converged −12.347 / −15.452; without
/// the penalty it stalls at 43 % of the load, and κ_s = 0.006 MPa did not
/// finish in 400 s (docs/notes/active.md, fourth session).
#[test]
#[ignore = "≈ 2 min; .ci/run runs it with --ignored"]
fn land_problem_3_on_four_layers() {
    let g = land_ellipsoid_capped([16, 12, 4], BoxBasis::QuadraticLagrange).unwrap();
    let t = std::time::Instant::now();
    let o = run_stabilised(&g, P3_STABILISATION);
    report("Land problem 3 (Q2/Q1 16×12×4 capped, κ_s 0.06 MPa)", &o);
    eprintln!("  {:.1} s", t.elapsed().as_secs_f64());
    assert!(o.dv.abs() < 1e-8, "ΔV/V {}", o.dv);
    assert!((o.endo - P3[0]).abs() < 0.3, "endocardial apex {}", o.endo);
    assert!((o.epi - P3[1]).abs() < 0.3, "epicardial apex {}", o.epi);
    // mechbench's finest full 3-D mesh and this one agree closer than 0.1 mm
    assert!((o.endo - -12.330).abs() < 0.1 && (o.epi - -15.457).abs() < 0.1);
    assert!(
        (o.cavity - 1795.9).abs() < 0.005 * 1795.9,
        "cavity {}",
        o.cavity
    );
}

#[test]
fn land_problem_2_passive_inflation() {
    let o = run(false, [8, 6, 2]);
    report("Land problem 2 (Q2/Q1 8×6×2, isochoric Guccione)", &o);
    assert!(o.dv.abs() < 1e-8);
    // this coarse mesh: −26.718 / −28.372 mm, 0.11 / 0.09 mm below the
    // published converged values
    assert!((o.endo - P2[0]).abs() < 0.15, "endocardial apex {}", o.endo);
    assert!((o.epi - P2[1]).abs() < 0.15, "epicardial apex {}", o.epi);
    assert!(
        (o.cavity - 10734.3).abs() < 0.01 * 10734.3,
        "cavity {}",
        o.cavity
    );
}

/// Refined meshes (≈ 40 s; ignored in the quick suite, run by `.ci/run`).
#[test]
#[ignore = "≈ 40 s; .ci/run runs it with --ignored"]
fn land_problem_2_refined() {
    for counts in [[12, 9, 3], [16, 12, 4]] {
        let o = run(false, counts);
        report(&format!("Land problem 2 (Q2/Q1 {counts:?})"), &o);
        assert!((o.endo - P2[0]).abs() < 0.1, "endocardial apex {}", o.endo);
        assert!((o.epi - P2[1]).abs() < 0.1, "epicardial apex {}", o.epi);
        assert!(
            (o.cavity - 10734.3).abs() < 0.005 * 10734.3,
            "cavity {}",
            o.cavity
        );
    }
}

/// A law as the solver holds it.
fn law(l: impl Law + 'static) -> Arc<dyn Law> {
    Arc::new(l)
}
