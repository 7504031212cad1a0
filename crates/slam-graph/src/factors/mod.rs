//! The built-in factors, one file each; [`crate::factor::Measurement::linearize`]
//! dispatches to them.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use slam_core::Pose3;

pub(crate) mod between2;
pub(crate) mod between3;
pub(crate) mod pose_point2;
pub(crate) mod pose_point3;
pub(crate) mod prior2;
pub(crate) mod prior3;
pub(crate) mod range_bearing;
pub(crate) mod range_bearing_elevation;
pub(crate) mod sensor;

/// g2o's SE(3) error of a pose `E`, `e = (t(E), q(E).xyz)` with the quaternion taken with
/// `w >= 0`, and `D = d e(E Exp(xi)) / d xi` at zero: `[[R_E, 0], [0, (w I + [v]x) / 2]]`,
/// from `q(E Exp(xi)) = q_E (1, phi / 2)` to first order (g2o `types_slam3d`,
/// `EdgeSE3::computeError`; Kümmerle et al., ICRA 2011).
pub(crate) fn se3_g2o_error(e: &Pose3) -> (Vector6<f64>, Matrix6<f64>) {
    let mut q = e.rotation.into_inner();
    if q.w < 0.0 {
        q = -q;
    }
    let v = q.imag();
    let t = e.translation;
    let mut d = Matrix6::zeros();
    d.fixed_view_mut::<3, 3>(0, 0).copy_from(&e.rotation_matrix());
    let rot = (Matrix3::identity() * q.w + slam_core::pose3::skew(&v)) * 0.5;
    d.fixed_view_mut::<3, 3>(3, 3).copy_from(&rot);
    (Vector6::new(t.x, t.y, t.z, v.x, v.y, v.z), d)
}

/// `(q, dq/d delta_X, dq/dl)` for `q = (X S)^-1 l`: the point `l` in the frame of a
/// sensor at `S` on pose `X`, with `X (X Exp(delta))^-1 l = q_b + [q_b]x phi - rho` in the
/// body frame (`q_b = X^-1 l`) rotated by `R_S^T`.
pub(crate) fn point_in_sensor(
    x: &Pose3,
    sensor: &Pose3,
    l: &Vector3<f64>,
) -> (Vector3<f64>, nalgebra::Matrix3x6<f64>, Matrix3<f64>) {
    let rx = x.rotation_matrix();
    let qb = rx.transpose() * (l - x.translation);
    let rs_t = sensor.rotation_matrix().transpose();
    let d = rs_t * (qb - sensor.translation);
    let mut j_x = nalgebra::Matrix3x6::zeros();
    j_x.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-rs_t));
    j_x.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(rs_t * slam_core::pose3::skew(&qb)));
    (d, j_x, rs_t * rx.transpose())
}
