//! Errors of the mechanics solver, each naming where and why.

use thiserror::Error;

use crate::law::PoleViolation;

/// Why the constitutive update failed at one Gauss point.
#[derive(Debug, Clone, PartialEq)]
pub enum PointFailure {
    Pole(PoleViolation),
    /// det F ≤ 0: the element inverted.
    Inverted {
        jacobian: f64,
    },
    NotFinite,
}

impl std::fmt::Display for PointFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PointFailure::Pole(p) => write!(f, "{p}"),
            PointFailure::Inverted { jacobian } => {
                write!(f, "element inverted (det F = {jacobian:.3e} ≤ 0)")
            }
            PointFailure::NotFinite => write!(f, "stress is not finite"),
        }
    }
}

/// A Gauss point where the state is not admissible.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussPointError {
    /// Element identifier (as in the mesh file).
    pub element: u32,
    /// Gauss point index within the element and its ξ.
    pub point: usize,
    pub xi: [f64; 3],
    pub failure: PointFailure,
}

impl std::fmt::Display for GaussPointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "element {}, Gauss point {} (ξ = {:.3}, {:.3}, {:.3}): {}",
            self.element, self.point, self.xi[0], self.xi[1], self.xi[2], self.failure
        )
    }
}

#[derive(Debug, Error)]
pub enum MechError {
    #[error("problem setup: {0}")]
    Setup(String),
    #[error(transparent)]
    Mesh(#[from] pennate_mesh::MeshError),
    #[error("linear solver: {0}")]
    Linear(String),
    #[error(
        "no load step succeeded at load {load:.4} (step {step:.2e} below the minimum): {reason}. \
         Try more load steps, a smaller load, or check the boundary conditions"
    )]
    StepFailed {
        load: f64,
        step: f64,
        reason: String,
    },
}
