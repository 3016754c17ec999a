//! `pennate solve` driven by displacement fields end to end (issue 13 §2): a
//! host stage written by `pennate hostmesh fit`, and a point-wise CSV of
//! displacements, prescribed on every face of an incompressible block with
//! `solver.pressure_datum`. Independent truth: an isochoric affine motion of
//! the boundary gives the homogeneous solution x = A X + b everywhere.

mod common;

use std::path::Path;

use common::{fails, ok, read_json, s};

/// det A = 1: an incompressible body can follow it.
const A: [[f64; 3]; 3] = [[1.05, 0.0, 0.02], [0.01, 1.0 / 1.05, 0.0], [0.0, 0.0, 1.0]];
const B: [f64; 3] = [0.3, -0.2, 0.1];

fn affine(p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|j| A[i][j] * p[j]).sum::<f64>() + B[i])
}

fn row(id: usize, fibre: usize, end: &str, p: [f64; 3]) -> String {
    format!("{id},{fibre},{end},{},{},{}\n", p[0], p[1], p[2])
}

/// Twelve "fibres" through [0,40]×[0,10]×[0,6] and their affine targets.
fn write_landmarks(dir: &Path) {
    let (mut rest, mut moved) = (String::new(), String::new());
    for t in [&mut rest, &mut moved] {
        t.push_str("id,fibre,end,x,y,z\n");
    }
    let mut id = 0;
    for f in 0..12usize {
        let (i, j, k) = (f % 3, (f / 3) % 2, f / 6);
        let o = [
            2.0 + 12.0 * i as f64,
            1.0 + 8.0 * j as f64,
            1.0 + 4.0 * k as f64,
        ];
        let e = [o[0] + 10.0, 9.0 - 8.0 * j as f64, 5.0 - 4.0 * k as f64];
        for (end, p) in [("origin", o), ("insertion", e)] {
            id += 1;
            rest.push_str(&row(id, f + 1, end, p));
            moved.push_str(&row(id, f + 1, end, affine(p)));
        }
    }
    std::fs::write(dir.join("rest.csv"), rest).unwrap();
    std::fs::write(dir.join("moved.csv"), moved).unwrap();
}

/// The affine displacement at a 5×3×3 grid over [-1,41]×[-1,11]×[-1,7].
fn write_csv(dir: &Path) {
    let mut t = String::from("# affine displacement, mm\nid,x,y,z,ux,uy,uz\n");
    let mut id = 0;
    for i in 0..5 {
        for j in 0..3 {
            for k in 0..3 {
                let p = [
                    -1.0 + 10.5 * i as f64,
                    -1.0 + 6.0 * j as f64,
                    -1.0 + 4.0 * k as f64,
                ];
                let x = affine(p);
                id += 1;
                t.push_str(&format!(
                    "{id},{},{},{},{},{},{}\n",
                    p[0],
                    p[1],
                    p[2],
                    x[0] - p[0],
                    x[1] - p[1],
                    x[2] - p[2]
                ));
            }
        }
    }
    std::fs::write(dir.join("u.csv"), t).unwrap();
}

fn problem(field: &str, datum: bool) -> String {
    let datum = if datum { "pressure_datum = 0.0\n" } else { "" };
    format!(
        r#"[mesh]
size = [40.0, 10.0, 6.0]
elements = [2, 2, 2]
basis = "quadratic-lagrange"

[material]
law = "neo-hookean"
c1 = 0.01

[[boundary]]
face = "x0,x1,y0,y1,z0,z1"
displacement_field = "{field}"

[solver]
{datum}
[[probe]]
point = [13.0, 4.0, 2.5]
[[probe]]
point = [31.0, 7.5, 5.0]
"#
    )
}

/// Solves `problem` in `dir` and returns the worst probe error (mm).
fn solve_worst(dir: &Path, name: &str, text: &str) -> f64 {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    let out = dir.join(format!("out-{name}"));
    ok(&["solve", s(&p), "--out", s(&out), "-q"]);
    let r = read_json(&out.join("result.json"));
    let mut worst = 0.0f64;
    for probe in r["probes"].as_array().unwrap() {
        let x: Vec<f64> = (0..3)
            .map(|c| probe["point"][c].as_f64().unwrap())
            .collect();
        let want = affine([x[0], x[1], x[2]]);
        for (c, w) in want.iter().enumerate() {
            worst = worst.max((probe["deformed"][c].as_f64().unwrap() - w).abs());
        }
    }
    worst
}

#[test]
fn a_hostmesh_stage_and_a_displacement_csv_on_every_face_give_the_homogeneous_solution() {
    let d = tempfile::tempdir().unwrap();
    write_landmarks(d.path());
    let hm = d.path().join("hm");
    // a trilinear host with only area and volume weights (which vanish on
    // affine motions) follows the affine landmarks exactly
    ok(&[
        "hostmesh",
        "fit",
        "--landmarks",
        s(&d.path().join("rest.csv")),
        "--targets",
        s(&d.path().join("moved.csv")),
        "--host-box",
        "-1,41,-1,11,-1,7",
        "--elements",
        "2,1,1",
        "--basis",
        "linear-lagrange",
        "--smoothing",
        "arc=0,curvature=0",
        "--out",
        s(&hm),
        "-q",
    ]);
    let worst = solve_worst(d.path(), "host", &problem("hm/stage-1.exf", true));
    assert!(worst < 1e-8, "host stage: largest probe error {worst:e} mm");
    write_csv(d.path());
    let worst = solve_worst(d.path(), "csv", &problem("u.csv", true));
    assert!(worst < 1e-8, "csv: largest probe error {worst:e} mm");
}

#[test]
fn bad_point_displacements_are_refused_naming_the_key_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    write_csv(d.path());
    // a NaN in a row
    let text = std::fs::read_to_string(d.path().join("u.csv")).unwrap();
    let bad = text.replacen("\n1,-1,-1,-1,", "\n1,-1,NaN,-1,", 1);
    assert_ne!(bad, text);
    std::fs::write(d.path().join("nan.csv"), bad).unwrap();
    let p = d.path().join("nan.toml");
    std::fs::write(&p, problem("nan.csv", true)).unwrap();
    let e = fails(&["solve", s(&p), "--out", s(&d.path().join("o1"))]);
    assert!(
        e.contains("boundary[0].displacement_field")
            && e.contains("nan.csv:3")
            && e.contains("column y"),
        "{e}"
    );
    // points that do not surround the mesh: only x ≤ 20
    let half: String = text
        .lines()
        .filter(|l| {
            l.starts_with('#')
                || l.starts_with("id")
                || !l.split(',').nth(1).unwrap().starts_with(['3', '4'])
        })
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(d.path().join("half.csv"), half).unwrap();
    let p = d.path().join("half.toml");
    std::fs::write(&p, problem("half.csv", true)).unwrap();
    let e = fails(&["solve", s(&p), "--out", s(&d.path().join("o2"))]);
    assert!(
        e.contains("half.csv") && e.contains("outside the bounding box"),
        "{e}"
    );
    assert!(!d.path().join("o1").exists() && !d.path().join("o2").exists());
    // a datum with the penalty form has no pressure to hold
    let p = d.path().join("penalty.toml");
    let text = problem("u.csv", true).replace(
        "[solver]\n",
        "[solver]\nincompressibility = \"penalty\"\nbulk_modulus = 10.0\n",
    );
    std::fs::write(&p, text).unwrap();
    let e = fails(&["solve", s(&p), "--out", s(&d.path().join("o3"))]);
    assert!(e.contains("solver.pressure_datum"), "{e}");
}
