//! `pennate fit surface`, `pennate fit fibres` and `pennate mesh distance` end to
//! end: fits to points and samples of known surfaces and fields, the reports, the
//! outputs read back, and bad input (no outputs left behind).

use std::path::{Path, PathBuf};

use pennate_fit::synthetic::{Bipennate, CurvedEllipsoid, Lcg, grid_samples};
use pennate_io::csv_points::{CsvPoints, write_csv_points};
use serde_json::Value;

mod common;
use common::*;

fn write_points(path: &Path, points: Vec<[f64; 3]>) {
    write_csv_points(
        path,
        &CsvPoints {
            points,
            weights: None,
        },
    )
    .unwrap();
}

/// The straight ellipsoid belly (z ∈ [0, 50] mm, semi-axes 8 mm) as EX.
fn ellipsoid_mesh(dir: &Path) -> PathBuf {
    let m = dir.join("ellipsoid.exf");
    ok(&[
        "mesh",
        "generate",
        "spindle",
        "--length",
        "50",
        "--radii",
        "8,8",
        "--elements",
        "6,2,8",
        "--ends",
        "ellipsoid",
        "--out",
        s(&m),
    ]);
    m
}

/// Files in a folder (to check that a failed command wrote nothing).

#[test]
fn help_states_units() {
    let h = ok(&["fit", "surface", "--help"]);
    assert!(h.contains("mm") && h.contains("mm³"), "{h}");
    let h = ok(&["fit", "fibres", "--help"]);
    assert!(h.contains("mm") && h.contains("degrees"), "{h}");
    let h = ok(&["mesh", "distance", "--help"]);
    assert!(h.contains("mm"), "{h}");
    let h = ok(&["fit", "--help"]);
    assert!(h.contains("mm"), "{h}");
}

/// 2000 points with σ = 0.1 mm noise on the bowed (5 mm) analytic ellipsoid,
/// fitted from the generated straight one: the RMS falls from ~2.6 mm to about
/// the noise, every report field is there, the output EX reads back with the same
/// mesh and gives the reported RMS to `mesh distance`, and the fitted surface is
/// close to the noise-free one.
#[test]
fn surface_fit_to_a_known_curved_ellipsoid() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = ellipsoid_mesh(dir.path());
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 5.0,
    };
    let (noisy, _) = target.sample_noisy(2000, 0.1, 11);
    let pts = dir.path().join("points.csv");
    write_points(&pts, noisy);
    let truth = dir.path().join("truth.csv");
    write_points(&truth, target.sample(5000, 3));
    let out = dir.path().join("fitted.exf");
    let report = dir.path().join("fit.json");
    let text = ok(&[
        "fit",
        "surface",
        "--mesh",
        s(&mesh),
        "--points",
        s(&pts),
        "--faces",
        "surface",
        "--iterations",
        "4",
        "--out",
        s(&out),
        "--report",
        s(&report),
    ]);
    assert!(text.contains("RMS") && text.contains("mm"), "{text}");
    assert!(dir.path().join("fitted.vtu").is_file());
    let r = read_json(&report);
    let its = r["iterations"].as_array().unwrap();
    assert!(!its.is_empty() && its.len() <= 4);
    let initial = r["initial"]["rms_mm"].as_f64().unwrap();
    let last = r["final"]["rms_mm"].as_f64().unwrap();
    eprintln!("initial RMS {initial:.4} mm, final {last:.4} mm, report {r:#}");
    assert!(initial > 2.0);
    let mut prev = initial;
    for it in its {
        let rms = it["rms_mm"].as_f64().unwrap();
        assert!(rms < prev, "RMS did not decrease: {its:?}");
        assert!(it["max_mm"].as_f64().unwrap() >= rms);
        prev = rms;
    }
    assert!(last < 0.12, "{last}");
    for key in ["initial_volume_mm3", "final_volume_mm3"] {
        let v = r[key].as_f64().unwrap();
        assert!((v - 6702.06).abs() < 0.02 * 6702.06, "{key} {v}");
    }
    assert!(r["seconds"]["fit"].as_f64().unwrap() > 0.0);
    assert!(r["seconds_total"].as_f64().unwrap() > 0.0);
    assert_eq!(r["points"], 2000);
    assert_eq!(r["faces"]["selection"], "surface");
    // issue 16 §5: every reported number is the same in an identical run
    // (the volumes' parallel sum changed its last digit); only the timings
    // and the output paths differ
    std::fs::create_dir(dir.path().join("again")).unwrap();
    let (out1, report1) = (
        dir.path().join("again/fitted.exf"),
        dir.path().join("again/fit.json"),
    );
    let again = pennate()
        .args(["fit", "surface", "--mesh", s(&mesh), "--points", s(&pts)])
        .args(["--faces", "surface", "--iterations", "4", "--out", s(&out1)])
        .args(["--report", s(&report1)])
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    fn untimed(v: Value) -> Value {
        match v {
            Value::Object(m) => Value::Object(
                m.into_iter()
                    .filter(|(k, _)| !k.starts_with("seconds") && k != "outputs")
                    .map(|(k, x)| (k, untimed(x)))
                    .collect(),
            ),
            Value::Array(a) => Value::Array(a.into_iter().map(untimed).collect()),
            x => x,
        }
    }
    assert_eq!(untimed(read_json(&report1)), untimed(r.clone()));
    assert_eq!(std::fs::read(&out1).unwrap(), std::fs::read(&out).unwrap());
    // output EX reads back: same mesh, fitted geometry
    let back = pennate_io::ex::read_file(&out).unwrap();
    let orig = pennate_io::ex::read_file(&mesh).unwrap();
    assert_eq!(back.mesh.node_ids(), orig.mesh.node_ids());
    assert_eq!(back.mesh.element_count(), orig.mesh.element_count());
    assert!(back.mesh.group("surface").is_some());
    let d: Value = serde_json::from_str(&ok(&[
        "mesh",
        "distance",
        "--mesh",
        s(&out),
        "--points",
        s(&pts),
        "--faces",
        "surface",
        "--json",
    ]))
    .unwrap();
    assert!(
        (d["rms"].as_f64().unwrap() - last).abs() < 1e-9,
        "{d} vs {last}"
    );
    let t: Value = serde_json::from_str(&ok(&[
        "mesh",
        "distance",
        "--mesh",
        s(&out),
        "--points",
        s(&truth),
        "--json",
    ]))
    .unwrap();
    eprintln!("to the noise-free surface: {t}");
    assert!(t["rms"].as_f64().unwrap() < 0.05, "{t}");
}

/// `mesh distance --json` prints exactly the keys rms, mean, max, points; points
/// 1 mm above the top of a box are 1 mm away, points on it 0.
#[test]
fn mesh_distance_json_has_exactly_the_documented_keys() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("box.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "10,10,4",
        "--elements",
        "2,2,1",
        "--out",
        s(&m),
    ]);
    let mut rng = Lcg(2);
    let above: Vec<[f64; 3]> = (0..50)
        .map(|_| [1.0 + 8.0 * rng.uniform(), 1.0 + 8.0 * rng.uniform(), 5.0])
        .collect();
    let p = dir.path().join("above.csv");
    write_points(&p, above);
    let out = ok(&[
        "mesh",
        "distance",
        "--mesh",
        s(&m),
        "--points",
        s(&p),
        "--faces",
        "z1",
        "--json",
    ]);
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(keys, ["max", "mean", "points", "rms"]);
    assert_eq!(v["points"], 50);
    for k in ["rms", "mean", "max"] {
        assert!((v[k].as_f64().unwrap() - 1.0).abs() < 1e-9, "{k}: {v}");
    }
    // the text form names the unit
    let text = ok(&["mesh", "distance", "--mesh", s(&m), "--points", s(&p)]);
    assert!(text.contains("RMS 1.000000 mm"), "{text}");
}

/// Bipennate samples (±20°, ~1.5° noise, random signs, as DTI gives them) written as
/// `pennate dti fibres` writes its CSV — a `#` frame line, then
/// `x,y,z,vx,vy,vz,fa,md` — plus samples outside the mesh: the fit drops and
/// counts those, the median angle error away from the central plane is small,
/// and the EX output carries the mesh, its geometry and both fibre fields.
#[test]
fn fibre_fit_to_synthetic_bipennate_samples() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("box.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "40,20,10",
        "--elements",
        "8,8,2",
        "--out",
        s(&m),
    ]);
    let field = Bipennate {
        plane_y: 10.0,
        angle_deg: 20.0,
    };
    let samples = grid_samples(
        [0.0; 3],
        [40.0, 20.0, 10.0],
        1.25,
        &|p| field.direction(p),
        1.5,
        4,
    );
    let mut csv = String::from(
        "# world frame (scanner, RAS) mm; units mm, md mm^2/s; synthetic test samples\n\
         x,y,z,vx,vy,vz,fa,md\n",
    );
    for smp in &samples {
        let (p, d) = (smp.position, smp.direction);
        csv.push_str(&format!(
            "{},{},{},{},{},{},0.4,1.5e-3\n",
            p[0], p[1], p[2], d[0], d[1], d[2]
        ));
    }
    let outside = 7;
    for k in 0..outside {
        csv.push_str(&format!("{},-5,3,1,0,0,0.4,1.5e-3\n", 5.0 * k as f64));
    }
    let sp = dir.path().join("fibres.csv");
    std::fs::write(&sp, csv).unwrap();
    let out = dir.path().join("fibres.exf");
    let report = dir.path().join("fibres.json");
    let text = ok(&[
        "fit",
        "fibres",
        "--mesh",
        s(&m),
        "--samples",
        s(&sp),
        "--out",
        s(&out),
        "--report",
        s(&report),
    ]);
    assert!(text.contains("dropped"), "{text}");
    assert!(dir.path().join("fibres.vtu").is_file());
    let r = read_json(&report);
    eprintln!("{r:#}");
    let n = samples.len() + outside;
    assert_eq!(r["samples"], n);
    assert_eq!(r["dropped"], outside);
    assert_eq!(r["used"], samples.len());
    assert!(
        r["samples_frame"][0]
            .as_str()
            .unwrap()
            .starts_with("world frame")
    );
    for form in ["vector_error", "angle_error"] {
        let e = &r[form];
        for k in ["mean_deg", "median_deg", "p95_deg", "max_deg"] {
            assert!(e[k].as_f64().unwrap().is_finite(), "{form}.{k}");
        }
        // the sign flip at the central plane cannot be represented by a continuous
        // field: the median over all samples stays small, the tail is there
        let median = e["median_deg"].as_f64().unwrap();
        assert!(median < 3.0, "{form}: median {median}°");
        assert!(e["p95_deg"].as_f64().unwrap() >= median);
    }
    let back = pennate_io::ex::read_file(&out).unwrap();
    assert!(back.coordinates().is_some());
    let fd = back.field("fibre_direction").expect("fibre_direction");
    assert_eq!(fd.component_count(), 3);
    let angles = back.field("fibres").expect("fibres");
    assert_eq!(angles.component_count(), 3);
    // away from the plane the fitted direction is the true one
    let e = back
        .mesh
        .elements()
        .iter()
        .position(|el| el.id == 1)
        .unwrap();
    let v = fd.evaluate(e, &[0.5, 0.5, 0.5], 0).unwrap().value;
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let a = 20f64.to_radians();
    let cos = ((v[0] * a.cos() + v[1] * a.sin()) / len).abs();
    assert!(cos.acos().to_degrees() < 1.5, "{v:?}");
    // vector form only
    let out2 = dir.path().join("vector.exf");
    ok(&[
        "fit",
        "fibres",
        "--mesh",
        s(&m),
        "--samples",
        s(&sp),
        "--form",
        "vector",
        "--no-vtu",
        "--out",
        s(&out2),
        "-q",
    ]);
    let back = pennate_io::ex::read_file(&out2).unwrap();
    assert!(back.field("fibre_direction").is_some() && back.field("fibres").is_none());
    assert!(!dir.path().join("vector.vtu").exists());
}

#[test]
fn bad_input_is_refused_without_writing_anything() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = ellipsoid_mesh(dir.path());
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 0.0,
    };
    let pts = dir.path().join("points.csv");
    write_points(&pts, target.sample(200, 1));
    let before = listing(dir.path());
    let out = dir.path().join("out.exf");
    let report = dir.path().join("out.json");
    let fit = |points: &Path, extra: &[&str]| -> String {
        let mut args = vec![
            "fit",
            "surface",
            "--mesh",
            s(&mesh),
            "--points",
            s(points),
            "--out",
            s(&out),
            "--report",
            s(&report),
        ];
        args.extend_from_slice(extra);
        fails(&args)
    };
    // missing group: named, with the groups there are and the option
    let e = fit(&pts, &["--faces", "nosuch"]);
    assert!(
        e.contains("nosuch") && e.contains("surface") && e.contains("--faces"),
        "{e}"
    );
    // a NaN on line 3 of the points
    let nan = dir.path().join("nan.csv");
    std::fs::write(&nan, "x,y,z\n1,2,3\n4,nan,6\n").unwrap();
    let e = fit(&nan, &[]);
    assert!(
        e.contains("nan.csv") && e.contains(":3") && e.contains("NaN"),
        "{e}"
    );
    // empty file, and a header without points
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    let e = fit(&empty, &[]);
    assert!(e.contains("empty.csv") && e.contains("empty"), "{e}");
    let header = dir.path().join("header.csv");
    std::fs::write(&header, "x,y,z\n").unwrap();
    let e = fit(&header, &[]);
    assert!(e.contains("no points"), "{e}");
    // bad options name the key and the fix
    let e = fit(&pts, &["--smoothing", "bend=1"]);
    assert!(e.contains("`bend`") && e.contains("arc"), "{e}");
    let e = fit(&pts, &["--sliding", "2"]);
    assert!(e.contains("--sliding"), "{e}");
    // the output may not replace an input
    let e = fails(&[
        "fit",
        "surface",
        "--mesh",
        s(&mesh),
        "--points",
        s(&pts),
        "--out",
        s(&mesh),
    ]);
    assert!(e.contains("also an input"), "{e}");
    assert_eq!(listing(dir.path()), {
        let mut v = before.clone();
        v.extend(["empty.csv", "header.csv", "nan.csv"].map(String::from));
        v.sort();
        v
    });
    // fibre samples: NaN row, empty file, missing columns
    let bad = dir.path().join("bad_fibres.csv");
    std::fs::write(
        &bad,
        "# frame\nx,y,z,vx,vy,vz\n1,2,3,1,0,0\n1,2,3,nan,0,0\n",
    )
    .unwrap();
    let fibres = |samples: &Path| -> String {
        fails(&[
            "fit",
            "fibres",
            "--mesh",
            s(&mesh),
            "--samples",
            s(samples),
            "--out",
            s(&out),
        ])
    };
    let e = fibres(&bad);
    assert!(e.contains("bad_fibres.csv:4") && e.contains("vx"), "{e}");
    let e = fibres(&empty);
    assert!(e.contains("empty"), "{e}");
    let e = fibres(&pts);
    assert!(e.contains("`vx`"), "{e}");
    assert!(!out.exists() && !report.exists());
    assert!(!dir.path().join("out.vtu").exists());
    // distance: missing group and NaN name the problem
    let e = fails(&[
        "mesh",
        "distance",
        "--mesh",
        s(&mesh),
        "--points",
        s(&pts),
        "--faces",
        "nosuch",
    ]);
    assert!(e.contains("nosuch") && e.contains("surface"), "{e}");
    let e = fails(&["mesh", "distance", "--mesh", s(&mesh), "--points", s(&nan)]);
    assert!(e.contains(":3"), "{e}");
}

/// The scaffoldmaker ellipsoid of ../shared (HermiteSerendipity elements,
/// derivative sums with a −1 scale factor, several element templates): an affine
/// image of it is exactly representable. With the locations known (element, ξ)
/// the least-squares engine recovers every nodal parameter to rounding, through
/// the derivative sums; from the original mesh the projection loop of `pennate fit
/// surface` brings the RMS down by two orders of magnitude (it converges linearly
/// at the end: the parametrisation slides, see docs/notes/fit.md), for held-out
/// points too.
#[cfg(feature = "shared-tests")]
#[test]
fn scaffoldmaker_ellipsoid_fits_an_exactly_representable_surface() {
    let sh = std::env::var_os("PENNATE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let mesh = sh.join("data/geometry/ellipsoid_4x4x6_8x8x25mm.exf");
    assert!(
        mesh.is_file(),
        "shared-tests: {} missing (set PENNATE_SHARED)",
        mesh.display()
    );
    let region = pennate_io::ex::read_file(&mesh).unwrap();
    let g = region.coordinates().unwrap();
    let faces = pennate_mesh::faces::external_faces(&region.mesh, g);
    assert_eq!(faces.len(), 40);
    // x ↦ A x + t on every nodal parameter (values get t): the surface's affine image
    let a = [[1.04, 0.03, 0.0], [0.0, 0.96, 0.02], [0.01, 0.0, 1.05]];
    let t = [0.3, -0.2, 0.5];
    let mut target = g.clone();
    for n in 0..region.mesh.node_count() {
        for (_, comp, label, version) in g.node_parameters(n) {
            if comp != 0 {
                continue;
            }
            let x: Vec<f64> = (0..3)
                .map(|k| g.node_value(n, k, label, version).unwrap())
                .collect();
            for i in 0..3 {
                let mut v = a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2];
                if label == pennate_mesh::ValueLabel::Value {
                    v += t[i];
                }
                target.set_node_value(n, i, label, version, v);
            }
        }
    }
    let mut rng = Lcg(9);
    let mut sample = |n: usize| -> Vec<[f64; 3]> {
        (0..n)
            .map(|_| {
                let f = faces[(rng.uniform() * faces.len() as f64) as usize];
                let xi = f.xi(3, &[rng.uniform(), rng.uniform()]);
                let v = target.evaluate(f.element, &xi, 0).unwrap().value;
                [v[0], v[1], v[2]]
            })
            .collect()
    };
    // known locations: exact recovery of the parameters
    let mut rng2 = Lcg(10);
    let located: Vec<pennate_fit::LocatedValue> = (0..region.mesh.element_count())
        .flat_map(|e| (0..120).map(move |_| e))
        .map(|e| {
            let xi = [rng2.uniform(), rng2.uniform(), rng2.uniform()];
            let v = target.evaluate(e, &xi, 0).unwrap().value;
            pennate_fit::LocatedValue {
                element: e,
                xi,
                weight: 1.0,
                value: [v[0], v[1], v[2]],
            }
        })
        .collect();
    let r = pennate_fit::fit_field(&region.mesh, g, &located, &Default::default()).unwrap();
    let err = r
        .field
        .values()
        .iter()
        .zip(target.values())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max);
    eprintln!("known ξ: largest parameter error {err:.3e} mm");
    assert!(err < 1e-9, "{err}");
    let dir = tempfile::tempdir().unwrap();
    let pts = dir.path().join("points.csv");
    write_points(&pts, sample(3000));
    let check = dir.path().join("check.csv");
    write_points(&check, sample(500));
    let out = dir.path().join("fit.exf");
    let report = dir.path().join("fit.json");
    ok(&[
        "fit",
        "surface",
        "--mesh",
        s(&mesh),
        "--points",
        s(&pts),
        "--smoothing",
        "none",
        "--volume-smoothing",
        "arc=1e-9,curvature=1e-9,area=1e-9,volume=1e-9",
        "--iterations",
        "30",
        "--min-improvement",
        "0",
        "--no-vtu",
        "--out",
        s(&out),
        "--report",
        s(&report),
    ]);
    let r = read_json(&report);
    let initial = r["initial"]["rms_mm"].as_f64().unwrap();
    let last = r["final"]["rms_mm"].as_f64().unwrap();
    let rms: Vec<f64> = r["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["rms_mm"].as_f64().unwrap())
        .collect();
    eprintln!("initial {initial:.4e} mm, iterations {rms:?}");
    assert!(initial > 0.3);
    assert!(last < 0.02 * initial, "{last}");
    assert!(rms.windows(2).all(|w| w[1] <= w[0]), "{rms:?}");
    let d: Value = serde_json::from_str(&ok(&[
        "mesh",
        "distance",
        "--mesh",
        s(&out),
        "--points",
        s(&check),
        "--json",
    ]))
    .unwrap();
    assert!(d["rms"].as_f64().unwrap() < 0.02 * initial, "{d}");
}

/// `--out` into a folder that does not exist yet: created, once the inputs are
/// read and the fit has succeeded; a bad input leaves no folder behind.
#[test]
fn out_folders_are_created_only_for_a_successful_fit() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = ellipsoid_mesh(dir.path());
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 0.0,
    };
    let pts = dir.path().join("points.csv");
    write_points(&pts, target.sample(200, 1));
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x,y,z\n1,2,nan\n").unwrap();
    let out = dir.path().join("new/sfit/m.exf");
    let report = dir.path().join("reports/r.json");
    let fit = |points: &std::path::Path| {
        outcome(&[
            "fit",
            "surface",
            "--mesh",
            s(&mesh),
            "--points",
            s(points),
            "--iterations",
            "1",
            "--out",
            s(&out),
            "--report",
            s(&report),
        ])
    };
    let (okay, _, err) = fit(&bad);
    assert!(!okay && err.contains("bad.csv:2"), "{err}");
    assert!(!dir.path().join("new").exists() && !dir.path().join("reports").exists());
    let (okay, stdout, err) = fit(&pts);
    assert!(okay, "{err}");
    assert!(out.is_file() && out.with_extension("vtu").is_file() && report.is_file());
    assert!(
        stdout.contains("wrote ") && stdout.contains("m.exf"),
        "{stdout}"
    );
}
