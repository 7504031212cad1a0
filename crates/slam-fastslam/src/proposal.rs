//! The FastSLAM 2.0 proposal (Montemerlo, Thrun, Koller & Wegbreit, IJCAI 2003, eqs.
//! 12-17): the pose Gaussian updated by each associated observation in turn, sampled once,
//! with the importance weight of those observations by the chain rule (module docs of
//! [`crate::filter`]).

use nalgebra::{Matrix2x3, Matrix3, Vector3};
use rand_chacha::ChaCha8Rng;
use slam_assoc::Association;
use slam_core::{Observation, Pose2, symmetrize};

use crate::error::Result;
use crate::filter::FastSlam;
use crate::landmark::log_normal2;
use crate::particle::{CandidateSet, Pairing};
use crate::sampling::sample_pose;

impl FastSlam {
    /// FastSLAM 2.0 proposal: Kalman updates of the pose Gaussian by each associated
    /// observation, then one sample; also the log importance weight of those observations,
    /// `sum_j ln N(nu_j; 0, S_j)` with each innovation and its covariance taken before the
    /// observation's own update (module docs), each term floored like the 1.0 weights.
    pub(crate) fn sample_proposal(
        &self,
        predicted: &Pose2,
        process_noise: &Matrix3<f64>,
        observations: &[Observation],
        decisions: &[Pairing],
        candidates: &CandidateSet,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Pose2, f64)> {
        let mut log_w = 0.0;
        let q = self.measurement.noise();
        let mut mu = *predicted;
        let mut sigma = *process_noise;
        for (o, d) in observations.iter().zip(decisions) {
            let (Association::Landmark(_), Some(i)) = (d.association, d.candidate) else {
                continue;
            };
            let lm = candidates.filters[i];
            let lin = self.measurement.linearize(&mu, &lm.gaussian.mean)?;
            let q_j = lin.jac_landmark * lm.gaussian.covariance * lin.jac_landmark.transpose() + q;
            let h: Matrix2x3<f64> = lin.jac_pose;
            let s = symmetrize(&(h * sigma * h.transpose() + q_j));
            let Some(s_inv) = s.try_inverse() else { continue };
            let k = sigma * h.transpose() * s_inv;
            let nu = self.measurement.innovation(&o.z, &lin.z);
            log_w += self.floored(log_normal2(&nu, &s)?);
            let dx: Vector3<f64> = k * nu;
            mu = Pose2::new(mu.x + dx[0], mu.y + dx[1], mu.theta + dx[2]);
            let i_kh = Matrix3::identity() - k * h;
            sigma = i_kh * sigma * i_kh.transpose() + k * q_j * k.transpose();
            sigma = symmetrize(&sigma);
        }
        Ok((sample_pose(&mu, &sigma, rng), log_w))
    }
}
