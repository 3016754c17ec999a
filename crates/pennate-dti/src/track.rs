//! Deterministic streamlines along the principal eigenvector.
//!
//! The tensor field (in the voxel-axis frame, mm²/s) is interpolated trilinearly
//! — tensors, not eigenvectors, so no sign has to be chosen before interpolating
//! — and the principal eigenvector of the interpolated tensor is sign-aligned to
//! the current direction. Integration is classical RK4 in millimetres: each
//! stage evaluates the aligned direction at the stage point; positions are kept
//! in continuous voxel indices (a step of `h` mm along unit `d` moves
//! `h d_i / voxel_size_i` voxels). A streamline stops when it leaves the volume
//! or the mask, when the interpolated FA falls below `fa_stop` or rises above
//! `fa_max` (in muscle an FA that high marks aponeurosis, tendon or noise; the
//! MuscleDTI_Toolbox stops outside an FA range for that reason), when one step
//! turns by more than `max_angle_deg`, at `max_length_mm`, or — with
//! [`TensorField::track_within`] — where a caller's region ends (a fitted
//! mesh); it is grown both ways from its seed and kept when at least
//! `min_length_mm` long.
//! Corners outside the mask get no weight in the interpolation.

use rayon::prelude::*;

use crate::eig3::{SymLower, eig_sym3};
use crate::error::{DtiError, Result};
use crate::metrics;
use crate::tensor_order::TensorOrder;
use crate::world::Frame;

/// A region tracking stays in: true at the continuous voxel coordinates
/// inside it.
pub type Region<'a> = dyn Fn([f64; 3]) -> bool + Sync + 'a;

/// Tensor field on the voxel grid, in the voxel-axis frame.
#[derive(Debug, Clone)]
pub struct TensorField {
    /// `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// mm per voxel along i, j, k.
    pub voxel_size: [f64; 3],
    /// Lower triangle `[xx, xy, yy, xz, yz, zz]` per voxel, mm²/s.
    pub tensors: Vec<SymLower>,
    /// Voxels that may be entered.
    pub mask: Vec<bool>,
}

/// Tracking parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOptions {
    /// RK4 step, mm.
    pub step_mm: f64,
    /// Stop where the interpolated FA falls below this.
    pub fa_stop: f64,
    /// Stop where the interpolated FA rises above this (1: no upper stop).
    pub fa_max: f64,
    /// Largest turn per step, degrees.
    pub max_angle_deg: f64,
    /// Streamlines shorter than this (mm) are dropped.
    pub min_length_mm: f64,
    /// Each direction from a seed stops at this length, mm.
    pub max_length_mm: f64,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            step_mm: 0.5,
            fa_stop: 0.2,
            fa_max: 1.0,
            max_angle_deg: 45.0,
            min_length_mm: 10.0,
            max_length_mm: 500.0,
        }
    }
}

/// Most seeds one tracking run accepts: each seed is a streamline of up to
/// `2 max_length / step` points, so more would exhaust memory long before
/// finishing (issue 16 §3: `--seeds-per-axis 100000` aborted).
pub const MAX_SEEDS: u128 = 20_000_000;
/// Most RK4 steps per direction from a seed (`max_length / step`).
pub const MAX_STEPS_PER_DIRECTION: f64 = 1e6;

impl TrackOptions {
    /// Refuses options that make no sense or would run without end, naming
    /// the option as the command line spells it.
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(DtiError::Input(m));
        if !(self.step_mm.is_finite() && self.step_mm > 0.0) {
            return bad(format!(
                "--step {}: expected a positive step in mm",
                self.step_mm
            ));
        }
        if !(self.max_length_mm.is_finite() && self.max_length_mm > 0.0) {
            return bad(format!(
                "--max-length {}: expected a positive length in mm",
                self.max_length_mm
            ));
        }
        let steps = self.max_length_mm / self.step_mm;
        if steps > MAX_STEPS_PER_DIRECTION {
            return bad(format!(
                "--max-length {} mm / --step {} mm = {steps:.3e} steps per direction; at most \
                 {MAX_STEPS_PER_DIRECTION:e}: use a longer step or a shorter maximum length",
                self.max_length_mm, self.step_mm
            ));
        }
        if !(self.max_angle_deg > 0.0 && self.max_angle_deg <= 180.0) {
            return bad(format!(
                "--max-angle {}: expected a turn per step in (0, 180] degrees",
                self.max_angle_deg
            ));
        }
        if !(0.0..=1.0).contains(&self.fa_stop) {
            return bad(format!(
                "--fa-stop {}: expected an FA in [0, 1]",
                self.fa_stop
            ));
        }
        if !(self.fa_max > self.fa_stop && self.fa_max <= 1.0) {
            return bad(format!(
                "--fa-max {}: expected an FA above --fa-stop {} and at most 1",
                self.fa_max, self.fa_stop
            ));
        }
        if !(self.min_length_mm.is_finite() && self.min_length_mm >= 0.0) {
            return bad(format!(
                "--min-length {}: expected a length ≥ 0 mm",
                self.min_length_mm
            ));
        }
        Ok(())
    }
}

/// How many seeds [`seeds_in_mask`] would give, refused above [`MAX_SEEDS`]
/// before any is made.
pub fn check_seed_count(mask: &[bool], per_axis: usize) -> Result<u128> {
    let voxels = mask.iter().filter(|m| **m).count() as u128;
    let n = voxels * (per_axis.max(1) as u128).pow(3);
    if n > MAX_SEEDS {
        return Err(DtiError::Input(format!(
            "--seeds-per-axis {per_axis} in {voxels} seed voxels is {n} seeds; at most \
             {MAX_SEEDS}: use fewer seeds per axis or a smaller seed mask"
        )));
    }
    Ok(n)
}

/// Seeds in continuous voxel coordinates: `per_axis³` evenly spaced points in
/// every voxel of `mask`.
pub fn seeds_in_mask(mask: &[bool], dims: [usize; 3], per_axis: usize) -> Vec<[f64; 3]> {
    let [nx, ny, _] = dims;
    let m = per_axis.max(1);
    let offs: Vec<f64> = (0..m).map(|a| (a as f64 + 0.5) / m as f64 - 0.5).collect();
    let mut out = Vec::new();
    for (v, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (i, j, k) = (v % nx, (v / nx) % ny, v / (nx * ny));
        for &oz in &offs {
            for &oy in &offs {
                for &ox in &offs {
                    out.push([i as f64 + ox, j as f64 + oy, k as f64 + oz]);
                }
            }
        }
    }
    out
}

/// Seeds on a regular grid of spacing `spacing_mm` (from voxel 0), kept where
/// the nearest voxel is in `mask`.
pub fn seeds_on_grid(
    mask: &[bool],
    dims: [usize; 3],
    voxel_size: [f64; 3],
    spacing_mm: f64,
) -> Vec<[f64; 3]> {
    let [nx, ny, nz] = dims;
    let step: Vec<f64> = (0..3).map(|a| spacing_mm / voxel_size[a]).collect();
    let mut out = Vec::new();
    let mut z = 0.0;
    while z <= (nz - 1) as f64 + 1e-9 {
        let mut y = 0.0;
        while y <= (ny - 1) as f64 + 1e-9 {
            let mut x = 0.0;
            while x <= (nx - 1) as f64 + 1e-9 {
                let (i, j, k) = (x.round() as usize, y.round() as usize, z.round() as usize);
                if mask[i + nx * (j + ny * k)] {
                    out.push([x, y, z]);
                }
                x += step[0];
            }
            y += step[1];
        }
        z += step[2];
    }
    out
}

impl TensorField {
    /// The field of a tensor image: six planes `planes[c * n + voxel]` in
    /// `order`, in the gradient table's frame, turned into the voxel-axis frame
    /// of `frame` ([`Frame::tensor_voxel`]); `mask` = the voxels that may be
    /// entered. Errors when the planes or the mask do not fit `dims`.
    pub fn from_planes(
        planes: &[f64],
        order: TensorOrder,
        dims: [usize; 3],
        frame: &Frame,
        mask: Vec<bool>,
    ) -> Result<TensorField> {
        let n = dims.iter().product::<usize>();
        if planes.len() != 6 * n || mask.len() != n {
            return Err(DtiError::Input(format!(
                "a tensor field on {dims:?} needs 6 x {n} tensor values and {n} mask voxels, got {} and {}",
                planes.len(),
                mask.len()
            )));
        }
        let tensors = (0..n)
            .map(|v| {
                let e: [f64; 6] = std::array::from_fn(|c| planes[c * n + v]);
                frame.tensor_voxel(&order.to_lower(&e))
            })
            .collect();
        Ok(TensorField {
            dims,
            voxel_size: frame.voxel_size,
            tensors,
            mask,
        })
    }

    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    fn inside(&self, p: [f64; 3]) -> bool {
        (0..3).all(|a| p[a] >= -0.5 && p[a] <= self.dims[a] as f64 - 0.5)
    }

    fn nearest_in_mask(&self, p: [f64; 3]) -> bool {
        if !self.inside(p) {
            return false;
        }
        let c = |a: usize| (p[a].round().max(0.0) as usize).min(self.dims[a] - 1);
        self.mask[self.index(c(0), c(1), c(2))]
    }

    /// Trilinear tensor at `p` over the in-mask corners.
    pub fn tensor_at(&self, p: [f64; 3]) -> Option<SymLower> {
        if !self.inside(p) {
            return None;
        }
        let mut base = [0usize; 3];
        let mut frac = [0.0; 3];
        for a in 0..3 {
            let n = self.dims[a];
            let x = p[a].clamp(0.0, (n - 1) as f64);
            let b = (x.floor() as usize).min(n.saturating_sub(2));
            base[a] = b;
            frac[a] = if n == 1 { 0.0 } else { x - b as f64 };
        }
        let mut d = [0.0; 6];
        let mut wsum = 0.0;
        for c in 0..8 {
            let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let mut idx = [0usize; 3];
            let mut w = 1.0;
            for a in 0..3 {
                idx[a] = (base[a] + o[a]).min(self.dims[a] - 1);
                w *= if o[a] == 1 { frac[a] } else { 1.0 - frac[a] };
            }
            if w == 0.0 {
                continue;
            }
            let v = self.index(idx[0], idx[1], idx[2]);
            if !self.mask[v] {
                continue;
            }
            for (de, te) in d.iter_mut().zip(&self.tensors[v]) {
                *de += w * te;
            }
            wsum += w;
        }
        if wsum < 1e-9 {
            return None;
        }
        for e in d.iter_mut() {
            *e /= wsum;
        }
        Some(d)
    }

    /// Principal direction at `p`, aligned with `prev`, and the FA there.
    fn direction(&self, p: [f64; 3], prev: [f64; 3]) -> Option<([f64; 3], f64)> {
        let d = self.tensor_at(p)?;
        let e = eig_sym3(&d);
        let mut v = e.vectors[0];
        if v[0] * prev[0] + v[1] * prev[1] + v[2] * prev[2] < 0.0 {
            v = [-v[0], -v[1], -v[2]];
        }
        Some((v, metrics::fa(&e.values)))
    }

    fn advance(&self, p: [f64; 3], d: [f64; 3], h: f64) -> [f64; 3] {
        [
            p[0] + h * d[0] / self.voxel_size[0],
            p[1] + h * d[1] / self.voxel_size[1],
            p[2] + h * d[2] / self.voxel_size[2],
        ]
    }

    /// One direction from a seed: points after the seed, voxel coordinates.
    fn grow(
        &self,
        seed: [f64; 3],
        d0: [f64; 3],
        o: &TrackOptions,
        inside: &Region<'_>,
    ) -> Vec<[f64; 3]> {
        let h = o.step_mm;
        let cos_max = o.max_angle_deg.to_radians().cos();
        let max_steps = (o.max_length_mm / h).floor() as usize;
        let mut pts = Vec::new();
        let (mut p, mut d) = (seed, d0);
        // the direction at the current point, from the step that reached it
        let mut here = self.direction(p, d);
        for _ in 0..max_steps {
            let Some((k1, _)) = here else {
                break;
            };
            let Some((k2, _)) = self.direction(self.advance(p, k1, 0.5 * h), k1) else {
                break;
            };
            let Some((k3, _)) = self.direction(self.advance(p, k2, 0.5 * h), k2) else {
                break;
            };
            let Some((k4, _)) = self.direction(self.advance(p, k3, h), k3) else {
                break;
            };
            let mut nd = [0.0; 3];
            for a in 0..3 {
                nd[a] = (k1[a] + 2.0 * k2[a] + 2.0 * k3[a] + k4[a]) / 6.0;
            }
            let nn = (nd[0] * nd[0] + nd[1] * nd[1] + nd[2] * nd[2]).sqrt();
            if nn.is_nan() || nn <= 0.0 {
                break;
            }
            nd = [nd[0] / nn, nd[1] / nn, nd[2] / nn];
            if nd[0] * d[0] + nd[1] * d[1] + nd[2] * d[2] < cos_max {
                break;
            }
            let np = self.advance(p, nd, h);
            if !self.nearest_in_mask(np) || !inside(np) {
                break;
            }
            here = self.direction(np, nd);
            match here {
                Some((_, fa)) if fa >= o.fa_stop && fa <= o.fa_max => {}
                _ => break,
            }
            pts.push(np);
            p = np;
            d = nd;
        }
        pts
    }

    /// Tracks from every seed; returns streamlines in continuous voxel coordinates.
    pub fn track(&self, seeds: &[[f64; 3]], o: &TrackOptions) -> Vec<Vec<[f64; 3]>> {
        self.track_within(seeds, o, &|_| true)
    }

    /// As [`TensorField::track`], and each streamline also stops before the
    /// first point where `inside` (continuous voxel coordinates) is false —
    /// e.g. outside a fitted mesh, so that tracts end at the muscle's surface
    /// rather than at the edge of a loose mask. Seeds outside are skipped.
    pub fn track_within(
        &self,
        seeds: &[[f64; 3]],
        o: &TrackOptions,
        inside: &Region<'_>,
    ) -> Vec<Vec<[f64; 3]>> {
        seeds
            .par_iter()
            .filter_map(|&s| {
                if !self.nearest_in_mask(s) || !inside(s) {
                    return None;
                }
                let d = self.tensor_at(s)?;
                let e = eig_sym3(&d);
                let fa = metrics::fa(&e.values);
                if fa < o.fa_stop || fa > o.fa_max {
                    return None;
                }
                let d0 = e.vectors[0];
                let fwd = self.grow(s, d0, o, inside);
                let bwd = self.grow(s, [-d0[0], -d0[1], -d0[2]], o, inside);
                let mut line: Vec<[f64; 3]> = bwd.into_iter().rev().collect();
                line.push(s);
                line.extend(fwd);
                let len = o.step_mm * (line.len() - 1) as f64;
                (len >= o.min_length_mm && line.len() >= 2).then_some(line)
            })
            .collect()
    }
}

#[cfg(test)]
mod option_tests {
    use super::*;

    #[test]
    fn options_that_never_end_or_mean_nothing_are_refused() {
        assert!(TrackOptions::default().check().is_ok());
        for (o, word) in [
            (
                TrackOptions {
                    step_mm: 1e-300,
                    max_length_mm: 1e300,
                    ..Default::default()
                },
                "--max-length",
            ),
            (
                TrackOptions {
                    step_mm: 0.0,
                    ..Default::default()
                },
                "--step",
            ),
            (
                TrackOptions {
                    max_angle_deg: 360.0,
                    ..Default::default()
                },
                "--max-angle",
            ),
            (
                TrackOptions {
                    max_angle_deg: -10.0,
                    ..Default::default()
                },
                "--max-angle",
            ),
            (
                TrackOptions {
                    fa_stop: 1.5,
                    ..Default::default()
                },
                "--fa-stop",
            ),
            (
                TrackOptions {
                    fa_max: 0.1,
                    ..Default::default()
                },
                "--fa-max",
            ),
            (
                TrackOptions {
                    min_length_mm: f64::NAN,
                    ..Default::default()
                },
                "--min-length",
            ),
        ] {
            let e = o.check().unwrap_err().to_string();
            assert!(e.contains(word), "{e}");
        }
        let mask = vec![true; 1000];
        assert_eq!(check_seed_count(&mask, 2).unwrap(), 8000);
        let e = check_seed_count(&mask, 100_000).unwrap_err().to_string();
        assert!(e.contains("--seeds-per-axis 100000"), "{e}");
    }
}
