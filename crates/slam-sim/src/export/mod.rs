//! Writing and reading results: TUM trajectories, CSV tables, JSON documents, SVG plots and
//! (feature `png`) their PNG renderings.

pub mod csv;
pub mod error_plot;
pub mod json;
#[cfg(feature = "png")]
pub mod png;
pub mod report;
pub mod svg;
pub mod tum;

use std::path::Path;

use crate::error::{Result, SimError};

/// Replace `path` by `text` atomically ([`slam_core::persist::write_file`]: a killed or
/// failed write leaves the old file, never a partial one), the error naming the file.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    write_bytes(path, text.as_bytes())
}

/// [`write_text`] for bytes.
pub(crate) fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    slam_core::persist::write_file(path, bytes).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Read `path` to a string, the error naming the file; a UTF-8 byte-order mark at its start
/// (editors on Windows write one) is dropped.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}
