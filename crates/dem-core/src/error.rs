//! The one error type of the core. Every variant names what went wrong so the
//! bindings can map it to its own exception class without parsing strings.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum DemError {
    /// A configuration value outside its domain. `name` is the parameter's name
    /// exactly as it appears in [`crate::SimConfig`].
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: String,
        reason: String,
    },

    /// The run blew up: a non-finite number, or an overlap beyond the threshold.
    #[error("simulation unstable at step {step}: {cause}")]
    Unstable { step: u64, cause: String },

    /// A checkpoint that cannot be read back: truncated, corrupted, foreign or
    /// from an incompatible version.
    #[error("checkpoint refused: {0}")]
    Checkpoint(String),

    /// State arrays handed in from outside with the wrong shape or content.
    #[error("invalid state `{name}`: {reason}")]
    InvalidState { name: &'static str, reason: String },

    #[error("i/o error: {0}")]
    Io(String),
}

impl DemError {
    pub(crate) fn param(
        name: &'static str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        DemError::InvalidParameter {
            name,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl From<std::io::Error> for DemError {
    fn from(e: std::io::Error) -> Self {
        DemError::Io(e.to_string())
    }
}

pub type Result<T> = std::result::Result<T, DemError>;
