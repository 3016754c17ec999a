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

/// The reduced spectrum at rest of the bench `rel` (its text changed by
/// `edit`), and the line printed for it: at rest and, with `full_load`, at
/// full load without contact (printed for the notes, not asserted).
fn survey(
    rel: &str,
    edit: impl Fn(&str) -> String,
    full_load: bool,
) -> (pennate_mech::Stability, String) {
    let path = root().join(rel);
    let dir = path.parent().unwrap();
    let text = edit(&std::fs::read_to_string(&path).unwrap());
    let (built, _) = ProblemFile::parse(&text).unwrap().build(dir).unwrap();
    let mut s = Solver::new(built.problem.clone()).unwrap();
    if let Some(laws) = &built.body_laws {
        laws.apply(&mut s).unwrap();
    }
    let rest = s.solve_to(Level::default(), &built.options).unwrap();
    let at_rest = s.stability(&rest.x, &rest.p, rest.level).unwrap();
    let show = |st: &pennate_mech::Stability| {
        format!(
            "{} negative of {} (smallest scaled {:.3e})",
            st.negative, st.dimension, st.smallest_scaled[0]
        )
    };
    let mut line = format!("{rel}: {} unknowns; rest {}", s.unknowns(), show(&at_rest));
    if !full_load {
        return (at_rest, line);
    }
    match s.solve(&built.options) {
        Ok(full) => match s.stability(&full.x, &full.p, full.level) {
            Ok(st) => line += &format!("; full load (no contact) {}", show(&st)),
            Err(e) => line += &format!("; full load not checked: {e}"),
        },
        Err(e) => line += &format!("; full load failed: {e}"),
    }
    (at_rest, line)
}

const PLAIN_FORM_BENCHES: [&str; 6] = [
    "benches/contact/spindle_free.toml",
    "benches/contact/spindle_on_bone.toml",
    "benches/contact/spindle_on_meshed_bone.toml",
    "benches/contact/spindle_on_rigid_tibia_body.toml",
    "benches/contraction/passive.toml",
    "benches/contraction/quasi_static.toml",
];

/// The plain form's saddle at rest is the discrete artefact the module doc
/// derives: every plain-form bench has negative reduced eigenvalues at rest
/// (measured: 9 of 479 on the spindles, 12 of 1 652 on the contraction
/// blocks), and the same bench with `isochoric = true` has none.
#[test]
#[ignore = "the reduced spectrum of every plain-form bench, plain and isochoric (minutes)"]
fn the_plain_form_benches_are_saddles_at_rest_and_their_isochoric_twins_are_not() {
    for rel in PLAIN_FORM_BENCHES {
        let (plain, line) = survey(rel, str::to_string, true);
        println!("{line}");
        assert!(
            plain.negative > 0,
            "{rel}: the plain form is not a saddle at rest"
        );
        let (iso, line) = survey(
            rel,
            |t| {
                assert!(
                    t.contains("law = \"neo-hookean\"\n"),
                    "{rel}: no neo-Hookean law line"
                );
                t.replace(
                    "law = \"neo-hookean\"\n",
                    "law = \"neo-hookean\"\nisochoric = true\n",
                )
            },
            false,
        );
        println!("isochoric: {line}");
        assert_eq!(
            iso.negative, 0,
            "{rel}: the isochoric form is a saddle at rest"
        );
    }
}
