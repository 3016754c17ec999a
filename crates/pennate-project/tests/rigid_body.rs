//! A rigid `[[body]]` (`rigid = true`): the bone as a body with its mesh or
//! triangle surface and a prescribed translation, named as a pair's master
//! by `master_body`. Written the old way (a rigid master in `[[contact]]`)
//! and the new way the case gives the same unknowns bit for bit; bad rigid
//! bodies are refused naming the key and the body.

use std::path::Path;

use pennate_io::stl::{StlEncoding, write_stl};
use pennate_mech::Solver;
use pennate_project::problem::ProblemFile;

#[path = "common/shapes.rs"]
mod shapes;
use shapes::box_triangles;

/// The muscle on the meshed tibia of `benches/contact/spindle_on_meshed_bone.toml`,
/// the muscle as a `[[body]]`; `tibia` is the contact's master keys.
fn spindle(tibia: &str) -> String {
    format!(
        r#"
[[body]]
name = "muscle"
[body.mesh]
generator = "spindle"
length = 40.0
radii = [6.0, 5.0]
elements = [4, 1, 4]
ends = "flat:0.3"
{tibia}
[material]
law = "neo-hookean"
c1 = 0.01
[fibres]
direction = [0.0, 0.0, 1.0]
sheet = [1.0, 0.0, 0.0]
[[boundary]]
face = "muscle.origin"
fix = ["x", "y", "z"]
[[boundary]]
face = "muscle.insertion"
fix = ["x", "y"]
displacement = {{ z = 4.0 }}
[solver]
load_steps = 2
"#
    )
}

const OLD_MESH: &str = r#"
[[contact]]
name = "tibia"
face = "muscle.surface"
surface = "mesh"
mesh = "tibia_shell.exf"
master_faces = "y1"
motion = [-1.5, 0.0, 0.0]
penalty = 0.05
tolerance = 1e-3
"#;

const NEW_MESH: &str = r#"
[[body]]
name = "tibia"
rigid = true
motion = [-1.5, 0.0, 0.0]
[body.mesh]
file = "tibia_shell.exf"
[[contact]]
name = "tibia"
face = "muscle.surface"
surface = "body"
master_body = "tibia"
master_faces = "y1"
penalty = 0.05
tolerance = 1e-3
"#;

fn bench_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/contact")
}

/// A solution's geometry unknowns, pressures and each pair's force (N).
type Solved = (Vec<f64>, Vec<f64>, Vec<[f64; 3]>);

/// Builds and solves `text` (files relative to `dir`).
fn solve(text: &str, dir: &Path) -> anyhow::Result<Solved> {
    let file = ProblemFile::parse(text)?;
    let (built, _) = file.build(dir)?;
    let mut s = Solver::new(built.problem)?;
    for pair in built.contacts {
        s.add_contact(pair)?;
    }
    let sol = s.solve(&built.options)?;
    let forces = s.contact_report(&sol).iter().map(|r| r.force).collect();
    Ok((sol.x, sol.p, forces))
}

#[test]
fn a_rigid_mesh_body_gives_the_old_rigid_master_bit_for_bit() {
    let dir = bench_dir();
    let old = solve(&spindle(OLD_MESH), &dir).unwrap();
    let new = solve(&spindle(NEW_MESH), &dir).unwrap();
    assert_eq!(old.0, new.0, "geometry unknowns");
    assert_eq!(old.1, new.1, "pressures");
    assert_eq!(old.2, new.2, "contact force");
    assert!(new.2[0][0] < -0.01, "the tibia pushes in −x: {:?}", new.2);
}

#[test]
fn the_rigid_body_is_no_part_of_the_unknowns_and_reports_its_force_and_motion() {
    let file = ProblemFile::parse(&spindle(NEW_MESH)).unwrap();
    let (built, mb) = file.build(&bench_dir()).unwrap();
    assert_eq!(file.deformable_body_names(), ["muscle"]);
    assert_eq!(file.rigid_body_names(), ["tibia"]);
    // the joined mesh is the muscle's alone
    assert!(mb.mesh.group("tibia").is_none());
    assert_eq!(mb.mesh.element_count(), 16);
    assert_eq!(built.contact_masters, [Some("tibia".to_string())]);
    let tibia = &built.rigid_bodies[0];
    assert_eq!(tibia.displacement(0.5), [-0.75, 0.0, 0.0]);
    let region = tibia.moved_region(1.0).unwrap();
    let reference = match &tibia.shape {
        pennate_project::body::RigidShape::Mesh(m) => m.geometry.values().to_vec(),
        _ => unreachable!(),
    };
    // every x value moved by −1.5 mm, derivatives unchanged
    let moved = region.fields[0].values();
    let shifted = moved.iter().zip(&reference).filter(|(a, b)| a != b).count();
    assert!(shifted > 0);
    for node in 0..region.mesh.node_count() {
        for (dof, c, label, _) in region.fields[0].node_parameters(node) {
            let want = if label == pennate_mesh::ValueLabel::Value && c == 0 {
                reference[dof] - 1.5
            } else {
                reference[dof]
            };
            assert!(
                (moved[dof] - want).abs() < 1e-12,
                "node {node} c{c} {label:?}"
            );
        }
    }
}

/// The block of `contact_stl.rs` lifted 0.2 mm by a slab.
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

const OLD_STL: &str = r#"
[[contact]]
name = "floor"
face = "block.z0"
surface = "stl"
stl = "slab.stl"
motion = [0.0, 0.0, 0.2]
penalty = 1.0
tolerance = 1e-9
"#;

const NEW_STL: &str = r#"
[[body]]
name = "slab"
rigid = true
stl = "slab.stl"
motion = [0.0, 0.0, 0.2]
[[contact]]
name = "floor"
face = "block.z0"
surface = "body"
master_body = "slab"
penalty = 1.0
tolerance = 1e-9
"#;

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

#[test]
fn a_rigid_stl_body_gives_the_old_stl_master_bit_for_bit() {
    let dir = slab_dir();
    let old = solve(&block(OLD_STL), dir.path()).unwrap();
    let new = solve(&block(NEW_STL), dir.path()).unwrap();
    assert_eq!(old.0, new.0);
    assert_eq!(old.1, new.1);
    assert_eq!(old.2, new.2);
    // the exact force of the lifted block: 2c₁(λ⁻² − λ)·A₀, λ = 0.8
    let exact = 2.0 * 0.01 * (0.8f64.powi(-2) - 0.8);
    assert!((new.2[0][2] - exact).abs() < 1e-7 * exact, "{:?}", new.2);
    let file = ProblemFile::parse(&block(NEW_STL)).unwrap();
    let inputs = file.input_files(&dir.path().join("p.toml"));
    assert!(inputs.contains(&dir.path().join("slab.stl")));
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
fn bad_rigid_bodies_are_refused_naming_the_key_and_the_body() {
    let dir = slab_dir();
    let d = dir.path();
    let with = |extra: &str| block(&format!("{NEW_STL}{extra}"));
    // a rigid body with a material or fibres
    let material = NEW_STL.replace(
        "motion = [0.0, 0.0, 0.2]\n",
        "motion = [0.0, 0.0, 0.2]\n[body.material]\nlaw = \"neo-hookean\"\nc1 = 1.0\n",
    );
    refused(
        &block(&material),
        d,
        &["body[1].material", "'slab'", "rigid"],
    );
    let fibres = NEW_STL.replace(
        "motion = [0.0, 0.0, 0.2]\n",
        "motion = [0.0, 0.0, 0.2]\n[body.fibres]\ndirection = [1.0, 0.0, 0.0]\n",
    );
    refused(&block(&fibres), d, &["body[1].fibres", "'slab'"]);
    // a boundary condition on a rigid body
    refused(
        &with("[[boundary]]\nface = \"slab\"\nfix = [\"x\"]\n"),
        d,
        &["boundary[0].face", "'slab'", "rigid", "motion"],
    );
    // a rigid body as a slave
    refused(
        &with(
            "[[contact]]\nface = \"slab\"\nsurface = \"plane\"\npoint = [0.0, 0.0, 5.0]\nnormal = [0.0, 0.0, -1.0]\npenalty = 1.0\n",
        ),
        d,
        &["contact[1].face", "'slab'", "cannot be a slave"],
    );
    // neither or both of mesh and stl, an open STL, non-finite motion (bad 2-D
    // surface meshes: surface_body.rs)
    refused(
        &block(&NEW_STL.replace("stl = \"slab.stl\"\n", "")),
        d,
        &["rigid body 'slab'", "body[1]", "exactly one of"],
    );
    refused(
        &block(&NEW_STL.replace("motion = [0.0, 0.0, 0.2]", "motion = [0.0, nan, 0.2]")),
        d,
        &["body[1].motion", "not finite"],
    );
    let open = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0])[..11].to_vec();
    write_stl(&d.join("open.stl"), "open", &open, StlEncoding::Ascii).unwrap();
    refused(
        &block(&NEW_STL.replace("slab.stl", "open.stl")),
        d,
        &["body[1].stl", "'slab'", "closed"],
    );
    // motion or stl on a deformable body; the pair's own motion on a rigid master
    refused(
        &block(&NEW_STL.replace("rigid = true\n", "")),
        d,
        &["body[1].", "'slab'", "deformable"],
    );
    refused(
        &block(&NEW_STL.replace(
            "master_body = \"slab\"\n",
            "master_body = \"slab\"\nmotion = [0.0, 0.0, 1.0]\n",
        )),
        d,
        &["contact[0].motion", "'slab'", "body[1].motion"],
    );
    // master_faces on a triangle surface; every body rigid
    refused(
        &block(&NEW_STL.replace(
            "master_body = \"slab\"\n",
            "master_body = \"slab\"\nmaster_faces = \"z1\"\n",
        )),
        d,
        &["contact[0].master_faces", "'slab'"],
    );
    let only_rigid = "[[body]]\nname = \"slab\"\nrigid = true\nstl = \"slab.stl\"\n[material]\nlaw = \"neo-hookean\"\nc1 = 0.01\n";
    refused(only_rigid, d, &["every [[body]] is rigid"]);
}

/// Commands that solve without contact (calibration, compare-fibres) refuse a
/// problem with a rigid body or a `[[contact]]` pair, naming what they found.
#[test]
fn commands_without_contact_refuse_a_rigid_body_or_a_contact_pair() {
    let file = ProblemFile::parse(&spindle(NEW_MESH)).unwrap();
    let (built, _) = file.build(&bench_dir()).unwrap();
    let e = built.refuse_contact("calibration").unwrap_err().to_string();
    assert!(
        e.contains("calibration does not solve contact") && e.contains("body `tibia` is rigid"),
        "{e}"
    );
    // one sentence, not the run of spaces a string continuation without `\`
    // leaves
    assert!(
        e.contains("only through [[contact]]): solve") && !e.contains("  "),
        "{e}"
    );
    let file = ProblemFile::parse(&spindle(OLD_MESH)).unwrap();
    let (mut built, _) = file.build(&bench_dir()).unwrap();
    assert!(built.rigid_bodies.is_empty());
    let e = built.refuse_contact("calibration").unwrap_err().to_string();
    assert!(
        e.contains("1 [[contact]] pair(s): solve it") && !e.contains("  "),
        "{e}"
    );
    built.contacts.clear();
    built.refuse_contact("calibration").unwrap();
}
