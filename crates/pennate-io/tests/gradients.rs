//! FSL bval/bvec in both layouts, MRtrix tables, and the errors that name the
//! file and line.

use pennate_io::gradients::{BvecLayout, VectorConvention, read_fsl, read_mrtrix, write_fsl};

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn both_layouts_any_whitespace_nan_b0_rows_float_bvalues() {
    let d = tempfile::tempdir().unwrap();
    let bval = write(
        d.path(),
        "a.bval",
        "0.0  992.879784312639  1001.02\t990.5\n",
    );
    let fsl = write(d.path(), "a.bvec", "0 1 0 0.6\n0\t0 1 0.8\n  0 0 0 0\n");
    let nx3 = write(
        d.path(),
        "b.bvec",
        "nan nan nan\n1 0 0\n0 1 0\n0.6 0.8 0\n\n",
    );
    let a = read_fsl(&bval, &fsl).unwrap();
    let b = read_fsl(&bval, &nx3).unwrap();
    assert_eq!(a.layout, BvecLayout::ThreeByN);
    assert_eq!(b.layout, BvecLayout::NByThree);
    assert_eq!(a.bvals, vec![0.0, 992.879784312639, 1001.02, 990.5]);
    assert_eq!(a.bvecs[1..], b.bvecs[1..]);
    assert_eq!(a.bvecs[3], [0.6, 0.8, 0.0]);
    assert!(b.bvecs[0][0].is_nan());
    assert_eq!(b.nonfinite_vectors, vec![0]);
    assert_eq!(a.convention, VectorConvention::FslImage);
}

#[test]
fn errors_name_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let bval = write(d.path(), "a.bval", "0 1000 1000\n");
    let bad = write(d.path(), "bad.bvec", "1 0 0\n0 1 x\n0 0 1\n");
    let e = read_fsl(&bval, &bad).unwrap_err().to_string();
    assert!(e.contains("bad.bvec:2") && e.contains("'x'"), "{e}");
    let short = write(d.path(), "short.bvec", "1 0 0\n0 1 0\n");
    let e = read_fsl(&bval, &short).unwrap_err().to_string();
    assert!(
        e.contains("short.bvec") && e.contains("2 vectors") && e.contains("3 b-values"),
        "{e}"
    );
    let ragged = write(d.path(), "r.bvec", "1 0 0 1\n0 1 0\n0 0 1 0\n");
    let e = read_fsl(&bval, &ragged).unwrap_err().to_string();
    assert!(e.contains("different lengths"), "{e}");
    let neg = write(d.path(), "n.bval", "0 -5 1000\n");
    let e = read_fsl(&neg, &bad).unwrap_err().to_string();
    assert!(e.contains("n.bval:1") && e.contains("negative"), "{e}");
    let e = read_fsl(&d.path().join("none.bval"), &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.bval"), "{e}");
}

#[test]
fn three_by_three_is_read_as_fsl_and_noted() {
    let d = tempfile::tempdir().unwrap();
    let bval = write(d.path(), "a.bval", "1000 1000 1000\n");
    let bvec = write(d.path(), "a.bvec", "1 0 0.6\n0 1 0.8\n0 0 0\n");
    let g = read_fsl(&bval, &bvec).unwrap();
    assert_eq!(g.bvecs[2], [0.6, 0.8, 0.0]);
    assert!(g.notes[0].contains("ambiguous"));
}

#[test]
fn mrtrix_tables_and_fsl_writer_round_trip() {
    let d = tempfile::tempdir().unwrap();
    let g = write(
        d.path(),
        "g.b",
        "# comment\n0 0 0 0\n1 0 0 1000 # trailing\n0,1,0,1000\n",
    );
    let t = read_mrtrix(&g).unwrap();
    assert_eq!(t.bvals, vec![0.0, 1000.0, 1000.0]);
    assert_eq!(t.convention, VectorConvention::Scanner);
    let bad = write(d.path(), "bad.b", "0 0 0 0\n1 0 0\n");
    let e = read_mrtrix(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.b:2") && e.contains("4 per line"), "{e}");
    let (bv, bc) = (d.path().join("o.bval"), d.path().join("o.bvec"));
    let vecs = vec![[0.0, 0.0, 0.0], [0.1234567890123, 0.5, -0.8571]];
    write_fsl(&bv, &bc, &[0.0, 987.654321], &vecs).unwrap();
    let r = read_fsl(&bv, &bc).unwrap();
    assert_eq!(r.bvecs, vecs);
    assert_eq!(r.bvals, vec![0.0, 987.654321]);
}

#[cfg(feature = "shared-tests")]
#[test]
fn small_64d_table_is_read_as_dipy_does() {
    let s = std::env::var_os("PENNATE_SHARED")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
        });
    let d = s.join("data/dti");
    assert!(
        d.join("small_64D.bvec").exists(),
        "shared-tests: {} missing",
        d.display()
    );
    let g = read_fsl(&d.join("small_64D.bval"), &d.join("small_64D.bvec")).unwrap();
    assert_eq!(g.bvals.len(), 65);
    assert_eq!(g.layout, BvecLayout::NByThree);
    assert_eq!(g.nonfinite_vectors, vec![0]);
    assert!((g.bvals[1] - 992.8797843126392).abs() < 1e-9);
    assert!((g.bvecs[1][1] - 0.9999827048187633).abs() < 1e-15);
}
