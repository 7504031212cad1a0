//! The Freiburg "Robot Mapping" course EKF-SLAM data (C. Stachniss): `sensor_data.dat`
//! with `ODOMETRY r1 t r2` lines each followed by the `SENSOR id range bearing` lines made
//! after that motion, and `world.dat` with the true landmarks `id x y`. Simulated data with
//! known association; the robot starts at the origin.

use std::path::Path;

use nalgebra::{Matrix3, Vector2};
use slam_core::{
    Control, GroundTruth, LandmarkId, LandmarkPosition, Log, MeasurementModelKind, Metadata, MotionModelKind,
    Observation, Point2, Pose2, RangeBearing, RotTransRotOdometry, Step,
};

use crate::datasets::parse::TextFile;
use crate::error::Result;

/// Odometry noise `alpha1..alpha4` assumed for the course data (not published with it).
pub const FREIBURG_ALPHA: [f64; 4] = [0.1, 0.1, 0.1, 0.1];
/// Range and bearing noise of the course's EKF exercise, `Q = 0.01 I`.
pub const FREIBURG_SENSOR_SIGMA: (f64, f64) = (0.1, 0.1);

/// Load the course data from the folder holding `sensor_data.dat` and `world.dat`. One step
/// per `ODOMETRY` line, at t = 1, 2, ... s (the file has no times); known ids.
pub fn load_freiburg(dir: &Path) -> Result<Log> {
    let sensor = TextFile::read(&dir.join("sensor_data.dat"))?;
    let mut steps: Vec<Step> = Vec::new();
    for line in sensor.lines() {
        match line.tag() {
            "ODOMETRY" => {
                let v = line.numbers(1, 3)?;
                steps.push(Step {
                    time: (steps.len() + 1) as f64,
                    control: Some(Control::RotTransRot {
                        rot1: v[0],
                        trans: v[1],
                        rot2: v[2],
                    }),
                    observations: Vec::new(),
                });
            }
            "SENSOR" => {
                let id = line.id(1)?;
                let v = line.numbers(2, 2)?;
                let step = steps
                    .last_mut()
                    .ok_or_else(|| line.error("SENSOR line before the first ODOMETRY line"))?;
                step.observations.push(Observation {
                    z: Vector2::new(v[0], v[1]),
                    id: Some(LandmarkId(id)),
                });
            }
            other => return Err(line.error(format!("unknown record `{other}` (expected ODOMETRY or SENSOR)"))),
        }
    }
    let world = TextFile::read(&dir.join("world.dat"))?;
    let landmarks = world
        .lines()
        .map(|line| {
            let id = line.id(0)?;
            let v = line.numbers(1, 2)?;
            Ok(LandmarkPosition {
                id: LandmarkId(id),
                position: Point2::new(v[0], v[1]),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let log = Log {
        metadata: Metadata {
            name: "freiburg".into(),
            source: format!("{} (Freiburg Robot Mapping course, C. Stachniss)", dir.display()),
            extra: Default::default(),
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
        truth: Some(GroundTruth {
            poses: Vec::new(),
            landmarks,
        }),
    };
    log.validate()?;
    Ok(log)
}
