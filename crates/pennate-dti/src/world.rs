//! The world (scanner millimetre) frame: where fibre samples meet the mesh.
//!
//! Rule (`../shared/reference/dti-conventions.md`): with `A` the image affine and
//! `R` its 3 × 3 part with columns normalised (voxel size removed),
//! - voxel centre `(i, j, k)` → `A [i, j, k, 1]ᵀ` (mm);
//! - a vector in the gradient table's frame: for FSL-convention bvecs (relative
//!   to the image axes), flip its x component when `det(A) > 0`, then
//!   `v_world = R v_voxel` (normalised); for scanner-frame tables (MRtrix) the
//!   vector is already in the world frame.
//!
//! [`Frame::describe`] gives the sentence that every output carries.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use pennate_io::gradients::VectorConvention;

/// Voxel ↔ world mapping of one image and gradient convention.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The image affine (voxel index → scanner mm).
    pub affine: Matrix4<f64>,
    /// Affine's 3 × 3 part with unit columns.
    pub rotation: Matrix3<f64>,
    rotation_inv: Matrix3<f64>,
    /// Lengths of the affine's columns: voxel size, mm.
    pub voxel_size: [f64; 3],
    /// Frame of the gradient table's vectors.
    pub convention: VectorConvention,
    /// `det(A) > 0` and FSL convention: x of table vectors is flipped.
    pub fsl_flip: bool,
}

impl Frame {
    /// The frame of an image affine and a gradient convention.
    pub fn new(affine: Matrix4<f64>, convention: VectorConvention) -> Self {
        let m: Matrix3<f64> = affine.fixed_view::<3, 3>(0, 0).into_owned();
        let mut r = m;
        let mut vs = [1.0; 3];
        for (c, v) in vs.iter_mut().enumerate() {
            let n = m.column(c).norm();
            *v = n;
            if n > 0.0 {
                r.set_column(c, &(m.column(c) / n));
            }
        }
        let fsl_flip = convention == VectorConvention::FslImage && m.determinant() > 0.0;
        let rotation_inv = r.try_inverse().unwrap_or_else(Matrix3::identity);
        Frame {
            affine,
            rotation: r,
            rotation_inv,
            voxel_size: vs,
            convention,
            fsl_flip,
        }
    }

    /// Voxel (continuous index) → world mm.
    pub fn point_world(&self, ijk: [f64; 3]) -> [f64; 3] {
        let p = self.affine * Vector4::new(ijk[0], ijk[1], ijk[2], 1.0);
        [p[0], p[1], p[2]]
    }

    /// World mm → voxel (continuous index): the inverse of
    /// [`Frame::point_world`]; `None` when the affine is singular.
    pub fn point_voxel(&self, xyz: [f64; 3]) -> Option<[f64; 3]> {
        let inv = self.affine.try_inverse()?;
        let p = inv * Vector4::new(xyz[0], xyz[1], xyz[2], 1.0);
        Some([p[0], p[1], p[2]])
    }

    /// Table-frame vector → voxel-axis frame (in mm units along i, j, k).
    pub fn vector_voxel(&self, v: [f64; 3]) -> [f64; 3] {
        match self.convention {
            VectorConvention::FslImage => {
                if self.fsl_flip {
                    [-v[0], v[1], v[2]]
                } else {
                    v
                }
            }
            VectorConvention::Scanner => normalised(self.rotation_inv * Vector3::from(v)),
        }
    }

    /// Table-frame vector → world frame (unit length if `v` is).
    pub fn vector_world(&self, v: [f64; 3]) -> [f64; 3] {
        match self.convention {
            VectorConvention::FslImage => {
                normalised(self.rotation * Vector3::from(self.vector_voxel(v)))
            }
            VectorConvention::Scanner => v,
        }
    }

    /// World vector → gradient-table frame: the inverse of
    /// [`Frame::vector_world`] (for a known direction given in world
    /// coordinates, compared with fitted eigenvectors).
    pub fn vector_table(&self, v: [f64; 3]) -> [f64; 3] {
        match self.convention {
            VectorConvention::FslImage => {
                let u = self.world_to_voxel(v);
                // the x flip is its own inverse
                if self.fsl_flip {
                    [-u[0], u[1], u[2]]
                } else {
                    u
                }
            }
            VectorConvention::Scanner => v,
        }
    }

    /// World vector → voxel-axis frame.
    pub fn world_to_voxel(&self, v: [f64; 3]) -> [f64; 3] {
        normalised(self.rotation_inv * Vector3::from(v))
    }

    /// Voxel-axis frame → world frame.
    pub fn voxel_to_world(&self, v: [f64; 3]) -> [f64; 3] {
        normalised(self.rotation * Vector3::from(v))
    }

    /// A table-frame tensor (lower triangle) in the voxel-axis frame:
    /// `M D Mᵀ` with `M` the map of [`Frame::vector_voxel`].
    pub fn tensor_voxel(&self, d: &crate::eig3::SymLower) -> crate::eig3::SymLower {
        let m: Matrix3<f64> = match self.convention {
            VectorConvention::FslImage => Matrix3::from_diagonal(&Vector3::new(
                if self.fsl_flip { -1.0 } else { 1.0 },
                1.0,
                1.0,
            )),
            VectorConvention::Scanner => self.rotation_inv,
        };
        let t = Matrix3::new(d[0], d[1], d[3], d[1], d[2], d[4], d[3], d[4], d[5]);
        let r = m * t * m.transpose();
        [
            r[(0, 0)],
            r[(1, 0)],
            r[(1, 1)],
            r[(2, 0)],
            r[(2, 1)],
            r[(2, 2)],
        ]
    }

    /// The sentence written into outputs.
    pub fn describe(&self) -> String {
        let conv = match self.convention {
            VectorConvention::FslImage => format!(
                "gradient vectors in FSL image convention, det(affine) {} 0 so {}",
                if self.fsl_flip { ">" } else { "<=" },
                if self.fsl_flip {
                    "x flipped before rotation"
                } else {
                    "no x flip"
                }
            ),
            VectorConvention::Scanner => {
                "gradient vectors in the scanner frame (MRtrix), used as they are".into()
            }
        };
        format!(
            "world frame: scanner mm of the image affine (points = A [i j k 1]^T, vectors = R v with R the affine's normalised 3x3 part); {conv}"
        )
    }
}

fn normalised(v: Vector3<f64>) -> [f64; 3] {
    let n = v.norm();
    if n > 0.0 {
        [v[0] / n, v[1] / n, v[2] / n]
    } else {
        [0.0; 3]
    }
}
