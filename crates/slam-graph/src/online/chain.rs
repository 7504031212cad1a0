//! The dead-reckoned chain of the front end and the odometry-only covariance of one of its
//! poses relative to an earlier one, for gating loop closures.
//!
//! The chain composes every control's increment from the initial pose, never corrected by
//! a solve, and carries the world-frame covariance recursion of the motion model
//! (*Probabilistic Robotics*, table 10.1, line 7, without measurement updates):
//! `D_{k+1} = G_k D_k G_k^T + R_k`, with `G_k = [[I, d_k^perp], [0, 1]]` the Jacobian of
//! `x_{k+1} = x_k (+) u_k` with respect to `x_k` (`d_k = p_{k+1} - p_k`,
//! `(x, y)^perp = (-y, x)`). The `G`s of a stretch telescope: `G_{k-1} ... G_j = Phi_{k,j} =
//! [[I, (p_k - p_j)^perp], [0, 1]]`, and since `x_k = Phi_{k,j} x_j + w_{j..k}` to first order,
//! the covariance of pose `k` given pose `j` (the uncertainty of the relative motion since
//! `j`) is `P_{j->k} = D_k - Phi_{k,j} D_j Phi_{k,j}^T` (the marginalization of the odometry
//! chain in GraphSLAM, Thrun & Montemerlo, IJRR 25(5/6), 2006, section 3.4). The positions in
//! `Phi` are those of the chain that built `D`, so the difference is exact; a caller whose
//! estimate is rotated against the chain turns the result with [`rotated`].

use nalgebra::{Matrix3, Vector2};
use serde::{Deserialize, Serialize};
use slam_core::Pose2;

/// One pose of the dead-reckoned chain with its world-frame covariance `D_k`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct ChainPose {
    /// Index of the pose in the chain (steps with a control so far).
    pub index: u64,
    /// The dead-reckoned pose `x_k`.
    pub pose: Pose2,
    /// `D_k`, the covariance of `x_k` from odometry alone (zero at the start).
    pub covariance: Matrix3<f64>,
}

/// `(x, y)^perp = (-y, x)`, the derivative of a rotated vector with respect to the angle.
fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v[1], v[0])
}

/// `[[I, t], [0, 1]]`.
fn shear(t: &Vector2<f64>) -> Matrix3<f64> {
    let mut m = Matrix3::identity();
    m[(0, 2)] = t[0];
    m[(1, 2)] = t[1];
    m
}

impl ChainPose {
    /// The start of a chain: `pose`, known exactly relative to itself (`D_0 = 0`).
    pub fn start(pose: Pose2) -> Self {
        Self {
            index: 0,
            pose,
            covariance: Matrix3::zeros(),
        }
    }

    /// The next pose `x_k (+) increment` (the increment in the frame of `x_k`), with
    /// `D_{k+1} = G_k D_k G_k^T + noise` (`noise`: world-frame state noise `R_k`).
    pub fn advance(&self, increment: &Pose2, noise: &Matrix3<f64>) -> Self {
        let (pose, g, _) = self.pose.compose_with_jacobians(increment);
        Self {
            index: self.index + 1,
            pose,
            covariance: g * self.covariance * g.transpose() + noise,
        }
    }

    /// `Phi_{k,j} = [[I, (p_k - p_j)^perp], [0, 1]]`, the product of the motion Jacobians
    /// from `earlier` (pose `j`) to this pose `k`.
    pub fn transition_from(&self, earlier: &ChainPose) -> Matrix3<f64> {
        shear(&perp(&(self.pose.translation() - earlier.pose.translation())))
    }

    /// `P_{j->k} = D_k - Phi_{k,j} D_j Phi_{k,j}^T` (symmetrized), the odometry-only
    /// covariance of this pose given the earlier pose `earlier`.
    pub fn covariance_since(&self, earlier: &ChainPose) -> Matrix3<f64> {
        let phi = self.transition_from(earlier);
        let p = self.covariance - phi * earlier.covariance * phi.transpose();
        slam_core::symmetrize(&p)
    }
}

/// `T = diag(R(angle), 1)`, the turn of a pose covariance's frame by `angle` (see
/// [`rotated`]); computed once per step, as every candidate's covariance turns by the same.
pub(crate) fn frame_turn(angle: f64) -> Matrix3<f64> {
    let mut t = Matrix3::identity();
    t.fixed_view_mut::<2, 2>(0, 0)
        .copy_from(&slam_core::pose::rotation(angle));
    t
}

/// `T P T^T` with `T` = [`frame_turn`]`(angle)`: a world-frame pose covariance of the chain
/// turned into a frame rotated by `angle` against it (the estimate's heading minus the
/// chain's).
pub(crate) fn rotated(p: &Matrix3<f64>, turn: &Matrix3<f64>) -> Matrix3<f64> {
    turn * p * turn.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(k: usize) -> Matrix3<f64> {
        let a = Matrix3::new(
            0.3,
            0.01 * k as f64,
            0.0,
            0.1,
            0.2,
            0.05,
            0.0,
            0.02,
            0.1 + 0.01 * k as f64,
        );
        a * a.transpose() * 1e-2
    }

    fn increment(k: usize) -> Pose2 {
        Pose2::new(
            0.8 + 0.05 * k as f64,
            0.02 * (k % 3) as f64,
            0.07 * ((k % 5) as f64 - 2.0),
        )
    }

    #[test]
    fn the_closed_form_relative_covariance_equals_the_recursion_from_zero() {
        let mut chain = vec![ChainPose {
            index: 0,
            pose: Pose2::new(3.0, -2.0, 0.4),
            covariance: noise(99) * 50.0,
        }];
        for k in 0..40 {
            let next = chain[k].advance(&increment(k), &noise(k));
            chain.push(next);
        }
        for j in [0, 7, 25] {
            // The same motion from pose j, but with pose j known exactly.
            let mut direct = ChainPose {
                covariance: Matrix3::zeros(),
                ..chain[j]
            };
            for k in j..40 {
                direct = direct.advance(&increment(k), &noise(k));
                let closed = chain[k + 1].covariance_since(&chain[j]);
                assert!(
                    (closed - direct.covariance).abs().max() < 1e-9,
                    "j {j} k {}: {closed} vs {}",
                    k + 1,
                    direct.covariance
                );
                assert_eq!(direct.index, chain[k + 1].index);
            }
        }
        assert_eq!(chain[5].covariance_since(&chain[5]), Matrix3::zeros());
    }

    #[test]
    fn phi_is_the_product_of_the_motion_jacobians() {
        let mut pose = ChainPose::start(Pose2::new(1.0, 2.0, -0.3));
        let start = pose;
        let mut product = Matrix3::identity();
        for k in 0..12 {
            let (_, g, _) = pose.pose.compose_with_jacobians(&increment(k));
            product = g * product;
            pose = pose.advance(&increment(k), &Matrix3::zeros());
        }
        assert!((pose.transition_from(&start) - product).abs().max() < 1e-12);
    }

    #[test]
    fn rotation_turns_the_position_block_and_keeps_the_heading_variance() {
        let p = Matrix3::new(4.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0, 0.1);
        let r = rotated(&p, &frame_turn(std::f64::consts::FRAC_PI_2));
        assert!((r[(0, 0)] - 1.0).abs() < 1e-12 && (r[(1, 1)] - 4.0).abs() < 1e-12);
        assert!((r[(1, 2)] - 0.5).abs() < 1e-12 && r[(2, 2)] == 0.1);
    }
}
