//! Contact between two deformable bodies of one mesh ([`BodyPair`]): the
//! coupled tangent (slave and master dofs) against finite differences, the
//! non-matching contact patch test, and bad pairs refused naming the bodies.

mod common;

use common::law;
use pennate_mech::{
    BodyPair, Constraint, ContactMethod, FibreSource, NeoHookean, Problem, Solution, Solver,
    SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};
use pennate_mesh::union::{UnionPart, disjoint_union};

const C1: f64 = 0.01;

/// Two unit blocks stacked along z: `lower` [0,1]² × [0,1] with `lower`
/// elements, `upper` [0,1]² × [1 + gap, 2 + gap] with `upper` elements, one mesh.
fn two_blocks(lower: [usize; 3], upper: [usize; 3], basis: BoxBasis, gap: f64) -> Generated {
    let a = generate_box([1.0, 1.0, 1.0], lower, basis);
    let mut b = generate_box([1.0, 1.0, 1.0], upper, basis);
    for node in 0..b.mesh.node_count() {
        for (dof, c, label, _) in b.coordinates.node_parameters(node) {
            if c == 2 && label == pennate_mesh::ValueLabel::Value {
                b.coordinates.values_mut()[dof] += 1.0 + gap;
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

fn faces(g: &Generated, name: &str) -> Vec<pennate_mesh::FaceRef> {
    g.mesh.group(name).unwrap().faces.clone()
}

/// The two blocks with `constraints` (group, displacement) as a problem.
fn problem(g: &Generated, basis: BoxBasis, held: &[(&str, [Option<f64>; 3])]) -> Problem {
    Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: C1 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: common::incompressibility_for(basis),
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
fn pair(g: &Generated, penalty: f64, method: ContactMethod, tolerance: f64) -> BodyPair {
    BodyPair {
        name: "interface".into(),
        slave_body: "upper".into(),
        master_body: "lower".into(),
        slave: faces(g, "upper.z0"),
        master: faces(g, "lower.z1"),
        penalty,
        method,
        tolerance,
        quadrature: None,
        reach: None,
    }
}

/// The coupled tangent (slave and master dofs, master curvature and sliding)
/// against central differences of the residual, at a perturbed state where
/// every slave point penetrates the lower block: Lagrange and Hermite.
#[test]
fn two_body_contact_tangent_matches_finite_differences() {
    for basis in [
        BoxBasis::LinearLagrange,
        BoxBasis::QuadraticLagrange,
        BoxBasis::CubicHermite,
    ] {
        let g = two_blocks([2, 2, 1], [3, 2, 1], basis, 0.0);
        let held = [("lower.z0", [Some(0.0); 3])];
        let mut s = Solver::new(problem(&g, basis, &held)).unwrap();
        s.add_body_contact(pair(&g, 0.1, ContactMethod::Penalty, 1e-6))
            .unwrap();
        let upper = g.mesh.group("upper").unwrap().nodes.clone();
        let mut x = s.reference().values().to_vec();
        for (i, v) in x.iter_mut().enumerate() {
            *v += 0.005 * (((i * 37) % 11) as f64 / 10.0 - 0.5);
        }
        for &node in &upper {
            for (dof, c, label, _) in s.reference().node_parameters(node) {
                if c == 2 && label == pennate_mesh::ValueLabel::Value {
                    x[dof] -= 0.03;
                }
            }
        }
        let p: Vec<f64> = (0..s.spaces().n_p).map(|i| 1e-3 * (i % 3) as f64).collect();
        let cols: Vec<usize> = (0..s.unknowns()).collect();
        // h = 1e-4 mm: the closest-point Newton stops at ~1e-12 mm, so the
        // differences' error grows as 1e-12/h below it (2e-6 at h = 1e-6,
        // 1.2e-8 at 1e-4 on the trilinear blocks)
        let err = s.tangent_error(&x, &p, 1.0, &cols, 1e-4);
        eprintln!("{basis:?}: tangent error {err:.3e}");
        assert!(err < 1e-6, "{basis:?}: tangent error {err:.3e}");
        let sol = s.state_at(x, p, s.ramp_level(1.0)).unwrap();
        let r = &s.contact_report(&sol)[0];
        assert!(
            r.force[2] > 0.0 && r.points.iter().all(|q| q.gap < 0.0),
            "{basis:?}: contact not active everywhere"
        );
    }
}

/// The patch test's solve: the upper block (`upper` elements) pressed `depth`
/// mm onto the lower block (`lower`) by its top face; both on symmetry planes.
fn patch(
    lower: [usize; 3],
    upper: [usize; 3],
    depth: f64,
    two_pass: bool,
) -> (Generated, Solver, Solution) {
    let basis = BoxBasis::LinearLagrange;
    let g = two_blocks(lower, upper, basis, 0.0);
    let held = [
        ("lower.z0", [None, None, Some(0.0)]),
        ("lower.x0", [Some(0.0), None, None]),
        ("lower.y0", [None, Some(0.0), None]),
        ("upper.x0", [Some(0.0), None, None]),
        ("upper.y0", [None, Some(0.0), None]),
        ("upper.z1", [None, None, Some(-depth)]),
    ];
    let mut s = Solver::new(problem(&g, basis, &held)).unwrap();
    let first = pair(&g, 10.0, ContactMethod::augmented(), 1e-9);
    if two_pass {
        s.add_body_contact(first.reversed()).unwrap();
    }
    s.add_body_contact(first).unwrap();
    let opts = SolverOptions {
        load_steps: 2,
        ..Default::default()
    };
    let sol = s.solve(&opts).unwrap();
    (g, s, sol)
}

/// The `contact_pressure` field's values at the corners of pair `k`'s slave faces.
fn nodal_pressures(s: &Solver, sol: &Solution, k: usize) -> Vec<f64> {
    let fields = s.contact_fields(sol).unwrap();
    let pressure = &fields[1];
    let mut out = Vec::new();
    for f in &s.contact_report(sol)[k].points {
        for c in (0..8).filter(|c| (c >> f.face.axis()) & 1 == f.face.side()) {
            let xi = [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64];
            out.push(pressure.evaluate(f.face.element, &xi, 0).unwrap().value[k]);
        }
    }
    out
}

/// Non-matching contact patch test: the stack of two unit blocks
/// (incompressible neo-Hookean) shortened by 0.1 mm, 3 × 3 elements against
/// 2 × 2 at the interface. The exact solution is uniform: both blocks at
/// λ = 0.95, Cauchy pressure μ(λ⁻² − λ)λ, force μ(λ⁻² − λ) per mm².
/// Gauss-point-to-segment with the augmented Lagrangian, the finer side as
/// slave (one pass), or both passes: every node within 1e-8 mm of the
/// uniform state, force to the gap tolerance (1e-7), reactions balanced to
/// 1e-12 N, nodal contact pressure (the
/// lumped projection) to the gap tolerance. The Gauss-point pressures
/// themselves are not unique (more contact points than the master surface
/// has independent dofs) and spread by tens of per cent. One pass with the
/// coarser side as slave fails: the master nodes between the slave points
/// move (1e-4 … 1e-3 mm off the uniform state).
#[test]
fn non_matching_patch_test_passes_a_uniform_pressure() {
    let depth = 0.1;
    let lambda: f64 = 1.0 - depth / 2.0;
    let mu = 2.0 * C1;
    let exact_cauchy = mu * (lambda.powi(-2) - lambda) * lambda;
    let exact_force = mu * (lambda.powi(-2) - lambda);
    let (fine, coarse) = ([3, 3, 1], [2, 2, 1]);
    for (lower, upper, two_pass) in [(coarse, fine, false), (fine, coarse, true)] {
        let (g, s, sol) = patch(lower, upper, depth, two_pass);
        let reports = s.contact_report(&sol);
        let force: f64 = reports.iter().map(|r| r.force[2]).sum();
        let top = common::reaction(&g, &sol, "upper.z1", 2);
        let bottom = common::reaction(&g, &sol, "lower.z0", 2);
        let case = format!("{upper:?} on {lower:?}, two-pass {two_pass}");
        assert!(
            (top + bottom).abs() < 1e-12,
            "{case}: top {top} bottom {bottom}"
        );
        // the second pass's force is on the lower body: opposite sign
        let upper_force = if two_pass {
            reports[1].force[2] - reports[0].force[2]
        } else {
            force
        };
        assert!(
            (upper_force + top).abs() < 1e-12,
            "{case}: contact {upper_force} top {top}"
        );
        // a gap of 1e-9 mm in 0.05 mm of shortening per block: 2e-8 of the force
        assert!(
            (upper_force / exact_force - 1.0).abs() < 1e-7,
            "{case}: {upper_force}"
        );
        let off = uniform_error(&g, &sol, lambda);
        assert!(off < 1e-8, "{case}: {off:.3e} mm off the uniform state");
        let mut worst: f64 = 0.0;
        for k in 0..reports.len() {
            assert!(
                reports[k].max_penetration < 1e-8,
                "{case}: {:?}",
                reports[k]
            );
            let nodal = nodal_pressures(&s, &sol, k);
            // a pass's share of the interface pressure need not be uniform
            if !two_pass {
                worst = nodal
                    .iter()
                    .map(|p| (p / exact_cauchy - 1.0).abs())
                    .fold(worst, f64::max);
            }
        }
        // the gap tolerance (1e-9 mm) bounds the pressure's error by
        // ε·tol/p = 10·1e-9/3.2e-3 = 3.2e-6 relative
        assert!(worst < 3.2e-6, "{case}: nodal pressure off by {worst:.3e}");
        let (lo, hi) = reports[0]
            .points
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
                (lo.min(p.pressure), hi.max(p.pressure))
            });
        eprintln!(
            "{case}: {} Newton iterations, {} cuts, off uniform {off:.2e} mm, nodal pressure \
             {worst:.2e}, Gauss-point pressures {:.3}..{:.3} of exact",
            sol.history.len(),
            sol.cuts,
            lo / exact_cauchy,
            hi / exact_cauchy
        );
    }
    // one pass, the coarser side as slave: not passed
    let (g, _, sol) = patch(fine, coarse, depth, false);
    let off = uniform_error(&g, &sol, lambda);
    eprintln!("{coarse:?} on {fine:?}, one pass: off uniform {off:.2e} mm");
    assert!(
        off > 1e-4,
        "the coarse-slave single pass now passes ({off:.3e} mm): update the notes"
    );
}

/// Matching faces (2 × 2 on 2 × 2): Gauss-point-to-segment passes the patch
/// test exactly — uniform pressure and the closed-form force to round-off.
#[test]
fn matching_patch_test_is_exact() {
    let depth = 0.1;
    let lambda: f64 = 1.0 - depth / 2.0;
    let mu = 2.0 * C1;
    let (_, s, sol) = patch([2, 2, 1], [2, 2, 1], depth, false);
    let r = &s.contact_report(&sol)[0];
    let exact_cauchy = mu * (lambda.powi(-2) - lambda) * lambda;
    for q in &r.points {
        assert!(
            (q.pressure / exact_cauchy - 1.0).abs() < 1e-7,
            "pressure {} vs {exact_cauchy}",
            q.pressure
        );
    }
    assert!((r.force[2] / (mu * (lambda.powi(-2) - lambda)) - 1.0).abs() < 1e-7);
}

/// Bad body pairs are refused before the solve, naming the pair and the bodies.
#[test]
fn bad_body_pairs_are_refused() {
    let basis = BoxBasis::LinearLagrange;
    let held = [("lower.z0", [Some(0.0); 3]), ("upper.z1", [Some(0.0); 3])];
    // the upper block 0.05 mm into the lower one
    let g = two_blocks([1, 1, 1], [1, 1, 1], basis, -0.05);
    let mut s = Solver::new(problem(&g, basis, &held)).unwrap();
    let e = s
        .add_body_contact(pair(&g, 1.0, ContactMethod::augmented(), 1e-3))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'interface'") && e.contains("body 'upper' overlaps body 'lower' by 5.0000e-2"),
        "{e}"
    );
    let g = two_blocks([1, 1, 1], [1, 1, 1], basis, 0.0);
    let mut s = Solver::new(problem(&g, basis, &held)).unwrap();
    let mut p = pair(&g, 1.0, ContactMethod::augmented(), 1e-3);
    p.slave.clear();
    let e = s.add_body_contact(p).unwrap_err().to_string();
    assert!(
        e.contains("slave face group of body 'upper' has no faces"),
        "{e}"
    );
    let mut p = pair(&g, 1.0, ContactMethod::augmented(), 1e-3);
    p.master = faces(&g, "upper.z1");
    let e = s.add_body_contact(p).unwrap_err().to_string();
    assert!(e.contains("share an element"), "{e}");
    let mut p = pair(&g, 1.0, ContactMethod::augmented(), 1e-3);
    p.penalty = f64::NAN;
    let e = s.add_body_contact(p).unwrap_err().to_string();
    assert!(e.contains("penalty"), "{e}");
    s.add_body_contact(pair(&g, 1.0, ContactMethod::augmented(), 1e-3))
        .unwrap();
    let sol = s.solve(&Default::default()).unwrap();
    assert_eq!(s.contact_report(&sol).len(), 1);
}

/// Largest distance (mm) of a node from the uniform state at stretch λ.
fn uniform_error(g: &Generated, sol: &Solution, lambda: f64) -> f64 {
    let lateral = lambda.powf(-0.5);
    let mut worst: f64 = 0.0;
    for node in 0..g.mesh.node_count() {
        let p = g.coordinates.node_parameters(node);
        let x0 = [0, 1, 2].map(|c| g.coordinates.values()[p[c].0]);
        let want = [x0[0] * lateral, x0[1] * lateral, x0[2] * lambda];
        for c in 0..3 {
            worst = worst.max((sol.x[p[c].0] - want[c]).abs());
        }
    }
    worst
}
