//! The contracted spindle on bone (`benches/contact/spindle_contracted_on_bone.toml`,
//! docs/notes/contact.md, seventh session): with the plain neo-Hookean form
//! W = c1 (I1 − 3) every discrete equilibrium of this 4 × 1 × 4 tricubic
//! Hermite / trilinear pressure mesh is a saddle (the reduced tangent,
//! [`pennate_mech::Stability`], has negative eigenvalues from the unloaded
//! reference on) and Newton stalls at load 0.52 once the tibia presses; with
//! the isochoric form (the same law at J = 1) the reduced tangent is positive
//! definite and the case reaches full load.

use std::path::Path;

use pennate_mech::{ContactRelaxation, Level, Solution, Solver, SolverOptions, Stability};
use pennate_project::problem::{BuiltProblem, ProblemFile};

fn bench_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/contact")
}

/// The bench as shipped (`isochoric = true`) or in the plain form, with or
/// without its contact pair and active term.
fn contracted(isochoric: bool, contact: bool, active: bool) -> (Solver, BuiltProblem) {
    let dir = bench_dir();
    let mut text = std::fs::read_to_string(dir.join("spindle_contracted_on_bone.toml")).unwrap();
    assert!(
        text.contains("\nisochoric = true\n"),
        "the bench is isochoric"
    );
    if !isochoric {
        text = text.replace("\nisochoric = true\n", "\n");
    }
    let (mut built, _) = ProblemFile::parse(&text).unwrap().build(&dir).unwrap();
    if !active {
        built.problem.active = None;
    }
    let mut s = Solver::new(built.problem.clone()).unwrap();
    if contact {
        for pair in built.contacts.clone() {
            s.add_contact(pair).unwrap();
        }
    }
    (s, built)
}

/// The unloaded reference (load 0) and its reduced spectrum.
fn unloaded(isochoric: bool) -> Stability {
    let (mut s, built) = contracted(isochoric, false, false);
    let sol = s.solve_to(Level::default(), &built.options).unwrap();
    s.stability(&sol.x, &sol.p, sol.level).unwrap()
}

/// At the unloaded reference the plain form's mixed tangent carries the
/// hydrostatic stress in p = 2c1, which leaves the displacement block the
/// linear-elastic one with μ = 2c1 and λ = −2c1: negative on the tricubic
/// Hermite modes whose divergence the trilinear pressure does not test (the
/// probe below: 9 negative of 479, the softest mode mostly D123 and D13
/// parameters). The isochoric form's block there is 2μ|dev ε|², positive
/// semi-definite on every displacement, so no reduced eigenvalue can be
/// negative (the closed-form reason, independent of the eigensolver).
#[test]
fn the_plain_form_is_a_discrete_saddle_at_the_reference_and_the_isochoric_form_is_not() {
    let plain = unloaded(false);
    let iso = unloaded(true);
    // 504 free displacement unknowns, 25 pressures of full rank
    assert_eq!(plain.dimension, 479);
    assert_eq!(iso.dimension, 479);
    assert!(plain.negative >= 5, "{plain:?}");
    assert!(
        plain.smallest_scaled[0] < -0.1,
        "{:?}",
        plain.smallest_scaled
    );
    // Sylvester: the raw and the Jacobi-scaled spectra have one inertia
    assert!(plain.smallest[0] < 0.0);
    assert_eq!(iso.negative, 0, "{:?}", iso.smallest_scaled);
    assert!(iso.smallest[0] > 0.0 && iso.smallest_scaled[0] > 0.0);
    assert!(iso.is_stable() && !plain.is_stable());
}

/// A failed continuation says whether its last converged state was a saddle:
/// from the state at load 0.25 (converged), a step to full load allowed one
/// Newton iteration fails; the plain form's message names the negative
/// eigenvalues and the remedy, the isochoric form's carries no such note.
#[test]
fn a_failed_step_from_a_saddle_says_so() {
    let tight = |opts: &SolverOptions| SolverOptions {
        max_iterations: 1,
        min_step: 0.3,
        ..opts.clone()
    };
    let mut messages = Vec::new();
    for isochoric in [false, true] {
        let (mut s, built) = contracted(isochoric, false, false);
        let start = s.solve_to(s.ramp_level(0.25), &built.options).unwrap();
        let err = s
            .solve_next(&start, s.ramp_level(1.0), &tight(&built.options))
            .unwrap_err();
        let pennate_mech::MechError::StepFailed { unstable, .. } = &err else {
            panic!("expected a failed step: {err}");
        };
        messages.push((unstable.as_ref().map(|u| u.to_string()), err.to_string()));
    }
    let (plain, plain_msg) = &messages[0];
    let plain = plain
        .as_deref()
        .unwrap_or_else(|| panic!("no note: {plain_msg}"));
    assert!(plain.contains("not a stable equilibrium"), "{plain_msg}");
    assert!(plain.contains("negative eigenvalue"), "{plain_msg}");
    assert!(plain.contains("isochoric = true"), "{plain_msg}");
    assert!(plain_msg.ends_with(plain), "{plain_msg}");
    let (iso, iso_msg) = &messages[1];
    assert!(iso.is_none(), "{iso_msg}");
    assert!(
        iso_msg.ends_with("check the boundary conditions"),
        "{iso_msg}"
    );
}

fn ends_and_contact(s: &Solver, built: &BuiltProblem, sol: &Solution) -> ([f64; 3], [f64; 3]) {
    let origin = s.reaction(sol, &built.faces["origin"]);
    let insertion = s.reaction(sol, &built.faces["insertion"]);
    let ends = std::array::from_fn(|c| origin[c] + insertion[c]);
    let contact = s.contact_report(sol).first().map_or([0.0; 3], |r| r.force);
    (ends, contact)
}

/// The shipped bench reaches full load and full activation: no penetration
/// beyond the pair's tolerance (1e-3 mm), volume kept, the end reactions
/// balancing the contact force, and a stable final state.
#[test]
fn the_contracted_spindle_reaches_full_load_against_the_tibia() {
    let (mut s, built) = contracted(true, true, true);
    let sol = s.solve(&built.options).unwrap();
    assert_eq!(sol.level, s.ramp_level(1.0));
    assert_eq!(sol.level.activation, 1.0);
    let r = &s.contact_report(&sol)[0];
    assert!(r.force[0] < -0.01, "the tibia pushes in −x: {:?}", r.force);
    assert!(r.max_penetration <= 1e-3, "{}", r.max_penetration);
    assert!(r.contact_area > 1.0, "{}", r.contact_area);
    let v0 = s.reference_volume();
    let dv = (s.deformed_volume(&sol) - v0) / v0;
    assert!(dv.abs() < 1e-9, "volume change {dv:e}");
    let (ends, contact) = ends_and_contact(&s, &built, &sol);
    for c in 0..3 {
        let balance = ends[c] + contact[c];
        assert!(balance.abs() < 1e-9, "component {c}: {ends:?} {contact:?}");
    }
    let st = s.stability(&sol.x, &sol.p, sol.level).unwrap();
    assert!(st.is_stable(), "{:?}", st.smallest_scaled);
}

/// The cost of contact on the contracted case, in Newton iterations
/// (deterministic, unlike time). Measured: 14 with the tibia against 8
/// without (1.75×; the issue asks < 2×). The eighth session's 18 (2.25×)
/// lost the full-tolerance pass of the intermediate load step (its state
/// is only the next step's start, not returned or written) and the last quadratic iteration(s) of the Uzawa
/// loop's passes before an update (`UZAWA_PASS_TOLERANCE` 1e-4 → 1e-2);
/// docs/notes/contact.md, ninth session. A guard against regressions at
/// the measured cost and of the criterion (in iterations), and
/// that the state returned still meets the solve's tolerance.
#[test]
fn contact_costs_at_most_the_measured_iterations_of_the_contracted_spindle() {
    let (mut free, built) = contracted(true, false, true);
    let n_free = free.solve(&built.options).unwrap().history.len();
    let (mut pressed, built) = contracted(true, true, true);
    let sol = pressed.solve(&built.options).unwrap();
    let n_contact = sol.history.len();
    eprintln!("{n_contact} Newton iterations with contact, {n_free} without");
    assert!(
        n_contact <= 14 && n_free <= 8,
        "{n_contact} Newton iterations with contact, {n_free} without (measured 14 and 8)"
    );
    assert!(
        n_contact < 2 * n_free,
        "the issue's criterion, fewer than twice the free solve's Newton iterations: \
         {n_contact} with contact, {n_free} without"
    );
    // the intermediate load step may end at the Uzawa loop's loose 1e-2; the
    // state returned must meet the solve's own tolerance (the force residual
    // against the force scale, which is at least the largest reaction norm
    // seen, here measured against the end reactions' magnitude; the volume
    // residual against the volume)
    let last = sol.history.last().unwrap();
    assert_eq!(last.load, 1.0);
    let tol = built.options.tolerance;
    let origin = pressed.reaction(&sol, &built.faces["origin"]);
    let insertion = pressed.reaction(&sol, &built.faces["insertion"]);
    let norm = |v: [f64; 3]| v.iter().map(|c| c * c).sum::<f64>().sqrt();
    let f_scale = norm(origin).max(norm(insertion));
    let v0 = pressed.reference_volume();
    eprintln!(
        "final record: force residual {:.3e} N ({:.2e} of the end reaction {f_scale:.3e} N), \
         volume residual {:.2e} of the volume, tolerance {tol:e}",
        last.residual_force,
        last.residual_force / f_scale,
        last.residual_volume / v0
    );
    assert!(
        last.residual_force <= tol * f_scale && last.residual_volume <= tol * v0,
        "final state off the tolerance {tol:e}: force residual {} N against the end reaction \
         {f_scale} N, volume residual {} mm³",
        last.residual_force,
        last.residual_volume
    );
}

/// The shipped bench solved with `relaxation` of the Uzawa updates: the
/// solution, its contact force (N), penetration (mm) and the balance error
/// of the end reactions against the contact force (N, largest component).
fn solved_with(relaxation: ContactRelaxation) -> (Solution, [f64; 3], f64, f64) {
    let (mut s, built) = contracted(true, true, true);
    s.set_contact_relaxation(relaxation);
    let sol = s.solve(&built.options).unwrap();
    let r = &s.contact_report(&sol)[0];
    let (ends, contact) = ends_and_contact(&s, &built, &sol);
    let balance = (0..3).fold(0.0f64, |m, c| m.max((ends[c] + contact[c]).abs()));
    let v0 = s.reference_volume();
    assert!(((s.deformed_volume(&sol) - v0) / v0).abs() < 1e-9);
    (sol, r.force, r.max_penetration, balance)
}

/// Aitken's relaxation of the multiplier updates (the default) reaches the
/// fixed point plain Uzawa reaches — the same stopping test, so the contact
/// forces agree to what the gap tolerance leaves free — in fewer Newton
/// iterations; both keep the penetration within the pair's 1e-3 mm and
/// balance the reactions.
#[test]
fn aitken_relaxation_reaches_plain_uzawas_contact_in_fewer_iterations() {
    let (plain, f_plain, pen_plain, bal_plain) = solved_with(ContactRelaxation::Plain);
    let (aitken, f_aitken, pen_aitken, bal_aitken) = solved_with(ContactRelaxation::Aitken);
    eprintln!(
        "plain {} iterations {f_plain:?} N pen {pen_plain:e}; aitken {} iterations \
         {f_aitken:?} N pen {pen_aitken:e}",
        plain.history.len(),
        aitken.history.len()
    );
    assert!(pen_plain <= 1e-3 && pen_aitken <= 1e-3);
    assert!(
        bal_plain < 1e-9 && bal_aitken < 1e-9,
        "{bal_plain:e} {bal_aitken:e}"
    );
    let size = f_plain.iter().map(|v| v * v).sum::<f64>().sqrt();
    let diff = (0..3)
        .map(|c| (f_plain[c] - f_aitken[c]).powi(2))
        .sum::<f64>()
        .sqrt();
    // a pressed point's gap may be anywhere within ±1e-3 mm at either stop:
    // at ε = 0.05 MPa/mm that is ±5e-5 MPa on ~11 mm² of contact, ≲ 6e-4 N
    // summed with one sign (1 % of the force); measured far less
    assert!(diff < 1e-2 * size, "{f_plain:?} vs {f_aitken:?}");
    assert!(aitken.history.len() < plain.history.len());
}

/// Which kinds of nodal parameter carry most of the softest mode.
fn mode_kind(s: &Solver, st: &Stability) -> String {
    let r = s.reference();
    let mut by_label = [0.0f64; 8];
    for n in 0..s.mesh().node_count() {
        for (dof, _c, label, _v) in r.node_parameters(n) {
            by_label[label as usize] += st.softest_mode[dof].powi(2);
        }
    }
    let names = ["value", "D1", "D2", "D12", "D3", "D13", "D23", "D123"];
    let mut k: Vec<usize> = (0..8).collect();
    k.sort_by(|a, b| by_label[*b].total_cmp(&by_label[*a]));
    format!(
        "{} {:.2}, {} {:.2}",
        names[k[0]], by_label[k[0]], names[k[1]], by_label[k[1]]
    )
}

fn report(s: &Solver, sol: &Solution, tag: &str) {
    let st = s.stability(&sol.x, &sol.p, sol.level).unwrap();
    println!(
        "{tag} load {:.4}: negative {} of {}, smallest raw {:.3e} {:.3e} {:.3e} (largest {:.3e}), \
         scaled {:.3e} {:.3e} {:.3e} (largest {:.3e}); softest mode {}",
        sol.level.load,
        st.negative,
        st.dimension,
        st.smallest[0],
        st.smallest[1],
        st.smallest[2],
        st.largest,
        st.smallest_scaled[0],
        st.smallest_scaled[1],
        st.smallest_scaled[2],
        st.largest_scaled,
        mode_kind(s, &st)
    );
}

/// The reduced spectrum along the load path (the numbers of the notes):
/// each form, with and without the tibia and the Hill term, stepped by
/// `solve_next` through the loads below.
#[test]
#[ignore = "probe: prints the spectrum along the load path (minutes)"]
fn probe_the_reduced_spectrum_along_the_load_path() {
    let loads = [
        0.0, 0.1, 0.2, 0.3, 0.4, 0.45, 0.5, 0.51, 0.515, 0.519, 0.52, 0.53, 0.6, 0.8, 1.0,
    ];
    let forms = [true, false];
    for isochoric in forms {
        for (contact, active) in [(true, true), (false, true), (true, false), (false, false)] {
            let (mut s, built) = contracted(isochoric, contact, active);
            let opts: SolverOptions = built.options.clone();
            let tag = format!("isochoric {isochoric} contact {contact} active {active}");
            let mut prev: Option<Solution> = None;
            for &l in &loads {
                let level = s.ramp_level(l);
                let sol = match &prev {
                    None => s.solve_to(level, &opts),
                    Some(p) => s.solve_next(p, level, &opts),
                };
                match sol {
                    Ok(sol) => {
                        report(&s, &sol, &tag);
                        prev = Some(sol);
                    }
                    Err(e) => {
                        println!("{tag} load {l}: failed: {e}");
                        break;
                    }
                }
            }
        }
    }
}

/// The shipped bench (isochoric, tibia, Hill) on `along × 1 × around`
/// elements.
fn refined(along: usize, around: usize) -> (Solver, BuiltProblem) {
    let dir = bench_dir();
    let text = std::fs::read_to_string(dir.join("spindle_contracted_on_bone.toml")).unwrap();
    assert!(text.contains("\nelements = [4, 1, 4]\n"));
    let text = text.replace(
        "\nelements = [4, 1, 4]\n",
        &format!("\nelements = [{along}, 1, {around}]\n"),
    );
    let (built, _) = ProblemFile::parse(&text).unwrap().build(&dir).unwrap();
    let mut s = Solver::new(built.problem.clone()).unwrap();
    for pair in built.contacts.clone() {
        s.add_contact(pair).unwrap();
    }
    (s, built)
}

/// The refined spindle (default 8 × 1 × 8; `SPINDLE_SIZES=4x4,6x6,8x8`)
/// stepped by `solve_next` in load steps of 0.05 (`SPINDLE_STEP`) reaches
/// full load with no step cut: before Aitken's relaxation of the multiplier
/// updates the 8 × 1 × 8 mesh ran out of its 25 updates four times in each
/// of the steps to 0.70 and 0.75 (the gap stuck at 1.2e-3 mm against the
/// tolerance 1e-3 mm; docs/notes/contact.md, eighth session). At full load:
/// penetration within the tolerance, volume kept, reactions balancing the
/// contact force. Prints each load's iterations, contact and volume change
/// (`SPINDLE_SPECTRUM`: the reduced spectrum too).
#[test]
#[ignore = "the contracted spindle under refinement (minutes)"]
fn the_refined_contracted_spindle_reaches_full_load_without_a_cut() {
    let sizes: Vec<(usize, usize)> = std::env::var("SPINDLE_SIZES")
        .unwrap_or_else(|_| "8x8".into())
        .split(',')
        .map(|s| {
            let (a, b) = s.split_once('x').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    let step: f64 = std::env::var("SPINDLE_STEP").map_or(0.05, |s| s.parse().unwrap());
    let spectrum = std::env::var("SPINDLE_SPECTRUM").is_ok();
    for (along, around) in sizes {
        let (mut s, built) = refined(along, around);
        let opts = built.options.clone();
        let tag = format!("{along}x1x{around} ({} unknowns)", s.unknowns());
        let mut prev = s.solve_to(Level::default(), &opts).unwrap();
        let mut load = 0.0;
        while load < 1.0 - 1e-12 {
            load = (load + step).min(1.0);
            let sol = s
                .solve_next(&prev, s.ramp_level(load), &opts)
                .unwrap_or_else(|e| panic!("{tag} load {load:.3}: {e}"));
            let r = &s.contact_report(&sol)[0];
            let v0 = s.reference_volume();
            let dv = (s.deformed_volume(&sol) - v0) / v0;
            println!(
                "{tag} load {load:.3}: {} iterations, {} cuts; force {:?} N, penetration \
                 {:.3e} mm, area {:.3} mm², dV/V {dv:.1e}",
                sol.history.len(),
                sol.cuts,
                r.force,
                r.max_penetration,
                r.contact_area,
            );
            assert_eq!(sol.cuts, 0, "{tag} load {load:.3}: {:?}", sol.cut_reasons);
            if spectrum {
                report(&s, &sol, &tag);
            }
            prev = sol;
        }
        let r = &s.contact_report(&prev)[0];
        assert!(r.max_penetration <= 1e-3, "{tag}: {}", r.max_penetration);
        let v0 = s.reference_volume();
        assert!(((s.deformed_volume(&prev) - v0) / v0).abs() < 1e-9);
        let (ends, contact) = ends_and_contact(&s, &built, &prev);
        for c in 0..3 {
            assert!(
                (ends[c] + contact[c]).abs() < 1e-9,
                "{tag}: {ends:?} {contact:?}"
            );
        }
    }
}

/// `[solver] contact_relaxation`: read (default Aitken), and a misspelt
/// value refused with the key named.
#[test]
fn the_contact_relaxation_key_is_read_and_checked() {
    let dir = bench_dir();
    let text = std::fs::read_to_string(dir.join("spindle_contracted_on_bone.toml")).unwrap();
    let with = |value: &str| {
        let t = text.replace(
            "[solver]\n",
            &format!("[solver]\ncontact_relaxation = \"{value}\"\n"),
        );
        ProblemFile::parse(&t).and_then(|p| p.build(&dir))
    };
    let default = ProblemFile::parse(&text).unwrap().build(&dir).unwrap().0;
    assert_eq!(default.contact_relaxation, ContactRelaxation::Aitken);
    assert_eq!(
        with("none").unwrap().0.contact_relaxation,
        ContactRelaxation::Plain
    );
    assert_eq!(
        with("aitken").unwrap().0.contact_relaxation,
        ContactRelaxation::Aitken
    );
    let err = match with("fast") {
        Ok(_) => panic!("`fast` was accepted"),
        Err(e) => format!("{e:#}"),
    };
    assert!(err.contains("solver.contact_relaxation = `fast`"), "{err}");
    let (s, _) = contracted(true, true, true);
    assert_eq!(s.contact_relaxations(), [Some(ContactRelaxation::Aitken)]);
}

/// `[solver] contact_relaxation` where no augmented-Lagrangian pair has a
/// rigid master (no contact: the free twin; the tibia as a penalty pair)
/// would do nothing: refused before any solve, naming the key and why.
#[test]
fn contact_relaxation_without_an_augmented_rigid_pair_is_refused() {
    let dir = bench_dir();
    let key = "[solver]\ncontact_relaxation = \"none\"\n";
    let free = std::fs::read_to_string(dir.join("spindle_contracted_free.toml")).unwrap();
    let on_bone = std::fs::read_to_string(dir.join("spindle_contracted_on_bone.toml")).unwrap();
    let penalty = on_bone.replace("penalty = 0.05\n", "penalty = 0.05\nmethod = \"penalty\"\n");
    assert_ne!(penalty, on_bone);
    for text in [free, penalty.clone()] {
        assert!(ProblemFile::parse(&text).unwrap().build(&dir).is_ok());
        let text = text.replace("[solver]\n", key);
        let err = match ProblemFile::parse(&text).and_then(|p| p.build(&dir)) {
            Ok(_) => panic!("contact_relaxation accepted without an augmented rigid pair"),
            Err(e) => format!("{e:#}"),
        };
        assert!(
            err.contains("solver.contact_relaxation = `none`")
                && err.contains("remove solver.contact_relaxation"),
            "{err}"
        );
    }
    let (built, _) = ProblemFile::parse(&penalty).unwrap().build(&dir).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    for pair in built.contacts {
        s.add_contact(pair).unwrap();
    }
    assert_eq!(s.contact_relaxations(), [None]);
}
