//! The error type of the nonlinear graph back end (factors, optimizers, file I/O).

use thiserror::Error;

use crate::key::Key;

/// Everything that can go wrong while building, reading, writing or optimizing a graph.
///
/// Each variant names what it is about: the edge and its file line, the variable, the
/// matrix that is not positive definite.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GraphError {
    /// A line of an input file could not be used: `FILE:LINE: reason`.
    #[error("{file}:{line}: {reason}")]
    Parse {
        /// The file (as given by the caller).
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The path involved.
        path: String,
        /// The operating-system error.
        reason: String,
    },
    /// An information (or covariance) matrix is not symmetric positive definite.
    #[error("{what}: information matrix is not positive definite ({detail})")]
    NotPositiveDefinite {
        /// Which factor / matrix.
        what: String,
        /// Extra detail (the failing pivot).
        detail: String,
    },
    /// A number that must be finite is not.
    #[error("{what} is not finite ({value})")]
    NonFinite {
        /// The quantity.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// A factor refers to a variable that has no value.
    #[error("variable {key} is used by a factor but has no initial value")]
    MissingValue {
        /// The variable.
        key: Key,
    },
    /// The least-squares problem does not determine a variable (no factor constrains it,
    /// or its block of the Hessian is singular).
    #[error("indeterminate system: variable {key} is not determined by the factors ({reason})")]
    Indeterminate {
        /// The variable that is not determined.
        key: Key,
        /// Why.
        reason: String,
    },
    /// A graph element cannot be written in the requested file format.
    #[error("cannot write {what} in {format} format")]
    Unrepresentable {
        /// The element.
        what: String,
        /// The file format.
        format: &'static str,
    },
    /// An invalid option or parameter value.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: String,
        /// Why it is invalid.
        reason: String,
    },
    /// The sparse linear algebra back end failed for a reason other than definiteness.
    #[error("sparse linear algebra: {0}")]
    Sparse(String),
}

/// Result alias for the graph back end.
pub type Result<T> = std::result::Result<T, GraphError>;
