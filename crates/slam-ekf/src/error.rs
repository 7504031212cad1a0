//! The error type of `slam-ekf`.

use slam_assoc::AssocError;
use slam_core::CoreError;
use thiserror::Error;

/// Everything EKF SLAM can reject. A step that returns an error leaves the filter exactly
/// as it was.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EkfError {
    /// Bad input or a model error (non-finite control or measurement, a noise that is not
    /// positive definite, a control of the wrong kind, a degenerate geometry).
    #[error("{context}: {source}")]
    Model {
        /// Where: e.g. "step 12 prediction" or "step 3 observation 1".
        context: String,
        /// What the model reported.
        source: CoreError,
    },
    /// The data-association strategy failed.
    #[error("step {step}: data association ({strategy}): {source}")]
    Association {
        /// Index of the step (0-based count of steps applied so far).
        step: usize,
        /// The strategy's name.
        strategy: &'static str,
        /// Its error.
        source: AssocError,
    },
    /// A noise matrix is not symmetric positive (semi-)definite.
    #[error("{what} is not positive {kind}definite: {detail}")]
    NotPositiveDefinite {
        /// Which matrix, e.g. "control noise covariance at step 4".
        what: String,
        /// "semi-" for matrices that may be singular, empty otherwise.
        kind: &'static str,
        /// Eigenvalue or entry that fails.
        detail: String,
    },
    /// A state file could not be written or read, or does not fit this filter.
    #[error(transparent)]
    State(CoreError),
    /// The filter's configuration or construction arguments are inconsistent.
    #[error("invalid EKF configuration: {0}")]
    Config(String),
    /// The associator part of the configuration or of a state file is refused: the
    /// candidate policy, or a resumed associator that is not the saved strategy.
    #[error("{what}: {source}")]
    Associator {
        /// Which part: "candidate policy", "state file".
        what: &'static str,
        /// Why.
        #[source]
        source: AssocError,
    },
    /// [`crate::EkfSlam::apply_step`] got a step prepared for another state.
    #[error("a step prepared after {prepared_at} steps cannot be applied after {now}")]
    StalePreparedStep {
        /// The filter's step count when the step was prepared.
        prepared_at: usize,
        /// Its step count now.
        now: usize,
    },
}

/// Result alias for `slam-ekf`.
pub type Result<T> = std::result::Result<T, EkfError>;

/// Attach a location to a model error.
pub(crate) fn at(context: impl Into<String>) -> impl FnOnce(CoreError) -> EkfError {
    let context = context.into();
    move |source| EkfError::Model { context, source }
}
