//! UTIAS Multi-Robot Cooperative Localization and Mapping (MRCLAM) data, one robot of one
//! dataset (Leung, Halpern, Barfoot & Liu, *The UTIAS multi-robot cooperative localization
//! and mapping dataset*, IJRR 30(8), 2011), in its resampled 50 Hz form: `RobotN_Odometry.dat`
//! (`t v omega`), `RobotN_Groundtruth.dat` (`t x y theta`), `RobotN_Measurement.dat`
//! (`t barcode range bearing`), `Barcodes.dat` (`subject barcode`) and
//! `Landmark_Groundtruth.dat` (`subject x y sx sy`).
//!
//! The resampled files print times with 5 significant digits, so every time from 1000 s on
//! is quantized to 0.1 s; odometry and ground-truth row `k` are therefore taken at
//! `t = 0.02 k` (the data README's caveat). Measurements are attached to the nearest 50 Hz
//! step. Barcodes map to subjects; observations of subjects that are not landmarks (the other
//! robots) are dropped.
//!
//! The published measurement files hold a few barcodes that no subject carries (barcode 43,
//! twice in Robot 3's file of Dataset 1 and once in Robot 5's; most likely misread
//! barcodes). Such a measurement is skipped and counted per barcode in the log's metadata
//! (`skipped_unknown_barcodes`, `skipped_unknown_barcode_B`) and in one warning line
//! ([`slam_core::Metadata::warnings`]). A file in which more than
//! [`UTIAS_MAX_UNKNOWN_SHARE`] of the measurements have unknown barcodes is refused: it does
//! not belong to that `Barcodes.dat`.
//!
//! **Erratum: barcodes 18 and 61.** The published `Barcodes.dat` gives subject 11 barcode 18
//! and subject 17 barcode 61, but the measurements say the reverse: every back end with
//! known ids, on each of the five robots of Dataset 1 independently, maps barcode 18 within
//! 0.02-0.24 m of subject 17's surveyed position and barcode 61 within 0.02-0.18 m of subject
//! 11's, and each 6.0-6.3 m from the position the table assigns (EKF, best rigid fit of the
//! map to the survey). The loader therefore exchanges the two barcodes
//! ([`MRCLAM_BARCODE_ERRATUM`]) when `Barcodes.dat` holds the published assignment, and
//! records it in the log's metadata (`barcode_erratum`).

use std::collections::{BTreeMap, HashMap};
use std::io::BufRead;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector2};
use slam_core::{
    Control, GroundTruth, LandmarkId, LandmarkPosition, Log, MeasurementModelKind, Metadata, MotionModelKind,
    Observation, Point2, Pose2, RangeBearing, ReferencePose, Step, VelocityMotion,
};

use crate::datasets::coverage::{Stream, coverage_warnings};
use crate::datasets::parse::{Line, Lines, empty, open, rows};
use crate::error::{ParseErrorKind, Result, SimError};

/// The two barcodes of the published `Barcodes.dat` whose subjects are exchanged (module
/// documentation): `(subject, published barcode)` pairs; each subject takes the other's barcode.
pub const MRCLAM_BARCODE_ERRATUM: [(usize, usize); 2] = [(11, 18), (17, 61)];

/// Sampling period of the resampled files, seconds.
pub const UTIAS_DT: f64 = 0.02;
/// Odometry noise of the MRCLAM robots (sigma of v in m/s and of omega in rad/s; not
/// published with the data). The turn-rate sigma and [`UTIAS_TURN_VARIANCE`] were fitted on
/// robot 2 of MRCLAM 1 alone, from its commanded velocities against its ground truth: over
/// 2 s windows the RMS heading error is 0.017 rad where the robot does not turn and grows
/// with the angle turned, 0.050 / 0.098 / 0.108 rad at a mean 0.12 / 0.44 / 0.72 rad
/// (variance 2.9e-4 rad^2 plus 0.019 rad^2 per radian; robots 1 and 3-5 show the same
/// shape). The speed sigma is the assumption it was before the fit.
pub const UTIAS_MOTION_SIGMA: (f64, f64) = (0.05, 0.085);
/// Heading variance per radian turned of the MRCLAM robots, rad ([`VelocityMotion`]'s
/// `turn_variance`; fitted with [`UTIAS_MOTION_SIGMA`]).
pub const UTIAS_TURN_VARIANCE: f64 = 0.019;
/// Range (m) and bearing (rad) noise assumed for the MRCLAM cameras. Wider than their
/// robust spread against the ground truth (0.085-0.144 m and 0.006-0.018 rad on the five
/// robots, `examples/utias_sensor_noise.rs`), so that the heavy tails (misread barcodes,
/// measurements stamped 22-51 ms late in turns) stay inside the association gates; on robot
/// 2 alone it is the best of the camera noises tried with the ids withheld (README, UTIAS).
pub const UTIAS_SENSOR_SIGMA: (f64, f64) = (0.15, 0.05);
/// The largest share of a measurement file's measurements that may have barcodes missing
/// from `Barcodes.dat` (they are skipped); above it the file is an error.
pub const UTIAS_MAX_UNKNOWN_SHARE: f64 = 0.5;

/// The one warning line for the measurements skipped for unknown barcodes (`unknown` counts
/// them per barcode), or `None` when there are none.
fn skipped_warning(path: &Path, unknown: &BTreeMap<usize, usize>, first_line: usize) -> Option<String> {
    let total: usize = unknown.values().sum();
    let noun = if total == 1 { "measurement" } else { "measurements" };
    let which = match unknown.iter().collect::<Vec<_>>().as_slice() {
        [] => return None,
        [(barcode, _)] => format!("barcode {barcode}"),
        many => {
            let each: Vec<String> = many.iter().map(|(b, n)| format!("{b} ({n})")).collect();
            format!("barcodes {}", each.join(", "))
        }
    };
    Some(format!(
        "{}: skipped {total} {noun} with unknown {which} (not in Barcodes.dat; first at line {first_line})",
        path.display()
    ))
}

/// How many robots MRCLAM Dataset 1 has (`utias:robot1` ... `utias:robot5` on the CLI).
pub const UTIAS_ROBOTS: usize = 5;

/// The folder of robot `n` of MRCLAM Dataset 1, relative to the dataset folder
/// (`$SLAM_DATA_DIR`).
pub fn utias_robot_folder(n: usize) -> String {
    format!("landmark_2d/utias_mrclam/MRCLAM_Dataset1_Robot{n}")
}

/// The `RobotN` prefix of the single `RobotN_Odometry.dat` in `dir`.
fn robot_prefix(dir: &Path) -> Result<String> {
    let entries = std::fs::read_dir(dir).map_err(|source| SimError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut prefixes: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter_map(|n| n.strip_suffix("_Odometry.dat").map(str::to_string))
        .filter(|p| p.starts_with("Robot"))
        .collect();
    prefixes.sort();
    match prefixes.as_slice() {
        [one] => Ok(one.clone()),
        _ => Err(SimError::invalid(
            format!("MRCLAM folder {}", dir.display()),
            format!("expected exactly one RobotN_Odometry.dat, found {prefixes:?}"),
        )),
    }
}

/// The five MRCLAM files of one robot, as readers (see the module documentation).
#[derive(Debug)]
pub struct UtiasReaders<R> {
    /// `Barcodes.dat`: `subject barcode`.
    pub barcodes: R,
    /// `Landmark_Groundtruth.dat`: `subject x y sx sy`.
    pub landmarks: R,
    /// `RobotN_Odometry.dat`: `t v omega`.
    pub odometry: R,
    /// `RobotN_Groundtruth.dat`: `t x y theta`.
    pub groundtruth: R,
    /// `RobotN_Measurement.dat`: `t barcode range bearing`.
    pub measurements: R,
}

/// The file names of robot `robot` in `dir`, in [`UtiasReaders`] order.
fn file_names(dir: &Path, robot: &str) -> UtiasReaders<PathBuf> {
    UtiasReaders {
        barcodes: dir.join("Barcodes.dat"),
        landmarks: dir.join("Landmark_Groundtruth.dat"),
        odometry: dir.join(format!("{robot}_Odometry.dat")),
        groundtruth: dir.join(format!("{robot}_Groundtruth.dat")),
        measurements: dir.join(format!("{robot}_Measurement.dat")),
    }
}

/// Load one robot of an MRCLAM dataset from its folder.
pub fn load_utias(dir: &Path) -> Result<Log> {
    let robot = robot_prefix(dir)?;
    let names = file_names(dir, &robot);
    let readers = UtiasReaders {
        barcodes: open(&names.barcodes)?,
        landmarks: open(&names.landmarks)?,
        odometry: open(&names.odometry)?,
        groundtruth: open(&names.groundtruth)?,
        measurements: open(&names.measurements)?,
    };
    utias_from_readers(dir, &robot, readers)
}

/// Rows of a file keyed by a unique id in field `key`; a repeated id is an error at its line.
fn unique<T>(
    reader: impl BufRead,
    path: &Path,
    key: usize,
    row: impl Fn(&Line<'_>) -> Result<T>,
) -> Result<Vec<(usize, T)>> {
    let mut seen = BTreeMap::new();
    rows(reader, path, |line| {
        let id = line.id(key)?;
        if seen.insert(id, ()).is_some() {
            return Err(line.error(ParseErrorKind::DuplicateId { id }));
        }
        Ok((id, row(line)?))
    })
}

/// Rows of `N` numbers; an input without rows is an error.
fn numeric_rows<const N: usize>(reader: impl BufRead, path: &Path) -> Result<Vec<[f64; N]>> {
    let mut lines = Lines::new(reader, path);
    let out = lines.by_ref().map(|l| l?.numbers::<N>(0)).collect::<Result<Vec<_>>>()?;
    if out.is_empty() {
        return Err(empty(path, lines.count_read()));
    }
    Ok(out)
}

/// One robot of an MRCLAM dataset from the contents of its files (`dir` and `robot`, the
/// `RobotN` prefix, only name them in errors): see [`load_utias`]. A duplicate barcode or
/// landmark and a file without rows are errors at their line; a measurement of a barcode
/// missing from `Barcodes.dat` is skipped and counted (see the module documentation), unless
/// more than [`UTIAS_MAX_UNKNOWN_SHARE`] of them are, which is an error at the first.
pub fn utias_from_readers<R: BufRead>(dir: &Path, robot: &str, files: UtiasReaders<R>) -> Result<Log> {
    let names = file_names(dir, robot);
    let mut barcodes: HashMap<usize, usize> = unique(files.barcodes, &names.barcodes, 1, |l| l.id(0))?
        .into_iter()
        .collect();
    let [(subject_a, barcode_a), (subject_b, barcode_b)] = MRCLAM_BARCODE_ERRATUM;
    let erratum = barcodes.get(&barcode_a) == Some(&subject_a) && barcodes.get(&barcode_b) == Some(&subject_b);
    if erratum {
        barcodes.insert(barcode_a, subject_b);
        barcodes.insert(barcode_b, subject_a);
    }
    let landmarks = unique(files.landmarks, &names.landmarks, 0, |l| l.numbers::<4>(1))?
        .into_iter()
        .map(|(id, [x, y, _, _])| LandmarkPosition {
            id: LandmarkId(id),
            position: Point2::new(x, y),
        })
        .collect::<Vec<_>>();
    let odometry = numeric_rows::<3>(files.odometry, &names.odometry)?;
    let truth_poses: Vec<ReferencePose> = numeric_rows::<4>(files.groundtruth, &names.groundtruth)?
        .into_iter()
        .enumerate()
        .map(|(k, [_, x, y, theta])| ReferencePose {
            time: UTIAS_DT * k as f64,
            position: Point2::new(x, y),
            heading: Some(theta),
        })
        .collect();
    let first = truth_poses
        .first()
        .copied()
        .ok_or_else(|| empty(&names.groundtruth, 0))?;
    let mut steps: Vec<Step> = std::iter::once(None)
        .chain(odometry.iter().map(Some))
        .take(odometry.len())
        .enumerate()
        .map(|(k, previous)| Step {
            time: UTIAS_DT * k as f64,
            control: previous.map(|&[_, v, omega]| Control::Velocity { v, omega, dt: UTIAS_DT }),
            observations: Vec::new(),
        })
        .collect();
    let is_landmark: BTreeMap<usize, ()> = landmarks.iter().map(|l| (l.id.0, ())).collect();
    let mut dropped = 0usize;
    let mut measurements = 0usize;
    // Measurements skipped per unknown barcode, and the first one's line and barcode.
    let mut unknown: BTreeMap<usize, usize> = BTreeMap::new();
    let mut first_unknown: Option<(usize, usize)> = None;
    // Times of the landmark measurements, and how many come after the last odometry step.
    let mut measurement_times = Vec::new();
    let mut after_odometry = 0usize;
    for l in Lines::new(files.measurements, &names.measurements) {
        let l = l?;
        let [t, _, range, bearing] = l.numbers(0)?;
        let barcode = l.id(1)?;
        measurements += 1;
        let Some(&subject) = barcodes.get(&barcode) else {
            *unknown.entry(barcode).or_default() += 1;
            first_unknown.get_or_insert((l.number, barcode));
            continue;
        };
        if !is_landmark.contains_key(&subject) {
            dropped += 1;
            continue;
        }
        measurement_times.push(t);
        let k = (t / UTIAS_DT).round().max(0.0) as usize;
        match steps.get_mut(k) {
            Some(step) => step.observations.push(Observation {
                z: Vector2::new(range, bearing),
                id: Some(LandmarkId(subject)),
            }),
            None => after_odometry += 1,
        }
    }
    let skipped: usize = unknown.values().sum();
    let mut warnings = Vec::new();
    if let Some((line, barcode)) = first_unknown {
        if skipped as f64 > UTIAS_MAX_UNKNOWN_SHARE * measurements as f64 {
            return Err(SimError::Parse {
                path: names.measurements.clone(),
                line,
                kind: ParseErrorKind::UnknownBarcode {
                    barcode,
                    unknown: skipped,
                    total: measurements,
                },
            });
        }
        warnings.extend(skipped_warning(&names.measurements, &unknown, line));
    }
    let step_time = |k: usize| UTIAS_DT * k as f64;
    let streams = [
        Stream::spanning(&names.odometry, "odometry rows", (0..steps.len()).map(step_time)),
        Stream::spanning(&names.measurements, "landmark measurements", measurement_times),
        Stream::spanning(
            &names.groundtruth,
            "ground-truth poses",
            truth_poses.iter().map(|p| p.time),
        ),
    ];
    warnings.extend(coverage_warnings(&streams.into_iter().flatten().collect::<Vec<_>>()));
    if after_odometry > 0 {
        warnings.push(format!(
            "{}: {after_odometry} landmark measurements after the last odometry row (t = {:.2} s) are skipped",
            names.measurements.display(),
            step_time(steps.len().saturating_sub(1))
        ));
    }
    let mut extra = BTreeMap::new();
    extra.insert("dropped_robot_observations".into(), dropped.to_string());
    extra.insert("skipped_unknown_barcodes".into(), skipped.to_string());
    extra.insert("skipped_after_odometry".into(), after_odometry.to_string());
    if erratum {
        extra.insert(
            "barcode_erratum".into(),
            format!("barcode {barcode_a} read as subject {subject_b}, barcode {barcode_b} as subject {subject_a}"),
        );
    }
    for (barcode, count) in &unknown {
        extra.insert(format!("skipped_unknown_barcode_{barcode}"), count.to_string());
    }
    let log = Log {
        metadata: Metadata {
            name: "utias".into(),
            source: format!("{} ({robot}, UTIAS MRCLAM, Leung et al. 2011)", dir.display()),
            extra,
            warnings,
        },
        motion: MotionModelKind::Velocity(VelocityMotion::with_turn_variance(
            UTIAS_MOTION_SIGMA.0,
            UTIAS_MOTION_SIGMA.1,
            UTIAS_TURN_VARIANCE,
        )?),
        measurement: MeasurementModelKind::RangeBearing(RangeBearing::new(UTIAS_SENSOR_SIGMA.0, UTIAS_SENSOR_SIGMA.1)?),
        start_time: 0.0,
        initial_pose: Pose2::new(first.position.x, first.position.y, first.heading.unwrap_or(0.0)),
        initial_covariance: Matrix3::zeros(),
        steps,
        truth: Some(GroundTruth::new(truth_poses, landmarks)),
    };
    log.validate()?;
    Ok(log)
}
