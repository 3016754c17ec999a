//! Fitting straight from the stored samples (`TensorModel::fit_stored_with_slices`,
//! `StoredDwi`) gives the results of fitting the `f64` image `read_volume`
//! returns, to the bit: int16 and uint16 with a non-trivial `scl_slope` /
//! `scl_inter`, float32, every method, a mask with holes (the gather's
//! scattered path) and the mask's mean b0; a NaN inside the mask is the same
//! error.

use pennate_dti::mask::S0Threshold;
use pennate_dti::mask::{FitMask, mean_b0};
use pennate_dti::synth::synthetic_muscle;
use pennate_dti::{DwiSamples, FitMethod, GradientTable, TensorModel, stored_source};
use pennate_io::gradients::VectorConvention;
use pennate_io::nifti::{
    Samples, StoredSamples, WriteOptions, read_volume, read_volume_stored, write_volume,
};

fn write(
    dir: &std::path::Path,
    name: &str,
    kind: &str,
    nan_at: Option<usize>,
) -> std::path::PathBuf {
    let m = synthetic_muscle([12, 10, 4], 30.0, 99);
    let (slope, inter) = (0.37f32, 2.5f32);
    let mut o = WriteOptions::new(nalgebra::Matrix4::identity());
    let p = dir.join(name);
    match kind {
        "i16" => {
            let q: Vec<i16> = m
                .data
                .iter()
                .map(|&x| ((x - inter as f64) / slope as f64).round() as i16)
                .collect();
            (o.scl_slope, o.scl_inter) = (slope, inter);
            write_volume(&p, m.dims, Samples::I16(&q), &o).unwrap();
        }
        "u16" => {
            let q: Vec<u16> = m
                .data
                .iter()
                .map(|&x| (x * 3.0).round().max(0.0) as u16)
                .collect();
            (o.scl_slope, o.scl_inter) = (1.0 / 3.0, 0.0);
            write_volume(&p, m.dims, Samples::U16(&q), &o).unwrap();
        }
        _ => {
            let mut q: Vec<f32> = m.data.iter().map(|&x| x as f32).collect();
            if let Some(i) = nan_at {
                q[i] = f32::NAN;
            }
            write_volume(&p, m.dims, Samples::F32(&q), &o).unwrap();
        }
    }
    p
}

fn table() -> GradientTable {
    let m = synthetic_muscle([1, 1, 1], 0.0, 1);
    GradientTable::new(
        &m.bvals,
        &m.bvecs,
        50.0,
        1e-3,
        VectorConvention::FslImage,
        "thesis table",
    )
    .unwrap()
}

#[test]
fn fits_from_stored_samples_equal_fits_of_the_f64_image() {
    let dir = tempfile::tempdir().unwrap();
    let gtab = table();
    for (kind, name) in [("i16", "a.nii.gz"), ("u16", "b.nii"), ("f32", "c.nii")] {
        let p = write(dir.path(), name, kind, None);
        let v = read_volume(&p).unwrap();
        let s = read_volume_stored(&p).unwrap();
        let typed = matches!(
            (&s.samples, kind),
            (StoredSamples::I16(_), "i16")
                | (StoredSamples::U16(_), "u16")
                | (StoredSamples::F32(_), "f32")
        );
        assert!(typed, "{kind}: kept as stored");
        assert!(kind == "f32" || s.scaled(), "{kind}: scaling left to apply");
        let dwi = DwiSamples::from(&v);
        let bits = |m: Vec<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(mean_b0(&dwi, &gtab).unwrap()),
            bits(mean_b0(&*stored_source(&s), &gtab).unwrap()),
            "{kind}: mean b0"
        );
        // holes in the mask: every third voxel out, so blocks are not runs
        let holes: Vec<bool> = (0..v.voxels()).map(|i| i % 3 != 1).collect();
        for image_mask in [None, Some(&holes[..])] {
            let a = FitMask::new(&dwi, &gtab, image_mask, S0Threshold::None).unwrap();
            let b =
                FitMask::new(&*stored_source(&s), &gtab, image_mask, S0Threshold::None).unwrap();
            assert_eq!(a, b, "{kind}: the fit mask and its counts");
            for method in [
                FitMethod::Ols,
                FitMethod::Wls,
                FitMethod::Thesis,
                FitMethod::Nlls,
                FitMethod::Restore,
            ] {
                let model = TensorModel::new(gtab.clone(), method).unwrap();
                let f = model.fit(&dwi, &a.mask).unwrap();
                let g = model.fit_stored_with_slices(&s, &a.mask, &|_| {}).unwrap();
                assert!(
                    f.voxels.iter().filter(|t| t.fitted()).count() > 100,
                    "{kind} {method:?}"
                );
                for (i, (x, y)) in f.voxels.iter().zip(&g.voxels).enumerate() {
                    assert_eq!(
                        format!("{x:?}"),
                        format!("{y:?}"),
                        "{kind} {method:?}: voxel {i}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_nan_inside_the_mask_is_the_same_error() {
    let dir = tempfile::tempdir().unwrap();
    let gtab = table();
    let p = write(dir.path(), "nan.nii", "f32", Some(480 * 5 + 37));
    let v = read_volume(&p).unwrap();
    let s = read_volume_stored(&p).unwrap();
    let mask = vec![true; v.voxels()];
    let model = TensorModel::new(gtab, FitMethod::Ols).unwrap();
    let a = model
        .fit(&DwiSamples::from(&v), &mask)
        .unwrap_err()
        .to_string();
    let b = model
        .fit_stored_with_slices(&s, &mask, &|_| {})
        .unwrap_err()
        .to_string();
    assert_eq!(a, b);
    assert!(b.contains("volume 5"), "{b}");
}
