//! pennate's nonlinear fits against DIPY 1.12.1 on real data
//! (`../shared/data/dti/small_64D`, 1000 voxels, 65 volumes). The reference
//! CSVs in `tests/data/` were written by `benches/peers/dti_nonlinear_reference.py`
//! (DIPY's `NLLS` and `RESTORE`; the positive-definite reference is
//! scipy's `least_squares` on the Cholesky parametrisation where DIPY's NLLS
//! tensor is not positive definite). Opt-in (`--features shared-tests`): the
//! DWI is in `../shared`.
#![cfg(feature = "shared-tests")]

use std::path::PathBuf;

use pennate_dti::gradient_table::GradientTable;
use pennate_dti::mask::mean_b0;
use pennate_dti::metrics::canonical_sign;
use pennate_dti::nonlinear::{self, VoxelProblem};
use pennate_dti::{DwiSamples, FitMethod, FitOptions, TensorFit, TensorModel, metrics};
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

/// One row of a reference CSV.
struct Row {
    ijk: [usize; 3],
    fa: f64,
    md: f64,
    l: [f64; 3],
    e1: [f64; 3],
    s0: f64,
    sse: f64,
}

fn reference(name: &str) -> Vec<Row> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "i,j,k,fa,md,l1,l2,l3,e1x,e1y,e1z,s0,sse"
    );
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Row {
                ijk: [v[0] as usize, v[1] as usize, v[2] as usize],
                fa: v[3],
                md: v[4],
                l: [v[5], v[6], v[7]],
                e1: [v[8], v[9], v[10]],
                s0: v[11],
                sse: v[12],
            }
        })
        .collect()
}

struct Data {
    samples: Vec<f64>,
    dims: [usize; 4],
    gtab: GradientTable,
    mask: Vec<bool>,
}

fn data() -> Data {
    let d = shared().join("data/dti");
    let vol = read_volume(&d.join("small_64D.nii")).unwrap();
    let g = read_fsl(&d.join("small_64D.bval"), &d.join("small_64D.bvec")).unwrap();
    let gtab = GradientTable::from_file(&g, 50.0, 1e-3).unwrap();
    let mask: Vec<bool> = mean_b0(&DwiSamples::from(&vol), &gtab)
        .unwrap()
        .iter()
        .map(|&s| s > 0.0)
        .collect();
    Data {
        samples: vol.data,
        dims: vol.dims,
        gtab,
        mask,
    }
}

fn fit(d: &Data, method: FitMethod, sigma: Option<f64>) -> TensorFit {
    fit_with(d, method, sigma, pennate_dti::EigenRule::Dipy)
}

fn fit_with(
    d: &Data,
    method: FitMethod,
    sigma: Option<f64>,
    eigen_rule: pennate_dti::EigenRule,
) -> TensorFit {
    let opts = FitOptions {
        restore_sigma: sigma,
        eigen_rule,
        ..Default::default()
    };
    let dwi = DwiSamples {
        dims: d.dims,
        data: &d.samples,
    };
    TensorModel::with_options(d.gtab.clone(), method, opts)
        .unwrap()
        .fit(&dwi, &d.mask)
        .unwrap()
}

/// The clamped samples of voxel `v`.
fn samples(d: &Data, v: usize) -> Vec<f64> {
    let n = d.dims[0] * d.dims[1] * d.dims[2];
    (0..d.dims[3])
        .map(|t| d.samples[v + n * t].max(1e-4))
        .collect()
}

/// Differences of one voxel (ours against the reference row).
#[derive(Default, Clone, Copy)]
struct Diff {
    fa: f64,
    md: f64,
    l_rel: f64,
    angle_deg: f64,
    s0_rel: f64,
    sse_rel: f64,
}

fn diff(d: &Data, f: &TensorFit, r: &Row) -> Diff {
    let [nx, ny, _] = f.dims;
    let v = r.ijk[0] + nx * (r.ijk[1] + ny * r.ijk[2]);
    let t = &f.voxels[v];
    let rows = d.gtab.design().x.clone();
    let y = samples(d, v);
    let dd = pennate_dti::eig3::compose_sym3(&t.evals, &t.evecs);
    let beta = [dd[0], dd[1], dd[2], dd[3], dd[4], dd[5], -t.s0.ln()];
    let ours_sse = nonlinear::sse(
        &VoxelProblem {
            rows: &rows,
            signal: &y,
            weights: None,
        },
        &beta,
    );
    Diff {
        fa: (metrics::fa(&t.evals) - r.fa).abs(),
        md: (metrics::md(&t.evals) - r.md).abs(),
        l_rel: (0..3)
            .map(|k| (t.evals[k] - r.l[k]).abs() / r.l[0])
            .fold(0.0, f64::max),
        angle_deg: pennate_dti::angle::angle_deg(canonical_sign(t.evecs[0]), r.e1).unwrap(),
        s0_rel: (t.s0 - r.s0).abs() / r.s0,
        sse_rel: (ours_sse - r.sse) / r.sse,
    }
}

/// The worst of every difference over the voxels `keep` admits.
fn worst(d: &Data, f: &TensorFit, rows: &[Row], keep: impl Fn(&Row) -> bool) -> (Diff, usize) {
    let mut w = Diff::default();
    let mut n = 0;
    for r in rows.iter().filter(|r| keep(r)) {
        let x = diff(d, f, r);
        n += 1;
        w.fa = w.fa.max(x.fa);
        w.md = w.md.max(x.md);
        w.l_rel = w.l_rel.max(x.l_rel);
        // e1 is undefined where λ1 ≈ λ2
        if r.l[0] - r.l[1] > 1e-2 * r.l[0] {
            w.angle_deg = w.angle_deg.max(x.angle_deg);
        }
        w.s0_rel = w.s0_rel.max(x.s0_rel);
        w.sse_rel = w.sse_rel.max(x.sse_rel);
    }
    (w, n)
}

fn print(name: &str, w: &Diff, n: usize) {
    eprintln!(
        "{name}: {n} voxels, max |dFA| {:.2e}, |dMD| {:.2e}, |dλ|/λ1 {:.2e}, e1 angle {:.2e} deg, |dS0|/S0 {:.2e}, (SSE ours − ref)/ref max {:.2e}",
        w.fa, w.md, w.l_rel, w.angle_deg, w.s0_rel, w.sse_rel
    );
}

#[test]
fn small_64d_nlls_matches_dipy() {
    let d = data();
    let f = fit(&d, FitMethod::Nlls, None);
    let r = reference("small_64D_dipy_nlls.csv");
    assert_eq!(r.len(), 1000);
    // Outside the voxels where DIPY clipped an eigenvalue (l3 < 1e-8): the
    // same minimum, to how far MINPACK goes. DIPY's leastsq stops when the
    // objective's relative decrease falls below 1.5e-8; its objective is up
    // to 1.7e-9 (relative) above ours, and parameters that close to a flat
    // minimum differ by up to ~2e-5 relative.
    let (w, n) = worst(&d, &f, &r, |r| r.l[2] >= 1e-8);
    print("nlls", &w, n);
    assert!(n > 950);
    assert!(
        w.fa < 2e-5 && w.md < 2e-8 && w.l_rel < 3e-5,
        "tensor differs"
    );
    assert!(w.angle_deg < 0.01 && w.s0_rel < 1e-7);
    // the objective: ours never above DIPY's (beyond its 12-digit rounding)
    // and DIPY's at most 2e-9 above ours
    assert!(w.sse_rel < 1e-11, "our NLLS objective above DIPY's");
    let lowest = r
        .iter()
        .map(|r| diff(&d, &f, r).sse_rel)
        .fold(0.0, f64::min);
    eprintln!(
        "nlls: DIPY's objective above ours by at most {:.2e} (relative)",
        -lowest
    );
    assert!(lowest > -2e-9);
    // clipped voxels: the same rule, same values
    let (w, n) = worst(&d, &f, &r, |r| r.l[2] < 1e-8);
    print("nlls clipped", &w, n);
    assert!(n > 0 && w.fa < 1e-4);
    assert_eq!(f.counts().not_converged, 0);
}

#[test]
fn small_64d_positive_definite_fit_matches_the_cholesky_reference() {
    let d = data();
    // raw eigenvalues (L Lᵀ may have a 0 one), so the objective is the fit's own
    let f = fit_with(&d, FitMethod::NllsPd, None, pennate_dti::EigenRule::None);
    let r = reference("small_64D_scipy_pd.csv");
    let c = f.counts();
    eprintln!("nlls-pd: {} voxels refitted as L Lᵀ", c.constrained);
    assert_eq!(c.constrained, 30, "the reference script refitted 30 voxels");
    // Every voxel: our objective is not above scipy's (beyond rounding). The
    // constrained problem has local minima: where ours is lower, scipy
    // stopped elsewhere; where they are equal, so are the tensors.
    let (w, _) = worst(&d, &f, &r, |_| true);
    assert!(w.sse_rel < 1e-11, "our constrained objective above scipy's");
    let same = |r: &Row| diff(&d, &f, r).sse_rel > -1e-9;
    let lower = r.iter().filter(|r| !same(r)).count();
    let (w, n) = worst(&d, &f, &r, same);
    print("nlls-pd (same minimum)", &w, n);
    eprintln!("nlls-pd: {lower} voxels where ours is a lower minimum than scipy's");
    assert!(lower <= 10, "{lower}");
    // boundary minima (λ3 = 0) are flat along S0: scipy and we stop ~1e-6 apart
    assert!(w.fa < 2e-5 && w.l_rel < 3e-5 && w.s0_rel < 2e-6);
    for v in f.voxels.iter().filter(|v| v.fitted()) {
        assert!(
            v.raw_min_eval >= -1e-18,
            "not positive semi-definite: {}",
            v.raw_min_eval
        );
    }
}

#[test]
fn small_64d_restore_matches_dipy() {
    let d = data();
    for (csv, sigma, voxels, samples) in [
        ("small_64D_dipy_restore.csv", None, 150, 220),
        ("small_64D_dipy_restore_sigma20.csv", Some(20.0), 113, 144),
    ] {
        let f = fit(&d, FitMethod::Restore, sigma);
        let r = reference(csv);
        let c = f.counts();
        eprintln!(
            "{csv}: {} voxels with outliers, {} samples excluded (DIPY {voxels}, {samples})",
            c.outlier_voxels, c.outlier_samples
        );
        // DIPY's RESTORE clips eigenvalues at 0, not at min_diffusivity: compare
        // where it did not clip.
        let (w, n) = worst(&d, &f, &r, |r| r.l[2] > 0.0);
        print(csv, &w, n);
        assert_eq!((c.outlier_voxels, c.outlier_samples), (voxels, samples));
        assert!(w.fa < 2e-5 && w.l_rel < 3e-5 && w.s0_rel < 1e-7);
    }
}
