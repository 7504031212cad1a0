//! The error type of `slam-assoc`.

use thiserror::Error;

/// Everything that can go wrong while associating observations with landmarks.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AssocError {
    /// A strategy parameter is out of range (a probability outside (0, 1), a negative gate).
    #[error("association parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// A candidate's innovation covariance (or a hypothesis' joint innovation covariance)
    /// is not symmetric positive definite or has a non-finite entry.
    #[error("innovation covariance of {what} is not positive definite")]
    NotPositiveDefinite {
        /// Which covariance, e.g. "candidate 3 (landmark 7)".
        what: String,
    },
    /// A measurement or predicted measurement is not finite.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which quantity, e.g. "observation 2".
        what: String,
    },
    /// The known-id strategy was given an observation without an id.
    #[error("observation {observation} has no landmark id, which the known-id strategy needs")]
    MissingId {
        /// Index of the observation within its step.
        observation: usize,
    },
    /// The joint innovation covariance returned by the back end has the wrong size.
    #[error("joint innovation covariance for {pairs} pairs is {rows}x{cols}, expected {expected}x{expected}")]
    JointShape {
        /// Number of pairs in the hypothesis.
        pairs: usize,
        /// Rows returned.
        rows: usize,
        /// Columns returned.
        cols: usize,
        /// Expected size (2 per pair).
        expected: usize,
    },
    /// A saved strategy state does not fit the strategy it is restored into.
    #[error("association strategy `{strategy}` cannot take a saved {state} state")]
    StateMismatch {
        /// The strategy restored into.
        strategy: &'static str,
        /// The kind of state offered.
        state: &'static str,
    },
    /// A back end was resumed with another strategy than the one its state was saved with.
    #[error("saved with association `{saved}`, resumed with `{given}`")]
    ResumedWithOther {
        /// The strategy the state was saved with.
        saved: String,
        /// The strategy given to resume.
        given: &'static str,
    },
    /// No strategy has this name.
    #[error("unknown association strategy `{name}` (known: {known})")]
    UnknownStrategy {
        /// The name given.
        name: String,
        /// The names accepted.
        known: String,
    },
}

/// Result alias for `slam-assoc`.
pub type Result<T> = std::result::Result<T, AssocError>;
