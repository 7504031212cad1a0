//! User-written models through the model seams: every back end takes any `MotionModel` and
//! `MeasurementModel` object (`EkfSlam::new`, `FastSlam::new`, `GraphSlam::new`,
//! `EkfAssociatedGraph::new`) and uses it only through its trait (the graph through
//! `SensorFactor`).
//!
//! - Wrappers that delegate to the crate's models give bit-identical estimates to the same
//!   back ends built from the log's model data (`for_log`): nothing matches on model kinds.
//! - The `user_models` example's own models (`examples/user_models/models.rs`, included
//!   here): an Euler-step unicycle with motion-dependent noise and a line stereo camera
//!   measuring the image coordinate and the disparity of a landmark, run in all five back
//!   ends on a log simulated with the camera, and beat dead reckoning.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../examples/user_models/models.rs"]
mod models;

use models::{EulerUnicycle, LineStereo, example_models, five_back_ends, stereo_log};

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector2};
use slam::assoc::by_name;
use slam::core::{
    Control, InverseMeasurement, Log, MeasurementLinearization, MeasurementModel, MotionLinearization, MotionModel,
    Point2, Pose2, RangeBearing, Start, VelocityMotion, run_log,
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

#[test]
fn the_euler_unicycle_has_the_jacobians_of_its_function() {
    let motion = EulerUnicycle {
        sigma_v: 0.5,
        sigma_omega: 0.2,
    };
    let pose = Pose2::new(1.0, -2.0, 0.7);
    let (v, omega, dt) = (1.3, -0.4, 0.1);
    let lin = motion.linearize(&pose, &Control::Velocity { v, omega, dt }).unwrap();
    let g = |p: &Pose2, v: f64, omega: f64| {
        let out = motion.predict(p, &Control::Velocity { v, omega, dt }).unwrap();
        DVector::from_vec(vec![out.x, out.y, out.theta])
    };
    let x = DVector::from_vec(vec![pose.x, pose.y, pose.theta]);
    let of_pose = |x: &DVector<f64>| g(&Pose2::new(x[0], x[1], x[2]), v, omega);
    slam::core::numdiff::check_jacobian("dg/dx", of_pose, &x, &[2], &lin.jac_pose, 1e-6).unwrap();
    let u = DVector::from_vec(vec![v, omega]);
    let of_control = |u: &DVector<f64>| g(&pose, u[0], u[1]);
    let jac_control = DMatrix::from_column_slice(3, 2, lin.jac_control.as_slice());
    slam::core::numdiff::check_jacobian("dg/du", of_control, &u, &[2], &jac_control, 1e-6).unwrap();
    // One Euler step is the exact arc to first order in omega dt: (v dt)(omega dt) / 2 off.
    let arc = slam::core::VelocityMotion::new(0.5, 0.2).unwrap();
    let exact = arc.predict(&pose, &Control::Velocity { v, omega, dt }).unwrap();
    let gap = (exact.translation() - lin.pose.translation()).norm();
    assert!((gap - 0.5 * v * dt * omega.abs() * dt).abs() < 1e-4, "{gap}");
}

#[test]
fn the_user_models_example_runs_in_all_five_back_ends() {
    // The example's models and settings (`cargo run --release --example user_models`).
    let (motion, camera) = example_models();
    let log = stereo_log(&camera).unwrap();
    let seen: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    assert!(seen > 300, "{seen} observations");
    let seen_landmarks = log
        .steps
        .iter()
        .flat_map(|s| s.observations.iter().map(|o| o.id))
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let mut baseline = None;
    for (name, mut slam) in five_back_ends(&log, motion, camera).unwrap() {
        let metrics = slam::sim::evaluate(&log, &run_log(slam.as_mut(), &log).unwrap());
        let ate = metrics.ate_rmse.unwrap();
        println!(
            "{name}: ATE {ate:.3} m, landmark RMSE {:?} over {} landmarks",
            metrics.landmark_rmse, metrics.matched_landmarks
        );
        let Some(dead_reckoning) = baseline else {
            baseline = Some(ate);
            continue;
        };
        assert!(
            ate < 0.5 * dead_reckoning,
            "{name}: ATE {ate} against dead reckoning {dead_reckoning}"
        );
        assert_eq!(metrics.matched_landmarks, seen_landmarks, "{name}");
        // One pixel of disparity noise is 0.3 m of depth at 10 m (0.34 m for the EKF here).
        // FastSLAM 2.0's map is worse with this sensor (1.2 m), not yet explained: an open
        // point (issue 19's notes).
        let bound = if name == "fastslam2" { 1.5 } else { 0.5 };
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
