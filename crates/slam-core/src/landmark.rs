//! A point landmark's position as a 2-D Gaussian, estimated with the robot pose held fixed:
//! the landmark EKF of FastSLAM (Montemerlo et al., *FastSLAM: A factored solution to the
//! simultaneous localization and mapping problem*, AAAI 2002, sec. 3.3) and the landmark
//! marginal that the graph front end gates with between solves.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::gaussian::symmetrize;
use crate::measurement::MeasurementModel;
use crate::pose::{Point2, Pose2};

/// A landmark position `N(mean, covariance)` conditioned on the robot poses it was seen
/// from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkGaussian {
    /// Mean position.
    pub mean: Point2,
    /// 2x2 covariance.
    pub covariance: Matrix2<f64>,
}

/// One measurement linearized at a landmark's mean: what [`LandmarkGaussian::updated_by`]
/// needs, and what a caller that weighs the measurement (a particle's importance weight)
/// reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkInnovation {
    /// `H = dh/dl`, the measurement Jacobian with respect to the landmark.
    pub jac_landmark: Matrix2<f64>,
    /// The innovation `nu = z - h(x, l)` (angles wrapped by the model).
    pub innovation: Vector2<f64>,
    /// Its covariance `S = H Sigma H^T + Q`, symmetrized.
    pub covariance: Matrix2<f64>,
    /// The measurement noise `Q`.
    pub noise: Matrix2<f64>,
}

impl LandmarkGaussian {
    /// The landmark first seen as `z` from `pose`, from the inverse measurement model
    /// `l = g(x, z)`: mean `g(x, z)`, covariance `G_z Q G_z^T` with `G_z = dg/dz`
    /// (Montemerlo et al. 2002, sec. 3.3; Thrun, Burgard & Fox, *Probabilistic Robotics*,
    /// 2005, table 13.1 line 16).
    pub fn from_measurement(model: &dyn MeasurementModel, pose: &Pose2, z: &Vector2<f64>) -> Result<Self> {
        let inv = model.inverse(pose, z)?;
        let q = model.noise();
        Ok(Self {
            mean: inv.landmark,
            covariance: symmetrize(&(inv.jac_measurement * q * inv.jac_measurement.transpose())),
        })
    }

    /// Measurement `z` from `pose` linearized at the mean: `H`, `nu` and `S`.
    pub fn innovation(
        &self,
        model: &dyn MeasurementModel,
        pose: &Pose2,
        z: &Vector2<f64>,
    ) -> Result<LandmarkInnovation> {
        let lin = model.linearize(pose, &self.mean)?;
        let h = lin.jac_landmark;
        let q = model.noise();
        Ok(LandmarkInnovation {
            jac_landmark: h,
            innovation: model.innovation(z, &lin.z),
            covariance: symmetrize(&(h * self.covariance * h.transpose() + q)),
            noise: q,
        })
    }

    /// The EKF update by one linearized measurement: gain `K = Sigma H^T S^-1`, mean
    /// `mu + K nu`, covariance in Joseph form `(I - K H) Sigma (I - K H)^T + K Q K^T`
    /// (Bucy & Joseph 1968), which stays symmetric positive semi-definite under rounding.
    /// `S` that cannot be inverted is an error naming it.
    pub fn updated_by(&self, innovation: &LandmarkInnovation) -> Result<Self> {
        let LandmarkInnovation {
            jac_landmark: h,
            innovation: nu,
            covariance: s,
            noise: q,
        } = innovation;
        let s_inv = s.try_inverse().ok_or_else(|| CoreError::NotPositiveDefinite {
            what: "landmark innovation covariance S".into(),
        })?;
        let k = self.covariance * h.transpose() * s_inv;
        let i_kh = Matrix2::identity() - k * h;
        Ok(Self {
            mean: self.mean + k * nu,
            covariance: symmetrize(&(i_kh * self.covariance * i_kh.transpose() + k * q * k.transpose())),
        })
    }

    /// [`LandmarkGaussian::innovation`] then [`LandmarkGaussian::updated_by`].
    pub fn updated(&self, model: &dyn MeasurementModel, pose: &Pose2, z: &Vector2<f64>) -> Result<Self> {
        self.updated_by(&self.innovation(model, pose, z)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measurement::RangeBearing;

    #[test]
    fn the_joseph_update_is_the_information_form_sum() {
        // With the pose held fixed, one update adds H^T Q^-1 H to the information and the
        // mean is the information-weighted least-squares point: check both against the
        // information form, computed independently.
        let model = RangeBearing::new(0.3, 0.05).unwrap();
        let pose = Pose2::new(1.0, -2.0, 0.4);
        let first = LandmarkGaussian::from_measurement(&model, &pose, &Vector2::new(5.0, 0.3)).unwrap();
        let lin = model.linearize(&pose, &first.mean).unwrap();
        let q_inv = model.noise().try_inverse().unwrap();
        let info0 = lin.jac_landmark.transpose() * q_inv * lin.jac_landmark;
        assert!((first.covariance.try_inverse().unwrap() - info0).abs().max() < 1e-9 * info0.abs().max());

        let second_pose = Pose2::new(3.0, 1.0, -0.2);
        let z = Vector2::new(4.2, -0.1);
        let updated = first.updated(&model, &second_pose, &z).unwrap();
        let lin = model.linearize(&second_pose, &first.mean).unwrap();
        let info1 = info0 + lin.jac_landmark.transpose() * q_inv * lin.jac_landmark;
        let expected = info1.try_inverse().unwrap();
        assert!(
            (updated.covariance - expected).abs().max() < 1e-12,
            "{updated:?} vs {expected}"
        );
        // Mean: mu + Sigma_1 H^T Q^-1 nu (the information-form gain).
        let nu = model.innovation(&z, &lin.z);
        let mean = first.mean + expected * lin.jac_landmark.transpose() * q_inv * nu;
        assert!((updated.mean - mean).norm() < 1e-12);
    }

    #[test]
    fn a_singular_innovation_covariance_is_refused_by_name() {
        let lm = LandmarkGaussian {
            mean: Point2::new(1.0, 0.0),
            covariance: Matrix2::zeros(),
        };
        let bad = LandmarkInnovation {
            jac_landmark: Matrix2::identity(),
            innovation: Vector2::zeros(),
            covariance: Matrix2::zeros(),
            noise: Matrix2::zeros(),
        };
        let err = lm.updated_by(&bad).unwrap_err();
        assert!(err.to_string().contains("landmark innovation covariance S"), "{err}");
    }
}
