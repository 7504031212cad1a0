//! The error type of `slam-core`.

use thiserror::Error;

/// Everything that can go wrong in `slam-core`: bad numbers, bad shapes, models used
/// with the wrong kind of control, and geometric degeneracies.
///
/// Each variant names the quantity it is about (`what`), so a caller can report
/// "odometry noise covariance is not positive definite" rather than a bare NaN.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A value that must be finite is NaN or infinite.
    #[error("{what}: entry {index} is not finite ({value})")]
    NonFinite {
        /// The quantity that was checked, e.g. "Gaussian covariance".
        what: String,
        /// Flat (column-major for matrices) index of the offending entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("{what}: not symmetric, entry ({row}, {col}) = {upper} but ({col}, {row}) = {lower}")]
    NotSymmetric {
        /// The matrix that was checked.
        what: String,
        /// Row of the first asymmetric pair found.
        row: usize,
        /// Column of the first asymmetric pair found.
        col: usize,
        /// Value at (row, col).
        upper: f64,
        /// Value at (col, row).
        lower: f64,
    },
    /// A matrix that must be symmetric positive definite has a non-positive pivot.
    #[error("{what}: not positive definite (Cholesky failed)")]
    NotPositiveDefinite {
        /// The matrix that was checked.
        what: String,
    },
    /// Two sizes that must agree do not.
    #[error("{what}: expected dimension {expected}, found {found}")]
    DimensionMismatch {
        /// The quantity whose size is wrong.
        what: String,
        /// The size that was required.
        expected: usize,
        /// The size that was given.
        found: usize,
    },
    /// A motion model was given a control of another kind.
    #[error("motion model `{model}` cannot use a `{control}` control")]
    ControlMismatch {
        /// Name of the motion model.
        model: &'static str,
        /// Kind of the control it was given.
        control: &'static str,
    },
    /// A model parameter is out of its valid range.
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// The value that was given.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// An error located in a larger structure, e.g. "step 17" of a log.
    #[error("{context}: {source}")]
    At {
        /// Where the error is.
        context: String,
        /// What went wrong there.
        source: Box<CoreError>,
    },
    /// A state file (an estimator's checkpoint) could not be written or read, or does not
    /// fit the estimator that reads it (another format, version or back end).
    #[error("state file {path}: {reason}")]
    StateFile {
        /// The file (or a description of the bytes when there is no file).
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The geometry makes a model singular, e.g. a landmark at the sensor origin
    /// (range zero, bearing undefined).
    #[error("degenerate geometry: {what}")]
    Degenerate {
        /// What is degenerate.
        what: String,
    },
}

impl CoreError {
    /// Wrap this error with a location, e.g. `err.at(format!("step {i}"))`.
    pub fn at(self, context: impl Into<String>) -> CoreError {
        CoreError::At {
            context: context.into(),
            source: Box::new(self),
        }
    }
}

/// Result alias for `slam-core`.
pub type Result<T> = std::result::Result<T, CoreError>;

/// Check that every entry of `values` is finite; `what` names the quantity in the error.
pub fn ensure_finite<'a>(what: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<()> {
    for (index, &value) in values.into_iter().enumerate() {
        if !value.is_finite() {
            return Err(CoreError::NonFinite {
                what: what.to_string(),
                index,
                value,
            });
        }
    }
    Ok(())
}

/// Check that a model parameter is finite and strictly positive.
pub fn ensure_positive(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CoreError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Check that a model parameter is finite and not negative.
pub fn ensure_non_negative(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(CoreError::InvalidParameter {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}
