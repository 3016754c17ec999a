//! The solver's speed work (issue 17 §2) must not move its results: every
//! geometry unknown's displacement on two shipped problems — the bipennate
//! block at 16×4×4 (`benches/bipennate/block_16x4x4.toml`) and Land problem 2
//! at 8×6×2 (`benches/land/land_p2.toml` with the coarse mesh) — against the
//! values the solver gave before that work (commit b20fab6), stored in
//! `tests/data/solver_reference_*.txt`, to 1e-8 of the largest displacement.
//!
//! The reference files were written by the ignored test
//! `write_solver_references` (`PENNATE_WRITE_SOLVER_REFERENCE=1 cargo test -p
//! pennate-project --test solver_reference -- --ignored write`) on that
//! commit; rewriting them on a later commit would make the check vacuous.

use std::path::{Path, PathBuf};

use pennate_mech::Solver;
use pennate_project::problem::ProblemFile;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reference_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(format!("solver_reference_{name}.txt"))
}

/// The problem file `file` (relative to the repository), its `elements = [...]`
/// line replaced by `elements`, solved; returns the displacement of every
/// geometry unknown (mm).
fn displacements(file: &str, elements: Option<&str>) -> Vec<f64> {
    let path = root().join(file);
    let mut text = std::fs::read_to_string(&path).unwrap();
    if let Some(e) = elements {
        let line = text
            .lines()
            .find(|l| l.starts_with("elements"))
            .unwrap()
            .to_string();
        text = text.replace(&line, &format!("elements = {e}"));
    }
    let dir = path.parent().unwrap();
    let parsed = ProblemFile::parse(&text).unwrap();
    let (built, _) = parsed.build(dir).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    let sol = s.solve(&built.options).unwrap();
    let x0 = s.reference().values();
    sol.x.iter().zip(x0).map(|(x, x0)| x - x0).collect()
}

const CASES: [(&str, &str, Option<&str>); 2] = [
    ("block_16x4x4", "benches/bipennate/block_16x4x4.toml", None),
    (
        "land_p2_8x6x2",
        "benches/land/land_p2.toml",
        Some("[8, 6, 2]"),
    ),
];

fn read_reference(name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(reference_file(name)).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.trim().parse().unwrap())
        .collect()
}

fn check(case: usize) {
    let (name, file, elements) = CASES[case];
    let u = displacements(file, elements);
    let reference = read_reference(name);
    assert_eq!(u.len(), reference.len(), "{name}: unknown count changed");
    let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let worst = u
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max);
    eprintln!(
        "{name}: largest difference {worst:.3e} mm, {:.3e} of max |u| = {scale:.6} mm",
        worst / scale
    );
    assert!(scale > 0.1, "{name}: the reference does not move");
    assert!(
        worst <= 1e-8 * scale,
        "{name}: displacements moved by {:.3e} of max |u|",
        worst / scale
    );
}

#[test]
fn bipennate_16x4x4_displacements_match_the_reference_solver() {
    check(0);
}

#[test]
fn land_p2_coarse_displacements_match_the_reference_solver() {
    check(1);
}

/// Writes the reference files (only with `PENNATE_WRITE_SOLVER_REFERENCE=1`).
#[test]
#[ignore = "writes the reference files; run only on the reference commit"]
fn write_solver_references() {
    if std::env::var_os("PENNATE_WRITE_SOLVER_REFERENCE").is_none() {
        return;
    }
    for (name, file, elements) in CASES {
        let u = displacements(file, elements);
        let mut text = format!(
            "# displacement (mm) of every geometry unknown of {file}{}, solver of commit b20fab6\n",
            elements.map(|e| format!(" at {e}")).unwrap_or_default()
        );
        for v in u {
            text.push_str(&format!("{v:.12e}\n"));
        }
        let path = reference_file(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
}
