//! Two models the crates do not have, written against the model traits only, and the five
//! back ends built from them. `tests/user_models.rs` includes this file and asserts what
//! `cargo run --release --example user_models` prints.

use nalgebra::{DMatrix, Matrix2, Matrix2x3, Matrix3, Matrix3xX, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use slam::core::BoxError;
use slam::core::{
    Control, CoreError, DynOnlineSlam, InverseMeasurement, Log, MeasurementLinearization, MeasurementModel,
    MotionLinearization, MotionModel, Point2, Pose2, Start,
};
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};

/// A unicycle integrated with one Euler step (the kinematics of PythonRobotics'
/// `motion_model`, where the crate's `VelocityMotion` drives the exact arc):
/// `x' = x + v dt cos(theta)`, `y' = y + v dt sin(theta)`, `theta' = theta + omega dt`, with
/// independent Gaussian noise on the speed and the turn rate, `M = diag(s_v^2, s_w^2)`
/// (Thrun, Burgard & Fox, *Probabilistic Robotics*, 2005, sec. 5.3, with constant noise).
#[derive(Debug, Clone, Copy)]
pub struct EulerUnicycle {
    /// Standard deviation of the speed, m/s.
    pub sigma_v: f64,
    /// Standard deviation of the turn rate, rad/s.
    pub sigma_omega: f64,
}

impl EulerUnicycle {
    fn velocity(&self, control: &Control) -> slam::core::Result<(f64, f64, f64)> {
        match *control {
            Control::Velocity { v, omega, dt } if [v, omega, dt].iter().all(|x| x.is_finite()) => Ok((v, omega, dt)),
            _ => Err(CoreError::InvalidParameter {
                name: "control",
                value: f64::NAN,
                reason: "the Euler unicycle takes finite velocity controls",
            }),
        }
    }
}

impl MotionModel for EulerUnicycle {
    fn name(&self) -> &'static str {
        "euler_unicycle"
    }
    fn control_dim(&self) -> usize {
        2
    }
    fn validate(&self) -> slam::core::Result<()> {
        match [self.sigma_v, self.sigma_omega]
            .into_iter()
            .find(|s| !(s.is_finite() && *s >= 0.0))
        {
            Some(value) => Err(CoreError::InvalidParameter {
                name: "sigma",
                value,
                reason: "noise standard deviations are finite and non-negative",
            }),
            None => Ok(()),
        }
    }
    /// `dg/dx = [[1, 0, -v dt sin], [0, 1, v dt cos], [0, 0, 1]]`,
    /// `dg/du = [[dt cos, 0], [dt sin, 0], [0, dt]]`.
    fn linearize(&self, pose: &Pose2, control: &Control) -> slam::core::Result<MotionLinearization> {
        let (v, omega, dt) = self.velocity(control)?;
        let (s, c) = pose.theta.sin_cos();
        let step = Pose2::new(pose.x + v * dt * c, pose.y + v * dt * s, pose.theta + omega * dt);
        let jac_pose = Matrix3::new(1.0, 0.0, -v * dt * s, 0.0, 1.0, v * dt * c, 0.0, 0.0, 1.0);
        let jac_control = Matrix3xX::from_column_slice(&[dt * c, dt * s, 0.0, 0.0, 0.0, dt]);
        Ok(MotionLinearization {
            pose: Pose2::new(step.x, step.y, slam::core::wrap_angle(step.theta)),
            jac_pose,
            jac_control,
        })
    }
    fn control_covariance(&self, control: &Control) -> slam::core::Result<DMatrix<f64>> {
        self.velocity(control)?;
        Ok(DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            self.sigma_v.powi(2),
            self.sigma_omega.powi(2),
        ])))
    }
    /// The pose Jacobian at the first estimate: the translation of this step, `p' - p`,
    /// taken from the pose `prior` predicted before the last update (Huang, Mourikis &
    /// Roumeliotis, ISER 2008).
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        let mut jac = Matrix3::identity();
        jac[(0, 2)] = -(lin.pose.y - prior.y);
        jac[(1, 2)] = lin.pose.x - prior.x;
        jac
    }
}

/// A line stereo camera looking along the robot's x axis: a pinhole pair with focal length
/// `f` (pixels) and baseline `b` (metres) measures, for a landmark at `(x, y)` in the robot
/// frame with `x > 0`, the image coordinate `u = f y / x` and the disparity `d = f b / x`
/// (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., sec. 9.3, rectified pair),
/// each with independent Gaussian pixel noise.
#[derive(Debug, Clone, Copy)]
pub struct LineStereo {
    /// Focal length, pixels.
    pub focal: f64,
    /// Baseline, metres.
    pub baseline: f64,
    /// Pixel noise standard deviation of `u` and `d`.
    pub sigma_pixels: f64,
}

impl LineStereo {
    /// Closest depth the camera sees, metres.
    pub const MIN_DEPTH: f64 = 0.5;

    fn depth_error(x: f64) -> CoreError {
        CoreError::InvalidParameter {
            name: "depth",
            value: x,
            reason: "a stereo camera sees only landmarks in front of it",
        }
    }
}

impl MeasurementModel for LineStereo {
    fn name(&self) -> &'static str {
        "line_stereo"
    }
    fn validate(&self) -> slam::core::Result<()> {
        Ok(())
    }
    /// With `q = R(theta)^T (l - p)`: `dq/dp = -R^T`, `dq/dtheta = (q_y, -q_x)`,
    /// `dq/dl = R^T`; `du/dq = (-f q_y / q_x^2, f / q_x)`, `dd/dq = (-f b / q_x^2, 0)`.
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> slam::core::Result<MeasurementLinearization> {
        let q = pose.transform_to(landmark);
        if q.x.is_nan() || q.x <= 0.0 {
            return Err(Self::depth_error(q.x));
        }
        let (f, b) = (self.focal, self.baseline);
        let (s, c) = pose.theta.sin_cos();
        let rt = Matrix2::new(c, s, -s, c);
        let dz_dq = Matrix2::new(-f * q.y / (q.x * q.x), f / q.x, -f * b / (q.x * q.x), 0.0);
        let mut dq_dx = Matrix2x3::zeros();
        dq_dx.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-rt));
        dq_dx[(0, 2)] = q.y;
        dq_dx[(1, 2)] = -q.x;
        Ok(MeasurementLinearization {
            z: Vector2::new(f * q.y / q.x, f * b / q.x),
            jac_pose: dz_dq * dq_dx,
            jac_landmark: dz_dq * rt,
        })
    }
    /// `x = f b / d`, `y = u x / f`, `l = p + R(theta) (x, y)`.
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> slam::core::Result<InverseMeasurement> {
        self.check_measurement(z)?;
        let (f, b) = (self.focal, self.baseline);
        let (u, d) = (z[0], z[1]);
        let (x, y) = (f * b / d, u * b / d);
        let (s, c) = pose.theta.sin_cos();
        let r = Matrix2::new(c, -s, s, c);
        let dq_dz = Matrix2::new(0.0, -f * b / (d * d), b / d, -u * b / (d * d));
        let mut jac_pose = Matrix2x3::zeros();
        jac_pose.fixed_view_mut::<2, 2>(0, 0).copy_from(&Matrix2::identity());
        jac_pose[(0, 2)] = -s * x - c * y;
        jac_pose[(1, 2)] = c * x - s * y;
        Ok(InverseMeasurement {
            landmark: pose.transform_from(&Point2::new(x, y)),
            jac_pose,
            jac_measurement: r * dq_dz,
        })
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        z - z_pred
    }
    fn noise(&self) -> Matrix2<f64> {
        Matrix2::identity() * self.sigma_pixels.powi(2)
    }
    fn angular_components(&self) -> &'static [usize] {
        &[]
    }
    fn check_measurement(&self, z: &Vector2<f64>) -> slam::core::Result<()> {
        if z[1] > 0.0 {
            Ok(())
        } else {
            Err(Self::depth_error(f64::INFINITY))
        }
    }
}

/// The example's models: a wide stereo rig (35 px of disparity at 10 m, so one pixel of
/// noise is 0.3 m of depth there) and the loop world's odometry noise.
pub fn example_models() -> (EulerUnicycle, LineStereo) {
    let motion = EulerUnicycle {
        sigma_v: 0.5,
        sigma_omega: 10f64.to_radians(),
    };
    let camera = LineStereo {
        focal: 700.0,
        baseline: 0.5,
        sigma_pixels: 1.0,
    };
    (motion, camera)
}

/// The `loop` scenario (seed 5), its observations replaced by what `camera` sees of the
/// true landmarks from the true poses (in front, within 12 m, inside +-45 degrees), with
/// seeded pixel noise.
pub fn stereo_log(camera: &LineStereo) -> Result<Log, BoxError> {
    let mut log = slam::sim::Scenario::Loop.generate(5)?;
    let truth = log.truth.clone().ok_or("the loop scenario has its truth")?;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let pixel = Normal::new(0.0, camera.sigma_pixels)?;
    for step in &mut log.steps {
        let pose = truth
            .poses
            .iter()
            .find(|p| (p.time - step.time).abs() < 1e-9)
            .ok_or("a true pose at every step")?;
        let at = Pose2::new(pose.position.x, pose.position.y, pose.heading.unwrap_or(0.0));
        let mut seen = Vec::new();
        for l in &truth.landmarks {
            let q = at.transform_to(&l.position);
            if q.x > LineStereo::MIN_DEPTH && q.coords.norm() < 12.0 && q.y.abs() < q.x {
                let z = camera.linearize(&at, &l.position)?.z
                    + Vector2::new(pixel.sample(&mut rng), pixel.sample(&mut rng));
                if z[1] > 0.0 {
                    seen.push(slam::core::Observation { z, id: Some(l.id) });
                }
            }
        }
        step.observations = seen;
    }
    Ok(log)
}

/// A back end by its name.
pub type Named = (&'static str, Box<dyn DynOnlineSlam>);

/// The five back ends (EKF, FastSLAM 1.0 and 2.0 with 100 particles, the graph front end,
/// the EKF-associated graph), each built with `new(motion, measurement, associator, start,
/// config)` from the two models, known ids; and dead reckoning, for scale.
pub fn five_back_ends<M, S>(log: &Log, motion: M, sensor: S) -> Result<Vec<Named>, BoxError>
where
    M: MotionModel + Copy + 'static,
    S: MeasurementModel + Copy + 'static,
{
    let start: Start = log.start();
    let known = || -> Box<dyn slam::assoc::Associator> { Box::new(slam::assoc::KnownIds) };
    let ekf = || slam::ekf::EkfSlam::new(Box::new(motion), Box::new(sensor), known(), start, Default::default());
    let per_particle: AssociatorFactory = std::sync::Arc::new(move |_| known());
    let fastslam = |variant| {
        FastSlam::new(
            Box::new(motion),
            Box::new(sensor),
            per_particle.clone(),
            start,
            FastSlamConfig::new(variant, 100, 11),
        )
    };
    let graph = slam::graph::online::GraphSlam::new(
        Box::new(motion),
        std::sync::Arc::new(sensor),
        known(),
        start,
        Default::default(),
    )?;
    let smoothed = slam::smoothing::EkfAssociatedGraph::new(
        ekf()?,
        Box::new(motion),
        std::sync::Arc::new(sensor),
        start,
        Default::default(),
    )?;
    Ok(vec![
        ("dead reckoning", Box::new(slam::sim::DeadReckoning::for_log(log))),
        ("ekf", Box::new(ekf()?)),
        ("fastslam1", Box::new(fastslam(Variant::V1)?)),
        ("fastslam2", Box::new(fastslam(Variant::V2)?)),
        ("graph", Box::new(graph)),
        ("ekf-graph", Box::new(smoothed)),
    ])
}
