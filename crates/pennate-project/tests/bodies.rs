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

/// `[solver] contact_relaxation` relaxes only the updates of pairs with a
/// rigid master: beside a body pair alone it would do nothing and is
/// refused, naming the key; the body pair's updates are the plain ones.
#[test]
fn contact_relaxation_beside_only_a_body_pair_is_refused() {
    let (s, _) = build(&format!("{TWO_BLOCKS}{PAIR}")).unwrap();
    assert_eq!(
        s.contact_relaxations(),
        [Some(pennate_mech::ContactRelaxation::Plain)]
    );
    for value in ["aitken", "none"] {
        let text = format!("{TWO_BLOCKS}{PAIR}").replace(
            "[solver]\n",
            &format!("[solver]\ncontact_relaxation = \"{value}\"\n"),
        );
        let err = format!("{:#}", build(&text).err().expect("accepted"));
        assert!(
            err.contains(&format!("solver.contact_relaxation = `{value}`"))
                && err.contains("pairs between bodies always use the plain update"),
            "{err}"
        );
    }
}

/// `reach` (mm) reaches the library's pair; without it the default (the
/// largest face box diagonal: the 2 × 2 master's 0.5 × 0.5 faces) is used,
/// and the patch test's force is the same either way.
#[test]
fn a_body_pair_s_reach_is_the_key_or_the_largest_face_size() {
    let mut forces = Vec::new();
    for (pair, want) in [
        (PAIR.to_string(), 0.5f64.sqrt()),
        (
            PAIR.replace("penalty = 10.0", "penalty = 10.0\nreach = 0.25"),
            0.25,
        ),
    ] {
        let (mut s, opts) = build(&format!("{TWO_BLOCKS}{pair}")).unwrap();
        assert_eq!(s.body_contact_pairs()[0].reach.is_some(), want == 0.25);
        assert!((s.body_contact_reach()[0] - want).abs() < 1e-9);
        let sol = s.solve(&opts).unwrap();
        forces.push(s.contact_report(&sol)[0].force[2]);
    }
    assert!((forces[0] / forces[1] - 1.0).abs() < 1e-9, "{forces:?}");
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
    let e = err(format!(
        "{TWO_BLOCKS}{}",
        PAIR.replace("penalty = 10.0", "penalty = 10.0\nreach = -1.0")
    ));
    assert!(
        e.contains("`contact[0].reach` = -1 must be a finite length ≥ 0 (mm)"),
        "{e}"
    );
    let single = "[mesh]\ngenerator = \"box\"\nsize = [1.0, 1.0, 1.0]\nelements = [1, 1, 1]\n\
                  [material]\nlaw = \"neo-hookean\"\nc1 = 0.01\n[[boundary]]\nface = \"z0\"\nfix = [\"x\", \"y\", \"z\"]\n";
    let e = err(format!("{single}{}", PAIR.replace("upper.z0", "z1")));
    assert!(e.contains("add [[body]] tables"), "{e}");
}

/// Two unit cubes side by side (not touching), each pulled along x by the
/// same dead force on its x1 face: a soft one (c1 = 0.01 MPa) and a stiff one
/// (c1 = 1 MPa, given in its own `[body.material]`; the bone beside the
/// muscle).
const SIDE_BY_SIDE: &str = r#"
[[body]]
name = "soft"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"

[[body]]
name = "stiff"
offset = [0.0, 2.0, 0.0]
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"
[body.material]
law = "neo-hookean"
c1 = 1.0

[material]
law = "neo-hookean"
c1 = 0.01

[[boundary]]
face = "soft.x0,stiff.x0"
fix = ["x"]
[[boundary]]
face = "soft.y0,stiff.y0"
fix = ["y"]
[[boundary]]
face = "soft.z0,stiff.z0"
fix = ["z"]
[[boundary]]
face = "soft.x1"
force = [0.01, 0.0, 0.0]
[[boundary]]
face = "stiff.x1"
force = [0.01, 0.0, 0.0]

[solver]
load_steps = 4
tolerance = 1e-12
"#;

fn build_with_laws(text: &str) -> anyhow::Result<(Solver, pennate_mech::SolverOptions)> {
    let file = ProblemFile::parse(text)?;
    let dir = tempfile::tempdir()?;
    let (built, _) = file.build(dir.path())?;
    let mut s = Solver::new(built.problem)?;
    if let Some(laws) = &built.body_laws {
        laws.apply(&mut s)?;
    }
    Ok((s, built.options))
}

/// The incompressible neo-Hookean uniaxial stretch under nominal stress
/// `p` (MPa): 2 c1 (λ − λ⁻²) = p, solved by bisection on [1, 10].
fn uniaxial_stretch(c1: f64, p: f64) -> f64 {
    let (mut lo, mut hi) = (1.0_f64, 10.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 2.0 * c1 * (mid - mid.powi(-2)) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Per body: every node's deformed x over its reference x (the body is fixed
/// at x = 0, so in the uniform state each ratio is the stretch λ); the
/// largest and smallest ratio over the nodes off x = 0.
fn stretch_range(s: &Solver, sol: &pennate_mech::Solution, body: &str) -> (f64, f64) {
    let group = s.mesh().group(body).expect("body group");
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &n in &group.nodes {
        for (dof, c, label, _) in s.reference().node_parameters(n) {
            let x0 = s.reference().values()[dof];
            if c == 0 && label == pennate_mesh::ValueLabel::Value && x0 > 0.5 {
                let r = sol.x[dof] / x0;
                lo = lo.min(r);
                hi = hi.max(r);
            }
        }
    }
    (lo, hi)
}

#[test]
fn two_bodies_of_different_stiffness_take_their_own_closed_form_stretch() {
    let (mut s, opts) = build_with_laws(SIDE_BY_SIDE).unwrap();
    let sol = s.solve(&opts).unwrap();
    // the force is spread over the unit reference face: nominal stress 0.01 MPa
    for (body, c1) in [("soft", 0.01), ("stiff", 1.0)] {
        let exact = uniaxial_stretch(c1, 0.01);
        let (lo, hi) = stretch_range(&s, &sol, body);
        assert!(
            (lo - exact).abs() < 1e-9 && (hi - exact).abs() < 1e-9,
            "body {body}: stretch {lo} … {hi}, closed form {exact}"
        );
    }
    // the two differ by far more than the tolerance: each body has its own law
    assert!(uniaxial_stretch(0.01, 0.01) - uniaxial_stretch(1.0, 0.01) > 0.1);
    assert_eq!(s.element_law(0).parameters(), vec![("c1", 0.01)]);
    assert_eq!(s.element_law(3).parameters(), vec![("c1", 1.0)]);
}

#[test]
fn a_body_material_equal_to_the_default_gives_the_one_law_solution_bit_for_bit() {
    let one_law = SIDE_BY_SIDE.replace("[body.material]\nlaw = \"neo-hookean\"\nc1 = 1.0\n", "");
    let same = one_law.replace(
        "basis = \"linear-lagrange\"\n\n[material]",
        "basis = \"linear-lagrange\"\n[body.material]\nlaw = \"neo-hookean\"\nc1 = 0.01\n\n[material]",
    );
    assert_ne!(one_law, same);
    let (mut a, opts) = build_with_laws(&one_law).unwrap();
    let (mut b, _) = build_with_laws(&same).unwrap();
    let (sa, sb) = (a.solve(&opts).unwrap(), b.solve(&opts).unwrap());
    assert_eq!(sa.x, sb.x);
    assert_eq!(sa.p, sb.p);
}

#[test]
fn a_bad_body_material_is_refused_naming_the_body_and_key() {
    let err = |text: String| format!("{:#}", build_with_laws(&text).err().expect("refused"));
    let e = err(SIDE_BY_SIDE.replace("c1 = 1.0\n", "c1 = 1.0\nbf = 2.0\n"));
    assert!(
        e.contains("body 'stiff'")
            && e.contains("body[1].material.bf is not a parameter of the neo-hookean law"),
        "{e}"
    );
    let e = err(SIDE_BY_SIDE.replace("c1 = 1.0\n", "c1 = -1.0\n"));
    assert!(
        e.contains("body 'stiff'") && e.contains("body[1].material.c1"),
        "{e}"
    );
    let e = err(SIDE_BY_SIDE.replace("c1 = 1.0\n", ""));
    assert!(
        e.contains("body 'stiff'") && e.contains("missing key `body[1].material.c1`"),
        "{e}"
    );
    let e = err(SIDE_BY_SIDE.replace("law = \"neo-hookean\"\nc1 = 1.0", "law = \"rubber\""));
    assert!(e.contains("body[1].material.law `rubber`"), "{e}");
    // an unknown key: the file parser names it and its line
    let e = err(SIDE_BY_SIDE.replace("c1 = 1.0\n", "c1 = 1.0\nc3 = 2.0\n"));
    assert!(e.contains("c3"), "{e}");
}

/// Two unit cubes side by side of one Guccione law, each pulled along x by
/// the same dead 0.01 N: body `along` has its fibres along x (the default
/// `[fibres]`), body `across` its own `[body.fibres]` along y.
const FIBRES_SIDE_BY_SIDE: &str = r#"
[[body]]
name = "along"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"

[[body]]
name = "across"
offset = [0.0, 2.0, 0.0]
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"
[body.fibres]
direction = [0.0, 1.0, 0.0]
sheet = [0.0, 0.0, 1.0]

[material]
law = "guccione"
C = 0.01
bf = 8.0
bt = 2.0
bfs = 4.0

[fibres]
direction = [1.0, 0.0, 0.0]

[[boundary]]
face = "along.x0,across.x0"
fix = ["x"]
[[boundary]]
face = "along.y0,across.y0"
fix = ["y"]
[[boundary]]
face = "along.z0,across.z0"
fix = ["z"]
[[boundary]]
face = "along.x1"
force = [0.01, 0.0, 0.0]
[[boundary]]
face = "across.x1"
force = [0.01, 0.0, 0.0]

[solver]
load_steps = 4
tolerance = 1e-12
"#;

/// Guccione (C, bf, bt; diagonal strains only, so bfs plays no part):
/// Q over the three principal stretches in fibre-axis order (fibre first).
fn guccione_q(bf: f64, bt: f64, l: [f64; 3]) -> f64 {
    let e = l.map(|v| 0.5 * (v * v - 1.0));
    bf * e[0] * e[0] + bt * (e[1] * e[1] + e[2] * e[2])
}

/// Root of a function increasing on [lo, hi], by bisection.
fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// Incompressible uniaxial state (λx, λy) under nominal stress `p` (MPa)
/// along x, from the reduced energy Ŵ(λx, λy) = C/2 (e^Q − 1) with
/// λz = 1/(λx λy): the free lateral faces make ∂Ŵ/∂λy = 0 and the load
/// p = ∂Ŵ/∂λx (derivatives by central differences, h = 1e-6: error ~1e-12
/// relative). `fibre_axis`: 0 (fibres along x) or 1 (along y).
fn guccione_uniaxial(c: f64, bf: f64, bt: f64, p: f64, fibre_axis: usize) -> (f64, f64) {
    let w = |lx: f64, ly: f64| {
        let lz = 1.0 / (lx * ly);
        let l = if fibre_axis == 0 {
            [lx, ly, lz]
        } else {
            [ly, lx, lz]
        };
        0.5 * c * (guccione_q(bf, bt, l).exp() - 1.0)
    };
    let h = 1e-6;
    let lateral = |lx: f64| bisect(0.3, 1.5, |ly| (w(lx, ly + h) - w(lx, ly - h)) / (2.0 * h));
    let lx = bisect(1.0, 3.0, |lx| {
        let ly = lateral(lx);
        (w(lx + h, ly) - w(lx - h, ly)) / (2.0 * h) - p
    });
    (lx, lateral(lx))
}

fn build_with_fibres(text: &str) -> anyhow::Result<(Solver, pennate_mech::SolverOptions)> {
    let file = ProblemFile::parse(text)?;
    let dir = tempfile::tempdir()?;
    let (built, _) = file.build(dir.path())?;
    Ok((Solver::new(built.problem)?, built.options))
}

/// Per body: deformed over reference coordinate `c` at every node whose
/// reference coordinate exceeds 0.5 mm from the body's origin `o` (the
/// stretch along `c` in a uniform state).
fn stretch_along(
    s: &Solver,
    sol: &pennate_mech::Solution,
    body: &str,
    c: usize,
    o: f64,
) -> (f64, f64) {
    let group = s.mesh().group(body).expect("body group");
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &n in &group.nodes {
        for (dof, comp, label, _) in s.reference().node_parameters(n) {
            let x0 = s.reference().values()[dof] - o;
            if comp == c && label == pennate_mesh::ValueLabel::Value && x0 > 0.5 {
                let r = (sol.x[dof] - o) / x0;
                lo = lo.min(r);
                hi = hi.max(r);
            }
        }
    }
    (lo, hi)
}

#[test]
fn two_bodies_with_their_own_fibres_take_their_own_closed_form_stretch() {
    let (c, bf, bt, p) = (0.01, 8.0, 2.0, 0.01);
    // the along-fibre form with λy = λx^(-1/2) by symmetry checks the helper
    let (lx_along, ly_along) = guccione_uniaxial(c, bf, bt, p, 0);
    assert!((ly_along - lx_along.powf(-0.5)).abs() < 1e-7, "{ly_along}");
    let (lx_across, ly_across) = guccione_uniaxial(c, bf, bt, p, 1);
    // the fibres make the two bodies differ far beyond the tolerance
    assert!(lx_across - lx_along > 0.05, "{lx_across} vs {lx_along}");
    let (mut s, opts) = build_with_fibres(FIBRES_SIDE_BY_SIDE).unwrap();
    let sol = s.solve(&opts).unwrap();
    for (body, o, lx, ly) in [
        ("along", 0.0, lx_along, ly_along),
        ("across", 2.0, lx_across, ly_across),
    ] {
        let (x_lo, x_hi) = stretch_along(&s, &sol, body, 0, 0.0);
        let (y_lo, y_hi) = stretch_along(&s, &sol, body, 1, o);
        for (what, lo, hi, exact) in [("x", x_lo, x_hi, lx), ("y", y_lo, y_hi, ly)] {
            assert!(
                (lo - exact).abs() < 1e-9 && (hi - exact).abs() < 1e-9,
                "body {body}: stretch along {what} {lo} … {hi}, closed form {exact}"
            );
        }
    }
}

#[test]
fn body_fibres_equal_to_the_default_give_the_one_source_solution_bit_for_bit() {
    let own = "[body.fibres]\ndirection = [0.0, 1.0, 0.0]\nsheet = [0.0, 0.0, 1.0]\n";
    let none = FIBRES_SIDE_BY_SIDE.replace(own, "");
    let same = FIBRES_SIDE_BY_SIDE.replace(own, "[body.fibres]\ndirection = [1.0, 0.0, 0.0]\n");
    assert!(none != same && same != FIBRES_SIDE_BY_SIDE);
    let (mut a, opts) = build_with_fibres(&none).unwrap();
    let (mut b, _) = build_with_fibres(&same).unwrap();
    let (sa, sb) = (a.solve(&opts).unwrap(), b.solve(&opts).unwrap());
    assert_eq!(sa.x, sb.x);
    assert_eq!(sa.p, sb.p);
}

#[test]
fn bad_body_fibres_are_refused_naming_the_body_and_key() {
    let err = |text: String| format!("{:#}", build_with_fibres(&text).err().expect("refused"));
    let own = "direction = [0.0, 1.0, 0.0]\nsheet = [0.0, 0.0, 1.0]\n";
    let e = err(FIBRES_SIDE_BY_SIDE.replace(own, "direction = [0.0, 0.0, 0.0]\n"));
    assert!(
        e.contains("body[1].fibres") && e.contains("body 'across'") && e.contains("direction"),
        "{e}"
    );
    // a sheet along the body's own fibre
    let e = err(FIBRES_SIDE_BY_SIDE.replace(
        own,
        "direction = [0.0, 1.0, 0.0]\nsheet = [0.0, 2.0, 0.0]\n",
    ));
    assert!(e.contains("body 'across'") && e.contains("parallel"), "{e}");
    // a field file that is not there
    let e = err(FIBRES_SIDE_BY_SIDE.replace(own, "field = \"missing.exf\"\n"));
    assert!(
        e.contains("body 'across'") && e.contains("missing.exf"),
        "{e}"
    );
    // the land-helix rule needs the body's mesh to be the Land ellipsoid
    let e = err(FIBRES_SIDE_BY_SIDE.replace(own, "rule = \"land-helix\"\n"));
    assert!(
        e.contains("body 'across'") && e.contains("land-ellipsoid"),
        "{e}"
    );
    // an unknown key: the file parser names it and its line
    let e = err(FIBRES_SIDE_BY_SIDE.replace(own, "direction = [0.0, 1.0, 0.0]\nspeed = 1.0\n"));
    assert!(e.contains("speed"), "{e}");
}
