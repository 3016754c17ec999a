//! `pennate calibrate`, `sensitivity` and `predict` on synthetic measurements made
//! with known pole-zero parameters.

use std::path::Path;

use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Load, PoleZero, Problem, Solver, SolverOptions,
    Target,
};
use pennate_mesh::generate::{BoxBasis, generate_box};

mod common;
use common::*;

const BASE: &str = r#"
[mesh]
generator = "box"
size = [10.0, 4.0, 4.0]
elements = [3, 1, 1]
basis = "quadratic-lagrange"
[material]
law = "pole-zero"
preset = "human1"
a = [0.45, 0.8, 0.8, 0.8, 0.8, 0.8]
[fibres]
direction = [1.0, 0.0, 0.0]
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[solver]
load_steps = 2
"#;

const FORCES: [f64; 4] = [1.0, 2.0, 3.5, 5.0];

/// Surface points (5×5 per face on y0 y1 z0 z1 x1) of the deformed box under a
/// tendon force, for the true parameters k11 = 0.1, a11 = 0.3.
fn measured_points(force: f64) -> Vec<[f64; 3]> {
    let g = generate_box([10.0, 4.0, 4.0], [3, 1, 1], BoxBasis::QuadraticLagrange);
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.3;
    let mut s = Solver::new(Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: std::sync::Arc::new(pz),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Target::Faces(f("x0")),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![Load::FaceForce {
            faces: f("x1"),
            force: [force, 0.0, 0.05 * force],
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    })
    .unwrap();
    let sol = s
        .solve(&SolverOptions {
            load_steps: 2,
            ..Default::default()
        })
        .unwrap();
    let d = s.deformed_field(&sol);
    let mut pts = Vec::new();
    for name in ["y0", "y1", "z0", "z1", "x1"] {
        for face in f(name) {
            for j in 0..5 {
                for i in 0..5 {
                    let st = [0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64];
                    let v = d.evaluate(face.element, &face.xi(3, &st), 0).unwrap().value;
                    pts.push([v[0], v[1], v[2]]);
                }
            }
        }
    }
    pts
}

fn write_subject(dir: &Path) {
    write_subject_as(dir, false)
}

/// The subject; with `lab`, the point files as a lab exports them: an id, the
/// reference coordinates X, Y, Z and the measured x, y, z.
fn write_subject_as(dir: &Path, lab: bool) {
    std::fs::write(dir.join("base.toml"), BASE).unwrap();
    let mut calib = String::from("problem = \"base.toml\"\n");
    for (i, f) in FORCES.iter().enumerate() {
        let mut csv = String::from(if lab { "id,X,Y,Z,x,y,z\n" } else { "x,y,z\n" });
        for (k, p) in measured_points(*f).into_iter().enumerate() {
            if lab {
                csv.push_str(&format!("m{k},-1,-2,-3,"));
            }
            csv.push_str(&format!("{:.17e},{:.17e},{:.17e}\n", p[0], p[1], p[2]));
        }
        std::fs::write(dir.join(format!("position{}.csv", i + 1)), csv).unwrap();
        calib.push_str(&format!(
            "[[position]]\nname = \"{f} N\"\n[[position.boundary]]\nface = \"x1\"\nforce = [{f}, 0.0, {}]\n[position.target]\npoints = \"position{}.csv\"\nfaces = \"y0,y1,z0,z1,x1\"\n",
            0.05 * f,
            i + 1
        ));
    }
    calib.push_str("[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.15\n");
    calib.push_str("[[parameter]]\nname = \"a11\"\nlower = 0.05\nupper = 1.5\nstart = 0.45\n");
    calib.push_str("[output]\ndir = \"out\"\n");
    std::fs::write(dir.join("calib.toml"), calib).unwrap();
}

#[test]
fn calibrate_sensitivity_and_predict_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    write_subject(dir.path());
    let calib = dir.path().join("calib.toml");
    let out = pennate()
        .arg("calibrate")
        .arg(&calib)
        .arg("-q")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/calibration.json")).unwrap(),
    )
    .unwrap();
    let k = r["parameters"]["k11"]["fitted"].as_f64().unwrap();
    let a = r["parameters"]["a11"]["fitted"].as_f64().unwrap();
    assert!(
        ((k - 0.1) / 0.1).abs() < 0.01 && ((a - 0.3) / 0.3).abs() < 0.01,
        "k11 {k} a11 {a}"
    );
    // noise-free measurements: the reported standard errors exist and are tiny
    for (n, v) in [("k11", k), ("a11", a)] {
        let se = r["parameters"][n]["standard_error"].as_f64().unwrap();
        assert!(se >= 0.0 && se < 1e-3 * v, "{n}: standard error {se}");
        assert_eq!(r["parameters"][n]["at_bound"].as_bool(), Some(false));
    }
    let rho = r["correlation"].as_array().unwrap();
    assert!((rho[0][0].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!((rho[1][1].as_f64().unwrap() - 1.0).abs() < 1e-12);
    // symmetric, and k11 and a11 are strongly coupled on this problem
    let r01 = rho[0][1].as_f64().unwrap();
    assert_eq!(r01, rho[1][0].as_f64().unwrap());
    assert!(r01.abs() > 0.5 && r01.abs() <= 1.0, "correlation {r01}");
    for f in [
        "positions.md",
        "convergence.png",
        "checkpoint.json",
        "position_1.exf",
        "position_4.vtu",
    ] {
        assert!(dir.path().join("out").join(f).exists(), "{f} missing");
    }
    let table = std::fs::read_to_string(dir.path().join("out/positions.md")).unwrap();
    assert!(table.contains("| 5 N |"), "{table}");
    // a noise-free fit's RMS keeps its digits (it used to read 0.000)
    assert!(
        !table.contains("| 0.000 |") && table.contains("e-"),
        "{table}"
    );
    // every accepted iteration carries its RMS
    for h in r["history"].as_array().unwrap() {
        assert!(h["rms_mm"].as_f64().is_some(), "{h}");
    }
    // intervals: linearised and profile, at the stated level, around the value
    for (n, v) in [("k11", k), ("a11", a)] {
        let iv = &r["intervals"][n];
        assert_eq!(iv["level"].as_f64(), Some(0.95), "{iv}");
        for kind in ["linearised", "profile"] {
            let lo = iv[kind][0].as_f64().unwrap();
            let hi = iv[kind][1].as_f64().unwrap();
            assert!(lo <= v && v <= hi && hi - lo < 1e-3 * v, "{n} {kind}: {iv}");
        }
    }
    // identifiability: two eigenvalues of the cosine matrix (summing to 2),
    // the correlation, nothing undetermined on this problem
    let id = &r["identifiability"];
    let ev: Vec<f64> = id["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(ev.len() == 2 && (ev[0] + ev[1] - 2.0).abs() < 1e-9, "{id}");
    assert_eq!(id["eigenvectors"].as_array().unwrap().len(), 2);
    assert!(id["correlation"][0][1].as_f64().unwrap().abs() > 0.5);
    assert_eq!(id["unidentified"].as_array().unwrap().len(), 0, "{id}");

    let out = pennate()
        .arg("sensitivity")
        .arg(&calib)
        .arg("--values")
        .arg(dir.path().join("out/calibration.json"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = std::fs::read_to_string(dir.path().join("out/sensitivity.md")).unwrap();
    assert!(s.contains("| k11 |") && s.contains("| a11 |"), "{s}");

    let out = pennate()
        .arg("predict")
        .arg(&calib)
        .args(["--set", "k11=0.1", "--set", "a11=0.3"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/prediction/prediction.json")).unwrap(),
    )
    .unwrap();
    assert!(p["evaluation"]["surface_rms_mm"].as_f64().unwrap() < 1e-6);
    // values that are not numbers, or that the law refuses, are named, not run
    // (issue 16 §4: NaN results were printed as valid, k11 = -1 "solved")
    for (set, words) in [
        ("k11=nan", ["k11", "finite"]),
        ("k11=inf", ["k11", "finite"]),
        ("k11=-1", ["k11", "negative"]),
    ] {
        for cmd in ["predict", "sensitivity"] {
            let out = pennate()
                .arg(cmd)
                .arg(&calib)
                .args(["--set", set])
                .output()
                .unwrap();
            let e = String::from_utf8_lossy(&out.stderr);
            assert!(
                !out.status.success() && words.iter().all(|w| e.contains(w)),
                "{cmd} --set {set}: {e}"
            );
        }
    }

    // resume continues from the checkpoint and ends at the same place
    let out = pennate()
        .arg("calibrate")
        .arg(&calib)
        .args(["-q", "--resume"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/calibration.json")).unwrap(),
    )
    .unwrap();
    for (n, v) in [("k11", k), ("a11", a)] {
        let w = again["parameters"][n]["fitted"].as_f64().unwrap();
        assert!(((w - v) / v).abs() < 1e-6, "{n}: resumed {w} vs {v}");
    }

    // a truncated checkpoint (a run killed while it was written by another
    // tool, a full disk) is named in the error (issue 16 §4: "EOF while
    // parsing" named no file), and the results are left as they were
    let ck = dir.path().join("out/checkpoint.json");
    let text = std::fs::read_to_string(&ck).unwrap();
    std::fs::write(&ck, &text[..text.len() / 2]).unwrap();
    let before = std::fs::read(dir.path().join("out/calibration.json")).unwrap();
    let e = fails(&["calibrate", common::s(&calib), "-q", "--resume"]);
    assert!(
        e.contains("checkpoint.json") && e.contains("not a complete checkpoint"),
        "{e}"
    );
    assert_eq!(
        std::fs::read(dir.path().join("out/calibration.json")).unwrap(),
        before
    );
}

/// A problem mesh named like a per-position output in the calibration's own
/// output folder is refused before anything runs, and left as it was (issue
/// 16 §1: it was overwritten, and the next run fitted the wrong geometry).
#[test]
fn calibration_outputs_never_overwrite_an_input_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("out/position_1.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "10,4,4",
        "--elements",
        "3,1,1",
        "--basis",
        "quadratic-lagrange",
        "--out",
        s(&mesh),
    ]);
    let before = std::fs::read(&mesh).unwrap();
    let problem = BASE.replacen(
        "generator = \"box\"\nsize = [10.0, 4.0, 4.0]\nelements = [3, 1, 1]\nbasis = \"quadratic-lagrange\"",
        "file = \"out/position_1.exf\"",
        1,
    );
    assert!(problem.contains("out/position_1.exf"));
    std::fs::write(dir.path().join("base.toml"), problem).unwrap();
    let calib = dir.path().join("c.toml");
    std::fs::write(&calib, "problem = \"base.toml\"\n[[position]]\nname = \"p\"\n[[position.boundary]]\nface = \"x1\"\nforce = [1.0, 0.0, 0.0]\n[position.target]\nforce = 1.0\nreaction = \"x0\"\n[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.5\n[output]\ndir = \"out\"\n").unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("position_1.exf") && e.contains("input"),
        "{e}"
    );
    assert_eq!(std::fs::read(&mesh).unwrap(), before);
    assert!(!dir.path().join("out/calibration.json").exists());
    // predict writes its meshes into out/prediction: no clash, mesh untouched
    let out = pennate().arg("predict").arg(&calib).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read(&mesh).unwrap(), before);
}

#[test]
fn bad_calibration_files_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("base.toml"), BASE).unwrap();
    let calib = dir.path().join("c.toml");
    std::fs::write(&calib, "problem = \"base.toml\"\n[[position]]\nname = \"p\"\n[position.target]\nforce = 1.0\nreaction = \"x1\"\n[[parameter]]\nname = \"k99\"\nlower = 0.0\nupper = 1.0\nstart = 0.5\n").unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("k99") && e.contains("pole-zero"),
        "{e}"
    );
    // multi-start keys without the multi-start would do nothing
    std::fs::write(&calib, "problem = \"base.toml\"\n[optimizer]\nstarts = 16\n[[position]]\nname = \"p\"\n[position.target]\nforce = 1.0\nreaction = \"x1\"\n[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.5\n").unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("optimizer.starts") && e.contains("multistart"),
        "{e}"
    );
    // weights under which nothing counts: the start was reported as the result
    std::fs::write(&calib, "problem = \"base.toml\"\n[objective]\nforce_weight = 0.0\n[[position]]\nname = \"p\"\n[position.target]\nforce = 1.0\nreaction = \"x1\"\n[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.5\n").unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("nothing to fit") && e.contains("force_weight"),
        "{e}"
    );
    // a law parameter named twice: the second would silently win (issue 16 §4)
    std::fs::write(&calib, "problem = \"base.toml\"\n[[position]]\nname = \"p\"\n[position.target]\nforce = 1.0\nreaction = \"x1\"\n[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.5\n[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.2\n").unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("k11") && e.contains("set twice"),
        "{e}"
    );
    std::fs::write(&calib, "problem = \"base.toml\"\n[[position]]\nname = \"p\"\n[position.target]\npoints = \"missing.csv\"\nfaces = \"y0\"\n[[parameter]]\nname = \"k11\"\nlower = 0.0\nupper = 1.0\nstart = 0.5\n").unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("missing.csv"), "{e}");
    // a negative per-point weight is refused with its line and column
    std::fs::write(
        dir.path().join("weighted.csv"),
        "x,y,z,weight\n1.0,2.0,3.0,1.0\n1.0,2.0,4.0,-2.5\n",
    )
    .unwrap();
    let target = "problem = \"base.toml\"\n[[position]]\nname = \"p\"\n[position.target]\npoints = \"weighted.csv\"\nfaces = \"y0\"\n";
    let k11 = "[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.5\n";
    std::fs::write(&calib, format!("{target}{k11}")).unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("weighted.csv:3: column weight: -2.5 is negative"),
        "{e}"
    );
    // columns the file does not have, and a columns list of the wrong length
    std::fs::write(
        &calib,
        format!("{target}columns = [\"px\", \"py\", \"pz\"]\n{k11}"),
    )
    .unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("weighted.csv:1: header: no column `px`"),
        "{e}"
    );
    std::fs::write(&calib, format!("{target}columns = [\"x\", \"y\"]\n{k11}")).unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("columns: give the three coordinate columns"),
        "{e}"
    );
    // a measurement noise that is not positive
    std::fs::write(
        &calib,
        format!("{}[objective]\nsurface_noise_mm = -0.1\n", BAD_NOISE_BASE),
    )
    .unwrap();
    let out = pennate().arg("calibrate").arg(&calib).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("objective.surface_noise_mm = -0.1"),
        "{e}"
    );
}

const BAD_NOISE_BASE: &str = "problem = \"base.toml\"\n[[position]]\nname = \"p\"\n[position.target]\nforce = 1.0\nreaction = \"x1\"\n[[parameter]]\nname = \"k11\"\nlower = 0.01\nupper = 1.0\nstart = 0.5\n";

/// `--check` at the start values, on point files as labs write them (other
/// columns beside x, y, z, including X, Y, Z): identifiability.json is
/// written, nothing is fitted.
#[test]
fn check_reports_identifiability_at_the_start_on_lab_shaped_files() {
    let dir = tempfile::tempdir().unwrap();
    write_subject_as(dir.path(), true);
    let calib = dir.path().join("calib.toml");
    let out = pennate()
        .arg("calibrate")
        .arg(&calib)
        .arg("--check")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("collinearity index"), "{stdout}");
    let id: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/identifiability.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(id["at"], "start");
    assert_eq!(id["values"][0].as_f64(), Some(0.15));
    assert_eq!(id["eigenvalues"].as_array().unwrap().len(), 2);
    assert!(id["correlation"][0][1].as_f64().is_some());
    assert!(id["thresholds"]["collinearity_index"].as_f64() == Some(10.0));
    assert!(!dir.path().join("out/calibration.json").exists());
}
