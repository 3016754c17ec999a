//! `pennate solve` with an `[activation]` history (a quasi-static sequence):
//! every state written, the probe table against the closed-form stretch
//! history, a restart that continues the series byte for byte, bad histories
//! refused before any solve; and the shipped Land problem files.

mod common;
use common::*;

use std::path::Path;

/// A free 2 × 1 × 1 mm block (symmetry planes x0, y0, z0), fibres along x,
/// neo-Hookean c1 = 0.01 MPa, a Hill muscle twitching; the probe is the far
/// end's corner, whose x is twice the fibre stretch.
const TWITCH: &str = r#"
[mesh]
generator = "box"
size = [2.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "quadratic-lagrange"
[material]
law = "neo-hookean"
c1 = 0.01
[fibres]
direction = [1.0, 0.0, 0.0]
[active]
model = "hill"
sigma_max = 0.03
optimal_stretch = 0.95
[activation]
waveform = "twitch"
peak_time = 0.05
duration = 0.2
steps = 8
[[boundary]]
face = "x0"
fix = ["x"]
[[boundary]]
face = "y0"
fix = ["y"]
[[boundary]]
face = "z0"
fix = ["z"]
[solver]
load_steps = 4
[[probe]]
point = [2.0, 1.0, 1.0]
[output]
dir = "out"
"#;

/// The fibre stretch of the free block: the root of
/// `2c₁(1 − λ⁻³) + σ_max a f_L(λ) = 0` (tests/active.rs of pennate-mech).
fn exact_stretch(a: f64) -> f64 {
    let (c1, sigma, opt, gamma) = (0.01, 0.03, 0.95, 0.45);
    let g = |l: f64| {
        let r = l / opt - 1.0;
        2.0 * c1 * (1.0 - l.powi(-3)) + sigma * a * (-r * r / gamma).exp()
    };
    let (mut lo, mut hi) = (0.3f64, 1.0 + 1e-12);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if g(m) < 0.0 { lo = m } else { hi = m }
    }
    0.5 * (lo + hi)
}

fn csv_rows(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

#[test]
fn a_twitch_writes_every_state_and_follows_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("twitch.toml");
    std::fs::write(&p, TWITCH).unwrap();
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    assert!(err.contains("state 8/8"), "progress per state: {err}");
    let out = dir.path().join("out");
    for k in 0..=8 {
        for ext in ["exf", "vtu", "state"] {
            let f = out.join(format!("state_{k:04}.{ext}"));
            assert!(f.exists(), "{} missing", f.display());
        }
    }
    let pvd = std::fs::read_to_string(out.join("series.pvd")).unwrap();
    assert!(pvd.contains("timestep=\"0.025\" group=\"\" part=\"0\" file=\"state_0001.vtu\""));
    let vtu = std::fs::read_to_string(out.join("state_0002.vtu")).unwrap();
    assert!(vtu.contains("Name=\"TimeValue\"") && vtu.contains(">0.05</DataArray>"));
    let (head, rows) = csv_rows(&out.join("probes.csv"));
    assert_eq!(
        head,
        [
            "step",
            "time_s",
            "load",
            "activation",
            "probe1_x_mm",
            "probe1_y_mm",
            "probe1_z_mm"
        ]
    );
    assert_eq!(rows.len(), 9);
    for (k, r) in rows.iter().enumerate() {
        let t: f64 = r[1].parse().unwrap();
        assert!((t - 0.025 * k as f64).abs() < 1e-15);
        let a: f64 = r[3].parse().unwrap();
        let twitch = (t / 0.05) * (1.0 - t / 0.05).exp();
        assert!((a - twitch).abs() < 1e-15, "activation {a} vs {twitch}");
        let stretch = r[4].parse::<f64>().unwrap() / 2.0;
        let exact = exact_stretch(a);
        assert!(
            (stretch - exact).abs() < 1e-8,
            "t = {t}: λ {stretch} vs {exact}"
        );
    }
    let r = read_json(&out.join("result.json"));
    assert_eq!(r["sequence"]["solved"].as_u64(), Some(9));
    assert_eq!(r["active"]["model"].as_str(), Some("hill"));
    assert_eq!(r["states"].as_array().unwrap().len(), 9);
    // the EX file of a state carries its time
    let info = ok(&["mesh", "info", s(&out.join("state_0003.exf"))]);
    assert!(info.contains("time"), "{info}");
}

/// With `active.max_velocity` the Hill tension gains the force–velocity
/// factor of docs/problem-file.md at the backward-Euler fibre velocity
/// between consecutive rows: each state solves
/// `2c₁(1 − λ⁻³) + σ_max a f_L(λ) f_V((λ − λ_prev)/(Δt λ_opt v_max)) = 0`,
/// so the slowed fibre lags the static history while the twitch rises.
#[test]
fn a_twitch_with_force_velocity_solves_the_backward_euler_equation_per_state() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("twitch.toml");
    let text = TWITCH.replace(
        "optimal_stretch = 0.95\n",
        "optimal_stretch = 0.95\nmax_velocity = 1.0\n",
    );
    std::fs::write(&p, text).unwrap();
    let (success, _, err) = outcome(&["solve", s(&p), "-q"]);
    assert!(success, "{err}");
    let out = dir.path().join("out");
    let (_, rows) = csv_rows(&out.join("probes.csv"));
    let (c1, sigma, opt, gamma, vmax, k, fe) = (0.01, 0.03, 0.95, 0.45, 1.0, 0.25, 1.8);
    let col = |r: &Vec<String>, i: usize| r[i].parse::<f64>().unwrap();
    for i in 1..rows.len() {
        let (t, a, l) = (col(&rows[i], 1), col(&rows[i], 3), col(&rows[i], 4) / 2.0);
        let (t0, l0) = (col(&rows[i - 1], 1), col(&rows[i - 1], 4) / 2.0);
        let v = (l - l0) / ((t - t0) * opt * vmax);
        // Hill 1938 shortening, the C¹ eccentric hyperbola lengthening
        let fv = if v <= 0.0 {
            (1.0 + v) / (1.0 - v / k)
        } else {
            let sl = (1.0 + 1.0 / k) / (fe - 1.0);
            fe - (fe - 1.0) / (1.0 + sl * v)
        };
        let r = l / opt - 1.0;
        let g = 2.0 * c1 * (1.0 - l.powi(-3)) + sigma * a * (-r * r / gamma).exp() * fv;
        assert!(g.abs() < 1e-7, "t = {t}: residual {g} (λ {l}, v̂ {v})");
        if t <= 0.05 {
            assert!(l > exact_stretch(a) + 1e-3, "t = {t}: slowed, λ {l}");
        }
    }
    let r = read_json(&out.join("result.json"));
    assert_eq!(
        r["active"]["parameters"]["max_velocity"].as_f64(),
        Some(1.0)
    );
}

#[test]
fn a_restart_continues_the_series_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("twitch.toml");
    std::fs::write(&p, TWITCH).unwrap();
    let (success, _, err) = outcome(&["solve", s(&p), "-q"]);
    assert!(success, "{err}");
    let out = dir.path().join("out");
    let again = dir.path().join("again");
    let state = out.join("state_0003.state");
    let (success, _, err) = outcome(&[
        "solve",
        s(&p),
        "-q",
        "--restart",
        s(&state),
        "--out",
        s(&again),
    ]);
    assert!(success, "{err}");
    for k in 3..=8 {
        for ext in ["state", "exf", "vtu"] {
            let name = format!("state_{k:04}.{ext}");
            assert_eq!(
                std::fs::read(out.join(&name)).unwrap(),
                std::fs::read(again.join(&name)).unwrap(),
                "{name} differs after the restart"
            );
        }
    }
    assert!(!again.join("state_0002.state").exists());
    let (_, full) = csv_rows(&out.join("probes.csv"));
    let (_, rest) = csv_rows(&again.join("probes.csv"));
    assert_eq!(rest, full[3..]);
    // the restart must not overwrite its own state: another folder is required
    let e = fails(&["solve", s(&p), "-q", "--restart", s(&state)]);
    assert!(e.contains("--out"), "{e}");
}

#[test]
fn bad_activation_histories_are_refused_before_any_solve() {
    let table = |t: &str| {
        TWITCH.replace(
            "waveform = \"twitch\"\npeak_time = 0.05\nduration = 0.2\nsteps = 8",
            &format!("table = {t}"),
        )
    };
    for (toml, expect) in [
        (
            table("[[0.0, 0.0], [0.2, 1.0], [0.1, 0.5]]"),
            &["activation.table[2]", "increase"][..],
        ),
        (
            table("[[-0.1, 0.0], [0.2, 1.0]]"),
            &["activation.table[0]", "negative"],
        ),
        (
            table("[[0.0, 0.0], [0.2, 1.5]]"),
            &["activation.table[1]", "outside [0, 1]"],
        ),
        (
            table("[[0.0, nan], [0.2, 1.0]]"),
            &["activation.table[0]", "finite"],
        ),
        (
            TWITCH.replace("peak_time = 0.05", "peak_time = -0.05"),
            &["peak_time", "positive"],
        ),
        (
            TWITCH.replace("steps = 8", "times = [0.0, 0.1, 0.05]"),
            &["activation.times[2]"],
        ),
        (
            TWITCH.replace(
                "optimal_stretch = 0.95",
                "optimal_stretch = 0.95\nactivation = 1.0",
            ),
            &["active.activation", "remove"],
        ),
        (
            TWITCH.replace("sigma_max = 0.03", "t_ref = 0.03"),
            &["active.t_ref", "hill"],
        ),
        (
            TWITCH.replace(
                "optimal_stretch = 0.95",
                "optimal_stretch = 0.95\ncurvature = 0.3",
            ),
            &["active.curvature", "active.max_velocity"],
        ),
        (
            TWITCH.replace(
                "optimal_stretch = 0.95",
                "optimal_stretch = 0.95\nmax_velocity = 0",
            ),
            &["active.max_velocity", "positive"],
        ),
        (
            TWITCH
                .replace(
                    "model = \"hill\"\nsigma_max = 0.03\noptimal_stretch = 0.95\n",
                    "",
                )
                .replace("[active]\n", ""),
            &["[activation]", "[active]"],
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, &toml).unwrap();
        let e = fails(&["solve", s(&p)]);
        for x in expect {
            assert!(e.contains(x), "expected `{x}` in: {e}");
        }
        assert!(!dir.path().join("out").exists(), "no output on error: {e}");
    }
}

/// A shipped Land problem file on a coarser mesh (the 8 × 6 × 2 mesh of
/// pennate-mech's tests/land_ellipsoid.rs, so the numbers compare), through
/// `pennate solve`: (endocardial, epicardial) apex z from the probes.
fn land_apices(file: &str, elements: &str) -> (f64, f64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/land");
    let text = std::fs::read_to_string(root.join(file)).unwrap();
    let line = text.lines().find(|l| l.starts_with("elements = ")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(file);
    std::fs::write(&p, text.replace(line, &format!("elements = {elements}"))).unwrap();
    let out = dir.path().join("out");
    let (success, _, err) = outcome(&["solve", s(&p), "-q", "--out", s(&out)]);
    assert!(success, "{err}");
    let r = read_json(&out.join("result.json"));
    let z = |k: usize| r["probes"][k]["deformed"][2].as_f64().unwrap();
    (z(0), z(1))
}

/// Problem 3 (finsberg/mechbench converged −12.347 / −15.452 mm; its coarsest
/// full 3-D mesh −11.849 / −15.406): the 8 × 6 × 2 mesh gives −11.913 /
/// −15.440 mm in pennate-mech's own test; the problem file must reproduce it.
#[test]
fn the_land_problem_3_file_contracts_the_ventricle_to_the_published_apex() {
    let (endo, epi) = land_apices("land_p3.toml", "[8, 6, 2]");
    assert!((endo - (-11.913)).abs() < 5e-3, "endocardial apex {endo}");
    assert!((epi - (-15.440)).abs() < 5e-3, "epicardial apex {epi}");
    assert!((endo - (-12.347)).abs() < 0.5 && (epi - (-15.452)).abs() < 0.05);
}

/// Problem 3 on four layers (benches/land/land_p3_four_layers.toml: the
/// O-grid apex and `solver.volumetric_stabilisation = 0.06` MPa), run here
/// on 8 × 6 × 2: the file's penalty reaches the solver — the apex is
/// pennate-mech's κ_s result on that mesh (−12.109 / −15.544 mm, from
/// `run_stabilised` in tests/land_ellipsoid.rs), not the plain capped mesh's
/// −12.029 / −15.486 (`land_problem_3_with_a_capped_apex`).
#[test]
fn the_four_layer_problem_3_file_solves_with_its_volumetric_stabilisation() {
    let (endo, epi) = land_apices("land_p3_four_layers.toml", "[8, 6, 2]");
    assert!((endo - (-12.109)).abs() < 5e-3, "endocardial apex {endo}");
    assert!((epi - (-15.544)).abs() < 5e-3, "epicardial apex {epi}");
    assert!((endo - (-12.029)).abs() > 0.02 && (epi - (-15.486)).abs() > 0.02);
}

/// Problem 2 (converged −26.612 / −28.279 mm): the 8 × 6 × 2 mesh gives
/// −26.718 / −28.372 mm in pennate-mech's test.
#[test]
fn the_land_problem_2_file_inflates_the_ventricle_to_the_published_apex() {
    let (endo, epi) = land_apices("land_p2.toml", "[8, 6, 2]");
    assert!((endo - (-26.718)).abs() < 5e-3, "endocardial apex {endo}");
    assert!((epi - (-28.372)).abs() < 5e-3, "epicardial apex {epi}");
}
