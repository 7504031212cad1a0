//! Motion models: how a control moves a pose, with Jacobians and noise.
//!
//! Every model predicts `x' = g(x, u)` and linearizes it: `G = dg/dx` (3x3) and
//! `V = dg/du` (3 x k, k = [`MotionModel::control_dim`]). The control noise `M` (k x k,
//! in control space) maps to state space as `R = V M V^T` (Thrun, Burgard & Fox,
//! *Probabilistic Robotics*, 2005, table 7.1 line 6 and table 10.1 line 6).
//! Jacobians follow the additive `(x, y, theta)` convention of [`crate::pose`].

use nalgebra::{DMatrix, Matrix3, Matrix3x2, Matrix3xX, Vector3};
use serde::{Deserialize, Serialize};

use crate::data::Control;
use crate::error::{CoreError, Result, ensure_finite, ensure_non_negative, ensure_positive};
use crate::gaussian::check_covariance_fixed;
use crate::pose::Pose2;

/// A motion model linearized at one pose and control.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionLinearization {
    /// The predicted pose `g(x, u)`.
    pub pose: Pose2,
    /// `dg/dx`, 3x3.
    pub jac_pose: Matrix3<f64>,
    /// `dg/du` with respect to the noisy control components ([`Control::values`]), 3 x k.
    pub jac_control: Matrix3xX<f64>,
}

/// How a control moves the robot. Implementations are plain parameter structs, so a
/// `Log` can carry its model; see [`MotionModelKind`].
pub trait MotionModel: std::fmt::Debug + Send + Sync {
    /// Name of the model, for messages.
    fn name(&self) -> &'static str;

    /// Number of noisy control components `k`.
    fn control_dim(&self) -> usize;

    /// Check the model's parameters (finite, non-negative noise, valid geometry).
    fn validate(&self) -> Result<()>;

    /// Predicted pose and Jacobians at `(pose, control)`. Errors on a control of another
    /// kind, a non-finite control, or a degenerate configuration.
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization>;

    /// Control-space noise covariance `M` (k x k) for this control.
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>>;

    /// The predicted pose `g(x, u)` without noise.
    fn predict(&self, pose: &Pose2, control: &Control) -> Result<Pose2> {
        Ok(self.linearize(pose, control)?.pose)
    }

    /// The pose Jacobian `dg/dx` of `lin` (linearized at the current estimate) evaluated
    /// instead with first estimates: the pose `prior` predicted for the start of this motion,
    /// before the update that corrected it (Huang, Mourikis & Roumeliotis, *A First-Estimates
    /// Jacobian EKF for improving SLAM consistency*, ISER 2008). Linearizing every step at
    /// the same estimate keeps the filter's unobservable directions (global translation and
    /// rotation) unobservable, which the standard EKF loses and turns into overconfidence.
    /// A model whose Jacobian does not depend on the pose (a world-frame translation)
    /// returns `lin.jac_pose`.
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64>;

    /// State-space process noise `R = V M V^T` (3x3) at `(pose, control)`.
    fn state_noise(&self, pose: &Pose2, control: &Control) -> Result<Matrix3<f64>> {
        let lin = self.linearize(pose, control)?;
        let m = self.control_covariance(control)?;
        let r = &lin.jac_control * m * lin.jac_control.transpose();
        let r = crate::gaussian::symmetrize(&r);
        Ok(Matrix3::from_fn(|i, j| r[(i, j)]))
    }
}

/// [`MotionModel::first_estimates_pose_jacobian`] of a motion `x' = x * delta(u)` that
/// composes a robot-frame increment: `dg/dx = [I, J (p' - p); 0, 1]` with `J` the 90-degree
/// rotation, evaluated with `p` the prior pose instead of the corrected one (Huang et al.
/// 2008, the propagation Jacobian of the FEJ-EKF).
fn composed_first_estimates(lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
    let mut g = lin.jac_pose;
    g[(0, 2)] = -(lin.pose.y - prior.y);
    g[(1, 2)] = lin.pose.x - prior.x;
    g
}

fn mismatch(model: &'static str, control: &Control) -> CoreError {
    CoreError::ControlMismatch {
        model,
        control: control.kind_name(),
    }
}

fn ensure_control_finite(control: &Control) -> Result<()> {
    ensure_finite(control.kind_name(), control.values().iter())?;
    if let Control::Velocity { dt, .. } | Control::Ackermann { dt, .. } = *control {
        ensure_non_negative("dt", dt)?;
    }
    Ok(())
}

fn diagonal(values: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(values))
}

/// `pose * exp(xi)` with Jacobians with respect to `pose` and `xi`: the arc a vehicle
/// drives at constant speed and turn rate (Solà et al. 2018, example 10.6).
fn arc(pose: &Pose2, xi: &Vector3<f64>) -> (Pose2, Matrix3<f64>, Matrix3<f64>) {
    let (delta, j_exp) = Pose2::exp_with_jacobian(xi);
    let (out, j_a, j_b) = pose.compose_with_jacobians(&delta);
    (out, j_a, j_b * j_exp)
}

/// Robot-frame odometry increment with additive noise: `x' = x * (dx, dy, dtheta)`,
/// the increment carrying zero-mean Gaussian noise with covariance `covariance`
/// (the model of g2o `EDGE_SE2` odometry and of iSAM's `ODOMETRY` lines).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometryIncrement {
    /// Covariance of `(dx, dy, dtheta)` in the robot frame.
    pub covariance: Matrix3<f64>,
}

impl OdometryIncrement {
    /// A model with diagonal noise of standard deviations `(sigma_x, sigma_y, sigma_theta)`.
    pub fn new(sigma_x: f64, sigma_y: f64, sigma_theta: f64) -> Result<Self> {
        let m = Self {
            covariance: Matrix3::from_diagonal(&Vector3::new(
                sigma_x * sigma_x,
                sigma_y * sigma_y,
                sigma_theta * sigma_theta,
            )),
        };
        m.validate()?;
        Ok(m)
    }
}

impl MotionModel for OdometryIncrement {
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        composed_first_estimates(lin, prior)
    }
    fn name(&self) -> &'static str {
        "odometry_increment"
    }
    fn control_dim(&self) -> usize {
        3
    }
    fn validate(&self) -> Result<()> {
        check_covariance_fixed("odometry increment noise covariance", &self.covariance)
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization> {
        let Control::Odometry { dx, dy, dtheta } = *control else {
            return Err(mismatch(self.name(), control));
        };
        ensure_control_finite(control)?;
        let (out, j_a, j_b) = pose.compose_with_jacobians(&Pose2::new(dx, dy, dtheta));
        Ok(MotionLinearization {
            pose: out,
            jac_pose: j_a,
            jac_control: Matrix3xX::from_column_slice(j_b.as_slice()),
        })
    }
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>> {
        match control {
            Control::Odometry { .. } => Ok(DMatrix::from_column_slice(3, 3, self.covariance.as_slice())),
            _ => Err(mismatch(self.name(), control)),
        }
    }
}

/// Odometry as (rot1, trans, rot2) with the noise of *Probabilistic Robotics* table 5.6:
/// `var(rot1) = a1 rot1^2 + a2 trans^2`, `var(trans) = a3 trans^2 + a4 (rot1^2 + rot2^2)`,
/// `var(rot2) = a1 rot2^2 + a2 trans^2`. Motion: `x' = x + trans cos(theta + rot1)`,
/// `y' = y + trans sin(theta + rot1)`, `theta' = theta + rot1 + rot2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotTransRotOdometry {
    /// The four noise parameters `(alpha1, alpha2, alpha3, alpha4)`.
    pub alpha: [f64; 4],
}

impl RotTransRotOdometry {
    /// A model with noise parameters `alpha1..alpha4` (each >= 0).
    pub fn new(alpha: [f64; 4]) -> Result<Self> {
        let m = Self { alpha };
        m.validate()?;
        Ok(m)
    }
}

impl MotionModel for RotTransRotOdometry {
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        composed_first_estimates(lin, prior)
    }
    fn name(&self) -> &'static str {
        "rot_trans_rot_odometry"
    }
    fn control_dim(&self) -> usize {
        3
    }
    fn validate(&self) -> Result<()> {
        const NAMES: [&str; 4] = ["alpha1", "alpha2", "alpha3", "alpha4"];
        for (name, &a) in NAMES.iter().zip(&self.alpha) {
            ensure_non_negative(name, a)?;
        }
        Ok(())
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization> {
        let Control::RotTransRot { rot1, trans, rot2 } = *control else {
            return Err(mismatch(self.name(), control));
        };
        ensure_control_finite(control)?;
        let (s, c) = (pose.theta + rot1).sin_cos();
        let out = Pose2::new(pose.x + trans * c, pose.y + trans * s, pose.theta + rot1 + rot2);
        let jac_pose = Matrix3::new(1.0, 0.0, -trans * s, 0.0, 1.0, trans * c, 0.0, 0.0, 1.0);
        let jac_control = Matrix3xX::from_row_slice(&[-trans * s, c, 0.0, trans * c, s, 0.0, 1.0, 0.0, 1.0]);
        Ok(MotionLinearization {
            pose: out,
            jac_pose,
            jac_control,
        })
    }
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>> {
        let Control::RotTransRot { rot1, trans, rot2 } = *control else {
            return Err(mismatch(self.name(), control));
        };
        let [a1, a2, a3, a4] = self.alpha;
        let (r1, t, r2) = (rot1 * rot1, trans * trans, rot2 * rot2);
        Ok(diagonal(&[a1 * r1 + a2 * t, a3 * t + a4 * (r1 + r2), a1 * r2 + a2 * t]))
    }
}

/// Velocity motion model: speed `v` and turn rate `omega` held for `dt`, driven exactly
/// along the arc `x' = x * exp(v dt, 0, omega dt)` (*Probabilistic Robotics* eq. 5.9),
/// which stays exact as `omega -> 0` (the series of [`Pose2::exp`]). Noise: independent
/// Gaussian on `v` and `omega`, the turn rate's growing with the turn: `var(omega) =
/// sigma_omega^2 + turn_variance |omega| / dt`, so that the heading error of a motion has
/// the variance `sigma_omega^2 dt^2 + turn_variance |omega dt|`, a random walk in the angle
/// turned as well as in time (wheel slip while turning; *Probabilistic Robotics* section
/// 5.3.1 lets the turn-rate variance grow with `omega^2`; a variance linear in the angle
/// turned is what keeps the heading error of a turn independent of how finely it is
/// sampled).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VelocityMotion {
    /// Standard deviation of the speed, m/s.
    pub sigma_v: f64,
    /// Standard deviation of the turn rate, rad/s.
    pub sigma_omega: f64,
    /// Variance of the heading per radian turned, rad (0: none).
    #[serde(default)]
    pub turn_variance: f64,
}

impl VelocityMotion {
    /// A model with the given control noise standard deviations (no turn noise).
    pub fn new(sigma_v: f64, sigma_omega: f64) -> Result<Self> {
        Self::with_turn_variance(sigma_v, sigma_omega, 0.0)
    }

    /// A model with the given control noise standard deviations and heading variance per
    /// radian turned.
    pub fn with_turn_variance(sigma_v: f64, sigma_omega: f64, turn_variance: f64) -> Result<Self> {
        let m = Self {
            sigma_v,
            sigma_omega,
            turn_variance,
        };
        m.validate()?;
        Ok(m)
    }

    /// The twist `(v dt, 0, omega dt)` the robot drives along and `dt`, after checking the
    /// control.
    fn increment(&self, control: &Control) -> Result<(Vector3<f64>, f64)> {
        let Control::Velocity { v, omega, dt } = *control else {
            return Err(mismatch(self.name(), control));
        };
        ensure_control_finite(control)?;
        Ok((Vector3::new(v * dt, 0.0, omega * dt), dt))
    }
}

impl MotionModel for VelocityMotion {
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        composed_first_estimates(lin, prior)
    }
    fn name(&self) -> &'static str {
        "velocity"
    }
    fn control_dim(&self) -> usize {
        2
    }
    fn validate(&self) -> Result<()> {
        ensure_non_negative("sigma_v", self.sigma_v)?;
        ensure_non_negative("sigma_omega", self.sigma_omega)?;
        ensure_non_negative("turn_variance", self.turn_variance)
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization> {
        let (xi, dt) = self.increment(control)?;
        let (out, jac_pose, j_xi) = arc(pose, &xi);
        let dxi_du = Matrix3x2::new(dt, 0.0, 0.0, 0.0, 0.0, dt);
        let j_u = j_xi * dxi_du;
        Ok(MotionLinearization {
            pose: out,
            jac_pose,
            jac_control: Matrix3xX::from_column_slice(j_u.as_slice()),
        })
    }
    /// The arc alone, without the Jacobians: what a particle filter does with every
    /// particle's sampled control (the same arithmetic as the pose of [`Self::linearize`]).
    fn predict(&self, pose: &Pose2, control: &Control) -> Result<Pose2> {
        Ok(pose.compose(&Pose2::exp(&self.increment(control)?.0)))
    }
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>> {
        match control {
            &Control::Velocity { omega, dt, .. } => {
                let turn = if dt > 0.0 {
                    self.turn_variance * omega.abs() / dt
                } else {
                    0.0
                };
                Ok(diagonal(&[self.sigma_v.powi(2), self.sigma_omega.powi(2) + turn]))
            }
            _ => Err(mismatch(self.name(), control)),
        }
    }
}

/// Car-like (Ackermann / bicycle) vehicle driven by encoder speed and steering angle,
/// the Victoria Park vehicle model of Guivant & Nebot, *Optimization of the simultaneous
/// localization and map-building algorithm for real-time implementation*, IEEE T-RA 17(3),
/// 2001, section VI: the encoder sits `encoder_offset` (H) to the side of the rear axle
/// centre, so the centre speed is `v_c = speed / (1 - tan(steering) H / L)`, and the
/// vehicle turns at `omega = v_c tan(steering) / L` with wheelbase L. The pose is that of
/// the rear axle centre; it moves exactly along the arc `x * exp(v_c dt, 0, omega dt)`.
/// (A sensor mounted elsewhere is a measurement-model offset, see
/// [`crate::measurement::RangeBearing::sensor_offset`].)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AckermannMotion {
    /// Distance between the rear and front axles, metres (Victoria Park: 2.83).
    pub wheelbase: f64,
    /// Lateral distance from the rear axle centre to the encoder wheel, metres (Victoria Park: 0.76).
    pub encoder_offset: f64,
    /// Standard deviation of the measured speed, m/s.
    pub sigma_speed: f64,
    /// Standard deviation of the steering angle, rad.
    pub sigma_steering: f64,
}

impl AckermannMotion {
    /// A model with the given geometry and noise.
    pub fn new(wheelbase: f64, encoder_offset: f64, sigma_speed: f64, sigma_steering: f64) -> Result<Self> {
        let m = Self {
            wheelbase,
            encoder_offset,
            sigma_speed,
            sigma_steering,
        };
        m.validate()?;
        Ok(m)
    }
}

impl MotionModel for AckermannMotion {
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        composed_first_estimates(lin, prior)
    }
    fn name(&self) -> &'static str {
        "ackermann"
    }
    fn control_dim(&self) -> usize {
        2
    }
    fn validate(&self) -> Result<()> {
        ensure_positive("wheelbase", self.wheelbase)?;
        ensure_finite("encoder_offset", [self.encoder_offset].iter())?;
        ensure_non_negative("sigma_speed", self.sigma_speed)?;
        ensure_non_negative("sigma_steering", self.sigma_steering)
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization> {
        let Control::Ackermann { speed, steering, dt } = *control else {
            return Err(mismatch(self.name(), control));
        };
        ensure_control_finite(control)?;
        let (l, h) = (self.wheelbase, self.encoder_offset);
        let tan = steering.tan();
        let sec2 = 1.0 + tan * tan;
        let denom = 1.0 - tan * h / l;
        if denom.abs() < 1e-9 || !tan.is_finite() {
            return Err(CoreError::Degenerate {
                what: format!("Ackermann steering angle {steering} rad makes 1 - tan(steering) H / L vanish"),
            });
        }
        let vc = speed / denom;
        let omega = vc * tan / l;
        let dvc_ds = 1.0 / denom;
        let dvc_da = speed * (h / l) * sec2 / (denom * denom);
        let dw_ds = dvc_ds * tan / l;
        let dw_da = (dvc_da * tan + vc * sec2) / l;
        let (out, jac_pose, j_xi) = arc(pose, &Vector3::new(vc * dt, 0.0, omega * dt));
        let dxi_du = Matrix3x2::new(dt * dvc_ds, dt * dvc_da, 0.0, 0.0, dt * dw_ds, dt * dw_da);
        let j_u = j_xi * dxi_du;
        Ok(MotionLinearization {
            pose: out,
            jac_pose,
            jac_control: Matrix3xX::from_column_slice(j_u.as_slice()),
        })
    }
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>> {
        match control {
            Control::Ackermann { .. } => Ok(diagonal(&[self.sigma_speed.powi(2), self.sigma_steering.powi(2)])),
            _ => Err(mismatch(self.name(), control)),
        }
    }
}

/// World-frame translation: `(x, y) += (dx, dy)`, heading unchanged, with independent
/// Gaussian noise on `dx` and `dy` (the linear motion of the classroom Omega/Xi graph-SLAM
/// exercise, where the robot state is its position only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldTranslation {
    /// Standard deviation of `dx`, metres.
    pub sigma_x: f64,
    /// Standard deviation of `dy`, metres.
    pub sigma_y: f64,
}

impl WorldTranslation {
    /// A model with the given noise standard deviations.
    pub fn new(sigma_x: f64, sigma_y: f64) -> Result<Self> {
        let m = Self { sigma_x, sigma_y };
        m.validate()?;
        Ok(m)
    }
}

impl MotionModel for WorldTranslation {
    /// The Jacobian is the identity wherever it is evaluated.
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, _prior: &Pose2) -> Matrix3<f64> {
        lin.jac_pose
    }
    fn name(&self) -> &'static str {
        "world_translation"
    }
    fn control_dim(&self) -> usize {
        2
    }
    fn validate(&self) -> Result<()> {
        ensure_non_negative("sigma_x", self.sigma_x)?;
        ensure_non_negative("sigma_y", self.sigma_y)
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization> {
        let Control::Translation { dx, dy } = *control else {
            return Err(mismatch(self.name(), control));
        };
        ensure_control_finite(control)?;
        Ok(MotionLinearization {
            pose: Pose2::new(pose.x + dx, pose.y + dy, pose.theta),
            jac_pose: Matrix3::identity(),
            jac_control: Matrix3xX::from_row_slice(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        })
    }
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>> {
        match control {
            Control::Translation { .. } => Ok(diagonal(&[self.sigma_x.powi(2), self.sigma_y.powi(2)])),
            _ => Err(mismatch(self.name(), control)),
        }
    }
}

/// Any of the motion models of this crate, as serializable data (a `Log` carries one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum MotionModelKind {
    /// See [`OdometryIncrement`].
    OdometryIncrement(OdometryIncrement),
    /// See [`RotTransRotOdometry`].
    RotTransRot(RotTransRotOdometry),
    /// See [`VelocityMotion`].
    Velocity(VelocityMotion),
    /// See [`AckermannMotion`].
    Ackermann(AckermannMotion),
    /// See [`WorldTranslation`].
    WorldTranslation(WorldTranslation),
}

impl MotionModelKind {
    /// The model behind this value, as a trait object.
    pub fn as_model(&self) -> &dyn MotionModel {
        match self {
            MotionModelKind::OdometryIncrement(m) => m,
            MotionModelKind::RotTransRot(m) => m,
            MotionModelKind::Velocity(m) => m,
            MotionModelKind::Ackermann(m) => m,
            MotionModelKind::WorldTranslation(m) => m,
        }
    }
}

impl MotionModel for MotionModelKind {
    fn name(&self) -> &'static str {
        self.as_model().name()
    }
    fn control_dim(&self) -> usize {
        self.as_model().control_dim()
    }
    fn validate(&self) -> Result<()> {
        self.as_model().validate()
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> Result<MotionLinearization> {
        self.as_model().linearize(pose, control)
    }
    fn predict(&self, pose: &Pose2, control: &Control) -> Result<Pose2> {
        self.as_model().predict(pose, control)
    }
    fn control_covariance(&self, control: &Control) -> Result<DMatrix<f64>> {
        self.as_model().control_covariance(control)
    }
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        self.as_model().first_estimates_pose_jacobian(lin, prior)
    }
}
