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

    /// How far apart the sensor at `pose` sees this landmark `a` and `other` `b`: the squared
    /// Mahalanobis distance `d^2 = D^T (S_a + S_b)^-1 D` of the difference
    /// `D = h(x, l_a) - h(x, l_b)` of their predicted measurements (angles wrapped by the
    /// model), each `S = H Sigma H^T + Q`: the covariance of the difference of two
    /// measurements, one of each. Below a chi-square gate (2 degrees of freedom) what the
    /// sensor reports of one could have been a report of the other. A matrix that cannot
    /// be inverted is an error naming it.
    pub fn measurement_distance(&self, other: &Self, model: &dyn MeasurementModel, pose: &Pose2) -> Result<f64> {
        let a = model.linearize(pose, &self.mean)?;
        let b = model.linearize(pose, &other.mean)?;
        let q = model.noise();
        let d = model.innovation(&a.z, &b.z);
        let s = a.jac_landmark * self.covariance * a.jac_landmark.transpose()
            + b.jac_landmark * other.covariance * b.jac_landmark.transpose()
            + q * 2.0;
        let s_inv = symmetrize(&s)
            .try_inverse()
            .ok_or_else(|| CoreError::NotPositiveDefinite {
                what: "covariance of two landmarks' measurement difference".into(),
            })?;
        Ok(d.dot(&(s_inv * d)))
    }

    /// This landmark and `other` as one point: the product of the two Gaussians,
    /// `Sigma = (Sigma_a^-1 + Sigma_b^-1)^-1` and `mu = Sigma (Sigma_a^-1 mu_a + Sigma_b^-1
    /// mu_b)` (the information form of the Kalman update, Maybeck 1979, section 5.7), exact
    /// when the two were estimated from disjoint measurements of one point from known poses.
    /// A covariance that cannot be inverted is an error naming it.
    pub fn fused(&self, other: &Self) -> Result<Self> {
        let not_pd = || CoreError::NotPositiveDefinite {
            what: "landmark covariance (fusing two landmarks)".into(),
        };
        let info_a = self.covariance.try_inverse().ok_or_else(not_pd)?;
        let info_b = other.covariance.try_inverse().ok_or_else(not_pd)?;
        let covariance = symmetrize(&(info_a + info_b).try_inverse().ok_or_else(not_pd)?);
        let mean = covariance * (info_a * self.mean.coords + info_b * other.mean.coords);
        if !mean.iter().all(|v| v.is_finite()) {
            return Err(not_pd());
        }
        Ok(Self {
            mean: Point2::from(mean),
            covariance,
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
    fn fusing_two_landmarks_is_the_information_weighted_mean() {
        // Diagonal covariances: each axis is a scalar product of Gaussians, mean
        // (m1 / p1 + m2 / p2) / (1 / p1 + 1 / p2), variance 1 / (1 / p1 + 1 / p2).
        let a = LandmarkGaussian {
            mean: Point2::new(1.0, 2.0),
            covariance: Matrix2::new(0.04, 0.0, 0.0, 0.01),
        };
        let b = LandmarkGaussian {
            mean: Point2::new(1.3, 1.8),
            covariance: Matrix2::new(0.01, 0.0, 0.0, 0.03),
        };
        let f = a.fused(&b).unwrap();
        let axis = |m1: f64, p1: f64, m2: f64, p2: f64| {
            ((m1 / p1 + m2 / p2) / (1.0 / p1 + 1.0 / p2), 1.0 / (1.0 / p1 + 1.0 / p2))
        };
        let (x, vx) = axis(1.0, 0.04, 1.3, 0.01);
        let (y, vy) = axis(2.0, 0.01, 1.8, 0.03);
        assert!((f.mean - Point2::new(x, y)).norm() < 1e-12, "{f:?}");
        assert!((f.covariance - Matrix2::new(vx, 0.0, 0.0, vy)).abs().max() < 1e-15);
        // Symmetric in its arguments.
        let g = b.fused(&a).unwrap();
        assert!((g.mean - f.mean).norm() < 1e-12);
        let singular = LandmarkGaussian {
            covariance: Matrix2::zeros(),
            ..a
        };
        let err = singular.fused(&b).unwrap_err();
        assert!(err.to_string().contains("fusing two landmarks"), "{err}");
    }

    #[test]
    fn measurement_distance_of_two_landmarks_at_one_range_is_their_bearing_gap() {
        // Two exactly known landmarks at range 3 from a sensor at the origin, bearings 0 and
        // 0.1: the measurements differ by (0, 0.1), each with noise Q, so
        // d^2 = 0.1^2 / (2 sigma_b^2).
        let model = RangeBearing::new(0.15, 0.05).unwrap();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let at = |b: f64| LandmarkGaussian {
            mean: Point2::new(3.0 * b.cos(), 3.0 * b.sin()),
            covariance: Matrix2::zeros(),
        };
        let d2 = at(0.0).measurement_distance(&at(0.1), &model, &pose).unwrap();
        assert!((d2 - 0.01 / (2.0 * 0.05 * 0.05)).abs() < 1e-9, "{d2}");
        // Across the bearing wrap: -pi + 0.05 and pi - 0.05 are 0.1 apart, not 2 pi - 0.1.
        let wrapped = at(std::f64::consts::PI - 0.05)
            .measurement_distance(&at(-std::f64::consts::PI + 0.05), &model, &pose)
            .unwrap();
        assert!((wrapped - d2).abs() < 1e-6, "{wrapped} vs {d2}");
        // Landmark uncertainty widens S: an isotropic 0.01 m^2 adds 0.01 / 3^2 rad^2 of
        // bearing variance for each landmark (H Sigma H^T = 0.01 diag(1, 1 / r^2)).
        let loose = |b: f64| LandmarkGaussian {
            covariance: Matrix2::identity() * 0.01,
            ..at(b)
        };
        let d2_loose = loose(0.0).measurement_distance(&loose(0.1), &model, &pose).unwrap();
        let expected = 0.01 / (2.0 * 0.05 * 0.05 + 2.0 * 0.01 / 9.0);
        assert!(
            (d2_loose - expected).abs() < 1e-9 * expected,
            "{d2_loose} vs {expected}"
        );
    }

    #[test]
    fn measurement_distance_matches_finite_differences_off_the_axes() {
        // Different ranges and bearings, correlated covariances, a turned pose: the predicted
        // measurements (range, bearing) written out here, H by central differences of them,
        // d^2 = D^T (H_a P_a H_a^T + H_b P_b H_b^T + 2 Q)^-1 D.
        let model = RangeBearing::new(0.15, 0.05).unwrap();
        let pose = Pose2::new(0.4, -0.3, 0.7);
        let h = |l: &Point2| {
            let (dx, dy) = (l.x - pose.x, l.y - pose.y);
            Vector2::new(dx.hypot(dy), dy.atan2(dx) - pose.theta)
        };
        let jac = |l: &Point2| {
            let e = 1e-6;
            let mut m = Matrix2::zeros();
            for k in 0..2 {
                let mut plus = *l;
                let mut minus = *l;
                plus[k] += e;
                minus[k] -= e;
                m.set_column(k, &((h(&plus) - h(&minus)) / (2.0 * e)));
            }
            m
        };
        let a = LandmarkGaussian {
            mean: Point2::new(2.9, 1.6),
            covariance: Matrix2::new(0.02, 0.006, 0.006, 0.01),
        };
        let b = LandmarkGaussian {
            mean: Point2::new(3.2, 1.9),
            covariance: Matrix2::new(0.004, -0.001, -0.001, 0.009),
        };
        let d = h(&a.mean) - h(&b.mean);
        let (ha, hb) = (jac(&a.mean), jac(&b.mean));
        let s = ha * a.covariance * ha.transpose() + hb * b.covariance * hb.transpose() + 2.0 * model.noise();
        let expected = d.dot(&(s.try_inverse().unwrap() * d));
        let d2 = a.measurement_distance(&b, &model, &pose).unwrap();
        assert!((d2 - expected).abs() < 1e-6 * expected, "{d2} vs {expected}");
        assert!((b.measurement_distance(&a, &model, &pose).unwrap() - d2).abs() < 1e-12);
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
