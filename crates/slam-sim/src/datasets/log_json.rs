//! Logs saved as JSON: the interchange format that `slam simulate` writes and
//! `slam run --log` reads. It is the serde form of [`Log`] with one more top-level field,
//! `format_version` ([`LOG_FORMAT_VERSION`]); the JSON Schema `docs/log.schema.json`
//! documents every field with its unit, and a test checks every simulated log against it.
//!
//! Read back, a log is validated: a syntax or shape error is reported as
//! `FILE:LINE: invalid JSON at column C: reason` ([`SimError::Json`], serde_json's 1-based
//! line and column), a log that deserializes but fails [`Log::validate`] as
//! [`SimError::InvalidLog`] naming the file and the step, and a file of a newer format as
//! [`SimError::UnsupportedVersion`]. A file without `format_version` is version 1 (the
//! logs written before the field existed).

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};
use slam_core::Log;

use crate::datasets::parse::open;
use crate::error::{Result, SimError};
use crate::export::write_text;

/// Version of the log interchange format this build writes, and the newest it reads.
pub const LOG_FORMAT_VERSION: u32 = 1;

/// A log as written: the version first, then the log's own fields.
#[derive(Serialize)]
struct VersionedRef<'a> {
    format_version: u32,
    #[serde(flatten)]
    log: &'a Log,
}

/// The version of a log file, read apart from the log (other fields are skipped), so a newer
/// file is refused by its version rather than by the first field it adds.
#[derive(Deserialize)]
struct Version {
    #[serde(default = "first_version")]
    format_version: u32,
}

fn first_version() -> u32 {
    1
}

/// Write `log` to `path` in the interchange format (atomically, see `write_text`).
pub fn write_log_json(path: &Path, log: &Log) -> Result<()> {
    write_text(path, &log_to_json(log, path)?)
}

/// `log` in the interchange format, as one line of JSON; `path` names the output in errors.
pub fn log_to_json(log: &Log, path: &Path) -> Result<String> {
    let versioned = VersionedRef {
        format_version: LOG_FORMAT_VERSION,
        log,
    };
    serde_json::to_string(&versioned).map_err(|source| SimError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// Read a JSON log from `path` and validate it.
pub fn read_log_json(path: &Path) -> Result<Log> {
    log_from_json_reader(open(path)?, path)
}

/// Deserialize a JSON log from `reader` and validate it; `path` names the input in errors.
/// The text is read whole and parsed twice: as the [`Log`] itself (which ignores
/// `format_version`), so a shape error keeps serde_json's line and column, and for its
/// version alone.
pub fn log_from_json_reader(mut reader: impl Read, path: &Path) -> Result<Log> {
    let json = |source| SimError::Json {
        path: path.to_path_buf(),
        source,
    };
    let mut text = String::new();
    reader.read_to_string(&mut text).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    // A UTF-8 byte-order mark (editors on Windows write one) is not JSON.
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let parsed = serde_json::from_str::<Log>(text);
    // A newer version is the error to report, whether or not this build can read its fields.
    if let Ok(version) = serde_json::from_str::<Version>(text)
        && version.format_version > LOG_FORMAT_VERSION
    {
        return Err(SimError::UnsupportedVersion {
            path: path.to_path_buf(),
            found: version.format_version,
            supported: LOG_FORMAT_VERSION,
        });
    }
    let log = parsed.map_err(json)?;
    log.validate().map_err(|source| SimError::InvalidLog {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(log)
}
