//! The batched EKF update with sparse measurement Jacobians.
//!
//! For `k` pairings, `H` (2k x N) has non-zeros only in the pose columns and in the two
//! columns of each paired landmark, so `U = P H^T` (N x 2k) reads those columns only,
//! O(k N). With `S = L L^T` (Cholesky) and `V = U L^-T`, the update is
//! `x += V (L^-1 nu)` and `P -= V V^T`, which equals the Joseph form
//! `(I - K H) P (I - K H)^T + K R K^T` for the optimal gain `K = U S^-1` (Bucy & Joseph,
//! 1968; *Probabilistic Robotics* table 10.1 lines 17-19), is a symmetric rank-2k update
//! computed entry by entry in the same order for `(a, b)` and `(b, a)`, so the result is
//! exactly symmetric, and costs one pass over `P`, O(k N^2).

use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3};

use crate::covariance::Covariance;

/// One observation's Jacobian blocks: pose columns `0..3` and landmark columns
/// `3 + 2 slot, 4 + 2 slot`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SparseJacobian {
    /// Landmark slot.
    pub slot: usize,
    /// `dh/dx`.
    pub jac_pose: Matrix2x3<f64>,
    /// `dh/dl`.
    pub jac_landmark: Matrix2<f64>,
}

/// Reusable buffers of [`apply`].
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct UpdateScratch {
    /// `V`, component-major: component `c` of row `r` at `c * N + r`.
    v: Vec<f64>,
    active: Vec<usize>,
}

/// Apply `x += K nu`, `P -= K S K^T` for the pairings with Jacobians `rows`, lower
/// Cholesky factor `chol_l` of their joint `S`, and stacked innovation `nu`.
pub(crate) fn apply(
    mean: &mut [f64],
    cov: &mut Covariance,
    rows: &[SparseJacobian],
    chol_l: &DMatrix<f64>,
    nu: &DVector<f64>,
    scratch: &mut UpdateScratch,
) {
    let n = cov.dim();
    let k2 = 2 * rows.len();
    let v = &mut scratch.v;
    v.clear();
    v.resize(k2 * n, 0.0);
    let mut u = vec![0.0; k2];
    for r in 0..n {
        let p = cov.row(r);
        for (a, h) in rows.iter().enumerate() {
            let l = 3 + 2 * h.slot;
            for c in 0..2 {
                u[2 * a + c] = h.jac_pose[(c, 0)] * p[0]
                    + h.jac_pose[(c, 1)] * p[1]
                    + h.jac_pose[(c, 2)] * p[2]
                    + h.jac_landmark[(c, 0)] * p[l]
                    + h.jac_landmark[(c, 1)] * p[l + 1];
            }
        }
        // v_r = L^-1 u_r by forward substitution.
        for i in 0..k2 {
            let mut s = u[i];
            for j in 0..i {
                s -= chol_l[(i, j)] * v[j * n + r];
            }
            v[i * n + r] = s / chol_l[(i, i)];
        }
    }
    let mut w = nu.clone();
    for i in 0..k2 {
        for j in 0..i {
            w[i] -= chol_l[(i, j)] * w[j];
        }
        w[i] /= chol_l[(i, i)];
    }
    let active = &mut scratch.active;
    active.clear();
    for (r, x) in mean.iter_mut().enumerate().take(n) {
        let mut dx = 0.0;
        let mut any = false;
        for c in 0..k2 {
            let vc = v[c * n + r];
            dx += vc * w[c];
            any |= vc != 0.0;
        }
        *x += dx;
        if any {
            active.push(r);
        }
    }
    let mut vr = vec![0.0; k2];
    if active.len() == n {
        for r in 0..n {
            for c in 0..k2 {
                vr[c] = v[c * n + r];
            }
            let row = cov.row_mut(r);
            for (c, &s) in vr.iter().enumerate() {
                for (p, vc) in row.iter_mut().zip(&v[c * n..(c + 1) * n]) {
                    *p -= s * vc;
                }
            }
        }
    } else {
        for &r in active.iter() {
            for c in 0..k2 {
                vr[c] = v[c * n + r];
            }
            let row = cov.row_mut(r);
            for (c, &s) in vr.iter().enumerate() {
                let vc = &v[c * n..(c + 1) * n];
                for &col in active.iter() {
                    row[col] -= s * vc[col];
                }
            }
        }
    }
}

/// Append a landmark initialized from the inverse measurement model `l = g(x, z)` with
/// Jacobians `G_x`, `G_z`: `P_ll = G_x Pxx G_x^T + G_z R G_z^T`, `P_l,: = G_x P_x,:`
/// (the cross covariances `G_R P_R` of Durrant-Whyte & Bailey, *SLAM: part I*, IEEE RAM
/// 2006, and *Probabilistic Robotics* section 10.2.4). Writes two new rows and columns,
/// O(N); the storage grows in place while capacity lasts.
pub(crate) fn augment(
    mean: &mut Vec<f64>,
    cov: &mut Covariance,
    landmark: &slam_core::InverseMeasurement,
    noise: &Matrix2<f64>,
) {
    let n = cov.dim();
    cov.grow(2);
    let gx = landmark.jac_pose;
    for q in 0..n {
        let (p0, p1, p2) = (cov.get(0, q), cov.get(1, q), cov.get(2, q));
        for k in 0..2 {
            let x = gx[(k, 0)] * p0 + gx[(k, 1)] * p1 + gx[(k, 2)] * p2;
            cov.set(n + k, q, x);
            cov.set(q, n + k, x);
        }
    }
    let gz = landmark.jac_measurement;
    let pll = gx * cov.block::<3, 3>(0, 0) * gx.transpose() + gz * noise * gz.transpose();
    let pll = (pll + pll.transpose()) * 0.5;
    for r in 0..2 {
        for c in 0..2 {
            cov.set(n + r, n + c, pll[(r, c)]);
        }
    }
    mean.push(landmark.landmark.x);
    mean.push(landmark.landmark.y);
}
