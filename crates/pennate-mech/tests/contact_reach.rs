//! The reach-limited pattern of a body pair ([`BodyPair::reach`]): a pair
//! that is never in contact adds no nonzeros and changes nothing; a near
//! pair reserves fewer blocks than the full pattern and gives its result; a
//! contact that slides out of the reserved blocks rebuilds the pattern and
//! still gives the full pattern's result.

mod common;

use common::{faces, law};
use pennate_mech::{
    BodyPair, Constraint, ContactMethod, FibreSource, NeoHookean, Problem, Solution, Solver,
    SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};
use pennate_mesh::union::{UnionPart, disjoint_union};

/// A reach that holds every (slave element, master element) block: the
/// pattern of the sessions before the reach.
const FULL: f64 = 1e9;

/// `lower` = [0, 2] × [0, 1] × [0, 1] (`lower` elements) and `upper` of size
/// `upper_size` at (`x0`, 0, 1 + `gap`) (`upper` elements), one mesh.
fn two_blocks(
    lower: [usize; 3],
    upper: [usize; 3],
    upper_size: [f64; 3],
    x0: f64,
    gap: f64,
) -> Generated {
    let basis = BoxBasis::LinearLagrange;
    let a = generate_box([2.0, 1.0, 1.0], lower, basis);
    let mut b = generate_box(upper_size, upper, basis);
    for node in 0..b.mesh.node_count() {
        for (dof, c, label, _) in b.coordinates.node_parameters(node) {
            if label == pennate_mesh::ValueLabel::Value {
                b.coordinates.values_mut()[dof] += [x0, 0.0, 1.0 + gap][c];
            }
        }
    }
    disjoint_union(&[
        UnionPart {
            name: "lower",
            mesh: &a.mesh,
            coordinates: &a.coordinates,
        },
        UnionPart {
            name: "upper",
            mesh: &b.mesh,
            coordinates: &b.coordinates,
        },
    ])
    .unwrap()
    .0
}

/// The lower block held at its bottom, the upper block's top moved by `top`
/// (mm), both on the symmetry plane y = 0; incompressible neo-Hookean, Q1/P0.
fn problem(g: &Generated, top: [f64; 3]) -> Problem {
    let held = [
        ("lower.z0", [Some(0.0); 3]),
        ("lower.y0", [None, Some(0.0), None]),
        ("upper.y0", [None, Some(0.0), None]),
        ("upper.z1", [Some(top[0]), None, Some(top[2])]),
    ];
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: common::incompressibility_for(BoxBasis::LinearLagrange),
        constraints: held
            .iter()
            .map(|(name, d)| Constraint {
                target: Target::Faces(faces(g, name)),
                displacement: *d,
            })
            .collect(),
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    }
}

/// The upper block's bottom (slave) on the lower block's top (master).
fn pair(g: &Generated, method: ContactMethod, reach: Option<f64>) -> BodyPair {
    BodyPair {
        name: "interface".into(),
        slave_body: "upper".into(),
        master_body: "lower".into(),
        slave: faces(g, "upper.z0"),
        master: faces(g, "lower.z1"),
        penalty: 10.0,
        method,
        tolerance: 1e-6,
        quadrature: None,
        reach,
    }
}

/// Solves `g` with `top` and, if given, the pair of `reach`; the solver
/// (for its nonzeros and rebuilds) and the solution.
fn solve(g: &Generated, top: [f64; 3], pair: Option<BodyPair>, steps: usize) -> (Solver, Solution) {
    let mut s = Solver::new(problem(g, top)).unwrap();
    if let Some(p) = pair {
        s.add_body_contact(p).unwrap();
    }
    let opts = SolverOptions {
        load_steps: steps,
        ..Default::default()
    };
    let sol = s.solve(&opts).unwrap();
    (s, sol)
}

/// Largest |x_a − x_b| over the largest displacement |x_a − X|.
fn relative_difference(g: &Generated, a: &Solution, b: &Solution) -> f64 {
    let x0 = g.coordinates.values();
    let diff =
        a.x.iter()
            .zip(&b.x)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
    let scale =
        a.x.iter()
            .zip(x0)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
    diff / scale
}

/// A pair 2 mm apart that never touches (each block stretched by its own
/// supports): with the default reach the pattern has exactly the nonzeros
/// of the problem without the pair, and the solution is that problem's,
/// bit for bit with the penalty, to 1e-12 of the displacement with the
/// augmented Lagrangian (whose inexact first pass takes other iterates).
/// The full pattern of the sessions before held n_s × n_m blocks more.
#[test]
fn a_distant_body_pair_adds_no_nonzeros_and_changes_nothing() {
    let g = two_blocks([8, 4, 1], [4, 4, 1], [1.0, 1.0, 1.0], 0.5, 2.0);
    let top = [0.0, 0.0, 0.2];
    let (plain, a) = solve(&g, top, None, 2);
    for method in [ContactMethod::Penalty, ContactMethod::augmented()] {
        let (with, b) = solve(&g, top, Some(pair(&g, method, None)), 2);
        assert_eq!(with.nonzeros(), plain.nonzeros(), "{method:?}");
        if method == ContactMethod::Penalty {
            assert_eq!(a.x, b.x);
            assert_eq!(a.p, b.p);
            assert_eq!(a.history.len(), b.history.len());
        } else {
            // the Uzawa loop's first Newton pass stops at the relative
            // residual UZAWA_PASS_TOLERANCE and a full pass continues from
            // there: the same equilibrium, not the same iterates
            let rel = relative_difference(&g, &a, &b);
            assert!(rel < 1e-12, "{rel:e}");
        }
        assert_eq!(with.contact_pattern_rebuilds(), 0);
        assert_eq!(with.contact_report(&b)[0].force, [0.0; 3]);
        let mut full = Solver::new(problem(&g, top)).unwrap();
        full.add_body_contact(pair(&g, method, Some(FULL))).unwrap();
        eprintln!(
            "distant pair ({method:?}): nonzeros without the pair {}, reach-limited {}, full {}",
            plain.nonzeros(),
            with.nonzeros(),
            full.nonzeros()
        );
        assert!(full.nonzeros() > plain.nonzeros());
    }
}

/// The upper block (1 × 1 mm, 6 × 6 elements) pressed 0.05 mm onto the
/// middle of the lower one (2 × 1 mm, 8 × 4): the default reach reserves
/// fewer blocks than the full pattern, needs no rebuild, and gives the full
/// pattern's solution to 1e-12 of the displacement with the penalty. With
/// the augmented Lagrangian to 1e-10: its Newton passes stop at residuals
/// (UZAWA_PASS_TOLERANCE, then the solve's tolerance) that the two
/// orderings reach by other iterates, so the states differ within what
/// that tolerance leaves (3.9e-11 measured with the loose passes at 1e-2;
/// 2e-11 at 1e-4).
#[test]
fn a_near_pair_gives_the_full_pattern_s_result_with_fewer_nonzeros() {
    let g = two_blocks([8, 4, 1], [6, 6, 1], [1.0, 1.0, 1.0], 0.5, 0.0);
    let top = [0.0, 0.0, -0.05];
    for (method, bound) in [
        (ContactMethod::Penalty, 1e-12),
        (ContactMethod::augmented(), 1e-10),
    ] {
        let (near, a) = solve(&g, top, Some(pair(&g, method, None)), 2);
        let (full, b) = solve(&g, top, Some(pair(&g, method, Some(FULL))), 2);
        assert_eq!(near.contact_pattern_rebuilds(), 0);
        // the default: the largest face box diagonal, the lower block's 0.25 × 0.25 faces
        assert!((near.body_contact_reach()[0] - 0.125f64.sqrt()).abs() < 1e-9);
        assert!(near.nonzeros() < full.nonzeros());
        let rel = relative_difference(&g, &a, &b);
        eprintln!(
            "near pair ({method:?}): nonzeros reach-limited {} full {}, difference {rel:.2e} of \
             the displacement",
            near.nonzeros(),
            full.nonzeros()
        );
        assert!(rel < bound, "{method:?}: {rel:e}");
        let (fa, fb) = (
            near.contact_report(&a)[0].force,
            full.contact_report(&b)[0].force,
        );
        assert!(fa[2] > 1e-4, "{fa:?}");
        assert!(
            (fa[2] - fb[2]).abs() < 10.0 * bound * fb[2].abs(),
            "{fa:?} {fb:?}"
        );
    }
}

/// The upper block slid 0.6 mm along the lower one while pressed (faces
/// 0.25 mm wide, so its points leave the blocks reserved at the start): the
/// pattern is rebuilt during the solve, and the solution is the full
/// pattern's to 1e-12 of the displacement; a zero reach rebuilds too.
#[test]
fn a_contact_sliding_out_of_its_reach_rebuilds_the_pattern_and_keeps_the_result() {
    let g = two_blocks([8, 4, 1], [4, 4, 1], [0.6, 1.0, 1.0], 0.2, 0.0);
    let top = [0.6, 0.0, -0.05];
    let method = ContactMethod::Penalty;
    let (full, b) = solve(&g, top, Some(pair(&g, method, Some(FULL))), 4);
    assert_eq!(full.contact_pattern_rebuilds(), 0);
    for reach in [None, Some(0.0)] {
        let (s, a) = solve(&g, top, Some(pair(&g, method, reach)), 4);
        let rel = relative_difference(&g, &a, &b);
        eprintln!(
            "sliding pair, reach {reach:?}: {} rebuilds, nonzeros {} (full {}), difference \
             {rel:.2e} of the displacement",
            s.contact_pattern_rebuilds(),
            s.nonzeros(),
            full.nonzeros()
        );
        assert!(s.contact_pattern_rebuilds() >= 1, "{reach:?}");
        assert!(s.nonzeros() < full.nonzeros(), "{reach:?}");
        assert!(rel < 1e-12, "{reach:?}: {rel:e}");
        let (fa, fb) = (
            s.contact_report(&a)[0].force,
            full.contact_report(&b)[0].force,
        );
        assert!((fa[2] - fb[2]).abs() < 1e-12 * fb[2].abs(), "{fa:?} {fb:?}");
    }
}

/// A reach that is not a finite length ≥ 0 is refused naming the pair.
#[test]
fn a_bad_reach_is_refused_naming_the_pair() {
    let g = two_blocks([2, 1, 1], [1, 1, 1], [1.0, 1.0, 1.0], 0.5, 0.0);
    for bad in [f64::NAN, -1.0, f64::INFINITY] {
        let mut s = Solver::new(problem(&g, [0.0; 3])).unwrap();
        let e = s
            .add_body_contact(pair(&g, ContactMethod::Penalty, Some(bad)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("'interface'") && e.contains("reach"), "{e}");
    }
}
