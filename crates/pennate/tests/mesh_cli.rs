//! `pennate mesh …` end to end: generate, info, convert, error handling.

use std::path::PathBuf;

mod common;
use common::*;

fn legacy_data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../pennate-io/tests/data")
        .join(name)
}

/// The number after `key` on the line starting with `key`.
fn number_after(text: &str, key: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no `{key}` in\n{text}"));
    line[key.len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn help_states_units() {
    let h = ok(&["mesh", "--help"]);
    assert!(h.contains("mm"), "{h}");
    let h = ok(&["mesh", "generate", "spindle", "--help"]);
    assert!(h.contains("in mm"), "{h}");
    let h = ok(&["mesh", "generate", "box", "--help"]);
    assert!(h.contains("X,Y,Z in mm"), "{h}");
}

#[test]
fn generated_box_has_the_exact_volume_for_every_basis() {
    let dir = tempfile::tempdir().unwrap();
    for basis in [
        "linear-lagrange",
        "quadratic-lagrange",
        "cubic-lagrange",
        "cubic-hermite",
    ] {
        let out = dir.path().join(format!("{basis}.exf"));
        ok(&[
            "mesh",
            "generate",
            "box",
            "--size",
            "30,20,10",
            "--elements",
            "3,2,1",
            "--basis",
            basis,
            "--out",
            s(&out),
        ]);
        let info = ok(&["mesh", "info", s(&out)]);
        assert_eq!(number_after(&info, "elements:"), 6.0, "{info}");
        let v = number_after(&info, "volume:");
        assert!((v - 6000.0).abs() < 1e-8, "{basis}: volume {v}");
        assert!(info.contains("x [0.000000, 30.000000]"), "{info}");
        assert!(info.contains("x0: "), "face groups listed: {info}");
    }
}

#[test]
fn spindle_volume_approaches_the_analytic_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("spindle.exf");
    let text = ok(&[
        "mesh",
        "generate",
        "spindle",
        "--length",
        "60",
        "--radii",
        "9,6",
        "--bow",
        "4",
        "--elements",
        "8,2,8",
        "--ends",
        "collapsed",
        "--out",
        s(&out),
    ]);
    // analytic volume of the collapsed spindle: π a b L / 2
    let exact = std::f64::consts::PI * 9.0 * 6.0 * 60.0 / 2.0;
    assert!(
        text.contains(&format!("analytic volume {exact:.6}")),
        "{text}"
    );
    let v = number_after(&ok(&["mesh", "info", s(&out)]), "volume:");
    assert!((v - exact).abs() < 0.01 * exact, "volume {v} vs {exact}");
    for ends in ["flat:0.3", "ellipsoid"] {
        let o = dir.path().join("s2.exf");
        ok(&[
            "mesh",
            "generate",
            "spindle",
            "--length",
            "50",
            "--radii",
            "5,5",
            "--elements",
            "4,1,4",
            "--ends",
            ends,
            "--out",
            s(&o),
        ]);
    }
    let e = fails(&[
        "mesh",
        "generate",
        "spindle",
        "--length",
        "50",
        "--radii",
        "5,5",
        "--elements",
        "4,1,2",
        "--out",
        s(&out),
    ]);
    assert!(e.contains("AROUND ≥ 3"), "{e}");
    let e = fails(&[
        "mesh",
        "generate",
        "spindle",
        "--length",
        "50",
        "--radii",
        "5,5",
        "--elements",
        "4,1,4",
        "--ends",
        "flat:2",
        "--out",
        s(&out),
    ]);
    assert!(e.contains("flat:FRACTION"), "{e}");
}

#[test]
fn convert_ex_to_ex_and_vtu() {
    let dir = tempfile::tempdir().unwrap();
    let node = legacy_data("legacy_hermite_versions.exnode");
    let elem = legacy_data("legacy_hermite_versions.exelem");
    let exf = dir.path().join("legacy.exf");
    let t = ok(&["mesh", "convert", s(&node), s(&elem), s(&exf)]);
    assert!(t.contains("12 nodes, 2 elements"), "{t}");
    let zinc = std::fs::read_to_string(legacy_data("legacy_hermite_versions.zinc.exf")).unwrap();
    assert_eq!(
        std::fs::read_to_string(&exf).unwrap(),
        zinc,
        "written as Zinc writes it"
    );
    let vtu = dir.path().join("legacy.vtu");
    let t = ok(&["mesh", "convert", "--resolution", "3", s(&exf), s(&vtu)]);
    assert!(
        t.contains(&format!("{} points, {} cells", 2 * 64, 2 * 27)),
        "{t}"
    );
    let xml = std::fs::read_to_string(&vtu).unwrap();
    assert!(xml.contains("NumberOfPoints=\"128\" NumberOfCells=\"54\""));
    // the same volume from the EX and from the converted EX
    let a = number_after(&ok(&["mesh", "info", s(&node), s(&elem)]), "volume:");
    let b = number_after(&ok(&["mesh", "info", s(&exf)]), "volume:");
    assert_eq!(a, b);
    assert!((a - 1.99624143).abs() < 1e-7, "Zinc's volume: {a}");
}

#[test]
fn csv_points_convert_to_exdata_vtu_and_back() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("p.csv");
    std::fs::write(&csv, "x,y,z,weight\n0,0,0,1\n1.5,2,3,0.5\n").unwrap();
    let exdata = dir.path().join("p.exdata");
    assert!(ok(&["mesh", "convert", s(&csv), s(&exdata)]).contains("2 data points"));
    let vtu = dir.path().join("p.vtu");
    assert!(ok(&["mesh", "convert", s(&exdata), s(&vtu)]).contains("2 points, 2 cells"));
    let back = dir.path().join("back.csv");
    ok(&["mesh", "convert", s(&exdata), s(&back)]);
    assert_eq!(
        std::fs::read_to_string(&back).unwrap(),
        "x,y,z,weight\n0,0,0,1\n1.5,2,3,0.5\n"
    );
    let info = ok(&["mesh", "info", s(&exdata)]);
    assert!(info.contains("data points: 2"), "{info}");
}

#[test]
fn malformed_input_fails_with_file_and_line_and_leaves_output_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.exf");
    std::fs::write(
        &bad,
        "EX Version: 3\nRegion: /\n!#nodeset nodes\nDefine node template: node1\nShape. Dimension=0\n#Fields=1\n1) coordinates, coordinate, rectangular cartesian, real, #Components=1\n x. #Valus=1 (value)\n",
    )
    .unwrap();
    let out = dir.path().join("out.vtu");
    std::fs::write(&out, "old").unwrap();
    let e = fails(&["mesh", "convert", s(&bad), s(&out)]);
    assert!(
        e.contains(&format!(
            "{}:8: expected `#Values=`, found `#Valus=1`",
            bad.display()
        )),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "old",
        "output unchanged"
    );
    let e = fails(&["mesh", "info", s(&bad)]);
    assert!(e.contains("bad.exf:8:"), "{e}");
    let csv = dir.path().join("bad.csv");
    std::fs::write(&csv, "x,y,z\n1,2,nan\n").unwrap();
    let e = fails(&["mesh", "convert", s(&csv), s(&out)]);
    assert!(e.contains("bad.csv:2: column 3 (z)"), "{e}");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 3, "no temporary files left: {leftovers:?}");
}

#[test]
fn convert_never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let exf = dir.path().join("m.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "1,1,1",
        "--elements",
        "1,1,1",
        "--out",
        s(&exf),
    ]);
    let before = std::fs::read(&exf).unwrap();
    let e = fails(&["mesh", "convert", s(&exf), s(&exf)]);
    assert!(e.contains("this output is also an input"), "{e}");
    assert_eq!(std::fs::read(&exf).unwrap(), before);
    let e = fails(&["mesh", "convert", s(&exf), s(&dir.path().join("m.obj"))]);
    assert!(e.contains("unknown output format `.obj`"), "{e}");
}

/// Meshes too large for the machine are refused before anything is
/// allocated, with the memory they would need (issue 16 §3: these aborted
/// with "memory allocation failed").
#[test]
fn huge_generated_meshes_are_refused_with_the_memory_they_need() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("big.exf");
    let e = fails(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "1,1,1",
        "--elements",
        "1000,1000,200",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("--elements") && e.contains("would need about"),
        "{e}"
    );
    let e = fails(&[
        "mesh",
        "generate",
        "spindle",
        "--length",
        "50",
        "--radii",
        "5,5",
        "--elements",
        "500,500,500",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("--elements") && e.contains("would need about"),
        "{e}"
    );
    assert!(!out.exists());
}

/// `mesh info --xi` evaluates the geometry at element + ξ locations, and
/// refuses ξ outside [0, 1] and elements the mesh lacks, naming the line
/// (issue 16 §4: these printed "not found" and exited 0); a degenerate size
/// is refused before generating.
#[test]
fn xi_locations_are_checked_and_evaluated() {
    let dir = tempfile::tempdir().unwrap();
    let exf = dir.path().join("box.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "2,1,1",
        "--elements",
        "2,1,1",
        "--out",
        s(&exf),
    ]);
    let xi = dir.path().join("xi.csv");
    std::fs::write(&xi, "element,xi1,xi2,xi3\n2,0.5,0.5,1\n").unwrap();
    let text = ok(&["mesh", "info", s(&exf), "--xi", s(&xi)]);
    let line = text
        .lines()
        .find(|l| l.contains("->") && l.trim_start().starts_with('2'))
        .unwrap_or_else(|| panic!("{text}"));
    let x: Vec<f64> = line
        .split("->")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (x[0] - 1.5).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12 && (x[2] - 1.0).abs() < 1e-12,
        "{line}"
    );
    std::fs::write(&xi, "element,xi1,xi2,xi3\n1,0.5,0.5,0.5\n9,0.5,0.5,0.5\n").unwrap();
    let e = fails(&["mesh", "info", s(&exf), "--xi", s(&xi)]);
    assert!(
        e.contains("xi.csv:3") && e.contains("element 9 is not in the mesh"),
        "{e}"
    );
    std::fs::write(&xi, "1,0.5,1.5,0.5\n").unwrap();
    let e = fails(&["mesh", "info", s(&exf), "--xi", s(&xi)]);
    assert!(e.contains("xi.csv:1") && e.contains("[0, 1]"), "{e}");
    let e = fails(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "1e-320,2,2",
        "--elements",
        "1,1,1",
        "--out",
        s(&dir.path().join("tiny.exf")),
    ]);
    assert!(e.contains("--size") && e.contains("size[0]"), "{e}");
}

/// An empty EX file or a header-only CSV is refused, not converted into an
/// empty output (issue 16 §4).
#[test]
fn empty_inputs_are_refused_not_converted() {
    let dir = tempfile::tempdir().unwrap();
    let exf = dir.path().join("empty.exf");
    std::fs::write(&exf, "").unwrap();
    let csv = dir.path().join("header.csv");
    std::fs::write(&csv, "x,y,z\n").unwrap();
    for (input, out) in [
        (&exf, "a.vtu"),
        (&exf, "a.exf"),
        (&csv, "b.exdata"),
        (&csv, "b.vtu"),
    ] {
        let out = dir.path().join(out);
        let e = fails(&["mesh", "convert", s(input), s(&out)]);
        assert!(
            e.contains("nothing to convert") || e.contains("empty"),
            "{e}"
        );
        assert!(!out.exists());
    }
}

/// `mesh generate` and `mesh convert` create the output's folder, but not for
/// an input or output they refuse.
#[test]
fn outputs_go_into_new_folders_and_refusals_leave_none() {
    let dir = tempfile::tempdir().unwrap();
    let exf = dir.path().join("gen/a/box.exf");
    let text = ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "1,1,1",
        "--elements",
        "1,1,1",
        "--out",
        s(&exf),
    ]);
    assert!(exf.is_file() && text.contains("wrote"), "{text}");
    let vtu = dir.path().join("conv/b/box.vtu");
    ok(&["mesh", "convert", s(&exf), s(&vtu)]);
    assert!(vtu.is_file());
    // unknown format and a model without data points: no folder
    fails(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "1,1,1",
        "--elements",
        "1,1,1",
        "--out",
        s(&dir.path().join("x/box.obj")),
    ]);
    fails(&["mesh", "convert", s(&exf), s(&dir.path().join("y/box.csv"))]);
    assert!(!dir.path().join("x").exists() && !dir.path().join("y").exists());
}
