//! pennate against DIPY 1.12 on real data (`../shared/data/dti/small_64D`): the
//! reference CSVs were written by `peers/dti_reference.py`. Opt-in
//! (`--features shared-tests`); fails when `../shared` is missing.
#![cfg(feature = "shared-tests")]

use std::path::PathBuf;

use pennate_dti::gradient_table::GradientTable;
use pennate_dti::mask::mean_b0;
use pennate_dti::metrics::canonical_sign;
use pennate_dti::{DwiSamples, FitMethod, TensorModel, metrics};
use pennate_io::gradients::read_fsl;
use pennate_io::nifti::read_volume;

fn shared() -> PathBuf {
    let p = std::env::var_os("PENNATE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    assert!(
        p.join("data/dti/small_64D.nii").exists(),
        "shared-tests: {} has no data/dti/small_64D.nii; set PENNATE_SHARED to the shared folder",
        p.display()
    );
    p
}

struct Row {
    ijk: [usize; 3],
    fa: f64,
    md: f64,
    l: [f64; 3],
    e1: [f64; 3],
}

fn reference(name: &str) -> Vec<Row> {
    let text = std::fs::read_to_string(shared().join("data/dti").join(name)).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "i,j,k,fa,md,l1,l2,l3,e1x,e1y,e1z");
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Row {
                ijk: [v[0] as usize, v[1] as usize, v[2] as usize],
                fa: v[3],
                md: v[4],
                l: [v[5], v[6], v[7]],
                e1: [v[8], v[9], v[10]],
            }
        })
        .collect()
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    pennate_dti::angle::angle_deg(a, b).unwrap()
}

/// Fits small_64D the way the reference script does; returns per-row
/// (fa, md, evals, e1) in the reference's row order.
fn fit(method: FitMethod) -> (Vec<Row>, usize) {
    let d = shared().join("data/dti");
    let vol = read_volume(&d.join("small_64D.nii")).unwrap();
    let g = read_fsl(&d.join("small_64D.bval"), &d.join("small_64D.bvec")).unwrap();
    let gtab = GradientTable::from_file(&g, 50.0, 1e-3).unwrap();
    let dwi = DwiSamples::from(&vol);
    let mask: Vec<bool> = mean_b0(&dwi, &gtab)
        .unwrap()
        .iter()
        .map(|&s| s > 0.0)
        .collect();
    let model = TensorModel::new(gtab, method).unwrap();
    let f = model.fit(&dwi, &mask).unwrap();
    let [nx, ny, nz] = f.dims;
    let mut rows = Vec::new();
    // C order of (i, j, k): i slowest.
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let v = i + nx * (j + ny * k);
                if !mask[v] {
                    continue;
                }
                let t = &f.voxels[v];
                rows.push(Row {
                    ijk: [i, j, k],
                    fa: metrics::fa(&t.evals),
                    md: metrics::md(&t.evals),
                    l: t.evals,
                    e1: canonical_sign(t.evecs[0]),
                });
            }
        }
    }
    (rows, f.counts().raw_negative)
}

fn compare(method: FitMethod, csv: &str, dfa: f64, dmd: f64, dang: f64) {
    let r = reference(csv);
    let (ours, raw_negative) = fit(method);
    assert_eq!(ours.len(), r.len(), "mask voxel count");
    assert_eq!(ours.len(), 1000);
    assert_eq!(
        raw_negative, 28,
        "voxels with a negative raw eigenvalue (reference JSON: 28)"
    );
    let (mut wfa, mut wmd, mut wang, mut flagged) = (0.0f64, 0.0f64, 0.0f64, 0);
    for (a, b) in ours.iter().zip(&r) {
        assert_eq!(a.ijk, b.ijk, "row order");
        if b.l[2] < 1e-8 {
            flagged += 1;
            continue;
        }
        wfa = wfa.max((a.fa - b.fa).abs());
        wmd = wmd.max((a.md - b.md).abs());
        for k in 0..3 {
            // eigenvalues written with 9 significant digits
            assert!(
                (a.l[k] - b.l[k]).abs() < 1e-8,
                "{:?} l{k}: {} vs {}",
                a.ijk,
                a.l[k],
                b.l[k]
            );
        }
        wang = wang.max(angle(a.e1, b.e1));
    }
    eprintln!(
        "{csv}: max |dFA| {wfa:.2e}, max |dMD| {wmd:.2e}, max e1 angle {wang:.2e} deg, {flagged} flagged voxels"
    );
    assert!(flagged > 0 && flagged <= 28);
    assert!(wfa < dfa, "max |dFA| {wfa}");
    assert!(wmd < dmd, "max |dMD| {wmd}");
    assert!(wang < dang, "max e1 angle {wang} deg");
}

#[test]
fn small_64d_matches_dipy_ols() {
    compare(FitMethod::Ols, "small_64D_dipy_ols.csv", 1e-4, 1e-8, 0.01);
}

#[test]
fn small_64d_matches_dipy_wls() {
    compare(FitMethod::Wls, "small_64D_dipy_wls.csv", 1e-3, 1e-8, 0.1);
}

#[test]
fn flagged_voxels_agree_with_dipy_under_dipy_rule() {
    // The voxels DIPY clipped (l3 < 1e-8): under the same (default) rule the
    // clipped eigenvalues are DIPY's value 1e-6 / -min(X).
    let r = reference("small_64D_dipy_ols.csv");
    let (ours, _) = fit(FitMethod::Ols);
    let mut n = 0;
    for (a, b) in ours.iter().zip(&r) {
        if b.l[2] < 1e-8 {
            n += 1;
            assert!(
                (a.l[2] - b.l[2]).abs() < 1e-12,
                "{:?}: l3 {} vs {}",
                a.ijk,
                a.l[2],
                b.l[2]
            );
            assert!(
                (a.fa - b.fa).abs() < 1e-4,
                "{:?}: FA {} vs {}",
                a.ijk,
                a.fa,
                b.fa
            );
        }
    }
    assert!(n > 0);
}
