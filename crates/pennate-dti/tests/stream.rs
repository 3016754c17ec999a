//! The streamed fit (`TensorModel::fit_streamed`, `fit_stored_streamed`)
//! keeps no per-voxel array but hands over the same slices and returns the
//! counts and QA statistics of the whole-array fit to the bit: every method,
//! masks with holes, an empty slice, an empty mask; a NaN inside the mask is
//! the same error; a uniform field gives its closed-form FA and MD; the
//! voxels.csv rows kept while streaming (`VoxelRows`) are the whole fit's.

use std::sync::Mutex;

use pennate_dti::mask::{FitMask, S0Threshold};
use pennate_dti::metrics;
use pennate_dti::qa::QA_PERCENTILES;
use pennate_dti::stream::VoxelRows;
use pennate_dti::synth::{signal, synthetic_muscle, tensor_from_axes};
use pennate_dti::{DwiSamples, FitMethod, GradientTable, SliceDone, TensorModel, VoxelTensor};
use pennate_io::gradients::VectorConvention;
use pennate_io::nifti::{Samples, WriteOptions, read_volume_stored, write_volume};

fn table(bvals: &[f64], bvecs: &[[f64; 3]]) -> GradientTable {
    GradientTable::new(bvals, bvecs, 50.0, 1e-3, VectorConvention::FslImage, "t").unwrap()
}

/// The slices a fit hands over, put back in one array, and how many times
/// each slice came.
struct Collected {
    voxels: Mutex<Vec<VoxelTensor>>,
    seen: Mutex<Vec<usize>>,
}

impl Collected {
    fn new(nvox: usize, nz: usize) -> Self {
        Collected {
            voxels: Mutex::new(vec![VoxelTensor::default(); nvox]),
            seen: Mutex::new(vec![0; nz]),
        }
    }
    fn take(&self, d: SliceDone<'_>) {
        let mut v = self.voxels.lock().unwrap();
        v[d.first_voxel..d.first_voxel + d.voxels.len()].copy_from_slice(d.voxels);
        self.seen.lock().unwrap()[d.z] += 1;
    }
}

#[test]
fn streamed_fit_hands_over_the_slices_and_statistics_of_the_whole_fit() {
    let m = synthetic_muscle([12, 10, 5], 30.0, 7);
    let gtab = table(&m.bvals, &m.bvecs);
    let dwi = DwiSamples {
        dims: m.dims,
        data: &m.data,
    };
    let nvox = 12 * 10 * 5;
    let all = FitMask::new(&dwi, &gtab, None, S0Threshold::None)
        .unwrap()
        .mask;
    // every third voxel out (blocks not runs), and slice 2 empty
    let holes: Vec<bool> = (0..nvox)
        .map(|i| all[i] && i % 3 != 1 && i / 120 != 2)
        .collect();
    let empty = vec![false; nvox];
    for (what, mask) in [("all", &all), ("holes", &holes), ("empty", &empty)] {
        for method in [
            FitMethod::Ols,
            FitMethod::Wls,
            FitMethod::Thesis,
            FitMethod::Nlls,
            FitMethod::NllsPd,
            FitMethod::Restore,
        ] {
            let model = TensorModel::new(gtab.clone(), method).unwrap();
            let whole = model.fit(&dwi, mask).unwrap();
            let got = Collected::new(nvox, 5);
            let rows = VoxelRows::new([12, 10, 5]);
            let s = model
                .fit_streamed(&dwi, mask, &|d| {
                    rows.record(&d);
                    got.take(d)
                })
                .unwrap();
            let at = format!("{what} {method:?}");
            assert_eq!(
                *got.seen.lock().unwrap(),
                vec![1; 5],
                "{at}: each slice once"
            );
            let streamed = got.voxels.into_inner().unwrap();
            for (i, (x, y)) in whole.voxels.iter().zip(&streamed).enumerate() {
                assert_eq!(format!("{x:?}"), format!("{y:?}"), "{at}: voxel {i}");
            }
            // the voxels.csv rows kept while streaming are the whole fit's, bit for bit
            let rows = rows.into_table();
            for v in 0..nvox {
                let (a, b) = (whole.voxel_row(v), rows.row(v));
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{at}: row {v}");
            }
            assert_eq!(s.counts, whole.counts(), "{at}: counts");
            assert_eq!(s.qa, whole.qa_statistics(), "{at}: QA statistics");
            // the statistics' bits, not just their values (PartialEq takes 0 = -0)
            assert_eq!(
                format!("{:?}", s.qa),
                format!("{:?}", whole.qa_statistics())
            );
            assert_eq!(
                (s.dims, s.method, s.min_diffusivity.to_bits()),
                ([12, 10, 5], method, whole.min_diffusivity.to_bits())
            );
            let fitted = mask.iter().filter(|m| **m).count();
            assert_eq!(s.counts.fitted, fitted, "{at}");
            assert_eq!(s.qa.fa_percentiles.is_none(), fitted == 0, "{at}");
        }
    }
}

#[test]
fn a_uniform_field_gives_its_closed_form_statistics() {
    let (bvals, bvecs) = pennate_dti::synth::thesis_table();
    let gtab = table(&bvals, &bvecs);
    let l = [1.7e-3, 5e-4, 3e-4];
    let d = tensor_from_axes(l, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let one = signal(&d, 800.0, &bvals, &bvecs);
    let (nvox, nt) = (6 * 5 * 3, bvals.len());
    let data: Vec<f64> = (0..nt * nvox).map(|i| one[i / nvox]).collect();
    let dwi = DwiSamples {
        dims: [6, 5, 3, nt],
        data: &data,
    };
    let s = TensorModel::new(gtab, FitMethod::Ols)
        .unwrap()
        .fit_streamed(&dwi, &vec![true; nvox], &|_| {})
        .unwrap();
    // FA = sqrt(1/2) sqrt(Σ (λi − λj)²) / sqrt(Σ λi²) (Basser & Pierpaoli 1996)
    let fa = (0.5f64).sqrt()
        * ((l[0] - l[1]).powi(2) + (l[1] - l[2]).powi(2) + (l[2] - l[0]).powi(2)).sqrt()
        / (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    assert!((fa - metrics::fa(&l)).abs() < 1e-15);
    let md = (l[0] + l[1] + l[2]) / 3.0;
    assert_eq!(s.counts.fitted, nvox);
    assert_eq!(s.qa.fa_above_threshold, nvox, "FA {fa} > 0.3");
    let (fap, mdp) = (s.qa.fa_percentiles.unwrap(), s.qa.md_percentiles.unwrap());
    assert_eq!(fap.len(), QA_PERCENTILES.len());
    for (f, m) in fap.iter().zip(&mdp) {
        assert!((f - fa).abs() < 1e-9, "FA {f} against {fa}");
        assert!((m - md).abs() < 1e-12, "MD {m} against {md}");
    }
    assert!(s.qa.residual_median.unwrap() < 1e-9, "noise-free");
}

#[test]
fn streamed_stored_fit_equals_the_stored_whole_fit_and_refuses_nan_alike() {
    let dir = tempfile::tempdir().unwrap();
    let m = synthetic_muscle([12, 10, 4], 30.0, 99);
    let gtab = table(&m.bvals, &m.bvecs);
    let q: Vec<i16> = m.data.iter().map(|&x| x.round() as i16).collect();
    let p = dir.path().join("a.nii.gz");
    write_volume(
        &p,
        m.dims,
        Samples::I16(&q),
        &WriteOptions::new(nalgebra::Matrix4::identity()),
    )
    .unwrap();
    let v = read_volume_stored(&p).unwrap();
    let mask = vec![true; 480];
    for method in [FitMethod::Ols, FitMethod::Wls, FitMethod::Nlls] {
        let model = TensorModel::new(gtab.clone(), method).unwrap();
        let whole = model.fit_stored_with_slices(&v, &mask, &|_| {}).unwrap();
        let s = model.fit_stored_streamed(&v, &mask, &|_| {}).unwrap();
        assert_eq!(s.counts, whole.counts(), "{method:?}");
        assert_eq!(
            format!("{:?}", s.qa),
            format!("{:?}", whole.qa_statistics())
        );
    }
    let mut bad: Vec<f32> = m.data.iter().map(|&x| x as f32).collect();
    bad[480 * 5 + 37] = f32::NAN;
    let p = dir.path().join("nan.nii");
    write_volume(
        &p,
        m.dims,
        Samples::F32(&bad),
        &WriteOptions::new(nalgebra::Matrix4::identity()),
    )
    .unwrap();
    let v = read_volume_stored(&p).unwrap();
    let model = TensorModel::new(gtab, FitMethod::Ols).unwrap();
    let a = model
        .fit_stored_with_slices(&v, &mask, &|_| {})
        .unwrap_err()
        .to_string();
    let b = model
        .fit_stored_streamed(&v, &mask, &|_| {})
        .unwrap_err()
        .to_string();
    assert_eq!(a, b);
    assert!(b.contains("volume 5"), "{b}");
}
