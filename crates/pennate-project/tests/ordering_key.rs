//! `[solver] ordering` (issue 17, seventh session): nested dissection gives
//! the same solution as AMD on a shipped problem to the solver's tolerance,
//! and a misspelt or misplaced value is refused with the key named.

use std::path::PathBuf;

use pennate_mech::Solver;
use pennate_mech::linear::Ordering;
use pennate_project::ProblemFile;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn block_with(keys: &str) -> String {
    std::fs::read_to_string(root().join("benches/bipennate/block_16x4x4.toml"))
        .unwrap()
        .replace("[solver]\n", &format!("[solver]\n{keys}"))
}

/// Displacement (mm) of every geometry unknown and the Newton iterations,
/// solved as `pennate solve` does (the ordering set from the file).
fn solve(keys: &str) -> (Vec<f64>, usize) {
    let parsed = ProblemFile::parse(&block_with(keys)).unwrap();
    let (built, _) = parsed.build(&root().join("benches/bipennate")).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    s.set_linear_ordering(built.ordering);
    let sol = s.solve(&built.options).unwrap();
    let x0 = s.reference().values();
    let u = sol.x.iter().zip(x0).map(|(x, x0)| x - x0).collect();
    (u, sol.history.len())
}

#[test]
fn nested_dissection_solves_the_block_as_amd_does() {
    let (amd, n_amd) = solve("ordering = \"amd\"\n");
    let (nd, n_nd) = solve("ordering = \"nested_dissection\"\n");
    let scale = amd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = amd
        .iter()
        .zip(&nd)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    eprintln!("max |u| {scale} mm, largest difference {diff:e} mm");
    assert_eq!(n_amd, n_nd);
    assert!(scale > 0.5 && diff <= 1e-10 * scale, "{diff} of {scale}");
}

#[test]
fn the_ordering_key_is_read_and_checked() {
    let dir = root().join("benches/bipennate");
    let built = |keys: &str| ProblemFile::parse(&block_with(keys)).and_then(|p| p.build(&dir));
    assert_eq!(built("").unwrap().0.ordering, Ordering::Auto);
    for (name, o) in [
        ("auto", Ordering::Auto),
        ("amd", Ordering::Amd),
        ("nested_dissection", Ordering::NestedDissection),
    ] {
        let b = built(&format!("ordering = \"{name}\"\n")).unwrap().0;
        assert_eq!(b.ordering, o);
    }
    for (keys, expected) in [
        ("ordering = \"metis\"\n", "solver.ordering = `metis`"),
        (
            "ordering = \"amd\"\nlinear = \"iterative\"\n",
            "solver.ordering orders the direct path's factor",
        ),
    ] {
        let err = match built(keys) {
            Ok(_) => panic!("{keys} was accepted"),
            Err(e) => format!("{e:#}"),
        };
        assert!(err.contains(expected), "{keys}: {err}");
    }
}
