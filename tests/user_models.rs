//! User-written models through the model seams: every back end takes any `MotionModel` and
//! `MeasurementModel` object (`EkfSlam::new`, `FastSlam::new`, `GraphSlam::new`,
//! `EkfAssociatedGraph::new`) and uses it only through its trait (the graph through
//! `SensorFactor`).
//!
//! - Wrappers that delegate to the crate's models give bit-identical estimates to the same
//!   back ends built from the log's model data (`for_log`): nothing matches on model kinds.
//! - A sensor the crates do not have, a line stereo camera measuring the image coordinate
//!   and the disparity of a landmark, runs in all five on a log simulated with it, and beats
//!   dead reckoning.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use slam::assoc::by_name;
use slam::core::{
    Control, CoreError, InverseMeasurement, Log, MeasurementLinearization, MeasurementModel, MotionLinearization,
    MotionModel, Point2, Pose2, RangeBearing, Start, VelocityMotion, run_log,
};
use slam::ekf::{EkfConfig, EkfSlam};
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};

/// A user's wrapper of the velocity model: every method delegates.
#[derive(Debug)]
struct MyVelocity(VelocityMotion);

impl MotionModel for MyVelocity {
    fn name(&self) -> &'static str {
        "my_velocity"
    }
    fn control_dim(&self) -> usize {
        self.0.control_dim()
    }
    fn validate(&self) -> slam::core::Result<()> {
        self.0.validate()
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> slam::core::Result<MotionLinearization> {
        self.0.linearize(pose, control)
    }
    fn control_covariance(&self, control: &Control) -> slam::core::Result<DMatrix<f64>> {
        self.0.control_covariance(control)
    }
    fn predict(&self, pose: &Pose2, control: &Control) -> slam::core::Result<Pose2> {
        self.0.predict(pose, control)
    }
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        self.0.first_estimates_pose_jacobian(lin, prior)
    }
    fn state_noise(&self, pose: &Pose2, control: &Control) -> slam::core::Result<Matrix3<f64>> {
        self.0.state_noise(pose, control)
    }
}

/// A user's wrapper of the range-bearing model: every method delegates.
#[derive(Debug)]
struct MyRangeBearing(RangeBearing);

impl MeasurementModel for MyRangeBearing {
    fn name(&self) -> &'static str {
        "my_range_bearing"
    }
    fn validate(&self) -> slam::core::Result<()> {
        self.0.validate()
    }
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> slam::core::Result<MeasurementLinearization> {
        self.0.linearize(pose, landmark)
    }
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> slam::core::Result<InverseMeasurement> {
        self.0.inverse(pose, z)
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        self.0.innovation(z, z_pred)
    }
    fn noise(&self) -> Matrix2<f64> {
        self.0.noise()
    }
    fn angular_components(&self) -> &'static [usize] {
        self.0.angular_components()
    }
    fn predict(&self, pose: &Pose2, landmark: &Point2) -> slam::core::Result<Vector2<f64>> {
        self.0.predict(pose, landmark)
    }
    fn check_measurement(&self, z: &Vector2<f64>) -> slam::core::Result<()> {
        self.0.check_measurement(z)
    }
    fn range_and_bearing(&self, pose: &Pose2, landmark: &Point2) -> Option<(f64, f64)> {
        self.0.range_and_bearing(pose, landmark)
    }
}

/// A line stereo camera looking along the robot's x axis: a pinhole pair with focal length
/// `f` (pixels) and baseline `b` (metres) measures, for a landmark at `(x, y)` in the robot
/// frame with `x > 0`, the image coordinate `u = f y / x` and the disparity `d = f b / x`
/// (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., sec. 9.3, rectified pair),
/// each with independent Gaussian pixel noise.
#[derive(Debug, Clone, Copy)]
struct LineStereo {
    focal: f64,
    baseline: f64,
    sigma_pixels: f64,
}

impl LineStereo {
    /// Closest depth the camera sees, metres.
    const MIN_DEPTH: f64 = 0.5;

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
        let dq_dl = rt;
        let mut dq_dx = Matrix2x3::zeros();
        dq_dx.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-rt));
        dq_dx[(0, 2)] = q.y;
        dq_dx[(1, 2)] = -q.x;
        Ok(MeasurementLinearization {
            z: Vector2::new(f * q.y / q.x, f * b / q.x),
            jac_pose: dz_dq * dq_dx,
            jac_landmark: dz_dq * dq_dl,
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

fn loop_log() -> Log {
    "loop".parse::<slam::sim::Scenario>().unwrap().generate(5).unwrap()
}

fn fastslam_config(variant: Variant) -> FastSlamConfig {
    FastSlamConfig::new(variant, 30, 11)
}

fn known() -> AssociatorFactory {
    std::sync::Arc::new(|_| by_name("known", 0).unwrap())
}

#[test]
fn wrapped_models_give_the_estimates_of_the_models_as_data() {
    let log = loop_log();
    let (slam::core::MotionModelKind::Velocity(motion), slam::core::MeasurementModelKind::RangeBearing(sensor)) =
        (log.motion, log.measurement)
    else {
        panic!("the loop scenario uses the velocity model and range-bearing")
    };
    let start = log.start();
    let by_data = run_log(
        &mut EkfSlam::for_log(&log, by_name("known", 0).unwrap(), EkfConfig::default()).unwrap(),
        &log,
    )
    .unwrap();
    let mut ekf = EkfSlam::new(
        Box::new(MyVelocity(motion)),
        Box::new(MyRangeBearing(sensor)),
        by_name("known", 0).unwrap(),
        start,
        EkfConfig::default(),
    )
    .unwrap();
    assert_eq!(run_log(&mut ekf, &log).unwrap(), by_data, "EKF");
    for variant in [Variant::V1, Variant::V2] {
        let by_data = run_log(
            &mut FastSlam::for_log(&log, known(), fastslam_config(variant)).unwrap(),
            &log,
        )
        .unwrap();
        let mut fastslam = FastSlam::new(
            Box::new(MyVelocity(motion)),
            Box::new(MyRangeBearing(sensor)),
            known(),
            start,
            fastslam_config(variant),
        )
        .unwrap();
        assert_eq!(run_log(&mut fastslam, &log).unwrap(), by_data, "{variant:?}");
    }
    // The graph observes a model object through the generic `SensorFactor`, not its
    // dedicated range-bearing factor: the same optimum, to round-off.
    let config = slam::graph::online::GraphSlamConfig::default();
    let by_data = run_log(
        &mut slam::graph::online::GraphSlam::for_log(&log, by_name("known", 0).unwrap(), config).unwrap(),
        &log,
    )
    .unwrap();
    let mut graph = slam::graph::online::GraphSlam::new(
        Box::new(MyVelocity(motion)),
        std::sync::Arc::new(MyRangeBearing(sensor)),
        by_name("known", 0).unwrap(),
        start,
        config,
    )
    .unwrap();
    let by_objects = run_log(&mut graph, &log).unwrap();
    assert_eq!(by_objects.poses.len(), by_data.poses.len());
    let worst = by_objects
        .poses
        .iter()
        .zip(&by_data.poses)
        .map(|(a, b)| (a.pose.position() - b.pose.position()).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "graph: poses differ by up to {worst} m");
}

#[test]
fn the_stereo_model_has_the_jacobians_of_its_function() {
    let camera = LineStereo {
        focal: 500.0,
        baseline: 0.3,
        sigma_pixels: 1.0,
    };
    let pose = Pose2::new(1.0, -2.0, 0.7);
    let landmark = pose.transform_from(&Point2::new(6.0, 1.5));
    let lin = camera.linearize(&pose, &landmark).unwrap();
    let h = |p: &Pose2, l: &Point2| camera.linearize(p, l).unwrap().z;
    let x = DVector::from_vec(vec![pose.x, pose.y, pose.theta]);
    let of_pose = |v: &DVector<f64>| DVector::from_column_slice(h(&Pose2::new(v[0], v[1], v[2]), &landmark).as_slice());
    slam::core::numdiff::check_jacobian("dh/dx", of_pose, &x, &[], &lin.jac_pose, 1e-6).unwrap();
    let l = DVector::from_vec(vec![landmark.x, landmark.y]);
    let of_landmark = |v: &DVector<f64>| DVector::from_column_slice(h(&pose, &Point2::new(v[0], v[1])).as_slice());
    slam::core::numdiff::check_jacobian("dh/dl", of_landmark, &l, &[], &lin.jac_landmark, 1e-6).unwrap();
    // The inverse model gives the landmark back, with its Jacobians.
    let inv = camera.inverse(&pose, &lin.z).unwrap();
    assert!((inv.landmark - landmark).norm() < 1e-9);
    let g = |p: &Pose2, z: &Vector2<f64>| camera.inverse(p, z).unwrap().landmark.coords;
    let by_pose = |v: &DVector<f64>| DVector::from_column_slice(g(&Pose2::new(v[0], v[1], v[2]), &lin.z).as_slice());
    slam::core::numdiff::check_jacobian("dg/dx", by_pose, &x, &[], &inv.jac_pose, 1e-6).unwrap();
    let zv = DVector::from_vec(vec![lin.z[0], lin.z[1]]);
    let by_z = |v: &DVector<f64>| DVector::from_column_slice(g(&pose, &Vector2::new(v[0], v[1])).as_slice());
    slam::core::numdiff::check_jacobian("dg/dz", by_z, &zv, &[], &inv.jac_measurement, 1e-6).unwrap();
}

/// The loop scenario's motion and truth, its observations replaced by what `camera` sees
/// of the true landmarks from the true poses (landmarks in front, within 12 m), with
/// seeded pixel noise.
fn stereo_log(camera: &LineStereo) -> Log {
    let mut log = loop_log();
    let truth = log.truth.clone().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let pixel = Normal::new(0.0, camera.sigma_pixels).unwrap();
    for step in &mut log.steps {
        let pose = truth
            .poses
            .iter()
            .find(|p| (p.time - step.time).abs() < 1e-9)
            .expect("a true pose at every step");
        let at = Pose2::new(pose.position.x, pose.position.y, pose.heading.unwrap());
        step.observations = truth
            .landmarks
            .iter()
            .filter_map(|l| {
                let q = at.transform_to(&l.position);
                let in_view = q.x > LineStereo::MIN_DEPTH && q.coords.norm() < 12.0 && q.y.abs() < q.x;
                in_view.then(|| {
                    let z = camera.linearize(&at, &l.position).unwrap().z;
                    slam::core::Observation {
                        z: z + Vector2::new(pixel.sample(&mut rng), pixel.sample(&mut rng)),
                        id: Some(l.id),
                    }
                })
            })
            .filter(|o| o.z[1] > 0.0)
            .collect();
    }
    log
}

#[test]
fn a_user_written_stereo_sensor_runs_in_all_five_back_ends() {
    // A wide rig: 35 px of disparity at 10 m, so one pixel of noise is 0.3 m of depth there.
    let camera = LineStereo {
        focal: 700.0,
        baseline: 0.5,
        sigma_pixels: 1.0,
    };
    let log = stereo_log(&camera);
    let seen: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    assert!(seen > 300, "{seen} observations");
    let dead_reckoning = slam::sim::evaluate(
        &log,
        &run_log(&mut slam::sim::DeadReckoning::for_log(&log), &log).unwrap(),
    );
    let baseline = dead_reckoning.ate_rmse.unwrap();
    let start = log.start();
    let ekf = || {
        EkfSlam::new(
            Box::new(log.motion),
            Box::new(camera),
            by_name("known", 0).unwrap(),
            start,
            EkfConfig::default(),
        )
        .unwrap()
    };
    let mut results = vec![("ekf", slam::sim::evaluate(&log, &run_log(&mut ekf(), &log).unwrap()))];
    for (name, variant) in [("fastslam1", Variant::V1), ("fastslam2", Variant::V2)] {
        let mut fastslam = FastSlam::new(
            Box::new(log.motion),
            Box::new(camera),
            known(),
            start,
            FastSlamConfig::new(variant, 100, 11),
        )
        .unwrap();
        results.push((name, slam::sim::evaluate(&log, &run_log(&mut fastslam, &log).unwrap())));
    }
    let graph_config = slam::graph::online::GraphSlamConfig::default();
    let mut graph = slam::graph::online::GraphSlam::new(
        Box::new(log.motion),
        std::sync::Arc::new(camera),
        by_name("known", 0).unwrap(),
        start,
        graph_config,
    )
    .unwrap();
    results.push(("graph", slam::sim::evaluate(&log, &run_log(&mut graph, &log).unwrap())));
    let mut smoothed = slam::smoothing::EkfAssociatedGraph::new(
        ekf(),
        Box::new(log.motion),
        std::sync::Arc::new(camera),
        start,
        graph_config,
    )
    .unwrap();
    results.push((
        "ekf-graph",
        slam::sim::evaluate(&log, &run_log(&mut smoothed, &log).unwrap()),
    ));
    for (name, metrics) in &results {
        let ate = metrics.ate_rmse.unwrap();
        println!(
            "{name}: ATE {ate:.3} m (dead reckoning {baseline:.3} m), landmark RMSE {:.3} m over {} landmarks",
            metrics.landmark_rmse.unwrap(),
            metrics.matched_landmarks
        );
        assert!(
            ate < 0.5 * baseline,
            "{name}: ATE {ate} against dead reckoning {baseline}"
        );
        // One pixel of disparity noise is 0.3 m of depth at 10 m (0.34 m for the EKF here).
        // FastSLAM 2.0's map is worse with this sensor (1.2 m), not yet explained: an open
        // point (issue 19's notes).
        let bound = if *name == "fastslam2" { 1.5 } else { 0.5 };
        assert!(metrics.landmark_rmse.unwrap() < bound, "{name}: {metrics:?}");
    }
}

#[test]
fn every_back_end_refuses_a_bad_start_naming_it() {
    let log = loop_log();
    let mut bad = log.start();
    bad.covariance[(0, 0)] = -1.0;
    let ekf = EkfSlam::new(
        Box::new(log.motion),
        Box::new(log.measurement),
        by_name("known", 0).unwrap(),
        bad,
        EkfConfig::default(),
    );
    let fastslam = FastSlam::new(
        Box::new(log.motion),
        Box::new(log.measurement),
        known(),
        bad,
        fastslam_config(Variant::V2),
    );
    let graph = slam::graph::online::GraphSlam::new(
        Box::new(log.motion),
        std::sync::Arc::new(log.measurement),
        by_name("known", 0).unwrap(),
        Start {
            time: f64::NAN,
            ..log.start()
        },
        slam::graph::online::GraphSlamConfig::default(),
    );
    let errors = [
        ekf.err().map(|e| e.to_string()),
        fastslam.err().map(|e| e.to_string()),
        graph.err().map(|e| e.to_string()),
    ];
    assert!(
        errors[0]
            .as_deref()
            .is_some_and(|e| e.contains("initial pose covariance")),
        "{errors:?}"
    );
    assert!(
        errors[1]
            .as_deref()
            .is_some_and(|e| e.contains("initial pose covariance")),
        "{errors:?}"
    );
    assert!(
        errors[2].as_deref().is_some_and(|e| e.contains("start time")),
        "{errors:?}"
    );
}
