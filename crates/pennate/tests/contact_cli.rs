//! `pennate solve` with `[[contact]]`: a block lifted by a rigid plane through
//! the CLI (exact force, no penetration, in result.json), and bad pairs
//! refused before the solve, naming the key and the pair.

mod common;
use common::*;

const BLOCK: &str = r#"
[mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [1, 1, 2]
basis = "linear-lagrange"
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "x0"
fix = ["x"]
[[boundary]]
face = "y0"
fix = ["y"]
[[boundary]]
face = "z1"
fix = ["z"]
[solver]
load_steps = 2
[[contact]]
name = "floor"
face = "z0"
surface = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 2.0]
motion = [0.0, 0.0, 0.2]
penalty = 1.0
tolerance = 1e-9
[output]
dir = "out"
"#;

fn write(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

#[test]
fn block_lifted_by_a_plane_reports_the_exact_contact_force() {
    let (dir, p) = write(BLOCK);
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    assert!(
        err.contains("contact floor (augmented-lagrangian plane)"),
        "{err}"
    );
    let r = read_json(&dir.path().join("out/result.json"));
    let c = &r["contact"][0];
    assert_eq!(c["name"], "floor");
    // incompressible neo-Hookean, λ = 0.8: |P| A₀ = 2 c1 (λ⁻² − λ) · 1 mm²
    let exact = 0.02 * (0.8f64.powi(-2) - 0.8);
    let fz = c["force_N"][2].as_f64().unwrap();
    assert!((fz - exact).abs() < 1e-8 * exact, "{fz} vs {exact}");
    assert!(c["max_penetration_mm"].as_f64().unwrap() < 1e-9);
    let area = c["contact_area_mm2"].as_f64().unwrap();
    assert!((area - 1.0 / 0.8).abs() < 1e-8, "{area}");
}

#[test]
fn a_problem_without_contact_writes_no_contact_key() {
    let text = BLOCK
        .split("[[contact]]")
        .next()
        .unwrap()
        .replace("[[boundary]]\nface = \"z1\"\nfix = [\"z\"]", "[[boundary]]\nface = \"z1\"\nfix = [\"z\"]\n[[boundary]]\nface = \"z0\"\ndisplacement = { z = 0.2 }")
        + "[output]\ndir = \"out\"\n";
    let (dir, p) = write(&text);
    ok(&["solve", s(&p), "-q"]);
    let r = read_json(&dir.path().join("out/result.json"));
    assert!(r.get("contact").is_none());
}

#[test]
fn bad_contact_pairs_are_refused_naming_the_key_and_the_pair() {
    let cases = [
        (
            BLOCK.replace("face = \"z0\"\nsurface", "face = \"bottom\"\nsurface"),
            vec!["contact[0].face", "bottom"],
        ),
        (
            BLOCK.replace("point = [0.0, 0.0, 0.0]", "point = [0.0, nan, 0.0]"),
            vec!["contact[0].point", "not finite"],
        ),
        (
            BLOCK.replace("normal = [0.0, 0.0, 2.0]", "normal = [0.0, 0.0, 0.0]"),
            vec!["contact[0].normal", "zero vector"],
        ),
        (
            BLOCK.replace(
                "normal = [0.0, 0.0, 2.0]",
                "normal = [0.0, 0.0, 1.0]\nradius = 3.0",
            ),
            vec!["contact[0].radius", "not a key of a plane"],
        ),
        (
            BLOCK.replace("surface = \"plane\"", "surface = \"torus\""),
            vec!["contact[0].surface", "torus"],
        ),
        (
            BLOCK.replace("penalty = 1.0", "penalty = -1.0"),
            vec!["contact[0].penalty"],
        ),
        (
            BLOCK.replace("penalty = 1.0\n", ""),
            vec!["contact[0].penalty", "MPa/mm"],
        ),
        (
            BLOCK.replace("point = [0.0, 0.0, 0.0]", "point = [0.0, 0.0, 0.25]"),
            vec![
                "[[contact]] 0",
                "'floor'",
                "overlaps the plane by 2.5000e-1 mm",
            ],
        ),
        (
            BLOCK.replace(
                "tolerance = 1e-9",
                "tolerance = 1e-9\nmethod = \"penalty\"\nmax_updates = 3",
            ),
            vec!["contact[0].max_updates", "does nothing"],
        ),
    ];
    for (text, needles) in cases {
        let (dir, p) = write(&text);
        let e = fails(&["solve", s(&p)]);
        for n in needles {
            assert!(e.contains(n), "expected `{n}` in: {e}");
        }
        assert!(
            !dir.path().join("out").exists(),
            "a refused problem wrote out/"
        );
    }
}
