//! Innovation covariances from the predicted state, without forming `H P H^T` densely.
//!
//! For a pairing `a` of an observation with landmark slot `s_a`, the Jacobian has two
//! non-zero blocks, `H_x` (2x3, pose columns) and `H_l` (2x2, columns of the landmark), so
//! the covariance of innovations `a` and `b` is
//! `S_ab = H_xa Pxx H_xb^T + H_xa P_x,lb H_lb^T + H_la P_la,x H_xb^T + H_la P_la,lb H_lb^T
//! (+ R when a and b are the same observation)`,
//! *Probabilistic Robotics* table 10.1 line 16 with the sparse `H` of eq. 10.19. This is
//! the joint innovation covariance JCBB tests hypotheses with (Neira & Tardos 2001, eq. 9).

use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use slam_assoc::{JointInnovation, Pairing};
use slam_core::MeasurementLinearization;

use crate::covariance::Covariance;

/// A landmark the step's observations may be of, linearized at the predicted pose.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinearizedLandmark {
    /// Slot in the state (landmark `s` occupies state indices `3 + 2 s`, `4 + 2 s`).
    pub slot: usize,
    /// Prediction and Jacobians.
    pub lin: MeasurementLinearization,
}

/// The predicted covariance blocks an update needs: the pose block, the pose-landmark
/// cross covariances (predicted, not yet written) and the unchanged landmark blocks.
pub(crate) struct PredictedBlocks<'a> {
    /// Predicted pose covariance.
    pub pxx: Matrix3<f64>,
    /// Predicted `P_x,l`, 3 x (dim - 3) row-major.
    pub cross: &'a [f64],
    /// The covariance before the step (landmark blocks are unchanged by the prediction).
    pub cov: &'a Covariance,
    /// Candidates, indexed like the association problem's candidates.
    pub landmarks: &'a [LinearizedLandmark],
    /// Measurement noise `R`, added where both pairings are the same observation.
    pub noise: Matrix2<f64>,
}

impl PredictedBlocks<'_> {
    /// `P_x,l` of slot `s`, 3x2.
    fn cross_block(&self, slot: usize) -> Matrix3x2<f64> {
        let m = self.cov.dim() - 3;
        Matrix3x2::from_fn(|r, c| self.cross[r * m + 2 * slot + c])
    }

    /// `S_ab` for candidates `ca`, `cb` (`same_observation` adds `R`).
    pub fn block(&self, ca: usize, cb: usize, same_observation: bool) -> Matrix2<f64> {
        let (a, b) = (&self.landmarks[ca], &self.landmarks[cb]);
        let (hxa, hla) = (a.lin.jac_pose, a.lin.jac_landmark);
        let (hxb, hlb) = (b.lin.jac_pose, b.lin.jac_landmark);
        let ca_cross = self.cross_block(a.slot);
        let cb_cross = self.cross_block(b.slot);
        let pab = self.cov.block::<2, 2>(3 + 2 * a.slot, 3 + 2 * b.slot);
        let mut s = hxa * self.pxx * hxb.transpose()
            + hxa * cb_cross * hlb.transpose()
            + hla * ca_cross.transpose() * hxb.transpose()
            + hla * pab * hlb.transpose();
        if same_observation {
            s += self.noise;
        }
        s
    }

    /// The innovation covariance of one candidate, symmetrized.
    pub fn individual(&self, c: usize) -> Matrix2<f64> {
        slam_core::symmetrize(&self.block(c, c, true))
    }
}

impl JointInnovation for PredictedBlocks<'_> {
    /// `S_ab` ([`PredictedBlocks::block`]), the pairing's own symmetrized for `a == b`.
    fn covariance(&self, a: &Pairing, b: &Pairing) -> Matrix2<f64> {
        if a == b {
            self.individual(a.candidate)
        } else {
            self.block(a.candidate, b.candidate, a.observation == b.observation)
        }
    }
}
