//! The maps of a fit, as DIPY's `TensorFit` owns its `fa`, `md`, `evecs`…:
//! every map `pennate dti fit` writes, computed in one parallel pass over the
//! voxels, and the per-voxel rows of `voxels.csv`.
//!
//! The maps are stored as `f32` planes, component-major (`plane[c * n +
//! voxel]`, as NIfTI stores a 4D image), zero outside the fitted voxels: that is
//! what the images hold, and one pass writing 4-byte values kept the whole
//! command memory-light (one pass per map made it memory-bound). Every value is
//! computed in `f64` and rounded once.
//!
//! ```
//! use pennate_dti::synth::{signal, thesis_table};
//! use pennate_dti::{DwiSamples, FitMethod, GradientTable, TensorModel, TensorOrder};
//! use pennate_io::gradients::VectorConvention;
//! let (b, g) = thesis_table();
//! let gtab = GradientTable::new(&b, &g, 50.0, 1e-3, VectorConvention::FslImage, "thesis").unwrap();
//! let d = [1.7e-3, 0.0, 3e-4, 0.0, 0.0, 3e-4]; // along x
//! let data = signal(&d, 1000.0, &b, &g);
//! let dwi = DwiSamples { dims: [1, 1, 1, b.len()], data: &data };
//! let fit = TensorModel::new(gtab, FitMethod::Ols).unwrap().fit(&dwi, &[true]).unwrap();
//! let maps = fit.maps(TensorOrder::Fsl, &|name| name != "V3");
//! let fa = pennate_dti::metrics::fa(&[1.7e-3, 3e-4, 3e-4]);
//! assert!((maps.plane("FA")[0] as f64 - fa).abs() < 1e-6);
//! assert_eq!(maps.plane("V1").len(), 3);
//! assert!(maps.plane("V3").is_empty(), "not wanted");
//! ```

use rayon::prelude::*;

use pennate_io::voxels_csv::VoxelRow;

use crate::eig3::compose_sym3;
use crate::fit::{TensorFit, VoxelTensor};
use crate::metrics::{self, canonical_sign, color_fa};
use crate::tensor_order::TensorOrder;

/// Every map of a fit, by file name, in the order `pennate dti fit` lists them.
pub const MAP_NAMES: [&str; 15] = [
    "FA", "MD", "AD", "RD", "L1", "L2", "L3", "V1", "V2", "V3", "colorFA", "tensor", "S0",
    "residual", "mask",
];

/// The scalar maps: name and what the values are (with their unit).
pub const SCALAR_MAPS: [(&str, &str); 9] = [
    ("FA", "fractional anisotropy"),
    ("MD", "mean diffusivity mm^2/s"),
    ("AD", "axial diffusivity mm^2/s"),
    ("RD", "radial diffusivity mm^2/s"),
    ("L1", "eigenvalue 1 mm^2/s"),
    ("L2", "eigenvalue 2 mm^2/s"),
    ("L3", "eigenvalue 3 mm^2/s"),
    ("S0", "S0 (signal units)"),
    ("residual", "RMS log-signal residual"),
];

/// The maps of one fit (see the module documentation).
#[derive(Debug, Clone)]
pub struct TensorMaps {
    /// name → (first plane, components)
    layout: Vec<(&'static str, usize, usize)>,
    data: Vec<f32>,
    rgb: Vec<u8>,
    n: usize,
}

impl TensorMaps {
    /// The planes of one map (empty if it was not wanted): 1 for a scalar map,
    /// 3 for `V1`–`V3`, 6 for `tensor`.
    pub fn plane(&self, name: &str) -> &[f32] {
        match self.layout.iter().find(|l| l.0 == name) {
            Some(&(_, first, comps)) => &self.data[first * self.n..(first + comps) * self.n],
            None => &[],
        }
    }

    /// Colour FA, `r g b` per voxel (empty if it was not wanted).
    pub fn color_fa(&self) -> &[u8] {
        &self.rgb
    }
}

/// Which plane (if any) each quantity of a voxel goes to.
struct Slots {
    scalars: Vec<Option<usize>>,
    vectors: [Option<usize>; 3],
    tensor: Option<usize>,
    rgb: bool,
}

/// The planes of the wanted float maps: (name, first plane, components), and
/// the number of planes.
fn plan(wanted: &dyn Fn(&str) -> bool) -> (Vec<(&'static str, usize, usize)>, usize) {
    let all = SCALAR_MAPS.iter().map(|(name, _)| (*name, 1)).chain([
        ("V1", 3),
        ("V2", 3),
        ("V3", 3),
        ("tensor", 6),
    ]);
    let mut layout = Vec::new();
    let mut planes = 0;
    for (name, comps) in all {
        if wanted(name) {
            layout.push((name, planes, comps));
            planes += comps;
        }
    }
    (layout, planes)
}

/// Voxels per parallel job.
const CHUNK: usize = 4096;

impl TensorFit {
    /// Computes the wanted maps (by [`MAP_NAMES`]) in one parallel pass; the
    /// tensor's elements in `order`.
    pub fn maps(&self, order: TensorOrder, wanted: &dyn Fn(&str) -> bool) -> TensorMaps {
        TensorMaps::of_voxels(&self.voxels, order, wanted)
    }
}

impl TensorMaps {
    /// The wanted maps of any run of voxels (a whole fit, or one slice of it
    /// as [`crate::TensorModel::fit_with_slices`] hands it over).
    pub fn of_voxels(
        voxels: &[VoxelTensor],
        order: TensorOrder,
        wanted: &dyn Fn(&str) -> bool,
    ) -> TensorMaps {
        let n = voxels.len();
        let (layout, planes) = plan(wanted);
        let slot = |name: &str| layout.iter().find(|l| l.0 == name).map(|l| l.1);
        let slots = Slots {
            scalars: SCALAR_MAPS.iter().map(|(name, _)| slot(name)).collect(),
            vectors: [slot("V1"), slot("V2"), slot("V3")],
            tensor: slot("tensor"),
            rgb: wanted("colorFA"),
        };
        let mut data = vec![0f32; planes * n];
        let mut rgb = vec![0u8; if slots.rgb { 3 * n } else { 0 }];
        // Chunks of voxels; each chunk holds one sub-slice of every plane.
        let n_chunks = n.div_ceil(CHUNK);
        let mut per_chunk: Vec<Vec<&mut [f32]>> =
            (0..n_chunks).map(|_| Vec::with_capacity(planes)).collect();
        for plane in data.chunks_mut(n.max(1)) {
            for (c, part) in plane.chunks_mut(CHUNK).enumerate() {
                per_chunk[c].push(part);
            }
        }
        let mut rgb_chunks: Vec<&mut [u8]> = rgb.chunks_mut(3 * CHUNK).collect();
        rgb_chunks.resize_with(n_chunks, Default::default);
        per_chunk
            .into_par_iter()
            .zip(rgb_chunks)
            .enumerate()
            .for_each(|(c, (mut out, rgb))| {
                let voxels = &voxels[c * CHUNK..((c + 1) * CHUNK).min(n)];
                for (i, t) in voxels.iter().enumerate().filter(|(_, t)| t.fitted()) {
                    store_voxel(t, i, order, &slots, &mut out, rgb);
                }
            });
        TensorMaps {
            layout,
            data,
            rgb,
            n,
        }
    }
}

impl TensorFit {
    /// The `voxels.csv` row of voxel `v` (NIfTI order): FA, MD, eigenvalues and
    /// e1 with its largest component positive; `None` outside the mask.
    pub fn voxel_row(&self, v: usize) -> Option<VoxelRow> {
        if !self.mask[v] {
            return None;
        }
        let t = &self.voxels[v];
        Some(VoxelRow {
            fa: metrics::fa(&t.evals),
            md: metrics::md(&t.evals),
            evals: t.evals,
            e1: canonical_sign(t.evecs[0]),
        })
    }
}

/// Writes the values of voxel `t` (index `i` of its chunk) into its planes.
#[inline]
fn store_voxel(
    t: &VoxelTensor,
    i: usize,
    order: TensorOrder,
    slots: &Slots,
    out: &mut [&mut [f32]],
    rgb: &mut [u8],
) {
    let fa = metrics::fa(&t.evals);
    let scalars = [
        fa,
        metrics::md(&t.evals),
        metrics::ad(&t.evals),
        metrics::rd(&t.evals),
        t.evals[0],
        t.evals[1],
        t.evals[2],
        t.s0,
        t.residual,
    ];
    for (s, x) in slots.scalars.iter().zip(scalars) {
        if let Some(s) = s {
            out[*s][i] = x as f32;
        }
    }
    for (s, e) in slots.vectors.iter().zip(&t.evecs) {
        if let Some(s) = s {
            for k in 0..3 {
                out[s + k][i] = e[k] as f32;
            }
        }
    }
    if let Some(s) = slots.tensor {
        let d = order.from_lower(&compose_sym3(&t.evals, &t.evecs));
        for k in 0..6 {
            out[s + k][i] = d[k] as f32;
        }
    }
    if slots.rgb {
        rgb[3 * i..3 * i + 3].copy_from_slice(&color_fa(fa, &t.evecs[0]));
    }
}
