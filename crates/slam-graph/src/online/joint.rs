//! Innovation covariances of the graph front end's association, single and joint.
//!
//! Candidate `c` (a landmark whose value reflects observations up to chain pose `j_c`) is
//! predicted from the current pose `k` with Jacobians `H_x,c` (pose) and `H_l,c` (landmark).
//! Its error is that of the landmark relative to pose `j_c` (`Sigma_l,c`, landmarks taken
//! as independent) plus the odometry error of pose `k` relative to pose `j_c`,
//! `e_c = sum_{i in (j_c, k]} Phi_{k,i} w_i` (see [`super::chain`]). Two such errors share
//! the increments after the later anchor, so `Cov(e_a, e_b) = P_{max(j_a, j_b)->k}`, and the
//! joint innovation covariance of pairings `(i_a, c_a)` has the blocks
//! `S_ab = H_x,a P_{max(j_a, j_b)->k} H_x,b^T + [c_a = c_b] H_l Sigma_l H_l^T + [a = b] Q`
//! (the joint compatibility test of Neira & Tardos, IEEE T-RA 17(6), 2001, eq. 9, with the
//! pose-landmark correlations of GraphSLAM's marginal, Thrun & Montemerlo 2006 eq. 25).

use nalgebra::Matrix3;
use slam_assoc::{PoseCorrelation, SharedPoseInnovation, SharedPoseTerm};

use super::chain::{ChainPose, rotated};

/// The odometry chain's correlation of the candidates' pose errors: candidates anchored at
/// chain poses `j_a` and `j_b` share `P_{max(j_a, j_b)->k}`, turned into the estimate's frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainCorrelation {
    /// The chain at the current pose `k`.
    pub chain: ChainPose,
    /// [`frame_turn`](super::chain::frame_turn) by the estimate's heading minus the chain's
    /// at `k`: `P_{j->k}` is turned by it.
    pub turn: Matrix3<f64>,
}

/// A candidate's anchor: the index of the chain pose `j` its error is relative to, and
/// `P_{j->k}` in the estimate's frame, computed once per step ([`ChainCorrelation::anchor`])
/// rather than for every pair of every hypothesis the joint test builds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainAnchor {
    index: u64,
    since: Matrix3<f64>,
}

impl ChainCorrelation {
    /// The anchor of a candidate whose error is relative to chain pose `at`.
    pub fn anchor(&self, at: &ChainPose) -> ChainAnchor {
        ChainAnchor {
            index: at.index,
            since: rotated(&self.chain.covariance_since(at), &self.turn),
        }
    }
}

impl PoseCorrelation for ChainCorrelation {
    type Anchor = ChainAnchor;
    fn shared(&self, a: &ChainAnchor, b: &ChainAnchor) -> Matrix3<f64> {
        if a.index >= b.index { a.since } else { b.since }
    }
}

/// What one candidate landmark contributes to the innovation covariances.
pub(crate) type CandidateTerms = SharedPoseTerm<ChainAnchor>;

/// The innovation covariances of one step's candidates (see the module documentation).
pub(crate) type RelativeInnovation = SharedPoseInnovation<ChainCorrelation>;

#[cfg(test)]
mod tests {
    use super::super::chain::frame_turn;
    use super::*;
    use nalgebra::{Matrix2, Matrix2x3};
    use slam_assoc::{JointInnovation, Pairing};
    use slam_core::Pose2;

    fn terms(anchor: ChainAnchor, k: f64) -> CandidateTerms {
        CandidateTerms {
            jac_pose: Matrix2x3::new(-0.8, -0.6, 0.0, 0.03 * k, -0.04, -1.0),
            landmark: Matrix2::new(0.2, 0.01, 0.01, 0.001) * k,
            anchor,
        }
    }

    #[test]
    fn the_joint_matrix_has_the_single_covariances_on_its_diagonal_and_shares_the_later_stretch() {
        let noise = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.002, 1e-4));
        let step = Pose2::new(1.0, 0.1, 0.05);
        let mut chain = ChainPose::start(Pose2::new(0.0, 0.0, 0.2));
        let mut anchors = Vec::new();
        for k in 0..30 {
            chain = chain.advance(&step, &noise);
            if k % 10 == 4 {
                anchors.push(chain);
            }
        }
        let correlation = ChainCorrelation {
            chain,
            turn: frame_turn(0.3),
        };
        let joint = RelativeInnovation {
            correlation,
            noise: Matrix2::from_diagonal(&nalgebra::Vector2::new(1.0, 4e-4)),
            terms: anchors
                .iter()
                .enumerate()
                .map(|(i, a)| terms(correlation.anchor(a), i as f64 + 1.0))
                .collect(),
        };
        let pairings: Vec<Pairing> = (0..3)
            .map(|c| Pairing {
                observation: 2 - c,
                candidate: c,
            })
            .collect();
        let s = joint.joint_innovation_covariance(&pairings);
        for c in 0..3 {
            let diag = s.fixed_view::<2, 2>(2 * c, 2 * c).into_owned();
            assert!((diag - joint.innovation_covariance(c)).abs().max() < 1e-12);
        }
        // Candidates 0 (anchor at pose 5) and 2 (pose 25) share the drift after pose 25.
        let shared = rotated(&chain.covariance_since(&anchors[2]), &frame_turn(0.3));
        let expected = joint.terms[0].jac_pose * shared * joint.terms[2].jac_pose.transpose();
        assert!((s.fixed_view::<2, 2>(0, 4).into_owned() - expected).abs().max() < 1e-12);
        assert!((&s - s.transpose()).abs().max() < 1e-12);
        assert!(s.clone().cholesky().is_some(), "{s}");
    }
}
