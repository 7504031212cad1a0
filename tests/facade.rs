//! The facade as a downstream user sees it: one dependency, every crate re-exported.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use slam::core::{Control, MotionModel, MotionModelKind, Pose2, VelocityMotion};

#[test]
fn dead_reckoning_a_circle_through_the_facade_closes_the_loop() {
    // v = 1 m/s, omega = 0.1 rad/s: one full circle takes 2 pi / 0.1 s; 628 steps of
    // dt = 2 pi / 62.8 bring the robot back to the start (radius 10 m).
    let model = MotionModelKind::Velocity(VelocityMotion::new(0.5, 0.1).unwrap());
    let dt = 2.0 * std::f64::consts::PI / 0.1 / 628.0;
    let control = Control::Velocity { v: 1.0, omega: 0.1, dt };
    let mut pose = Pose2::identity();
    let mut max_dist: f64 = 0.0;
    for _ in 0..628 {
        pose = model.predict(&pose, &control).unwrap();
        max_dist = max_dist.max(pose.translation().norm());
    }
    assert!(pose.vector_difference(&Pose2::identity()).norm() < 1e-9, "{pose:?}");
    assert!((max_dist - 20.0).abs() < 1e-3, "diameter {max_dist}");
}

#[test]
fn data_dir_reports_a_missing_file_clearly() {
    let err = slam::datasets::dataset_path("no/such/file.g2o").unwrap_err();
    assert!(
        err.contains("no/such/file.g2o") && err.contains("SLAM_DATA_DIR"),
        "{err}"
    );
}
