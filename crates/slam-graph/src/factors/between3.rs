//! SE(3) between factor, g2o `EDGE_SE3:QUAT`: `E = Z^-1 (X_i^-1 X_j)`,
//! `e = (t(E), q(E).xyz)` with `w >= 0`.
//!
//! With `B = X_i^-1 X_j`: moving `X_j` to `X_j Exp(d)` gives `E Exp(d)`, so
//! `J_j = D`; moving `X_i` gives `Z^-1 Exp(-d) B = E Exp(-Ad(B^-1) d)`, so
//! `J_i = -D Ad(B^-1)` (`D` of [`super::se3_g2o_error`]; Solà et al. 2018, eq. 35).
//! Written in blocks, with `Ad(B^-1) = [[R_B^T, -R_B^T [t_B]x], [0, R_B^T]]`,
//! `D = diag(R_E, Q)` and `R_E R_B^T = R_Z^T`:
//! `J_i = [[-R_Z^T, R_Z^T [t_B]x], [0, -Q R_B^T]]`, three 3x3 products instead of a 6x6 one.

use nalgebra::Matrix6;
use slam_core::Pose3;
use slam_core::pose3::skew;

use super::se3_g2o_error;
use crate::error::Result;
use crate::factor::{Linearization, Vars};

pub(crate) fn linearize(measured: &Pose3, vars: &Vars<'_>, out: &mut Linearization<'_>) -> Result<()> {
    let (xi, xj) = (vars.get::<Pose3>(0)?, vars.get::<Pose3>(1)?);
    let b = xi.between(xj);
    let (e, d) = se3_g2o_error(&measured.inverse().compose(&b));
    out.set_error(&e)?;
    if out.wants_jacobians() {
        let rz_t = measured.rotation_matrix().transpose();
        let mut j_i = Matrix6::zeros();
        j_i.fixed_view_mut::<3, 3>(0, 0).copy_from(&-rz_t);
        j_i.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(rz_t * skew(&b.translation)));
        j_i.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&-(d.fixed_view::<3, 3>(3, 3) * b.rotation_matrix().transpose()));
        out.set_jacobian(0, &j_i)?;
        out.set_jacobian(1, &d)?;
    }
    Ok(())
}
