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
            // Components in pairs (2k is even): one sweep of the row per observation.
            for c in (0..k2).step_by(2) {
                let (s0, s1) = (vr[c], vr[c + 1]);
                let (v0, v1) = (&v[c * n..(c + 1) * n], &v[(c + 1) * n..(c + 2) * n]);
                for ((p, a), b) in row.iter_mut().zip(v0).zip(v1) {
                    *p -= s0 * a + s1 * b;
                }
            }
        }
    } else {
        for &r in active.iter() {
            for c in 0..k2 {
                vr[c] = v[c * n + r];
            }
            let row = cov.row_mut(r);
            for c in (0..k2).step_by(2) {
                let (s0, s1) = (vr[c], vr[c + 1]);
                let (v0, v1) = (&v[c * n..(c + 1) * n], &v[(c + 1) * n..(c + 2) * n]);
                for &col in active.iter() {
                    row[col] -= s0 * v0[col] + s1 * v1[col];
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
    let pll = slam_core::symmetrize(&pll);
    for r in 0..2 {
        for c in 0..2 {
            cov.set(n + r, n + c, pll[(r, c)]);
        }
    }
    mean.push(landmark.landmark.x);
    mean.push(landmark.landmark.y);
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2x3, Point2};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_spd(n: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        &a * a.transpose() + DMatrix::identity(n, n) * 0.1
    }

    fn store(p: &DMatrix<f64>, capacity: usize) -> Covariance {
        let mut c = Covariance::zeros(p.nrows(), capacity);
        for r in 0..p.nrows() {
            for k in 0..p.ncols() {
                c.set(r, k, p[(r, k)]);
            }
        }
        c
    }

    fn dense(c: &Covariance) -> DMatrix<f64> {
        DMatrix::from_row_slice(c.dim(), c.dim(), &c.to_dense())
    }

    /// The sparse batched update equals the textbook dense Joseph-form update.
    #[test]
    fn batched_sparse_update_equals_dense_joseph_form() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 3 + 2 * 5;
        let p = random_spd(n, &mut rng);
        let x = DVector::from_fn(n, |_, _| rng.random_range(-5.0..5.0));
        let slots = [3usize, 0, 3];
        let rows: Vec<SparseJacobian> = slots
            .iter()
            .map(|&slot| SparseJacobian {
                slot,
                jac_pose: Matrix2x3::from_fn(|_, _| rng.random_range(-1.0..1.0)),
                jac_landmark: Matrix2::from_fn(|_, _| rng.random_range(-1.0..1.0)),
            })
            .collect();
        let k2 = 2 * rows.len();
        let mut h = DMatrix::zeros(k2, n);
        for (a, row) in rows.iter().enumerate() {
            for c in 0..2 {
                for q in 0..3 {
                    h[(2 * a + c, q)] = row.jac_pose[(c, q)];
                }
                for q in 0..2 {
                    h[(2 * a + c, 3 + 2 * row.slot + q)] = row.jac_landmark[(c, q)];
                }
            }
        }
        let r_obs = Matrix2::new(0.09, 0.01, 0.01, 0.04);
        let mut r = DMatrix::zeros(k2, k2);
        for a in 0..rows.len() {
            r.fixed_view_mut::<2, 2>(2 * a, 2 * a).copy_from(&r_obs);
        }
        let s = &h * &p * h.transpose() + &r;
        let nu = DVector::from_fn(k2, |_, _| rng.random_range(-0.5..0.5));
        let gain = &p * h.transpose() * s.clone().try_inverse().unwrap();
        let i_kh = DMatrix::identity(n, n) - &gain * &h;
        let p_joseph = &i_kh * &p * i_kh.transpose() + &gain * &r * gain.transpose();
        let x_expected = &x + &gain * &nu;

        let mut cov = store(&p, n + 4);
        let mut mean: Vec<f64> = x.iter().copied().collect();
        let l = nalgebra::Cholesky::new(s).unwrap().l();
        apply(&mut mean, &mut cov, &rows, &l, &nu, &mut UpdateScratch::default());
        let got = dense(&cov);
        assert!(
            (&got - &p_joseph).abs().max() < 1e-10,
            "{}",
            (&got - &p_joseph).abs().max()
        );
        assert!((DVector::from_vec(mean) - x_expected).abs().max() < 1e-10);
        for a in 0..n {
            for b in 0..n {
                assert_eq!(got[(a, b)].to_bits(), got[(b, a)].to_bits(), "exact symmetry");
            }
        }
    }

    /// Augmentation equals `J diag(P, R) J^T` with `J = [I 0; G_x 0 G_z]`.
    #[test]
    fn augmentation_equals_the_dense_transform() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let n = 3 + 2 * 2;
        let p = random_spd(n, &mut rng);
        let r = Matrix2::new(0.3, 0.05, 0.05, 0.2);
        let inv = slam_core::InverseMeasurement {
            landmark: Point2::new(1.0, 2.0),
            jac_pose: Matrix2x3::from_fn(|_, _| rng.random_range(-1.0..1.0)),
            jac_measurement: Matrix2::from_fn(|_, _| rng.random_range(-1.0..1.0)),
        };
        let mut j = DMatrix::zeros(n + 2, n + 2);
        for i in 0..n {
            j[(i, i)] = 1.0;
        }
        for a in 0..2 {
            for q in 0..3 {
                j[(n + a, q)] = inv.jac_pose[(a, q)];
            }
            for q in 0..2 {
                j[(n + a, n + q)] = inv.jac_measurement[(a, q)];
            }
        }
        let mut big = DMatrix::zeros(n + 2, n + 2);
        big.view_mut((0, 0), (n, n)).copy_from(&p);
        big.view_mut((n, n), (2, 2)).copy_from(&r);
        let expected = &j * big * j.transpose();
        // Capacity exactly n: the growth path (reallocation) is exercised too.
        let mut cov = store(&p, n);
        let mut mean = vec![0.0; n];
        augment(&mut mean, &mut cov, &inv, &r);
        assert_eq!(mean.len(), n + 2);
        assert!((dense(&cov) - expected).abs().max() < 1e-12);
    }
}
