//! `pennate dti architecture` end to end: tracts from a .tck against a plane
//! (numbers in tracts.csv and architecture.json, files listed), tracts seeded
//! on aponeurosis points and grown through a `dti fit` of a phantom at a known
//! pennation, and bad input refused with nothing written.

use std::path::Path;

use nalgebra::Matrix4;
use pennate_dti::eig3::compose_sym3;
use pennate_dti::synth::{signal, thesis_table};
use pennate_io::gradients::write_fsl;
use pennate_io::nifti::{Samples, WriteOptions, write_volume};
use pennate_io::tck::{Tracks, write_tck};

mod common;
use common::*;

fn straight(start: [f64; 3], deg: f64, length: f64) -> Vec<[f64; 3]> {
    let t = [deg.to_radians().cos(), 0.0, deg.to_radians().sin()];
    (0..=(length * 2.0) as usize)
        .map(|i| std::array::from_fn(|c| start[c] + 0.5 * i as f64 * t[c]))
        .collect()
}

fn csv_rows(p: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

#[test]
fn tracts_from_a_tck_against_a_plane() {
    let dir = tempfile::tempdir().unwrap();
    let tck = dir.path().join("t.tck");
    let mut lines: Vec<Vec<[f64; 3]>> = [10.0, 20.0, 30.0]
        .iter()
        .map(|&a| straight([0.0, 0.0, -5.0], a, 40.0))
        .collect();
    lines.push(straight([0.0, 0.0, -5.0], 20.0, 4.0)); // too short
    write_tck(
        &tck,
        &Tracks {
            streamlines: lines,
            properties: Vec::new(),
        },
    )
    .unwrap();
    let out = dir.path().join("arch");
    let (done, _, err) = outcome(&[
        "dti",
        "architecture",
        "--tracks",
        s(&tck),
        "--aponeurosis-plane",
        "0,0,-5,0,0,3",
        "--out",
        s(&out),
    ]);
    assert!(done, "{err}");
    assert!(err.contains("3 of 4 tracts measured (1 rejected)"), "{err}");
    for f in [
        "tracts.csv",
        "architecture.json",
        "tracts.vtp",
        "length.png",
        "pennation.png",
        "curvature.png",
        "tracts.tck",
        "length_mm.tsf",
        "pennation_deg.tsf",
        "curvature_per_m.tsf",
    ] {
        assert!(out.join(f).exists(), "{f}");
        assert!(err.contains(f), "{f} not listed: {err}");
    }
    let rows = csv_rows(&out.join("tracts.csv"));
    assert_eq!(rows.len(), 3);
    // the ParaView copy carries the measures as point data of the tracts,
    // and the histograms are PNG images (signature, and more than a header)
    let vtp = std::fs::read(out.join("tracts.vtp")).unwrap();
    let vtp = String::from_utf8_lossy(&vtp);
    for name in ["length_mm", "pennation_deg", "curvature_per_m", "tract"] {
        assert!(
            vtp.contains(&format!("Name=\"{name}\"")),
            "tracts.vtp has no point array {name}"
        );
    }
    assert!(vtp.contains("<Lines>") && vtp.contains("NumberOfLines=\"3\""));
    for png in ["length.png", "pennation.png", "curvature.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{png} is not a PNG"
        );
        assert!(bytes.len() > 2000, "{png}: {} bytes", bytes.len());
    }
    // the MRtrix copies: one streamline per accepted tract, and per-point
    // scalars matching it, with the CSV's values (float32)
    let smoothed = pennate_io::tck::read_tck(&out.join("tracts.tck")).unwrap();
    assert_eq!(smoothed.streamlines.len(), 3);
    for (name, column) in [("length_mm.tsf", 1), ("pennation_deg.tsf", 2)] {
        let per_tract = tsf_values(&out.join(name));
        assert_eq!(per_tract.len(), 3, "{name}");
        for ((values, line), r) in per_tract.iter().zip(&smoothed.streamlines).zip(&rows) {
            assert_eq!(values.len(), line.len(), "{name}");
            assert!(
                values
                    .iter()
                    .all(|v| (v - r[column]).abs() < 1e-4 * r[column].abs().max(1.0))
            );
        }
    }
    // .tck stores float32 points: ~1e-7 relative
    for (r, angle) in rows.iter().zip([10.0, 20.0, 30.0]) {
        assert!((r[1] - 40.0).abs() < 1e-5, "length {}", r[1]);
        assert!((r[2] - angle).abs() < 1e-4, "pennation {}", r[2]);
        assert!(r[3].abs() < 1e-3, "curvature {}", r[3]);
    }
    let j = read_json(&out.join("architecture.json"));
    assert_eq!(j["tracts"], 4);
    assert_eq!(j["accepted"], 3);
    assert_eq!(j["rejected"]["too_short"], 1);
    assert!((j["pennation_deg"]["mean"].as_f64().unwrap() - 20.0).abs() < 1e-4);

    // per region: a label image (label 3 around the common origin)
    let labels = dir.path().join("labels.nii");
    let mut affine = Matrix4::identity();
    affine[(2, 3)] = -6.0; // voxel (i, j, k) at (i, j, k − 6) mm
    write_volume(
        &labels,
        [4, 4, 4, 1],
        Samples::U8(&[3u8; 64]),
        &WriteOptions::new(affine),
    )
    .unwrap();
    let by_region = dir.path().join("regions");
    ok(&[
        "dti",
        "architecture",
        "--tracks",
        s(&tck),
        "--aponeurosis-plane",
        "0,0,-5,0,0,3",
        "--regions",
        s(&labels),
        "--out",
        s(&by_region),
    ]);
    let j = read_json(&by_region.join("architecture.json"));
    assert_eq!(j["regions"][0]["label"], 3, "{j}");
    assert_eq!(j["regions"][0]["tracts"], 3);
    assert!((j["regions"][0]["pennation_deg"]["mean"].as_f64().unwrap() - 20.0).abs() < 1e-4);

    // bad input: nothing written
    for (extra, expect) in [
        (vec!["--aponeurosis-plane", "0,0,1"], "six numbers"),
        (vec!["--aponeurosis-plane", "0,0,0,0,0,0"], "zero vector"),
        (
            vec!["--aponeurosis-plane", "0,0,0,0,0,1", "--order", "0"],
            "polynomial order 0",
        ),
    ] {
        let bad = dir.path().join("bad");
        let mut a = vec!["dti", "architecture", "--tracks", s(&tck), "--out", s(&bad)];
        a.extend(extra);
        let e = fails(&a);
        assert!(e.contains(expect), "{e}");
        assert!(!bad.exists());
    }
    // an output may not overwrite an input
    let clash = dir.path().join("clash");
    std::fs::create_dir(&clash).unwrap();
    let apo = clash.join("tracts.csv");
    std::fs::write(&apo, "x,y,z\n0,0,-5\n1,0,-5\n0,1,-5\n1,1,-5\n").unwrap();
    let before = std::fs::read(&apo).unwrap();
    let e = fails(&[
        "dti",
        "architecture",
        "--tracks",
        s(&tck),
        "--aponeurosis-points",
        s(&apo),
        "--neighbours",
        "3",
        "--out",
        s(&clash),
    ]);
    assert!(e.contains("also an input"), "{e}");
    assert_eq!(std::fs::read(&apo).unwrap(), before);
    assert_eq!(listing(&clash), ["tracts.csv"]);
}

/// `dti fit` of a phantom of 1 mm voxels (identity affine, 48 × 8 × 16) with
/// fibres at 25° to the plane z = 0 in the x–z plane (FSL bvecs with
/// det(A) > 0: the table's x is flipped, which pennation, |t · n| with n = z,
/// does not see); returns the fit folder.
fn fit_25_degree_phantom(dir: &Path) -> std::path::PathBuf {
    let dims = [48usize, 8, 16];
    let n: usize = dims.iter().product();
    let (b, g) = thesis_table();
    let a = 25f64.to_radians();
    let e1 = [-a.cos(), 0.0, a.sin()];
    let e2 = [0.0, 1.0, 0.0];
    let e3 = [a.sin(), 0.0, a.cos()];
    let sig = signal(
        &compose_sym3(&[2.1e-3, 1.1e-3, 0.9e-3], &[e1, e2, e3]),
        1000.0,
        &b,
        &g,
    );
    let mut data = vec![0.0f32; n * b.len()];
    for t in 0..b.len() {
        for v in 0..n {
            data[v + n * t] = sig[t] as f32;
        }
    }
    let dwi = dir.join("dwi.nii");
    let dims4 = [dims[0], dims[1], dims[2], b.len()];
    write_volume(
        &dwi,
        dims4,
        Samples::F32(&data),
        &WriteOptions::new(Matrix4::identity()),
    )
    .unwrap();
    let (bval, bvec) = (dir.join("dwi.bval"), dir.join("dwi.bvec"));
    write_fsl(&bval, &bvec, &b, &g).unwrap();
    let fit = dir.join("fit");
    ok(&[
        "dti",
        "fit",
        "--dwi",
        s(&dwi),
        "--bval",
        s(&bval),
        "--bvec",
        s(&bvec),
        "--out",
        s(&fit),
    ]);
    fit
}

#[test]
fn seeded_on_aponeurosis_points_through_a_fit() {
    let dir = tempfile::tempdir().unwrap();
    let fit = fit_25_degree_phantom(dir.path());
    // a 3 × 3 grid of seeds on the lower face z = 0
    let apo = dir.path().join("apo.csv");
    let mut text = String::from("x,y,z\n");
    for i in 0..3 {
        for j in 0..3 {
            text += &format!("{},{},0\n", 4 + 2 * i, 2 + 2 * j);
        }
    }
    std::fs::write(&apo, text).unwrap();
    let out = dir.path().join("arch");
    ok(&[
        "dti",
        "architecture",
        "--fit",
        s(&fit),
        "--aponeurosis-points",
        s(&apo),
        "--neighbours",
        "4",
        "--step",
        "0.25",
        "--out",
        s(&out),
    ]);
    let rows = csv_rows(&out.join("tracts.csv"));
    assert_eq!(rows.len(), 9);
    for r in &rows {
        // from z = −0.5 to 15.5: 16 mm / sin 25° = 37.9 mm, less up to a step at each end
        assert!((r[2] - 25.0).abs() < 1e-4, "pennation {}", r[2]);
        assert!(r[1] > 37.3 && r[1] < 37.9, "length {}", r[1]);
    }

    // the same aponeurosis as the face group z0 of a mesh (a box 6 × 6 × 2 mm
    // at the origin): 3 × 3 seeds at the cell centres x, y ∈ {1, 3, 5}
    let mesh = dir.path().join("box.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "6,6,2",
        "--elements",
        "1,1,1",
        "--out",
        s(&mesh),
    ]);
    let from_mesh = dir.path().join("arch_mesh");
    let args = |faces: &'static str| {
        vec![
            "dti".to_string(),
            "architecture".into(),
            "--fit".into(),
            s(&fit).into(),
            "--aponeurosis-mesh".into(),
            s(&mesh).into(),
            "--aponeurosis-faces".into(),
            faces.into(),
            "--neighbours".into(),
            "4".into(),
            "--step".into(),
            "0.25".into(),
            "--out".into(),
            s(&from_mesh).into(),
        ]
    };
    let good = args("z0");
    ok(&good.iter().map(String::as_str).collect::<Vec<_>>());
    let rows = csv_rows(&from_mesh.join("tracts.csv"));
    assert_eq!(rows.len(), 9);
    for r in &rows {
        assert!((r[2] - 25.0).abs() < 1e-4, "pennation {}", r[2]);
        assert!(r[1] > 37.3 && r[1] < 37.9, "length {}", r[1]);
    }
    let bad = args("bottom");
    let (done, _, err) = outcome(&bad.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!done);
    assert!(
        err.contains("--aponeurosis-faces bottom") && err.contains("z0"),
        "{err}"
    );
}

/// The aponeurosis as a triangle surface (STL): a square in the plane z = 0
/// and the same square tilted by 10° about y, as two triangles each,
/// seeded on 3² points per triangle through the 25° phantom's fit. The
/// tracts are straight, so the pennation is 25° against z = 0 and 25° − 10°
/// = 15° against the tilted plane (its normal comes from the surface, not
/// from the fibres); ASCII and binary files give the same tracts; a
/// truncated or malformed file is refused naming it, and nothing is written.
/// `dti architecture --fit FIT --aponeurosis-surface FILE ARGS` with `bytes`
/// in FILE fails, naming the file and saying `expect`, and leaves no `out`.
fn refuses_surface(fit: &Path, file: &Path, out: &Path, bytes: &[u8], args: &[&str], expect: &str) {
    std::fs::write(file, bytes).unwrap();
    let mut all = vec![
        "dti",
        "architecture",
        "--fit",
        s(fit),
        "--aponeurosis-surface",
        s(file),
        "--out",
        s(out),
    ];
    all.extend_from_slice(args);
    let (done, _, err) = outcome(&all);
    assert!(!done);
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(err.contains(&*name) && err.contains(expect), "{err}");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn seeded_on_a_triangle_surface_through_a_fit() {
    use pennate_io::stl::{StlEncoding, write_stl};
    let dir = tempfile::tempdir().unwrap();
    let fit = fit_25_degree_phantom(dir.path());
    let tilt = 10f64.to_radians();
    // corners (x, y) of the square, lifted onto z = z0 + (x − 6) tan φ
    let square = |phi: f64, z0: f64| {
        let p = |x: f64, y: f64| [x, y, z0 + (x - 6.0) * phi.tan()];
        vec![
            [p(3.0, 1.0), p(9.0, 1.0), p(3.0, 7.0)],
            [p(9.0, 1.0), p(9.0, 7.0), p(3.0, 7.0)],
        ]
    };
    let run = |name: &str, phi: f64, z0: f64, enc: StlEncoding| {
        let stl = dir.path().join(format!("{name}.stl"));
        write_stl(&stl, name, &square(phi, z0), enc).unwrap();
        let out = dir.path().join(format!("arch_{name}"));
        ok(&[
            "dti",
            "architecture",
            "--fit",
            s(&fit),
            "--aponeurosis-surface",
            s(&stl),
            "--seeds-per-face",
            "3",
            "--neighbours",
            "4",
            "--step",
            "0.25",
            "--out",
            s(&out),
        ]);
        csv_rows(&out.join("tracts.csv"))
    };
    let flat = run("flat", 0.0, 0.0, StlEncoding::Ascii);
    assert_eq!(flat.len(), 18, "3² seeds on each of two triangles");
    for r in &flat {
        assert!((r[2] - 25.0).abs() < 1e-4, "pennation {}", r[2]);
        // from z = −0.5 to 15.5: 16 mm / sin 25° = 37.9 mm, less up to a step at each end
        assert!(r[1] > 37.3 && r[1] < 37.9, "length {}", r[1]);
    }
    let flat_binary = run("flat_binary", 0.0, 0.0, StlEncoding::Binary);
    assert_eq!(
        flat_binary, flat,
        "binary (float32) and ASCII: same seeds here"
    );
    let tilted = run("tilted", tilt, 1.0, StlEncoding::Binary);
    assert_eq!(tilted.len(), 18);
    for r in &tilted {
        assert!((r[2] - 15.0).abs() < 1e-3, "pennation {}", r[2]);
    }

    // bad files: refused naming the file, no output folder
    let bad = dir.path().join("bad.stl");
    let out = dir.path().join("arch_bad");
    let refuse = |bytes: &[u8], expect: &str| refuses_surface(&fit, &bad, &out, bytes, &[], expect);
    let mut b = std::fs::read(dir.path().join("flat_binary.stl")).unwrap();
    b.truncate(b.len() - 7);
    refuse(&b, "truncated");
    refuse(
        b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 x\n",
        "bad.stl:5:",
    );
    refuse(b"solid s\nendsolid s\n", "no triangle");
}

/// A VTK XML PolyData file (written here as text) of the square
/// [3, 9] × [1, 7] mm lifted onto z = z0 + (x − 6) tan φ, as a 3 × 3 grid of
/// vertices: its eight triangles as Polys, or the rows as two Strips.
fn square_vtp(phi: f64, z0: f64, strips: bool) -> String {
    let mut pts = String::new();
    for j in 0..3 {
        for i in 0..3 {
            let (x, y) = (3.0 + 3.0 * i as f64, 1.0 + 3.0 * j as f64);
            pts += &format!(" {x} {y} {}", z0 + (x - 6.0) * phi.tan());
        }
    }
    let (tag, conn, off, counts) = if strips {
        (
            "Strips",
            "3 0 4 1 5 2  6 3 7 4 8 5".to_string(),
            "6 12",
            "NumberOfStrips=\"2\"",
        )
    } else {
        let mut c = String::new();
        for j in 0..2 {
            for i in 0..2 {
                let a = 3 * j + i;
                c += &format!(" {a} {} {}  {} {} {}", a + 1, a + 4, a, a + 4, a + 3);
            }
        }
        ("Polys", c, "3 6 9 12 15 18 21 24", "NumberOfPolys=\"8\"")
    };
    format!(
        r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="9" {counts}>
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii">{pts}</DataArray>
      </Points>
      <{tag}>
        <DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>
        <DataArray type="Int64" Name="offsets" format="ascii">{off}</DataArray>
      </{tag}>
    </Piece>
  </PolyData>
</VTKFile>
"#
    )
}

/// `--aponeurosis-surface F.vtp --seed-spacing MM` through a fit of the 25°
/// phantom: the seed count is area / spacing² on the flat square (36 mm²:
/// 36 at 1 mm, 9 at 2 mm, whether the file holds Polys or Strips), the
/// pennation 25° on it and 15° on the square tilted 10° about y (so the
/// normal comes from the surface), and malformed files are refused naming the
/// file and the line, with no output folder.
#[test]
fn seeded_by_spacing_on_a_vtp_surface_through_a_fit() {
    let dir = tempfile::tempdir().unwrap();
    let fit = fit_25_degree_phantom(dir.path());
    // the last argument is --neighbours; on the tilted square 4: a tract
    // origin beyond the grid's edge finds 4 seeds of one row, collinear, and
    // the local plane must take more of them
    let run = |name: &str, text: &str, spacing: &str, neighbours: &str| {
        let vtp = dir.path().join(format!("{name}.vtp"));
        std::fs::write(&vtp, text).unwrap();
        let out = dir.path().join(format!("arch_{name}"));
        ok(&[
            "dti",
            "architecture",
            "--fit",
            s(&fit),
            "--aponeurosis-surface",
            s(&vtp),
            "--seed-spacing",
            spacing,
            "--neighbours",
            neighbours,
            "--step",
            "0.25",
            "--out",
            s(&out),
        ]);
        csv_rows(&out.join("tracts.csv"))
    };
    let flat = run("flat", &square_vtp(0.0, 0.0, false), "1", "12");
    assert_eq!(flat.len(), 36, "36 mm² / (1 mm)²");
    for r in &flat {
        assert!((r[2] - 25.0).abs() < 1e-4, "pennation {}", r[2]);
        assert!(r[1] > 37.3 && r[1] < 37.9, "length {}", r[1]);
    }
    let strips = run("strips", &square_vtp(0.0, 0.0, true), "1", "12");
    // the same surface as strips: the same seeds (to rounding: the seeds are
    // interpolated in other triangles), in the same order
    assert_eq!(strips.len(), flat.len());
    for (a, b) in strips.iter().zip(&flat) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-9, "{a:?} against {b:?}");
        }
    }
    assert_eq!(
        run("coarse", &square_vtp(0.0, 0.0, false), "2", "5").len(),
        9
    );
    let tilted = run(
        "tilted",
        &square_vtp(10f64.to_radians(), 1.0, false),
        "1",
        "4",
    );
    // 6 mm × 6.09 mm on the tilted plane: 6 × 6 grid points, all measured
    assert_eq!(tilted.len(), 36);
    for r in &tilted {
        assert!((r[2] - 15.0).abs() < 1e-3, "pennation {}", r[2]);
    }

    let bad = dir.path().join("bad.vtp");
    let out = dir.path().join("arch_bad");
    let refuse = |text: &str, args: &[&str], expect: &str| {
        refuses_surface(&fit, &bad, &out, text.as_bytes(), args, expect)
    };
    let good = square_vtp(0.0, 0.0, false);
    refuse(
        &good.replace("3 6 9 12", "3 6 9 13"),
        &["--seed-spacing", "1"],
        "bad.vtp:8: <Polys>: polygon 3 has 4 points",
    );
    refuse(
        &good.replace("21 24", "21 25"),
        &[],
        "bad.vtp:10: <DataArray>: offset of cell 7 is 25",
    );
    refuse(
        &good.replace("format=\"ascii\">", "format=\"appended\">"),
        &[],
        "<DataArray>: has no offset attribute",
    );
    refuse(&good, &["--seed-spacing", "0"], "positive distance in mm");
    refuse(&good[..good.len() / 2], &[], "not well-formed XML");
}

/// The real small_64D data (brain, 10 × 10 × 10 voxels of 2 mm) through
/// fit → track → architecture twice: identical files, and every number in
/// its plausible range (lengths within the 20 mm cube's reach, angles and
/// curvatures within the limits, counts adding up). Opt-in: the DWI is in
/// ../shared.
#[cfg(feature = "shared-tests")]
#[test]
fn brain_data_run_is_deterministic_and_plausible() {
    let sh = std::env::var_os("PENNATE_SHARED")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
        });
    let d = sh.join("data/dti");
    assert!(
        d.join("small_64D.nii").exists(),
        "shared-tests: {} missing (set PENNATE_SHARED)",
        d.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let fit = dir.path().join("fit");
    ok(&[
        "dti",
        "fit",
        "--dwi",
        s(&d.join("small_64D.nii")),
        "--bval",
        s(&d.join("small_64D.bval")),
        "--bvec",
        s(&d.join("small_64D.bvec")),
        "--out",
        s(&fit),
    ]);
    let mut outs = Vec::new();
    for run in ["a", "b"] {
        let tck = dir.path().join(run).join("all.tck");
        ok(&[
            "dti",
            "track",
            "--fit",
            s(&fit),
            "--seeds-per-axis",
            "2",
            "--out",
            s(&tck),
        ]);
        let out = dir.path().join(run).join("arch");
        ok(&[
            "dti",
            "architecture",
            "--tracks",
            s(&tck),
            "--aponeurosis-plane",
            "0,0,0,0,0,1",
            "--out",
            s(&out),
        ]);
        outs.push(out);
    }
    for f in ["tracts.csv", "tracts.vtp"] {
        assert!(
            std::fs::read(outs[0].join(f)).unwrap() == std::fs::read(outs[1].join(f)).unwrap(),
            "{f} differs between runs"
        );
    }
    let j = read_json(&outs[0].join("architecture.json"));
    let rejected: u64 = j["rejected"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(
        j["accepted"].as_u64().unwrap() + rejected,
        j["tracts"].as_u64().unwrap()
    );
    // measured 2026-12-17: 781 of 3551 accepted (brain tracts bend: 2672 over 50 1/m)
    assert!(j["accepted"].as_u64().unwrap() > 500, "{j}");
    for r in csv_rows(&outs[0].join("tracts.csv")) {
        assert!(r[1] >= 10.0 && r[1] < 60.0, "length {}", r[1]);
        assert!((0.0..=60.0).contains(&r[2]), "pennation {}", r[2]);
        assert!(r[3] >= 0.0 && r[3] <= 50.0, "curvature {}", r[3]);
    }
}

/// The values of an MRtrix `.tsf`, per streamline (NaN-separated Float32LE
/// after the header's offset), read here independently of pennate.
fn tsf_values(path: &std::path::Path) -> Vec<Vec<f64>> {
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&bytes).to_string();
    assert!(text.starts_with("mrtrix track scalars\n"));
    let off: usize = text
        .lines()
        .find_map(|l| l.strip_prefix("file: . "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let mut out = vec![Vec::new()];
    for c in bytes[off..].chunks_exact(4) {
        let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if v.is_infinite() {
            break;
        } else if v.is_nan() {
            out.push(Vec::new());
        } else {
            out.last_mut().unwrap().push(v as f64);
        }
    }
    out.pop();
    out
}

/// Tracts traced through a fitted finite-element fibre field instead of the
/// tensors: a uniform field at 25° to the face z = 0 of an 80 × 6 × 16 mm
/// linear box, seeded on a 2 × 2 grid of each of its two z0 faces. Every
/// tract is straight at 25°; from x = 10 and 30 it runs to z = 16
/// (16 / sin 25° = 37.86 mm, less up to a step), from x = 50 and 70 it leaves
/// through x = 80 (30 / cos 25° = 33.10 mm and 10 / cos 25° = 11.03 mm).
#[test]
fn traced_through_a_fitted_fibre_field() {
    use pennate_mesh::{FieldKind, ValueLabel};
    let dir = tempfile::tempdir().unwrap();
    let boxed = dir.path().join("box.exf");
    ok(&[
        "mesh",
        "generate",
        "box",
        "--size",
        "80,6,16",
        "--elements",
        "2,1,1",
        "--basis",
        "linear-lagrange",
        "--out",
        s(&boxed),
    ]);
    let mut region = pennate_io::ex::read_files(std::slice::from_ref(&boxed)).unwrap();
    let mut fibres = region.coordinates().unwrap().clone();
    fibres.name = "fibre_direction".into();
    fibres.kind = FieldKind::General;
    let a = 25f64.to_radians();
    let f = [a.cos(), 0.0, a.sin()];
    for n in 0..region.mesh.node_count() {
        for (c, v) in f.iter().enumerate() {
            fibres.set_node_value(n, c, ValueLabel::Value, 0, *v);
        }
    }
    region.fields.push(fibres);
    let muscle = dir.path().join("muscle.exf");
    pennate_io::ex::write_region(&muscle, &region).unwrap();
    let out = dir.path().join("arch");
    let base = [
        "dti",
        "architecture",
        "--fibre-mesh",
        s(&muscle),
        "--aponeurosis-mesh",
        s(&muscle),
        "--aponeurosis-faces",
        "z0",
        "--seeds-per-face",
        "2",
        "--neighbours",
        "4",
        "--step",
        "0.25",
    ];
    ok(&[&base[..], &["--out", s(&out)]].concat());
    let mut rows = csv_rows(&out.join("tracts.csv"));
    assert_eq!(rows.len(), 8);
    rows.sort_by(|p, q| p[1].total_cmp(&q[1]));
    for (k, r) in rows.iter().enumerate() {
        assert!((r[2] - 25.0).abs() < 1e-6, "pennation {}", r[2]);
        let expected = [
            11.034, 11.034, 33.102, 33.102, 37.859, 37.859, 37.859, 37.859,
        ][k];
        assert!(
            r[1] <= expected + 1e-3 && r[1] > expected - 0.3,
            "length {} against {expected}",
            r[1]
        );
    }
    let e = {
        let (done, _, err) =
            outcome(&[&base[..], &["--fibre-field", "sheet", "--out", s(&out)]].concat());
        assert!(!done);
        err
    };
    assert!(
        e.contains("--fibre-field sheet") && e.contains("fibre_direction"),
        "{e}"
    );
}
