//! Logs and estimates as JSON files (their serde form).

#![deny(clippy::indexing_slicing)]

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Result, SimError};
use crate::export::{read_text, write_text};

/// Write `value` as JSON to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string(value).map_err(|source| SimError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_text(path, &text)
}

/// Read a JSON document from `path`; the error names the file, line and column.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    serde_json::from_str(&read_text(path)?).map_err(|source| SimError::Json {
        path: path.to_path_buf(),
        source,
    })
}
