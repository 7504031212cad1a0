//! Joint innovation covariance through one shared, uncertain pose.

use nalgebra::{DMatrix, Matrix2, Matrix2x3, Matrix3};

use crate::problem::{JointInnovation, Pairing};

/// What one candidate landmark contributes to [`SharedPoseInnovation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SharedPoseTerm {
    /// `H_x`, the measurement Jacobian with respect to the pose.
    pub jac_pose: Matrix2x3<f64>,
    /// The part of the innovation covariance that is the candidate's own,
    /// `H_l Sigma_l H_l^T + Q` (landmark and measurement noise).
    pub independent: Matrix2<f64>,
}

/// The joint innovation covariance of pairings whose landmarks are mutually independent
/// given one pose with covariance `P` (a FastSLAM particle's landmark filters, with the
/// pose uncertainty of its proposal): the 2x2 block of pairings `a` and `b` is
/// `S_ab = H_x,a P H_x,b^T + [a = b] (H_l Sigma_l H_l^T + Q)_a`, the pose-shared form of
/// Neira & Tardos, *Data association in stochastic mapping using the joint compatibility
/// test*, IEEE T-RA 17(6), 2001, eq. 9, with a block-diagonal map covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct SharedPoseInnovation {
    /// The shared pose covariance `P`.
    pub pose_covariance: Matrix3<f64>,
    /// One term per candidate, in the candidates' order.
    pub terms: Vec<SharedPoseTerm>,
}

impl JointInnovation for SharedPoseInnovation {
    fn joint_innovation_covariance(&self, pairings: &[Pairing]) -> DMatrix<f64> {
        let n = pairings.len();
        let mut s = DMatrix::zeros(2 * n, 2 * n);
        for (a, pa) in pairings.iter().enumerate() {
            let ta = &self.terms[pa.candidate];
            let pose_a = ta.jac_pose * self.pose_covariance;
            for (b, pb) in pairings.iter().enumerate().skip(a) {
                let tb = &self.terms[pb.candidate];
                let mut block = pose_a * tb.jac_pose.transpose();
                if a == b {
                    block = slam_core::symmetrize(&block) + ta.independent;
                }
                s.fixed_view_mut::<2, 2>(2 * a, 2 * b).copy_from(&block);
                s.fixed_view_mut::<2, 2>(2 * b, 2 * a).copy_from(&block.transpose());
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DVector, Vector3};

    #[test]
    fn the_joint_matrix_is_the_covariance_of_stacked_innovations_through_one_pose() {
        // Innovations nu_a = H_a e + w_a with e ~ N(0, P) shared and w_a ~ N(0, S_a)
        // independent: Cov(nu) = H P H^T + blockdiag(S_a), built here directly.
        let p = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.0025)) + Matrix3::from_element(0.001);
        let terms = vec![
            SharedPoseTerm {
                jac_pose: Matrix2x3::new(-0.8, -0.6, 0.0, 0.03, -0.04, -1.0),
                independent: Matrix2::new(0.2, 0.01, 0.01, 0.003),
            },
            SharedPoseTerm {
                jac_pose: Matrix2x3::new(0.6, -0.8, 0.0, 0.02, 0.05, -1.0),
                independent: Matrix2::new(0.5, -0.02, -0.02, 0.004),
            },
            SharedPoseTerm {
                jac_pose: Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 0.1, -1.0),
                independent: Matrix2::new(0.1, 0.0, 0.0, 0.001),
            },
        ];
        let joint = SharedPoseInnovation {
            pose_covariance: p,
            terms: terms.clone(),
        };
        let pairings = [
            Pairing {
                observation: 0,
                candidate: 2,
            },
            Pairing {
                observation: 1,
                candidate: 0,
            },
        ];
        let s = joint.joint_innovation_covariance(&pairings);
        let mut h = DMatrix::zeros(4, 3);
        let mut private = DMatrix::zeros(4, 4);
        for (a, pr) in pairings.iter().enumerate() {
            h.fixed_view_mut::<2, 3>(2 * a, 0)
                .copy_from(&terms[pr.candidate].jac_pose);
            private
                .fixed_view_mut::<2, 2>(2 * a, 2 * a)
                .copy_from(&terms[pr.candidate].independent);
        }
        let p_dyn = DMatrix::from_column_slice(3, 3, p.as_slice());
        let expected = &h * p_dyn * h.transpose() + private;
        assert!((&s - &expected).abs().max() < 1e-15, "{s} vs {expected}");
        let x = DVector::from_vec(vec![1.0, -2.0, 0.5, 3.0]);
        assert!(x.dot(&(&s * &x)) > 0.0);
    }
}
