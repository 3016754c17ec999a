//! # pennate-calib
//!
//! Estimation of material parameters: objectives that compare simulated muscle
//! shapes (surface RMS distance, mm) or forces (N) with measurements at several
//! positions, a box-bounded Levenberg–Marquardt optimiser with finite-difference
//! Jacobians, a multi-start global option for poor initial guesses, and ±δ
//! sensitivity tables. It drives `pennate-mech` solvers and measures their results
//! with `pennate-mesh` projections; it knows nothing of files or the command line
//! and prints nothing (progress through [`Calibration::on_progress`] after every
//! evaluation and [`Calibration::on_iteration`] after every accepted step;
//! what a user must be told is in [`CalibrationResult::warnings`] and
//! [`SensitivityTable::warnings`]). Beside the values it says how far to trust
//! them: which parameter combinations the data determine
//! ([`identifiability`]), linearised and profile-likelihood confidence
//! intervals ([`Calibration::intervals`]), and whether the residuals exceed
//! the stated measurement noise ([`lack_of_fit`]). Trial parameter values obey the law's own
//! rules ([`pennate_mech::Law::validate`]) like the values of a problem file.
//! Positions of one mesh and boundary-condition layout share one solver
//! set-up — element geometry, pattern, symbolic factorisation — built once
//! ([`Setups`]; issue 17).
//!
//! `examples/two_parameter_calibration.rs` recovers k11 and a11 from synthetic
//! measurements (`cargo run -p pennate-calib --example two_parameter_calibration`).

#![warn(missing_docs)]

pub mod calibration;
pub mod error;
pub mod identifiability;
pub mod lm;
pub mod objective;
pub mod parameters;
pub mod primitive;
pub mod profile;
pub mod progress;
pub mod sensitivity;
pub mod setups;
pub mod stats;

pub use calibration::{
    Calibration, CalibrationOptions, CalibrationResult, GlobalStrategy, IterationRecord,
    LACK_OF_FIT_RATIO, Noise, UNCERTAINTY_FD_STEP, Uncertainty, lack_of_fit,
};
pub use error::CalibError;
pub use identifiability::{Identifiability, Scaling, Unidentified, identifiability};
pub use lm::{LmOptions, LmOutcome, levenberg_marquardt};
pub use objective::{Evaluation, Position, PositionResult, Target};
pub use parameters::{Parameter, ParameterMap, Slot};
pub use profile::{Interval, IntervalOptions, least_squares_intervals};
pub use progress::{Phase, Progress, ProgressCallback};
pub use sensitivity::{
    ABSOLUTE_BELOW, ChangeScale, SensitivityRow, SensitivityTable, sensitivity, sensitivity_table,
};
pub use setups::{Setups, distinct_setups};
