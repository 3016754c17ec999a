//! `pennate compare-fibres` with a fibre field read from an EX file.

use pennate_mech::space::corner_trilinear_field;
use pennate_mesh::generate::{BoxBasis, generate_box};
use pennate_mesh::{Region, ValueLabel};

mod common;
use common::pennate;

#[test]
fn fibre_field_versus_parallel_fibres() {
    let dir = tempfile::tempdir().unwrap();
    let g = generate_box([10.0, 4.0, 4.0], [3, 1, 1], BoxBasis::QuadraticLagrange);
    // fibres turning from +25° to −25° about z along the muscle
    let mut fibres =
        corner_trilinear_field(&g.mesh, &g.coordinates, "fibres", &["x", "y", "z"]).unwrap();
    for n in 0..g.mesh.node_count() {
        if !fibres.is_defined_at_node(n) {
            continue;
        }
        let x = g
            .coordinates
            .node_value(n, 0, ValueLabel::Value, 0)
            .unwrap();
        let a = (25.0 - 5.0 * x).to_radians();
        fibres.set_node_value(n, 0, ValueLabel::Value, 0, a.cos());
        fibres.set_node_value(n, 1, ValueLabel::Value, 0, a.sin());
        fibres.set_node_value(n, 2, ValueLabel::Value, 0, 0.0);
    }
    let region = Region {
        path: "/".into(),
        mesh: g.mesh.clone(),
        fields: vec![g.coordinates.clone(), fibres],
        datapoints: None,
    };
    pennate_io::ex::write_region(&dir.path().join("muscle.exf"), &region).unwrap();
    std::fs::write(
        dir.path().join("p.toml"),
        r#"
[mesh]
file = "muscle.exf"
[material]
law = "pole-zero"
preset = "human2"
[fibres]
field = "muscle.exf"
field_name = "fibres"
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[[boundary]]
face = "x1"
force = [3.0, 0.0, 0.0]
"#,
    )
    .unwrap();
    let out = pennate()
        .args(["compare-fibres"])
        .arg(dir.path().join("p.toml"))
        .args(["--parallel", "1,0,0"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("compare-fibres/compare.json")).unwrap(),
    )
    .unwrap();
    let rms = v["surface_difference_mm"]["rms"].as_f64().unwrap();
    let max = v["surface_difference_mm"]["max"].as_f64().unwrap();
    assert!(rms > 1e-3 && max >= rms, "rms {rms} max {max}");
    for f in ["with_fibre_field.exf", "parallel_fibres.vtu"] {
        assert!(dir.path().join("compare-fibres").join(f).exists());
    }
}

/// Two bodies side by side (`[[body]]`, not touching), each held at its
/// x0/y0/z0 faces and pulled along x: `compare-fibres` writes each body
/// alone beside both joined solutions (`STEM.BODY.exf`/`.vtu`, the files
/// `solve` writes for a body), and compare.json's `files` plus compare.json
/// are exactly the files in the output folder (its `.pennate-set.*`
/// marker aside); each body's file holds its own mesh (8 nodes of a
/// 1 × 1 × 1 trilinear cube, not the joined 16). A second run into the same
/// folder with `right` renamed `far` leaves only the new set: no
/// `*.right.*` of the first run beside it.
#[test]
fn a_two_body_problem_writes_each_body_s_files_and_lists_exactly_them() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("cmp");
    let text = two_bodies("right");
    let present = compare_listing_exactly(dir.path(), &text, &out_dir);
    for stem in ["with_fibre_field", "parallel_fibres"] {
        for body in ["left", "right"] {
            for ext in ["exf", "vtu"] {
                let name = format!("{stem}.{body}.{ext}");
                assert!(present.contains(&name), "{name} missing: {present:?}");
            }
            let part =
                pennate_io::ex::read_mesh(&out_dir.join(format!("{stem}.{body}.exf"))).unwrap();
            assert_eq!(part.mesh.node_count(), 8, "{stem}.{body}");
            assert_eq!(part.mesh.element_count(), 1, "{stem}.{body}");
        }
    }
    assert_eq!(present.len(), 2 * 2 * 3 + 1);
    let present = compare_listing_exactly(dir.path(), &two_bodies("far"), &out_dir);
    assert!(
        present.iter().all(|f| !f.contains(".right.")),
        "the first run's files are left: {present:?}"
    );
    assert!(present.contains(&"parallel_fibres.far.vtu".to_string()));
    assert_eq!(present.len(), 2 * 2 * 3 + 1);
}

/// The problem of two bodies `left` and `second` side by side, each held
/// at its x0/y0/z0 faces and pulled along x.
fn two_bodies(second: &str) -> String {
    let body = |name: &str, offset: &str| {
        format!(
            "[[body]]\nname = \"{name}\"\noffset = {offset}\n[body.mesh]\ngenerator = \"box\"\n\
             size = [1.0, 1.0, 1.0]\nelements = [1, 1, 1]\nbasis = \"linear-lagrange\"\n"
        )
    };
    format!(
        "{}{}{}",
        body("left", "[0.0, 0.0, 0.0]"),
        body(second, "[0.0, 2.0, 0.0]"),
        r#"
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "left.x0,right.x0"
fix = ["x"]
[[boundary]]
face = "left.y0,right.y0"
fix = ["y"]
[[boundary]]
face = "left.z0,right.z0"
fix = ["z"]
[[boundary]]
face = "left.x1"
force = [0.01, 0.0, 0.0]
[[boundary]]
face = "right.x1"
force = [0.02, 0.0, 0.0]
"#
    )
    .replace("right.", &format!("{second}."))
}

/// Runs `compare-fibres` on `text` (written as p.toml in `dir`) into
/// `out_dir`; checks that compare.json's `files` plus compare.json are
/// exactly the folder's files (the result set's `.pennate-set.*` marker
/// aside) and returns those, sorted.
fn compare_listing_exactly(
    dir: &std::path::Path,
    text: &str,
    out_dir: &std::path::Path,
) -> Vec<String> {
    std::fs::write(dir.join("p.toml"), text).unwrap();
    let out = pennate()
        .args(["compare-fibres"])
        .arg(dir.join("p.toml"))
        .args(["--parallel", "1,0,0", "--out"])
        .arg(out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("compare.json")).unwrap())
            .unwrap();
    let mut listed: Vec<String> = v["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let p = std::path::PathBuf::from(f.as_str().unwrap());
            p.file_name().unwrap().to_string_lossy().into_owned()
        })
        .chain(["compare.json".to_string()])
        .collect();
    listed.sort();
    let mut present: Vec<String> = std::fs::read_dir(out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| !name.starts_with(".pennate-set."))
        .collect();
    present.sort();
    assert_eq!(listed, present);
    present
}
