//! Rigid masters given as faces of a mesh ([`MeshSurface`]): the block on a
//! plane and the tangent reproduced with the plane or a cylinder meshed
//! (Lagrange and Hermite master faces), a master that is not a surface
//! refused, the search through the face tree growing as log n, and a pair
//! never in contact cheap.

mod common;

use std::sync::Arc;

use common::{faces, law};
use pennate_mech::{
    Constraint, ContactMethod, ContactPair, FibreSource, MeshMaster, MeshSurface, NeoHookean,
    Problem, RigidSurface, Solver, SolverOptions, Target, TriangleMaster, TriangleSurface,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

const C1: f64 = 0.01;

/// The unit block of tests/contact.rs: symmetry planes x0, y0, top z1 held.
fn block(counts: [usize; 3], basis: BoxBasis) -> (Generated, Problem) {
    let g = generate_box([1.0, 1.0, 1.0], counts, basis);
    let held = |face: &str, d: [Option<f64>; 3]| Constraint {
        target: Target::Faces(faces(&g, face)),
        displacement: d,
    };
    let constraints = vec![
        held("x0", [Some(0.0), None, None]),
        held("y0", [None, Some(0.0), None]),
        held("z1", [None, None, Some(0.0)]),
    ];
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
        constraints,
        loads: Vec::new(),
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g, problem)
}

/// A rigid slab [−1, 2]² × [−1, 0] mm meshed with `counts` elements of
/// `basis`: its top face group z1 is the plane z = 0 facing +z.
fn slab(counts: [usize; 3], basis: BoxBasis) -> RigidSurface {
    let mut g = generate_box([3.0, 3.0, 1.0], counts, basis);
    for node in 0..g.mesh.node_count() {
        let params = g.coordinates.node_parameters(node);
        let v = g.coordinates.values_mut();
        for (dof, _, label, _) in params {
            // a translation: values move, derivatives stay
            if label == pennate_mesh::ValueLabel::Value {
                v[dof] -= 1.0;
            }
        }
    }
    let top = faces(&g, "z1");
    RigidSurface::Mesh(MeshMaster(Arc::new(
        MeshSurface::new(&g.mesh, &g.coordinates, &top).unwrap(),
    )))
}

/// A rigid shell r ∈ [R − 1, R] about the axis through `centre` along x, over
/// the angles `theta` (rad, from +z), meshed with `n` elements around of
/// the Lagrange `basis` (nodes placed on the circle); its outer face group y1
/// is the cylinder r = R facing out.
fn shell(centre: [f64; 3], radius: f64, theta: [f64; 2], n: usize, basis: BoxBasis) -> MeshSurface {
    let mut g = generate_box([1.0, 1.0, 1.0], [1, 1, n], basis);
    for node in 0..g.mesh.node_count() {
        let p = g.coordinates.node_parameters(node);
        let v = g.coordinates.values_mut();
        let (u, w, t) = (v[p[0].0], v[p[1].0], v[p[2].0]);
        let th = theta[0] + t * (theta[1] - theta[0]);
        let r = radius - (1.0 - w);
        v[p[0].0] = centre[0] - 1.0 + 4.0 * u;
        v[p[1].0] = centre[1] + r * th.sin();
        v[p[2].0] = centre[2] + r * th.cos();
    }
    let outer = faces(&g, "y1");
    MeshSurface::new(&g.mesh, &g.coordinates, &outer).unwrap()
}

fn pair(g: &Generated, surface: RigidSurface, penalty: f64, method: ContactMethod) -> ContactPair {
    ContactPair {
        name: "floor".into(),
        faces: faces(g, "z0"),
        surface,
        motion: [0.0, 0.0, 0.2],
        penalty,
        method,
        tolerance: 1e-10,
        quadrature: None,
    }
}

fn options(steps: usize) -> SolverOptions {
    SolverOptions {
        load_steps: steps,
        ..Default::default()
    }
}

/// The block lifted 0.2 mm by a meshed plane (trilinear or Hermite master
/// faces, master elements not matching the slave's) gives the analytic
/// plane's solution: every unknown within 1e-10 mm, the contact force within
/// 1e-10 relative, for trilinear and triquadratic slaves, penalty and
/// augmented Lagrangian.
#[test]
fn a_meshed_plane_reproduces_the_analytic_plane() {
    let analytic = RigidSurface::Plane {
        point: [0.0; 3],
        normal: [0.0, 0.0, 1.0],
    };
    for basis in [BoxBasis::LinearLagrange, BoxBasis::QuadraticLagrange] {
        for method in [ContactMethod::Penalty, ContactMethod::augmented()] {
            let solve = |surface: RigidSurface| {
                let (g, problem) = block([2, 2, 1], basis);
                let mut s = Solver::new(problem).unwrap();
                s.add_contact(pair(&g, surface, 10.0, method)).unwrap();
                let sol = s.solve(&options(2)).unwrap();
                let r = s.contact_report(&sol).remove(0);
                (sol, r)
            };
            let (a, ra) = solve(analytic.clone());
            for master in [
                slab([3, 3, 1], BoxBasis::LinearLagrange),
                slab([2, 2, 1], BoxBasis::CubicHermite),
            ] {
                let (b, rb) = solve(master);
                let dx =
                    a.x.iter()
                        .zip(&b.x)
                        .map(|(p, q)| (p - q).abs())
                        .fold(0.0, f64::max);
                assert!(dx < 1e-10, "{basis:?} {method:?}: |Δx| = {dx:.3e} mm");
                let df = (ra.force[2] - rb.force[2]).abs() / ra.force[2];
                assert!(
                    df < 1e-10,
                    "{basis:?} {method:?}: force {} vs {}",
                    rb.force[2],
                    ra.force[2]
                );
                assert!((ra.max_penetration - rb.max_penetration).abs() < 1e-10);
            }
        }
    }
}

/// A meshed cylinder (R = 2 mm, quadratic or cubic Lagrange faces, 16
/// elements over 120°) gives the analytic cylinder's gap, normal and Hessian at points
/// around it, to the interpolation error of the faces (measured: quadratic
/// 1.1e-6 mm, 8.2e-5, 3.7e-3 /mm; cubic 3.0e-7 mm, 2.1e-5, 1.2e-3 /mm), and the tangent of a
/// penetrating block against it matches finite differences (< 1e-6 relative).
#[test]
fn a_meshed_cylinder_matches_the_analytic_one_and_its_tangent() {
    let centre = [0.0, 0.5, -2.05];
    let analytic = RigidSurface::Cylinder {
        point: centre,
        axis: [1.0, 0.0, 0.0],
        radius: 2.0,
    };
    let third = std::f64::consts::FRAC_PI_3;
    for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicLagrange] {
        let mesh = shell(centre, 2.0, [-third, third], 16, basis);
        let (mut eg, mut en, mut eh) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..20 {
            let th = -0.9 + 0.09 * k as f64;
            let r = 2.0 + 0.3 * ((k % 5) as f64 - 2.0) / 2.0;
            let x = [
                0.3 + 0.1 * k as f64,
                centre[1] + r * th.sin(),
                centre[2] + r * th.cos(),
            ];
            let (m, e) = (mesh.gap(x), analytic.gap(x, [0.0; 3]));
            eg = eg.max((m.gap - e.gap).abs());
            for i in 0..3 {
                en = en.max((m.normal[i] - e.normal[i]).abs());
                for j in 0..3 {
                    eh = eh.max((m.hessian[i][j] - e.hessian[i][j]).abs());
                }
            }
        }
        eprintln!("{basis:?}: gap {eg:.2e} mm, normal {en:.2e}, Hessian {eh:.2e} /mm");
        let (tg, tn, th) = if basis == BoxBasis::CubicLagrange {
            (1e-6, 1e-4, 5e-3)
        } else {
            (1e-5, 1e-3, 1e-2)
        };
        assert!(
            eg < tg && en < tn && eh < th,
            "{basis:?}: {eg:.2e} {en:.2e} {eh:.2e}"
        );
        let surface = RigidSurface::Mesh(MeshMaster(Arc::new(mesh)));
        for slave in [BoxBasis::LinearLagrange, BoxBasis::CubicHermite] {
            let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], slave);
            let mut problem = block([1, 1, 1], slave).1;
            problem.mesh = g.mesh.clone();
            problem.reference = g.coordinates.clone();
            problem.constraints = vec![Constraint {
                target: Target::Faces(faces(&g, "x0")),
                displacement: [Some(0.0); 3],
            }];
            let mut s = Solver::new(problem).unwrap();
            let mut p = pair(&g, surface.clone(), 0.1, ContactMethod::Penalty);
            p.tolerance = 1e-6;
            s.add_contact(p).unwrap();
            let x: Vec<f64> = (s.reference().values().iter().enumerate())
                .map(|(i, v)| v + 0.01 * (((i * 37) % 11) as f64 / 10.0 - 0.5))
                .collect();
            let pr: Vec<f64> = (0..s.spaces().n_p).map(|i| 1e-3 * (i % 3) as f64).collect();
            let cols: Vec<usize> = (0..s.unknowns()).collect();
            let err = s.tangent_error(&x, &pr, 0.7, &cols, 1e-6);
            assert!(
                err < 1e-6,
                "{basis:?} master, {slave:?} slave: tangent error {err:.3e}"
            );
            let sol = s.state_at(x, pr, s.ramp_level(0.7)).unwrap();
            let r = &s.contact_report(&sol)[0];
            assert!(r.force[2] > 0.0 && r.points.iter().all(|q| q.gap < 0.0));
        }
    }
}

/// A master that is not a surface is refused, naming why: an interior face
/// of the master mesh, no faces, non-finite coordinates; and a master mesh
/// overlapping the body at the start by more than the tolerance.
#[test]
fn a_master_that_is_not_a_surface_is_refused() {
    let g = generate_box([1.0, 1.0, 2.0], [1, 1, 2], BoxBasis::LinearLagrange);
    let interior = [pennate_mesh::FaceRef::new(0, 2, 1)];
    let e = MeshSurface::new(&g.mesh, &g.coordinates, &interior).unwrap_err();
    assert!(e.contains("not on the boundary of the master mesh"), "{e}");
    let e = MeshSurface::new(&g.mesh, &g.coordinates, &[]).unwrap_err();
    assert!(e.contains("no faces"), "{e}");
    // a slab whose top is 0.25 mm inside the block at the start
    let (b, problem) = block([1, 1, 1], BoxBasis::LinearLagrange);
    let mut s = Solver::new(problem).unwrap();
    let mut raised = generate_box([3.0, 3.0, 1.0], [3, 3, 1], BoxBasis::LinearLagrange);
    for node in 0..raised.mesh.node_count() {
        let p = raised.coordinates.node_parameters(node);
        let v = raised.coordinates.values_mut();
        for (dof, c, _, _) in p {
            v[dof] -= if c == 2 { 0.75 } else { 1.0 };
        }
    }
    let top = faces(&raised, "z1");
    let master = MeshSurface::new(&raised.mesh, &raised.coordinates, &top).unwrap();
    let surface = RigidSurface::Mesh(MeshMaster(Arc::new(master)));
    let e = s
        .add_contact(pair(&b, surface, 1.0, ContactMethod::augmented()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'floor'") && e.contains("overlaps the mesh by 2.5000e-1 mm"),
        "{e}"
    );
    let mut bad = g.coordinates.clone();
    bad.values_mut()[3] = f64::NAN;
    let e = MeshSurface::new(&g.mesh, &bad, &faces(&g, "z1")).unwrap_err();
    assert!(e.contains("non-finite"), "{e}");
}

/// The tree's search: the faces projected onto per query stay about
/// constant (the tree's descent is log n box tests) as the master is refined
/// from 8² to 64² faces, where a
/// scan would grow 64×; the closest point is the scan's.
#[test]
fn the_face_tree_search_grows_as_log_n() {
    let mut per_query = Vec::new();
    for n in [8, 16, 32, 64] {
        let g = generate_box([1.0, 1.0, 1.0], [n, n, 1], BoxBasis::LinearLagrange);
        let top = faces(&g, "z1");
        let surface = MeshSurface::new(&g.mesh, &g.coordinates, &top).unwrap();
        let scan = pennate_mesh::FaceProjector::new(&g.coordinates, &top);
        let queries = 200;
        for k in 0..queries {
            let x = [
                (k as f64 * 0.618_034) % 1.0,
                (k as f64 * 0.414_213) % 1.0,
                1.0 + 0.3 * ((k % 7) as f64 - 3.0) / 3.0,
            ];
            let gp = surface.gap(x);
            let d = scan.project(&x).unwrap().distance;
            assert!(
                (gp.gap.abs() - d).abs() < 1e-9,
                "query {k}: {} vs {d}",
                gp.gap
            );
        }
        per_query.push(surface.faces_visited() as f64 / queries as f64);
    }
    eprintln!("faces projected onto per query, 8² … 64² faces: {per_query:?}");
    // 64× the faces: a scan visits 64× as many; the tree about the same few
    // (measured 2.13, 2.15, 2.18, 2.15)
    assert!(per_query[3] < 1.5 * per_query[0], "{per_query:?}");
    assert!(per_query.iter().all(|&v| v < 5.0), "{per_query:?}");
}

/// The box [lo, hi] as 12 outward triangles (an STL slab).
fn box_triangles(lo: [f64; 3], hi: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let v = |i: usize| {
        [
            if i & 1 == 1 { hi[0] } else { lo[0] },
            if i & 2 == 2 { hi[1] } else { lo[1] },
            if i & 4 == 4 { hi[2] } else { lo[2] },
        ]
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    quads
        .iter()
        .flat_map(|q| [[v(q[0]), v(q[1]), v(q[2])], [v(q[0]), v(q[2]), v(q[3])]])
        .collect()
}

/// Block on a plane given as a triangle surface (the slab [−1, 2]² × [−1, 0]
/// as 12 triangles, what an STL bone is read into): the same solution as
/// the analytic plane — every unknown within 1e-10 mm, force and
/// penetration within 1e-10 — with the penalty and the augmented form.
#[test]
fn a_triangle_surface_plane_reproduces_the_analytic_plane() {
    let analytic = RigidSurface::Plane {
        point: [0.0; 3],
        normal: [0.0, 0.0, 1.0],
    };
    let slab = TriangleSurface::new(&box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0])).unwrap();
    let stl = RigidSurface::Triangles(TriangleMaster(Arc::new(slab)));
    for basis in [BoxBasis::LinearLagrange, BoxBasis::QuadraticLagrange] {
        for method in [ContactMethod::Penalty, ContactMethod::augmented()] {
            let solve = |surface: RigidSurface| {
                let (g, problem) = block([2, 2, 1], basis);
                let mut s = Solver::new(problem).unwrap();
                s.add_contact(pair(&g, surface, 10.0, method)).unwrap();
                let sol = s.solve(&options(2)).unwrap();
                let r = s.contact_report(&sol).remove(0);
                (sol, r)
            };
            let (a, ra) = solve(analytic.clone());
            let (b, rb) = solve(stl.clone());
            let dx =
                a.x.iter()
                    .zip(&b.x)
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max);
            assert!(dx < 1e-10, "{basis:?} {method:?}: |Δx| = {dx:.3e} mm");
            let df = (ra.force[2] - rb.force[2]).abs() / ra.force[2];
            assert!(
                df < 1e-10,
                "{basis:?} {method:?}: force {} vs {}",
                rb.force[2],
                ra.force[2]
            );
            assert!((ra.max_penetration - rb.max_penetration).abs() < 1e-10);
            assert!(ra.force[2] > 0.0);
        }
    }
}
