//! A sphere-like rigid `[[body]]` in point contact, turned about its own
//! centre (`rotation_deg` about `centre`), through a solve: as a closed
//! STL (an icosphere) and as a volume mesh (a tricubic Lagrange spherical
//! cap). A sphere turned about its centre is the same sphere, so the
//! turned body must press the block as the unturned one — to the faceting
//! (STL) or interpolation (mesh) error, which a turn moves under the
//! contact — and the same turn about another point must not.

use std::path::Path;

use pennate_io::stl::{StlEncoding, Triangle, write_stl};
use pennate_mech::Solver;
use pennate_mesh::Region;
use pennate_project::problem::ProblemFile;

/// Sphere radius and centre (mm): its top at z = 0 at load 0, under the
/// block's corner (the block's x0 and y0 faces are symmetry planes: a
/// quarter of a block on a sphere).
const RADIUS: f64 = 2.0;
const CENTRE: [f64; 3] = [0.0, 0.0, -2.0];

/// The block (1 × 1 × 0.5 mm, 4 × 4 × 2 trilinear), top held, x0/y0 on
/// symmetry planes, indented 0.1 mm by the rigid body `bone` (`master`: its
/// `[[body]]` table, moving up 0.1 mm).
fn problem(master: &str) -> String {
    problem_pressed_by(master, "surface = \"body\"\nmaster_body = \"bone\"")
}

/// The same block, its `[[contact]]` master given by `surface` (the keys
/// after `face`), beside the `[[body]]` tables of `master`.
fn problem_pressed_by(master: &str, surface: &str) -> String {
    format!(
        r#"
[[body]]
name = "block"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 0.5]
elements = [4, 4, 2]
basis = "linear-lagrange"
{master}
[[contact]]
name = "point"
face = "block.z0"
{surface}
# the penalty (penetration p/ε, the same in every variant compared): the
# augmented Lagrangian's updates do not settle on the faceted STL (25
# updates at load 0.89 with a 1e-5 mm tolerance, the point contact sliding
# over facet edges and vertices)
method = "penalty"
penalty = 1.0
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "block.x0"
fix = ["x"]
[[boundary]]
face = "block.y0"
fix = ["y"]
[[boundary]]
face = "block.z1"
fix = ["z"]
[solver]
load_steps = 2
"#
    )
}

/// The pair's force (N) and largest penetration (mm) of `text` in `dir`.
fn solve(text: &str, dir: &Path) -> ([f64; 3], f64) {
    let r = solve_report(text, dir);
    (r.force, r.max_penetration)
}

/// The pair's contact report of `text` solved in `dir`.
fn solve_report(text: &str, dir: &Path) -> pennate_mech::ContactReport {
    let file = ProblemFile::parse(text).unwrap();
    let (built, _) = file.build(dir).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    for pair in built.contacts {
        s.add_contact(pair).unwrap();
    }
    let sol = s.solve(&built.options).unwrap();
    s.contact_report(&sol).swap_remove(0)
}

/// An icosphere: the icosahedron's faces split `levels` times, vertices
/// pushed onto the sphere; midpoints cached by edge so vertices weld
/// exactly; outward (counter-clockwise from outside).
fn icosphere(centre: [f64; 3], radius: f64, levels: usize) -> Vec<Triangle> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let unit = |p: [f64; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        p.map(|c| c / l)
    };
    for p in v.iter_mut() {
        *p = unit(*p);
    }
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: std::collections::HashMap<(usize, usize), usize> = Default::default();
        let mut midpoint = |a: usize, b: usize, v: &mut Vec<[f64; 3]>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (v[a], v[b]);
                v.push(unit([p[0] + q[0], p[1] + q[1], p[2] + q[2]]));
                v.len() - 1
            })
        };
        let mut next = Vec::with_capacity(4 * f.len());
        for [a, b, c] in f {
            let (ab, bc, ca) = (
                midpoint(a, b, &mut v),
                midpoint(b, c, &mut v),
                midpoint(c, a, &mut v),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    let place = |p: [f64; 3]| [0, 1, 2].map(|c| centre[c] + radius * p[c]);
    f.iter()
        .map(|t| [place(v[t[0]]), place(v[t[1]]), place(v[t[2]])])
        .collect()
}

/// A thick spherical cap about the top of the sphere as a tricubic
/// Lagrange volume mesh (8 × 8 × 1 elements): the gnomonic patch (a, b) ∈
/// [−0.5, 0.5]² ↦ direction (a, b, 1)/|(a, b, 1)| (±27° about +z), radii
/// from R − 0.5 to R.
fn cap_mesh() -> Region {
    let map = |p: [f64; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + 1.0).sqrt();
        [
            CENTRE[0] + p[2] * p[0] / l,
            CENTRE[1] + p[2] * p[1] / l,
            CENTRE[2] + p[2] / l,
        ]
    };
    let g = pennate_mesh::generate::lagrange_from_map(
        [8, 8, 1],
        [[-0.5, 0.5], [-0.5, 0.5], [RADIUS - 0.5, RADIUS]],
        &map,
        pennate_mesh::Basis1D::CubicLagrange,
    );
    Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    }
}

/// The turn of the tests: 5° about the oblique axis (0.6, −0.8, 0).
const TURN: &str = "rotation_deg = [3.0, -4.0, 0.0]";

/// An icosphere STL (5 subdivisions, 20 480 triangles, edges ≈ 0.066 mm,
/// so its facets sag ≈ 2.7e-4 mm below the sphere) and a tricubic cap
/// mesh, each turned 5° about an oblique axis through the sphere's centre:
/// the force within the stated tolerance of the unturned body's (STL 1 %,
/// mesh 2e-4; measured 2.3e-3 and 2.9e-5, printed: what the turn moves
/// under the contact), the two within 2 % of each other (measured 4.6e-3),
/// by the penalty (the same ε = 1 MPa/mm everywhere); the same
/// turn about the sphere's top point (0, 0, 0), 2 mm from its centre,
/// carries the sphere 0.17 mm sideways and moves the force by more than
/// 10 %.
#[test]
fn a_sphere_like_body_turned_about_its_centre_presses_as_unturned() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ico = icosphere(CENTRE, RADIUS, 5);
    write_stl(&d.join("ball.stl"), "ball", &ico, StlEncoding::Binary).unwrap();
    pennate_io::ex::write_region(&d.join("cap.exf"), &cap_mesh()).unwrap();
    let bodies = [
        (
            "STL",
            "[[body]]\nname = \"bone\"\nrigid = true\nstl = \"ball.stl\"",
            1e-2,
        ),
        (
            "mesh",
            "[[body]]\nname = \"bone\"\nrigid = true\n[body.mesh]\nfile = \"cap.exf\"",
            2e-4,
        ),
    ];
    let centre = format!("centre = {CENTRE:?}");
    let mut unturned = Vec::new();
    for (what, body, tolerance) in bodies {
        // keys of the [[body]] table go before its [body.mesh] sub-table
        let with = |keys: &str| {
            let keys = format!("motion = [0.0, 0.0, 0.1]\n{keys}");
            match body.split_once("\n[body.mesh]") {
                Some((head, tail)) => format!("{head}\n{keys}\n[body.mesh]{tail}"),
                None => format!("{body}\n{keys}"),
            }
        };
        let (f0, p0) = solve(&problem(&with("")), d);
        let (f1, _) = solve(&problem(&with(&format!("{TURN}\n{centre}"))), d);
        let (f2, _) = solve(
            &problem(&with(&format!("{TURN}\ncentre = [0.0, 0.0, 0.0]"))),
            d,
        );
        let own = (f1[2] - f0[2]).abs() / f0[2];
        let off = (f2[2] - f0[2]).abs() / f0[2];
        eprintln!(
            "{what}: force {:.6e} N, penetration {p0:.3e} mm; turned about its centre {own:.3e}, \
             about its top {off:.3e}",
            f0[2]
        );
        assert!(f0[2] > 1e-4, "{what}: the block is pressed: {f0:?}");
        assert!(own < tolerance, "{what}: {own:e}");
        assert!(off > 0.1, "{what}: {off:e}");
        unturned.push(f0[2]);
    }
    let between = (unturned[0] - unturned[1]).abs() / unturned[1];
    eprintln!("STL against mesh: {between:.3e}");
    assert!(between < 2e-2, "{unturned:?}");
}

/// The tricubic cap's interpolation of the sphere, in the force it gives:
/// the analytic sphere and the cap agree to 4.0e-5 (measured), as the cap
/// turned 5° agrees with itself unturned to 2.9e-5 (the test above): the
/// same tolerance, 2e-4, five times the measured error.
const TOL_CAP: f64 = 2e-4;

/// The analytic rigid sphere of a `[[contact]]` table (`surface =
/// "sphere"`, `centre`, `radius`, `motion`) presses the block as the
/// tricubic cap `[[body]]` of the same sphere does (same block, penalty
/// ε = 1 MPa/mm, 0.1 mm up): the forces agree to TOL_CAP, the cap's
/// interpolation of the sphere (measured below, printed), the block is
/// pressed (force z > 1e-4 N), and the penalty's penetration is the
/// pressure over ε at every slave point: ε·(−gap) is the nominal pressure,
/// the report's Cauchy pressure times the slave face's area stretch, which
/// lies in (1, 1.2) where the squeezed incompressible block spreads
/// sideways (measured 1.050..1.127; force 2.0144e-3 N, penetration
/// 1.59e-2 mm, peak Cauchy pressure 1.41e-2 MPa); an open gap carries none.
#[test]
fn the_analytic_sphere_from_a_problem_file_presses_as_the_meshed_cap() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    pennate_io::ex::write_region(&d.join("cap.exf"), &cap_mesh()).unwrap();
    let cap = solve_report(
        &problem(
            "[[body]]\nname = \"bone\"\nrigid = true\nmotion = [0.0, 0.0, 0.1]\n\
             [body.mesh]\nfile = \"cap.exf\"",
        ),
        d,
    );
    let sphere = solve_report(
        &problem_pressed_by(
            "",
            &format!(
                "surface = \"sphere\"\ncentre = {CENTRE:?}\nradius = {RADIUS:?}\n\
                 motion = [0.0, 0.0, 0.1]"
            ),
        ),
        d,
    );
    let between = (sphere.force[2] - cap.force[2]).abs() / cap.force[2];
    let penalty = 1.0;
    // the penalty law point by point: nominal pressure ε·(−gap) where the
    // gap is shut, none where it is open; the report's pressure is Cauchy
    // (per current area), so ε·(−gap)/pressure is the slave face's area
    // stretch there
    let mut stretch = [f64::INFINITY, 0.0f64];
    for p in &sphere.points {
        if p.gap < 0.0 {
            let s = penalty * -p.gap / p.pressure;
            stretch = [stretch[0].min(s), stretch[1].max(s)];
        } else {
            assert_eq!(
                p.pressure, 0.0,
                "an open gap {} carries {}",
                p.gap, p.pressure
            );
        }
    }
    let peak = sphere.points.iter().map(|p| p.pressure).fold(0.0, f64::max);
    eprintln!(
        "sphere: force {:?} N, penetration {:.4e} mm, peak pressure {peak:.4e} MPa, \
         ε·(−gap)/pressure {:.4}..{:.4}; cap: force {:?} N, penetration {:.4e} mm; \
         sphere against cap {between:.3e}",
        sphere.force,
        sphere.max_penetration,
        stretch[0],
        stretch[1],
        cap.force,
        cap.max_penetration
    );
    assert!(
        sphere.force[2] > 1e-4,
        "the block is pressed: {:?}",
        sphere.force
    );
    assert!(between < TOL_CAP, "sphere against cap {between:e}");
    assert!(
        stretch[0] > 1.0 && stretch[1] < 1.2,
        "area stretch {stretch:?}"
    );
}
