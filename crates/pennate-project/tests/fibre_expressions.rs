//! Fibre fields from expressions (issue 17): the angle is evaluated at every
//! Gauss point (checked against its closed form there), the two ways of
//! writing the bipennate block give the same frames, and the shipped
//! bipennate problem file reproduces the DOLFINx peer's tip position.

use std::path::{Path, PathBuf};

use pennate_mech::Solver;
use pennate_project::problem::ProblemFile;

fn block(fibres: &str, elements: [usize; 3]) -> String {
    format!(
        r#"
[mesh]
generator = "box"
size = [40.0, 10.0, 10.0]
elements = [{}, {}, {}]
basis = "quadratic-lagrange"
[material]
law = "pole-zero"
preset = "rabbit"
{fibres}
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[[boundary]]
face = "x1"
force = [4.0, 0.0, 0.0]
"#,
        elements[0], elements[1], elements[2]
    )
}

const ANGLE: &str = r#"
[fibres]
angle = "20 * tanh((Z - 5) / 1.5)"
axis = "y"
"#;

const DIRECTION: &str = r#"
[fibres]
direction = ["cos(t)", "0", "-sin(t)"]
[fibres.variables]
t = "deg * PI / 180"
deg = "20 * tanh((Z - 5) / 1.5)"
"#;

fn solver(text: &str) -> Solver {
    let file = ProblemFile::parse(text).unwrap();
    let (built, _) = file.build(Path::new(".")).unwrap();
    Solver::new(built.problem).unwrap()
}

#[test]
fn angle_expression_is_exact_at_every_gauss_point() {
    let s = solver(&block(ANGLE, [4, 1, 3]));
    let mut checked = 0;
    for el in &s.spaces().elements {
        for gp in &el.gauss {
            let z = gp.position[2];
            let t = (20.0 * ((z - 5.0) / 1.5).tanh()).to_radians();
            // x turned right-handedly about +y; sheet y; normal f × s
            let f = [t.cos(), 0.0, -t.sin()];
            let n = [t.sin(), 0.0, t.cos()];
            for c in 0..3 {
                assert!((gp.frame[(c, 0)] - f[c]).abs() < 1e-14, "fibre at z = {z}");
                assert!((gp.frame[(c, 1)] - [0.0, 1.0, 0.0][c]).abs() < 1e-14);
                assert!((gp.frame[(c, 2)] - n[c]).abs() < 1e-14, "normal at z = {z}");
            }
            checked += 1;
        }
    }
    // 12 quadratic elements × 27 Gauss points, at 9 distinct heights: a nodal
    // field could only match at the nodes
    assert_eq!(checked, 12 * 27);
}

#[test]
fn angle_and_direction_forms_give_the_same_frames() {
    let a = solver(&block(ANGLE, [2, 1, 2]));
    let d = solver(&block(DIRECTION, [2, 1, 2]));
    for (ea, ed) in a.spaces().elements.iter().zip(&d.spaces().elements) {
        for (ga, gd) in ea.gauss.iter().zip(&ed.gauss) {
            assert!((ga.frame - gd.frame).abs().max() < 1e-14);
        }
    }
}

#[test]
fn bad_fibre_expressions_are_refused_with_the_key() {
    let err = |fibres: &str| {
        let file = ProblemFile::parse(&block(fibres, [1, 1, 1])).unwrap();
        format!("{:#}", file.build(Path::new(".")).err().unwrap())
    };
    let e = err("[fibres]\nangle = \"20 * tanh(z)\"\naxis = \"y\"");
    assert!(
        e.contains("fibres.angle") && e.contains("`z` is not known"),
        "{e}"
    );
    let e = err("[fibres]\nangle = \"20\"");
    assert!(e.contains("fibres.axis"), "{e}");
    let e = err("[fibres]\nangle = \"20\"\naxis = \"x\"");
    assert!(e.contains("lies along fibres.axis"), "{e}");
    let e = err("[fibres]\nangle = \"20\"\naxis = \"w\"");
    assert!(e.contains("fibres.axis = \"w\""), "{e}");
    // undefined inside the mesh: the node is named
    let e = err("[fibres]\ndirection = [\"sqrt(30 - X)\", \"0\", \"0\"]");
    assert!(e.contains("reference point [40.0"), "{e}");
    let e = err("[fibres]\nrule = \"land-helix\"\nangle = \"3\"");
    assert!(e.contains("remove"), "{e}");
}

/// The DOLFINx peer's tip position for `benches/bipennate/block_NAME.toml`
/// (`benches/bipennate/dolfinx_NAME.txt`, written by
/// `benches/peers/bipennate_dolfinx.py --mesh NAME --steps 4`: same Q2/Q1
/// hexahedra, 3 Gauss points per direction, angle at the quadrature points).
fn dolfinx_tip(name: &str) -> [f64; 3] {
    let path = benches().join(format!("dolfinx_{name}.txt"));
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().rfind(|l| l.contains("tip=(")).unwrap();
    let inner = line
        .split("tip=(")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let v: Vec<f64> = inner.split(',').map(|s| s.parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

fn benches() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/bipennate")
}

/// Solves the shipped problem file `block_NAME.toml` and compares its tip
/// with DOLFINx's, relative to the tip displacement (0.75 mm).
fn tip_matches_dolfinx(name: &str) {
    let path = benches().join(format!("block_{name}.toml"));
    let file = ProblemFile::read(&path).unwrap();
    let (built, _) = file.build(&benches()).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    let sol = s.solve(&built.options).unwrap();
    let tip = s.deformed_position(&sol, [40.0, 5.0, 5.0]).unwrap();
    let peer = dolfinx_tip(name);
    let u_peer: Vec<f64> = (0..3).map(|c| peer[c] - [40.0, 5.0, 5.0][c]).collect();
    let scale = u_peer.iter().map(|v| v * v).sum::<f64>().sqrt();
    eprintln!("{name}: pennate tip {tip:?}, DOLFINx {peer:?}");
    for c in 0..3 {
        let d = (tip[c] - peer[c]).abs() / scale;
        // the peer prints 10 decimals (1e-10 mm): 1e-7 of |u| is far above that
        assert!(d < 1e-7, "tip {tip:?} vs DOLFINx {peer:?}: {d:.2e} of |u|");
    }
}

#[test]
fn bipennate_16x4x4_tip_matches_dolfinx() {
    tip_matches_dolfinx("16x4x4");
}

#[test]
#[ignore = "59 k unknowns, about 2 minutes; .ci/run runs it"]
fn bipennate_32x8x8_tip_matches_dolfinx() {
    tip_matches_dolfinx("32x8x8");
}
