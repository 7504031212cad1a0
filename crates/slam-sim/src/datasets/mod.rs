//! Public datasets loaded into [`Log`]s. Each loader takes the dataset's folder (and has a
//! `*_from_readers` form taking the files' contents); [`Dataset`] parses the CLI's
//! `KIND[:PATH]` (and `utias:robotN`, robot N of the shared MRCLAM Dataset 1) and finds the
//! default folder under `$SLAM_DATA_DIR`. Files are streamed
//! line by line, at most [`MAX_LINE_BYTES`] per line; a line that cannot be used is a
//! [`crate::SimError::Parse`] `FILE:LINE: reason` with a [`crate::error::ParseErrorKind`].

#![deny(clippy::indexing_slicing)]

pub mod coverage;
pub mod csv_pair;
pub mod freiburg;
pub mod isam;
pub mod log_json;
pub(crate) mod parse;
pub mod utias;
pub mod victoria_park;

use std::path::{Path, PathBuf};
use std::str::FromStr;

use slam_core::Log;

use crate::error::{Result, SimError};

pub use coverage::{Stream, coverage_warnings};
pub use csv_pair::{CsvPair, ModelSpec, csv_pair_from_readers, load_csv_pair, write_csv_pair};
pub use freiburg::{freiburg_from_readers, load_freiburg};
pub use isam::{IsamGraph, isam_from_reader, load_isam, parse_isam};
pub use log_json::{LOG_FORMAT_VERSION, log_from_json_reader, log_to_json, read_log_json, write_log_json};
pub use parse::MAX_LINE_BYTES;
pub use utias::{UTIAS_DT, UTIAS_ROBOTS, UtiasReaders, load_utias, utias_from_readers, utias_robot_folder};
pub use victoria_park::{gps_jumps, load_victoria_park, victoria_park_from_readers};

/// The kinds of dataset the loaders read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatasetKind {
    /// Victoria Park raw encoder, laser and GPS files ([`load_victoria_park`]).
    VictoriaPark,
    /// Victoria Park in iSAM format, `victoriaPark.txt` ([`load_isam`]).
    VictoriaParkIsam,
    /// One robot of a UTIAS MRCLAM dataset ([`load_utias`]).
    Utias,
    /// The Freiburg course EKF-SLAM data ([`load_freiburg`]).
    Freiburg,
    /// City Trees 10000 in iSAM format with its noise-free copy as ground truth.
    CityTrees,
}

impl DatasetKind {
    /// Every kind with its CLI name.
    pub const ALL: [(&'static str, DatasetKind); 5] = [
        ("victoria-park", DatasetKind::VictoriaPark),
        ("victoria-park-isam", DatasetKind::VictoriaParkIsam),
        ("utias", DatasetKind::Utias),
        ("freiburg", DatasetKind::Freiburg),
        ("city-trees", DatasetKind::CityTrees),
    ];

    /// The CLI name.
    pub fn name(&self) -> &'static str {
        DatasetKind::ALL.iter().find(|(_, k)| k == self).map_or("?", |(n, _)| n)
    }

    /// The default folder, relative to the dataset folder (`$SLAM_DATA_DIR`).
    pub fn default_folder(&self) -> &'static str {
        match self {
            DatasetKind::VictoriaPark | DatasetKind::VictoriaParkIsam => "landmark_2d/victoria_park",
            // Keep in step with `utias_robot_folder(1)` (tested).
            DatasetKind::Utias => "landmark_2d/utias_mrclam/MRCLAM_Dataset1_Robot1",
            DatasetKind::Freiburg => "landmark_2d/freiburg_course",
            DatasetKind::CityTrees => "landmark_2d/city_trees",
        }
    }

    /// Load this kind of dataset from `dir`.
    pub fn load(&self, dir: &Path) -> Result<Log> {
        match self {
            DatasetKind::VictoriaPark => load_victoria_park(dir),
            DatasetKind::VictoriaParkIsam => load_isam(&dir.join("victoriaPark.txt"), None, self.name()),
            DatasetKind::Utias => load_utias(dir),
            DatasetKind::Freiburg => load_freiburg(dir),
            DatasetKind::CityTrees => load_isam(
                &dir.join("cityTrees10000.txt"),
                Some(&dir.join("cityTrees10000_groundtruth.txt")),
                self.name(),
            ),
        }
    }
}

/// A dataset to load: `KIND[:PATH]`, PATH defaulting to the kind's folder under the dataset
/// folder; for `utias`, PATH may instead be `robotN` (any case), robot N of the shared MRCLAM
/// Dataset 1 (a folder of that name is `./robotN`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dataset {
    /// What to load.
    pub kind: DatasetKind,
    /// The folder given on the command line, if any.
    pub path: Option<PathBuf>,
    /// For `utias:robotN`: N, the robot of the shared dataset (1 to [`UTIAS_ROBOTS`]).
    pub robot: Option<usize>,
}

/// N of a `robotN` selector (`robot`, any case, then digits), or `None` when `spec` is not
/// one; an N that is not a robot of the dataset is an error.
fn robot_selector(spec: &str) -> Option<Result<usize>> {
    let digits = spec
        .get(..5)
        .filter(|p| p.eq_ignore_ascii_case("robot"))
        .and(spec.get(5..))
        .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))?;
    let n = digits.parse::<usize>().ok().filter(|n| (1..=UTIAS_ROBOTS).contains(n));
    Some(n.ok_or_else(|| {
        SimError::invalid(
            "dataset utias",
            format!("`{spec}`: MRCLAM Dataset 1 has robots 1 to {UTIAS_ROBOTS} (robot1 ... robot{UTIAS_ROBOTS})"),
        )
    }))
}

impl FromStr for Dataset {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self> {
        let (name, path) = match s.split_once(':') {
            Some((n, p)) => (n, Some(PathBuf::from(p))),
            None => (s, None),
        };
        let kind = DatasetKind::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, k)| *k)
            .ok_or_else(|| {
                let names: Vec<&str> = DatasetKind::ALL.iter().map(|(n, _)| *n).collect();
                SimError::unknown("dataset kind", name, &names)
            })?;
        if kind == DatasetKind::Utias {
            if let Some(n) = path.as_deref().and_then(|p| p.to_str()).and_then(robot_selector) {
                return Ok(Dataset {
                    kind,
                    path: None,
                    robot: Some(n?),
                });
            }
        }
        Ok(Dataset {
            kind,
            path,
            robot: None,
        })
    }
}

impl Dataset {
    /// The folder to read: the given PATH, or the default under the dataset folder (an error
    /// saying which variable to set when it is absent).
    pub fn folder(&self) -> Result<PathBuf> {
        let relative = match (&self.path, self.robot) {
            (Some(p), _) => return Ok(p.clone()),
            (None, Some(n)) => utias_robot_folder(n),
            (None, None) => self.kind.default_folder().to_string(),
        };
        slam_core::datasets::dataset_path(&relative)
            .map_err(|reason| SimError::invalid(format!("dataset {}", self.kind.name()), reason))
    }

    /// Load the dataset.
    pub fn load(&self) -> Result<Log> {
        self.kind.load(&self.folder()?)
    }
}
