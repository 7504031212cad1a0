//! Logs saved as JSON (the serde form of [`Log`] that `slam simulate` writes), read back
//! and validated: a syntax or shape error is reported as `FILE:LINE: invalid JSON at
//! column C: reason` ([`SimError::Json`], serde_json's 1-based line and column), a log that
//! deserializes but fails [`Log::validate`] as [`SimError::InvalidLog`] naming the file and
//! the step.

use std::io::Read;
use std::path::Path;

use slam_core::Log;

use crate::datasets::parse::open;
use crate::error::{Result, SimError};

/// Read a JSON log from `path` (streamed, not held whole) and validate it.
pub fn read_log_json(path: &Path) -> Result<Log> {
    log_from_json_reader(open(path)?, path)
}

/// Deserialize a JSON log from `reader` and validate it; `path` names the input in errors.
pub fn log_from_json_reader(reader: impl Read, path: &Path) -> Result<Log> {
    let log: Log = serde_json::from_reader(reader).map_err(|source| SimError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    log.validate().map_err(|source| SimError::InvalidLog {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(log)
}
