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
    /// A line of a data file does not parse; `line` is 1-based (one past the last line for
    /// errors about the whole file).
    #[error("{}:{line}: {kind}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        kind: ParseErrorKind,
    },
    /// A JSON document does not deserialize: `FILE:LINE: invalid JSON at column C: reason`
    /// (line and column from serde_json, 1-based).
    #[error("{}:{}: invalid JSON at column {}: {}", path.display(), source.line(), source.column(), json_reason(source))]
    Json {
        /// The file.
        path: PathBuf,
        /// The serde error (with its own line and column).
        source: serde_json::Error,
    },
    /// A log file that deserializes but whose content `slam-core` rejects
    /// ([`slam_core::Log::validate`]: the step, observation or model named in `source`).
    #[error("{}: invalid log: {source}", path.display())]
    InvalidLog {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where in the log.
        source: slam_core::CoreError,
    },
    /// A log file of a newer interchange format than this build reads
    /// ([`crate::datasets::LOG_FORMAT_VERSION`]).
    #[error("{}: log format_version {found} is newer than this build reads (up to {supported})", path.display())]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// The version the file declares.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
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

/// serde_json's message without its trailing ` at line L column C` (the variant prints
/// the location in `FILE:LINE` form).
fn json_reason(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    full.strip_suffix(&suffix).map(str::to_string).unwrap_or(full)
}

/// What is wrong with a line of a data file (the reason of [`SimError::Parse`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParseErrorKind {
    /// The line is longer than the loaders accept (see [`crate::datasets::MAX_LINE_BYTES`]).
    #[error("line is longer than {limit} bytes")]
    LineTooLong {
        /// The cap, bytes.
        limit: usize,
    },
    /// The line is not UTF-8 text.
    #[error("line is not valid UTF-8")]
    NotUtf8,
    /// The line has the wrong number of fields.
    #[error("expected {expected} numbers, found {found} fields")]
    FieldCount {
        /// How many the record takes.
        expected: usize,
        /// How many the line has.
        found: usize,
    },
    /// A field that must be a number is not a finite one (not a number, NaN or infinite).
    #[error("`{text}` is not a finite number")]
    NotFinite {
        /// The field's text.
        text: String,
    },
    /// A field that must be an id is not a non-negative integer that fits a `usize`.
    #[error("`{text}` is not a non-negative integer id")]
    NotAnId {
        /// The field's text.
        text: String,
    },
    /// A record tag the format does not define.
    #[error("unknown record `{tag}` (expected {expected})")]
    UnknownRecord {
        /// The tag found.
        tag: String,
        /// The tags the format defines.
        expected: &'static str,
    },
    /// A second row for an id that must be unique (a landmark, a barcode, a pose).
    #[error("duplicate id {id}")]
    DuplicateId {
        /// The id.
        id: usize,
    },
    /// The first UTIAS measurement of a barcode that `Barcodes.dat` does not list, in a file
    /// where most measurements are of unknown barcodes (so the wrong `Barcodes.dat` or the
    /// wrong measurement file; a few unknown barcodes are skipped and counted instead).
    #[error(
        "barcode {barcode} is not in Barcodes.dat, and {unknown} of the file's {total} measurements have barcodes \
         it does not list (the wrong Barcodes.dat or measurement file?)"
    )]
    UnknownBarcode {
        /// The barcode.
        barcode: usize,
        /// How many measurements of the file have a barcode that `Barcodes.dat` does not list.
        unknown: usize,
        /// How many measurements the file has.
        total: usize,
    },
    /// An iSAM landmark sighting from a pose that no earlier odometry edge reached.
    #[error("landmark seen from pose {pose}, which no earlier edge reached")]
    UnreachedPose {
        /// The pose id.
        pose: usize,
    },
    /// A time earlier than the previous row's.
    #[error("time {time} is before the previous row's {previous}")]
    TimeOrder {
        /// This row's time.
        time: f64,
        /// The previous row's time.
        previous: f64,
    },
    /// A square-root information matrix is singular.
    #[error("square-root information is singular")]
    SingularInformation,
    /// A record that is well formed but cannot be used, with the format's reason.
    #[error("{0}")]
    Unusable(String),
    /// The file has no data rows.
    #[error("no data rows")]
    Empty,
}

impl SimError {
    /// An unknown name of a `what` (scenario, dataset kind, ...): the error lists the `known`
    /// names and suggests the closest one, as clap does for its own values (Jaro similarity
    /// above 0.7).
    pub fn unknown(what: &str, given: &str, known: &[&str]) -> Self {
        let closest = known
            .iter()
            .map(|k| (strsim::jaro(given, k.split(['[', ':']).next().unwrap_or(k)), k))
            .filter(|(similarity, _)| *similarity > 0.7)
            .max_by(|a, b| a.0.total_cmp(&b.0));
        let hint = closest.map_or_else(String::new, |(_, k)| format!("; did you mean `{k}`?"));
        SimError::invalid(what, format!("`{given}` is none of {}{hint}", known.join(", ")))
    }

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
