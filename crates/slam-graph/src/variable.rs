//! [`Variable`]: an unknown of the graph, a point on a manifold with a tangent space in
//! which the solver takes its steps.
//!
//! The solver never adds to coordinates. A step `delta` (one block of the Gauss-Newton
//! solution) moves a variable by its retraction `x (+) delta`, and `y (-) x` ([`local`])
//! is the step that gets from `x` to `y`; every factor's Jacobians are taken with respect
//! to `delta` at `delta = 0`.
//!
//! - SE(3) poses retract on the group from the right by the pose whose translation is
//!   `d_t` and whose rotation is `Exp(d_phi)`: `(t, R) (+) d = (t, R) * (d_t, Exp(d_phi)) =
//!   (t + R d_t, R Exp(d_phi))`, `y (-) x = (R_x^T (t_y - t_x), Log(R_x^T R_y))`, with
//!   tangent vectors ordered translation first, `d = (d_t, d_phi)`. This is g2o's
//!   `VertexSE3` update (`x * fromVectorMQT(d)`, the translation in the body frame), with
//!   the rotation by the exponential map (Solà, Deray & Atchuthan, *A micro Lie theory for
//!   state estimation in robotics*, 2018, eq. 25 on SO(3)) where g2o takes the quaternion
//!   with vector part `d_phi`; translation first is the order of g2o's 6x6 information
//!   matrices. To first order in `d` it equals the SE(3) exponential, `x * Exp(d)`
//!   (translation `t + R V(phi) rho`, `V = I + O(phi)`), so every Jacobian at `d = 0` is the
//!   same for both; only the step taken differs, and the data decide as for SE(2): the
//!   residual of g2o's 3-D edges is the error pose's translation and rotation apart, and
//!   with `x * Exp(d)` Levenberg-Marquardt took 4 iterations from torus3D's chordal start to
//!   GTSAM's stopping rule (relative decrease 1e-5) instead of 3, 14642.5 after the first
//!   step instead of 14587.8 (optimum 14574.746).
//! - SE(2) poses retract on the product group R^2 x SO(2), g2o's `VertexSE2` convention:
//!   `(t, theta) (+) d = (t + d_t, wrap(theta + d_theta))`, where `R(theta) Exp(d_theta) =
//!   R(theta + d_theta)` is the SO(2) group operation. The optimum does not depend on the
//!   retraction, only the path to it does, and the 2-D data decide: with `x * Exp(d)` on
//!   SE(2), Levenberg-Marquardt took 22 iterations on ais2klinik.g2o instead of 8, 30 on
//!   dlr.g2o instead of 14, and did not reach Victoria Park's optimum in 100. The
//!   Jacobians of slam-core's SE(2) maths (and of the EKF) are in the same coordinates.
//! - R^2 and R^3 points are vector spaces: `x (+) d = x + d`.
//!
//! [`local`]: Variable::local

use nalgebra::Vector3;
use slam_core::pose3::{so3_exp, so3_log};
use slam_core::{Point2, Point3, Pose2, Pose3};

/// A manifold-valued unknown: its tangent dimension, retraction and local coordinates.
///
/// `x.local(&x.retract(d)) == d` for small `d`, and `x.retract(&x.local(y)) == y`.
pub trait Variable: Copy + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// Tangent-space dimension (the size of a step).
    const DIM: usize;
    /// `x (+) delta`, `delta.len() == DIM`.
    fn retract(&self, delta: &[f64]) -> Self;
    /// `other (-) self` into `out` (`DIM` entries): the step from `self` to `other`.
    fn local(&self, other: &Self, out: &mut [f64]);
    /// True when every coordinate is finite.
    fn is_finite(&self) -> bool;
    /// Squared norm of the coordinates (used by the relative step-size test).
    fn norm_squared(&self) -> f64;
}

fn copy_out(values: &[f64], out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v;
    }
}

impl Variable for Pose2 {
    const DIM: usize = 3;
    fn retract(&self, d: &[f64]) -> Self {
        match d {
            [x, y, t] => Pose2::new(self.x + x, self.y + y, self.theta + t),
            _ => Pose2::new(f64::NAN, f64::NAN, f64::NAN),
        }
    }
    fn local(&self, other: &Self, out: &mut [f64]) {
        copy_out(other.vector_difference(self).as_slice(), out);
    }
    fn is_finite(&self) -> bool {
        Pose2::is_finite(self)
    }
    fn norm_squared(&self) -> f64 {
        self.x * self.x + self.y * self.y + self.theta * self.theta
    }
}

impl Variable for Point2 {
    const DIM: usize = 2;
    fn retract(&self, d: &[f64]) -> Self {
        match d {
            [x, y] => Point2::new(self.x + x, self.y + y),
            _ => Point2::new(f64::NAN, f64::NAN),
        }
    }
    fn local(&self, other: &Self, out: &mut [f64]) {
        copy_out((other - self).as_slice(), out);
    }
    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
    fn norm_squared(&self) -> f64 {
        self.coords.norm_squared()
    }
}

impl Variable for Pose3 {
    const DIM: usize = 6;
    fn retract(&self, d: &[f64]) -> Self {
        match d {
            [tx, ty, tz, rx, ry, rz] => self.compose(&Pose3::new(
                Vector3::new(*tx, *ty, *tz),
                so3_exp(&Vector3::new(*rx, *ry, *rz)),
            )),
            _ => Pose3::new(Vector3::repeat(f64::NAN), self.rotation),
        }
    }
    fn local(&self, other: &Self, out: &mut [f64]) {
        let step = self.between(other);
        let (t, phi) = (step.translation, so3_log(&step.rotation));
        copy_out(&[t.x, t.y, t.z, phi.x, phi.y, phi.z], out);
    }
    fn is_finite(&self) -> bool {
        Pose3::is_finite(self)
    }
    fn norm_squared(&self) -> f64 {
        self.translation.norm_squared() + so3_log(&self.rotation).norm_squared()
    }
}

impl Variable for Point3 {
    const DIM: usize = 3;
    fn retract(&self, d: &[f64]) -> Self {
        match d {
            [x, y, z] => Point3::new(self.x + x, self.y + y, self.z + z),
            _ => Point3::new(f64::NAN, f64::NAN, f64::NAN),
        }
    }
    fn local(&self, other: &Self, out: &mut [f64]) {
        copy_out((other - self).as_slice(), out);
    }
    fn is_finite(&self) -> bool {
        self.coords.iter().all(|v| v.is_finite())
    }
    fn norm_squared(&self) -> f64 {
        self.coords.norm_squared()
    }
}
