//! A rigid `[[body]]` turned with the load (`rotation_deg` about `centre`,
//! before the translation `motion`): a slab turned 90° about its own normal
//! axis (a symmetry of the slab) presses the block exactly as the unturned
//! slab, as an STL and as a mesh; the moved STL vertices and the moved
//! (tricubic Hermite) mesh geometry are the closed-form rotation; bad
//! rotations are refused naming the key and the body.

use std::path::Path;

use pennate_io::stl::{StlEncoding, write_stl};
use pennate_mech::Solver;
use pennate_project::problem::ProblemFile;

#[path = "common/shapes.rs"]
mod shapes;
use shapes::box_triangles;

/// The unit block (2 × 2 × 1 trilinear) on symmetry planes, its top held,
/// lifted by the rigid body of `master` (a `[[body]]` and its pair).
fn block(master: &str) -> String {
    format!(
        r#"
[[body]]
name = "block"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 2, 1]
basis = "linear-lagrange"
{master}
[[contact]]
name = "floor"
face = "block.z0"
surface = "body"
master_body = "slab"
penalty = 1.0
tolerance = 1e-9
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

/// The slab [−1, 2]² × [−1, 0] as an STL body lifted 0.2 mm, with `extra` keys.
fn stl_slab(extra: &str) -> String {
    format!(
        "[[body]]\nname = \"slab\"\nrigid = true\nstl = \"slab.stl\"\nmotion = [0.0, 0.0, 0.2]\n{extra}\n"
    )
}

/// The same slab as a rigid volume mesh (3 × 3 × 1 trilinear box).
fn mesh_slab(extra: &str) -> String {
    format!(
        "[[body]]\nname = \"slab\"\nrigid = true\noffset = [-1.0, -1.0, -1.0]\nmotion = [0.0, 0.0, 0.2]\n{extra}\n\
         [body.mesh]\ngenerator = \"box\"\nsize = [3.0, 3.0, 1.0]\nelements = [3, 3, 1]\nbasis = \"linear-lagrange\"\n"
    )
}

fn slab_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let slab = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    write_stl(
        &dir.path().join("slab.stl"),
        "slab",
        &slab,
        StlEncoding::Ascii,
    )
    .unwrap();
    dir
}

/// Solves `text`: unknowns and the pair's force (N).
fn solve(text: &str, dir: &Path) -> (Vec<f64>, [f64; 3]) {
    let file = ProblemFile::parse(text).unwrap();
    let (built, _) = file.build(dir).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    for pair in built.contacts {
        s.add_contact(pair).unwrap();
    }
    let sol = s.solve(&built.options).unwrap();
    let force = s.contact_report(&sol)[0].force;
    (sol.x, force)
}

/// 90° about the slab's vertical axis through its centre maps the slab onto
/// itself (at every load the turned square still holds the block's
/// footprint): the block is lifted as by the unturned slab — every unknown
/// within 1e-12 mm, the force within 1e-12 relative, and the exact force
/// 2c₁(λ⁻² − λ) at λ = 0.8 to 1e-7 — through the rotated gap, normal and
/// Hessian (not the translation-only path).
#[test]
fn a_slab_turned_90_degrees_about_its_normal_lifts_the_block_as_unturned() {
    let dir = slab_dir();
    let turn = "rotation_deg = [0.0, 0.0, 90.0]\ncentre = [0.5, 0.5, -0.5]";
    let exact = 2.0 * 0.01 * (0.8f64.powi(-2) - 0.8);
    for slab in [stl_slab as fn(&str) -> String, mesh_slab] {
        let (x0, f0) = solve(&block(&slab("")), dir.path());
        let (x1, f1) = solve(&block(&slab(turn)), dir.path());
        let off = x0
            .iter()
            .zip(&x1)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-12, "{off:e}");
        assert!((f1[2] - f0[2]).abs() < 1e-12 * f0[2], "{f0:?} {f1:?}");
        assert!((f1[2] - exact).abs() < 1e-7 * exact, "{f1:?}");
    }
}

/// R p for the rotation of `deg` degrees about the y axis.
fn about_y(deg: f64, p: [f64; 3]) -> [f64; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]]
}

/// c + R(θL)(p − c) + L t, written out for a rotation about y.
fn placed(p: [f64; 3], centre: [f64; 3], deg: f64, motion: [f64; 3], load: f64) -> [f64; 3] {
    let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
    let r = about_y(deg * load, d);
    [0, 1, 2].map(|i| centre[i] + r[i] + load * motion[i])
}

/// A body turned 90° about y (and translated): its moved STL vertices, and
/// its moved tricubic Hermite mesh evaluated inside the elements, are the
/// closed-form c + R(θL)(p − c) + L t at loads 1 and 0.5, to 1e-12 mm
/// (the Hermite derivative parameters turned as vectors, so the whole
/// interpolated geometry turns, not only the nodes).
#[test]
fn a_turned_body_s_moved_geometry_is_the_closed_form_rotation() {
    let dir = slab_dir();
    let (centre, motion) = ([0.5, 0.5, -0.5], [0.0, 0.0, 0.2]);
    let turn = "rotation_deg = [0.0, 90.0, 0.0]\ncentre = [0.5, 0.5, -0.5]";
    let file = ProblemFile::parse(&block(&stl_slab(turn))).unwrap();
    let (built, _) = file.build(dir.path()).unwrap();
    let body = &built.rigid_bodies[0];
    let reference = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    for load in [1.0, 0.5] {
        let moved = body.moved_triangles(load).unwrap();
        for (a, b) in moved.iter().zip(&reference) {
            for (v, p) in a.iter().zip(b) {
                let want = placed(*p, centre, 90.0, motion, load);
                assert!(
                    (0..3).all(|i| (v[i] - want[i]).abs() < 1e-12),
                    "{v:?} {want:?}"
                );
            }
        }
    }
    let hermite = mesh_slab(turn).replace("linear-lagrange", "cubic-hermite");
    let file = ProblemFile::parse(&block(&hermite)).unwrap();
    let (built, _) = file.build(dir.path()).unwrap();
    let body = &built.rigid_bodies[0];
    let rest = body.moved_region(0.0).unwrap();
    for load in [1.0, 0.5] {
        let moved = body.moved_region(load).unwrap();
        let (g0, g1) = (&rest.fields[0], &moved.fields[0]);
        for e in 0..moved.mesh.element_count() {
            for xi in [[0.3, 0.7, 0.2], [0.5, 0.5, 0.5], [1.0, 0.0, 0.9]] {
                let p = g0.evaluate(e, &xi, 0).unwrap().value;
                let v = g1.evaluate(e, &xi, 0).unwrap().value;
                let want = placed([p[0], p[1], p[2]], centre, 90.0, motion, load);
                assert!(
                    (0..3).all(|i| (v[i] - want[i]).abs() < 1e-12),
                    "{v:?} {want:?}"
                );
            }
        }
    }
}

/// `text` is refused before the solve with a message holding every `words`.
fn refused(text: &str, dir: &Path, words: &[&str]) {
    let err = match ProblemFile::parse(text).and_then(|f| f.build(dir)) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => format!("{e:#}"),
    };
    for w in words {
        assert!(err.contains(w), "'{w}' not in: {err}");
    }
}

#[test]
fn bad_rotations_are_refused_naming_the_key_and_the_body() {
    let dir = slab_dir();
    let d = dir.path();
    refused(
        &block(&stl_slab("rotation_deg = [0.0, 0.0, 90.0]")),
        d,
        &["body[1].centre", "'slab'", "missing"],
    );
    refused(
        &block(&stl_slab("centre = [0.0, 0.0, 0.0]")),
        d,
        &["body[1].centre", "'slab'", "rotation_deg"],
    );
    refused(
        &block(&stl_slab(
            "rotation_deg = [0.0, nan, 90.0]\ncentre = [0.0, 0.0, 0.0]",
        )),
        d,
        &["body[1].rotation_deg", "'slab'", "not finite"],
    );
    refused(
        &block(&mesh_slab(
            "rotation_deg = [0.0, 0.0, 90.0]\ncentre = [0.0, inf, 0.0]",
        )),
        d,
        &["body[1].centre", "'slab'", "not finite"],
    );
    // a rotation on a deformable body
    let deformable = block(&stl_slab("")).replace(
        "name = \"block\"\n",
        "name = \"block\"\nrotation_deg = [0.0, 0.0, 1.0]\n",
    );
    assert!(deformable.contains("rotation_deg"));
    refused(
        &deformable,
        d,
        &["body[0].rotation_deg", "'block'", "deformable"],
    );
}
