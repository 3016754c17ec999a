//! A fit that keeps no per-voxel array: each slice's results go to the
//! caller as they are made ([`SliceDone`], e.g. to map writers) and only what
//! the QA report needs stays — the counts and, per voxel of the mask, FA, MD
//! and the residual for the exact percentiles (24 bytes a masked voxel
//! against the 128 of a [`VoxelTensor`]: the full array of the 128 × 128 × 60
//! bench volume was 126 MB, most of the command's page faults).
//!
//! The results, counts and statistics are those of [`TensorModel::fit_with_slices`]
//! followed by [`TensorFit::counts`](crate::TensorFit::counts) and
//! [`TensorFit::qa_statistics`](crate::TensorFit::qa_statistics), to the bit:
//! the same kernel on the same slices, the QA values kept in mask order.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::Result;
use crate::fit::{
    FitCounts, FitMethod, SampleSource, SliceDone, StoredDwi, TensorModel, VoxelTensor, fit_slice,
    with_stored_dwi,
};
use crate::qa::{QaStatistics, qa_values};

/// What a streamed fit returns: the fit's description, counts and QA
/// statistics, no voxels.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSummary {
    /// `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// The fit method used.
    pub method: FitMethod,
    /// DIPY's eigenvalue floor of the design, mm²/s.
    pub min_diffusivity: f64,
    /// The flags' counts ([`TensorFit::counts`](crate::TensorFit::counts)).
    pub counts: FitCounts,
    /// The QA statistics ([`TensorFit::qa_statistics`](crate::TensorFit::qa_statistics)).
    pub qa: QaStatistics,
}

impl FitSummary {
    /// The summary of a whole fit held in memory, with its QA statistics
    /// `qa` (computed by the caller, e.g. while writing the fit's maps):
    /// what [`TensorModel::fit_streamed`] returns for the same fit.
    pub fn of_fit(fit: &crate::TensorFit, qa: QaStatistics) -> FitSummary {
        FitSummary {
            dims: fit.dims,
            method: fit.method,
            min_diffusivity: fit.min_diffusivity,
            counts: fit.counts(),
            qa,
        }
    }
}

/// One slice's share of the QA values: its masked voxels' FA, MD, residual.
struct SliceQa<'a> {
    z: usize,
    fa: &'a mut [f64],
    md: &'a mut [f64],
    residual: &'a mut [f64],
}

/// Splits the mask-ordered QA arrays into each slice's part (slice z holds
/// the masked voxels of z, after those of every slice before it).
fn slice_parts<'a>(
    mask: &[bool],
    slice: usize,
    fa: &'a mut [f64],
    md: &'a mut [f64],
    residual: &'a mut [f64],
) -> Vec<SliceQa<'a>> {
    let (mut fa, mut md, mut residual) = (fa, md, residual);
    let mut parts = Vec::new();
    for (z, m) in mask.chunks(slice.max(1)).enumerate() {
        let n = m.iter().filter(|m| **m).count();
        let (f, rest_f) = std::mem::take(&mut fa).split_at_mut(n);
        let (d, rest_d) = std::mem::take(&mut md).split_at_mut(n);
        let (r, rest_r) = std::mem::take(&mut residual).split_at_mut(n);
        (fa, md, residual) = (rest_f, rest_d, rest_r);
        parts.push(SliceQa {
            z,
            fa: f,
            md: d,
            residual: r,
        });
    }
    parts
}

impl TensorModel {
    /// As [`TensorModel::fit_with_slices`], keeping no per-voxel array: every
    /// slice is fitted into a buffer of its worker, handed to `on_slice`, and
    /// reduced to its counts and QA values (see the module documentation).
    /// A non-finite sample inside the mask is the same error.
    pub fn fit_streamed<S: SampleSource + ?Sized>(
        &self,
        dwi: &S,
        mask: &[bool],
        on_slice: &(dyn Fn(SliceDone<'_>) + Sync),
    ) -> Result<FitSummary> {
        let [nx, ny, nz] = self.check_inputs(dwi, mask)?;
        let (slice, nvox) = (nx * ny, nx * ny * nz);
        let masked = mask.iter().filter(|m| **m).count();
        let (mut fa, mut md, mut residual) =
            (vec![0.0; masked], vec![0.0; masked], vec![0.0; masked]);
        let parts = slice_parts(mask, slice, &mut fa, &mut md, &mut residual);
        let done = AtomicUsize::new(0);
        let k = &self.kernel;
        let (bad, counts) = parts
            .into_par_iter()
            .map_init(
                || vec![VoxelTensor::default(); slice],
                |out, part| {
                    // the kernel writes the masked voxels only; the others are zero
                    out.fill(VoxelTensor::default());
                    let base = part.z * slice;
                    let m = &mask[base..base + slice];
                    let bad = fit_slice(k, dwi, nvox, base, m, out).is_some();
                    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                    on_slice(SliceDone {
                        z: part.z,
                        first_voxel: base,
                        voxels: out,
                        mask: m,
                        done: d,
                        slices: nz,
                    });
                    let inside = out.iter().zip(m).filter(|(_, m)| **m);
                    for (i, (v, _)) in inside.enumerate() {
                        (part.fa[i], part.md[i], part.residual[i]) = qa_values(v);
                    }
                    (bad, FitCounts::of_voxels(out))
                },
            )
            .reduce(
                || (false, FitCounts::default()),
                |a, b| (a.0 || b.0, a.1 + b.1),
            );
        if bad {
            // as fit_with_slices: count and locate the non-finite samples
            crate::fit::check_finite(dwi, mask)?;
        }
        Ok(FitSummary {
            dims: [nx, ny, nz],
            method: self.method,
            min_diffusivity: self.min_diffusivity(),
            counts,
            qa: QaStatistics::of_values(&fa, &md, &residual),
        })
    }

    /// As [`TensorModel::fit_streamed`], reading the samples in the type the
    /// file stores them (as [`TensorModel::fit_stored_with_slices`]).
    pub fn fit_stored_streamed(
        &self,
        v: &pennate_io::nifti::StoredVolume,
        mask: &[bool],
        on_slice: &(dyn Fn(SliceDone<'_>) + Sync),
    ) -> Result<FitSummary> {
        with_stored_dwi!(v, src => self.fit_streamed(src, mask, on_slice))
    }
}

/// The `voxels.csv` values of a streamed fit, kept slice by slice as the
/// slices are handed over ([`VoxelRows::record`] from `on_slice`): the
/// eigenvalues and the signed principal eigenvector, 48 bytes a voxel against
/// the 128 of a [`VoxelTensor`] (FA and MD are recomputed from the
/// eigenvalues when a row is asked for, by the same functions). The table
/// itself cannot be written while the fit runs: its rows are in C order of
/// (i, j, k), k fastest, so its first row needs every z slice.
#[derive(Debug)]
pub struct VoxelRows {
    slice: usize,
    slices: Vec<std::sync::Mutex<SliceRows>>,
}

/// One slice's values: per voxel `[λ1, λ2, λ3, e1x, e1y, e1z]`, and its mask.
#[derive(Debug, Default)]
struct SliceRows {
    values: Vec<[f64; 6]>,
    mask: Vec<bool>,
}

impl VoxelRows {
    /// Room for a `dims` grid (nothing is allocated until a slice comes).
    pub fn new(dims: [usize; 3]) -> VoxelRows {
        let [nx, ny, nz] = dims;
        VoxelRows {
            slice: nx * ny,
            slices: (0..nz).map(|_| Default::default()).collect(),
        }
    }

    /// Keeps the values of the slice just fitted (any thread).
    pub fn record(&self, d: &SliceDone<'_>) {
        let values = d
            .voxels
            .iter()
            .map(|t| {
                let [a, b, c] = t.evals;
                let [x, y, z] = crate::metrics::canonical_sign(t.evecs[0]);
                [a, b, c, x, y, z]
            })
            .collect();
        let mut s = self.slices[d.z].lock().unwrap_or_else(|e| e.into_inner());
        *s = SliceRows {
            values,
            mask: d.mask.to_vec(),
        };
    }

    /// The finished table: `row(v)` as [`TensorFit::voxel_row`](crate::TensorFit::voxel_row)
    /// gives it for the same fit.
    pub fn into_table(self) -> VoxelTable {
        VoxelTable {
            slice: self.slice,
            slices: self
                .slices
                .into_iter()
                .map(|m| m.into_inner().unwrap_or_else(|e| e.into_inner()))
                .collect(),
        }
    }
}

/// The recorded values of every slice ([`VoxelRows::into_table`]).
#[derive(Debug)]
pub struct VoxelTable {
    slice: usize,
    slices: Vec<SliceRows>,
}

impl VoxelTable {
    /// The `voxels.csv` row of voxel `v` (NIfTI order), `None` outside the
    /// mask or in a slice never recorded.
    pub fn row(&self, v: usize) -> Option<pennate_io::voxels_csv::VoxelRow> {
        let s = &self.slices[v / self.slice];
        let i = v % self.slice;
        if !s.mask.get(i).copied().unwrap_or(false) {
            return None;
        }
        let [l1, l2, l3, x, y, z] = s.values[i];
        let evals = [l1, l2, l3];
        Some(pennate_io::voxels_csv::VoxelRow {
            fa: crate::metrics::fa(&evals),
            md: crate::metrics::md(&evals),
            evals,
            e1: [x, y, z],
        })
    }
}
