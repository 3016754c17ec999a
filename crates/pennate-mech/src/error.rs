//! Errors of the mechanics solver, and the typed reasons why a trial state or a
//! load increment was rejected — each naming where and why.

use thiserror::Error;

use crate::law::{COMPONENT_NAMES, ParameterError, PoleViolation};

/// Why the constitutive update failed at one Gauss point.
#[derive(Debug, Clone, PartialEq)]
pub enum PointFailure {
    /// A strain component reached a pole of the law.
    Pole(PoleViolation),
    /// det F ≤ 0: the element inverted.
    Inverted {
        /// det F.
        jacobian: f64,
    },
    /// The stress came out NaN or infinite.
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

/// A Gauss point of the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussPointLocation {
    /// Element identifier (as in the mesh file).
    pub element: u32,
    /// Gauss point index within the element (u32: keeps [`MechError`]
    /// below clippy's large-error size with `StepFailed`'s `unstable`).
    pub gauss_point: u32,
    /// Its element coordinates ξ.
    pub xi: [f64; 3],
    /// Its reference position (mm).
    pub position: [f64; 3],
}

impl std::fmt::Display for GaussPointLocation {
    /// `element 3, Gauss point 2 (ξ = 0.113, 0.500, 0.887)`; the alternate form
    /// (`{:#}`) adds the reference position in mm.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (x, p) = (self.xi, self.position);
        write!(
            f,
            "element {}, Gauss point {} (ξ = {:.3}, {:.3}, {:.3}",
            self.element, self.gauss_point, x[0], x[1], x[2]
        )?;
        if f.alternate() {
            write!(f, "; at {:.3}, {:.3}, {:.3} mm", p[0], p[1], p[2])?;
        }
        write!(f, ")")
    }
}

/// A Gauss point where the state is not admissible (the element kernel's error).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussPointError {
    /// Where.
    pub at: GaussPointLocation,
    /// Why.
    pub failure: PointFailure,
}

impl std::fmt::Display for GaussPointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if f.alternate() {
            write!(f, "{:#}: {}", self.at, self.failure)
        } else {
            write!(f, "{}: {}", self.at, self.failure)
        }
    }
}

/// Why the Newton solver rejected a line-search trial state or gave up on a
/// load increment. `Display` gives the sentence the result files record; the
/// alternate form (`{:#}`) adds the reference position (mm) of a Gauss point.
#[derive(Debug, Clone, PartialEq)]
pub enum Rejection {
    /// A strain component reached a pole of the law (pole-zero).
    Pole {
        /// Where.
        at: GaussPointLocation,
        /// Index into [`COMPONENT_NAMES`].
        component: usize,
        /// The component's strain.
        strain: f64,
        /// The pole it reached.
        pole: f64,
    },
    /// An element inverted (det F ≤ 0).
    Inverted {
        /// Where.
        at: GaussPointLocation,
        /// det F.
        det: f64,
    },
    /// The stress was NaN or infinite.
    NonFinite {
        /// Where.
        at: GaussPointLocation,
    },
    /// No line-search step reduced the residual enough.
    NoDescent {
        /// Relative residual of the last trial.
        relative_residual: f64,
    },
    /// The residual grew for too many iterations in a row.
    Diverged {
        /// Iterations of growth.
        iterations: usize,
        /// Relative force residual.
        relative_residual: f64,
    },
    /// Newton used its iterations without converging.
    IterationLimit {
        /// The limit.
        iterations: usize,
        /// Force residual (N).
        residual_force: f64,
        /// Relative force residual.
        relative_residual: f64,
    },
    /// The augmented Lagrangian's contact multipliers kept changing.
    ContactUpdates {
        /// Multiplier updates made.
        updates: usize,
        /// The largest |gap| left at a pressed point (mm).
        gap: f64,
    },
}

impl From<GaussPointError> for Rejection {
    fn from(e: GaussPointError) -> Rejection {
        let at = e.at;
        match e.failure {
            PointFailure::Pole(v) => Rejection::Pole {
                at,
                component: v.component,
                strain: v.strain,
                pole: v.pole,
            },
            PointFailure::Inverted { jacobian } => Rejection::Inverted { at, det: jacobian },
            PointFailure::NotFinite => Rejection::NonFinite { at },
        }
    }
}

impl Rejection {
    /// The Gauss point, for the rejections that happen at one.
    pub fn location(&self) -> Option<&GaussPointLocation> {
        match self {
            Rejection::Pole { at, .. } | Rejection::Inverted { at, .. } => Some(at),
            Rejection::NonFinite { at } => Some(at),
            _ => None,
        }
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(at) = self.location() {
            if f.alternate() {
                write!(f, "{at:#}: ")?;
            } else {
                write!(f, "{at}: ")?;
            }
        }
        match self {
            Rejection::Pole {
                component,
                strain,
                pole,
                ..
            } => write!(
                f,
                "strain {} = {strain:.6} reached its pole a = {pole:.6}",
                COMPONENT_NAMES[*component]
            ),
            Rejection::Inverted { det, .. } => {
                write!(f, "element inverted (det F = {det:.3e} ≤ 0)")
            }
            Rejection::NonFinite { .. } => write!(f, "stress is not finite"),
            Rejection::NoDescent { relative_residual } => write!(
                f,
                "line search could not reduce the residual (relative {relative_residual:.3e})"
            ),
            Rejection::Diverged {
                iterations,
                relative_residual,
            } => write!(
                f,
                "Newton diverged: the residual grew for {iterations} iterations in a row (relative {relative_residual:.3e})"
            ),
            Rejection::IterationLimit {
                iterations,
                residual_force,
                relative_residual,
            } => write!(
                f,
                "Newton did not converge in {iterations} iterations (force residual {residual_force:.3e} N, relative {relative_residual:.3e})"
            ),
            Rejection::ContactUpdates { updates, gap } => write!(
                f,
                "contact not settled: a pressed point's gap is still {gap:.3e} mm after {updates} augmented-Lagrangian updates"
            ),
        }
    }
}

/// Errors of setting up or solving a problem.
#[derive(Debug, Error)]
pub enum MechError {
    /// The problem is not well posed (with the reason).
    #[error("problem setup: {0}")]
    Setup(String),
    /// A law parameter breaks the law's rules.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// Mesh or field error.
    #[error(transparent)]
    Mesh(#[from] pennate_mesh::MeshError),
    /// The linear solve failed.
    #[error("linear solver: {0}")]
    Linear(String),
    /// Load stepping gave up.
    #[error(
        "no load step succeeded at load {load:.4} (step {step:.2e} below the minimum; \
         the last try, towards load {attempted:.4}, failed): {reason:#}. \
         Try more load steps, a smaller load, or check the boundary conditions{}",
        .unstable.as_ref().map_or(String::new(), |u| format!(". {u}"))
    )]
    StepFailed {
        /// The last converged load fraction.
        load: f64,
        /// The load increment that would have been tried next.
        step: f64,
        /// The load fraction of the last, failed try.
        attempted: f64,
        /// Why the last try failed.
        reason: Rejection,
        /// The last converged state when it is not a stable equilibrium
        /// ([`crate::Stability`]); `None` when it is, or when the problem is
        /// too large or has no pressure unknowns to check, or (with an
        /// augmented-Lagrangian pair, whose intermediate states end at the
        /// Uzawa loop's loose 1e-2) when that state could not be brought to
        /// the full tolerance for the check.
        unstable: Option<Box<crate::stability::UnstableState>>,
    },
}
