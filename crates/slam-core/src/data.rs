//! The data that flows between crates: controls, observations, steps, logs and estimates.
//!
//! All of it is plain data with serde (JSON) support, so a simulated or loaded [`Log`]
//! can be written once and replayed by every back end, and an [`Estimate`] can be
//! evaluated by a separate process.
//!
//! **Step convention.** A [`Step`] is "move, then sense": the control (if any) takes the
//! robot from the previous pose to the pose at `time`, and the observations are made
//! from that new pose. Observations made before any motion go in a step without control.

use std::collections::BTreeMap;

use nalgebra::{Matrix2, Matrix3, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result, ensure_finite};
use crate::measurement::{MeasurementModel, MeasurementModelKind};
use crate::motion::{MotionModel, MotionModelKind};
use crate::pose::{Point2, Pose2};

/// A control input, one variant per motion model family. The noisy components
/// ([`Control::values`]) are what a motion model's control Jacobian and control
/// covariance refer to; time steps (`dt`) are exact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Control {
    /// Robot-frame odometry increment: the pose change `(dx, dy, dtheta)` expressed in
    /// the frame of the previous pose (g2o `EDGE_SE2` odometry, Victoria Park iSAM file).
    Odometry {
        /// Forward displacement, metres.
        dx: f64,
        /// Leftward displacement, metres.
        dy: f64,
        /// Heading change, radians.
        dtheta: f64,
    },
    /// Odometry as rotate, translate, rotate (Thrun, Burgard & Fox, *Probabilistic
    /// Robotics*, 2005, section 5.4).
    RotTransRot {
        /// First rotation, radians.
        rot1: f64,
        /// Translation along the new heading, metres.
        trans: f64,
        /// Second rotation, radians.
        rot2: f64,
    },
    /// Translational and rotational velocity held for `dt` seconds.
    Velocity {
        /// Forward speed, m/s.
        v: f64,
        /// Turn rate, rad/s.
        omega: f64,
        /// Duration, s.
        dt: f64,
    },
    /// Car-like vehicle: measured wheel speed and steering angle held for `dt` seconds.
    Ackermann {
        /// Speed measured by the wheel encoder, m/s.
        speed: f64,
        /// Front-wheel steering angle, radians.
        steering: f64,
        /// Duration, s.
        dt: f64,
    },
    /// World-frame translation `(dx, dy)`; the heading does not change (the classroom
    /// Omega/Xi exercise).
    Translation {
        /// Displacement along world x, metres.
        dx: f64,
        /// Displacement along world y, metres.
        dy: f64,
    },
}

impl Control {
    /// Short name of the variant, for error messages.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Control::Odometry { .. } => "odometry",
            Control::RotTransRot { .. } => "rot_trans_rot",
            Control::Velocity { .. } => "velocity",
            Control::Ackermann { .. } => "ackermann",
            Control::Translation { .. } => "translation",
        }
    }

    /// The noisy components, in the order the control Jacobians use:
    /// `(dx, dy, dtheta)`, `(rot1, trans, rot2)`, `(v, omega)`, `(speed, steering)`, `(dx, dy)`.
    /// On the stack: a particle filter reads them for every particle at every step.
    pub fn values(&self) -> ControlValues {
        match *self {
            Control::Odometry { dx, dy, dtheta } => ControlValues::three([dx, dy, dtheta]),
            Control::RotTransRot { rot1, trans, rot2 } => ControlValues::three([rot1, trans, rot2]),
            Control::Velocity { v, omega, .. } => ControlValues::two(v, omega),
            Control::Ackermann { speed, steering, .. } => ControlValues::two(speed, steering),
            Control::Translation { dx, dy } => ControlValues::two(dx, dy),
        }
    }

    /// The same control with its noisy components replaced by `values` (same order as
    /// [`Control::values`]); `dt` is kept. Used to apply sampled control noise.
    /// Returns `None` when `values` has the wrong length.
    pub fn with_values(&self, values: &[f64]) -> Option<Control> {
        Some(match (*self, values) {
            (Control::Odometry { .. }, &[dx, dy, dtheta]) => Control::Odometry { dx, dy, dtheta },
            (Control::RotTransRot { .. }, &[rot1, trans, rot2]) => Control::RotTransRot { rot1, trans, rot2 },
            (Control::Velocity { dt, .. }, &[v, omega]) => Control::Velocity { v, omega, dt },
            (Control::Ackermann { dt, .. }, &[speed, steering]) => Control::Ackermann { speed, steering, dt },
            (Control::Translation { .. }, &[dx, dy]) => Control::Translation { dx, dy },
            _ => return None,
        })
    }

    /// True when every field, including `dt`, is finite.
    pub fn is_finite(&self) -> bool {
        let dt = match *self {
            Control::Velocity { dt, .. } | Control::Ackermann { dt, .. } => dt,
            _ => 0.0,
        };
        dt.is_finite() && self.values().iter().all(|v| v.is_finite())
    }
}

/// A landmark identifier. A typed integer, never a string.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct LandmarkId(pub usize);

impl std::fmt::Display for LandmarkId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "l{}", self.0)
    }
}

/// The noisy components of a [`Control`] ([`Control::values`]): two or three numbers, read
/// as a slice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlValues {
    values: [f64; 3],
    len: usize,
}

impl ControlValues {
    fn two(a: f64, b: f64) -> Self {
        Self {
            values: [a, b, 0.0],
            len: 2,
        }
    }
    fn three(values: [f64; 3]) -> Self {
        Self { values, len: 3 }
    }
}

impl std::ops::Deref for ControlValues {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// One measurement of one landmark (or of clutter).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The measurement, in the units of the log's measurement model
    /// (e.g. `(range, bearing)` or world-frame `(dx, dy)`).
    pub z: Vector2<f64>,
    /// The landmark this measurement is of, when known; `None` means the association is
    /// unknown and must be found by a data-association strategy.
    pub id: Option<LandmarkId>,
}

/// One time step: an optional control that moves the robot to the pose at `time`,
/// then the observations made from there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Time of the pose this step ends at, seconds.
    pub time: f64,
    /// The control applied since the previous step; `None` when the robot did not move.
    pub control: Option<Control>,
    /// Observations made at the end of the step.
    pub observations: Vec<Observation>,
}

/// A reference position of the robot: ground truth, or GPS (which has no heading).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferencePose {
    /// Time, seconds, on the log's clock.
    pub time: f64,
    /// Position, metres.
    pub position: Point2,
    /// Heading, radians, where the reference has one.
    pub heading: Option<f64>,
}

/// A landmark with its identifier and position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkPosition {
    /// Identifier, as used by the observations' ids.
    pub id: LandmarkId,
    /// Position in the world frame, metres.
    pub position: Point2,
}

/// What is known to be true, for evaluation. Poses need not be at the step times
/// (GPS is matched by time).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Reference trajectory, ordered by time.
    pub poses: Vec<ReferencePose>,
    /// True landmark positions.
    pub landmarks: Vec<LandmarkPosition>,
    /// The point of the robot frame whose positions `poses` record: the origin when the
    /// reference tracks the robot frame itself (simulation, motion capture), a lever arm
    /// where it tracks a sensor mounted elsewhere (a GPS antenna). An estimated pose `x` is
    /// compared at `x * (reference_point, 0)`.
    #[serde(default)]
    pub reference_point: Vector2<f64>,
}

impl GroundTruth {
    /// A reference of the robot frame itself (`reference_point` at the origin).
    pub fn new(poses: Vec<ReferencePose>, landmarks: Vec<LandmarkPosition>) -> Self {
        Self {
            poses,
            landmarks,
            reference_point: Vector2::zeros(),
        }
    }

    /// The pose of the reference point for the robot pose `pose`, `pose * (reference_point, 0)`,
    /// with its covariance `J P J^T` (`J` the Jacobian of the composition in `pose`), so
    /// the estimate is compared where the reference measures.
    pub fn reference_pose_of(&self, pose: &Pose2, covariance: Option<&Matrix3<f64>>) -> (Pose2, Option<Matrix3<f64>>) {
        let lever = Pose2::new(self.reference_point.x, self.reference_point.y, 0.0);
        let (at, jac, _) = pose.compose_with_jacobians(&lever);
        (at, covariance.map(|p| jac * p * jac.transpose()))
    }
}

/// Free-form description of where a log came from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Short name, e.g. `loop` or `victoria-park`.
    pub name: String,
    /// Where the data came from (scenario and seed, or dataset path and citation).
    pub source: String,
    /// Any further key-value facts (parameters, counts).
    pub extra: BTreeMap<String, String>,
    /// What a user should know about how the log was read (input that was skipped, and
    /// why), one line each; the CLI prints them as `warning: ...`. Absent from older logs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// Where and when a run starts: the first pose, its covariance (zero when the pose is
/// known exactly, the usual gauge) and its time. Every back end's `new` takes one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// The first pose.
    pub pose: Pose2,
    /// Its covariance.
    pub covariance: Matrix3<f64>,
    /// Time of the first pose, seconds.
    pub time: f64,
}

impl Start {
    /// Exactly at `pose`, at time 0.
    pub fn at(pose: Pose2) -> Self {
        Self {
            pose,
            covariance: Matrix3::zeros(),
            time: 0.0,
        }
    }

    /// Check the start every back end's `new` is given: a finite pose and time, and a
    /// finite, symmetric, positive semi-definite covariance (zero allowed: the start then
    /// defines the frame).
    pub fn validate(&self) -> Result<()> {
        ensure_finite("initial pose", self.pose.to_vector().iter())?;
        ensure_finite("start time", [self.time].iter())?;
        check_initial_covariance(&self.covariance)
    }
}

/// A complete run: the models and their noise, the start, the steps, and (optionally)
/// ground truth. Every back end consumes a `Log`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Log {
    /// Where the log came from.
    pub metadata: Metadata,
    /// The motion model that turns this log's controls into poses, with its noise.
    pub motion: MotionModelKind,
    /// The measurement model of this log's observations, with its noise.
    pub measurement: MeasurementModelKind,
    /// Time of the initial pose, seconds.
    pub start_time: f64,
    /// The initial pose (the origin of the estimate's frame).
    pub initial_pose: Pose2,
    /// Uncertainty of the initial pose; zero means it is the frame origin by definition.
    pub initial_covariance: Matrix3<f64>,
    /// The steps, in time order.
    pub steps: Vec<Step>,
    /// Ground truth, when the log has one.
    pub truth: Option<GroundTruth>,
}

/// An estimated pose with its time and (when the back end provides it) covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatedPose {
    /// Time, seconds.
    pub time: f64,
    /// The estimate.
    pub pose: Pose2,
    /// Its 3x3 covariance in `(x, y, theta)`, when available.
    pub covariance: Option<Matrix3<f64>>,
}

/// An estimated landmark.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatedLandmark {
    /// Identifier: the observation id for known association, or the back end's own index.
    pub id: LandmarkId,
    /// Estimated position.
    pub position: Point2,
    /// Its 2x2 covariance, when available.
    pub covariance: Option<Matrix2<f64>>,
}

/// What every back end returns: the path (one pose per processed step, plus the start)
/// and the map.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Name of the back end that produced it.
    pub backend: String,
    /// Estimated poses, in time order.
    pub poses: Vec<EstimatedPose>,
    /// Estimated landmarks, ordered by id.
    pub landmarks: Vec<EstimatedLandmark>,
}

impl Estimate {
    /// The most recent pose estimate, if any.
    pub fn final_pose(&self) -> Option<&EstimatedPose> {
        self.poses.last()
    }

    /// The landmark with this id, if estimated.
    pub fn landmark(&self, id: LandmarkId) -> Option<&EstimatedLandmark> {
        self.landmarks.iter().find(|l| l.id == id)
    }
}

impl Log {
    /// Where and when the log starts.
    pub fn start(&self) -> Start {
        Start {
            pose: self.initial_pose,
            covariance: self.initial_covariance,
            time: self.start_time,
        }
    }

    /// Check the whole log before a back end consumes it: model parameters, a finite start,
    /// a symmetric positive semi-definite initial covariance, and for every step a finite,
    /// non-decreasing time, a control of the kind the motion model takes, and finite
    /// measurements. The error names the step and the observation.
    pub fn validate(&self) -> Result<()> {
        self.motion.validate().map_err(|e| e.at("log motion model"))?;
        self.measurement.validate().map_err(|e| e.at("log measurement model"))?;
        self.start().validate()?;
        let mut previous = self.start_time;
        for (i, step) in self.steps.iter().enumerate() {
            step.validate_with(&self.motion, &self.measurement, previous)
                .map_err(|e| e.at(format!("step {i}")))?;
            previous = step.time;
        }
        Ok(())
    }
}

impl Step {
    /// Check this step against its models: finite time not before `previous_time`; a finite
    /// control of the motion model's kind whose motion and motion noise (from the origin) are
    /// finite, so a control like `v = 1e200` is refused here, by name, rather than turning a
    /// back end's state into infinities; finite measurements the sensor can have produced
    /// ([`MeasurementModel::check_measurement`]).
    pub fn validate_with(
        &self,
        motion: &dyn MotionModel,
        measurement: &dyn MeasurementModel,
        previous_time: f64,
    ) -> Result<()> {
        if !self.time.is_finite() || self.time < previous_time {
            return Err(CoreError::InvalidParameter {
                name: "time",
                value: self.time,
                reason: "step times must be finite and non-decreasing",
            });
        }
        if let Some(control) = &self.control {
            motion.control_covariance(control)?;
            ensure_finite(control.kind_name(), control.values().iter())?;
            if let Control::Velocity { dt, .. } | Control::Ackermann { dt, .. } = *control {
                crate::error::ensure_non_negative("dt", dt)?;
            }
            let origin = Pose2::identity();
            let moved = motion.predict(&origin, control)?;
            ensure_finite("motion of the control", moved.to_vector().iter())?;
            ensure_finite(
                "motion noise of the control",
                motion.state_noise(&origin, control)?.iter(),
            )?;
        }
        for (k, obs) in self.observations.iter().enumerate() {
            ensure_finite("measurement", obs.z.iter())
                .and_then(|()| measurement.check_measurement(&obs.z))
                .map_err(|e| e.at(format!("observation {k}")))?;
        }
        Ok(())
    }
}

/// The initial covariance may be zero (the start defines the frame) but must be finite,
/// symmetric and positive semi-definite.
fn check_initial_covariance(p: &Matrix3<f64>) -> Result<()> {
    let what = "initial pose covariance";
    ensure_finite(what, p.iter())?;
    let sym = (p - p.transpose()).abs().max();
    let scale = p.abs().max().max(1.0);
    if sym > crate::gaussian::SYMMETRY_TOLERANCE * scale {
        return Err(CoreError::NotSymmetric {
            what: what.into(),
            row: 0,
            col: 1,
            upper: p[(0, 1)],
            lower: p[(1, 0)],
        });
    }
    let min_eig = p.symmetric_eigenvalues().min();
    if min_eig < -1e-12 * scale {
        return Err(CoreError::NotPositiveDefinite {
            what: format!("{what} (eigenvalue {min_eig} < 0)"),
        });
    }
    Ok(())
}
