//! Every check of the gradient table fails with a message that names the source
//! and the volume and says how to fix it.

use pennate_dti::gradient_table::GradientTable;
use pennate_dti::synth::thesis_table;
use pennate_io::gradients::VectorConvention;

fn make(b: &[f64], g: &[[f64; 3]]) -> Result<GradientTable, String> {
    GradientTable::new(
        b,
        g,
        50.0,
        1e-3,
        VectorConvention::FslImage,
        "t.bval + t.bvec",
    )
    .map_err(|e| e.to_string())
}

#[test]
fn b0_rows_with_nan_become_zero_and_several_b0s_are_found() {
    let (mut b, mut g) = thesis_table();
    g[0] = [f64::NAN; 3];
    b.push(5.0);
    g.push([f64::NAN, 0.0, 0.0]);
    let t = make(&b, &g).unwrap();
    assert_eq!(t.report.b0_volumes, 2);
    assert_eq!(t.report.nonfinite_b0_fixed, vec![0, 21]);
    assert_eq!(t.bvecs[0], [0.0; 3]);
    assert!(
        t.report
            .warnings
            .iter()
            .any(|w| w.contains("set to (0, 0, 0)"))
    );
    assert_eq!(t.report.distinct_directions, 20);
}

#[test]
fn zero_vector_at_high_b_is_an_error() {
    let (b, mut g) = thesis_table();
    g[5] = [0.0; 3];
    let e = make(&b, &g).unwrap_err();
    assert!(
        e.contains("t.bval + t.bvec")
            && e.contains("volume 5")
            && e.contains("zero-norm")
            && e.contains("--b0-threshold"),
        "{e}"
    );
}

#[test]
fn nan_vector_at_high_b_is_an_error() {
    let (b, mut g) = thesis_table();
    g[7] = [f64::NAN, 0.0, 1.0];
    let e = make(&b, &g).unwrap_err();
    assert!(e.contains("volume 7") && e.contains("NaN"), "{e}");
}

#[test]
fn non_unit_vectors_warn_and_are_normalised() {
    let (b, mut g) = thesis_table();
    g[3] = [g[3][0] * 1.1, g[3][1] * 1.1, g[3][2] * 1.1];
    let t = make(&b, &g).unwrap();
    assert_eq!(t.report.renormalised, vec![3]);
    assert!(
        t.report
            .warnings
            .iter()
            .any(|w| w.contains("not unit length") && w.contains("normalised")),
        "{:?}",
        t.report.warnings
    );
    let n = t.bvecs[3].iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((n - 1.0).abs() < 1e-15);
}

#[test]
fn fewer_than_six_directions_is_an_error() {
    let b = vec![0.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0];
    // 7 diffusion volumes but only 5 distinct directions (two repeats, one antipodal)
    let g = vec![
        [0.0; 3],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.6, 0.8, 0.0],
        [0.0, 0.6, 0.8],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let e = make(&b, &g).unwrap_err();
    assert!(
        e.contains("only 5 non-collinear") && e.contains("at least 6"),
        "{e}"
    );
}

#[test]
fn coplanar_directions_are_rejected_by_the_rank_check() {
    // 8 distinct directions, all in the xy plane: Dzz, Dxz, Dyz are undetermined.
    let mut b = vec![0.0];
    let mut g = vec![[0.0; 3]];
    for k in 0..8 {
        let a = k as f64 * std::f64::consts::PI / 8.0;
        b.push(1000.0);
        g.push([a.cos(), a.sin(), 0.0]);
    }
    let e = make(&b, &g).unwrap_err();
    assert!(e.contains("do not determine a tensor"), "{e}");
}

#[test]
fn table_length_mismatch_is_an_error() {
    let (b, g) = thesis_table();
    let e = make(&b[..20], &g).unwrap_err();
    assert!(e.contains("20 b-values but 21 vectors"), "{e}");
}

#[test]
fn low_b_volumes_keep_unit_vectors_as_dipy() {
    let (mut b, mut g) = thesis_table();
    b[0] = 5.0;
    g[0] = [0.0, 0.6, 0.8];
    b.push(3.0);
    g.push([0.0, 0.0, 0.0]);
    let t = make(&b, &g).unwrap();
    assert_eq!(t.report.b0_volumes, 2);
    assert_eq!(t.bvecs[0], [0.0, 0.6, 0.8]);
    assert_eq!(t.bvecs[21], [0.0; 3]);
}
