//! Which shipped benches sit at a discrete saddle from rest (issue 12,
//! docs/notes/contact.md, eighth session): the reduced spectrum
//! ([`pennate_mech::Solver::stability`]) of every bench that uses the plain
//! (non-isochoric) neo-Hookean or Mooney–Rivlin form, at the unloaded
//! reference and at the bench's full load without its contact pairs.
//!
//! At rest the plain form's mixed tangent carries the hydrostatic stress in
//! p = 2c1 (neo-Hookean; 2(c1 + 2c2) Mooney–Rivlin), which leaves the
//! displacement block the linear-elastic one with Lamé λ = −p: negative on
//! displacement modes whose divergence the discrete pressure does not test.
//! Laws with zero stress at E = 0 (pole-zero, Guccione) carry p = 0 there and
//! cannot have that saddle.

use std::path::Path;

use pennate_mech::{Level, Solver};
use pennate_project::problem::ProblemFile;

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// (negative eigenvalues, dimension, smallest scaled) at rest and at full
/// load (no contact), or why not.
fn survey(rel: &str) -> String {
    let path = root().join(rel);
    let dir = path.parent().unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let (built, _) = ProblemFile::parse(&text).unwrap().build(dir).unwrap();
    let mut s = Solver::new(built.problem.clone()).unwrap();
    if let Some(laws) = &built.body_laws {
        laws.apply(&mut s).unwrap();
    }
    let rest = s.solve_to(Level::default(), &built.options).unwrap();
    let at = |s: &Solver, sol: &pennate_mech::Solution| match s.stability(&sol.x, &sol.p, sol.level)
    {
        Ok(st) => format!(
            "{} negative of {} (smallest scaled {:.3e})",
            st.negative, st.dimension, st.smallest_scaled[0]
        ),
        Err(e) => format!("not checked: {e}"),
    };
    let mut line = format!("{rel}: {} unknowns; rest {}", s.unknowns(), at(&s, &rest));
    match s.solve(&built.options) {
        Ok(full) => line += &format!("; full load (no contact) {}", at(&s, &full)),
        Err(e) => line += &format!("; full load failed: {e}"),
    }
    line
}

#[test]
#[ignore = "probe: prints the reduced spectrum of every plain-form bench (a minute)"]
fn probe_the_plain_form_benches_for_saddles_at_rest() {
    for rel in [
        "benches/contact/spindle_free.toml",
        "benches/contact/spindle_on_bone.toml",
        "benches/contact/spindle_on_meshed_bone.toml",
        "benches/contact/spindle_on_rigid_tibia_body.toml",
        "benches/contraction/passive.toml",
        "benches/contraction/quasi_static.toml",
    ] {
        println!("{}", survey(rel));
    }
}
