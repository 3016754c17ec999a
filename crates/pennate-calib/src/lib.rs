//! # pennate-calib
//!
//! Estimation of material parameters: objectives that compare simulated muscle
//! shapes (surface RMS distance, mm) or forces (N) with measurements at several
//! positions, a box-bounded Levenberg–Marquardt optimiser with finite-difference
//! Jacobians, a multi-start global option for poor initial guesses, and ±δ
//! sensitivity tables. It drives `pennate-mech` solvers and measures their results
//! with `pennate-mesh` projections; it knows nothing of files or the command line
//! and prints nothing (progress through [`Calibration::on_iteration`]; what a
//! user must be told is in [`CalibrationResult::warnings`] and
//! [`SensitivityTable::warnings`]). Trial parameter values obey the law's own
//! rules ([`pennate_mech::Law::validate`]) like the values of a problem file.
//!
//! `examples/two_parameter_calibration.rs` recovers k11 and a11 from synthetic
//! measurements (`cargo run -p pennate-calib --example two_parameter_calibration`).

#![warn(missing_docs)]

pub mod calibration;
pub mod error;
pub mod lm;
pub mod objective;
pub mod parameters;
pub mod sensitivity;

pub use calibration::{
    Calibration, CalibrationOptions, CalibrationResult, GlobalStrategy, IterationRecord,
    Uncertainty,
};
pub use error::CalibError;
pub use lm::{LmOptions, LmOutcome, levenberg_marquardt};
pub use objective::{Evaluation, Position, PositionResult, Target};
pub use parameters::{Parameter, ParameterMap, Slot};
pub use sensitivity::{
    ABSOLUTE_BELOW, ChangeScale, SensitivityRow, SensitivityTable, sensitivity, sensitivity_table,
};
