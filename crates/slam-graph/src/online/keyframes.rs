//! Keyframes: a pose variable only where the robot senses.
//!
//! A step with a control and no observation adds nothing the odometry does not already say,
//! so its pose is not made a variable: the increments since the last pose variable (the
//! keyframe) are composed, `D = D_1 (+) D_2 (+) ...`, with the first-order covariance of the
//! composition `Sigma <- J_a Sigma J_a^T + J_b Sigma_k J_b^T` (`J_a`, `J_b` the Jacobians of
//! `a (+) b`, [`Pose2::compose_with_jacobians`]), and the next step that observes something
//! becomes a pose joined to the keyframe by one between factor with that composed motion.
//! This is the exact marginalization of the skipped poses for a linear chain and its
//! first-order form for SE(2) (the odometry counterpart of IMU preintegration, Forster et
//! al., T-RO 33(1), 2017): on Victoria Park raw, 7,230 of the 68,890 steps see a tree, so the
//! graph has about a tenth of the poses. The estimate still has every step's pose, as its
//! keyframe's estimate composed with the motion since ([`Waypoint`]).
//!
//! The factor's information is that of its error, not of the increment: the between error
//! `e = Z^-1 D` moves with `D` through `J_Z = diag(R(theta_Z)^T, 1)`, so
//! `Sigma_e = J_Z Sigma J_Z^T`.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use slam_core::Pose2;

use crate::error::{GraphError, Result};
use crate::factor::Factor;
use crate::key::PoseKey;
use crate::noise::Information;

/// The motion since the last keyframe, not yet in the graph.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Pending {
    /// The composed increment, in the keyframe's frame.
    pub relative: Pose2,
    /// Its covariance, in the additive `(x, y, theta)` coordinates of the increment.
    pub covariance: Matrix3<f64>,
}

impl Pending {
    /// No motion.
    pub fn none() -> Self {
        Self {
            relative: Pose2::identity(),
            covariance: Matrix3::zeros(),
        }
    }

    /// One more increment (in the frame of the pose it starts from) with its covariance.
    pub fn then(self, increment: &Pose2, covariance: &Matrix3<f64>) -> Self {
        let (relative, j_a, j_b) = self.relative.compose_with_jacobians(increment);
        Self {
            relative,
            covariance: slam_core::symmetrize(
                &(j_a * self.covariance * j_a.transpose() + j_b * covariance * j_b.transpose()),
            ),
        }
    }

    /// The between factor from keyframe `from` to the new pose `to`.
    pub fn factor(&self, from: PoseKey, to: PoseKey) -> Result<Factor> {
        let mut j_z = Matrix3::identity();
        j_z.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&self.relative.rotation().transpose());
        let sigma = j_z * self.covariance * j_z.transpose();
        let information = sigma.try_inverse().ok_or_else(|| GraphError::InvalidParameter {
            name: "odometry covariance".into(),
            reason: "not invertible".into(),
        })?;
        Factor::between(
            from,
            to,
            self.relative,
            Information::pose(&slam_core::symmetrize(&information), "odometry")?,
        )
    }
}

/// Where the estimate puts one step's pose: its keyframe composed with the motion since.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Waypoint {
    /// Time of the step, seconds.
    pub time: f64,
    /// The keyframe at or before the step.
    pub key: PoseKey,
    /// The motion from the keyframe to the step's pose (identity at a keyframe), with its
    /// covariance.
    pub offset: Pending,
}

impl Waypoint {
    /// The step's pose given its keyframe's estimate `from`, and, when a later keyframe
    /// exists, that keyframe's estimate `to` with the composed motion `motion` between the
    /// two: the skipped pose's smoothed value, the conditional mean of the chain given both
    /// ends (Rauch, Tung & Striebel 1965, for the chain `D_ab = D_am (+) D_mb`):
    /// `D_am + Cov(D_am, D_ab) Sigma_ab^-1 (A - D_ab)`, with `A = x_a^-1 x_b` the estimated
    /// motion and `Cov(D_am, D_ab) = Sigma_am J_a^T` (`J_a` the Jacobian of the composition in
    /// its first factor). That is the optimum of the graph that kept the pose, to first order.
    /// Without a later keyframe, the motion since is dead reckoning.
    pub fn pose(&self, from: &Pose2, next: Option<(&Pose2, &Pending)>) -> Pose2 {
        let Some((to, motion)) = next else {
            return from.compose(&self.offset.relative);
        };
        let rest = self.offset.relative.inverse().compose(&motion.relative);
        let (_, j_a, _) = self.offset.relative.compose_with_jacobians(&rest);
        let mut residual = from.between(to).to_vector() - motion.relative.to_vector();
        residual[2] = slam_core::wrap_angle(residual[2]);
        let Some(inverse) = motion.covariance.try_inverse() else {
            return from.compose(&self.offset.relative);
        };
        let correction = self.offset.covariance * j_a.transpose() * inverse * residual;
        let offset = self.offset.relative.to_vector() + correction;
        from.compose(&Pose2::new(offset[0], offset[1], offset[2]))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The composed covariance against the sample covariance of composed noisy increments
    /// (Monte Carlo, 20,000 draws, within 5%).
    #[test]
    fn the_composed_covariance_matches_a_monte_carlo_of_the_chain() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let steps = [
            Pose2::new(0.5, 0.0, 0.1),
            Pose2::new(0.4, 0.05, -0.2),
            Pose2::new(0.6, 0.0, 0.3),
        ];
        let sd = [0.05, 0.02, 0.03];
        let cov = Matrix3::from_diagonal(&nalgebra::Vector3::new(sd[0] * sd[0], sd[1] * sd[1], sd[2] * sd[2]));
        let composed = steps[1..].iter().fold(
            Pending {
                relative: steps[0],
                covariance: cov,
            },
            |p, s| p.then(s, &cov),
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let draws: Vec<nalgebra::Vector3<f64>> = (0..20_000)
            .map(|_| {
                let mut pose = Pose2::identity();
                for s in &steps {
                    let noisy = Pose2::new(
                        s.x + sd[0] * normal.sample(&mut rng),
                        s.y + sd[1] * normal.sample(&mut rng),
                        s.theta + sd[2] * normal.sample(&mut rng),
                    );
                    pose = pose.compose(&noisy);
                }
                pose.to_vector() - composed.relative.to_vector()
            })
            .collect();
        let n = draws.len() as f64;
        let sample = draws.iter().map(|d| d * d.transpose()).sum::<Matrix3<f64>>() / n;
        for i in 0..3 {
            let (a, b) = (sample[(i, i)], composed.covariance[(i, i)]);
            assert!((a - b).abs() < 0.05 * b, "entry {i}: sample {a}, composed {b}");
        }
    }
}
