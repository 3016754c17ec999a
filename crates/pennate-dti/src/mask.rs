//! Masks and thresholds: which voxels are fitted and which become fibre samples.
//!
//! - fit mask (default): mean of the b0 volumes `> 0` (the convention of the DIPY
//!   reference outputs), optionally intersected with a mask image (non-zero =
//!   inside) and an S0 background threshold;
//! - the thesis's background threshold on S0: absolute (in stored units, e.g. 30
//!   for an 8-bit export) or as a fraction of the maximum S0 (for data that are
//!   not 8-bit);
//! - an FA threshold (default 0.3) for fibre samples.
//!
//! [`FitMask::new`] applies the fit rule and counts what each step kept.

use pennate_io::nifti::Volume;
use rayon::prelude::*;

use crate::error::{DtiError, Result};
use crate::fit::SampleSource;
use crate::gradient_table::GradientTable;

/// Default FA threshold for fibre samples.
pub const DEFAULT_FA_THRESHOLD: f64 = 0.3;

/// Mean of the b0 volumes per voxel (signal units). `None` without b0 volumes.
pub fn mean_b0<S: SampleSource + ?Sized>(dwi: &S, gtab: &GradientTable) -> Option<Vec<f64>> {
    let dims = dwi.dims();
    let nvox = dims[0] * dims[1] * dims[2];
    let b0: Vec<usize> = gtab
        .b0_mask()
        .iter()
        .enumerate()
        .filter(|(_, b)| **b)
        .map(|(i, _)| i)
        .collect();
    if b0.is_empty() || dims[3] != gtab.len() {
        return None;
    }
    const RUN: usize = 1 << 14;
    let inv = 1.0 / b0.len() as f64;
    let mut m = vec![0.0; nvox];
    // one run of samples at a time (a dynamic source costs one call a run),
    // runs in parallel: this is serial time between the read and the fit
    // (≈ 3 % of the bench's `dti fit`); each voxel's sum is still taken over
    // the b0 volumes in order, so the mean is the same to the bit
    m.par_chunks_mut(RUN)
        .enumerate()
        .for_each_init(Vec::new, |run, (k, part)| {
            run.resize(part.len(), 0.0);
            for &t in &b0 {
                dwi.copy_run(t * nvox + k * RUN, run);
                for (a, &s) in part.iter_mut().zip(run.iter()) {
                    *a += s;
                }
            }
            part.iter_mut().for_each(|a| *a *= inv);
        });
    Some(m)
}

/// Background threshold on S0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum S0Threshold {
    /// No threshold.
    None,
    /// Keep voxels with S0 above this value (signal units).
    Absolute(f64),
    /// Keep voxels with S0 above this fraction of the maximum S0.
    FractionOfMax(f64),
}

impl S0Threshold {
    /// The cut-off value for these S0 values (`None` for no threshold).
    pub fn cutoff(&self, s0: &[f64]) -> Option<f64> {
        match *self {
            S0Threshold::None => None,
            S0Threshold::Absolute(v) => Some(v),
            S0Threshold::FractionOfMax(f) => {
                let max = s0
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max);
                Some(f * max)
            }
        }
    }

    /// `true` where S0 passes.
    pub fn keep(&self, s0: &[f64]) -> Vec<bool> {
        match self.cutoff(s0) {
            None => vec![true; s0.len()],
            Some(c) => s0.iter().map(|&v| v > c).collect(),
        }
    }

    /// The rule in words (`S0 > 30`, `S0 > 0.12 x max(S0)`, `none`).
    pub fn describe(&self) -> String {
        match self {
            S0Threshold::None => "none".into(),
            S0Threshold::Absolute(v) => format!("S0 > {v}"),
            S0Threshold::FractionOfMax(f) => format!("S0 > {f} x max(S0)"),
        }
    }
}

/// A mask image as booleans (non-zero and finite = inside); its grid must match.
pub fn mask_from_image(img: &Volume, dims: [usize; 3], name: &str) -> Result<Vec<bool>> {
    if img.dims[..3] != dims[..] || img.dims[3] != 1 {
        return Err(DtiError::Input(format!(
            "mask {name} has dimensions {:?} but the image is {:?} (one 3D volume on the same grid is needed)",
            img.dims, dims
        )));
    }
    Ok(img
        .data
        .iter()
        .map(|&v| v != 0.0 && v.is_finite())
        .collect())
}

/// How far (mm, largest entry) a mask image's affine is from the image's; the
/// mask is applied voxel by voxel, so a mask made on another grid of the same
/// size would select the wrong voxels without a word.
pub fn affine_mismatch_mm(mask: &Volume, image: &Volume) -> f64 {
    affines_mismatch_mm(&mask.affine, &image.affine)
}

/// As [`affine_mismatch_mm`], from the two affines.
pub fn affines_mismatch_mm(mask: &nalgebra::Matrix4<f64>, image: &nalgebra::Matrix4<f64>) -> f64 {
    (mask - image).abs().max()
}

/// Voxel counts of the fit mask, filter by filter.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MaskCounts {
    /// Voxels of the volume.
    pub total: usize,
    /// With mean b0 > 0.
    pub mean_b0_positive: usize,
    /// … and inside the mask image (= the previous without one).
    pub after_image_mask: usize,
    /// … and above the S0 threshold: the voxels fitted.
    pub after_s0_threshold: usize,
    /// The S0 cut-off used (signal units), `None` without a threshold.
    pub s0_cutoff: Option<f64>,
}

/// The fit mask: mean b0 > 0, AND the mask image, AND the S0 threshold (on
/// the mean b0), with the counts after each step.
#[derive(Debug, Clone, PartialEq)]
pub struct FitMask {
    /// `true` = fit this voxel (NIfTI order).
    pub mask: Vec<bool>,
    /// Counts after each filter.
    pub counts: MaskCounts,
}

impl FitMask {
    /// Applies the rule of the module documentation. Errors without a b0 volume
    /// and when no voxel is left.
    pub fn new<S: SampleSource + ?Sized>(
        dwi: &S,
        gtab: &GradientTable,
        image_mask: Option<&[bool]>,
        s0_threshold: S0Threshold,
    ) -> Result<FitMask> {
        let b0 = mean_b0(dwi, gtab).ok_or_else(|| {
            DtiError::Input(format!(
                "no b0 volume (b <= {} s/mm²) in {}: the mask (mean b0 > 0) and S0 need one; raise --b0-threshold or add a b0",
                gtab.b0_threshold, gtab.report.source
            ))
        })?;
        if let Some(m) = image_mask
            && m.len() != b0.len()
        {
            return Err(DtiError::Input(format!(
                "the mask has {} voxels but the image has {}; make the mask on the image's grid",
                m.len(),
                b0.len()
            )));
        }
        let count = |m: &[bool]| m.iter().filter(|&&k| k).count();
        let mut mask: Vec<bool> = b0.iter().map(|&s| s > 0.0).collect();
        let mean_b0_positive = count(&mask);
        if let Some(m) = image_mask {
            mask = and(&mask, m);
        }
        let after_image_mask = count(&mask);
        mask = and(&mask, &s0_threshold.keep(&b0));
        let after_s0_threshold = count(&mask);
        if after_s0_threshold == 0 {
            return Err(DtiError::Input(format!(
                "no voxel left to fit (mean b0 > 0, mask, {}); check the mask and thresholds",
                s0_threshold.describe()
            )));
        }
        let counts = MaskCounts {
            total: b0.len(),
            mean_b0_positive,
            after_image_mask,
            after_s0_threshold,
            s0_cutoff: s0_threshold.cutoff(&b0),
        };
        Ok(FitMask { mask, counts })
    }
}

/// Element-wise AND.
pub fn and(a: &[bool], b: &[bool]) -> Vec<bool> {
    a.iter().zip(b).map(|(x, y)| *x && *y).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::DwiSamples;
    use pennate_io::gradients::VectorConvention;

    /// Over several runs of voxels (they are averaged in parallel) and three
    /// b0 volumes among nine, the mean is the sum in volume order times
    /// 1/3, to the bit, for every voxel.
    #[test]
    fn mean_b0_is_the_in_order_mean_of_every_voxel() {
        let (nvox, nt) = (50 * 41 * 20, 9);
        let dims = [50, 41, 20, nt];
        let s = 0.5f64.sqrt();
        let dirs = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [s, s, 0.0],
            [s, 0.0, s],
            [0.0, s, s],
        ];
        let b0_at = [0, 4, 8];
        let (mut bvals, mut bvecs, mut d) = (Vec::new(), Vec::new(), dirs.iter());
        for t in 0..nt {
            let b0 = b0_at.contains(&t);
            bvals.push(if b0 { 5.0 * t as f64 } else { 1000.0 });
            bvecs.push(if b0 { [0.0; 3] } else { *d.next().unwrap() });
        }
        let gtab = GradientTable::new(&bvals, &bvecs, 50.0, 1e-3, VectorConvention::FslImage, "t")
            .unwrap();
        let data: Vec<f64> = (0..nvox * nt)
            .map(|i| ((i * 7919) % 10_007) as f64 * 0.1 + 1.0 / 3.0)
            .collect();
        let m = mean_b0(&DwiSamples { dims, data: &data }, &gtab).unwrap();
        assert_eq!(m.len(), nvox);
        for (v, &got) in m.iter().enumerate() {
            let sum = 0.0 + data[v] + data[4 * nvox + v] + data[8 * nvox + v];
            assert_eq!(got.to_bits(), (sum * (1.0 / 3.0)).to_bits(), "voxel {v}");
        }
    }
}
