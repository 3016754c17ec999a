//! The statistics of a fit that its QA report gives: FA and MD percentiles in
//! the mask, the median residual and the number of voxels with FA > 0.3 (the
//! thesis's fibre threshold, [`crate::mask::DEFAULT_FA_THRESHOLD`]).
//!
//! Percentiles follow numpy's linear rule ([`pennate_math::percentiles`]) over
//! every voxel of the mask, a masked voxel that was not fitted counting as 0.

use pennate_math::percentiles;

use crate::fit::{TensorFit, VoxelTensor};
use crate::mask::DEFAULT_FA_THRESHOLD;
use crate::metrics;

/// The percentiles reported, in percent.
pub const QA_PERCENTILES: [f64; 7] = [1.0, 5.0, 25.0, 50.0, 75.0, 95.0, 99.0];

/// QA statistics of a fit (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct QaStatistics {
    /// FA at [`QA_PERCENTILES`]; `None` for an empty mask.
    pub fa_percentiles: Option<Vec<f64>>,
    /// MD at [`QA_PERCENTILES`], mm²/s; `None` for an empty mask.
    pub md_percentiles: Option<Vec<f64>>,
    /// Median RMS log-signal residual; `None` for an empty mask.
    pub residual_median: Option<f64>,
    /// Voxels of the mask with FA above [`DEFAULT_FA_THRESHOLD`] (0.3).
    pub fa_above_threshold: usize,
}

impl TensorFit {
    /// The QA statistics of this fit, in one pass over the mask.
    pub fn qa_statistics(&self) -> QaStatistics {
        let (mut fa, mut md, mut res) = (Vec::new(), Vec::new(), Vec::new());
        for (v, _) in self.voxels.iter().zip(&self.mask).filter(|(_, m)| **m) {
            let (f, d, r) = qa_values(v);
            fa.push(f);
            md.push(d);
            res.push(r);
        }
        QaStatistics::of_values(&fa, &md, &res)
    }
}

impl QaStatistics {
    /// The statistics of the mask's FA, MD (mm²/s) and RMS residual values,
    /// one of each per voxel of the mask (0 for a voxel not fitted).
    pub fn of_values(fa: &[f64], md: &[f64], residual: &[f64]) -> QaStatistics {
        // three independent selections over up to millions of values, serial
        // after the fit (≈ 9 % of `dti fit`'s time on the bench volume): run
        // side by side, each as before, so the numbers are the same
        let ((fa_percentiles, md_percentiles), residual_median) = rayon::join(
            || {
                rayon::join(
                    || percentiles(fa, &QA_PERCENTILES),
                    || percentiles(md, &QA_PERCENTILES),
                )
            },
            || percentiles(residual, &[50.0]).map(|p| p[0]),
        );
        QaStatistics {
            fa_above_threshold: fa.iter().filter(|f| **f > DEFAULT_FA_THRESHOLD).count(),
            fa_percentiles,
            md_percentiles,
            residual_median,
        }
    }
}

/// FA, MD (mm²/s) and RMS residual of one voxel of the mask as the statistics
/// count them: all 0 for a voxel that was not fitted.
pub(crate) fn qa_values(v: &VoxelTensor) -> (f64, f64, f64) {
    if v.fitted() {
        (metrics::fa(&v.evals), metrics::md(&v.evals), v.residual)
    } else {
        (0.0, 0.0, 0.0)
    }
}
