//! A particle's landmark: a 2x2 EKF conditioned on the particle's path (Montemerlo et al.
//! 2002, section 3.3): initialization from the inverse measurement model, the update in
//! Joseph form, and the Gaussian log-likelihood of an innovation that weighs particles.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use slam_core::{LandmarkId, MeasurementModel, Observation, Point2, Pose2, symmetrize};

use crate::error::{FastSlamError, Result};

/// One landmark's EKF inside one particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkFilter {
    /// Mean position.
    pub mean: Point2,
    /// 2x2 covariance.
    pub covariance: Matrix2<f64>,
    /// The observation id it was created for, when known.
    pub id: Option<LandmarkId>,
    /// Existence count (negative evidence).
    pub existence: i32,
}

/// `ln N(nu; 0, S)` for a 2x2 S, or an error naming S when it is not positive definite.
pub(crate) fn log_normal2(nu: &Vector2<f64>, s: &Matrix2<f64>) -> Result<f64> {
    let det = s.determinant();
    let inv = s
        .try_inverse()
        .filter(|_| det > 0.0 && det.is_finite())
        .ok_or_else(|| {
            FastSlamError::Core(slam_core::CoreError::NotPositiveDefinite {
                what: "landmark innovation covariance S".into(),
            })
        })?;
    Ok(-0.5 * nu.dot(&(inv * nu)) - (2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln())
}

/// The 2x2 EKF update of landmark `key` (filter `lm`) by `z` from `pose`, Joseph form
/// `(I - K H) Sigma (I - K H)^T + K Q K^T` (Bucy & Joseph 1968); its existence count goes up
/// by one.
pub(crate) fn updated_landmark(
    measurement: &dyn MeasurementModel,
    pose: &Pose2,
    key: u64,
    lm: &LandmarkFilter,
    z: &Vector2<f64>,
) -> Result<LandmarkFilter> {
    let lin = measurement.linearize(pose, &lm.mean)?;
    let h = lin.jac_landmark;
    let q = measurement.noise();
    let s = symmetrize(&(h * lm.covariance * h.transpose() + q));
    kalman_update(lm, key, &h, &s, &measurement.innovation(z, &lin.z), &q)
}

/// [`updated_landmark`] from a linearization already made at the same pose and landmark
/// mean: the Jacobian `h = dh/dl`, the innovation covariance `s = H Sigma H^T + Q`
/// (symmetrized) and the innovation `nu`.
pub(crate) fn kalman_update(
    lm: &LandmarkFilter,
    key: u64,
    h: &Matrix2<f64>,
    s: &Matrix2<f64>,
    nu: &Vector2<f64>,
    q: &Matrix2<f64>,
) -> Result<LandmarkFilter> {
    let s_inv = s.try_inverse().ok_or_else(|| {
        FastSlamError::Core(slam_core::CoreError::NotPositiveDefinite {
            what: format!("innovation covariance of landmark {key}"),
        })
    })?;
    let k = lm.covariance * h.transpose() * s_inv;
    let i_kh = Matrix2::identity() - k * h;
    Ok(LandmarkFilter {
        mean: lm.mean + k * nu,
        covariance: symmetrize(&(i_kh * lm.covariance * i_kh.transpose() + k * q * k.transpose())),
        existence: lm.existence.saturating_add(1),
        ..*lm
    })
}

/// A landmark initialised from the inverse measurement model at `pose`: mean `g(x, z)`,
/// covariance `G_z Q G_z^T`, existence count `existence`.
pub(crate) fn initial_landmark(
    measurement: &dyn MeasurementModel,
    pose: &Pose2,
    o: &Observation,
    existence: i32,
) -> Result<LandmarkFilter> {
    let inv = measurement.inverse(pose, &o.z)?;
    let q = measurement.noise();
    Ok(LandmarkFilter {
        mean: inv.landmark,
        covariance: symmetrize(&(inv.jac_measurement * q * inv.jac_measurement.transpose())),
        id: o.id,
        existence,
    })
}
