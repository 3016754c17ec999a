//! Hertz line contact: a rigid cylinder indenting an incompressible
//! neo-Hookean block in plane strain, small load. Hertz's closed form for a
//! rigid cylinder of radius R on an elastic half-space (Johnson, *Contact
//! Mechanics*, 1985, §4.2, eqs. 4.43–4.45), with P the load per unit length and
//! E* = E/(1 − ν²) = 4μ for ν = ½:
//!
//!   a = √(4 P R / (π E*)),  p₀ = 2P / (π a) = √(P E* / (π R)).
//!
//! Hertz's relations are symmetric in the two bodies (1/R = 1/R₁ + 1/R₂,
//! 1/E* = Σ (1 − νᵢ²)/Eᵢ), so this is also the elastic cylinder on a rigid
//! plane with the roles of curvature and compliance exchanged. The measured
//! pressure profile is fitted by Hertz's shape p² = p₀² (1 − x²/a²) and its a
//! and p₀ compared with the closed form at the measured load.

mod common;

use common::law;
use pennate_mech::{
    Constraint, ContactMethod, ContactPair, ContactReport, FibreSource, NeoHookean, Problem,
    RigidSurface, Solver, SolverOptions, Target,
};
use pennate_mesh::generate::{BoxBasis, generate_box};

const C1: f64 = 0.01;
const RADIUS: f64 = 100.0;
const WIDTH: f64 = 32.0;
const DEPTH: f64 = 32.0;
const THICKNESS: f64 = 0.5;

/// Node positions along one direction: `fine` equal elements over [0, fine_length],
/// then `coarse` elements growing geometrically to `total`.
fn graded(fine: usize, fine_length: f64, coarse: usize, total: f64) -> Vec<f64> {
    let h = fine_length / fine as f64;
    let rest = total - fine_length;
    // sizes h r, h r², …, h r^coarse summing to `rest`: bisection on r
    let sum = |r: f64| (1..=coarse).map(|k| h * r.powi(k as i32)).sum::<f64>();
    let (mut lo, mut hi) = (1.0, 3.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sum(mid) < rest { lo = mid } else { hi = mid }
    }
    let r = 0.5 * (lo + hi);
    let mut nodes: Vec<f64> = (0..=fine).map(|i| i as f64 * h).collect();
    for k in 1..=coarse {
        let last = *nodes.last().unwrap();
        nodes.push(last + h * r.powi(k as i32));
    }
    *nodes.last_mut().unwrap() = total;
    nodes
}

/// Piecewise-linear interpolation of `nodes` at parameter s ∈ [0, nodes.len() − 1].
fn at(nodes: &[f64], s: f64) -> f64 {
    let i = (s.floor() as usize).min(nodes.len() - 2);
    nodes[i] + (s - i as f64) * (nodes[i + 1] - nodes[i])
}

struct Hertz {
    load: f64,
    a: f64,
    p0: f64,
    a_hertz: f64,
    p0_hertz: f64,
}

/// The indenter as an analytic cylinder.
fn cylinder() -> RigidSurface {
    RigidSurface::Cylinder {
        point: [0.0, DEPTH + RADIUS, 0.0],
        axis: [0.0, 0.0, 1.0],
        radius: RADIUS,
    }
}

fn indent(
    fine: usize,
    basis: BoxBasis,
    method: ContactMethod,
    penalty: f64,
    tolerance: f64,
) -> (Hertz, ContactReport) {
    indent_on(cylinder(), fine, basis, method, penalty, tolerance)
}

fn indent_on(
    indenter: RigidSurface,
    fine: usize,
    basis: BoxBasis,
    method: ContactMethod,
    penalty: f64,
    tolerance: f64,
) -> (Hertz, ContactReport) {
    let indentation = 0.05;
    let (coarse_x, coarse_y) = (fine / 2, fine / 2);
    let xs = graded(fine, 3.0, coarse_x, WIDTH);
    let ys: Vec<f64> = graded(fine, 3.0, coarse_y, DEPTH)
        .into_iter()
        .rev()
        .map(|v| DEPTH - v)
        .collect();
    let counts = [xs.len() - 1, ys.len() - 1, 1];
    let mut g = generate_box([counts[0] as f64, counts[1] as f64, 1.0], counts, basis);
    for node in 0..g.mesh.node_count() {
        let params = g.coordinates.node_parameters(node);
        let v = g.coordinates.values_mut();
        let (dx, dy, dz) = (params[0].0, params[1].0, params[2].0);
        v[dx] = at(&xs, v[dx]);
        v[dy] = at(&ys, v[dy]);
        v[dz] *= THICKNESS;
    }
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: C1 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: common::incompressibility_for(basis),
        constraints: vec![
            Constraint {
                target: Target::Faces(f("x0")),
                displacement: [Some(0.0), None, None],
            },
            Constraint {
                target: Target::Faces(f("y0")),
                displacement: [Some(0.0), Some(0.0), None],
            },
            Constraint {
                target: Target::Faces(f("z0")),
                displacement: [None, None, Some(0.0)],
            },
            Constraint {
                target: Target::Faces(f("z1")),
                displacement: [None, None, Some(0.0)],
            },
        ],
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let mut s = Solver::new(problem).unwrap();
    s.add_contact(ContactPair {
        name: "indenter".into(),
        faces: f("y1"),
        surface: indenter,
        motion: [0.0, -indentation, 0.0],
        penalty,
        method,
        tolerance,
        quadrature: None,
    })
    .unwrap();
    let opts = SolverOptions {
        load_steps: 2,
        ..Default::default()
    };
    let sol = s.solve(&opts).unwrap();
    assert!(sol.cut_reasons.is_empty(), "{:?}", sol.cut_reasons);
    let r = s.contact_report(&sol).remove(0);
    (fit(&r), r)
}

/// Least-squares fit of p² = A − B x² over the points in contact (the outer
/// quarter of the contact left out: the discrete edge), then a = √(A/B), p₀ = √A.
fn fit(r: &ContactReport) -> Hertz {
    let load = 2.0 * r.force[1].abs() / THICKNESS; // both halves, per unit length
    let e_star = 4.0 * 2.0 * C1;
    let a_hertz = (4.0 * load * RADIUS / (std::f64::consts::PI * e_star)).sqrt();
    let p0_hertz = (load * e_star / (std::f64::consts::PI * RADIUS)).sqrt();
    let pts: Vec<(f64, f64)> = r
        .points
        .iter()
        .filter(|p| p.pressure > 0.0 && p.position[0] < 0.75 * a_hertz)
        .map(|p| (p.position[0].powi(2), p.pressure.powi(2)))
        .collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (x, y) in &pts {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    Hertz {
        load,
        a: (intercept / -slope).sqrt(),
        p0: intercept.sqrt(),
        a_hertz,
        p0_hertz,
    }
}

/// Trilinear Q1/P0, the contact zone resolved by 8, 16 then 32 elements over
/// 3 mm (a ≈ 1.75 mm) of a 32 mm block: the half-width and the peak pressure
/// approach Hertz's (measured: a −3.0 %, −0.46 %, +0.40 %; p₀ +1.36 %,
/// +0.32 %, +0.18 %); the finite block (a/D ≈ 0.05), the neo-Hookean
/// nonlinearity (a/R ≈ 0.02) and the fit of the discrete profile leave a few
/// tenths of a percent.
#[test]
fn hertz_line_contact_converges_to_the_closed_form() {
    let errors: Vec<(f64, f64)> = [8, 16, 32]
        .into_iter()
        .map(|fine| {
            let (h, _) = indent(
                fine,
                BoxBasis::LinearLagrange,
                ContactMethod::augmented(),
                10.0,
                1e-6,
            );
            let (ea, ep) = (h.a / h.a_hertz - 1.0, h.p0 / h.p0_hertz - 1.0);
            eprintln!(
                "{fine} elements over 3 mm: P = {:.5} N/mm, a = {:.4} mm (Hertz {:.4}, {:+.2} %), \
                 p0 = {:.3e} MPa (Hertz {:.3e}, {:+.2} %)",
                h.load,
                h.a,
                h.a_hertz,
                100.0 * ea,
                h.p0,
                h.p0_hertz,
                100.0 * ep
            );
            (ea, ep)
        })
        .collect();
    let [e8, e16, e32] = [errors[0], errors[1], errors[2]];
    assert!(
        e32.0.abs() < 0.01 && e32.1.abs() < 0.01,
        "finest mesh: {e32:?}"
    );
    assert!(
        e16.0.abs() < 0.02 && e16.1.abs() < 0.02,
        "middle mesh: {e16:?}"
    );
    // converging: successive changes shrink, the peak pressure's error falls
    assert!(
        (e32.0 - e16.0).abs() < (e16.0 - e8.0).abs(),
        "a: {errors:?}"
    );
    assert!(
        (e32.1 - e16.1).abs() < (e16.1 - e8.1).abs(),
        "p0: {errors:?}"
    );
    assert!(
        e32.1.abs() < e16.1.abs() && e16.1.abs() < e8.1.abs(),
        "p0: {errors:?}"
    );
}

/// The second formulation: the pure penalty converges to the augmented
/// Lagrangian's solution as ε grows, at first order (the penalty's
/// penetration is p/ε): the load and the deformed slave surface (every slave
/// Gauss point's position). Not the pressure point by point: a pressure
/// alternating between neighbouring Gauss points of trilinear faces barely
/// moves the surface, so the augmented form, which closes the gap at every
/// point, leaves that pattern undetermined (measured: 6–12 % of p₀ whatever
/// ε), where the penalty's regularisation fixes it — the known
/// over-constraint of Gauss-point enforcement; the total force is unaffected.
#[test]
fn penalty_converges_to_the_augmented_lagrangian() {
    let (al, al_report) = indent(
        16,
        BoxBasis::LinearLagrange,
        ContactMethod::augmented(),
        10.0,
        1e-8,
    );
    let mut previous: Option<(f64, f64)> = None;
    for penalty in [10.0, 100.0, 1000.0] {
        let (h, report) = indent(
            16,
            BoxBasis::LinearLagrange,
            ContactMethod::Penalty,
            penalty,
            1e-6,
        );
        let d_load = (h.load / al.load - 1.0).abs();
        let d_face = report
            .points
            .iter()
            .zip(&al_report.points)
            .map(|(a, b)| pennate_math::vec3::distance(a.position, b.position))
            .fold(0.0, f64::max)
            / 0.05;
        eprintln!(
            "ε = {penalty} MPa/mm: load {d_load:.2e}, surface {d_face:.2e} of the indentation"
        );
        if let Some((pl, pf)) = previous {
            for (name, ratio) in [("load", pl / d_load), ("surface", pf / d_face)] {
                assert!(
                    ratio > 5.0 && ratio < 15.0,
                    "ε = {penalty}: {name} rate {ratio}"
                );
            }
        }
        previous = Some((d_load, d_face));
    }
    let (d_load, d_face) = previous.unwrap();
    assert!(d_load < 3e-5 && d_face < 3e-5, "{d_load:.2e} {d_face:.2e}");
}

/// The indenter as a rigid mesh: a shell r ∈ [R − 1, R] over the angles
/// θ ∈ [−0.1, 0.4] rad (x from −10 to 39 mm) in `n` cubic Lagrange elements,
/// nodes on the circle, z over [−1, 1.5] mm; its outer faces are the master.
fn meshed_cylinder(n: usize) -> RigidSurface {
    use pennate_mech::{MeshMaster, MeshSurface};
    let mut g = generate_box([1.0, 1.0, 1.0], [n, 1, 1], BoxBasis::CubicLagrange);
    for node in 0..g.mesh.node_count() {
        let p = g.coordinates.node_parameters(node);
        let v = g.coordinates.values_mut();
        let (u, w, t) = (v[p[0].0], v[p[1].0], v[p[2].0]);
        let theta = -0.1 + 0.5 * u;
        let r = RADIUS - (1.0 - w);
        v[p[0].0] = r * theta.sin();
        v[p[1].0] = DEPTH + RADIUS - r * theta.cos();
        v[p[2].0] = -1.0 + 2.5 * t;
    }
    let outer = g.mesh.group("y1").unwrap().faces.clone();
    let surface = MeshSurface::new(&g.mesh, &g.coordinates, &outer).unwrap();
    RigidSurface::Mesh(MeshMaster(std::sync::Arc::new(surface)))
}

/// The same Hertz indentation with the cylinder given as a mesh (50 cubic
/// Lagrange faces around, 0.01 rad = 1 mm each) instead of analytically: the
/// load, half-width and peak pressure agree with the analytic indenter's to
/// 1e-5 relative (measured 1.7e-9, 5.0e-7, 7.8e-8: the faces' interpolation
/// of the circle).
#[test]
fn hertz_with_the_cylinder_as_a_mesh_matches_the_analytic_cylinder() {
    let run = |indenter| {
        indent_on(
            indenter,
            16,
            BoxBasis::LinearLagrange,
            ContactMethod::augmented(),
            10.0,
            1e-6,
        )
        .0
    };
    let (a, m) = (run(cylinder()), run(meshed_cylinder(50)));
    let rel = |x: f64, y: f64| (x / y - 1.0).abs();
    let (dl, da, dp) = (rel(m.load, a.load), rel(m.a, a.a), rel(m.p0, a.p0));
    eprintln!("meshed vs analytic cylinder: load {dl:.2e}, a {da:.2e}, p0 {dp:.2e}");
    assert!(
        dl < 1e-5 && da < 1e-5 && dp < 1e-5,
        "{dl:.2e} {da:.2e} {dp:.2e}"
    );
}
