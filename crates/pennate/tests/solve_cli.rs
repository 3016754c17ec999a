//! `pennate solve`: the Land et al. beam through the CLI, and bad problem files.

mod common;
use common::*;

const LAND: &str = r#"
[mesh]
generator = "box"
size = [10.0, 1.0, 1.0]
elements = [10, 1, 1]
basis = "quadratic-lagrange"
[material]
law = "guccione"
C = 0.002
bf = 8.0
bt = 2.0
bfs = 4.0
[fibres]
direction = [1.0, 0.0, 0.0]
sheet = [0.0, 1.0, 0.0]
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[[boundary]]
face = "z0"
pressure = 4.0e-6
[solver]
load_steps = 4
[[probe]]
point = [10.0, 0.5, 1.0]
[[probe]]
reaction = "x0"
[output]
dir = "out"
"#;

#[test]
fn land_beam_through_the_cli_writes_result_and_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, LAND).unwrap();
    let out = pennate().arg("solve").arg(&p).arg("-q").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/result.json")).unwrap())
            .unwrap();
    let z = r["probes"][0]["deformed"][2].as_f64().unwrap();
    assert!((4.14..=4.20).contains(&z), "z = {z}");
    assert_eq!(r["probes"][0]["point"][0].as_f64(), Some(10.0));
    assert_eq!(r["probes"][1]["reaction"].as_str(), Some("x0"));
    assert_eq!(r["probes"][1]["force"].as_array().unwrap().len(), 3);
    assert!(r["volume"]["relative_change"].as_f64().unwrap().abs() < 1e-9);
    assert!(r["newton"].as_array().unwrap().len() >= 4);
    for f in ["deformed.exf", "deformed.vtu"] {
        assert!(dir.path().join("out").join(f).exists(), "{f} missing");
    }
    // the deformed EX file reads back and carries the result fields
    let info = pennate()
        .args(["mesh", "info"])
        .arg(dir.path().join("out/deformed.exf"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    for f in [
        "displacement",
        "pressure",
        "green_strain",
        "principal_strain",
        "cauchy_stress",
        "J:",
    ] {
        assert!(text.contains(f), "{f} missing from: {text}");
    }
}

fn solve_error(toml: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, toml).unwrap();
    let out = pennate().arg("solve").arg(&p).output().unwrap();
    assert!(!out.status.success());
    assert!(!dir.path().join("out").exists(), "no output on error");
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn bad_problem_files_name_the_key_and_the_expected_form() {
    let e = solve_error(&LAND.replace("law = \"guccione\"", "law = \"rubber\""));
    assert!(e.contains("material.law") && e.contains("pole-zero"), "{e}");
    let e = solve_error(&LAND.replace("bfs = 4.0", "bfs = 4.0\nbfz = 1.0"));
    assert!(e.contains("unknown field") && e.contains("bfz"), "{e}");
    let e = solve_error(&LAND.replace("face = \"z0\"", "face = \"bottom\""));
    assert!(
        e.contains("boundary[1].face") && e.contains("bottom") && e.contains("x0"),
        "{e}"
    );
    let e = solve_error(&LAND.replace("size = [10.0, 1.0, 1.0]", "size = [10.0, 1.0]"));
    assert!(e.contains("size"), "{e}");
    let e = solve_error(&LAND.replace("fix = [\"x\", \"y\", \"z\"]", "fix = [\"x\", \"w\"]"));
    assert!(e.contains("boundary[0].fix") && e.contains("`w`"), "{e}");
    let e = solve_error(&LAND.replace("point = [10.0, 0.5, 1.0]", "point = [50.0, 0.5, 1.0]"));
    assert!(e.contains("probe[0]") && e.contains("outside"), "{e}");
    let e = solve_error(&LAND.replace("fix = [\"x\", \"y\", \"z\"]", "fix = [\"x\"]"));
    assert!(e.contains("rigid-body"), "{e}");
    // numeric solver keys out of range: named, never a panic
    for (q, key) in [
        ("quadrature = 0", "solver.quadrature"),
        ("quadrature = 11", "solver.quadrature"),
        ("max_iterations = 0", "solver.max_iterations"),
        ("tolerance = -1.0", "solver.tolerance"),
    ] {
        let e = solve_error(&LAND.replace("load_steps = 4", &format!("load_steps = 4\n{q}")));
        assert!(e.contains(key), "{q}: {e}");
    }
    let e = solve_error(&LAND.replace("face = \"z0\"", "face = \",\""));
    assert!(
        e.contains("boundary[1].face") && e.contains("names no group"),
        "{e}"
    );
    let e = solve_error(&LAND.replace("sheet = [0.0, 1.0, 0.0]", "sheet = [2.0, 0.0, 0.0]"));
    assert!(e.contains("fibres.sheet") && e.contains("parallel"), "{e}");
}

/// Requests too large for the machine, or counts that would run without end,
/// are refused before anything is allocated, naming the key and (for meshes)
/// the memory they would need (issue 16 §3); zero counts are refused rather
/// than silently taken as 1 (§4).
#[test]
fn sizes_and_counts_are_bounded_before_allocating() {
    for (from, to, key) in [
        (
            "elements = [10, 1, 1]",
            "elements = [100000, 100000, 100000]",
            "mesh.elements",
        ),
        (
            "elements = [10, 1, 1]",
            "elements = [2000, 1000, 100]",
            "mesh.elements",
        ),
        ("load_steps = 4", "load_steps = 0", "solver.load_steps"),
        (
            "load_steps = 4",
            "load_steps = 9223372036854775807",
            "solver.load_steps",
        ),
        (
            "load_steps = 4",
            "load_steps = 4\nmax_iterations = 100000000",
            "solver.max_iterations",
        ),
        (
            "[output]",
            "[output]\nresolution = 100000",
            "output.resolution",
        ),
        ("[output]", "[output]\nresolution = 0", "output.resolution"),
        (
            "pressure = 4.0e-6",
            "pressure = nan",
            "boundary[1].pressure",
        ),
        (
            "pressure = 4.0e-6",
            "pressure = inf",
            "boundary[1].pressure",
        ),
    ] {
        assert!(LAND.contains(from), "{from}");
        let e = solve_error(&LAND.replacen(from, to, 1));
        assert!(e.contains(key), "{to}: {e}");
        if to.contains("2000") {
            assert!(e.contains("would need about") && e.contains("GiB"), "{e}");
        }
    }
}

/// Keys that the chosen law or solver form does not read are refused rather
/// than silently ignored (issue 16 §4), each named with what to do.
#[test]
fn keys_that_would_do_nothing_are_refused() {
    let e = solve_error(&LAND.replace("law = \"guccione\"", "law = \"neo-hookean\""));
    assert!(
        e.contains("material.bf") && e.contains("neo-hookean") && e.contains("its keys"),
        "{e}"
    );
    let pole_zero = "law = \"pole-zero\"\npreset = \"rabbit\"";
    let e = solve_error(&LAND.replace("law = \"guccione\"", pole_zero));
    assert!(e.contains("material.C") && e.contains("pole-zero"), "{e}");
    let e = solve_error(&LAND.replace("load_steps = 4", "load_steps = 4\nbulk_modulus = 10.0"));
    assert!(
        e.contains("solver.bulk_modulus") && e.contains("penalty"),
        "{e}"
    );
}

/// A problem whose mesh file is named like an output in its own output folder
/// is refused before anything runs, and the mesh is untouched (issue 16 §1:
/// it was replaced by the deformed mesh).
#[test]
fn solve_never_overwrites_its_input_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("deformed.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "10,1,1",
        "--elements",
        "10,1,1",
        "--basis",
        "quadratic-lagrange",
        "--out",
        s(&mesh),
    ]);
    let before = std::fs::read(&mesh).unwrap();
    let text = LAND
        .replacen(
            "generator = \"box\"\nsize = [10.0, 1.0, 1.0]\nelements = [10, 1, 1]\nbasis = \"quadratic-lagrange\"",
            "file = \"deformed.exf\"",
            1,
        )
        .replace("dir = \"out\"", "dir = \".\"");
    assert!(text.contains("file = \"deformed.exf\""));
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, text).unwrap();
    let out = pennate().arg("solve").arg(&p).arg("-q").output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("deformed.exf"), "{e}");
    assert_eq!(std::fs::read(&mesh).unwrap(), before);
    assert!(!dir.path().join("result.json").exists());
}

/// `isochoric = true` wraps the law in its decoupled form: the beam still
/// lands in the benchmark band, close to the plain form (the two differ only
/// where J = 1 holds weakly), and result.json says which law ran.
#[test]
fn isochoric_option_runs_the_decoupled_form() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, LAND.replace("bfs = 4.0", "bfs = 4.0\nisochoric = true")).unwrap();
    let out = pennate().arg("solve").arg(&p).arg("-q").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/result.json")).unwrap())
            .unwrap();
    let z = r["probes"][0]["deformed"][2].as_f64().unwrap();
    assert!((4.14..=4.20).contains(&z), "z = {z}");
    assert_eq!(r["material"]["law"].as_str(), Some("guccione"));
    assert_eq!(r["material"]["isochoric"].as_bool(), Some(true));
}

/// Issue 16 §2: a rerun replaces deformed.exf, deformed.vtu and result.json
/// together or not at all. A folder where one output goes is refused naming
/// it, before the solve, and the earlier run's files stay as they were
/// (before, a new deformed.exf landed beside the old result.json). A second
/// run into a folder another run holds is refused; result.json names the
/// committed files, not the staging folder.
#[test]
fn a_rerun_replaces_the_result_set_whole_and_a_held_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, LAND).unwrap();
    ok(&["solve", s(&p), "-q"]);
    let out = dir.path().join("out");
    assert_eq!(
        listing(&out),
        [
            ".pennate-set.solve",
            "deformed.exf",
            "deformed.vtu",
            "result.json"
        ]
    );
    let result = std::fs::read_to_string(out.join("result.json")).unwrap();
    assert!(!result.contains(".pennate-staging"), "{result}");
    assert!(result.contains(&format!("{}", out.join("deformed.exf").display())));
    let before: Vec<Vec<u8>> = ["deformed.exf", "result.json"]
        .iter()
        .map(|n| std::fs::read(out.join(n)).unwrap())
        .collect();
    // another load, and a folder where deformed.vtu goes
    std::fs::write(&p, LAND.replace("pressure = 4.0e-6", "pressure = 2.0e-6")).unwrap();
    std::fs::remove_file(out.join("deformed.vtu")).unwrap();
    std::fs::create_dir(out.join("deformed.vtu")).unwrap();
    let e = fails(&["solve", s(&p), "-q"]);
    assert!(
        e.contains("deformed.vtu") && e.contains("is a folder"),
        "{e}"
    );
    for (n, b) in ["deformed.exf", "result.json"].iter().zip(&before) {
        assert_eq!(&std::fs::read(out.join(n)).unwrap(), b, "{n} changed");
    }
    assert_eq!(
        listing(&out),
        [
            ".pennate-set.solve",
            "deformed.exf",
            "deformed.vtu",
            "result.json"
        ]
    );
    std::fs::remove_dir(out.join("deformed.vtu")).unwrap();
    // a run that holds the folder (its lock taken as another process would)
    let lock = out.join(".pennate.lock");
    std::fs::write(&lock, "999999\n").unwrap();
    let held = std::fs::OpenOptions::new().write(true).open(&lock).unwrap();
    held.try_lock().unwrap();
    let e = fails(&["solve", s(&p), "-q"]);
    assert!(
        e.contains("another pennate run (process 999999)") && e.contains(".pennate.lock"),
        "{e}"
    );
    assert_eq!(std::fs::read(out.join("result.json")).unwrap(), before[1]);
    // the holder ends (its lock file left behind, as by a killed run)
    drop(held);
    ok(&["solve", s(&p), "-q"]);
    assert_eq!(
        listing(&out),
        [
            ".pennate-set.solve",
            "deformed.exf",
            "deformed.vtu",
            "result.json"
        ]
    );
    assert_ne!(std::fs::read(out.join("result.json")).unwrap(), before[1]);
}

/// `[[probe]] points = "FILE.csv"` (issue 17): the same deformed positions as
/// one `[[probe]] point` table per point, in file order; `[output]
/// write_mesh = false` writes result.json only.
#[test]
fn probe_points_from_a_csv_match_point_tables_and_meshes_can_be_off() {
    let pts = [
        [10.0, 0.5, 1.0],
        [5.0, 0.25, 0.5],
        [0.0, 0.0, 0.0],
        [7.5, 1.0, 0.0],
    ];
    let dir = tempfile::tempdir().unwrap();
    let csv: String = std::iter::once("x,y,z\n".to_string())
        .chain(pts.iter().map(|p| format!("{},{},{}\n", p[0], p[1], p[2])))
        .collect();
    std::fs::write(dir.path().join("points.csv"), csv).unwrap();
    let base = LAND.replace(
        "[[probe]]\npoint = [10.0, 0.5, 1.0]\n[[probe]]\nreaction = \"x0\"\n",
        "",
    );
    let tables: String = pts
        .iter()
        .map(|p| format!("[[probe]]\npoint = [{}, {}, {}]\n", p[0], p[1], p[2]))
        .collect();
    let run = |name: &str, probes: &str, extra: &str| -> serde_json::Value {
        let text = base.replace(
            "[output]\ndir = \"out\"",
            &format!("{probes}[output]\ndir = \"{name}\"\n{extra}"),
        );
        let p = dir.path().join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let out = pennate().arg("solve").arg(&p).arg("-q").output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r = std::fs::read_to_string(dir.path().join(name).join("result.json")).unwrap();
        serde_json::from_str(&r).unwrap()
    };
    let a = run("tables", &tables, "");
    let b = run(
        "csv",
        "[[probe]]\npoints = \"points.csv\"\n",
        "write_mesh = false",
    );
    assert_eq!(a["probes"], b["probes"]);
    assert_eq!(b["probes"].as_array().unwrap().len(), pts.len());
    assert_eq!(b["probes"][1]["point"][0].as_f64(), Some(5.0));
    assert!(dir.path().join("tables/deformed.exf").exists());
    assert!(!dir.path().join("csv/deformed.exf").exists());
    assert!(!dir.path().join("csv/deformed.vtu").exists());
    assert_eq!(b["files"].as_array().unwrap().len(), 0);
    // issue 16 §2: rerun into the folder that has meshes, now without them:
    // the old deformed.* go, so result.json never sits beside another run's mesh
    let c = run(
        "tables",
        "[[probe]]\npoints = \"points.csv\"\n",
        "write_mesh = false",
    );
    assert_eq!(a["probes"], c["probes"]);
    assert_eq!(
        listing(&dir.path().join("tables")),
        [".pennate-set.solve", "result.json"]
    );
}

#[test]
fn probe_points_outside_the_mesh_or_missing_name_the_file_and_point() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("points.csv"),
        "x,y,z\n1,0.5,0.5\n20,0.5,0.5\n",
    )
    .unwrap();
    let with = |probe: &str| {
        LAND.replace(
            "[[probe]]\npoint = [10.0, 0.5, 1.0]\n",
            &format!("[[probe]]\n{probe}\n"),
        )
    };
    let p = dir.path().join("outside.toml");
    std::fs::write(&p, with("points = \"points.csv\"")).unwrap();
    let out = pennate().arg("solve").arg(&p).arg("-q").output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("probe[0].points") && e.contains("point 2") && e.contains("outside"),
        "{e}"
    );
    let e = solve_error(&with("points = \"missing.csv\""));
    assert!(
        e.contains("probe[0].points") && e.contains("missing.csv"),
        "{e}"
    );
    let e = solve_error(&with("point = [1.0, 0.5, 0.5]\npoints = \"p.csv\""));
    assert!(e.contains("exactly one of"), "{e}");
}
