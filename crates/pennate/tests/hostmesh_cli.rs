//! `pennate hostmesh fit` end to end on the thesis-like primitive, and refused
//! inputs named by file and line.

mod common;

use std::path::{Path, PathBuf};

use common::{fails, ok, read_json, s};
use pennate_demo::primitive::{STAGES, case_files, target_name};
use pennate_fit::synthetic::PennatePrimitive;

/// Writes landmarks, four target files and fibre points; returns their paths.
fn write_case(dir: &Path) -> (PathBuf, Vec<PathBuf>, PathBuf) {
    let c = PennatePrimitive::thesis_like().case(&STAGES, 0.2, 7);
    for (name, text) in case_files(&c) {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let targets = (0..STAGES.len())
        .map(|k| dir.join(target_name(&c, k)))
        .collect();
    (dir.join("rest.csv"), targets, dir.join("points.csv"))
}

fn args<'a>(rest: &'a Path, targets: &'a [PathBuf], out: &'a Path) -> Vec<&'a str> {
    let mut a = vec!["hostmesh", "fit", "--landmarks", s(rest), "--out", s(out)];
    for t in targets {
        a.extend(["--targets", s(t)]);
    }
    a
}

#[test]
fn a_volume_penalty_holds_the_volume_between_free_and_kept() {
    let d = tempfile::tempdir().unwrap();
    let (rest, targets, _) = write_case(d.path());
    let change = |extra: &[&str], name: &str| -> Vec<f64> {
        let out = d.path().join(name);
        let mut a = args(&rest, &targets, &out);
        a.extend(extra);
        ok(&a);
        let j = read_json(&out.join("hostmesh.json"));
        if let Some(rho) = extra.get(1) {
            assert_eq!(
                j["smoothing"]["volume_penalty"].as_f64(),
                Some(rho.parse().unwrap())
            );
        }
        (j["stages"].as_array().unwrap().iter())
            .map(|s| s["volume_change"].as_f64().unwrap())
            .collect()
    };
    let free = change(&["--free-volume"], "free");
    let soft = change(&["--volume-penalty", "0.01"], "soft");
    let hard = change(&["--volume-penalty", "1e6"], "hard");
    for k in 0..free.len() {
        assert!(free[k] > 0.005, "free {}", free[k]);
        assert!(
            soft[k] > 0.0 && soft[k] < free[k],
            "{} vs {}",
            soft[k],
            free[k]
        );
        assert!(hard[k].abs() < 0.1 * soft[k], "{} vs {}", hard[k], soft[k]);
    }
    let e = fails(&args_with(
        &rest,
        &targets,
        &d.path().join("x"),
        &["--volume-penalty", "0"],
    ));
    assert!(e.contains("--volume-penalty"), "{e}");
}

fn args_with<'a>(
    rest: &'a Path,
    targets: &'a [PathBuf],
    out: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut a = args(rest, targets, out);
    a.extend(extra);
    a
}

#[test]
fn a_host_given_as_an_ex_mesh_fits_as_the_same_generated_box() {
    // the rest host a first run wrote (host.exf), given back with --host,
    // must give the same fit stage by stage
    let d = tempfile::tempdir().unwrap();
    let (rest, targets, _) = write_case(d.path());
    let first = d.path().join("box");
    ok(&args(&rest, &targets, &first));
    let host = d.path().join("host.exf");
    std::fs::copy(first.join("host.exf"), &host).unwrap();
    let second = d.path().join("ex");
    let mut a = args(&rest, &targets, &second);
    a.extend(["--host", s(&host)]);
    ok(&a);
    let (j1, j2) = (
        read_json(&first.join("hostmesh.json")),
        read_json(&second.join("hostmesh.json")),
    );
    let (s1, s2) = (
        j1["stages"].as_array().unwrap(),
        j2["stages"].as_array().unwrap(),
    );
    assert_eq!(s1.len(), s2.len());
    for (a, b) in s1.iter().zip(s2) {
        for key in ["rms_mm", "max_mm"] {
            let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
            assert!((x - y).abs() < 1e-9, "{key}: {x} vs {y}");
        }
        assert!(b["volume_change"].as_f64().unwrap().abs() < 1e-9);
        let (l1, l2) = (
            a["fibres"][0]["length_mm"].as_f64().unwrap(),
            b["fibres"][0]["length_mm"].as_f64().unwrap(),
        );
        assert!((l1 - l2).abs() < 1e-9, "{l1} vs {l2}");
    }
    // a landmark outside the given host is refused naming its row
    let small = d.path().join("small.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "10,10,10",
        "--elements",
        "1,1,1",
        "--basis",
        "quadratic-lagrange",
        "--out",
        s(&small),
    ]);
    let third = d.path().join("small-out");
    let mut a = args(&rest, &targets, &third);
    a.extend(["--host", s(&small)]);
    let e = fails(&a);
    assert!(e.contains("rest.csv:2: landmark 1"), "{e}");
    assert!(!third.exists());
}

#[test]
fn the_thesis_like_case_is_fitted_stage_by_stage() {
    let d = tempfile::tempdir().unwrap();
    let (rest, targets, points) = write_case(d.path());
    let out = d.path().join("hm");
    let mut a = args(&rest, &targets, &out);
    a.extend(["--fibre-points", s(&points)]);
    let stdout = ok(&a);
    assert!(stdout.contains("wrote"), "{stdout}");
    let j = read_json(&out.join("hostmesh.json"));
    let stages = j["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 4);
    let mut last_length = 0.0;
    for (k, st) in stages.iter().enumerate() {
        assert!(
            st["targets"]
                .as_str()
                .unwrap()
                .ends_with(&format!("stretch{}.csv", 25 * (k + 1)))
        );
        assert!(st["rms_mm"].as_f64().unwrap() <= 0.34);
        assert!(st["max_mm"].as_f64().unwrap() >= st["rms_mm"].as_f64().unwrap());
        assert!(st["volume_change"].as_f64().unwrap().abs() < 1e-9);
        let fibres = st["fibres"].as_array().unwrap();
        assert_eq!(fibres.len(), 9);
        // the stretch lengthens fibre 1 stage after stage; pennation in range
        let len = fibres[0]["length_mm"].as_f64().unwrap();
        assert!(len > last_length, "stage {k}: {len}");
        last_length = len;
        let pen = fibres[0]["pennation_deg"].as_f64().unwrap();
        assert!((5.0..35.0).contains(&pen), "{pen}");
        for f in ["exf", "vtu"] {
            assert!(out.join(format!("stage-{}.{f}", k + 1)).is_file());
        }
        assert!(out.join(format!("fibres-{}.vtp", k + 1)).is_file());
        assert!(out.join(format!("fibres-{}.exdata", k + 1)).is_file());
    }
    // rest pennation: the phantom's 20° (the host's ξ1 is x)
    let rest_pen = j["rest"]["fibres"][0]["pennation_deg"].as_f64().unwrap();
    assert!((rest_pen - 20.0).abs() < 1e-6, "{rest_pen}");
    let rest_len = j["rest"]["fibres"][0]["length_mm"].as_f64().unwrap();
    assert!((rest_len - 9.5 / 20f64.to_radians().sin()).abs() < 1e-6);
    assert!(j["seconds"].as_f64().unwrap() > 0.0);
    // the stage file carries both geometries
    let text = std::fs::read_to_string(out.join("stage-4.exf")).unwrap();
    assert!(text.contains("reference_coordinates"));
    let vtp = std::fs::read_to_string(out.join("fibres-4.vtp")).unwrap();
    assert!(vtp.contains("NumberOfLines=\"9\""));
    // issue 16 §2: a rerun with two target files into the same folder leaves
    // no stage-3/4 files of the four-stage run beside its hostmesh.json
    ok(&args(&rest, &targets[..2], &out));
    assert!(out.join("stage-2.exf").is_file());
    for f in [
        "stage-3.exf",
        "stage-4.vtu",
        "fibres-3.vtp",
        "fibres-4.exdata",
    ] {
        assert!(
            !out.join(f).exists(),
            "{f} of the earlier run is still there"
        );
    }
}

#[test]
fn bad_inputs_are_refused_naming_file_and_line_and_nothing_is_written() {
    let d = tempfile::tempdir().unwrap();
    let (rest, targets, _) = write_case(d.path());
    let out = d.path().join("hm");
    // row counts differ
    let text = std::fs::read_to_string(&targets[0]).unwrap();
    let short = d.path().join("short.csv");
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&short, lines[..lines.len() - 1].join("\n")).unwrap();
    let e = fails(&args(&rest, std::slice::from_ref(&short), &out));
    assert!(
        e.contains("short.csv") && e.contains("17 target rows for the 18"),
        "{e}"
    );
    // NaN in a target
    let nan = d.path().join("nan.csv");
    let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let mut cells: Vec<String> = l[4].split(',').map(str::to_string).collect();
    cells[4] = "nan".into();
    l[4] = cells.join(",");
    std::fs::write(&nan, l.join("\n")).unwrap();
    let e = fails(&args(&rest, std::slice::from_ref(&nan), &out));
    assert!(e.contains("nan.csv:5: column y"), "{e}");
    // a landmark outside the given host box
    let mut a = args(&rest, &targets, &out);
    a.extend(["--host-box", "0,40,-12,12,-6,6"]);
    let e = fails(&a);
    assert!(
        e.contains("rest.csv:11: landmark 10 (fibre 5 insertion)")
            && e.contains("outside the host"),
        "{e}"
    );
    assert!(!out.exists(), "a refused fit wrote {}", out.display());
}

#[test]
fn a_host_read_from_an_ex_file_fits_as_the_generated_box_it_was_written_from() {
    let d = tempfile::tempdir().unwrap();
    let (rest, targets, _) = write_case(d.path());
    let first = d.path().join("box");
    ok(&args(&rest, &targets, &first));
    let host = first.join("host.exf");
    let again = d.path().join("ex");
    let mut a = args(&rest, &targets, &again);
    a.extend(["--host", s(&host)]);
    ok(&a);
    let (j1, j2) = (
        read_json(&first.join("hostmesh.json")),
        read_json(&again.join("hostmesh.json")),
    );
    assert_eq!(j2["host"]["file"].as_str(), Some(s(&host)));
    for (a, b) in j1["stages"]
        .as_array()
        .unwrap()
        .iter()
        .zip(j2["stages"].as_array().unwrap())
    {
        let (ra, rb) = (a["rms_mm"].as_f64().unwrap(), b["rms_mm"].as_f64().unwrap());
        assert!((ra - rb).abs() < 1e-9, "{ra} vs {rb}");
    }
    // the folder's own outputs are not overwritten by a rerun into it with its host
    let mut a = args(&rest, &targets, &first);
    a.extend(["--host", s(&host)]);
    let e = fails(&a);
    assert!(e.contains("host.exf"), "{e}");
}
