//! Fibre, sheet and sheet-normal directions in the reference configuration.

use nalgebra::{Matrix3, Vector3};
use pennate_mesh::Field;

pub mod helix;
pub use helix::{TruncatedEllipsoid, WallFrame, land_helix};

/// A user function from reference position to (fibre, sheet) directions.
pub type FibreFunction = std::sync::Arc<dyn Fn([f64; 3]) -> ([f64; 3], [f64; 3]) + Send + Sync>;

/// Where the local material axes come from.
#[derive(Clone)]
pub enum FibreSource {
    /// One fibre and sheet direction everywhere (sheet orthogonalised against the
    /// fibre; normal = fibre × sheet).
    Uniform {
        /// Fibre direction (any length).
        fibre: [f64; 3],
        /// Sheet hint.
        sheet: [f64; 3],
    },
    /// A 3-component fibre *vector* field on the mesh (normalised where evaluated);
    /// the sheet is the given direction orthogonalised against it.
    VectorField {
        /// The fibre vector field.
        field: Box<Field>,
        /// Sheet hint.
        sheet: [f64; 3],
    },
    /// Three fibre angles (fibre, imbrication, sheet; radians) per the CMISS
    /// convention, relative to the local frame of the element ξ directions (see
    /// [`frame_from_angles`]).
    AngleField {
        /// The angle field (1 to 3 components, radians).
        field: Box<Field>,
    },
    /// Any function of the reference position returning (fibre, sheet).
    Function(FibreFunction),
    /// A source per element (several bodies in one mesh, each with its own
    /// fibres): element `e` takes its axes from `sources[of_element[e].0]`,
    /// evaluated on that source's element `of_element[e].1` — a body's
    /// fibre field lives on the body's own mesh, whose element numbering is
    /// the union's shifted by the body's first element. Sources may not
    /// themselves be `PerElement`.
    PerElement {
        /// The sources.
        sources: Vec<FibreSource>,
        /// Per element of the mesh: (index into `sources`, element index in
        /// that source's mesh).
        of_element: Vec<(usize, usize)>,
    },
}

impl FibreSource {
    /// Uniform fibres along `direction` (any non-zero length; `None` if it is
    /// zero or not finite), with a sheet hint that cannot be parallel to it:
    /// the y axis, or the x axis when the fibre lies within about 25° of y
    /// (|f_y| ≥ 0.9), so that the Gram–Schmidt step of [`orthonormal_frame`] stays
    /// well conditioned.
    pub fn uniform_along(direction: [f64; 3]) -> Option<FibreSource> {
        let n = direction.iter().map(|c| c * c).sum::<f64>().sqrt();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        let fibre = direction.map(|c| c / n);
        let sheet = if fibre[1].abs() < 0.9 {
            [0.0, 1.0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        Some(FibreSource::Uniform { fibre, sheet })
    }
}

impl std::fmt::Debug for FibreSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FibreSource::Uniform { fibre, sheet } => {
                write!(f, "Uniform {{ fibre: {fibre:?}, sheet: {sheet:?} }}")
            }
            FibreSource::VectorField { field, .. } => write!(f, "VectorField({})", field.name),
            FibreSource::AngleField { field } => write!(f, "AngleField({})", field.name),
            FibreSource::Function(_) => write!(f, "Function"),
            FibreSource::PerElement { sources, .. } => write!(f, "PerElement({sources:?})"),
        }
    }
}

/// Orthonormal frame Q = [f s n] (columns) from a fibre and a sheet hint: the sheet
/// is made orthogonal to the fibre (Gram–Schmidt) and n = f × s. If the hint is
/// parallel to the fibre, a perpendicular axis is chosen.
pub fn orthonormal_frame(fibre: [f64; 3], sheet: [f64; 3]) -> Option<Matrix3<f64>> {
    let f = Vector3::from(fibre);
    let nf = f.norm();
    if !(nf > 0.0) || !nf.is_finite() {
        return None;
    }
    let f = f / nf;
    let mut s = Vector3::from(sheet);
    s -= f * f.dot(&s);
    if s.norm() < 1e-8 {
        // any axis not parallel to f
        let a = if f.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        s = a - f * f.dot(&a);
    }
    let s = s.normalize();
    let n = f.cross(&s);
    Some(Matrix3::from_columns(&[f, s, n]))
}

/// The CMISS fibre-angle frame: starting from the local frame (g1 along ∂X/∂ξ1,
/// g2 in the ξ1–ξ2 plane orthogonal to g1, g3 = g1 × g2), rotate by the fibre angle
/// α about g3, then the imbrication angle β about the new sheet axis, then the
/// sheet angle γ about the new fibre axis.
pub fn frame_from_angles(dx_dxi: &Matrix3<f64>, angles: [f64; 3]) -> Option<Matrix3<f64>> {
    let base = orthonormal_frame(
        [dx_dxi[(0, 0)], dx_dxi[(1, 0)], dx_dxi[(2, 0)]],
        [dx_dxi[(0, 1)], dx_dxi[(1, 1)], dx_dxi[(2, 1)]],
    )?;
    let rot = |axis: usize, t: f64| -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        match axis {
            0 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
            1 => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
        }
    };
    // intrinsic rotations: about local 3 (fibre angle), new 2 (imbrication), new 1 (sheet)
    Some(base * rot(2, angles[0]) * rot(1, -angles[1]) * rot(0, angles[2]))
}

#[cfg(test)]
mod uniform_tests {
    use super::FibreSource;

    fn parts(s: Option<FibreSource>) -> Option<([f64; 3], [f64; 3])> {
        match s? {
            FibreSource::Uniform { fibre, sheet } => Some((fibre, sheet)),
            _ => None,
        }
    }

    #[test]
    fn uniform_along_normalises_and_keeps_the_sheet_hint_off_the_fibre() {
        let (f, s) = parts(FibreSource::uniform_along([3.0, 0.0, 4.0])).unwrap();
        assert_eq!(f, [0.6, 0.0, 0.8]);
        assert_eq!(s, [0.0, 1.0, 0.0]);
        // within about 25° of y the hint switches to x
        let (f, s) = parts(FibreSource::uniform_along([0.1, 1.0, 0.0])).unwrap();
        assert!(f[1] > 0.9);
        assert_eq!(s, [1.0, 0.0, 0.0]);
        assert!(parts(FibreSource::uniform_along([0.0; 3])).is_none());
        assert!(parts(FibreSource::uniform_along([f64::NAN, 1.0, 0.0])).is_none());
        assert!(parts(FibreSource::uniform_along([f64::INFINITY, 0.0, 0.0])).is_none());
    }
}
