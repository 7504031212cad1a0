//! Dead reckoning: the odometry-only baseline every comparison shows.

use nalgebra::Matrix3;
use slam_core::{Estimate, EstimatedPose, Log, MotionModel, MotionModelKind, OnlineSlam, Pose2, Step};

use crate::error::SimError;

/// Integrates the controls with the log's motion model and ignores every observation. The
/// pose covariance follows the EKF prediction `P' = G P G^T + V M V^T` (*Probabilistic
/// Robotics*, table 3.3 line 3 with the motion Jacobians of table 7.1), so its NEES shows
/// whether the motion model's noise is honest. Back-end name: `odometry`.
#[derive(Debug, Clone)]
pub struct DeadReckoning {
    motion: MotionModelKind,
    pose: Pose2,
    covariance: Matrix3<f64>,
    path: Vec<EstimatedPose>,
}

impl DeadReckoning {
    /// Start at `initial_pose` (time `start_time`) with covariance `initial_covariance`.
    pub fn new(
        motion: MotionModelKind,
        start_time: f64,
        initial_pose: Pose2,
        initial_covariance: Matrix3<f64>,
    ) -> Self {
        Self {
            motion,
            pose: initial_pose,
            covariance: initial_covariance,
            path: vec![EstimatedPose {
                time: start_time,
                pose: initial_pose,
                covariance: Some(initial_covariance),
            }],
        }
    }

    /// Start where `log` starts, with its motion model.
    pub fn for_log(log: &Log) -> Self {
        Self::new(log.motion, log.start_time, log.initial_pose, log.initial_covariance)
    }

    /// The current pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The current pose covariance.
    pub fn covariance(&self) -> Matrix3<f64> {
        self.covariance
    }
}

impl OnlineSlam for DeadReckoning {
    type Error = SimError;

    fn name(&self) -> &str {
        "odometry"
    }

    fn step(&mut self, step: &Step) -> Result<(), SimError> {
        let (pose, covariance) = match &step.control {
            Some(control) => {
                let lin = self.motion.linearize(&self.pose, control)?;
                let m = self.motion.control_covariance(control)?;
                let noise = &lin.jac_control * m * lin.jac_control.transpose();
                let p =
                    lin.jac_pose * self.covariance * lin.jac_pose.transpose() + Matrix3::from_fn(|i, j| noise[(i, j)]);
                (lin.pose, slam_core::symmetrize(&p))
            }
            None => (self.pose, self.covariance),
        };
        if !pose.is_finite() || covariance.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Undefined {
                metric: "dead-reckoning step",
                reason: format!("the prediction at t = {} is not finite", step.time),
            });
        }
        self.pose = pose;
        self.covariance = covariance;
        self.path.push(EstimatedPose {
            time: step.time,
            pose,
            covariance: Some(covariance),
        });
        Ok(())
    }

    fn estimate(&self) -> Estimate {
        Estimate {
            backend: "odometry".into(),
            poses: self.path.clone(),
            landmarks: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use slam_core::{Control, OdometryIncrement, WorldTranslation};

    #[test]
    fn straight_line_covariance_matches_the_closed_form() {
        // World translation: G = I, V = [I; 0], so after n steps P = n diag(sx^2, sy^2, 0).
        let motion = MotionModelKind::WorldTranslation(WorldTranslation::new(0.3, 0.4).unwrap());
        let mut dr = DeadReckoning::new(motion, 0.0, Pose2::identity(), Matrix3::zeros());
        for k in 1..=10 {
            OnlineSlam::step(
                &mut dr,
                &Step {
                    time: k as f64,
                    control: Some(Control::Translation { dx: 1.0, dy: 0.5 }),
                    observations: vec![],
                },
            )
            .unwrap();
        }
        assert!((dr.pose().x - 10.0).abs() < 1e-12 && (dr.pose().y - 5.0).abs() < 1e-12);
        let expected = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.9, 1.6, 0.0));
        assert!((dr.covariance() - expected).abs().max() < 1e-12);
        assert_eq!(dr.estimate().poses.len(), 11);
    }

    #[test]
    fn heading_noise_grows_lateral_variance_cubically() {
        // Odometry increments (1, 0, 0) with heading noise only: after n steps the lateral
        // variance is s^2 * sum_{k<n} (n - k - 1)^2 ... = s^2 (n-1) n (2n-1) / 6 to first order.
        let s = 0.01;
        let motion = MotionModelKind::OdometryIncrement(OdometryIncrement::new(1e-12, 1e-12, s).unwrap());
        let mut dr = DeadReckoning::new(motion, 0.0, Pose2::identity(), Matrix3::zeros());
        let n = 20usize;
        for k in 1..=n {
            OnlineSlam::step(
                &mut dr,
                &Step {
                    time: k as f64,
                    control: Some(Control::Odometry {
                        dx: 1.0,
                        dy: 0.0,
                        dtheta: 0.0,
                    }),
                    observations: vec![],
                },
            )
            .unwrap();
        }
        let nf = n as f64;
        let expected = s * s * (nf - 1.0) * nf * (2.0 * nf - 1.0) / 6.0;
        assert!(
            (dr.covariance()[(1, 1)] / expected - 1.0).abs() < 1e-6,
            "{}",
            dr.covariance()
        );
        assert!((dr.covariance()[(2, 2)] - nf * s * s).abs() < 1e-12);
    }

    #[test]
    fn a_rejected_step_keeps_the_state() {
        let motion = MotionModelKind::WorldTranslation(WorldTranslation::new(0.3, 0.4).unwrap());
        let mut dr = DeadReckoning::new(motion, 0.0, Pose2::identity(), Matrix3::zeros());
        let bad = Step {
            time: 1.0,
            control: Some(Control::Velocity {
                v: 1.0,
                omega: 0.0,
                dt: 1.0,
            }),
            observations: vec![],
        };
        assert!(OnlineSlam::step(&mut dr, &bad).is_err());
        assert_eq!(dr.estimate().poses.len(), 1);
        assert_eq!(dr.pose(), Pose2::identity());
    }
}
