//! Victoria Park, Sydney (Guivant & Nebot, IEEE T-RA 17(3), 2001), raw form: `inputs.dat`
//! (`t speed steering`, ~40 Hz wheel encoder and steering), `measurements.dat`
//! (`t range bearing diameter`, laser tree detections, bearing in [0, pi] with pi/2 forward)
//! and `gps.dat` (`t x y`, already rotated into the SLAM frame). All times share one base,
//! t = 0 at the first GPS fix.
//!
//! The vehicle model is [`AckermannMotion`] with the parameters the data README gives
//! (RFS-SLAM `fastslam_VictoriaPark.xml`): wheelbase L = 2.83 m, encoder offset H = 0.76 m;
//! the laser sits a = 3.78 m forward and b = 0.50 m left of the rear axle centre
//! ([`RangeBearing::with_offset`]), and bearings are shifted by -pi/2 so 0 is forward.
//! Association is unknown (observations carry no id). GPS fixes are the reference
//! positions, without heading, of the laser's mount ([`GPS_ANTENNA`]). The dataset's
//! readme warns that the GPS unit failed at times (jumps and gaps); isolated jumps, fixes that leave a mutually consistent pair of
//! neighbours by more than the vehicle can drive ([`gps_jumps`]), are not a reference and
//! are dropped, their count kept in the metadata (`gps_jumps_dropped`).

use std::f64::consts::FRAC_PI_2;
use std::io::BufRead;
use std::path::Path;

use nalgebra::{Matrix3, Vector2};
use slam_core::{
    AckermannMotion, Control, GroundTruth, Log, MeasurementModelKind, Metadata, MotionModelKind, Observation, Point2,
    Pose2, RangeBearing, ReferencePose, Step,
};

use crate::datasets::coverage::{Stream, coverage_warnings};
use crate::datasets::parse::{Lines, empty, open};
use crate::error::{ParseErrorKind, Result};

/// The log's start: t = 0 at the first GPS fix; encoder and laser rows may not be earlier.
const START_TIME: f64 = 0.0;
/// Wheelbase L, metres.
pub const WHEELBASE: f64 = 2.83;
/// Encoder offset H from the rear axle centre, metres.
pub const ENCODER_OFFSET: f64 = 0.76;
/// Laser position in the vehicle frame: a forward, b left, metres.
pub const LASER_OFFSET: (f64, f64) = (3.78, 0.50);
/// The point of the vehicle frame that the GPS fixes locate, metres forward and left of
/// the rear axle centre: the laser's mount. Guivant & Nebot (2001, section VI) write the
/// vehicle kinematics for that point, RFS-SLAM (`ProcessModel_Ackerman2D` with its
/// `sensorOffset_x/y`) tracks it and loads `gps.dat` as its ground truth, and the fixes
/// agree: over lever arms and clock offsets, the EKF path's aligned error against GPS is
/// least near this point and at zero clock offset (`cargo run --release --example
/// victoria_park_scoring_point`; the README gives the sweep).
pub const GPS_ANTENNA: (f64, f64) = LASER_OFFSET;
/// Speed (m/s) and steering (rad) noise assumed for the log's motion model.
pub const MOTION_SIGMA: (f64, f64) = (0.5, 0.05);
/// Range (m) and bearing (rad) noise assumed for the tree detections.
pub const SENSOR_SIGMA: (f64, f64) = (1.0, 0.02);
/// The vehicle's top speed for the GPS jump test, m/s (the run's encoder speeds stay below
/// 4 m/s).
pub const GPS_MAX_SPEED: f64 = 10.0;
/// Distance a fix may stray beyond `GPS_MAX_SPEED * dt` from its neighbours (GPS noise),
/// metres.
pub const GPS_SLACK: f64 = 3.0;

/// Load the raw Victoria Park files from `dir` (the `raw/` folder, or the dataset folder
/// holding `raw/`). Steps end at every encoder sample and every laser scan, in time order;
/// a step moves with the latest encoder reading over the time since the previous step (no
/// control before the first reading), then senses the scan at its time, if any.
pub fn load_victoria_park(dir: &Path) -> Result<Log> {
    let dir = if dir.join("raw").join("inputs.dat").exists() {
        dir.join("raw")
    } else {
        dir.to_path_buf()
    };
    victoria_park_from_readers(
        &dir,
        open(&dir.join("inputs.dat"))?,
        open(&dir.join("measurements.dat"))?,
        open(&dir.join("gps.dat"))?,
    )
}

/// Rows of `N` numbers whose first (the time) never decreases, starting from `start`
/// when given; an input without rows or a row earlier than the one before is an error at
/// its line.
fn timed_rows<const N: usize>(reader: impl BufRead, path: &Path, start: Option<f64>) -> Result<Vec<[f64; N]>> {
    let mut lines = Lines::new(reader, path);
    let mut out: Vec<[f64; N]> = Vec::new();
    let mut previous = start;
    for line in lines.by_ref() {
        let line = line?;
        let row: [f64; N] = line.numbers(0)?;
        let time = row.first().copied().unwrap_or(0.0);
        if let Some(previous) = previous
            && time < previous
        {
            return Err(line.error(ParseErrorKind::TimeOrder { time, previous }));
        }
        previous = Some(time);
        out.push(row);
    }
    if out.is_empty() {
        return Err(empty(path, lines.count_read()));
    }
    Ok(out)
}

/// The raw files from the contents of `dir/inputs.dat`, `dir/measurements.dat` and
/// `dir/gps.dat` (`dir` only names them in errors): see [`load_victoria_park`].
pub fn victoria_park_from_readers(
    dir: &Path,
    inputs: impl BufRead,
    measurements: impl BufRead,
    gps: impl BufRead,
) -> Result<Log> {
    let (inputs_path, measurements_path) = (dir.join("inputs.dat"), dir.join("measurements.dat"));
    let inputs = timed_rows::<3>(inputs, &inputs_path, Some(START_TIME))?;
    let detections = timed_rows::<4>(measurements, &measurements_path, Some(START_TIME))?;
    let gps_path = dir.join("gps.dat");
    let mut gps: Vec<ReferencePose> = timed_rows::<3>(gps, &gps_path, None)?
        .into_iter()
        .map(|[time, x, y]| ReferencePose {
            time,
            position: Point2::new(x, y),
            heading: None,
        })
        .collect();
    let time = |row: &[f64]| row.first().copied().unwrap_or(START_TIME);
    let streams = [
        Stream::spanning(&inputs_path, "encoder rows", inputs.iter().map(|r| time(r))),
        Stream::spanning(
            &measurements_path,
            "tree detections",
            detections.iter().map(|r| time(r)),
        ),
        Stream::spanning(&gps_path, "GPS fixes", gps.iter().map(|g| g.time)),
    ];
    let warnings = coverage_warnings(&streams.into_iter().flatten().collect::<Vec<_>>());
    let jumps = gps_jumps(&gps, GPS_MAX_SPEED, GPS_SLACK);
    let mut index = 0;
    gps.retain(|_| {
        index += 1;
        jumps.binary_search(&(index - 1)).is_err()
    });
    let mut extra = std::collections::BTreeMap::new();
    extra.insert("gps_fixes_read".into(), (gps.len() + jumps.len()).to_string());
    extra.insert("gps_jumps_dropped".into(), jumps.len().to_string());
    let log = Log {
        metadata: Metadata {
            name: "victoria-park".into(),
            source: format!("{} (Victoria Park, Guivant & Nebot, ACFR)", dir.display()),
            extra,
            warnings,
        },
        motion: MotionModelKind::Ackermann(AckermannMotion::new(
            WHEELBASE,
            ENCODER_OFFSET,
            MOTION_SIGMA.0,
            MOTION_SIGMA.1,
        )?),
        measurement: MeasurementModelKind::RangeBearing(RangeBearing::with_offset(
            SENSOR_SIGMA.0,
            SENSOR_SIGMA.1,
            Pose2::new(LASER_OFFSET.0, LASER_OFFSET.1, 0.0),
        )?),
        start_time: START_TIME,
        initial_pose: Pose2::identity(),
        initial_covariance: Matrix3::zeros(),
        steps: merge(&inputs, &detections),
        truth: Some(GroundTruth {
            poses: gps,
            landmarks: Vec::new(),
            reference_point: Vector2::new(GPS_ANTENNA.0, GPS_ANTENNA.1),
        }),
    };
    log.validate()?;
    Ok(log)
}

/// Indices (ascending) of isolated GPS jumps: fix `i` whose distance to each neighbour
/// exceeds `max_speed * dt + slack`, while the neighbours `i - 1` and `i + 1` are within
/// `max_speed * dt + slack` of each other, so the jump is the one fix and not a real motion
/// or a lasting offset. The first and last fixes are never flagged.
pub fn gps_jumps(fixes: &[ReferencePose], max_speed: f64, slack: f64) -> Vec<usize> {
    let reachable = |a: &ReferencePose, b: &ReferencePose| {
        (a.position - b.position).norm() <= max_speed * (b.time - a.time).abs() + slack
    };
    fixes
        .windows(3)
        .enumerate()
        .filter_map(|(i, w)| match w {
            [a, b, c] if !reachable(a, b) && !reachable(b, c) && reachable(a, c) => Some(i + 1),
            _ => None,
        })
        .collect()
}

/// Interleave encoder rows `[t, speed, steering]` and detections `[t, range, bearing, _]`
/// (each sorted by time) into move-then-sense steps.
fn merge(inputs: &[[f64; 3]], detections: &[[f64; 4]]) -> Vec<Step> {
    let mut steps = Vec::with_capacity(inputs.len() + detections.len() / 4);
    let (mut i, mut d) = (0, 0);
    let mut time = 0.0;
    let mut control: Option<(f64, f64)> = None;
    loop {
        let next = match (inputs.get(i), detections.get(d)) {
            (Some(a), Some(b)) => a[0].min(b[0]),
            (Some(a), None) => a[0],
            (None, Some(b)) => b[0],
            (None, None) => break,
        };
        let mut observations = Vec::new();
        while let Some(&[_, range, bearing, _]) = detections.get(d).filter(|r| r[0] == next) {
            observations.push(Observation {
                z: Vector2::new(range, bearing - FRAC_PI_2),
                id: None,
            });
            d += 1;
        }
        steps.push(Step {
            time: next,
            control: control.map(|(speed, steering)| Control::Ackermann {
                speed,
                steering,
                dt: next - time,
            }),
            observations,
        });
        time = next;
        while let Some(&[_, speed, steering]) = inputs.get(i).filter(|r| r[0] == next) {
            control = Some((speed, steering));
            i += 1;
        }
    }
    steps
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(points: &[(f64, f64)]) -> Vec<ReferencePose> {
        points
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| ReferencePose {
                time: i as f64,
                position: Point2::new(x, y),
                heading: None,
            })
            .collect()
    }

    #[test]
    fn only_isolated_jumps_are_flagged() {
        // 5 m/s along x with GPS noise; a 40 m spike at index 3; a lasting 40 m offset from
        // index 6 on (a real re-acquisition: kept); the first and last fixes are never flagged.
        let fixes = track(&[
            (60.0, 0.0),
            (5.0, 0.5),
            (10.0, -0.5),
            (15.0, 40.0),
            (20.0, 0.0),
            (25.0, 0.0),
            (30.0, 40.0),
            (35.0, 40.0),
            (0.0, 40.0),
        ]);
        assert_eq!(gps_jumps(&fixes, GPS_MAX_SPEED, GPS_SLACK), vec![3]);
        // Within max_speed * dt + slack nothing is a jump.
        assert!(gps_jumps(&fixes, 50.0, GPS_SLACK).is_empty());
    }
}
