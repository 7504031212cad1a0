//! Factors: measurements that constrain one or two variables, each with an error function,
//! analytic Jacobians, an information matrix and an optional robust kernel.
//!
//! Jacobians are with respect to the additive coordinates `(x, y, theta)` of a pose and
//! `(x, y)` of a point, the parameterization g2o's `VertexSE2` / `VertexPointXY` update.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use slam_core::{Point2, Pose2, wrap_angle};

use crate::error::{GraphError, Result};
use crate::key::{Key, PointKey, PoseKey};
use crate::noise::Information;
use crate::robust::RobustKernel;

/// What a factor measures, and of which variables.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Measurement {
    /// A prior on a pose: `e = (x - x_p, y - y_p, wrap(theta - theta_p))`.
    PosePrior {
        /// The pose.
        pose: PoseKey,
        /// Its prior mean.
        prior: Pose2,
    },
    /// An SE(2) relative pose (odometry or loop closure), g2o `EDGE_SE2`:
    /// `E = Z^-1 (X_i^-1 X_j)`, `e = (E.x, E.y, wrap(E.theta))`.
    Between {
        /// Pose `i`.
        from: PoseKey,
        /// Pose `j`.
        to: PoseKey,
        /// `Z`, pose `j` measured in the frame of pose `i`.
        measured: Pose2,
    },
    /// A landmark position in the robot frame, g2o `EDGE_SE2_XY`: `e = R_i^T (l - t_i) - z`.
    PosePoint {
        /// The observing pose.
        pose: PoseKey,
        /// The landmark.
        point: PointKey,
        /// `z`, the landmark in the robot frame.
        measured: Point2,
    },
    /// Range and bearing of a landmark from a sensor mounted at `sensor` in the robot frame:
    /// with `S = X * sensor` and `d = R_S^T (l - t_S)`,
    /// `e = (|d| - range, wrap(atan2(d_y, d_x) - bearing))`.
    RangeBearing {
        /// The observing pose.
        pose: PoseKey,
        /// The landmark.
        point: PointKey,
        /// Measured range (m).
        range: f64,
        /// Measured bearing (rad).
        bearing: f64,
        /// Pose of the sensor in the robot frame (identity for a sensor at the origin).
        #[serde(default)]
        sensor: Pose2,
    },
}

/// The value of one variable, as handed to a factor's error function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Var {
    /// A pose.
    Pose(Pose2),
    /// A point.
    Point(Point2),
}

/// A factor's error and its Jacobians (unwhitened), padded to 3 rows and 3 columns.
/// Row `k >= dim` and columns beyond each variable's dimension are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorJacobians {
    /// The error `e`.
    pub error: Vector3<f64>,
    /// `de/dx_k` for the factor's variables in [`Factor::keys`] order.
    pub jacobians: [Matrix3<f64>; 2],
}

/// A factor: a measurement, its information and an optional robust kernel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Factor {
    measurement: Measurement,
    information: Information,
    robust: Option<RobustKernel>,
}

fn check_dim(what: impl Fn() -> String, info: &Information, dim: usize) -> Result<()> {
    if info.dim() == dim {
        Ok(())
    } else {
        Err(GraphError::InvalidParameter {
            name: "information".into(),
            reason: format!("{}: needs a {dim}x{dim} information, got {1}x{1}", what(), info.dim()),
        })
    }
}

fn finite(what: impl Fn() -> String, values: &[f64]) -> Result<()> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(GraphError::NonFinite { what: what(), value }),
        None => Ok(()),
    }
}

impl Factor {
    /// A factor from a measurement and an information matrix of the right dimension
    /// (3 for priors and between factors, 2 for the landmark factors).
    pub fn new(measurement: Measurement, information: Information) -> Result<Self> {
        let (dim, numbers): (usize, [f64; 3]) = match measurement {
            Measurement::PosePrior { prior, .. } => (3, [prior.x, prior.y, prior.theta]),
            Measurement::Between { measured, .. } => (3, [measured.x, measured.y, measured.theta]),
            Measurement::PosePoint { measured, .. } => (2, [measured.x, measured.y, 0.0]),
            Measurement::RangeBearing { range, bearing, .. } => (2, [range, bearing, 0.0]),
        };
        let what = || format!("{measurement:?}");
        check_dim(what, &information, dim)?;
        finite(what, &numbers)?;
        Ok(Self {
            measurement,
            information,
            robust: None,
        })
    }

    /// Prior on a pose.
    pub fn pose_prior(pose: PoseKey, prior: Pose2, information: Information) -> Result<Self> {
        Self::new(Measurement::PosePrior { pose, prior }, information)
    }

    /// SE(2) between factor.
    pub fn between(from: PoseKey, to: PoseKey, measured: Pose2, information: Information) -> Result<Self> {
        Self::new(Measurement::Between { from, to, measured }, information)
    }

    /// Landmark position in the robot frame.
    pub fn pose_point(pose: PoseKey, point: PointKey, measured: Point2, information: Information) -> Result<Self> {
        Self::new(Measurement::PosePoint { pose, point, measured }, information)
    }

    /// Landmark range and bearing from a sensor at the robot origin.
    pub fn range_bearing(
        pose: PoseKey,
        point: PointKey,
        range: f64,
        bearing: f64,
        information: Information,
    ) -> Result<Self> {
        Self::range_bearing_from(pose, point, range, bearing, Pose2::identity(), information)
    }

    /// Landmark range and bearing from a sensor mounted at `sensor` in the robot frame
    /// (e.g. the Victoria Park laser, 3.78 m ahead of and 0.5 m beside the rear axle).
    pub fn range_bearing_from(
        pose: PoseKey,
        point: PointKey,
        range: f64,
        bearing: f64,
        sensor: Pose2,
        information: Information,
    ) -> Result<Self> {
        finite(
            || "range-bearing sensor offset".into(),
            &[sensor.x, sensor.y, sensor.theta],
        )?;
        Self::new(
            Measurement::RangeBearing {
                pose,
                point,
                range,
                bearing,
                sensor,
            },
            information,
        )
    }

    /// The same factor with a robust kernel (or none).
    pub fn with_robust(mut self, kernel: Option<RobustKernel>) -> Self {
        self.robust = kernel;
        self
    }

    /// The measurement.
    pub fn measurement(&self) -> &Measurement {
        &self.measurement
    }

    /// The information.
    pub fn information(&self) -> &Information {
        &self.information
    }

    /// The robust kernel, if any.
    pub fn robust(&self) -> Option<RobustKernel> {
        self.robust
    }

    /// Error dimension.
    pub fn dim(&self) -> usize {
        self.information.dim()
    }

    /// The variables, in the order the error function takes them.
    pub fn keys(&self) -> ([Key; 2], usize) {
        match self.measurement {
            Measurement::PosePrior { pose, .. } => ([Key::Pose(pose), Key::Pose(pose)], 1),
            Measurement::Between { from, to, .. } => ([Key::Pose(from), Key::Pose(to)], 2),
            Measurement::PosePoint { pose, point, .. } | Measurement::RangeBearing { pose, point, .. } => {
                ([Key::Pose(pose), Key::Point(point)], 2)
            }
        }
    }

    /// The error and its analytic Jacobians at the given variable values (in
    /// [`Factor::keys`] order; a variable of the wrong kind gives an error).
    pub fn error_jacobians(&self, vars: &[Var]) -> Result<ErrorJacobians> {
        let wrong = || GraphError::InvalidParameter {
            name: "vars".into(),
            reason: format!("{:?} got {vars:?}", self.measurement),
        };
        match (self.measurement, vars) {
            (Measurement::PosePrior { prior, .. }, [Var::Pose(x)]) => Ok(prior_error(x, &prior)),
            (Measurement::Between { measured, .. }, [Var::Pose(a), Var::Pose(b)]) => {
                Ok(between_error(a, b, &measured.inverse()))
            }
            (Measurement::PosePoint { measured, .. }, [Var::Pose(x), Var::Point(l)]) => {
                Ok(pose_point_error(x, l, &measured))
            }
            (
                Measurement::RangeBearing {
                    range, bearing, sensor, ..
                },
                [Var::Pose(x), Var::Point(l)],
            ) => Ok(range_bearing_error(x, l, range, bearing, &sensor)),
            _ => Err(wrong()),
        }
    }
}

/// Pose prior error and its (identity) Jacobian.
pub(crate) fn prior_error(x: &Pose2, prior: &Pose2) -> ErrorJacobians {
    ErrorJacobians {
        error: x.vector_difference(prior),
        jacobians: [Matrix3::identity(), Matrix3::zeros()],
    }
}

/// g2o `EdgeSE2` error `E = Z^-1 (X_i^-1 X_j)` given `Z^-1`; by the chain rule through
/// [`Pose2::between_with_jacobians`] and [`Pose2::compose_with_jacobians`].
pub(crate) fn between_error(xi: &Pose2, xj: &Pose2, z_inv: &Pose2) -> ErrorJacobians {
    let (d, j_i, j_j) = xi.between_with_jacobians(xj);
    let (e, _, j_d) = z_inv.compose_with_jacobians(&d);
    ErrorJacobians {
        error: Vector3::new(e.x, e.y, e.theta),
        jacobians: [j_d * j_i, j_d * j_j],
    }
}

fn pad_2x3(m: &nalgebra::Matrix2x3<f64>) -> Matrix3<f64> {
    let mut out = Matrix3::zeros();
    out.fixed_view_mut::<2, 3>(0, 0).copy_from(m);
    out
}

fn pad_2x2(m: &Matrix2<f64>) -> Matrix3<f64> {
    let mut out = Matrix3::zeros();
    out.fixed_view_mut::<2, 2>(0, 0).copy_from(m);
    out
}

/// g2o `EdgeSE2PointXY` error `R_i^T (l - t_i) - z`.
pub(crate) fn pose_point_error(x: &Pose2, l: &Point2, z: &Point2) -> ErrorJacobians {
    let (p, j_x, j_l) = x.transform_to_with_jacobians(l);
    let e = p.coords - z.coords;
    ErrorJacobians {
        error: Vector3::new(e[0], e[1], 0.0),
        jacobians: [pad_2x3(&j_x), pad_2x2(&j_l)],
    }
}

/// Range-bearing error; `d(|d|)/dd = d^T / |d|`, `d(atan2)/dd = (-d_y, d_x) / |d|^2`.
/// At range zero the bearing is undefined and the result is NaN, which the optimizer
/// reports with the factor.
pub(crate) fn range_bearing_error(x: &Pose2, l: &Point2, range: f64, bearing: f64, sensor: &Pose2) -> ErrorJacobians {
    let (s, j_s_x, _) = x.compose_with_jacobians(sensor);
    let (p, j_s, j_l) = s.transform_to_with_jacobians(l);
    let j_x = j_s * j_s_x;
    let d = p.coords;
    let r2 = d.norm_squared();
    let r = r2.sqrt();
    let dz = Matrix2::new(d[0] / r, d[1] / r, -d[1] / r2, d[0] / r2);
    let e = Vector2::new(r - range, wrap_angle(d[1].atan2(d[0]) - bearing));
    ErrorJacobians {
        error: Vector3::new(e[0], e[1], 0.0),
        jacobians: [pad_2x3(&(dz * j_x)), pad_2x2(&(dz * j_l))],
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DVector;
    use slam_core::numdiff::check_jacobian;

    use super::*;

    fn pose(v: &DVector<f64>, at: usize) -> Pose2 {
        Pose2::new(v[at], v[at + 1], v[at + 2])
    }

    fn check(factor: &Factor, x: DVector<f64>, angular: &[usize]) {
        let (keys, n) = factor.keys();
        let unpack = |v: &DVector<f64>| -> Vec<Var> {
            let mut at = 0;
            keys[..n]
                .iter()
                .map(|k| match k {
                    Key::Pose(_) => {
                        at += 3;
                        Var::Pose(pose(v, at - 3))
                    }
                    Key::Point(_) => {
                        at += 2;
                        Var::Point(Point2::new(v[at - 2], v[at - 1]))
                    }
                })
                .collect()
        };
        let ej = factor.error_jacobians(&unpack(&x)).unwrap();
        let dim = factor.dim();
        let mut col = 0;
        for (k, key) in keys[..n].iter().enumerate() {
            let vd = key.dim();
            let analytic = ej.jacobians[k].view((0, 0), (dim, vd)).into_owned();
            let c0 = col;
            let f = |dv: &DVector<f64>| {
                let mut full = x.clone();
                full.rows_mut(c0, vd).copy_from(dv);
                let e = factor.error_jacobians(&unpack(&full)).unwrap().error;
                DVector::from_iterator(dim, e.iter().take(dim).copied())
            };
            let x0 = x.rows(c0, vd).into_owned();
            check_jacobian(
                &format!("{:?} var {k}", factor.measurement()),
                f,
                &x0,
                angular,
                &analytic,
                1e-6,
            )
            .unwrap();
            col += vd;
        }
    }

    fn info3() -> Information {
        Information::pose(&Matrix3::new(10.0, 1.0, 0.5, 1.0, 20.0, 0.1, 0.5, 0.1, 50.0), "t").unwrap()
    }

    fn info2() -> Information {
        Information::point(&Matrix2::new(5.0, 0.3, 0.3, 2.0), "t").unwrap()
    }

    #[test]
    fn between_jacobians_match_finite_differences() {
        let f = Factor::between(PoseKey(0), PoseKey(1), Pose2::new(1.0, -0.4, 2.9), info3()).unwrap();
        check(&f, DVector::from_vec(vec![0.3, -1.2, 0.8, 2.0, 0.5, -2.9]), &[2]);
        check(&f, DVector::from_vec(vec![-3.0, 4.0, -3.0, 1.0, 1.0, 3.1]), &[2]);
    }

    #[test]
    fn prior_and_landmark_jacobians_match_finite_differences() {
        let p = Factor::pose_prior(PoseKey(0), Pose2::new(1.0, 2.0, 3.0), info3()).unwrap();
        check(&p, DVector::from_vec(vec![0.5, 2.5, -3.0]), &[2]);
        let xy = Factor::pose_point(PoseKey(0), PointKey(0), Point2::new(2.0, 1.0), info2()).unwrap();
        check(&xy, DVector::from_vec(vec![0.5, -1.0, 2.2, 3.0, 4.0]), &[]);
        let rb = Factor::range_bearing(PoseKey(0), PointKey(0), 3.0, 2.5, info2()).unwrap();
        check(&rb, DVector::from_vec(vec![0.5, -1.0, 2.2, -3.0, 1.0]), &[1]);
        let offset = Pose2::new(3.78, 0.5, 0.3);
        let rb = Factor::range_bearing_from(PoseKey(0), PointKey(0), 3.0, 2.5, offset, info2()).unwrap();
        check(&rb, DVector::from_vec(vec![0.5, -1.0, 2.2, -3.0, 1.0]), &[1]);
        check(&rb, DVector::from_vec(vec![-2.0, 4.0, -3.1, 8.0, 9.0]), &[1]);
        // Agrees with slam-core's range-bearing model with the same offset.
        let model = slam_core::RangeBearing::with_offset(0.1, 0.01, offset).unwrap();
        let (x, l) = (Pose2::new(-2.0, 4.0, -3.1), Point2::new(8.0, 9.0));
        let z = slam_core::MeasurementModel::predict(&model, &x, &l).unwrap();
        let e = range_bearing_error(&x, &l, z[0], z[1], &offset).error;
        assert!(e.norm() < 1e-12, "{e}");
    }

    #[test]
    fn between_error_is_the_g2o_convention() {
        // E = Z^-1 (Xi^-1 Xj): with Xj = Xi Z exactly, the error is zero.
        let xi = Pose2::new(1.0, 2.0, 0.7);
        let z = Pose2::new(0.5, -0.3, 0.4);
        let xj = xi.compose(&z);
        let e = between_error(&xi, &xj, &z.inverse()).error;
        assert!(e.norm() < 1e-12, "{e}");
        // Translation error: R_z^T (R_i^T (t_j - t_i) - t_z).
        let xj2 = Pose2::new(xj.x + 0.1, xj.y, xj.theta + 0.05);
        let e = between_error(&xi, &xj2, &z.inverse()).error;
        let d = xi.rotation().transpose() * (xj2.translation() - xi.translation()) - z.translation();
        let et = z.rotation().transpose() * d;
        assert!((e[0] - et[0]).abs() < 1e-12 && (e[1] - et[1]).abs() < 1e-12);
        assert!((e[2] - 0.05).abs() < 1e-12);
    }

    #[test]
    fn wrong_information_dimension_is_rejected() {
        assert!(Factor::between(PoseKey(0), PoseKey(1), Pose2::identity(), info2()).is_err());
        assert!(Factor::pose_point(PoseKey(0), PointKey(1), Point2::origin(), info3()).is_err());
    }
}
