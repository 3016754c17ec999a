//! `pennate dti …` end to end: outputs of `fit`, every bad-input case (message
//! checked, nothing written), `fibres`, `track`, `angle-error`, `bench`, and the
//! DIPY comparison on real data through the command line (opt-in).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix4, Vector3};
use pennate_dti::eig3::compose_sym3;
use pennate_dti::synth::{signal, thesis_table};
use pennate_io::gradients::{write_fsl, write_mrtrix};
use pennate_io::nifti::{Samples, WriteOptions, read_volume, write_volume};

mod common;
use common::*;

const DIMS: [usize; 3] = [6, 5, 4];

fn oblique() -> Matrix4<f64> {
    let r = *nalgebra::Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.5)),
        0.4,
    )
    .matrix();
    let mut a = Matrix4::identity();
    a.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(r * Matrix3::from_diagonal(&Vector3::new(1.5, 1.5, 5.0))));
    a[(0, 3)] = -12.0;
    a
}

/// Fibre direction per voxel (image frame, FSL bvecs): along (0.2, 0.3, 0.93).
fn e1_true() -> [f64; 3] {
    let v = Vector3::new(0.2, 0.3, 0.93).normalize();
    [v[0], v[1], v[2]]
}

/// Noise-free thesis-table DWI as int16 (scl_slope 0.5) plus bval/bvec.
struct Case {
    dir: tempfile::TempDir,
    dwi: PathBuf,
    bval: PathBuf,
    bvec: PathBuf,
}

fn write_case(mutate: impl Fn(&mut Vec<f64>, &mut Vec<[f64; 3]>, &mut Vec<f64>)) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let (mut b, mut g) = thesis_table();
    let e1 = e1_true();
    let t = Vector3::new(1.0, 0.0, 0.0);
    let e2 = Vector3::from(e1).cross(&t).normalize();
    let e3 = Vector3::from(e1).cross(&e2);
    let d = compose_sym3(&[2.2e-3, 1.2e-3, 1.0e-3], &[e1, e2.into(), e3.into()]);
    let sig = signal(&d, 3000.0, &b, &g);
    let n = DIMS.iter().product::<usize>();
    let mut data = vec![0.0; n * b.len()];
    for t in 0..b.len() {
        for v in 0..n {
            data[v + n * t] = sig[t];
        }
    }
    mutate(&mut data, &mut g, &mut b);
    let stored: Vec<f32> = data.iter().map(|&x| x as f32).collect();
    case_files(dir, "dwi.nii.gz", DIMS, &stored, &b, &g)
}

/// Writes `data` (volumes of `dims` voxels, oblique affine) as `name` with
/// FSL `dwi.bval` / `dwi.bvec` of (`b`, `g`) beside it in `dir`.
fn case_files(
    dir: tempfile::TempDir,
    name: &str,
    dims: [usize; 3],
    data: &[f32],
    b: &[f64],
    g: &[[f64; 3]],
) -> Case {
    let nt = data.len() / dims.iter().product::<usize>();
    let dwi = dir.path().join(name);
    write_volume(
        &dwi,
        [dims[0], dims[1], dims[2], nt],
        Samples::F32(data),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let (bval, bvec) = (dir.path().join("dwi.bval"), dir.path().join("dwi.bvec"));
    write_fsl(&bval, &bvec, b, g).unwrap();
    Case {
        dir,
        dwi,
        bval,
        bvec,
    }
}

fn fit_args<'a>(c: &'a Case, out: &'a Path) -> Vec<&'a str> {
    vec![
        "dti",
        "fit",
        "--dwi",
        s(&c.dwi),
        "--bval",
        s(&c.bval),
        "--bvec",
        s(&c.bvec),
        "--out",
        s(out),
    ]
}

/// Runs a fit that must fail; checks the message and that nothing was written.
fn must_fail(c: &Case, extra: &[&str], expect: &[&str]) {
    let out = c.dir.path().join("out");
    let mut a = fit_args(c, &out);
    a.extend_from_slice(extra);
    let (ok, _, err) = outcome(&a);
    assert!(!ok, "must fail: {a:?}");
    for e in expect {
        assert!(err.contains(e), "stderr lacks '{e}':\n{err}");
    }
    assert!(!out.exists(), "no output may be written on bad input");
}

#[test]
fn fit_writes_every_output_with_the_input_affine() {
    let c = write_case(|_, _, _| {});
    let out = c.dir.path().join("out");
    let mut a = fit_args(&c, &out);
    a.extend_from_slice(&["--with", "all"]);
    let (ok, _, err) = outcome(&a);
    assert!(ok, "{err}");
    for n in [
        "FA", "MD", "AD", "RD", "L1", "L2", "L3", "V1", "V2", "V3", "colorFA", "tensor", "S0",
        "residual", "mask",
    ] {
        let p = out.join(format!("{n}.nii"));
        assert!(p.exists(), "{n}");
        if n != "colorFA" {
            let v = read_volume(&p).unwrap();
            assert!((v.affine - oblique()).abs().max() < 1e-5, "{n}: affine");
        }
    }
    let fa = read_volume(&out.join("FA.nii")).unwrap();
    let expect = pennate_dti::metrics::fa(&[2.2e-3, 1.2e-3, 1.0e-3]);
    assert!(
        fa.data.iter().all(|&f| (f - expect).abs() < 1e-6),
        "FA {:?} vs {expect}",
        &fa.data[..3]
    );
    let v1 = read_volume(&out.join("V1.nii")).unwrap();
    assert_eq!(v1.dims, [6, 5, 4, 3]);
    let n = 120;
    let e = e1_true();
    let dot = (0..3).map(|c| v1.data[c * n] * e[c]).sum::<f64>().abs();
    assert!(dot > 1.0 - 1e-6);
    let t = read_volume(&out.join("tensor.nii")).unwrap();
    assert_eq!(t.dims[3], 6);
    let csv = std::fs::read_to_string(out.join("voxels.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "i,j,k,fa,md,l1,l2,l3,e1x,e1y,e1z");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 120);
    assert!(
        rows[0].starts_with("0,0,0,") && rows[1].starts_with("0,0,1,"),
        "C order of (i, j, k)"
    );
    let r: Vec<f64> = rows[0].split(',').map(|x| x.parse().unwrap()).collect();
    // samples stored as float32: FA to ~1e-7
    assert!(
        (r[3] - expect).abs() < 1e-6 && (r[5] - 2.2e-3).abs() < 1e-9,
        "{r:?}"
    );
    let big = (8..11)
        .max_by(|&a, &b| r[a].abs().total_cmp(&r[b].abs()))
        .unwrap();
    assert!(r[big] > 0.0, "e1 sign: largest component positive");
    let qa: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("qa.json")).unwrap()).unwrap();
    assert_eq!(qa["fit"]["tensor_order"], "fsl");
    assert_eq!(qa["gradient_table"]["b0_volumes"], 1);
    assert_eq!(qa["counts"]["fitted"], 120);
    assert!(
        qa["fit"]["world_frame_rule"]
            .as_str()
            .unwrap()
            .contains("world frame")
    );
    assert!(qa["timings_s"]["fit"].as_f64().unwrap() >= 0.0);
    assert!(
        std::fs::read_to_string(out.join("qa.txt"))
            .unwrap()
            .contains("Gradients: 21 volumes")
    );
}

#[test]
fn stored_types_and_scaling_give_the_same_fit() {
    // The same signal stored as uint16 with slope 0.5 (values doubled).
    let c = write_case(|_, _, _| {});
    let v = read_volume(&c.dwi).unwrap();
    let u: Vec<u16> = v.data.iter().map(|&x| (x * 2.0).round() as u16).collect();
    let p = c.dir.path().join("u16.nii");
    let mut o = WriteOptions::new(oblique());
    o.scl_slope = 0.5;
    write_volume(&p, v.dims, Samples::U16(&u), &o).unwrap();
    let out = c.dir.path().join("o16");
    let (ok, _, err) = outcome(&[
        "dti",
        "fit",
        "--dwi",
        s(&p),
        "--bval",
        s(&c.bval),
        "--bvec",
        s(&c.bvec),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{err}");
    let qa: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("qa.json")).unwrap()).unwrap();
    assert_eq!(qa["input"]["stored_type"], "uint16");
    assert_eq!(qa["input"]["scl_slope_applied"], 0.5);
    let fa = read_volume(&out.join("FA.nii")).unwrap();
    let expect = pennate_dti::metrics::fa(&[2.2e-3, 1.2e-3, 1.0e-3]);
    assert!(
        (fa.data[0] - expect).abs() < 1e-3,
        "{} vs {expect}",
        fa.data[0]
    );
}

#[test]
fn mrtrix_table_in_scanner_frame_is_accepted() {
    let c = write_case(|_, _, _| {});
    let (b, g) = thesis_table();
    // scanner-frame vectors = R g for this (orthogonal-direction) affine
    let r: Matrix3<f64> = {
        let m = oblique().fixed_view::<3, 3>(0, 0).into_owned();
        Matrix3::from_columns(&[
            m.column(0).normalize(),
            m.column(1).normalize(),
            m.column(2).normalize(),
        ])
    };
    let gw: Vec<[f64; 3]> = g.iter().map(|v| (r * Vector3::from(*v)).into()).collect();
    let grad = c.dir.path().join("dwi.b");
    write_mrtrix(&grad, &b, &gw).unwrap();
    let out = c.dir.path().join("om");
    let (ok, _, err) = outcome(&[
        "dti",
        "fit",
        "--dwi",
        s(&c.dwi),
        "--grad",
        s(&grad),
        "--out",
        s(&out),
        "--method",
        "wls",
    ]);
    assert!(ok, "{err}");
    // V1 is now in the scanner frame: R e1
    let v1 = read_volume(&out.join("V1.nii")).unwrap();
    let ew = r * Vector3::from(e1_true());
    let dot = (0..3).map(|c| v1.data[c * 120] * ew[c]).sum::<f64>().abs();
    assert!(dot > 1.0 - 1e-6, "{dot}");
}

#[test]
fn volume_count_mismatch() {
    let c = write_case(|data, g, b| {
        // 20 image volumes for a 21-entry table
        let n = 120;
        data.truncate(20 * n);
        let _ = (g, b);
    });
    must_fail(&c, &[], &["20 volumes", "lists 21"]);
}

#[test]
fn zero_norm_vector_at_high_b() {
    let c = write_case(|_, g, _| g[4] = [0.0; 3]);
    must_fail(
        &c,
        &[],
        &["dwi.bvec", "volume 4", "zero-norm", "--b0-threshold"],
    );
}

#[test]
fn nan_vector_at_high_b() {
    let c = write_case(|_, g, _| g[9] = [f64::NAN, 0.0, 0.0]);
    must_fail(&c, &[], &["volume 9", "NaN"]);
}

#[test]
fn non_unit_vectors_are_reported_and_fitted() {
    let c = write_case(|_, g, _| g[3] = [g[3][0] * 1.05, g[3][1] * 1.05, g[3][2] * 1.05]);
    let out = c.dir.path().join("out");
    let (ok, _, err) = outcome(&fit_args(&c, &out));
    assert!(ok, "{err}");
    assert!(
        err.contains("warning") && err.contains("not unit length"),
        "{err}"
    );
    let qa = std::fs::read_to_string(out.join("qa.json")).unwrap();
    assert!(
        qa.contains("not unit length")
            && qa.contains("\"renormalised_vectors\": [\n      3\n    ]"),
        "{qa}"
    );
}

#[test]
fn fewer_than_six_directions() {
    let c = write_case(|data, g, b| {
        let n = 120;
        g.truncate(6);
        b.truncate(6);
        data.truncate(6 * n);
    });
    must_fail(&c, &[], &["only 5 non-collinear", "at least 6"]);
}

#[test]
fn nan_and_inf_samples() {
    let c = write_case(|data, _, _| {
        data[7 + 120 * 3] = f64::NAN;
        data[9 + 120 * 5] = f64::INFINITY;
    });
    must_fail(
        &c,
        &[],
        &["2 NaN/infinite samples", "(1, 1, 0)", "volume 3", "--mask"],
    );
    // masked out, they are harmless
    let m: Vec<u8> = (0..120).map(|v| (v != 7 && v != 9) as u8).collect();
    let mp = c.dir.path().join("m.nii");
    write_volume(
        &mp,
        [6, 5, 4, 1],
        Samples::U8(&m),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let out = c.dir.path().join("out");
    let mut a = fit_args(&c, &out);
    a.extend_from_slice(&["--mask", s(&mp)]);
    let (ok, _, err) = outcome(&a);
    assert!(ok, "{err}");
}

#[test]
fn malformed_and_mismatched_tables() {
    let c = write_case(|_, _, _| {});
    std::fs::write(&c.bvec, "1 0 0 0\n0 1 zz 0\n0 0 1 0\n").unwrap();
    must_fail(&c, &[], &["dwi.bvec:2", "'zz'"]);
    let c = write_case(|_, _, _| {});
    std::fs::write(&c.bval, "0 500 500\n").unwrap();
    must_fail(&c, &[], &["21 vectors", "3 b-values"]);
}

#[test]
fn bad_images_and_masks() {
    let c = write_case(|_, _, _| {});
    let m = c.dir.path().join("m.nii");
    write_volume(
        &m,
        [3, 3, 3, 1],
        Samples::U8(&[1; 27]),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    must_fail(&c, &["--mask", s(&m)], &["m.nii", "dimensions"]);
    std::fs::write(&c.dwi, b"garbage").unwrap();
    must_fail(&c, &[], &["dwi.nii.gz"]);
}

#[test]
fn outputs_never_overwrite_inputs() {
    let c = write_case(|_, _, _| {});
    // an input image named like an output, inside the output directory
    let inside = c.dir.path().join("FA.nii");
    std::fs::copy(&c.dwi, c.dir.path().join("tmp.nii.gz")).unwrap();
    let v = read_volume(&c.dwi).unwrap();
    let f: Vec<f32> = v.data.iter().map(|&x| x as f32).collect();
    write_volume(
        &inside,
        v.dims,
        Samples::F32(&f),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let before = std::fs::read(&inside).unwrap();
    let (ok, _, err) = outcome(&[
        "dti",
        "fit",
        "--dwi",
        s(&inside),
        "--bval",
        s(&c.bval),
        "--bvec",
        s(&c.bvec),
        "--out",
        s(c.dir.path()),
    ]);
    assert!(!ok);
    assert!(err.contains("is also an input"), "{err}");
    assert_eq!(std::fs::read(&inside).unwrap(), before);
}

#[test]
fn fibres_track_and_angle_error_from_a_fit() {
    let c = write_case(|_, _, _| {});
    let out = c.dir.path().join("fit");
    assert!(outcome(&fit_args(&c, &out)).0);
    let fib = c.dir.path().join("f/fibres");
    let (ok, _, err) = outcome(&[
        "dti",
        "fibres",
        "--fit",
        s(&out),
        "--out",
        s(&fib),
        "--average",
        "cube:1",
        "--orient",
        "0,0,1",
    ]);
    assert!(ok, "{err}");
    let csv = std::fs::read_to_string(fib.with_extension("csv")).unwrap();
    assert!(csv.starts_with("# world frame"));
    assert!(csv.lines().nth(1).unwrap() == "x,y,z,vx,vy,vz,fa,md");
    assert_eq!(csv.lines().count(), 2 + 120);
    // world direction = R e1 (det > 0 for this affine: FSL flip applies)
    let m = oblique().fixed_view::<3, 3>(0, 0).into_owned();
    let r = Matrix3::from_columns(&[
        m.column(0).normalize(),
        m.column(1).normalize(),
        m.column(2).normalize(),
    ]);
    let e = e1_true();
    let ew = (r * Vector3::new(-e[0], e[1], e[2])).normalize();
    let row: Vec<f64> = csv
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let d = Vector3::new(row[3], row[4], row[5]);
    assert!(d.cross(&ew).norm() < 1e-6, "{d} vs {ew}");
    assert!(d[2] > 0.0, "oriented along +z");
    let p0 = oblique() * nalgebra::Vector4::new(0.0, 0.0, 0.0, 1.0);
    assert!((row[0] - p0[0]).abs() < 1e-5);
    let ex = pennate_io::exdata::read_datapoints(&fib.with_extension("exdata")).unwrap();
    assert_eq!(ex.coordinates.len(), 120);
    assert!(
        std::fs::read_to_string(fib.with_extension("vtp"))
            .unwrap()
            .contains("Vectors=\"fibre\"")
    );

    let ang = c.dir.path().join("ang");
    let dir = format!("{},{},{}", ew[0], ew[1], ew[2]);
    let (ok, stdout, err) = outcome(&[
        "dti",
        "angle-error",
        "--fit",
        s(&out),
        "--direction",
        &dir,
        "--out",
        s(&ang),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("over 120 voxels"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ang.join("angle_error.json")).unwrap())
            .unwrap();
    assert!(j["max_deg"].as_f64().unwrap() < 1e-3, "{j}");
    // the same direction given in the table frame
    let (ok, _, _) = outcome(&[
        "dti",
        "angle-error",
        "--fit",
        s(&out),
        "--direction",
        &format!("{},{},{}", e[0], e[1], e[2]),
        "--direction-frame",
        "table",
        "--out",
        s(&ang),
    ]);
    assert!(ok);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ang.join("angle_error.json")).unwrap())
            .unwrap();
    assert!(j["max_deg"].as_f64().unwrap() < 1e-3);
    // a perpendicular direction gives 90°
    let perp = Vector3::from(ew)
        .cross(&Vector3::new(1.0, 0.0, 0.0))
        .normalize();
    let (ok, _, _) = outcome(&[
        "dti",
        "angle-error",
        "--fit",
        s(&out),
        "--direction",
        &format!("{},{},{}", perp[0], perp[1], perp[2]),
        "--out",
        s(&ang),
    ]);
    assert!(ok);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ang.join("angle_error.json")).unwrap())
            .unwrap();
    assert!((j["median_deg"].as_f64().unwrap() - 90.0).abs() < 1e-3);
    assert!(read_volume(&ang.join("angle_error.nii")).is_ok());

    let tck = c.dir.path().join("t/tracks.tck");
    let (ok, _, err) = outcome(&[
        "dti",
        "track",
        "--fit",
        s(&out),
        "--out",
        s(&tck),
        "--min-length",
        "2",
    ]);
    assert!(ok, "{err}");
    let t = pennate_io::tck::read_tck(&tck).unwrap();
    assert!(!t.streamlines.is_empty());
    // a uniform field: every streamline is straight along ew
    for l in &t.streamlines {
        let (a, b) = (Vector3::from(l[0]), Vector3::from(*l.last().unwrap()));
        assert!((b - a).normalize().cross(&ew).norm() < 1e-4);
    }
    assert!(tck.with_extension("vtp").exists());
}

#[test]
fn bench_prints_voxels_per_second() {
    let (ok, out, err) = outcome(&[
        "dti",
        "bench",
        "--shape",
        "16,16,4",
        "--threads",
        "1",
        "--repeats",
        "1",
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("M voxels/s") && out.contains("ols") && out.contains("wls"),
        "{out}"
    );
}

#[cfg(feature = "shared-tests")]
#[test]
fn small_64d_voxels_csv_matches_dipy_through_the_cli() {
    let sh = std::env::var_os("PENNATE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let d = sh.join("data/dti");
    assert!(
        d.join("small_64D.nii").exists(),
        "shared-tests: {} missing (set PENNATE_SHARED)",
        d.display()
    );
    let tmp = tempfile::tempdir().unwrap();
    for (method, csv, dfa, dang) in [
        ("ols", "small_64D_dipy_ols.csv", 1e-4, 0.01),
        ("wls", "small_64D_dipy_wls.csv", 1e-3, 0.1),
    ] {
        let out = tmp.path().join(method);
        let (ok, _, err) = outcome(&[
            "dti",
            "fit",
            "--dwi",
            s(&d.join("small_64D.nii")),
            "--bval",
            s(&d.join("small_64D.bval")),
            "--bvec",
            s(&d.join("small_64D.bvec")),
            "--method",
            method,
            "--with",
            "voxels.csv",
            "--out",
            s(&out),
        ]);
        assert!(ok, "{err}");
        let read = |p: &Path| -> Vec<Vec<f64>> {
            std::fs::read_to_string(p)
                .unwrap()
                .lines()
                .skip(1)
                .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
                .collect()
        };
        let ours = read(&out.join("voxels.csv"));
        let refr = read(&d.join(csv));
        assert_eq!(ours.len(), refr.len());
        let mut n = 0;
        for (a, b) in ours.iter().zip(&refr) {
            assert_eq!(a[..3], b[..3]);
            if b[7] < 1e-8 {
                continue;
            }
            n += 1;
            assert!(
                (a[3] - b[3]).abs() < dfa,
                "{method} {:?}: FA {} vs {}",
                &a[..3],
                a[3],
                b[3]
            );
            assert!((a[4] - b[4]).abs() < 1e-8, "{method}: MD");
            let dot = (a[8] * b[8] + a[9] * b[9] + a[10] * b[10]).abs().min(1.0);
            assert!(
                dot.acos().to_degrees() < dang,
                "{method} {:?}: angle",
                &a[..3]
            );
        }
        assert_eq!(n, 972);
        let qa = std::fs::read_to_string(out.join("qa.json")).unwrap();
        assert!(
            qa.contains("\"voxels_raw_min_eigenvalue_lt_0\": 28"),
            "{qa}"
        );
        assert!(qa.contains("\"layout\": \"NByThree\""));
    }
}

/// A volume larger than one map chunk (4096 voxels) and one CSV wave, with
/// nx not a multiple of the CSV's 8-column blocks and a tensor that changes
/// from voxel to voxel: every map holds its own voxel's value, voxels.csv
/// has every row in C order, 1 and 3 threads write identical files, and
/// skipped outputs leave the others unchanged.
#[test]
fn every_map_and_row_holds_its_voxel_and_threads_agree() {
    let dims = [37usize, 12, 10];
    let n: usize = dims.iter().product();
    let dir = tempfile::tempdir().unwrap();
    let (b, g) = thesis_table();
    // per voxel: e1 turns with i and j, eigenvalues grow with k
    let truth = |v: usize| {
        let (i, j, k) = (
            v % dims[0],
            (v / dims[0]) % dims[1],
            v / (dims[0] * dims[1]),
        );
        let (th, ph) = (0.3 + 0.05 * i as f64, 0.2 + 0.1 * j as f64);
        let e1 = Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
        let e2 = e1.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
        let e3 = e1.cross(&e2);
        let evals = [1.9e-3 + 2e-5 * k as f64, 1.1e-3, 0.8e-3];
        (
            evals,
            [e1.into(), e2.into(), e3.into()],
            2000.0 + v as f64 % 97.0,
        )
    };
    let mut data = vec![0.0f32; n * b.len()];
    for v in 0..n {
        let (ev, vecs, s0) = truth(v);
        let sig = signal(&compose_sym3(&ev, &vecs), s0, &b, &g);
        for t in 0..b.len() {
            data[v + n * t] = sig[t] as f32;
        }
    }
    let dwi = dir.path().join("dwi.nii");
    write_volume(
        &dwi,
        [dims[0], dims[1], dims[2], b.len()],
        Samples::F32(&data),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let (bval, bvec) = (dir.path().join("dwi.bval"), dir.path().join("dwi.bvec"));
    write_fsl(&bval, &bvec, &b, &g).unwrap();
    let run = |out: &Path, extra: &[&str]| {
        let mut a = vec![
            "dti",
            "fit",
            "--dwi",
            s(&dwi),
            "--bval",
            s(&bval),
            "--bvec",
            s(&bvec),
            "--out",
            s(out),
        ];
        a.extend_from_slice(extra);
        let (ok, _, err) = outcome(&a);
        assert!(ok, "{err}");
    };
    let one = dir.path().join("one");
    let three = dir.path().join("three");
    run(&one, &["--threads", "1", "--with", "all"]);
    run(&three, &["--threads", "3", "--with", "all"]);
    let names = [
        "FA", "MD", "AD", "RD", "L1", "L2", "L3", "V1", "V2", "V3", "colorFA", "tensor", "S0",
        "residual", "mask",
    ];
    let files: Vec<String> = names
        .iter()
        .map(|m| format!("{m}.nii"))
        .chain(["voxels.csv".to_string()])
        .collect();
    for f in &files {
        assert!(
            std::fs::read(one.join(f)).unwrap() == std::fs::read(three.join(f)).unwrap(),
            "{f}: 1 and 3 threads differ"
        );
    }

    // every map against the voxel's own truth (f32 samples and maps: ~1e-6
    // relative; a map in the wrong slot or voxel would be off by far more)
    let map = |m: &str| read_volume(&one.join(format!("{m}.nii"))).unwrap().data;
    let close = |a: f64, b: f64, what: &str, v: usize| {
        assert!(
            (a - b).abs() <= 1e-5 * b.abs().max(1e-3),
            "{what} at voxel {v}: {a} vs {b}"
        );
    };
    let (fa, md, ad, rd) = (map("FA"), map("MD"), map("AD"), map("RD"));
    let (l1, l2, l3, s0, res) = (map("L1"), map("L2"), map("L3"), map("S0"), map("residual"));
    let vecs = [map("V1"), map("V2"), map("V3")];
    let tensor = map("tensor");
    let rgb = std::fs::read(one.join("colorFA.nii")).unwrap();
    for v in 0..n {
        let (ev, e, s0_true) = truth(v);
        close(fa[v], pennate_dti::metrics::fa(&ev), "FA", v);
        close(md[v], (ev[0] + ev[1] + ev[2]) / 3.0, "MD", v);
        close(ad[v], ev[0], "AD", v);
        close(rd[v], 0.5 * (ev[1] + ev[2]), "RD", v);
        close(l1[v], ev[0], "L1", v);
        close(l2[v], ev[1], "L2", v);
        close(l3[v], ev[2], "L3", v);
        close(s0[v], s0_true, "S0", v);
        assert!(res[v].abs() < 1e-5, "residual at {v}: {}", res[v]);
        for (k, vk) in vecs.iter().enumerate() {
            let dot: f64 = (0..3).map(|c| vk[c * n + v] * e[k][c]).sum();
            assert!(
                dot.abs() > 1.0 - 1e-5,
                "V{} at voxel {v}: |dot| {dot}",
                k + 1
            );
        }
        // FSL order Dxx Dxy Dxz Dyy Dyz Dzz
        let d = Matrix3::from_fn(|r, c| (0..3).map(|k| ev[k] * e[k][r] * e[k][c]).sum::<f64>());
        for (c, (r0, c0)) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
            .iter()
            .enumerate()
        {
            let got = tensor[c * n + v];
            assert!(
                (got - d[(*r0, *c0)]).abs() < 5e-9,
                "tensor[{c}] at voxel {v}: {got} vs {}",
                d[(*r0, *c0)]
            );
        }
        // colorFA: RGB24 after the 352-byte header, 255 FA |e1|
        let f = pennate_dti::metrics::fa(&ev);
        for c in 0..3 {
            let want = (255.0 * f * e[0][c].abs()).round();
            let got = rgb[352 + 3 * v + c] as f64;
            assert!(
                (got - want).abs() <= 1.0,
                "colorFA[{c}] at {v}: {got} vs {want}"
            );
        }
    }
    // voxels.csv: one row per voxel in C order of (i, j, k), values of that voxel
    let csv = std::fs::read_to_string(one.join("voxels.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), n);
    let mut r = 0;
    for i in 0..dims[0] {
        for j in 0..dims[1] {
            for k in 0..dims[2] {
                let x: Vec<f64> = rows[r].split(',').map(|t| t.parse().unwrap()).collect();
                assert_eq!(&x[..3], &[i as f64, j as f64, k as f64], "row {r}");
                let v = i + dims[0] * (j + dims[1] * k);
                let (ev, e, _) = truth(v);
                assert!(
                    (x[5] - ev[0]).abs() < 5e-9,
                    "row {r}: l1 {} vs {}",
                    x[5],
                    ev[0]
                );
                let dot: f64 = (0..3).map(|c| x[8 + c] * e[0][c]).sum();
                assert!(dot.abs() > 1.0 - 1e-7, "row {r}: e1");
                r += 1;
            }
        }
    }

    // skipping outputs changes nothing in the others
    let some = dir.path().join("some");
    run(&some, &["--with", "all", "--skip", "FA,V2,voxels.csv"]);
    for f in &files {
        let skipped = ["FA.nii", "V2.nii", "voxels.csv"].contains(&f.as_str());
        assert_eq!(some.join(f).exists(), !skipped, "{f}");
        if !skipped {
            assert!(
                std::fs::read(some.join(f)).unwrap() == std::fs::read(one.join(f)).unwrap(),
                "{f} changed when others were skipped"
            );
        }
    }
}

/// The default outputs are dtifit's per-subject set (FA, MD, L1–3, V1–3, S0,
/// tensor) with the mask and the QA report, the same bytes as with
/// `--with all`; `--outputs` picks exactly; `.nii.gz` maps (written after the
/// fit) hold the same samples as the streamed `.nii` ones; bad names are
/// refused before anything is written.
#[test]
fn default_outputs_are_dtifits_set_and_streamed_maps_equal_the_others() {
    let c = write_case(|_, _, _| {});
    let run = |name: &str, extra: &[&str]| {
        let out = c.dir.path().join(name);
        let mut a = fit_args(&c, &out);
        a.extend_from_slice(extra);
        let (ok, _, err) = outcome(&a);
        assert!(ok, "{err}");
        out
    };
    let def = run("default", &[]);
    let all = run("all", &["--with", "all"]);
    let mut names: Vec<String> = std::fs::read_dir(&def)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    let expect = [
        ".pennate-set.dti-fit",
        "FA.nii",
        "L1.nii",
        "L2.nii",
        "L3.nii",
        "MD.nii",
        "S0.nii",
        "V1.nii",
        "V2.nii",
        "V3.nii",
        "mask.nii",
        "qa.json",
        "qa.txt",
        "tensor.nii",
    ];
    assert_eq!(names, expect);
    for f in expect.iter().filter(|f| f.ends_with(".nii")) {
        assert!(
            std::fs::read(def.join(f)).unwrap() == std::fs::read(all.join(f)).unwrap(),
            "{f}"
        );
    }
    let gz = run("gz", &["--with", "all", "--compress"]);
    for m in ["FA", "V1", "tensor", "mask", "residual"] {
        let a = read_volume(&all.join(format!("{m}.nii"))).unwrap();
        let b = read_volume(&gz.join(format!("{m}.nii.gz"))).unwrap();
        assert_eq!(a.data, b.data, "{m}");
    }
    let picked = run("picked", &["--outputs", "FA,V1", "--with", "voxels.csv"]);
    let mut got: Vec<String> = std::fs::read_dir(&picked)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    got.sort();
    assert_eq!(
        got,
        [
            ".pennate-set.dti-fit",
            "FA.nii",
            "V1.nii",
            "qa.json",
            "qa.txt",
            "voxels.csv"
        ]
    );
    // issue 16 §2: a rerun without voxels.csv leaves no old one beside it
    let again = run("picked", &["--outputs", "FA,V1"]);
    assert_eq!(
        common::listing(&again),
        [
            ".pennate-set.dti-fit",
            "FA.nii",
            "V1.nii",
            "qa.json",
            "qa.txt"
        ]
    );
    must_fail(&c, &["--with", "FX"], &["--with FX: not an output"]);
    must_fail(
        &c,
        &["--outputs", "voxels"],
        &["--outputs voxels: not an output"],
    );
}

/// The nonlinear methods through the command: noise-free tensors recovered,
/// their settings and counts in qa.json, a bad --sigma refused.
#[test]
fn nonlinear_methods_through_the_command() {
    let c = write_case(|_, _, _| {});
    for method in ["nlls", "nlls-pd", "restore"] {
        let out = c.dir.path().join(method);
        let mut a = fit_args(&c, &out);
        a.extend_from_slice(&["--method", method]);
        // the samples are float32: with the per-voxel MAD σ RESTORE would
        // take the b0s' rounding (larger than the weighted volumes') for
        // outliers, as DIPY's does; a noise level in signal units it is not
        if method == "restore" {
            a.extend_from_slice(&["--sigma", "1"]);
        }
        let (ok, _, err) = outcome(&a);
        assert!(ok, "{method}: {err}");
        let fa = read_volume(&out.join("FA.nii")).unwrap();
        let expect = pennate_dti::metrics::fa(&[2.2e-3, 1.2e-3, 1.0e-3]);
        assert!(
            fa.data.iter().all(|&f| (f - expect).abs() < 1e-6),
            "{method}"
        );
        let qa: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("qa.json")).unwrap()).unwrap();
        assert_eq!(qa["nonlinear"]["not_converged"], 0, "{method}");
        assert_eq!(qa["nonlinear"]["restore_excluded_samples"], 0, "{method}");
    }
    must_fail(
        &c,
        &["--method", "restore", "--sigma", "0"],
        &["sigma must be a positive number"],
    );
}

/// A mask of the right size on another grid (different affine) is applied,
/// with a warning on the terminal and in qa.json.
#[test]
fn a_mask_on_another_grid_is_warned_about() {
    let c = write_case(|_, _, _| {});
    let n: usize = DIMS.iter().product();
    let mut shifted = oblique();
    shifted[(0, 3)] += 3.0;
    let m = c.dir.path().join("mask.nii");
    write_volume(
        &m,
        [DIMS[0], DIMS[1], DIMS[2], 1],
        Samples::U8(&vec![1u8; n]),
        &WriteOptions::new(shifted),
    )
    .unwrap();
    let out = c.dir.path().join("out");
    let mut a = fit_args(&c, &out);
    a.extend_from_slice(&["--mask", s(&m)]);
    let (ok, _, err) = outcome(&a);
    assert!(ok, "{err}");
    assert!(
        err.contains("warning") && err.contains("affine differs"),
        "{err}"
    );
    let qa: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("qa.json")).unwrap()).unwrap();
    assert!(
        qa["voxels"]["mask_grid_warning"]
            .as_str()
            .unwrap()
            .contains("3.0000 mm"),
        "{}",
        qa["voxels"]
    );
    // the same mask on the DWI's own grid: no warning
    write_volume(
        &m,
        [DIMS[0], DIMS[1], DIMS[2], 1],
        Samples::U8(&vec![1u8; n]),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let out2 = c.dir.path().join("out2");
    let mut a = fit_args(&c, &out2);
    a.extend_from_slice(&["--mask", s(&m)]);
    let (ok, _, err) = outcome(&a);
    assert!(ok && !err.contains("affine differs"), "{err}");
}

/// The later commands guard every file they read (every map of the fit folder,
/// the gold standard, masks), not only qa.json: a track file named like a map
/// and an angle-error folder holding the gold standard are refused, nothing
/// overwritten.
#[test]
fn later_commands_never_overwrite_what_they_read() {
    let c = write_case(|_, _, _| {});
    let fit = c.dir.path().join("fit");
    assert!(outcome(&fit_args(&c, &fit)).0);
    let fa = fit.join("FA.nii");
    let before = std::fs::read(&fa).unwrap();
    let e = fails(&["dti", "track", "--fit", s(&fit), "--out", s(&fa)]);
    assert!(
        e.contains("is also an input") && e.contains("FA.nii"),
        "{e}"
    );
    assert_eq!(std::fs::read(&fa).unwrap(), before);
    // the gold standard named like the map angle-error writes
    let ang = c.dir.path().join("ang");
    std::fs::create_dir(&ang).unwrap();
    let gold = ang.join("angle_error.nii");
    std::fs::copy(fit.join("V1.nii"), &gold).unwrap();
    let gold_before = std::fs::read(&gold).unwrap();
    let e = fails(&[
        "dti",
        "angle-error",
        "--fit",
        s(&fit),
        "--gold",
        s(&gold),
        "--out",
        s(&ang),
    ]);
    assert!(e.contains("is also an input"), "{e}");
    assert_eq!(std::fs::read(&gold).unwrap(), gold_before);
    assert_eq!(listing(&ang), vec!["angle_error.nii".to_string()]);
}

/// Requests that would exhaust memory or never end, or that mean nothing,
/// are refused before any work, naming the option (issue 16 §3, §4).
#[test]
fn tracking_and_averaging_requests_are_bounded() {
    let c = write_case(|_, _, _| {});
    let fit = c.dir.path().join("fit");
    assert!(outcome(&fit_args(&c, &fit)).0);
    let out = c.dir.path().join("t.tck");
    for (extra, word) in [
        (
            vec!["--seeds-per-axis", "100000"],
            "--seeds-per-axis 100000",
        ),
        (
            vec!["--step", "1e-300", "--max-length", "1e300"],
            "steps per direction",
        ),
        (vec!["--max-angle", "360"], "--max-angle"),
        (vec!["--max-angle=-10"], "--max-angle"),
    ] {
        let mut args = vec!["dti", "track", "--fit", s(&fit), "--out", s(&out)];
        args.extend(extra.iter().copied());
        let e = fails(&args);
        assert!(e.contains(word), "{extra:?}: {e}");
        assert!(!out.exists());
    }
    let dir = c.dir.path().join("samples");
    let e = fails(&[
        "dti",
        "fibres",
        "--fit",
        s(&fit),
        "--average",
        "cube:100000",
        "--out",
        s(&dir),
    ]);
    assert!(e.contains("wider than the image"), "{e}");
    assert!(!dir.with_extension("csv").exists());
}

/// `dti convert` on the two real Siemens mosaics writes NIfTI + FSL tables with
/// nibabel's numbers (48 slices; direction (0.00507649, 0.9999745, −0.00502361)
/// in nibabel's voxel order, which is (0.9999745, −0.00507649, −0.00502361) in
/// pennate's and dcm2niix's); `dti fit --dicom` reads the same series and refuses
/// it for what it is: two volumes cannot determine a tensor.
#[cfg(feature = "shared-tests")]
#[test]
fn dicom_series_convert_and_fit_through_the_cli() {
    let sh = std::env::var_os("PENNATE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let src = sh.join("data/dti/dicom_siemens");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("nii/x.nii.gz");
    let (ok, _, err) = outcome(&["dti", "convert", s(&src), "--out", s(&out)]);
    assert!(ok, "{err}");
    assert!(err.contains("128x128x48 voxels x 2 volumes"), "{err}");
    let v = read_volume(&out).unwrap();
    assert_eq!(v.dims, [128, 128, 48, 2]);
    let bvec = std::fs::read_to_string(tmp.path().join("nii/x.bvec")).unwrap();
    let rows: Vec<Vec<f64>> = bvec
        .lines()
        .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
        .collect();
    let g = [rows[0][1], rows[1][1], rows[2][1]];
    for (a, b) in g.iter().zip([0.9999745, -0.00507649, -0.00502361]) {
        assert!((a - b).abs() < 1e-5, "{g:?}");
    }
    let (ok, _, err) = outcome(&[
        "dti",
        "fit",
        "--dicom",
        s(&src),
        "--out",
        s(&tmp.path().join("fit")),
    ]);
    assert!(!ok && err.contains("needs at least 6"), "{err}");
    assert!(!tmp.path().join("fit").exists());
}

#[test]
fn dicom_input_errors_name_the_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = tmp.path().join("fit");
    let (ok, _, err) = outcome(&["dti", "fit", "--dicom", s(&empty), "--out", s(&out)]);
    assert!(
        !ok && err.contains(s(&empty)) && !err.contains("panicked"),
        "{err}"
    );
    assert!(!out.exists());
    // --dicom carries its own table
    let (ok, _, err) = outcome(&[
        "dti",
        "fit",
        "--dicom",
        s(&empty),
        "--bval",
        "b",
        "--bvec",
        "v",
        "--out",
        s(&out),
    ]);
    assert!(!ok && err.contains("cannot be used with"), "{err}");
}

// ------------------------------------------------- synthetic enhanced DICOM
//
// A compact enhanced multi-frame MR writer, local to this file: pennate-io's
// (tests/dicom_series.rs) is a test helper of another crate, which integration
// tests here cannot import.

mod enhanced {
    use std::path::Path;

    use dicom::core::value::{DataSetSequence, PrimitiveValue, Value};
    use dicom::core::{DataElement, Length, Tag, VR};
    use dicom::object::{FileMetaTableBuilder, InMemDicomObject};

    type El = DataElement<InMemDicomObject>;

    fn ds(tag: Tag, v: &[f64]) -> El {
        let s: Vec<String> = v.iter().map(|x| format!("{x:.10}")).collect();
        DataElement::new(tag, VR::DS, PrimitiveValue::from(s.join("\\")))
    }
    fn fd(tag: Tag, v: &[f64]) -> El {
        DataElement::new(
            tag,
            VR::FD,
            PrimitiveValue::F64(v.iter().copied().collect()),
        )
    }
    fn us(tag: Tag, v: u16) -> El {
        DataElement::new(tag, VR::US, PrimitiveValue::from(v))
    }
    fn ul(tag: Tag, v: &[u32]) -> El {
        DataElement::new(
            tag,
            VR::UL,
            PrimitiveValue::U32(v.iter().copied().collect()),
        )
    }
    fn text(tag: Tag, vr: VR, v: &str) -> El {
        DataElement::new(tag, vr, PrimitiveValue::from(v))
    }
    fn seq(tag: Tag, items: Vec<El>) -> El {
        let item = InMemDicomObject::from_element_iter(items);
        DataElement::new(
            tag,
            VR::SQ,
            Value::Sequence(DataSetSequence::new(vec![item], Length::UNDEFINED)),
        )
    }

    /// Axial geometry (rows along +x = L, columns along +y = P, slices along +z),
    /// 2 mm pixels, 3 mm slices: `dims` = (columns, rows, slices).
    pub struct Series<'a> {
        pub dims: [usize; 3],
        /// (b in s/mm², LPS unit direction) per volume.
        pub table: &'a [(f64, [f64; 3])],
        /// RescaleSlope (physical = slope · stored).
        pub slope: f64,
        /// Stored value at (column, row, slice, volume).
        pub stored: &'a dyn Fn(usize, usize, usize, usize) -> u16,
    }

    fn header(obj: &mut InMemDicomObject, s: &Series, frames: usize) {
        let [cols, rows, _] = s.dims;
        for e in [
            text(Tag(0x0008, 0x0016), VR::UI, "1.2.840.10008.5.1.4.1.1.4.1"),
            text(Tag(0x0008, 0x0018), VR::UI, "1.2.3.4.1500.1"),
            text(Tag(0x0008, 0x0060), VR::CS, "MR"),
            text(Tag(0x0018, 0x5100), VR::CS, "HFS"),
            text(Tag(0x0020, 0x000E), VR::UI, "1.2.3.4.1500"),
            text(Tag(0x0020, 0x0013), VR::IS, "1"),
            text(Tag(0x0028, 0x0008), VR::IS, &frames.to_string()),
            us(Tag(0x0028, 0x0002), 1),
            text(Tag(0x0028, 0x0004), VR::CS, "MONOCHROME2"),
            us(Tag(0x0028, 0x0010), rows as u16),
            us(Tag(0x0028, 0x0011), cols as u16),
            us(Tag(0x0028, 0x0100), 16),
            us(Tag(0x0028, 0x0101), 16),
            us(Tag(0x0028, 0x0102), 15),
            us(Tag(0x0028, 0x0103), 0),
        ] {
            obj.put(e);
        }
        let shared = vec![
            seq(
                Tag(0x0028, 0x9110),
                vec![
                    ds(Tag(0x0028, 0x0030), &[2.0, 2.0]),
                    ds(Tag(0x0018, 0x0050), &[3.0]),
                ],
            ),
            seq(
                Tag(0x0020, 0x9116),
                vec![ds(Tag(0x0020, 0x0037), &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0])],
            ),
            seq(
                Tag(0x0028, 0x9145),
                vec![
                    ds(Tag(0x0028, 0x1053), &[s.slope]),
                    ds(Tag(0x0028, 0x1052), &[0.0]),
                ],
            ),
        ];
        obj.put(DataElement::new(
            Tag(0x5200, 0x9229),
            VR::SQ,
            Value::Sequence(DataSetSequence::new(
                vec![InMemDicomObject::from_element_iter(shared)],
                Length::UNDEFINED,
            )),
        ));
    }

    /// Per-frame groups of slice `k`, volume `t`: position, stack and time index,
    /// diffusion b and direction.
    fn frame(k: usize, t: usize, b: f64, g: &[f64; 3]) -> InMemDicomObject {
        let mut diff = vec![
            fd(Tag(0x0018, 0x9087), &[b]),
            text(
                Tag(0x0018, 0x9075),
                VR::CS,
                if b > 0.0 { "DIRECTIONAL" } else { "NONE" },
            ),
        ];
        if b > 0.0 {
            diff.push(seq(Tag(0x0018, 0x9076), vec![fd(Tag(0x0018, 0x9089), g)]));
        }
        let (k1, t1) = (k as u32 + 1, t as u32 + 1);
        InMemDicomObject::from_element_iter([
            seq(
                Tag(0x0020, 0x9111),
                vec![
                    text(Tag(0x0020, 0x9056), VR::SH, "1"),
                    ul(Tag(0x0020, 0x9057), &[k1]),
                    ul(Tag(0x0020, 0x9128), &[t1]),
                    ul(Tag(0x0020, 0x9157), &[k1, t1]),
                ],
            ),
            seq(
                Tag(0x0020, 0x9113),
                vec![ds(
                    Tag(0x0020, 0x0032),
                    &[-3.0, -2.0, 10.0 + 3.0 * k as f64],
                )],
            ),
            seq(Tag(0x0018, 0x9117), diff),
        ])
    }

    /// Writes the series as one enhanced MR file `path` (explicit VR little endian).
    pub fn write(path: &Path, s: &Series) {
        let [cols, rows, nz] = s.dims;
        let mut obj = InMemDicomObject::new_empty();
        header(&mut obj, s, nz * s.table.len());
        let (mut frames, mut px) = (Vec::new(), Vec::new());
        for (t, (b, g)) in s.table.iter().enumerate() {
            for k in 0..nz {
                frames.push(frame(k, t, *b, g));
                for r in 0..rows {
                    px.extend((0..cols).map(|c| (s.stored)(c, r, k, t)));
                }
            }
        }
        obj.put(DataElement::new(
            Tag(0x5200, 0x9230),
            VR::SQ,
            Value::Sequence(DataSetSequence::new(frames, Length::UNDEFINED)),
        ));
        obj.put(DataElement::new(
            Tag(0x7FE0, 0x0010),
            VR::OW,
            PrimitiveValue::U16(px.into()),
        ));
        obj.with_meta(FileMetaTableBuilder::new().transfer_syntax("1.2.840.10008.1.2.1"))
            .unwrap()
            .write_to_file(path)
            .unwrap();
    }
}

/// `dti fit --dicom` on a synthetic enhanced multi-frame series (4 × 3 × 2
/// voxels, b0 + 9 directions at b = 1000 s/mm², stored as u16 with
/// RescaleSlope 1/16) fits the tensor it was made from — eigenvalues
/// (1.7, 0.3, 0.3)·1e-3 mm²/s, principal axis e along LPS (0.6, −0.5, 0.62) —
/// and gives the same maps as `dti convert` followed by `dti fit` on the NIfTI.
/// FA and MD are checked against the closed form, V1 against e in the image
/// frame: for this axial series (rows along L, columns along P) the project's
/// (dcm2niix's) bvec frame is LPS with y negated (docs/notes/dicom.md;
/// pennate-io's `axial_series_follows_dcm2niix_conventions`), so V1 = ±(eₓ, −e_y, e_z).
#[test]
fn a_synthetic_enhanced_dicom_series_is_fitted_through_the_cli_as_its_nifti_conversion() {
    let u = |v: [f64; 3]| Vector3::from(v).normalize();
    let e = u([0.6, -0.5, 0.62]);
    let (l_par, l_perp) = (1.7e-3, 0.3e-3);
    // D = λ⊥ I + (λ∥ − λ⊥) e eᵀ (axially symmetric)
    let d = Matrix3::identity() * l_perp + e * e.transpose() * (l_par - l_perp);
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let mut table = vec![(0.0, [0.0; 3])];
    for g in [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [s2, s2, 0.0],
        [s2, -s2, 0.0],
        [s2, 0.0, s2],
        [s2, 0.0, -s2],
        [0.0, s2, s2],
        [0.0, s2, -s2],
    ] {
        table.push((1000.0, g));
    }
    let slope = 1.0 / 16.0; // exact in f32 (scl_slope) and in the DS string
    let s0 = |c: usize, r: usize, k: usize| 1200.0 + 100.0 * (c + 2 * r + 5 * k) as f64;
    let stored = |c: usize, r: usize, k: usize, t: usize| {
        let (b, g) = table[t];
        let g = Vector3::from(g);
        let sig = s0(c, r, k) * (-b * (g.transpose() * d * g)[0]).exp();
        (sig / slope).round() as u16
    };
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("dicom");
    std::fs::create_dir(&src).unwrap();
    let dims = [4, 3, 2];
    enhanced::write(
        &src.join("EN0001"),
        &enhanced::Series {
            dims,
            table: &table,
            slope,
            stored: &stored,
        },
    );

    let out1 = tmp.path().join("fit_dicom");
    ok(&["dti", "fit", "--dicom", s(&src), "--out", s(&out1)]);

    // closed forms: MD = mean eigenvalue; FA = √(3/2)·|λ − MD|/|λ|
    let l = [l_par, l_perp, l_perp];
    let md = l.iter().sum::<f64>() / 3.0;
    let fa = (1.5 * l.iter().map(|x| (x - md).powi(2)).sum::<f64>()
        / l.iter().map(|x| x * x).sum::<f64>())
    .sqrt();
    let n = dims.iter().product::<usize>();
    let fa1 = read_volume(&out1.join("FA.nii")).unwrap();
    let md1 = read_volume(&out1.join("MD.nii")).unwrap();
    let v1 = read_volume(&out1.join("V1.nii")).unwrap();
    assert_eq!(fa1.dims[..3], dims);
    let e_img = Vector3::new(e[0], -e[1], e[2]);
    let (mut fa_err, mut md_err, mut dot_min) = (0.0f64, 0.0f64, 1.0f64);
    for vox in 0..n {
        fa_err = fa_err.max((fa1.data[vox] - fa).abs());
        md_err = md_err.max((md1.data[vox] - md).abs());
        let v = Vector3::new(v1.data[vox], v1.data[vox + n], v1.data[vox + 2 * n]);
        dot_min = dot_min.min(v.dot(&e_img).abs());
    }
    eprintln!(
        "FA {fa:.6}: max error {fa_err:.2e}; MD {md:.4e}: max error {md_err:.2e}; \
         min |V1·e| {dot_min:.9}"
    );
    // u16 rounding: ≤ 0.5/16 on signals ≥ 219 (relative ≤ 1.5e-4 in ln S)
    assert!(fa_err < 1e-3, "FA off by {fa_err}");
    assert!(md_err < 1e-7, "MD off by {md_err}");
    assert!(dot_min > 0.999, "V1 off e: |V1·e| = {dot_min}");

    // the same series through its NIfTI + FSL conversion
    let nii = tmp.path().join("nii/x.nii.gz");
    ok(&["dti", "convert", s(&src), "--out", s(&nii)]);
    let out2 = tmp.path().join("fit_nifti");
    ok(&[
        "dti",
        "fit",
        "--dwi",
        s(&nii),
        "--bval",
        s(&tmp.path().join("nii/x.bval")),
        "--bvec",
        s(&tmp.path().join("nii/x.bvec")),
        "--out",
        s(&out2),
    ]);
    for map in ["FA", "MD", "V1", "L1", "L2", "L3"] {
        let a = read_volume(&out1.join(format!("{map}.nii"))).unwrap();
        let b = read_volume(&out2.join(format!("{map}.nii"))).unwrap();
        assert_eq!(a.dims, b.dims, "{map}");
        assert!((a.affine - b.affine).abs().max() < 1e-9, "{map}: affine");
        let worst = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst == 0.0,
            "{map}: DICOM and NIfTI fits differ by {worst}"
        );
    }
}

/// `--within-mesh` ends every streamline where it leaves the mesh (a linear
/// box covering the lower half of the tracts along their main axis), and
/// `--fa-max` below the data's FA (0.41) stops every seed; a maximum at or
/// below `--fa-stop` is refused, naming the option.
#[test]
fn track_stops_at_a_mesh_boundary_and_above_an_upper_fa() {
    use pennate_mesh::ValueLabel;
    use pennate_mesh::generate::{BoxBasis, generate_box};
    let c = write_case(|_, _, _| {});
    let fit = c.dir.path().join("fit");
    assert!(outcome(&fit_args(&c, &fit)).0);
    let free = c.dir.path().join("free.tck");
    let base = ["dti", "track", "--fit", s(&fit), "--min-length", "0"];
    let (ok, _, err) = outcome(&[&base[..], &["--out", s(&free)]].concat());
    assert!(ok, "{err}");
    let all: Vec<[f64; 3]> = pennate_io::tck::read_tck(&free)
        .unwrap()
        .streamlines
        .concat();
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in &all {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    // the tracts' main axis: the world direction they spread along most
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap();
    let mid = 0.5 * (lo[axis] + hi[axis]);
    let mut size = [0.0; 3];
    for a in 0..3 {
        size[a] = if a == axis {
            mid - lo[a] + 1.0
        } else {
            hi[a] - lo[a] + 2.0
        };
    }
    let mut g = generate_box(size, [1, 1, 1], BoxBasis::LinearLagrange);
    for n in 0..g.mesh.node_count() {
        for a in 0..3 {
            let v = g
                .coordinates
                .node_value(n, a, ValueLabel::Value, 0)
                .unwrap();
            g.coordinates
                .set_node_value(n, a, ValueLabel::Value, 0, v + lo[a] - 1.0);
        }
    }
    let mesh = c.dir.path().join("half.exf");
    let region = pennate_mesh::Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    };
    pennate_io::ex::write_region(&mesh, &region).unwrap();
    let within = c.dir.path().join("within.tck");
    let (ok, _, err) =
        outcome(&[&base[..], &["--within-mesh", s(&mesh), "--out", s(&within)]].concat());
    assert!(ok, "{err}");
    let t = pennate_io::tck::read_tck(&within).unwrap();
    assert!(!t.streamlines.is_empty());
    let inside: Vec<[f64; 3]> = t.streamlines.concat();
    assert!(
        inside.iter().all(|p| p[axis] <= mid + 1e-9),
        "a point past the mesh"
    );
    let top = inside.iter().map(|p| p[axis]).fold(f64::MIN, f64::max);
    assert!(
        top > mid - 1.0,
        "stopped short of the boundary: {top} < {mid}"
    );
    assert!(t.properties.iter().any(|(k, _)| k == "within_mesh"));

    let high = c.dir.path().join("high.tck");
    let (ok, _, err) = outcome(&[&base[..], &["--fa-max", "0.3", "--out", s(&high)]].concat());
    assert!(ok, "{err}");
    assert!(
        pennate_io::tck::read_tck(&high)
            .unwrap()
            .streamlines
            .is_empty()
    );
    let e = fails(&[&base[..], &["--fa-max", "0.2", "--out", s(&high)]].concat());
    assert!(e.contains("--fa-max"), "{e}");
}

/// A noisy DWI of `dims` voxels (so OLS and WLS maps differ), as float32.
fn write_noisy_case(dims: [usize; 3]) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let (b, g) = thesis_table();
    let e1 = e1_true();
    let e2 = Vector3::from(e1)
        .cross(&Vector3::new(1.0, 0.0, 0.0))
        .normalize();
    let e3 = Vector3::from(e1).cross(&e2);
    let d = compose_sym3(&[2.2e-3, 1.2e-3, 1.0e-3], &[e1, e2.into(), e3.into()]);
    let sig = signal(&d, 3000.0, &b, &g);
    let n: usize = dims.iter().product();
    let mut data = vec![0.0f32; n * b.len()];
    for t in 0..b.len() {
        for v in 0..n {
            // deterministic ±3 % "noise"
            let u = ((v * 7919 + t * 104_729) % 1009) as f64 / 1009.0 - 0.5;
            data[v + n * t] = (sig[t] * (1.0 + 0.06 * u)) as f32;
        }
    }
    case_files(dir, "dwi.nii", dims, &data, &b, &g)
}

/// The files of a `dti fit` folder: name → bytes (qa.json as its method,
/// since its timings differ between runs; qa.txt left out for the same
/// reason).
fn fit_set(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    listing(dir)
        .into_iter()
        .filter(|n| n != "qa.txt" && dir.join(n).is_file())
        .map(|n| {
            let bytes = if n == "qa.json" {
                let v = read_json(&dir.join(&n));
                v["fit"]["method"].to_string().into_bytes()
            } else {
                std::fs::read(dir.join(&n)).unwrap()
            };
            (n, bytes)
        })
        .collect()
}

/// Issue 16 §2: SIGINT or SIGTERM at random moments of a `dti fit` rerun
/// into a folder holding an earlier (OLS) fit leaves either that set or the
/// complete new (WLS) one — never a mix, a temporary file, a staging folder
/// or a lock. Before, the maps were renamed in one by one and qa.json after
/// them, and the default signal action left `.NAME.tmpPID` files.
#[cfg(unix)]
#[test]
fn signals_at_random_moments_leave_the_old_set_or_the_new_never_a_mix() {
    let c = write_noisy_case([48, 40, 16]);
    let (old_dir, new_dir) = (c.dir.path().join("ols"), c.dir.path().join("wls"));
    let with = |out: &Path, method: &'static str| {
        let mut a: Vec<String> = fit_args(&c, out).iter().map(|x| x.to_string()).collect();
        a.extend([
            "--method".into(),
            method.into(),
            "--with".into(),
            "all".into(),
        ]);
        a
    };
    let t0 = std::time::Instant::now();
    let args = with(&old_dir, "ols");
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let args = with(&new_dir, "wls");
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let full = t0.elapsed().as_secs_f64() / 2.0;
    let (old, new) = (fit_set(&old_dir), fit_set(&new_dir));
    assert_ne!(
        old["FA.nii"], new["FA.nii"],
        "the two sets must differ to tell them apart"
    );
    assert_eq!(old.len(), new.len());
    let out = c.dir.path().join("out");
    let copy_old = || {
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir(&out).unwrap();
        for n in listing(&old_dir) {
            std::fs::copy(old_dir.join(&n), out.join(&n)).unwrap();
        }
    };
    copy_old();
    let mut seed: u64 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let (mut kept, mut replaced) = (0, 0);
    for k in 0..16 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let delay = full * 1.1 * ((seed >> 11) as f64 / (1u64 << 53) as f64);
        let signal = if k % 2 == 0 {
            libc::SIGINT
        } else {
            libc::SIGTERM
        };
        let child = pennate()
            .args(with(&out, "wls"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(delay));
        // SAFETY: kill(2) on our own child's pid, which has not been reaped
        unsafe {
            libc::kill(child.id() as libc::pid_t, signal);
        }
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{err}");
        let names = listing(&out);
        let hidden: Vec<&String> = names.iter().filter(|n| is_leftover(n)).collect();
        assert!(
            hidden.is_empty(),
            "signal {signal} after {delay:.3} s left {hidden:?}\n{err}"
        );
        let got = fit_set(&out);
        if got == old {
            kept += 1;
        } else {
            assert!(
                got == new,
                "signal {signal} after {delay:.3} s: a mix of the old and new sets\n{err}"
            );
            replaced += 1;
            copy_old();
        }
    }
    eprintln!("old set kept {kept} times, new set complete {replaced} times (one run {full:.2} s)");
}

/// A hidden file a run must not leave behind: anything but the set's
/// manifest (`.pennate-set.KIND`, which lists the files of the last set).
fn is_leftover(name: &str) -> bool {
    name.starts_with('.') && !name.starts_with(".pennate-set.")
}

/// Issue 16 §2: when one output of `dti fit` cannot be written (a folder
/// named like it), the rerun is refused naming that file before the fit, and
/// the earlier fit's other files stay as they were (before, the other 11
/// were replaced and the message, "Is a directory (os error 21)", named no
/// file).
#[test]
fn an_output_that_cannot_be_written_is_named_and_the_old_set_kept() {
    let c = write_noisy_case([8, 6, 4]);
    let out = c.dir.path().join("out");
    let mut a = fit_args(&c, &out);
    a.extend(["--method", "ols"]);
    ok(&a);
    let old = fit_set(&out);
    std::fs::remove_file(out.join("MD.nii")).unwrap();
    std::fs::create_dir(out.join("MD.nii")).unwrap();
    let mut a = fit_args(&c, &out);
    a.extend(["--method", "wls"]);
    let e = fails(&a);
    assert!(e.contains("MD.nii") && e.contains("is a folder"), "{e}");
    let now = fit_set(&out);
    for (name, bytes) in &old {
        if name != "MD.nii" {
            assert_eq!(now.get(name), Some(bytes), "{name} changed");
        }
    }
    assert!(
        listing(&out).iter().all(|n| !is_leftover(n)),
        "{:?}",
        listing(&out)
    );
}

/// `--compress` maps and voxels.csv are written while the fit runs; a fit
/// that fails after some slices were written (a NaN sample inside the mask
/// of the last slice) leaves no file in a new folder, no folder at all, and
/// in a folder holding an earlier fit that fit's set byte for byte, with no
/// temporary file beside it.
#[test]
fn a_fit_failing_midway_leaves_no_half_written_gzip_or_csv_set() {
    let good = write_case(|_, _, _| {});
    // voxel (5, 0, 3): the last slice of 6 x 5 x 4; volume 4
    let bad = write_case(|data, _, _| data[5 + 30 * 3 + 120 * 4] = f64::NAN);
    let extra = ["--with", "all", "--compress"];
    must_fail(&bad, &extra, &["NaN", "(5, 0, 3)", "volume 4"]);
    let out = good.dir.path().join("old");
    let mut a = fit_args(&good, &out);
    a.extend_from_slice(&extra);
    ok(&a);
    let old = fit_set(&out);
    assert!(old.contains_key("FA.nii.gz") && old.contains_key("voxels.csv"));
    let mut a = fit_args(&bad, &out);
    a.extend_from_slice(&extra);
    a.extend(["--method", "wls"]);
    let e = fails(&a);
    assert!(e.contains("NaN"), "{e}");
    assert_eq!(fit_set(&out), old, "the earlier set must stay whole");
    assert!(
        listing(&out).iter().all(|n| !is_leftover(n)),
        "{:?}",
        listing(&out)
    );
}
