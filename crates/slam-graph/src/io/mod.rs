//! Graph file formats.
//!
//! - [`g2o`]: `VERTEX_SE2`, `VERTEX_XY`, `EDGE_SE2`, `EDGE_SE2_XY`, `FIX`;
//! - [`toro`]: `VERTEX2`, `EDGE2`;
//! - [`isam`]: `ODOMETRY`/`EDGE2`, `LANDMARK` with square-root information.
//!
//! Readers stream their input line by line (at most [`MAX_LINE_BYTES`] per line), report a
//! line they cannot use as `FILE:LINE: reason` ([`crate::GraphError::Parse`] with a
//! [`crate::error::ParseErrorKind`]) and collect unknown tags as warnings in the returned
//! [`GraphFile`]. Each format has `read(path)`, `parse(text, file)` and
//! `from_reader(reader, file)`. Writers print every number with Rust's
//! shortest round-trip formatting, so write-then-read reproduces the graph exactly.

#![deny(clippy::indexing_slicing)]

mod builder;
pub mod g2o;
pub mod isam;
mod lines;
pub mod toro;

use std::fmt::Write;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

pub use lines::MAX_LINE_BYTES;

use crate::graph::Graph;
use crate::values::Values;

/// A graph read from a file, with its initial values and the reader's warnings
/// (unknown tags, variables initialised because the file gave no value).
#[derive(Debug, Clone, PartialEq)]
pub struct GraphFile {
    /// The factors and fixed variables.
    pub graph: Graph,
    /// Initial values (from the file's vertices, or composed where it has none).
    pub values: Values,
    /// Things the caller should know about, one message each.
    pub warnings: Vec<String>,
}

/// Open `path` and read it with `parse` (a format's `from_reader`), the OS error mapped
/// to [`crate::GraphError::Io`]. The file is streamed line by line, never held whole.
pub(crate) fn read_file(
    path: &Path,
    parse: impl FnOnce(BufReader<File>, &str) -> crate::Result<GraphFile>,
) -> crate::Result<GraphFile> {
    let name = path.display().to_string();
    let file = File::open(path).map_err(|e| crate::GraphError::Io {
        path: name.clone(),
        reason: e.to_string(),
    })?;
    parse(BufReader::new(file), &name)
}

/// Write a whole file, mapping the OS error to [`crate::GraphError::Io`].
pub(crate) fn write_text(path: &Path, text: &str) -> crate::Result<()> {
    std::fs::write(path, text).map_err(|e| crate::GraphError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Append one record line `TAG id.. number..`, numbers in Rust's shortest round-trip form.
pub(crate) fn write_record(out: &mut String, tag: &str, ids: &[u64], numbers: &[f64]) {
    out.push_str(tag);
    // `write!` into a String cannot fail.
    for id in ids {
        let _ = write!(out, " {id}");
    }
    for v in numbers {
        let _ = write!(out, " {v:?}");
    }
    out.push('\n');
}
