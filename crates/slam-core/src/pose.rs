//! The special Euclidean group SE(2): planar rigid-body poses.
//!
//! A [`Pose2`] is a rotation by `theta` followed by a translation `(x, y)`:
//! it maps a point `p` in its own (body) frame to `R(theta) p + t` in the parent frame.
//!
//! **Jacobian convention.** Every Jacobian in this module is the derivative with respect
//! to the *vector* coordinates `(x, y, theta)` of the poses involved (and of the output,
//! with the output angle compared modulo 2 pi). This is the additive state parameterization
//! that EKF SLAM uses, and the one g2o's `VertexSE2` uses for its increments. The group
//! identities and formulas follow Barfoot, *State Estimation for Robotics* (2017), ch. 7,
//! and Solà, Deray & Atchuthan, *A micro Lie theory for state estimation in robotics*
//! (arXiv:1812.01537, 2018), section 10 and appendix A (SE(2)).

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::angle::wrap_angle;

/// A point in the plane, in metres.
pub type Point2 = nalgebra::Point2<f64>;

/// A planar pose: position `(x, y)` in metres and heading `theta` in radians,
/// kept wrapped to (-pi, pi].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// Position along the parent frame's x axis.
    pub x: f64,
    /// Position along the parent frame's y axis.
    pub y: f64,
    /// Heading, counter-clockwise from the parent x axis, in (-pi, pi].
    pub theta: f64,
}

/// Rotation matrix R(theta) = [[cos, -sin], [sin, cos]].
pub fn rotation(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, -s, s, c)
}

/// dR(theta)/dtheta = [[-sin, -cos], [cos, -sin]].
fn rotation_derivative(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(-s, -c, c, -s)
}

/// The 3x3 Jacobian `[[a, c], [0, d]]` (2x2 block `a`, column `c`, corner `d`): the shape of
/// every SE(2) group-operation Jacobian in `(x, y, theta)` coordinates.
fn block_jacobian(a: &Matrix2<f64>, c: &Vector2<f64>, d: f64) -> Matrix3<f64> {
    Matrix3::new(a[(0, 0)], a[(0, 1)], c[0], a[(1, 0)], a[(1, 1)], c[1], 0.0, 0.0, d)
}

/// Coefficients of the SE(2) left Jacobian `V(w) = [[a, -b], [b, a]]` with
/// `a = sin(w)/w`, `b = (1 - cos w)/w`, and their derivatives, by Taylor series near 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ArcCoefficients {
    /// sin(w)/w
    pub a: f64,
    /// (1 - cos w)/w
    pub b: f64,
    /// d a / d w
    pub da: f64,
    /// d b / d w
    pub db: f64,
}

impl ArcCoefficients {
    /// Evaluate at `w`, exactly for |w| >= 1e-4 and by a 5th-order series below.
    pub(crate) fn new(w: f64) -> Self {
        if w.abs() < 1e-4 {
            let w2 = w * w;
            Self {
                a: 1.0 - w2 / 6.0 + w2 * w2 / 120.0,
                b: w / 2.0 - w * w2 / 24.0 + w * w2 * w2 / 720.0,
                da: -w / 3.0 + w * w2 / 30.0,
                db: 0.5 - w2 / 8.0 + w2 * w2 / 144.0,
            }
        } else {
            let (s, c) = w.sin_cos();
            let w2 = w * w;
            Self {
                a: s / w,
                b: (1.0 - c) / w,
                da: (w * c - s) / w2,
                db: (w * s - (1.0 - c)) / w2,
            }
        }
    }

    /// V(w) = [[a, -b], [b, a]].
    pub(crate) fn v(&self) -> Matrix2<f64> {
        Matrix2::new(self.a, -self.b, self.b, self.a)
    }

    /// dV/dw.
    pub(crate) fn dv(&self) -> Matrix2<f64> {
        Matrix2::new(self.da, -self.db, self.db, self.da)
    }
}

impl Default for Pose2 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose2 {
    /// A pose from position and heading; the heading is wrapped to (-pi, pi].
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self {
            x,
            y,
            theta: wrap_angle(theta),
        }
    }

    /// The identity pose (origin, heading 0).
    pub fn identity() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        }
    }

    /// A pose from the vector `(x, y, theta)`.
    pub fn from_vector(v: &Vector3<f64>) -> Self {
        Self::new(v[0], v[1], v[2])
    }

    /// The vector `(x, y, theta)`.
    pub fn to_vector(&self) -> Vector3<f64> {
        Vector3::new(self.x, self.y, self.theta)
    }

    /// The translation `t = (x, y)`.
    pub fn translation(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }

    /// The position as a point.
    pub fn position(&self) -> Point2 {
        Point2::new(self.x, self.y)
    }

    /// The rotation matrix R(theta).
    pub fn rotation(&self) -> Matrix2<f64> {
        rotation(self.theta)
    }

    /// True when all three coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// Group composition `self * other = (t_a + R_a t_b, theta_a + theta_b)`.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let t = self.translation() + self.rotation() * other.translation();
        Pose2::new(t[0], t[1], self.theta + other.theta)
    }

    /// Composition with its Jacobians with respect to `self` and `other`:
    /// `J_a = [[I, R'(theta_a) t_b], [0, 1]]`, `J_b = [[R_a, 0], [0, 1]]`.
    pub fn compose_with_jacobians(&self, other: &Pose2) -> (Pose2, Matrix3<f64>, Matrix3<f64>) {
        let r = self.rotation();
        let dr_tb = rotation_derivative(self.theta) * other.translation();
        let j_a = block_jacobian(&Matrix2::identity(), &dr_tb, 1.0);
        let j_b = block_jacobian(&r, &Vector2::zeros(), 1.0);
        (self.compose(other), j_a, j_b)
    }

    /// Group inverse `(-R^T t, -theta)`.
    pub fn inverse(&self) -> Pose2 {
        let t = -(self.rotation().transpose() * self.translation());
        Pose2::new(t[0], t[1], -self.theta)
    }

    /// Inverse with its Jacobian `[[-R^T, -(dR^T/dtheta) t], [0, -1]]`.
    pub fn inverse_with_jacobian(&self) -> (Pose2, Matrix3<f64>) {
        let rt = self.rotation().transpose();
        let col = -(rotation_derivative(self.theta).transpose() * self.translation());
        (self.inverse(), block_jacobian(&(-rt), &col, -1.0))
    }

    /// The relative pose `self^-1 * other`: `other` expressed in the frame of `self`.
    pub fn between(&self, other: &Pose2) -> Pose2 {
        let d = self.rotation().transpose() * (other.translation() - self.translation());
        Pose2::new(d[0], d[1], other.theta - self.theta)
    }

    /// `between` with its Jacobians with respect to `self` and `other`:
    /// `J_a = [[-R_a^T, (dR_a^T/dtheta)(t_b - t_a)], [0, -1]]`, `J_b = [[R_a^T, 0], [0, 1]]`.
    pub fn between_with_jacobians(&self, other: &Pose2) -> (Pose2, Matrix3<f64>, Matrix3<f64>) {
        let rt = self.rotation().transpose();
        let col = rotation_derivative(self.theta).transpose() * (other.translation() - self.translation());
        let j_a = block_jacobian(&(-rt), &col, -1.0);
        let j_b = block_jacobian(&rt, &Vector2::zeros(), 1.0);
        (self.between(other), j_a, j_b)
    }

    /// Map a point from this pose's body frame to the parent frame: `R p + t`.
    pub fn transform_from(&self, p: &Point2) -> Point2 {
        Point2::from(self.rotation() * p.coords + self.translation())
    }

    /// `transform_from` with Jacobians: with respect to the pose `[I, R' p]` (2x3)
    /// and with respect to the point `R` (2x2).
    pub fn transform_from_with_jacobians(&self, p: &Point2) -> (Point2, Matrix2x3<f64>, Matrix2<f64>) {
        let r = self.rotation();
        let col = rotation_derivative(self.theta) * p.coords;
        let j_pose = Matrix2x3::new(1.0, 0.0, col[0], 0.0, 1.0, col[1]);
        (self.transform_from(p), j_pose, r)
    }

    /// Map a point from the parent frame into this pose's body frame: `R^T (p - t)`.
    pub fn transform_to(&self, p: &Point2) -> Point2 {
        Point2::from(self.rotation().transpose() * (p.coords - self.translation()))
    }

    /// `transform_to` with Jacobians: with respect to the pose
    /// `[-R^T, (dR^T/dtheta)(p - t)]` (2x3) and with respect to the point `R^T` (2x2).
    pub fn transform_to_with_jacobians(&self, p: &Point2) -> (Point2, Matrix2x3<f64>, Matrix2<f64>) {
        let rt = self.rotation().transpose();
        let col = rotation_derivative(self.theta).transpose() * (p.coords - self.translation());
        let j_pose = Matrix2x3::new(-rt[(0, 0)], -rt[(0, 1)], col[0], -rt[(1, 0)], -rt[(1, 1)], col[1]);
        (self.transform_to(p), j_pose, rt)
    }

    /// The exponential map of se(2): `xi = (v_x, v_y, w)` gives `(V(w) v, w)` with
    /// `V(w) = [[sin w / w, -(1 - cos w)/w], [(1 - cos w)/w, sin w / w]]`
    /// (Solà et al. 2018, eq. 156). Exact for all `w`, by series near `w = 0`.
    pub fn exp(xi: &Vector3<f64>) -> Pose2 {
        let v = ArcCoefficients::new(xi[2]).v() * Vector2::new(xi[0], xi[1]);
        Pose2::new(v[0], v[1], xi[2])
    }

    /// `exp` with its Jacobian with respect to `xi`: `[[V, V'(w) v], [0, 1]]`.
    pub fn exp_with_jacobian(xi: &Vector3<f64>) -> (Pose2, Matrix3<f64>) {
        let c = ArcCoefficients::new(xi[2]);
        let v = Vector2::new(xi[0], xi[1]);
        let big_v = c.v();
        let col = c.dv() * v;
        let j = block_jacobian(&big_v, &col, 1.0);
        (Self::exp(xi), j)
    }

    /// The logarithm map, inverse of [`Pose2::exp`] for `w` in (-pi, pi]:
    /// `w = theta`, `v = V(w)^-1 t` with `V^-1 = [[h cot h, h], [-h, h cot h]]`, `h = w/2`.
    pub fn log(&self) -> Vector3<f64> {
        let (m, _) = log_coefficients(self.theta);
        let v = m * self.translation();
        Vector3::new(v[0], v[1], self.theta)
    }

    /// `log` with its Jacobian with respect to `(x, y, theta)`:
    /// `[[V^-1, (dV^-1/dw) t], [0, 1]]`. The log is discontinuous at `theta = pi`,
    /// where the heading wraps; the Jacobian is the one-sided limit from inside.
    pub fn log_with_jacobian(&self) -> (Vector3<f64>, Matrix3<f64>) {
        let (m, dm) = log_coefficients(self.theta);
        let col = dm * self.translation();
        let j = block_jacobian(&m, &col, 1.0);
        (self.log(), j)
    }

    /// `(x, y, theta)` difference `self - other` with the angle wrapped: the local
    /// coordinates in which the additive-state Jacobians of this crate are defined.
    pub fn vector_difference(&self, other: &Pose2) -> Vector3<f64> {
        Vector3::new(self.x - other.x, self.y - other.y, wrap_angle(self.theta - other.theta))
    }
}

/// `V(w)^-1` and its derivative with respect to `w`.
/// `V^-1 = [[c, h], [-h, c]]` with `h = w/2`, `c = h cot h`; `dc/dw = cot(h)/2 - h/(2 sin^2 h)`.
fn log_coefficients(w: f64) -> (Matrix2<f64>, Matrix2<f64>) {
    let h = 0.5 * w;
    let (c, dc) = if w.abs() < 1e-4 {
        let w2 = w * w;
        (1.0 - w2 / 12.0 - w2 * w2 / 720.0, -w / 6.0 - w * w2 / 180.0)
    } else {
        let (s, co) = h.sin_cos();
        let cot = co / s;
        (h * cot, 0.5 * cot - 0.5 * h / (s * s))
    };
    (Matrix2::new(c, h, -h, c), Matrix2::new(dc, 0.5, -0.5, dc))
}

impl std::ops::Mul for Pose2 {
    type Output = Pose2;
    /// Group composition, see [`Pose2::compose`].
    fn mul(self, rhs: Pose2) -> Pose2 {
        self.compose(&rhs)
    }
}

impl std::ops::Mul<Point2> for Pose2 {
    type Output = Point2;
    /// Point transform, see [`Pose2::transform_from`].
    fn mul(self, rhs: Point2) -> Point2 {
        self.transform_from(&rhs)
    }
}
