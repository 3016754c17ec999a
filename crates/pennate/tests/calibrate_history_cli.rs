//! `pennate calibrate` against force histories over time (issue 11 §3): the
//! synthetic measurements are two isometric twitches that `pennate solve`
//! computes with known Hill parameters (σ_max = 0.25 MPa, λ_opt = 1.05) on a
//! block held at its length and at 1.1 of it; the calibration, started 40 % /
//! 14 % off, recovers both. Independent check of the data: at the reference
//! length the block stays in its reference state, so the force is
//! σ_max a(t) f_L(1) A exactly.

use std::path::Path;

mod common;
use common::*;

const SIGMA_MAX: f64 = 0.25;
const OPTIMAL_STRETCH: f64 = 1.05;
const TIMES: [f64; 4] = [0.0, 0.025, 0.05, 0.1];

/// The block with a Hill muscle and a twitch; `extra` is appended (the end's
/// boundary, probes).
fn problem(sigma_max: f64, optimal_stretch: f64, extra: &str) -> String {
    format!(
        r#"[mesh]
generator = "box"
size = [10.0, 4.0, 4.0]
elements = [3, 1, 1]
basis = "quadratic-lagrange"
[material]
law = "pole-zero"
preset = "human1"
a = [0.3, 0.8, 0.8, 0.8, 0.8, 0.8]
[fibres]
direction = [1.0, 0.0, 0.0]
[active]
model = "hill"
sigma_max = {sigma_max}
optimal_stretch = {optimal_stretch}
[activation]
waveform = "twitch"
peak_time = 0.05
times = [0.0, 0.025, 0.05, 0.1]
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[solver]
load_steps = 2
{extra}"#
    )
}

/// The x1 end held at `dx` mm (as a problem's or a position's boundary).
fn end(table: &str, dx: f64) -> String {
    format!("[[{table}]]\nface = \"x1\"\nfix = [\"y\", \"z\"]\ndisplacement = {{ x = {dx} }}\n")
}

/// The measured force history (s, N) on x1 of the true block held at `dx`.
fn measured(dir: &Path, dx: f64, name: &str) -> Vec<[f64; 2]> {
    let extra = format!("{}[[probe]]\nreaction = \"x1\"\n", end("boundary", dx));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, problem(SIGMA_MAX, OPTIMAL_STRETCH, &extra)).unwrap();
    let out = dir.join(name);
    let (ok, _, err) = outcome(&[
        "solve",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            [c[1], c[4]]
        })
        .collect()
}

#[test]
fn force_histories_recover_sigma_max_and_the_optimal_stretch() {
    let dir = tempfile::tempdir().unwrap();
    let rest = measured(dir.path(), 0.0, "rest");
    let long = measured(dir.path(), 1.0, "long");
    // independent truth at the reference length: σ_max a(t) f_L(1) A
    let f_l = (-(1.0 / OPTIMAL_STRETCH - 1.0f64).powi(2) / 0.45).exp();
    for (&[t, f], &t_expect) in rest.iter().zip(&TIMES) {
        assert_eq!(t, t_expect);
        let r = t / 0.05;
        let a = if t > 0.0 { r * (1.0 - r).exp() } else { 0.0 };
        let exact = SIGMA_MAX * a * f_l * 16.0;
        assert!(
            (f - exact).abs() < 1e-8 * exact.max(1e-3),
            "{f} N vs {exact} N"
        );
    }
    std::fs::write(dir.path().join("base.toml"), problem(0.15, 0.9, "")).unwrap();
    let mut calib = String::from("problem = \"base.toml\"\n");
    for (name, dx, h) in [("rest", 0.0, &rest), ("long", 1.0, &long)] {
        let pairs: Vec<String> = h.iter().map(|[t, f]| format!("[{t:?}, {f:e}]")).collect();
        calib += &format!(
            "[[position]]\nname = \"{name}\"\n{}[position.target]\nforce_history = [{}]\nreaction = \"x1\"\ndirection = [1.0, 0.0, 0.0]\n",
            end("position.boundary", dx),
            pairs.join(", ")
        );
    }
    calib += "[[parameter]]\nname = \"sigma_max\"\nlower = 0.01\nupper = 1.0\nstart = 0.15\n";
    calib += "[[parameter]]\nname = \"optimal_stretch\"\nlower = 0.7\nupper = 1.4\nstart = 0.9\n";
    let path = dir.path().join("calib.toml");
    std::fs::write(&path, &calib).unwrap();
    let out = dir.path().join("cal");
    let (ok, _, err) = outcome(&[
        "calibrate",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(ok, "{err}\n{calib}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    for (n, truth) in [
        ("sigma_max", SIGMA_MAX),
        ("optimal_stretch", OPTIMAL_STRETCH),
    ] {
        let v = r["parameters"][n]["fitted"].as_f64().unwrap();
        assert!(((v - truth) / truth).abs() < 1e-5, "{n}: {v} vs {truth}");
    }
    // the per-position table shows each history: the row of the entry of
    // largest measured force (marked †) and every entry, measured as given,
    // simulated at the fit (the truth: errors far below the forces)
    let md = std::fs::read_to_string(out.join("positions.md")).unwrap();
    let ev = &r["evaluation"]["positions"];
    for (p, (name, h)) in [("rest", &rest), ("long", &long)].iter().enumerate() {
        let (k_peak, peak) = h
            .iter()
            .enumerate()
            .max_by(|a, b| a.1[1].abs().total_cmp(&b.1[1].abs()))
            .map(|(k, e)| (k, e[1]))
            .unwrap();
        let (table, entries) = md.split_once("Every entry").expect("the history table");
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| {name} | 0 | – |")))
            .unwrap_or_else(|| panic!("no row for {name}:\n{md}"));
        assert!(row.contains(&format!("{peak:.4} †")), "{row}\n{md}");
        for (k, &[_, f]) in h.iter().enumerate() {
            let line = entries
                .lines()
                .find(|l| l.starts_with(&format!("| {name} | {k} | ")))
                .unwrap_or_else(|| panic!("no entry {k} of {name}:\n{md}"));
            let c: Vec<f64> = line
                .split('|')
                .skip(3)
                .take(3)
                .map(|v| v.trim().parse().unwrap())
                .collect();
            assert!(
                (c[1] - f).abs() < 1e-4 && (c[0] - f).abs() < 1e-3 * peak,
                "{line}"
            );
            let j = &ev[p]["force_history"][k];
            assert_eq!(j["entry"].as_u64(), Some(k as u64));
            assert_eq!(j["measured_N"].as_f64(), Some(f), "{j}");
            let sim = j["simulated_N"].as_f64().unwrap();
            assert!((sim - f).abs() < 1e-5 * peak, "{name}[{k}]: {sim} vs {f}");
        }
        assert!(k_peak > 0);
    }

    // a time that is not a solve time is refused with the entry named
    let bad = calib.replacen("[0.025,", "[0.03,", 1);
    std::fs::write(&path, bad).unwrap();
    let (ok, _, err) = outcome(&["calibrate", path.to_str().unwrap(), "-q"]);
    assert!(!ok);
    assert!(
        err.contains("force_history[1]") && err.contains("not a solve time"),
        "{err}"
    );
    // a velocity-dependent tension is refused: the objective solves only
    // the measured times' states and has no time steps for it
    let fast = problem(0.15, 0.9, "").replace(
        "optimal_stretch = 0.9\n",
        "optimal_stretch = 0.9\nmax_velocity = 5.0\n",
    );
    assert!(fast.contains("max_velocity"));
    std::fs::write(dir.path().join("base.toml"), fast).unwrap();
    std::fs::write(&path, &calib).unwrap();
    let (ok, _, err) = outcome(&["calibrate", path.to_str().unwrap(), "-q"]);
    assert!(!ok);
    assert!(
        err.contains("force_history") && err.contains("max_velocity"),
        "{err}"
    );
}
