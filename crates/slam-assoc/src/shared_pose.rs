//! Joint innovation covariance through one uncertain pose shared by the candidates.

use nalgebra::{Matrix2, Matrix2x3, Matrix3};

use crate::problem::{JointInnovation, Pairing};

/// How the pose error of two candidates' predictions is correlated: the covariance
/// `P_ab` of the pose error that candidates with anchors `a` and `b` share.
pub trait PoseCorrelation {
    /// What a candidate's pose error is relative to.
    type Anchor: Copy;
    /// `P_ab`, the shared part of the pose error of candidates anchored at `a` and `b`
    /// (`P_aa` is the whole pose error of a candidate anchored at `a`).
    fn shared(&self, a: &Self::Anchor, b: &Self::Anchor) -> Matrix3<f64>;
}

/// One pose covariance `P` shared whole by every candidate (the landmarks of one EKF
/// particle given its sampled pose): `P_ab = P`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnePose(pub Matrix3<f64>);

impl PoseCorrelation for OnePose {
    type Anchor = ();
    fn shared(&self, _: &(), _: &()) -> Matrix3<f64> {
        self.0
    }
}

/// What one candidate landmark contributes to [`SharedPoseInnovation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SharedPoseTerm<A> {
    /// `H_x`, the measurement Jacobian with respect to the pose.
    pub jac_pose: Matrix2x3<f64>,
    /// `H_l Sigma_l H_l^T`, the candidate's own landmark uncertainty in measurement space.
    pub landmark: Matrix2<f64>,
    /// What its pose error is relative to ([`PoseCorrelation::Anchor`]).
    pub anchor: A,
}

/// The joint innovation covariance of pairings whose landmarks are mutually independent
/// given the pose, and whose pose errors are correlated as `correlation` says: the 2x2 block
/// of pairings `a` (observation `i_a`, candidate `c_a`) and `b` is
/// `S_ab = H_x,a P_ab H_x,b^T + [c_a = c_b] H_l Sigma_l H_l^T + [i_a = i_b] Q`
/// (the joint compatibility test of Neira & Tardos, *Data association in stochastic mapping
/// using the joint compatibility test*, IEEE T-RA 17(6), 2001, eq. 9, with a block-diagonal
/// map covariance). One pose shared whole ([`OnePose`]) is a FastSLAM particle with the
/// pose uncertainty of its proposal; a pose error that depends on when each landmark was
/// last seen is the graph front end's odometry chain.
#[derive(Debug, Clone, PartialEq)]
pub struct SharedPoseInnovation<C: PoseCorrelation> {
    /// How the candidates' pose errors are correlated.
    pub correlation: C,
    /// The measurement noise `Q`.
    pub noise: Matrix2<f64>,
    /// One term per candidate, in the candidates' order.
    pub terms: Vec<SharedPoseTerm<C::Anchor>>,
}

impl<C: PoseCorrelation> SharedPoseInnovation<C> {
    /// The block `S_ab` of candidates `a` and `b`; `same` when both are one pairing.
    fn block(&self, a: usize, b: usize, same: bool) -> Matrix2<f64> {
        let (ta, tb) = (&self.terms[a], &self.terms[b]);
        let mut s = ta.jac_pose * self.correlation.shared(&ta.anchor, &tb.anchor) * tb.jac_pose.transpose();
        if a == b {
            s += ta.landmark;
        }
        if same {
            s += self.noise;
        }
        s
    }

    /// `H_x P_cc H_x^T`, the part of candidate `c`'s innovation covariance due to the pose.
    pub fn pose_part(&self, c: usize) -> Matrix2<f64> {
        let t = &self.terms[c];
        t.jac_pose * self.correlation.shared(&t.anchor, &t.anchor) * t.jac_pose.transpose()
    }

    /// `S_c = H_x P_cc H_x^T + H_l Sigma_l H_l^T + Q` of candidate `c`, symmetrized.
    pub fn innovation_covariance(&self, c: usize) -> Matrix2<f64> {
        slam_core::symmetrize(&self.block(c, c, true))
    }
}

impl<C: PoseCorrelation> JointInnovation for SharedPoseInnovation<C> {
    /// `S_ab` of the pairings' candidates (with `Q` when they share the observation), the
    /// candidate's own symmetrized one for `a == b`.
    fn covariance(&self, a: &Pairing, b: &Pairing) -> Matrix2<f64> {
        if a == b {
            self.innovation_covariance(a.candidate)
        } else {
            self.block(a.candidate, b.candidate, a.observation == b.observation)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, Vector3};

    #[test]
    fn the_joint_matrix_is_the_covariance_of_stacked_innovations_through_one_pose() {
        // Innovations nu_a = H_a e + w_a with e ~ N(0, P) shared and w_a ~ N(0, S_a)
        // independent: Cov(nu) = H P H^T + blockdiag(S_a), built here directly.
        let p = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.0025)) + Matrix3::from_element(0.001);
        let terms = vec![
            SharedPoseTerm {
                jac_pose: Matrix2x3::new(-0.8, -0.6, 0.0, 0.03, -0.04, -1.0),
                landmark: Matrix2::new(0.2, 0.01, 0.01, 0.003),
                anchor: (),
            },
            SharedPoseTerm {
                jac_pose: Matrix2x3::new(0.6, -0.8, 0.0, 0.02, 0.05, -1.0),
                landmark: Matrix2::new(0.5, -0.02, -0.02, 0.004),
                anchor: (),
            },
            SharedPoseTerm {
                jac_pose: Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 0.1, -1.0),
                landmark: Matrix2::new(0.1, 0.0, 0.0, 0.001),
                anchor: (),
            },
        ];
        let noise = Matrix2::new(0.01, 0.0, 0.0, 0.0004);
        let joint = SharedPoseInnovation {
            correlation: OnePose(p),
            noise,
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
                .copy_from(&(terms[pr.candidate].landmark + noise));
        }
        let p_dyn = DMatrix::from_column_slice(3, 3, p.as_slice());
        let expected = &h * p_dyn * h.transpose() + private;
        assert!((&s - &expected).abs().max() < 1e-15, "{s} vs {expected}");
        let x = DVector::from_vec(vec![1.0, -2.0, 0.5, 3.0]);
        assert!(x.dot(&(&s * &x)) > 0.0);
    }
}
