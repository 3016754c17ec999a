//! Frictionless contact of a slave face group of the body against a rigid
//! master surface ([`RigidSurface`]: plane, cylinder, sphere, boundary
//! faces of a rigid mesh or the elements of a 2-D surface mesh,
//! [`MeshSurface`], or a closed triangle surface,
//! [`TriangleSurface`]), with an optional
//! prescribed rigid translation of the surface scaled by the load.
//!
//! The normal gap g(x) is evaluated at Gauss points of the slave faces (face
//! quadrature on the reference faces, [`crate::loads::FaceSpace`]), and the
//! contact pressure per reference area is the Macaulay bracket
//! `p_N = ⟨λ − ε g⟩` (ε the penalty, MPa/mm; λ the Gauss point's multiplier).
//! This is the minimiser of the augmented Lagrangian
//! `Π_c = ∫ ⟨λ − ε g⟩² / (2ε) dA₀` (Laursen, *Computational Contact and Impact
//! Mechanics*, 2002, §5.3; Simo & Laursen 1992), so the contact residual and
//! tangent are the first and second derivatives of one potential:
//!
//! - residual: `R_cj += −∫ p_N n_c N_j dA₀`,
//! - tangent: `K_cj,kl += ∫ (ε n_c n_k − p_N ∂²g/∂x_c∂x_k) N_j N_l dA₀` where
//!   `p_N > 0` — symmetric, with the surface curvature term.
//!
//! Two methods ([`ContactMethod`]): the pure penalty (λ = 0 always: the
//! body penetrates by `p_N/ε`), and the augmented Lagrangian with Uzawa
//! updates `λ ← ⟨λ − ε g⟩` between converged Newton solves of the same
//! load increment, until every pressed point's gap is within the tolerance
//! (mm) of zero.
//! The augmented form is the default: the penalty's error is
//! `p/ε`, so an accurate penalty needs an ε that ruins the tangent's
//! conditioning, while the augmented form reaches the tolerance with a
//! moderate ε at the price of a few warm-started Newton solves (each usually
//! 1–3 iterations).
//!
//! The contact forces enter the assembly as external loads of the slave face's
//! parent element (inside the existing element pattern: no new sparsity), so
//! the solver's reactions (`Solution::internal_force` at constrained dofs)
//! balance them.
//!
//! A pair between two deformable bodies of the mesh ([`BodyPair`], the
//! bodies side by side in one mesh, `pennate_mesh::union`) has a moving
//! master: its forms couple a slave element with a master element, so they
//! are scattered after the element loop into entries the pattern holds for
//! that pair ([`coupled`]).

mod box_tree;
pub mod coupled;
mod fields;
mod forms;
pub mod mesh_master;
mod relax;
mod solve;
pub mod surface;
mod surface_mesh;
pub mod triangles;

pub use coupled::BodyPair;
pub(crate) use forms::ContactSet;
pub use forms::{ContactPoint, ContactReport};
pub use mesh_master::{MeshMaster, MeshSurface};
pub use surface::{GapPoint, RigidRotation, RigidSurface};
pub use triangles::{TriangleMaster, TriangleSurface};

use pennate_mesh::FaceRef;

/// How the contact constraint is enforced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactMethod {
    /// Pure penalty: pressure ε·⟨−g⟩; the penetration at equilibrium is p/ε.
    Penalty,
    /// Augmented Lagrangian (Uzawa): multipliers updated between converged
    /// Newton solves until every pressed slave point's |gap| is within the pair's
    /// [`ContactPair::tolerance`] (mm), at most `max_updates` times.
    AugmentedLagrangian {
        /// Most multiplier updates per load increment before the increment
        /// counts as failed (and is cut).
        max_updates: usize,
    },
}

impl ContactMethod {
    /// The default: augmented Lagrangian with at most 25 updates per increment.
    pub fn augmented() -> ContactMethod {
        ContactMethod::AugmentedLagrangian { max_updates: 25 }
    }

    /// `penalty` or `augmented-lagrangian`.
    pub fn name(&self) -> &'static str {
        match self {
            ContactMethod::Penalty => "penalty",
            ContactMethod::AugmentedLagrangian { .. } => "augmented-lagrangian",
        }
    }
}

/// How the augmented Lagrangian's Uzawa updates approach the multipliers'
/// fixed point ([`crate::Solver::set_contact_relaxation`]); either way the
/// loop stops on the same test (every pressed point's gap within its pair's
/// tolerance after a converged Newton pass).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ContactRelaxation {
    /// Aitken's dynamic relaxation of each update of the rigid-master pairs
    /// (Irons & Tuck 1969; `relax.rs`): the default, fewer updates where the
    /// gap contracts slowly and uniformly. Pairs between bodies keep the
    /// plain update (their multipliers are not unique).
    #[default]
    Aitken,
    /// The plain update λ ← ⟨λ − ε g⟩ (`none` in a problem file).
    Plain,
}

impl ContactRelaxation {
    /// `aitken` or `none`.
    pub fn name(&self) -> &'static str {
        match self {
            ContactRelaxation::Aitken => "aitken",
            ContactRelaxation::Plain => "none",
        }
    }

    /// The relaxation a problem file names (`aitken`, `none`), if any.
    pub fn from_name(name: &str) -> Option<ContactRelaxation> {
        [ContactRelaxation::Aitken, ContactRelaxation::Plain]
            .into_iter()
            .find(|r| r.name() == name)
    }
}

/// A contact pair: slave faces of the body against a rigid master surface.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactPair {
    /// Name (for messages and results).
    pub name: String,
    /// The slave faces (boundary faces of the mesh).
    pub faces: Vec<FaceRef>,
    /// The master surface at load 0.
    pub surface: RigidSurface,
    /// Rigid translation of the surface at full load (mm), scaled by the load.
    pub motion: [f64; 3],
    /// Penalty ε (MPa/mm = N/mm³): pressure per unit penetration.
    pub penalty: f64,
    /// Penalty or augmented Lagrangian.
    pub method: ContactMethod,
    /// Gap tolerance (mm): the augmented Lagrangian's convergence test on the
    /// penetration, and (both methods) the largest overlap allowed in
    /// the reference state.
    pub tolerance: f64,
    /// Gauss points per direction on each slave face (default: as many as the
    /// element's volume rule has).
    pub quadrature: Option<usize>,
}
