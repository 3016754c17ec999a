//! `[[body]]` tables and `[[contact]]` with `surface = "body"`: the
//! non-matching patch test of `pennate-mech/tests/contact_bodies.rs` written
//! as a problem file (two blocks, 3 × 3 slave on 2 × 2 master) gives the
//! uniform state's force; bad bodies and pairs are refused naming the key
//! and the body.

use pennate_mech::Solver;
use pennate_project::problem::ProblemFile;

const TWO_BLOCKS: &str = r#"
[[body]]
name = "lower"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 2, 1]
basis = "linear-lagrange"

[[body]]
name = "upper"
offset = [0.0, 0.0, 1.0]
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [3, 3, 1]
basis = "linear-lagrange"

[material]
law = "neo-hookean"
c1 = 0.01

[[boundary]]
face = "lower.z0"
fix = ["z"]
[[boundary]]
face = "lower.x0,upper.x0"
fix = ["x"]
[[boundary]]
face = "lower.y0,upper.y0"
fix = ["y"]
[[boundary]]
face = "upper.z1"
displacement = { z = -0.1 }

[solver]
load_steps = 2
"#;

const PAIR: &str = r#"
[[contact]]
name = "interface"
face = "upper.z0"
surface = "body"
master_body = "lower"
master_faces = "lower.z1"
penalty = 10.0
tolerance = 1e-9
"#;

fn build(text: &str) -> anyhow::Result<(Solver, pennate_mech::SolverOptions)> {
    let file = ProblemFile::parse(text)?;
    let dir = tempfile::tempdir()?;
    let (built, _) = file.build(dir.path())?;
    let mut s = Solver::new(built.problem)?;
    for p in built.body_contacts {
        s.add_body_contact(p)?;
    }
    Ok((s, built.options))
}

#[test]
fn two_bodies_in_a_problem_file_pass_the_patch_test() {
    for pair in [
        PAIR.to_string(),
        PAIR.replace("master_faces = \"lower.z1\"\n", ""),
    ] {
        let (mut s, opts) = build(&format!("{TWO_BLOCKS}{pair}")).unwrap();
        assert_eq!(s.mesh().element_count(), 4 + 9);
        let sol = s.solve(&opts).unwrap();
        let r = &s.contact_report(&sol)[0];
        let lambda: f64 = 0.95;
        let exact = 0.02 * (lambda.powi(-2) - lambda);
        assert_eq!(r.name, "interface");
        assert!(
            (r.force[2] / exact - 1.0).abs() < 1e-7,
            "{:?} vs {exact}",
            r.force
        );
        assert!(r.max_penetration < 1e-8);
        let p = s.body_contact_pairs();
        assert_eq!(
            (p[0].slave_body.as_str(), p[0].master_body.as_str()),
            ("upper", "lower")
        );
    }
}

#[test]
fn bad_bodies_and_body_pairs_are_refused_naming_the_key() {
    let err = |text: String| format!("{:#}", build(&text).err().expect("refused"));
    let e = err(format!(
        "{TWO_BLOCKS}{}",
        PAIR.replace("\"lower\"\nmaster", "\"femur\"\nmaster")
    ));
    assert!(
        e.contains(
            "`contact[0].master_body` = \"femur\": no [[body]] of that name (bodies: lower, upper)"
        ),
        "{e}"
    );
    let e = err(format!(
        "{TWO_BLOCKS}{}",
        PAIR.replace("lower.z1", "lower.top")
    ));
    assert!(
        e.contains("contact[0].master_faces: no group `lower.top`"),
        "{e}"
    );
    let e = err(format!(
        "{TWO_BLOCKS}{}",
        PAIR.replace("lower.z1", "upper.z1")
    ));
    assert!(e.contains("is not in body 'lower'"), "{e}");
    let e = err(format!(
        "{TWO_BLOCKS}{}",
        PAIR.replace("upper.z0", "upper.bottom")
    ));
    assert!(
        e.contains("contact[0].face: no group `upper.bottom`"),
        "{e}"
    );
    // the upper block 0.05 mm into the lower one at the start
    let e = err(format!(
        "{}{PAIR}",
        TWO_BLOCKS.replace("[0.0, 0.0, 1.0]", "[0.0, 0.0, 0.95]")
    ));
    assert!(
        e.contains("'interface'")
            && e.contains("body 'upper' overlaps body 'lower' by 5.0000e-2 mm"),
        "{e}"
    );
    let e = err(TWO_BLOCKS.replace("name = \"upper\"", "name = \"lower\""));
    assert!(
        e.contains("`body[1].name` = \"lower\": another [[body]] has that name"),
        "{e}"
    );
    let e = err(TWO_BLOCKS.replace(
        "elements = [3, 3, 1]\nbasis = \"linear-lagrange\"",
        "elements = [3, 3, 1]\nbasis = \"quadratic-lagrange\"",
    ));
    assert!(e.contains("`body[1].mesh.basis`"), "{e}");
    let e = err(format!(
        "[mesh]\ngenerator = \"box\"\nelements = [1, 1, 1]\n{TWO_BLOCKS}"
    ));
    assert!(e.contains("[mesh] and [[body]] tables both given"), "{e}");
    let e = err(format!(
        "{TWO_BLOCKS}{}",
        PAIR.replace("penalty = 10.0", "penalty = 10.0\nradius = 2.0")
    ));
    assert!(
        e.contains("`contact[0].radius` is not a key of a body pair"),
        "{e}"
    );
    let single = "[mesh]\ngenerator = \"box\"\nsize = [1.0, 1.0, 1.0]\nelements = [1, 1, 1]\n\
                  [material]\nlaw = \"neo-hookean\"\nc1 = 0.01\n[[boundary]]\nface = \"z0\"\nfix = [\"x\", \"y\", \"z\"]\n";
    let e = err(format!("{single}{}", PAIR.replace("upper.z0", "z1")));
    assert!(e.contains("add [[body]] tables"), "{e}");
}
