//! Errors of the calibration stage.

use thiserror::Error;

/// Why a calibration cannot run.
#[derive(Debug, Error)]
pub enum CalibError {
    /// A parameter's bounds, start, name or values are wrong.
    #[error("parameter `{name}`: {message}")]
    Parameter {
        /// The parameter.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A position has no target (or none at all is given).
    #[error("position `{position}`: {message}")]
    Position {
        /// The position's name.
        position: String,
        /// What is wrong.
        message: String,
    },
    /// The weights leave no residual that counts.
    #[error("nothing to fit: {0}")]
    NothingToFit(String),
    /// No start point could be evaluated.
    #[error("the objective could not be evaluated at the start: {0}")]
    StartFailed(String),
    /// The mechanics failed to set up.
    #[error(transparent)]
    Mech(#[from] pennate_mech::MechError),
}
