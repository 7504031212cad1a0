#![allow(clippy::unwrap_used, clippy::expect_used)]
//! A step with bad input (NaN control, non-finite measurement, a noise that is not
//! positive definite) is rejected with an error naming the problem, and the filter state
//! is bit-for-bit what it was.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{DMatrix, Matrix2, Matrix3, Vector2};
use slam_assoc::KnownIds;
use slam_core::{
    Control, MeasurementLinearization, MeasurementModel, MotionLinearization, MotionModel, Observation, OnlineSlam,
    Point2, Pose2, RangeBearing, Step, VelocityMotion,
};
use slam_ekf::{EkfConfig, EkfSlam, EkfState};

/// Velocity motion whose control noise turns indefinite when `broken` is set.
#[derive(Debug)]
struct SwitchableMotion {
    inner: VelocityMotion,
    broken: Arc<AtomicBool>,
}

impl MotionModel for SwitchableMotion {
    fn name(&self) -> &'static str {
        "switchable"
    }
    fn control_dim(&self) -> usize {
        2
    }
    fn validate(&self) -> slam_core::Result<()> {
        self.inner.validate()
    }
    fn linearize(&self, pose: &Pose2, control: &Control) -> slam_core::Result<MotionLinearization> {
        self.inner.linearize(pose, control)
    }
    fn first_estimates_pose_jacobian(&self, lin: &MotionLinearization, prior: &Pose2) -> Matrix3<f64> {
        self.inner.first_estimates_pose_jacobian(lin, prior)
    }
    fn control_covariance(&self, control: &Control) -> slam_core::Result<DMatrix<f64>> {
        let m = self.inner.control_covariance(control)?;
        Ok(if self.broken.load(Ordering::SeqCst) {
            DMatrix::from_row_slice(2, 2, &[0.1, 0.0, 0.0, -0.1])
        } else {
            m
        })
    }
}

/// Range-bearing whose noise turns indefinite when `broken` is set.
#[derive(Debug)]
struct SwitchableSensor {
    inner: RangeBearing,
    broken: Arc<AtomicBool>,
}

impl MeasurementModel for SwitchableSensor {
    fn name(&self) -> &'static str {
        "switchable"
    }
    fn validate(&self) -> slam_core::Result<()> {
        self.inner.validate()
    }
    fn linearize(&self, pose: &Pose2, landmark: &Point2) -> slam_core::Result<MeasurementLinearization> {
        self.inner.linearize(pose, landmark)
    }
    fn inverse(&self, pose: &Pose2, z: &Vector2<f64>) -> slam_core::Result<slam_core::InverseMeasurement> {
        self.inner.inverse(pose, z)
    }
    fn innovation(&self, z: &Vector2<f64>, z_pred: &Vector2<f64>) -> Vector2<f64> {
        self.inner.innovation(z, z_pred)
    }
    fn noise(&self) -> Matrix2<f64> {
        if self.broken.load(Ordering::SeqCst) {
            Matrix2::new(0.09, 0.5, 0.5, 0.01)
        } else {
            self.inner.noise()
        }
    }
    fn angular_components(&self) -> &'static [usize] {
        &[1]
    }
}

fn bits(state: &EkfState) -> (Vec<u64>, Vec<u64>) {
    (
        state.mean().iter().map(|v| v.to_bits()).collect(),
        state.covariance().to_dense().iter().map(|v| v.to_bits()).collect(),
    )
}

fn assert_rejected(ekf: &mut EkfSlam, step: &Step, expect: &str) {
    let before = ekf.state().clone();
    let before_bits = bits(&before);
    let before_estimate = ekf.estimate();
    let err = ekf.step(step).unwrap_err().to_string();
    assert!(err.contains(expect), "error `{err}` should mention `{expect}`");
    assert_eq!(
        bits(ekf.state()),
        before_bits,
        "state changed by a rejected step ({err})"
    );
    assert_eq!(*ekf.state(), before);
    assert_eq!(ekf.estimate(), before_estimate);
}

#[test]
fn rejected_steps_leave_the_state_unchanged() {
    let sim = common::loop_world(3, 60);
    let motion_broken = Arc::new(AtomicBool::new(false));
    let sensor_broken = Arc::new(AtomicBool::new(false));
    let mut ekf = EkfSlam::new(
        Box::new(SwitchableMotion {
            inner: VelocityMotion::new(0.5, 10f64.to_radians()).unwrap(),
            broken: motion_broken.clone(),
        }),
        Box::new(SwitchableSensor {
            inner: RangeBearing::new(0.3, 2f64.to_radians()).unwrap(),
            broken: sensor_broken.clone(),
        }),
        Box::new(KnownIds),
        slam_core::Start::at(Pose2::identity()),
        EkfConfig::default(),
    )
    .unwrap();
    for s in &sim.log.steps[..40] {
        ekf.step(s).unwrap();
    }
    assert!(ekf.landmark_count() > 0);
    let good = sim.log.steps[40].clone();

    let mut nan_control = good.clone();
    nan_control.control = Some(Control::Velocity {
        v: f64::NAN,
        omega: 0.1,
        dt: 0.1,
    });
    assert_rejected(&mut ekf, &nan_control, "not finite");

    let mut inf_measurement = good.clone();
    inf_measurement.observations.push(Observation {
        z: Vector2::new(f64::INFINITY, 0.0),
        id: None,
    });
    assert_rejected(&mut ekf, &inf_measurement, "observation");

    let mut wrong_kind = good.clone();
    wrong_kind.control = Some(Control::Translation { dx: 1.0, dy: 0.0 });
    assert_rejected(&mut ekf, &wrong_kind, "translation");

    let mut back_in_time = good.clone();
    back_in_time.time = 0.0;
    assert_rejected(&mut ekf, &back_in_time, "time");

    // An observation without id under known-id association: the association fails after
    // the prediction was planned; nothing may be written.
    let mut anonymous = good.clone();
    anonymous.observations[0].id = None;
    assert_rejected(&mut ekf, &anonymous, "no landmark id");

    motion_broken.store(true, Ordering::SeqCst);
    assert_rejected(&mut ekf, &good, "control noise covariance");
    motion_broken.store(false, Ordering::SeqCst);

    sensor_broken.store(true, Ordering::SeqCst);
    assert_rejected(&mut ekf, &good, "measurement noise");
    sensor_broken.store(false, Ordering::SeqCst);

    // The filter goes on as if nothing happened.
    let mut twin = EkfSlam::for_log(&sim.log, Box::new(KnownIds), EkfConfig::default()).unwrap();
    for s in &sim.log.steps[..41] {
        twin.step(s).unwrap();
    }
    ekf.step(&good).unwrap();
    assert_eq!(bits(ekf.state()), bits(twin.state()));
}

#[test]
fn bad_construction_is_an_error() {
    let sim = common::loop_world(3, 2);
    let mut log = sim.log.clone();
    log.initial_covariance[(0, 0)] = -1.0;
    let err = EkfSlam::for_log(&log, Box::new(KnownIds), EkfConfig::default()).unwrap_err();
    assert!(err.to_string().contains("initial pose covariance"), "{err}");
}
