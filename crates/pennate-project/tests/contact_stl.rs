//! `[[contact]]` with `surface = "stl"`: the block of the CLI's contact test
//! lifted 0.2 mm by a slab read from an STL file gives the analytic plane's
//! solution; open, inside-out or misnamed STL surfaces are refused naming
//! `contact[0].stl`; the STL counts as an input file.

use std::path::Path;

use pennate_io::stl::{StlEncoding, write_stl};
use pennate_mech::Solver;
use pennate_project::problem::ProblemFile;

#[path = "common/shapes.rs"]
mod shapes;
use shapes::box_triangles;

const BLOCK: &str = r#"
[mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 2, 1]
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
motion = [0.0, 0.0, 0.2]
penalty = 1.0
tolerance = 1e-9
"#;

/// Solves the block with the surface keys `surface`; returns (x, force z).
fn solve(dir: &Path, surface: &str) -> anyhow::Result<(Vec<f64>, f64)> {
    let file = ProblemFile::parse(&format!("{BLOCK}{surface}"))?;
    let (built, _) = file.build(dir)?;
    let mut s = Solver::new(built.problem)?;
    for pair in built.contacts {
        s.add_contact(pair)?;
    }
    let sol = s.solve(&built.options)?;
    let force = s.contact_report(&sol)[0].force[2];
    Ok((sol.x, force))
}

#[test]
fn an_stl_slab_lifts_the_block_like_the_analytic_plane() {
    let dir = tempfile::tempdir().unwrap();
    let slab = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    for (name, encoding) in [
        ("slab.stl", StlEncoding::Ascii),
        ("slab_bin.stl", StlEncoding::Binary),
    ] {
        write_stl(&dir.path().join(name), "slab", &slab, encoding).unwrap();
        let (a, fa) = solve(
            dir.path(),
            "surface = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n",
        )
        .unwrap();
        let (b, fb) = solve(
            dir.path(),
            &format!("surface = \"stl\"\nstl = \"{name}\"\n"),
        )
        .unwrap();
        let dx = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(dx < 1e-10, "{name}: |Δx| = {dx:.3e} mm");
        assert!(
            fa > 0.0 && ((fa - fb) / fa).abs() < 1e-10,
            "{name}: {fb} vs {fa}"
        );
    }
    let file =
        ProblemFile::parse(&format!("{BLOCK}surface = \"stl\"\nstl = \"slab.stl\"\n")).unwrap();
    let inputs = file.input_files(&dir.path().join("problem.toml"));
    assert!(inputs.contains(&dir.path().join("slab.stl")), "{inputs:?}");
}

#[test]
fn bad_stl_masters_are_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let slab = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    let open = &slab[..11];
    write_stl(
        &dir.path().join("open.stl"),
        "open",
        open,
        StlEncoding::Ascii,
    )
    .unwrap();
    let inside_out: Vec<_> = slab.iter().map(|t| [t[0], t[2], t[1]]).collect();
    write_stl(
        &dir.path().join("inv.stl"),
        "inv",
        &inside_out,
        StlEncoding::Ascii,
    )
    .unwrap();
    let err = |keys: &str| format!("{:#}", solve(dir.path(), keys).unwrap_err());
    let e = err("surface = \"stl\"\nstl = \"open.stl\"\n");
    assert!(
        e.contains("`contact[0].stl`") && e.contains("not closed"),
        "{e}"
    );
    let e = err("surface = \"stl\"\nstl = \"inv.stl\"\n");
    assert!(
        e.contains("`contact[0].stl`") && e.contains("inside out"),
        "{e}"
    );
    let e = err("surface = \"stl\"\nstl = \"missing.stl\"\n");
    assert!(e.contains("`contact[0].stl` = \"missing.stl\""), "{e}");
    let e = err("surface = \"stl\"\n");
    assert!(e.contains("missing key `contact[0].stl`"), "{e}");
    let e = err(
        "surface = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\nstl = \"open.stl\"\n",
    );
    assert!(
        e.contains("`contact[0].stl` is not a key of a plane"),
        "{e}"
    );
}
