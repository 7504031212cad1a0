//! Measurement models: what a sensor at a pose sees of a landmark.
//!
//! Every model predicts `z = h(x, l)` (2-vector), linearizes it (`H_x = dh/dx`, 2x3,
//! `H_l = dh/dl`, 2x2), inverts it for landmark initialization (`l = g(x, z)` with
//! `dg/dx`, `dg/dz`), and forms the innovation `z - h` with angles wrapped.
//! The EKF-SLAM use of these quantities is *Probabilistic Robotics* table 10.1
//! (lines 12-16) and the landmark initialization is Durrant-Whyte & Bailey,
//! *Simultaneous localization and mapping: part I*, IEEE RAM 2006.

use nalgebra::{Matrix2, Matrix2x3, Vector2};
use serde::{Deserialize, Serialize};

use crate::angle::wrap_angle;
use crate::error::{CoreError, Result, ensure_finite, ensure_positive};
use crate::pose::{Point2, Pose2};

/// A measurement model linearized at one pose and landmark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementLinearization {
    /// The predicted measurement `h(x, l)`.
    pub z: Vector2<f64>,
    /// `dh/dx`, 2x3.
    pub jac_pose: Matrix2x3<f64>,
    /// `dh/dl`, 2x2.
    pub jac_landmark: Matrix2<f64>,
}

/// The inverse model at one pose and measurement: where the landmark is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseMeasurement {
    /// The landmark position `g(x, z)`.
    pub landmark: Point2,
    /// `dg/dx`, 2x3.
    pub jac_pose: Matrix2x3<f64>,
    /// `dg/dz`, 2x2.
    pub jac_measurement: Matrix2<f64>,
}

/// A sensor that measures a 2-vector of a point landmark from the robot pose.
pub trait MeasurementModel: std::fmt::Debug + Send + Sync {
    /// Name of the model, for messages.
    fn name(&self) -> &'static str;

    /// Check the model's parameters.
    fn validate(&self) -> Result<()>;

    /// Prediction and Jacobians at `(pose, landmark)`. Errors on non-finite input or a
    /// degenerate geometry (e.g. a landmark at the sensor origin for range-bearing).
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> Result<MeasurementLinearization>;

    /// [`MeasurementModel::linearize`] of each of `landmarks` from one `pose`, appended to
    /// `out` in order: the results of one call each, bit for bit, for a model that shares
    /// work between them (a range-bearing sensor takes one `sin_cos` of the heading for
    /// all). A particle filter linearizes all its candidates at one pose sample.
    fn linearize_each(&self, pose: &Pose2, landmarks: &[Point2], out: &mut Vec<Result<MeasurementLinearization>>) {
        out.extend(landmarks.iter().map(|l| self.linearize(pose, l)));
    }

    /// Landmark position from a pose and a measurement, with Jacobians.
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> Result<InverseMeasurement>;

    /// The innovation `z - z_pred`, angle components wrapped to (-pi, pi].
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64>;

    /// Measurement noise covariance `Q` (2x2).
    fn noise(&self) -> Matrix2<f64>;

    /// Indices of the measurement components that are angles (wrapped in differences).
    fn angular_components(&self) -> &'static [usize];

    /// The predicted measurement `h(x, l)`.
    fn predict(&self, pose: &Pose2, landmark: &Point2) -> Result<Vector2<f64>> {
        Ok(self.linearize(pose, landmark)?.z)
    }

    /// Refuse a measurement this sensor cannot have produced (beyond being finite, which
    /// every step's validation checks): e.g. a range that is not positive. Every back end
    /// refuses a step holding one, naming it, before changing anything.
    fn check_measurement(&self, z: &Vector2<f64>) -> Result<()> {
        let _ = z;
        Ok(())
    }

    /// Range and bearing of `landmark` from the sensor at `pose`, for field-of-view tests
    /// (is it in view?), or `None` where they are undefined (the landmark at the sensor).
    /// The default measures them in the robot frame; a model whose sensor is mounted away
    /// from the robot origin overrides it with the sensor's own frame, so that every back
    /// end agrees on what is in view.
    fn range_and_bearing(&self, pose: &Pose2, landmark: &Point2) -> Option<(f64, f64)> {
        let local = pose.transform_to(landmark);
        Some((local.coords.norm(), local.y.atan2(local.x)))
    }
}

/// Negative evidence, a back end's landmark existence model (Montemerlo's FastSLAM thesis,
/// 2003, section 3.5), kept per map hypothesis (a FastSLAM particle, a hypothesis of the
/// EKF's bank): at a step whose sensor reported, a landmark inside the sensor's range and
/// field of view that is not observed loses one count and one that is observed gains one; it
/// is removed below `remove_below`. With a detection probability `P_D` the hypothesis's
/// weight also takes it (below).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExistenceModel {
    /// Where the sensor sees.
    #[serde(flatten)]
    pub view: FieldOfView,
    /// Count of a new landmark.
    pub initial: i32,
    /// Removal threshold.
    pub remove_below: i32,
    /// The probability `P_D` that the sensor reports a landmark inside its view at a step
    /// it reports. With it, at each such step a hypothesis's weight is multiplied by `P_D`
    /// for each landmark of its map it observed and by `1 - P_D` for each one in view it
    /// did not: the standard multi-target measurement model (Mahler, *Statistical
    /// Multisource-Multitarget Information Fusion*, 2007, section 12.3; in SLAM, Mullane, Vo,
    /// Adams & Vo, *A random-finite-set approach to Bayesian SLAM*, IEEE T-RO 27(2), 2011).
    /// A map that holds a landmark twice then pays `2 (1 - P_D)` per sighting against one
    /// that holds it once, and a spurious landmark in view pays `1 - P_D`. `None`: the
    /// counts alone.
    #[serde(default)]
    pub detection_probability: Option<f64>,
}

/// The part of the world a sensor sees: landmarks within `max_range` of it and within
/// `half_angle` of its axis and at least `min_range` away, measured in the sensor's own frame
/// ([`MeasurementModel::range_and_bearing`], so a sensor mounted off the robot origin is
/// judged where it is). One type for every back end's "is this landmark in view?": the
/// EKF's landmark-candidate tracking and FastSLAM's negative evidence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldOfView {
    /// Smallest range at which a landmark is seen, metres (a camera that must fit the
    /// landmark in its frame sees nothing close by; 0 for a sensor that does).
    #[serde(default)]
    pub min_range: f64,
    /// Largest range at which a landmark is seen, metres.
    pub max_range: f64,
    /// Half the field of view, radians (pi for all around).
    pub half_angle: f64,
}

impl FieldOfView {
    /// Whether `model`'s sensor at `pose` has `landmark` in view.
    pub fn contains(&self, model: &dyn MeasurementModel, pose: &Pose2, landmark: &Point2) -> bool {
        model.range_and_bearing(pose, landmark).is_some_and(|(range, bearing)| {
            (self.min_range..=self.max_range).contains(&range) && wrap_angle(bearing).abs() <= self.half_angle
        })
    }

    /// Check the parameters: a finite, positive range above a finite, non-negative
    /// smallest range, and a half-angle in `[0, pi]`.
    pub fn validate(&self) -> Result<()> {
        ensure_positive("max_range", self.max_range)?;
        if !(self.min_range >= 0.0 && self.min_range < self.max_range) {
            return Err(CoreError::InvalidParameter {
                name: "min_range",
                value: self.min_range,
                reason: "a field of view's smallest range is in [0, max_range)",
            });
        }
        if !(0.0..=std::f64::consts::PI).contains(&self.half_angle) {
            return Err(CoreError::InvalidParameter {
                name: "half_angle",
                value: self.half_angle,
                reason: "a field of view's half-angle is in [0, pi]",
            });
        }
        Ok(())
    }
}

fn ensure_inputs_finite(pose: &Pose2, second: &Vector2<f64>, what: &str) -> Result<()> {
    ensure_finite("pose", [pose.x, pose.y, pose.theta].iter())?;
    ensure_finite(what, second.iter())
}

/// Range and bearing `z = (|q|, atan2(q_y, q_x))` of the landmark in the sensor frame,
/// `q = (x * sensor_offset)^-1 l`, with independent Gaussian noise on both.
/// A sensor mounted away from the robot origin (e.g. the Victoria Park laser, 3.78 m
/// forward and 0.5 m to the side of the rear axle) is described by `sensor_offset`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeBearing {
    /// Standard deviation of the range, metres.
    pub sigma_range: f64,
    /// Standard deviation of the bearing, radians.
    pub sigma_bearing: f64,
    /// Pose of the sensor in the robot frame (identity when the sensor is at the origin).
    #[serde(default)]
    pub sensor_offset: Pose2,
}

impl RangeBearing {
    /// A sensor at the robot origin with the given noise.
    pub fn new(sigma_range: f64, sigma_bearing: f64) -> Result<Self> {
        Self::with_offset(sigma_range, sigma_bearing, Pose2::identity())
    }

    /// A sensor mounted at `sensor_offset` in the robot frame.
    pub fn with_offset(sigma_range: f64, sigma_bearing: f64, sensor_offset: Pose2) -> Result<Self> {
        let m = Self {
            sigma_range,
            sigma_bearing,
            sensor_offset,
        };
        m.validate()?;
        Ok(m)
    }
}

/// What [`RangeBearing::linearize`] needs of the pose alone: the heading's `sin_cos`
/// `(s, c)`, the lever arm `o = R(theta) (a, b)` in the world frame, and the sensor
/// heading's `sin_cos` `(sp, cp)`.
struct SensorFrame {
    lever: (f64, f64),
    heading: (f64, f64),
}

impl RangeBearing {
    /// The sensor frame of `pose`.
    #[inline(always)]
    fn sensor_frame(&self, pose: &Pose2) -> SensorFrame {
        let offset = &self.sensor_offset;
        let (s, c) = pose.theta.sin_cos();
        SensorFrame {
            lever: (c * offset.x - s * offset.y, s * offset.x + c * offset.y),
            heading: if offset.theta == 0.0 {
                (s, c)
            } else {
                (pose.theta + offset.theta).sin_cos()
            },
        }
    }

    /// [`RangeBearing::linearize`] in the sensor frame of `pose`, in closed form (see there).
    #[inline]
    fn linearize_in(&self, frame: &SensorFrame, pose: &Pose2, landmark: &Point2) -> Result<MeasurementLinearization> {
        ensure_inputs_finite(pose, &landmark.coords, "landmark")?;
        let ((ox, oy), (sp, cp)) = (frame.lever, frame.heading);
        let (dx, dy) = (landmark.x - pose.x - ox, landmark.y - pose.y - oy);
        let q = Vector2::new(cp * dx + sp * dy, -sp * dx + cp * dy);
        let r2 = q.norm_squared();
        let r = r2.sqrt();
        if r < 1e-9 {
            return Err(CoreError::Degenerate {
                what: format!(
                    "landmark ({}, {}) coincides with the range-bearing sensor; bearing undefined",
                    landmark.x, landmark.y
                ),
            });
        }
        let dz_dq = Matrix2::new(q.x / r, q.y / r, -q.y / r2, q.x / r2);
        let rt = Matrix2::new(cp, sp, -sp, cp);
        let dq_dtheta = Vector2::new(q.y, -q.x) - rt * Vector2::new(-oy, ox);
        let dq_dpose = Matrix2x3::new(-cp, -sp, dq_dtheta[0], sp, -cp, dq_dtheta[1]);
        Ok(MeasurementLinearization {
            z: Vector2::new(r, q.y.atan2(q.x)),
            jac_pose: dz_dq * dq_dpose,
            jac_landmark: dz_dq * rt,
        })
    }
}

impl MeasurementModel for RangeBearing {
    fn name(&self) -> &'static str {
        "range_bearing"
    }
    fn validate(&self) -> Result<()> {
        ensure_positive("sigma_range", self.sigma_range)?;
        ensure_positive("sigma_bearing", self.sigma_bearing)?;
        ensure_finite("sensor_offset", self.sensor_offset.to_vector().iter())
    }
    /// A range must be positive: a range-bearing sensor measures a distance, and at zero
    /// range the bearing (and the inverse model's Jacobian) is undefined. Bearings are
    /// angles and are wrapped, so none is out of range.
    /// In the sensor's frame: the measurement itself.
    fn range_and_bearing(&self, pose: &Pose2, landmark: &Point2) -> Option<(f64, f64)> {
        self.predict(pose, landmark).ok().map(|z| (z[0], z[1]))
    }
    fn check_measurement(&self, z: &Vector2<f64>) -> Result<()> {
        if z[0] > 0.0 {
            Ok(())
        } else {
            Err(CoreError::InvalidParameter {
                name: "range",
                value: z[0],
                reason: "a range-bearing measurement needs a positive range",
            })
        }
    }
    /// In closed form with one `sin_cos` of the heading (two with a rotated sensor): with
    /// `o = R(theta) (a, b)` the sensor's lever arm and `psi = theta + phi` its heading,
    /// `q = R(psi)^T (l - p - o)`, `dq/dp = -R(psi)^T`, `dq/dl = R(psi)^T` and
    /// `dq/dtheta = (q_y, -q_x) - R(psi)^T (-o_y, o_x)`; then `z = (|q|, atan2(q_y, q_x))`
    /// through `dz/dq = [q^T / r; (-q_y, q_x) / r^2]`.
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> Result<MeasurementLinearization> {
        self.linearize_in(&self.sensor_frame(pose), pose, landmark)
    }
    /// One [`SensorFrame`] for every landmark.
    fn linearize_each(&self, pose: &Pose2, landmarks: &[Point2], out: &mut Vec<Result<MeasurementLinearization>>) {
        let frame = self.sensor_frame(pose);
        out.extend(landmarks.iter().map(|l| self.linearize_in(&frame, pose, l)));
    }
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> Result<InverseMeasurement> {
        ensure_inputs_finite(pose, z, "range-bearing measurement")?;
        let (s, c) = z[1].sin_cos();
        let q = Point2::new(z[0] * c, z[0] * s);
        let dq_dz = Matrix2::new(c, -z[0] * s, s, z[0] * c);
        let (sensor, j_sensor_pose, _) = pose.compose_with_jacobians(&self.sensor_offset);
        let (l, j_l_sensor, j_l_q) = sensor.transform_from_with_jacobians(&q);
        Ok(InverseMeasurement {
            landmark: l,
            jac_pose: j_l_sensor * j_sensor_pose,
            jac_measurement: j_l_q * dq_dz,
        })
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(z[0] - z_pred[0], wrap_angle(z[1] - z_pred[1]))
    }
    fn noise(&self) -> Matrix2<f64> {
        Matrix2::new(self.sigma_range.powi(2), 0.0, 0.0, self.sigma_bearing.powi(2))
    }
    fn angular_components(&self) -> &'static [usize] {
        &[1]
    }
}

/// World-frame relative offset `z = l - t` (landmark minus robot position, not rotated
/// into the robot frame), with independent Gaussian noise on both axes: the linear
/// measurement of the classroom Omega/Xi exercise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldOffset {
    /// Standard deviation of `dx`, metres.
    pub sigma_x: f64,
    /// Standard deviation of `dy`, metres.
    pub sigma_y: f64,
}

impl WorldOffset {
    /// A sensor with the given noise.
    pub fn new(sigma_x: f64, sigma_y: f64) -> Result<Self> {
        let m = Self { sigma_x, sigma_y };
        m.validate()?;
        Ok(m)
    }
}

impl MeasurementModel for WorldOffset {
    fn name(&self) -> &'static str {
        "world_offset"
    }
    fn validate(&self) -> Result<()> {
        ensure_positive("sigma_x", self.sigma_x)?;
        ensure_positive("sigma_y", self.sigma_y)
    }
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> Result<MeasurementLinearization> {
        ensure_inputs_finite(pose, &landmark.coords, "landmark")?;
        Ok(MeasurementLinearization {
            z: landmark.coords - pose.translation(),
            jac_pose: Matrix2x3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0),
            jac_landmark: Matrix2::identity(),
        })
    }
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> Result<InverseMeasurement> {
        ensure_inputs_finite(pose, z, "world offset measurement")?;
        Ok(InverseMeasurement {
            landmark: Point2::from(pose.translation() + z),
            jac_pose: Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0),
            jac_measurement: Matrix2::identity(),
        })
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        z - z_pred
    }
    fn noise(&self) -> Matrix2<f64> {
        Matrix2::new(self.sigma_x.powi(2), 0.0, 0.0, self.sigma_y.powi(2))
    }
    fn angular_components(&self) -> &'static [usize] {
        &[]
    }
}

/// Robot-frame landmark position `z = R^T (l - t)`: the landmark in the robot's body
/// frame, with independent Gaussian noise on both axes. This is the measurement of iSAM's
/// `LANDMARK` lines and g2o's `EDGE_SE2_XY` (Kaess, Ranganathan & Dellaert, *iSAM:
/// incremental smoothing and mapping*, IEEE T-RO 24(6), 2008, section VI), e.g. the
/// Victoria Park and City Trees tree detections.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotFrameOffset {
    /// Standard deviation of the forward component, metres.
    pub sigma_x: f64,
    /// Standard deviation of the leftward component, metres.
    pub sigma_y: f64,
}

impl RobotFrameOffset {
    /// A sensor with the given noise.
    pub fn new(sigma_x: f64, sigma_y: f64) -> Result<Self> {
        let m = Self { sigma_x, sigma_y };
        m.validate()?;
        Ok(m)
    }
}

impl MeasurementModel for RobotFrameOffset {
    fn name(&self) -> &'static str {
        "robot_frame_offset"
    }
    fn validate(&self) -> Result<()> {
        ensure_positive("sigma_x", self.sigma_x)?;
        ensure_positive("sigma_y", self.sigma_y)
    }
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> Result<MeasurementLinearization> {
        ensure_inputs_finite(pose, &landmark.coords, "landmark")?;
        let (q, jac_pose, jac_landmark) = pose.transform_to_with_jacobians(landmark);
        Ok(MeasurementLinearization {
            z: q.coords,
            jac_pose,
            jac_landmark,
        })
    }
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> Result<InverseMeasurement> {
        ensure_inputs_finite(pose, z, "robot-frame offset measurement")?;
        let (landmark, jac_pose, jac_measurement) = pose.transform_from_with_jacobians(&Point2::from(*z));
        Ok(InverseMeasurement {
            landmark,
            jac_pose,
            jac_measurement,
        })
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        z - z_pred
    }
    fn noise(&self) -> Matrix2<f64> {
        Matrix2::new(self.sigma_x.powi(2), 0.0, 0.0, self.sigma_y.powi(2))
    }
    fn angular_components(&self) -> &'static [usize] {
        &[]
    }
}

/// Any of the measurement models of this crate, as serializable data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum MeasurementModelKind {
    /// See [`RangeBearing`].
    RangeBearing(RangeBearing),
    /// See [`WorldOffset`].
    WorldOffset(WorldOffset),
    /// See [`RobotFrameOffset`].
    RobotFrameOffset(RobotFrameOffset),
}

impl MeasurementModelKind {
    /// The model behind this value, as a trait object.
    pub fn as_model(&self) -> &dyn MeasurementModel {
        match self {
            MeasurementModelKind::RangeBearing(m) => m,
            MeasurementModelKind::WorldOffset(m) => m,
            MeasurementModelKind::RobotFrameOffset(m) => m,
        }
    }
}

impl MeasurementModel for MeasurementModelKind {
    fn name(&self) -> &'static str {
        self.as_model().name()
    }
    fn validate(&self) -> Result<()> {
        self.as_model().validate()
    }
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> Result<MeasurementLinearization> {
        self.as_model().linearize(pose, landmark)
    }
    fn linearize_each(&self, pose: &Pose2, landmarks: &[Point2], out: &mut Vec<Result<MeasurementLinearization>>) {
        self.as_model().linearize_each(pose, landmarks, out)
    }
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> Result<InverseMeasurement> {
        self.as_model().inverse(pose, z)
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        self.as_model().innovation(z, z_pred)
    }
    fn noise(&self) -> Matrix2<f64> {
        self.as_model().noise()
    }
    fn angular_components(&self) -> &'static [usize] {
        self.as_model().angular_components()
    }
    fn check_measurement(&self, z: &Vector2<f64>) -> Result<()> {
        self.as_model().check_measurement(z)
    }
    fn range_and_bearing(&self, pose: &Pose2, landmark: &Point2) -> Option<(f64, f64)> {
        self.as_model().range_and_bearing(pose, landmark)
    }
}

#[cfg(test)]
mod tests;
