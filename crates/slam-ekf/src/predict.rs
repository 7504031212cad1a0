//! The EKF prediction, touching only the pose block and the pose-landmark cross
//! covariances: with `F = diag(G, I)`, `F P F^T + Q` changes `Pxx -> G Pxx G^T + Q` and
//! `P_x,l -> G P_x,l` and leaves the landmark block alone, O(n) instead of O(n^2)
//! (*Probabilistic Robotics* table 10.1 lines 3-7; Bailey et al., *Consistency of the
//! EKF-SLAM algorithm*, IROS 2006, eq. 3).

use nalgebra::Matrix3;
use slam_core::{Control, MotionModel, Pose2};

use crate::covariance::Covariance;
use crate::error::{Result, at};
use crate::noise::check_semidefinite;

/// The predicted pose, pose covariance and cross covariances, computed without writing
/// the filter state (so a later failure in the step leaves the state untouched).
#[derive(Debug, Clone)]
pub(crate) struct PredictedPose {
    /// Predicted pose.
    pub pose: Pose2,
    /// Predicted pose covariance.
    pub pxx: Matrix3<f64>,
    /// Predicted `P_x,l`, 3 x (dim - 3), row-major.
    pub cross: Vec<f64>,
}

/// The covariance blocks of the current state, as a "prediction" that changes nothing.
pub(crate) fn unchanged(pose: Pose2, cov: &Covariance) -> PredictedPose {
    let m = cov.dim() - 3;
    let mut cross = Vec::with_capacity(3 * m);
    for r in 0..3 {
        cross.extend_from_slice(&cov.row(r)[3..]);
    }
    PredictedPose {
        pose,
        pxx: cov.block::<3, 3>(0, 0),
        cross,
    }
}

/// A known pose with zero covariance and no correlation (mapping with known poses).
pub(crate) fn known(pose: Pose2, cov: &Covariance) -> PredictedPose {
    PredictedPose {
        pose,
        pxx: Matrix3::zeros(),
        cross: vec![0.0; 3 * (cov.dim() - 3)],
    }
}

/// Predict with `control`: `x' = g(x, u)`, `Pxx' = G Pxx G^T + V M V^T`, `P_x,l' = G P_x,l`.
/// With `first_estimate` (the pose predicted for the start of this motion, before its
/// update), `G` is the first-estimates Jacobian of the FEJ-EKF.
pub(crate) fn predict(
    motion: &dyn MotionModel,
    pose: &Pose2,
    cov: &Covariance,
    control: &Control,
    first_estimate: Option<&Pose2>,
    step: usize,
) -> Result<PredictedPose> {
    let lin = motion
        .linearize(pose, control)
        .map_err(at(format!("step {step} prediction")))?;
    let m_noise = motion
        .control_covariance(control)
        .map_err(at(format!("step {step} control noise")))?;
    check_semidefinite(|| format!("control noise covariance at step {step}"), &m_noise)?;
    let q = &lin.jac_control * m_noise * lin.jac_control.transpose();
    let g = match first_estimate {
        Some(prior) => motion.first_estimates_pose_jacobian(&lin, prior),
        None => lin.jac_pose,
    };
    let p = g * cov.block::<3, 3>(0, 0) * g.transpose() + Matrix3::from_fn(|i, j| q[(i, j)]);
    let pxx = slam_core::symmetrize(&p);
    let m = cov.dim() - 3;
    let mut cross = vec![0.0; 3 * m];
    let rows = [&cov.row(0)[3..], &cov.row(1)[3..], &cov.row(2)[3..]];
    for k in 0..3 {
        let out = &mut cross[k * m..(k + 1) * m];
        let (g0, g1, g2) = (g[(k, 0)], g[(k, 1)], g[(k, 2)]);
        for (q, o) in out.iter_mut().enumerate() {
            *o = g0 * rows[0][q] + g1 * rows[1][q] + g2 * rows[2][q];
        }
    }
    Ok(PredictedPose {
        pose: lin.pose,
        pxx,
        cross,
    })
}

/// Write a prediction into the state.
pub(crate) fn commit(mean: &mut [f64], cov: &mut Covariance, predicted: &PredictedPose) {
    mean[0] = predicted.pose.x;
    mean[1] = predicted.pose.y;
    mean[2] = predicted.pose.theta;
    let m = cov.dim() - 3;
    for r in 0..3 {
        for c in 0..3 {
            cov.set(r, c, predicted.pxx[(r, c)]);
        }
        cov.row_mut(r)[3..].copy_from_slice(&predicted.cross[r * m..(r + 1) * m]);
    }
    for q in 0..m {
        for r in 0..3 {
            cov.set(3 + q, r, predicted.cross[r * m + q]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use slam_core::VelocityMotion;

    /// The O(n) prediction equals the dense `F P F^T + Q` with `F = diag(G, I)`.
    #[test]
    fn prediction_equals_dense_f_p_ft() {
        let n = 3 + 2 * 3;
        let a = DMatrix::from_fn(n, n, |r, c| ((r * 7 + c * 3) % 11) as f64 / 11.0 - 0.4);
        let p = &a * a.transpose() + DMatrix::identity(n, n) * 0.05;
        let mut cov = Covariance::zeros(n, n);
        for r in 0..n {
            for c in 0..n {
                cov.set(r, c, p[(r, c)]);
            }
        }
        let motion = VelocityMotion::new(0.3, 0.1).unwrap();
        let pose = Pose2::new(1.0, -2.0, 0.7);
        let u = Control::Velocity {
            v: 1.5,
            omega: 0.4,
            dt: 0.2,
        };
        let lin = motion.linearize(&pose, &u).unwrap();
        let mut f = DMatrix::identity(n, n);
        f.view_mut((0, 0), (3, 3)).copy_from(&lin.jac_pose);
        let mut q = DMatrix::zeros(n, n);
        q.view_mut((0, 0), (3, 3))
            .copy_from(&motion.state_noise(&pose, &u).unwrap());
        let expected = &f * &p * f.transpose() + q;
        let predicted = predict(&motion, &pose, &cov, &u, None, 0).unwrap();
        let mut mean = vec![0.0; n];
        commit(&mut mean, &mut cov, &predicted);
        let got = DMatrix::from_row_slice(n, n, &cov.to_dense());
        assert!((got - expected).abs().max() < 1e-12);
        assert_eq!(Pose2::new(mean[0], mean[1], mean[2]), lin.pose);
    }
}
