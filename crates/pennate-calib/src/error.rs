//! Errors of the calibration stage.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum CalibError {
    #[error("parameter `{name}`: {message}")]
    Parameter { name: String, message: String },
    #[error("position `{position}`: {message}")]
    Position { position: String, message: String },
    #[error("the objective could not be evaluated at the start: {0}")]
    StartFailed(String),
    #[error(transparent)]
    Mech(#[from] pennate_mech::MechError),
}
