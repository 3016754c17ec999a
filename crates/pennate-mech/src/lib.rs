//! # pennate-mech
//!
//! Finite elasticity of skeletal muscle: large, incompressible deformation with
//! fibre-reinforced laws — the pole-zero law of the thesis, plus neo-Hookean,
//! Mooney–Rivlin and Guccione for verification, any of them in isochoric form,
//! and any law a user writes ([`law::Law`]) — active fibre tension, and the loads
//! of muscle experiments.
//!
//! It owns the constitutive laws and their parameter rules, the function spaces,
//! element residuals and tangents, assembly, boundary conditions and loads,
//! frictionless contact against rigid analytic surfaces and rigid meshes ([`contact`]), the
//! Newton solver with load stepping, the linear solvers, and post-processing
//! (strains, principal strains, stresses, the solved state as a region). It must
//! not know files or the command line, nor print: it reads meshes and fields
//! from `pennate-mesh`, returns fields and numbers, reports progress through a
//! callback ([`Solver::set_progress`]) and timings through `tracing` debug events.
//!
//! Units: mm, MPa (N/mm²), N. The layout mirrors DOLFINx's separation — mesh
//! ([`pennate_mesh`]), function spaces ([`space`]), forms ([`assembly::local`],
//! [`loads`]), the discretised problem ([`solver`]), the nonlinear solver
//! ([`newton`]) — with fenris's local/global split of assembly
//! ([`assembly::local`] vs [`assembly::global`]); [`diagnostics`] holds the
//! tangent checks the tests use, [`stability`] the spectrum of the tangent on
//! the discrete incompressible subspace (a stable equilibrium or a saddle).
//!
//! `examples/uniaxial_pole_zero.rs` builds, solves and checks a pole-zero block
//! against its closed form (`cargo run -p pennate-mech --example uniaxial_pole_zero`).

#![warn(missing_docs)]

pub mod active;
pub mod assembly;
pub mod bc;
pub mod contact;
pub mod diagnostics;
pub mod error;
pub mod fibres;
pub mod history;
pub mod law;
pub mod linear;
pub mod loads;
pub mod newton;
pub mod post;
pub mod problem;
pub mod sequence;
pub mod setup;
pub mod solver;
pub mod space;
pub mod stability;

pub use active::{ActiveModel, ActiveTension, FibreRate, HillMuscle};
pub use contact::{
    BodyPair, ContactMethod, ContactPair, ContactRelaxation, ContactReport, MeshMaster,
    MeshSurface, RigidRotation, RigidSurface, TriangleMaster, TriangleSurface,
};
pub use error::{GaussPointLocation, MechError, Rejection};
pub use fibres::FibreSource;
pub use law::{
    Guccione, Isochoric, Law, MooneyRivlin, NeoHookean, ParameterError, ParameterId, PoleZero,
    PoleZeroForm, StrainEnergy,
};
pub use problem::{Constraint, Incompressibility, Load, Problem, Target};
pub use sequence::Sequence;
pub use setup::SolverSetup;
pub use solver::{Level, NewtonRecord, RateOrigin, Solution, Solver, SolverOptions};
pub use stability::{Stability, UnstableState};
