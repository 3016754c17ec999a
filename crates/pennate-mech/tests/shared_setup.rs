//! Issue 17: solvers of one mesh share one set-up (element geometry, pattern,
//! symbolic LDLᵀ analysis: `Solver::with_setup`); results are bit for bit
//! those of separate solvers, and a set-up of anything else is refused.

use std::sync::Arc;

use faer::sparse::SymbolicSparseColMat;
use pennate_mech::linear::{LinearSolver, LinearStrategy};
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Law, Load, PoleZero, Problem, Solver,
    SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, generate_box};

/// A 10 × 4 × 4 mm Q2/Q1 block of `elements`, clamped at x = 0, pulled at
/// x = 10 by `force` N, or with x = 10 moved by `stretch_mm` as well.
fn problem(elements: [usize; 3], force: f64, stretch_mm: Option<f64>) -> Problem {
    let g = generate_box([10.0, 4.0, 4.0], elements, BoxBasis::QuadraticLagrange);
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let mut constraints = vec![Constraint {
        target: Target::Faces(f("x0")),
        displacement: [Some(0.0); 3],
    }];
    if let Some(d) = stretch_mm {
        constraints.push(Constraint {
            target: Target::Faces(f("x1")),
            displacement: [Some(d), None, None],
        });
    }
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.3;
    let law: Arc<dyn Law> = Arc::new(pz);
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law,
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints,
        loads: vec![Load::FaceForce {
            faces: f("x1"),
            force: [force, 0.0, 0.05 * force],
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    }
}

fn options() -> SolverOptions {
    SolverOptions {
        load_steps: 2,
        ..Default::default()
    }
}

#[test]
fn a_solver_on_a_shared_setup_solves_bit_for_bit_as_its_own() {
    let mut first = Solver::new(problem([3, 1, 1], 1.0, None)).unwrap();
    let setup = first.setup().unwrap();
    assert_eq!(setup.symbolic_analyses(), 0);
    first.solve(&options()).unwrap();
    assert_eq!(setup.symbolic_analyses(), 1);
    for force in [2.0, 5.0] {
        let mut own = Solver::new(problem([3, 1, 1], force, None)).unwrap();
        let mut shared = Solver::with_setup(problem([3, 1, 1], force, None), &setup).unwrap();
        assert!(shared.setup().unwrap().same(&setup));
        assert!(!own.setup().unwrap().same(&setup));
        let (a, b) = (
            own.solve(&options()).unwrap(),
            shared.solve(&options()).unwrap(),
        );
        assert_eq!(a.x, b.x, "{force} N: displacements");
        assert_eq!(a.p, b.p, "{force} N: pressures");
        assert_eq!(a.history, b.history, "{force} N: Newton history");
        // warm-started solves reuse the factor; still identical
        let (a2, b2) = (
            own.solve_warm(&a, &options()).unwrap(),
            shared.solve_warm(&b, &options()).unwrap(),
        );
        assert_eq!(a2.x, b2.x);
        assert_eq!(own.symbolic_analyses(), 1);
    }
    // three solvers on the set-up, one analysis among them
    assert_eq!(setup.symbolic_analyses(), 1);
}

fn refusal(problem: Problem, setup: &pennate_mech::SolverSetup) -> String {
    match Solver::with_setup(problem, setup) {
        Ok(_) => panic!("a set-up of another problem was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_setup_of_another_mesh_fibre_field_or_layout_is_refused() {
    let setup = Solver::new(problem([3, 1, 1], 1.0, None))
        .unwrap()
        .setup()
        .unwrap();
    let e = refusal(problem([4, 1, 1], 1.0, None), &setup);
    assert!(e.contains("another mesh"), "{e}");
    assert!(e.contains("Solver::new"), "the fix is named: {e}");
    // same elements and nodes, the block moved by 1 mm
    let mut moved = problem([3, 1, 1], 1.0, None);
    moved.reference.values_mut()[0] += 1.0;
    let e = refusal(moved, &setup);
    assert!(e.contains("another reference geometry"), "{e}");
    let mut turned = problem([3, 1, 1], 1.0, None);
    turned.fibres = FibreSource::Uniform {
        fibre: [1.0, 0.1, 0.0],
        sheet: [0.0, 1.0, 0.0],
    };
    let e = refusal(turned, &setup);
    assert!(e.contains("another fibre field"), "{e}");
    let mut finer = problem([3, 1, 1], 1.0, None);
    finer.quadrature = Some(4);
    assert!(refusal(finer, &setup).contains("another quadrature"));
    let e = refusal(problem([3, 1, 1], 1.0, Some(1.0)), &setup);
    assert!(e.contains("other constrained unknowns"), "{e}");
    // another prescribed value on the same unknowns fits
    let held = Solver::new(problem([3, 1, 1], 0.0, Some(1.0))).unwrap();
    let s = held.setup().unwrap();
    assert!(Solver::with_setup(problem([3, 1, 1], 0.0, Some(0.5)), &s).is_ok());
}

/// A symmetric positive definite tridiagonal matrix of size `n`.
fn tridiagonal(n: usize) -> (SymbolicSparseColMat<usize>, Vec<f64>) {
    let (mut cp, mut ri, mut v) = (vec![0usize], Vec::new(), Vec::new());
    for c in 0..n {
        for r in c.saturating_sub(1)..(c + 2).min(n) {
            ri.push(r);
            v.push(if r == c { 4.0 } else { -1.0 });
        }
        cp.push(ri.len());
    }
    (SymbolicSparseColMat::new_checked(n, n, cp, None, ri), v)
}

#[test]
fn a_linear_solver_refuses_a_shared_structure_of_another_pattern() {
    let (p5, v5) = tridiagonal(5);
    let (p6, v6) = tridiagonal(6);
    let mut a = LinearSolver::new(p5, vec![false; 5], LinearStrategy::LdltGmres);
    let x = a.solve(&v5, &[1.0; 5]).unwrap();
    assert!(x.iter().all(|v| v.is_finite()));
    let mut b = LinearSolver::new(p6, vec![false; 6], LinearStrategy::LdltGmres);
    b.set_structure(a.structure());
    let e = b.solve(&v6, &[1.0; 6]).unwrap_err().to_string();
    assert!(e.contains("another tangent"), "{e}");
    // the same size and count of entries (13), other entries: the 3–4
    // coupling of the tridiagonal replaced by 0–4
    let other = SymbolicSparseColMat::new_checked(
        5,
        5,
        vec![0usize, 3, 6, 9, 11, 13],
        None,
        vec![0usize, 1, 4, 0, 1, 2, 1, 2, 3, 2, 3, 0, 4],
    );
    assert_eq!(other.row_idx().len(), v5.len());
    let mut c = LinearSolver::new(other, vec![false; 5], LinearStrategy::LdltGmres);
    c.set_structure(a.structure());
    let e = c.solve(&[4.0; 13], &[1.0; 5]).unwrap_err().to_string();
    assert!(e.contains("another tangent"), "{e}");
    assert_eq!(a.structure().analyses(), 1);
}
