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

/// The entry points `read(path)` and `parse(text, file)` of a format module, both reading
/// with the module's `from_reader(reader, file)`; `$a_name` names the format, with its
/// article, in their docs.
macro_rules! read_and_parse {
    ($a_name:literal, $name:literal) => {
        #[doc = concat!("Read ", $a_name, " file (streamed; see [`from_reader`]).")]
        pub fn read(path: impl AsRef<std::path::Path>) -> crate::Result<super::GraphFile> {
            super::read_file(path.as_ref(), from_reader)
        }

        #[doc = concat!("Parse ", $name, " text; `file` names it in errors (see [`from_reader`]).")]
        pub fn parse(text: &str, file: &str) -> crate::Result<super::GraphFile> {
            from_reader(text.as_bytes(), file)
        }
    };
}

mod builder;
pub mod covariances;
pub mod g2o;
pub mod isam;
mod lines;
pub mod toro;
pub mod tum;

use std::fmt::Write;
use std::fs::File;
use std::io::BufReader;
use std::ops::ControlFlow;
use std::path::Path;

pub use lines::MAX_LINE_BYTES;

use nalgebra::DMatrix;
use slam_core::Pose2;

use crate::factor::{Factor, Measurement};
use crate::graph::Graph;
use crate::key::PoseKey;
use crate::noise::Information;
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
    /// Information matrices that were not positive definite and were replaced by the
    /// nearest SPD matrix ([`crate::InformationRepair::NearestSpd`]; 0 by default).
    pub repaired: usize,
    /// The input line of each factor, in the graph's order (for reports about factors:
    /// the edges GNC rejected).
    pub factor_lines: Vec<usize>,
}

/// A graph file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// g2o, 2-D or 3-D ([`g2o`]).
    G2o,
    /// TORO ([`toro`]).
    Toro,
    /// iSAM ([`isam`]).
    Isam,
}

impl std::str::FromStr for Format {
    type Err = crate::GraphError;
    fn from_str(s: &str) -> crate::Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "g2o" => Ok(Self::G2o),
            "toro" => Ok(Self::Toro),
            "isam" => Ok(Self::Isam),
            other => Err(crate::GraphError::InvalidParameter {
                name: "format".into(),
                reason: format!("`{other}` is not g2o, toro or isam"),
            }),
        }
    }
}

/// Which format a file is in, from its tags: a g2o tag (`VERTEX_SE2`, `EDGE_SE3:QUAT`,
/// ...) says g2o, `VERTEX2` says TORO, `ODOMETRY` or `LANDMARK` says iSAM; the first
/// decisive line wins. A file with only `EDGE2` lines is ambiguous (TORO and iSAM order
/// their matrix entries differently) and an error that says so. A file with no known tag
/// is g2o, so that its reader names what is wrong (empty, or which tags it has).
pub fn detect_format(path: impl AsRef<Path>) -> crate::Result<Format> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let file = File::open(path).map_err(|e| crate::GraphError::Io {
        path: name.clone(),
        reason: e.to_string(),
    })?;
    let mut edge2 = None;
    let (_, found) = lines::scan_lines(BufReader::new(file), &name, |line| {
        Ok(match line.tag() {
            "VERTEX_SE2" | "VERTEX_XY" | "EDGE_SE2" | "EDGE_SE2_XY" | "VERTEX_SE3:QUAT" | "EDGE_SE3:QUAT"
            | "VERTEX_TRACKXYZ" | "EDGE_SE3_TRACKXYZ" | "PARAMS_SE3OFFSET" | "FIX" => ControlFlow::Break(Format::G2o),
            "VERTEX2" | "VERTEX" => ControlFlow::Break(Format::Toro),
            "ODOMETRY" | "LANDMARK" => ControlFlow::Break(Format::Isam),
            "EDGE2" => {
                edge2.get_or_insert(line.number);
                ControlFlow::Continue(())
            }
            _ => ControlFlow::Continue(()),
        })
    })?;
    match (found, edge2) {
        (Some(format), _) => Ok(format),
        (None, Some(line)) => Err(crate::GraphError::Parse {
            file: name,
            line,
            kind: crate::error::ParseErrorKind::Factor(
                "EDGE2 records without VERTEX2, ODOMETRY or LANDMARK lines are TORO or iSAM: pass the format".into(),
            ),
        }),
        (None, None) => Ok(Format::G2o),
    }
}

/// Read a graph file in `format` (detected from its tags when `None`, see
/// [`detect_format`]); `options` apply to g2o files.
pub fn read_any(
    path: impl AsRef<Path>,
    format: Option<Format>,
    options: g2o::ReadOptions,
) -> crate::Result<(Format, GraphFile)> {
    let path = path.as_ref();
    let format = match format {
        Some(f) => f,
        None => detect_format(path)?,
    };
    let file = match format {
        Format::G2o => g2o::read_with(path, options)?,
        Format::Toro => toro::read(path)?,
        Format::Isam => isam::read(path)?,
    };
    Ok((format, file))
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

/// Write a whole file atomically ([`slam_core::persist::write_file`]: a temporary file in
/// the same folder, fsync, rename), so a failed or interrupted write leaves the old file
/// as it was; the error is [`crate::GraphError::Io`].
pub(crate) fn write_text(path: &Path, text: &str) -> crate::Result<()> {
    slam_core::persist::write_file(path, text.as_bytes()).map_err(|e| crate::GraphError::Io {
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

/// Append one between-factor record `tag i j dx dy dtheta e1 .. e6`: the two pose ids,
/// the measured relative pose and six matrix entries in the format's order.
pub(crate) fn write_between(
    out: &mut String,
    tag: &str,
    [from, to]: [PoseKey; 2],
    measured: &Pose2,
    entries: [f64; 6],
) {
    let [e1, e2, e3, e4, e5, e6] = entries;
    write_record(
        out,
        tag,
        &[from.0, to.0],
        &[measured.x, measured.y, measured.theta, e1, e2, e3, e4, e5, e6],
    );
}

/// The upper triangle of a square matrix, row-major.
pub(crate) fn upper_entries(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|r| (r..m.ncols()).filter_map(move |c| m.get((r, c)).copied()))
        .collect()
}

/// Append every factor of `factors` as one record: a between factor as `between_tag i j dx dy
/// dtheta` and a robot-frame landmark factor as `point_tag i j x y`, each followed by the
/// upper triangle, row-major, of the matrix `entries` takes from its information (the
/// information itself, or its square root). Any other factor is
/// [`crate::GraphError::Unrepresentable`] in `format`.
pub(crate) fn write_upper_factors(
    out: &mut String,
    factors: &[Factor],
    [between_tag, point_tag]: [&str; 2],
    entries: impl Fn(&Information) -> DMatrix<f64>,
    format: &'static str,
) -> crate::Result<()> {
    for f in factors {
        let m = upper_entries(&entries(f.information()));
        match *f.measurement() {
            Measurement::Between { from, to, measured } => {
                let mut numbers = vec![measured.x, measured.y, measured.theta];
                numbers.extend(m);
                write_record(out, between_tag, &[from.0, to.0], &numbers);
            }
            Measurement::PosePoint { pose, point, measured } => {
                let mut numbers = vec![measured.x, measured.y];
                numbers.extend(m);
                write_record(out, point_tag, &[pose.0, point.0], &numbers);
            }
            ref other => {
                return Err(crate::GraphError::Unrepresentable {
                    what: format!("{other:?}"),
                    format,
                });
            }
        }
    }
    Ok(())
}
