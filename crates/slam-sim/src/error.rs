//! The error type of `slam-sim`.

use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong while simulating, loading, evaluating or exporting.
#[derive(Debug, Error)]
pub enum SimError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A line of a data file does not parse; `line` is 1-based.
    #[error("{}:{line}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },
    /// A JSON document does not deserialize.
    #[error("{}: invalid JSON: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The serde error (with its own line and column).
        source: serde_json::Error,
    },
    /// A model or log rejected by `slam-core`.
    #[error(transparent)]
    Core(#[from] slam_core::CoreError),
    /// A simulator, scenario or metric parameter is out of range.
    #[error("invalid {what}: {reason}")]
    InvalidParameter {
        /// The parameter.
        what: String,
        /// Why it is invalid.
        reason: String,
    },
    /// A metric cannot be computed from the inputs (too few matched poses, no heading).
    #[error("cannot compute {metric}: {reason}")]
    Undefined {
        /// The metric.
        metric: &'static str,
        /// Why.
        reason: String,
    },
}

impl SimError {
    /// An [`SimError::InvalidParameter`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        SimError::InvalidParameter {
            what: what.into(),
            reason: reason.into(),
        }
    }
}

/// Result alias for `slam-sim`.
pub type Result<T> = std::result::Result<T, SimError>;
