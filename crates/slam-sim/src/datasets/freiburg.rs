//! The Freiburg "Robot Mapping" course EKF-SLAM data (C. Stachniss): `sensor_data.dat`
//! with `ODOMETRY r1 t r2` lines each followed by the `SENSOR id range bearing` lines made
//! after that motion, and `world.dat` with the true landmarks `id x y`. Simulated data with
//! known association; the robot starts at the origin.

use std::collections::BTreeSet;
use std::io::BufRead;
use std::path::Path;

use nalgebra::{Matrix3, Vector2};
use slam_core::{
    Control, GroundTruth, LandmarkId, LandmarkPosition, Log, MeasurementModelKind, Metadata, MotionModelKind,
    Observation, Point2, Pose2, RangeBearing, RotTransRotOdometry, Step,
};

use crate::datasets::parse::{Lines, empty, open};
use crate::error::{ParseErrorKind, Result};

/// Odometry noise `alpha1..alpha4` assumed for the course data (not published with it).
pub const FREIBURG_ALPHA: [f64; 4] = [0.1, 0.1, 0.1, 0.1];
/// Range and bearing noise of the course's EKF exercise, `Q = 0.01 I`.
pub const FREIBURG_SENSOR_SIGMA: (f64, f64) = (0.1, 0.1);

/// Load the course data from the folder holding `sensor_data.dat` and `world.dat`. One step
/// per `ODOMETRY` line, at t = 1, 2, ... s (the file has no times); known ids.
pub fn load_freiburg(dir: &Path) -> Result<Log> {
    let (sensor, world) = (dir.join("sensor_data.dat"), dir.join("world.dat"));
    freiburg_from_readers(dir, open(&sensor)?, open(&world)?)
}

/// The course data from the contents of `dir/sensor_data.dat` and `dir/world.dat` (`dir`
/// only names the files in errors): see [`load_freiburg`]. A `SENSOR` line before the
/// first `ODOMETRY`, an unknown record, a duplicate landmark in `world.dat` and an input
/// without rows are errors at their line. A `SENSOR` line with a range that is not positive
/// (the course data is simulated with additive range noise, and holds one, -0.035 m) is
/// skipped and counted in the log's metadata (`skipped_nonpositive_ranges`) and in one
/// warning, since no range-bearing back end accepts it
/// ([`slam_core::MeasurementModel::check_measurement`]).
pub fn freiburg_from_readers(dir: &Path, sensor: impl BufRead, world: impl BufRead) -> Result<Log> {
    let sensor_path = dir.join("sensor_data.dat");
    let mut steps: Vec<Step> = Vec::new();
    // Skipped measurements with a range <= 0, and the line of the first.
    let mut nonpositive: (usize, Option<usize>) = (0, None);
    let mut lines = Lines::new(sensor, &sensor_path);
    for line in lines.by_ref() {
        let line = line?;
        match line.tag() {
            "ODOMETRY" => {
                let [rot1, trans, rot2] = line.numbers(1)?;
                steps.push(Step {
                    time: (steps.len() + 1) as f64,
                    control: Some(Control::RotTransRot { rot1, trans, rot2 }),
                    observations: Vec::new(),
                });
            }
            "SENSOR" => {
                let id = line.id(1)?;
                let [range, bearing] = line.numbers(2)?;
                let step = steps.last_mut().ok_or_else(|| {
                    line.error(ParseErrorKind::Unusable(
                        "SENSOR line before the first ODOMETRY line".into(),
                    ))
                })?;
                if range <= 0.0 {
                    nonpositive.0 += 1;
                    nonpositive.1.get_or_insert(line.number);
                    continue;
                }
                step.observations.push(Observation {
                    z: Vector2::new(range, bearing),
                    id: Some(LandmarkId(id)),
                });
            }
            other => {
                return Err(line.error(ParseErrorKind::UnknownRecord {
                    tag: other.to_string(),
                    expected: "ODOMETRY or SENSOR",
                }));
            }
        }
    }
    if steps.is_empty() {
        return Err(empty(&sensor_path, lines.count_read()));
    }
    let world_path = dir.join("world.dat");
    let mut seen = BTreeSet::new();
    let landmarks = Lines::new(world, &world_path)
        .map(|line| {
            let line = line?;
            let id = line.id(0)?;
            let [x, y] = line.numbers(1)?;
            if !seen.insert(id) {
                return Err(line.error(ParseErrorKind::DuplicateId { id }));
            }
            Ok(LandmarkPosition {
                id: LandmarkId(id),
                position: Point2::new(x, y),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let log = Log {
        metadata: Metadata {
            name: "freiburg".into(),
            source: format!("{} (Freiburg Robot Mapping course, C. Stachniss)", dir.display()),
            extra: [("skipped_nonpositive_ranges".to_string(), nonpositive.0.to_string())].into(),
            warnings: nonpositive
                .1
                .map(|line| {
                    let (n, noun) = (
                        nonpositive.0,
                        if nonpositive.0 == 1 {
                            "measurement"
                        } else {
                            "measurements"
                        },
                    );
                    format!(
                        "{}: skipped {n} {noun} with a range <= 0 (first at line {line})",
                        sensor_path.display()
                    )
                })
                .into_iter()
                .collect(),
        },
        motion: MotionModelKind::RotTransRot(RotTransRotOdometry::new(FREIBURG_ALPHA)?),
        measurement: MeasurementModelKind::RangeBearing(RangeBearing::new(
            FREIBURG_SENSOR_SIGMA.0,
            FREIBURG_SENSOR_SIGMA.1,
        )?),
        start_time: 0.0,
        initial_pose: Pose2::identity(),
        initial_covariance: Matrix3::zeros(),
        steps,
        truth: Some(GroundTruth::new(Vec::new(), landmarks)),
    };
    log.validate()?;
    Ok(log)
}
