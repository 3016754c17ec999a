//! Assembly, split as fenris splits it: [`local`] computes the residual and
//! tangent of one element at its Gauss points (the physics, no sparse-matrix
//! plumbing); [`global`] numbers the unknowns, builds the sparsity pattern once
//! and scatters the element systems — with the face and body loads of
//! [`crate::loads`] — into the free–free block (plumbing, no physics).

pub mod global;
pub mod local;

pub(crate) use global::Assembled;
pub use global::{CONSTRAINED, Pattern, local_unknowns};
pub use local::{Constitutive, LocalSystem, PointState, PreviousState, element_system};
