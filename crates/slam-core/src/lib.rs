//! # slam-core
//!
//! The foundation every SLAM back end of this workspace builds on:
//!
//! - [`pose`]: SE(2) poses ([`Pose2`]) and points ([`Point2`]) with compose, inverse,
//!   between, point transforms and exp/log, each with analytic Jacobians;
//! - [`pose3`]: SE(3) poses ([`Pose3`]) and points ([`Point3`]), SO(3) exp/log and Jacobians;
//!   Jacobians with respect to right perturbations `X * Exp(d)`, tangent order `(rho, phi)`;
//! - [`angle`]: wrapping to (-pi, pi];
//! - [`gaussian`]: [`Gaussian`] with checked (symmetric positive definite) covariance;
//! - [`motion`]: the [`MotionModel`] trait and five models (odometry increment,
//!   rot-trans-rot odometry, velocity, Ackermann, world translation);
//! - [`control_noise`]: one control's noise [`ControlNoise`], factored once per step for
//!   sampling and propagating many particles;
//! - [`measurement`]: the [`MeasurementModel`] trait and three models (range-bearing,
//!   world-frame offset, robot-frame offset);
//! - [`data`]: the types that flow between crates ([`Control`], [`Observation`], [`Step`],
//!   [`Log`], [`Estimate`]), all serde;
//! - [`online`]: the [`OnlineSlam`] trait every online back end implements, and
//!   [`Checkpoint`] for the ones that save and resume their state;
//! - [`persist`]: versioned state files ([`persist::StateFile`]) and atomic file replacement;
//! - [`datasets`]: where the public benchmark files are (`$SLAM_DATA_DIR`);
//! - [`fingerprint`]: FNV-1a hashes of files and of a [`Log`]'s content ([`Log::fingerprint`]);
//! - [`numdiff`]: the central-difference Jacobian checker used by every test.
//!
//! Angles are radians, wrapped to (-pi, pi]; covariances are symmetric positive definite;
//! Jacobians are with respect to the vector coordinates `(x, y, theta)`.

pub mod angle;
pub mod control_noise;
pub mod data;
pub mod datasets;
pub mod error;
pub mod fingerprint;
pub mod gaussian;
pub mod landmark;
pub mod measurement;
pub mod motion;
pub mod numdiff;
pub mod online;
pub mod persist;
pub mod pose;
pub mod pose3;
pub mod seeding;

pub use angle::wrap_angle;
pub use control_noise::ControlNoise;
pub use data::{
    Control, ControlValues, Estimate, EstimatedLandmark, EstimatedPose, GroundTruth, LandmarkId, LandmarkPosition, Log,
    Metadata, Observation, ReferencePose, Start, Step,
};
pub use error::{CoreError, Result};
pub use gaussian::{Gaussian, symmetrize};
pub use landmark::{LandmarkGaussian, LandmarkInnovation};
pub use measurement::{
    ExistenceModel, FieldOfView, InverseMeasurement, MeasurementLinearization, MeasurementModel, MeasurementModelKind,
    RangeBearing, RobotFrameOffset, WorldOffset,
};
pub use motion::{
    AckermannMotion, MotionLinearization, MotionModel, MotionModelKind, OdometryIncrement, RotTransRotOdometry,
    VelocityMotion, WorldTranslation,
};
pub use online::{
    BoxError, Checkpoint, Decision, DynCheckpoint, DynOnlineSlam, LandmarkKey, OnlineSlam, run_log, run_log_from,
    run_log_with,
};
pub use pose::{Point2, Pose2};
pub use pose3::{Point3, Pose3};
