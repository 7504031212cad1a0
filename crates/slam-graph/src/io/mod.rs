//! Graph file formats.
//!
//! - [`g2o`]: `VERTEX_SE2`, `VERTEX_XY`, `EDGE_SE2`, `EDGE_SE2_XY`, `FIX`;
//! - [`toro`]: `VERTEX2`, `EDGE2`;
//! - [`isam`]: `ODOMETRY`/`EDGE2`, `LANDMARK` with square-root information.
//!
//! Readers report a line they cannot use as `FILE:LINE: reason` and collect unknown tags
//! as warnings in the returned [`GraphFile`]; writers print every number with Rust's
//! shortest round-trip formatting, so write-then-read reproduces the graph exactly.

pub mod g2o;
pub mod isam;
pub mod toro;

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

/// Read a whole file, mapping the OS error to [`crate::GraphError::Io`].
pub(crate) fn read_text(path: &std::path::Path) -> crate::Result<String> {
    std::fs::read_to_string(path).map_err(|e| crate::GraphError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Write a whole file, mapping the OS error to [`crate::GraphError::Io`].
pub(crate) fn write_text(path: &std::path::Path, text: &str) -> crate::Result<()> {
    std::fs::write(path, text).map_err(|e| crate::GraphError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Line-oriented tokenizer shared by the readers: numbered fields with `FILE:LINE` errors.
pub(crate) struct Line<'a> {
    pub(crate) file: &'a str,
    pub(crate) number: usize,
    pub(crate) fields: Vec<&'a str>,
}

impl Line<'_> {
    /// A parse error at this line.
    pub(crate) fn error(&self, reason: impl Into<String>) -> crate::GraphError {
        crate::GraphError::Parse {
            file: self.file.to_string(),
            line: self.number,
            reason: reason.into(),
        }
    }

    /// Require exactly `n` fields after the tag.
    pub(crate) fn expect_len(&self, n: usize) -> crate::Result<()> {
        if self.fields.len() == n + 1 {
            Ok(())
        } else {
            Err(self.error(format!(
                "{} needs {n} values, found {}",
                self.fields[0],
                self.fields.len() - 1
            )))
        }
    }

    /// Field `i` (1-based after the tag) as a finite number.
    pub(crate) fn number(&self, i: usize) -> crate::Result<f64> {
        let s = self
            .fields
            .get(i)
            .ok_or_else(|| self.error(format!("missing field {i}")))?;
        let v: f64 = s
            .parse()
            .map_err(|_| self.error(format!("field {i} `{s}` is not a number")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.error(format!("field {i} `{s}` is not finite")))
        }
    }

    /// Field `i` as a non-negative integer id.
    pub(crate) fn id(&self, i: usize) -> crate::Result<u64> {
        let s = self
            .fields
            .get(i)
            .ok_or_else(|| self.error(format!("missing field {i}")))?;
        s.parse()
            .map_err(|_| self.error(format!("field {i} `{s}` is not a vertex id")))
    }
}

/// Split text into numbered non-empty, non-comment (`#`) lines.
pub(crate) fn lines<'a>(file: &'a str, text: &'a str) -> impl Iterator<Item = Line<'a>> {
    text.lines().enumerate().filter_map(move |(i, l)| {
        let fields: Vec<&str> = l.split_whitespace().collect();
        if fields.is_empty() || fields[0].starts_with('#') {
            None
        } else {
            Some(Line {
                file,
                number: i + 1,
                fields,
            })
        }
    })
}

/// A pose from file numbers, kept bit-exact when the angle is already in (-pi, pi]
/// (so writing and reading again reproduces it), wrapped otherwise.
pub(crate) fn exact_pose(x: f64, y: f64, theta: f64) -> slam_core::Pose2 {
    if theta > -std::f64::consts::PI && theta <= std::f64::consts::PI {
        slam_core::Pose2 { x, y, theta }
    } else {
        slam_core::Pose2::new(x, y, theta)
    }
}
