//! The error type of `slam-fastslam`.

use slam_assoc::AssocError;
use slam_core::CoreError;
use thiserror::Error;

/// What can go wrong in FastSLAM. A step that fails leaves the filter unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FastSlamError {
    /// A configuration value is out of range.
    #[error("invalid FastSLAM configuration: `{name}` = {value}: {reason}")]
    InvalidConfig {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// Bad input or a degenerate model evaluation (from slam-core).
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The association strategy failed (e.g. a known-id strategy on an observation without id).
    #[error("data association failed: {0}")]
    Association(#[from] AssocError),
    /// A resumed filter was handed an associator that is not the strategy of its state file.
    #[error("state file: {0}")]
    ResumedAssociator(#[source] AssocError),
}

/// Result alias for `slam-fastslam`.
pub type Result<T> = std::result::Result<T, FastSlamError>;

/// A state-file error: `what` part of a FastSLAM state is malformed.
pub(crate) fn malformed_state(what: &str, reason: String) -> FastSlamError {
    FastSlamError::Core(CoreError::StateFile {
        path: format!("fastslam {what}"),
        reason,
    })
}
