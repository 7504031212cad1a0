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

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector2};
use slam_core::{
    Control, GroundTruth, LandmarkId, LandmarkPosition, Log, MeasurementModelKind, Metadata, MotionModelKind,
    Observation, Point2, Pose2, RangeBearing, ReferencePose, Step, VelocityMotion,
};

use crate::datasets::parse::TextFile;
use crate::error::{Result, SimError};

/// Sampling period of the resampled files, seconds.
pub const UTIAS_DT: f64 = 0.02;
/// Odometry noise assumed for the MRCLAM robots (sigma of v in m/s and of omega in rad/s;
/// not published with the data).
pub const UTIAS_MOTION_SIGMA: (f64, f64) = (0.05, 0.2);
/// Range (m) and bearing (rad) noise assumed for the MRCLAM cameras.
pub const UTIAS_SENSOR_SIGMA: (f64, f64) = (0.15, 0.05);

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

fn file(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

/// Load one robot of an MRCLAM dataset from its folder.
pub fn load_utias(dir: &Path) -> Result<Log> {
    let robot = robot_prefix(dir)?;
    let barcodes: HashMap<usize, usize> = TextFile::read(&file(dir, "Barcodes.dat"))?
        .lines()
        .map(|l| Ok((l.id(1)?, l.id(0)?)))
        .collect::<Result<_>>()?;
    let landmarks = TextFile::read(&file(dir, "Landmark_Groundtruth.dat"))?
        .lines()
        .map(|l| {
            let id = l.id(0)?;
            let v = l.numbers(1, 4)?;
            Ok(LandmarkPosition {
                id: LandmarkId(id),
                position: Point2::new(v[0], v[1]),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let odometry = TextFile::read(&file(dir, &format!("{robot}_Odometry.dat")))?
        .lines()
        .map(|l| l.numbers(0, 3))
        .collect::<Result<Vec<_>>>()?;
    let truth_poses = TextFile::read(&file(dir, &format!("{robot}_Groundtruth.dat")))?
        .lines()
        .enumerate()
        .map(|(k, l)| {
            let v = l.numbers(0, 4)?;
            Ok(ReferencePose {
                time: UTIAS_DT * k as f64,
                position: Point2::new(v[1], v[2]),
                heading: Some(v[3]),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let first = truth_poses
        .first()
        .ok_or_else(|| SimError::invalid(format!("{robot}_Groundtruth.dat"), "has no rows"))?;
    if odometry.is_empty() {
        return Err(SimError::invalid(format!("{robot}_Odometry.dat"), "has no rows"));
    }
    let mut steps: Vec<Step> = (0..odometry.len())
        .map(|k| Step {
            time: UTIAS_DT * k as f64,
            control: k.checked_sub(1).map(|p| Control::Velocity {
                v: odometry[p][1],
                omega: odometry[p][2],
                dt: UTIAS_DT,
            }),
            observations: Vec::new(),
        })
        .collect();
    let is_landmark: BTreeMap<usize, ()> = landmarks.iter().map(|l| (l.id.0, ())).collect();
    let measurements = TextFile::read(&file(dir, &format!("{robot}_Measurement.dat")))?;
    let mut dropped = 0usize;
    for l in measurements.lines() {
        let v = l.numbers(0, 4)?;
        let barcode = l.id(1)?;
        let subject = *barcodes
            .get(&barcode)
            .ok_or_else(|| l.error(format!("barcode {barcode} is not in Barcodes.dat")))?;
        if !is_landmark.contains_key(&subject) {
            dropped += 1;
            continue;
        }
        let k = ((v[0] / UTIAS_DT).round().max(0.0) as usize).min(steps.len() - 1);
        steps[k].observations.push(Observation {
            z: Vector2::new(v[2], v[3]),
            id: Some(LandmarkId(subject)),
        });
    }
    let mut extra = BTreeMap::new();
    extra.insert("dropped_robot_observations".into(), dropped.to_string());
    let log = Log {
        metadata: Metadata {
            name: "utias".into(),
            source: format!("{} ({robot}, UTIAS MRCLAM, Leung et al. 2011)", dir.display()),
            extra,
        },
        motion: MotionModelKind::Velocity(VelocityMotion::new(UTIAS_MOTION_SIGMA.0, UTIAS_MOTION_SIGMA.1)?),
        measurement: MeasurementModelKind::RangeBearing(RangeBearing::new(UTIAS_SENSOR_SIGMA.0, UTIAS_SENSOR_SIGMA.1)?),
        start_time: 0.0,
        initial_pose: Pose2::new(first.position.x, first.position.y, first.heading.unwrap_or(0.0)),
        initial_covariance: Matrix3::zeros(),
        steps,
        truth: Some(GroundTruth {
            poses: truth_poses,
            landmarks,
        }),
    };
    log.validate()?;
    Ok(log)
}
