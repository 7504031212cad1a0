//! SE(2) between factor, g2o `EDGE_SE2`: `E = Z^-1 (X_i^-1 X_j)`,
//! `e = (E.x, E.y, wrap(E.theta))`, in `(x, y, theta)` coordinates (the additive step of
//! [`crate::Variable`] for `Pose2`).
//!
//! Written out, with `R(a)` the rotation by `a` and `phi = theta_i + theta_z`:
//! `e_t = R(phi)^T (t_j - t_i) - R(theta_z)^T t_z`, `e_theta = wrap(theta_j - theta_i -
//! theta_z)`. The Jacobians follow by differentiating that directly:
//! `de_t/dt_i = -R(phi)^T`, `de_t/dtheta_i = (dR(phi)^T/dphi) (t_j - t_i)`,
//! `de_t/dt_j = R(phi)^T`, `de_theta/dtheta_i = -1`, `de_theta/dtheta_j = 1`: the chain rule
//! through [`Pose2::between_with_jacobians`] and [`Pose2::compose_with_jacobians`], with
//! two `sin_cos` and one angle wrap per factor instead of five and three.

use nalgebra::{Matrix3, Vector3};
use slam_core::{Pose2, wrap_angle};

use crate::error::Result;
use crate::factor::{Linearization, Vars};

pub(crate) fn linearize(measured: &Pose2, vars: &Vars<'_>, out: &mut Linearization<'_>) -> Result<()> {
    let (xi, xj) = (vars.get::<Pose2>(0)?, vars.get::<Pose2>(1)?);
    let (s, c) = (xi.theta + measured.theta).sin_cos();
    let (sz, cz) = measured.theta.sin_cos();
    let (dx, dy) = (xj.x - xi.x, xj.y - xi.y);
    // R(phi)^T (t_j - t_i) and R(theta_z)^T t_z.
    let (ux, uy) = (c * dx + s * dy, -s * dx + c * dy);
    let (zx, zy) = (cz * measured.x + sz * measured.y, -sz * measured.x + cz * measured.y);
    out.set_error(&Vector3::new(
        ux - zx,
        uy - zy,
        wrap_angle(xj.theta - xi.theta - measured.theta),
    ))?;
    if !out.wants_jacobians() {
        return Ok(());
    }
    // dR(phi)^T/dphi (t_j - t_i) = (uy, -ux).
    out.set_jacobian(0, &Matrix3::new(-c, -s, uy, s, -c, -ux, 0.0, 0.0, -1.0))?;
    out.set_jacobian(1, &Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0))
}
