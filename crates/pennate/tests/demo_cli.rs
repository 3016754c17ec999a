//! `pennate demo` — the README's first command — end to end, as a user runs it
//! from a fresh folder with a relative `--out`: the whole chain runs, the
//! recovered parameters are within 5 % of the truth (issue 6), the report is
//! written, the calibrated muscle contracts isometrically (issue 11 §4: force
//! over time, the reactions at both ends balance, the report's two PNGs), and
//! a second run skips every stage whose inputs did not change.

mod common;
use common::pennate;

#[test]
fn the_demo_recovers_the_truth_and_a_second_run_skips_its_stages() {
    let dir = tempfile::tempdir().unwrap();
    let run = || {
        pennate()
            .current_dir(dir.path())
            .args(["demo", "--out", "demo"])
            .output()
            .unwrap()
    };
    let first = run();
    assert!(
        first.status.success(),
        "demo failed:\n{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let out = dir.path().join("demo");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let worst = summary["largest_relative_error"].as_f64().unwrap();
    assert!(
        worst < 0.05,
        "recovered parameters {worst:.3} off: {summary}"
    );
    for (name, p) in summary["parameters"].as_object().unwrap() {
        let (t, r) = (
            p["truth"].as_f64().unwrap(),
            p["recovered"].as_f64().unwrap(),
        );
        assert!(
            ((r - t) / t).abs() < 0.05,
            "{name}: truth {t}, recovered {r}"
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("k11") && report.contains("standard error"));
    for f in [
        "report.html",
        "calibration/calibration.json",
        "fibres/muscle.exf",
        "surface/muscle.vtu",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    contraction_checks(&out, &report);

    let second = run();
    assert!(second.status.success());
    let log = String::from_utf8_lossy(&second.stderr);
    for stage in [
        "dti",
        "surface",
        "fibres",
        "calibration",
        "sensitivity",
        "contraction",
    ] {
        assert!(
            log.contains(&format!("== {stage}: up to date, skipped")),
            "stage {stage} was redone:\n{log}"
        );
    }

    // issue 16 §2: the fingerprints hold no absolute path, so a copied run
    // folder is up to date where it lands (before, every stage was redone)
    let copied = std::process::Command::new("cp")
        .args(["-r", "demo", "moved"])
        .current_dir(dir.path())
        .status()
        .unwrap();
    assert!(copied.success());
    let third = pennate()
        .current_dir(dir.path())
        .args(["demo", "--out", "moved"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&third.stderr);
    assert!(third.status.success(), "{log}");
    for stage in ["dti", "surface", "fibres", "calibration", "sensitivity"] {
        assert!(
            log.contains(&format!("== {stage}: up to date, skipped")),
            "stage {stage} was redone in the copied folder:\n{log}"
        );
    }
    let hidden: Vec<String> = common::listing(&dir.path().join("moved"))
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");

    // the folder reused after [contraction] was removed from the subject
    // file: the earlier contraction is neither kept nor reported
    let moved = dir.path().join("moved");
    let toml = moved.join("subject/subject.toml");
    let text = std::fs::read_to_string(&toml).unwrap();
    let (a, b) = (
        text.find("[contraction]").unwrap(),
        text.find("# known truth").unwrap(),
    );
    std::fs::write(&toml, format!("{}{}", &text[..a], &text[b..])).unwrap();
    let fourth = pennate()
        .args(["run"])
        .arg(&toml)
        .arg("--out")
        .arg(&moved)
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&fourth.stderr);
    assert!(fourth.status.success(), "{log}");
    assert!(log.contains("removed the earlier stage"), "{log}");
    assert!(!moved.join("contraction").exists());
    let report = std::fs::read_to_string(moved.join("report.md")).unwrap();
    assert!(!report.contains("contraction"), "{report}");
    for png in ["contraction_force.png", "contraction_fibre_strain.png"] {
        assert!(!moved.join("report").join(png).exists(), "{png} kept");
    }
    assert!(report.contains("k11"), "{report}");
}

/// Issue 16 §1 for `pennate run`: a subject whose input lies where a stage
/// writes (here its surface points inside OUT/surface) is refused before any
/// stage runs, and the input is left as it was.
#[test]
fn a_subject_input_inside_a_stage_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let subject = dir.path().join("subject");
    pennate_demo::write_subject(&subject).unwrap();
    let out = dir.path().join("run");
    std::fs::create_dir_all(out.join("surface")).unwrap();
    let points = out.join("surface/surface_points.csv");
    std::fs::rename(subject.join("surface_points.csv"), &points).unwrap();
    let before = std::fs::read(&points).unwrap();
    let toml = subject.join("subject.toml");
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.contains("points = \"surface_points.csv\""));
    std::fs::write(
        &toml,
        text.replace(
            "points = \"surface_points.csv\"",
            "points = \"../run/surface/surface_points.csv\"",
        ),
    )
    .unwrap();
    let o = pennate()
        .args(["run"])
        .arg(&toml)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{e}");
    assert!(
        e.contains("surface_points.csv") && e.contains("which the run replaces"),
        "{e}"
    );
    assert!(!e.contains("== dti"), "a stage ran: {e}");
    assert_eq!(std::fs::read(&points).unwrap(), before);
    assert_eq!(common::listing(&out), ["surface"]);
}

/// The contraction stage: a twitch of the calibrated muscle held at both ends.
/// No load but the two holds acts, so the reactions on origin and insertion
/// balance at every time (to the solver's tolerance); no activation, no
/// force; the force follows the twitch (largest at its peak, t = 0.05 s, and
/// ordered as the activation is); the report shows it with two PNGs.
fn contraction_checks(out: &std::path::Path, report: &str) {
    let text = std::fs::read_to_string(out.join("contraction/probes.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,time_s,load,activation,probe1_fx_N,probe1_fy_N,probe1_fz_N,probe2_fx_N,probe2_fy_N,probe2_fz_N"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 7, "{text}");
    let mag = |r: &[f64]| (r[4] * r[4] + r[5] * r[5] + r[6] * r[6]).sqrt();
    let peak = rows.iter().map(|r| mag(r)).fold(0.0, f64::max);
    assert!(peak > 0.1, "peak force {peak} N");
    for r in &rows {
        for c in 0..3 {
            assert!(
                (r[4 + c] + r[7 + c]).abs() < 1e-6 * peak,
                "reactions do not balance at t = {}: {r:?}",
                r[1]
            );
        }
    }
    assert!(mag(&rows[0]) < 1e-9 * peak, "force without activation");
    let at_peak = rows.iter().find(|r| mag(r) == peak).unwrap();
    assert!((at_peak[1] - 0.05).abs() < 1e-12 && (at_peak[3] - 1.0).abs() < 1e-12);
    let mut by_activation = rows.clone();
    by_activation.sort_by(|a, b| a[3].total_cmp(&b[3]));
    for w in by_activation.windows(2) {
        assert!(
            mag(&w[0]) < mag(&w[1]),
            "force not increasing with activation"
        );
    }
    assert!(report.contains("## Active contraction"), "{report}");
    for png in ["contraction_force.png", "contraction_fibre_strain.png"] {
        let b = std::fs::read(out.join("report").join(png)).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{png}");
        // IHDR: width and height, big-endian
        let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
        assert_eq!((w, h), (800, 500), "{png}");
        assert!(
            report.contains(&format!("report/{png}")),
            "{png} not in the report"
        );
    }
    for f in [
        "series.pvd",
        "problem.toml",
        "state_0006.exf",
        "state_0006.vtu",
    ] {
        assert!(
            out.join("contraction").join(f).is_file(),
            "contraction/{f} missing"
        );
    }
}
