//! What to solve: mesh, reference geometry, law, fibres, activation, boundary
//! conditions and loads. Plain data; [`crate::solver::Solver`] turns it into
//! function spaces and forms.

use std::sync::Arc;

use pennate_mesh::{FaceRef, Field, Mesh, ValueLabel};

use crate::active::ActiveModel;
use crate::fibres::FibreSource;
use crate::law::Law;

/// How incompressibility is imposed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Incompressibility {
    /// Mixed u–p with a continuous trilinear pressure on the element corner nodes
    /// (Q2/Q1 Taylor–Hood for triquadratic elements; tricubic Hermite with
    /// trilinear pressure as CMISS did). The default.
    TrilinearPressure,
    /// Mixed u–p with one pressure per element (for trilinear Q1/P0 elements).
    ElementPressure,
    /// Nearly incompressible penalty `κ/2 (J − 1)²` (κ in MPa), displacement only —
    /// a checked alternative that locks; never the default.
    Penalty {
        /// Bulk modulus κ (MPa).
        bulk_modulus: f64,
    },
}

/// Where a boundary condition or load acts.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// Element faces: every nodal parameter that shapes the face is constrained
    /// (values and in-face derivatives), so the face moves rigidly with the
    /// prescription; derivatives across the face stay free.
    Faces(Vec<FaceRef>),
    /// Nodes (indices): their value parameters.
    Nodes(Vec<usize>),
    /// One nodal parameter of one node (any label, e.g. a cubic-Hermite
    /// derivative ∂/∂s1, in the geometry's own scaling): the constraint's
    /// displacement is that parameter's change at full load (issue 13 §2: a
    /// field's derivatives prescribed on Hermite meshes).
    NodeParameter {
        /// Node index.
        node: usize,
        /// Which parameter.
        label: ValueLabel,
        /// Its version (0 for a single-version node).
        version: u16,
    },
}

/// A Dirichlet condition: per component (x, y, z), `Some(u)` prescribes the
/// displacement u (mm; 0 = fixed) at the end of the load ramp, `None` leaves it free.
#[derive(Clone, Debug, PartialEq)]
pub struct Constraint {
    /// Where it acts.
    pub target: Target,
    /// Per component: displacement at full load (mm), or free.
    pub displacement: [Option<f64>; 3],
}

/// External loads, all scaled by the load parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Load {
    /// Follower pressure (MPa) on faces, acting against the current outward
    /// normal (positive pushes into the body).
    Pressure {
        /// The loaded faces.
        faces: Vec<FaceRef>,
        /// Pressure at full load (MPa).
        pressure: f64,
    },
    /// A total force (N) spread over faces as a uniform dead traction per
    /// reference area (a tendon force).
    FaceForce {
        /// The loaded faces.
        faces: Vec<FaceRef>,
        /// Total force at full load (N).
        force: [f64; 3],
    },
    /// A dead body force per reference volume (N/mm³).
    BodyForce([f64; 3]),
}

/// A complete static problem.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The mesh.
    pub mesh: Mesh,
    /// Reference coordinates (mm); the displacement uses the same interpolation.
    pub reference: Field,
    /// The strain-energy law (any [`Law`], shared).
    pub law: Arc<dyn Law>,
    /// The fibre, sheet and normal axes.
    pub fibres: FibreSource,
    /// Active fibre tension, if any (an [`crate::ActiveTension`] or a
    /// [`crate::active::HillMuscle`], `.into()`).
    pub active: Option<ActiveModel>,
    /// How incompressibility is imposed.
    pub incompressibility: Incompressibility,
    /// Dirichlet conditions.
    pub constraints: Vec<Constraint>,
    /// External loads.
    pub loads: Vec<Load>,
    /// Gauss points per direction (default: 2 for trilinear, 3 for quadratic,
    /// 4 for cubic elements).
    pub quadrature: Option<usize>,
    /// Fixes the first pressure unknown to this value (MPa). Needed when every
    /// boundary point has a prescribed displacement: the pressure of an enclosed
    /// incompressible body is then determined only up to a constant.
    pub pressure_datum: Option<f64>,
    /// Bulk modulus κ_s (MPa) of a volumetric penalty beside the pressure
    /// unknowns (see [`crate::Solver::set_volumetric_stabilisation`]; used
    /// for Land problem 3's four-layer apex); `None` is the plain mixed form.
    pub volumetric_stabilisation: Option<f64>,
}
