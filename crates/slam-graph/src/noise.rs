//! Gaussian noise in information form, whitened through its Cholesky factor.
//!
//! A factor with error `e` and information `Omega` contributes `e^T Omega e` to the g2o chi2.
//! With `Omega = L L^T` (Cholesky) and `S = L^T`, the whitened residual `r = S e` has
//! `r^T r = e^T Omega e`, and whitened Jacobians are `S J` (Dellaert & Kaess, *Factor graphs
//! for robot perception*, 2017, sec. 2.3, "square-root information").

use nalgebra::{DMatrix, Matrix2, Matrix3, SMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::error::{GraphError, Result};

/// A `dim x dim` symmetric positive-definite information matrix of any size and its
/// upper-triangular square root `S` (`S^T S = Omega`), kept as `L = S^T` so that each row
/// of `S` is one contiguous column for whitening.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Information {
    information: DMatrix<f64>,
    lower: DMatrix<f64>,
}

/// What to do with an information matrix that is not positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum InformationRepair {
    /// Refuse it: an error naming the factor and the smallest eigenvalue.
    #[default]
    Refuse,
    /// Replace it by the nearest symmetric positive-definite matrix in the Frobenius norm
    /// (Higham, *Computing a nearest symmetric positive semidefinite matrix*, 1988):
    /// `Omega = Q diag(lambda) Q^T` becomes `Q diag(max(lambda, eps)) Q^T` with
    /// `eps = 1e-9 max|lambda|`, so the result is definite, not only semidefinite.
    NearestSpd,
}

/// Subnormal entries (below `f64::MIN_POSITIVE` in magnitude, such as the `6.95e-310`
/// garbage in FRH.g2o) are read as zero.
fn flush_subnormal(v: f64) -> f64 {
    if v.abs() < f64::MIN_POSITIVE { 0.0 } else { v }
}

fn invalid_dim(what: &str, dim: usize) -> GraphError {
    GraphError::InvalidParameter {
        name: "information dimension".into(),
        reason: format!("{what}: {dim} is not at least 1"),
    }
}

impl Information {
    /// From the upper triangle of a square information matrix (the lower triangle of
    /// `upper` is ignored). `what` names the factor in the error when the matrix is not
    /// finite or not positive definite; the error then gives its smallest eigenvalue.
    pub fn from_upper_matrix(upper: &DMatrix<f64>, what: &str) -> Result<Self> {
        Self::from_upper_repaired(upper, what, InformationRepair::Refuse).map(|(info, _)| info)
    }

    /// As [`Information::from_upper_matrix`], with a policy for matrices that are not
    /// positive definite; the flag says whether the matrix was repaired.
    pub fn from_upper_repaired(upper: &DMatrix<f64>, what: &str, repair: InformationRepair) -> Result<(Self, bool)> {
        let dim = upper.nrows();
        if dim == 0 || upper.ncols() != dim {
            return Err(invalid_dim(what, dim));
        }
        let mut info = DMatrix::zeros(dim, dim);
        for r in 0..dim {
            for c in r..dim {
                let v = flush_subnormal(upper[(r, c)]);
                if !v.is_finite() {
                    return Err(GraphError::NonFinite {
                        what: format!("{what}: information entry ({r}, {c})"),
                        value: v,
                    });
                }
                info[(r, c)] = v;
                info[(c, r)] = v;
            }
        }
        match upper_cholesky(&info) {
            Ok(sqrt) => Ok((
                Self {
                    information: info,
                    lower: sqrt.transpose(),
                },
                false,
            )),
            Err(pivot) => {
                let eigen = SymmetricEigen::new(info.clone());
                let smallest = eigen.eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
                let refuse = || GraphError::NotPositiveDefinite {
                    what: what.to_string(),
                    detail: format!("{pivot}; smallest eigenvalue {smallest:e}"),
                };
                if repair == InformationRepair::Refuse {
                    return Err(refuse());
                }
                let largest = eigen.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let floor = 1e-9 * largest;
                if floor.is_nan() || floor <= 0.0 {
                    return Err(refuse());
                }
                let lambda = eigen.eigenvalues.map(|v| v.max(floor));
                let q = &eigen.eigenvectors;
                let repaired = q * DMatrix::from_diagonal(&lambda) * q.transpose();
                let sym = slam_core::symmetrize(&repaired);
                let sqrt = upper_cholesky(&sym).map_err(|_| refuse())?;
                Ok((
                    Self {
                        information: sym,
                        lower: sqrt.transpose(),
                    },
                    true,
                ))
            }
        }
    }

    /// From the upper triangle of a `dim x dim` (1 <= dim <= 3) matrix given as a 3x3
    /// (entries beyond `dim` ignored).
    pub fn from_upper(dim: usize, upper: &Matrix3<f64>, what: &str) -> Result<Self> {
        if !(1..=3).contains(&dim) {
            return Err(invalid_dim(what, dim));
        }
        Self::from_upper_matrix(&DMatrix::from_fn(dim, dim, |r, c| upper[(r, c)]), what)
    }

    /// A 3x3 information matrix (SE(2) pose errors `(x, y, theta)`).
    pub fn pose(information: &Matrix3<f64>, what: &str) -> Result<Self> {
        Self::from_upper(3, information, what)
    }

    /// A 2x2 information matrix (point errors, range-bearing errors).
    pub fn point(information: &Matrix2<f64>, what: &str) -> Result<Self> {
        Self::from_upper_matrix(&DMatrix::from_fn(2, 2, |r, c| information[(r, c)]), what)
    }

    /// Isotropic information `I / sigma^2`.
    pub fn isotropic(dim: usize, sigma: f64, what: &str) -> Result<Self> {
        let w = 1.0 / (sigma * sigma);
        Self::from_upper_matrix(&(DMatrix::identity(dim, dim) * w), what)
    }

    /// From an upper-triangular square-root information `R` with `Omega = R^T R`, as the
    /// iSAM text format stores it (the lower triangle of `r` is ignored). `R` is kept as the
    /// square root (rows with a negative diagonal are negated, which leaves `R^T R`
    /// unchanged), so writing it back reproduces the file; a zero diagonal entry is not
    /// positive definite.
    pub fn from_sqrt_upper(dim: usize, r: &Matrix3<f64>, what: &str) -> Result<Self> {
        if !(1..=3).contains(&dim) {
            return Err(invalid_dim(what, dim));
        }
        let mut sqrt = DMatrix::zeros(dim, dim);
        for i in 0..dim {
            for j in i..dim {
                sqrt[(i, j)] = flush_subnormal(r[(i, j)]);
                if !sqrt[(i, j)].is_finite() {
                    return Err(GraphError::NonFinite {
                        what: format!("{what}: square-root information entry ({i}, {j})"),
                        value: sqrt[(i, j)],
                    });
                }
            }
            if sqrt[(i, i)] < 0.0 {
                for j in i..dim {
                    sqrt[(i, j)] = -sqrt[(i, j)];
                }
            }
            if sqrt[(i, i)] <= 0.0 {
                return Err(GraphError::NotPositiveDefinite {
                    what: what.to_string(),
                    detail: format!("square-root diagonal entry {i} is zero"),
                });
            }
        }
        Ok(Self {
            information: sqrt.transpose() * &sqrt,
            lower: sqrt.transpose(),
        })
    }

    /// Dimension of the error this information weighs.
    pub fn dim(&self) -> usize {
        self.information.nrows()
    }

    /// The information matrix.
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.information
    }

    /// The information as an `N x N` matrix, `None` when its dimension is not `N`.
    pub fn matrix_fixed<const N: usize>(&self) -> Option<SMatrix<f64, N, N>> {
        (self.dim() == N).then(|| SMatrix::from_fn(|r, c| self.information[(r, c)]))
    }

    /// The upper-triangular square root `S`, `S^T S = Omega`.
    pub fn sqrt(&self) -> DMatrix<f64> {
        self.lower.transpose()
    }

    /// Row `i` of `S` from its diagonal on: `S[i, i..]` (column `i` of `L = S^T`).
    fn sqrt_row(&self, i: usize) -> &[f64] {
        let n = self.dim();
        self.lower.as_slice().get(i * n + i..(i + 1) * n).unwrap_or(&[])
    }

    /// `S v` in place (`v.len() == dim`): whitening of an error or of a Jacobian column.
    /// Row `i` of `S` only reads entries `i..` of `v`, so the rows are done top down.
    pub fn whiten_in_place(&self, v: &mut [f64]) {
        self.whiten_sized(v, self.dim().min(v.len()));
    }

    /// [`Information::whiten_in_place`] of the first `n <= dim` entries (inlined where `n` is
    /// a constant, so that the triangular product is unrolled).
    #[inline(always)]
    pub(crate) fn whiten_sized(&self, v: &mut [f64], n: usize) {
        for i in 0..n {
            v[i] = crate::sparse::dot_n(self.sqrt_row(i), &v[i..n], n - i);
        }
    }

    /// `e^T Omega e = |S e|^2` (`e.len() == dim`).
    pub fn chi2(&self, e: &[f64]) -> f64 {
        let n = self.dim().min(e.len());
        (0..n)
            .map(|i| crate::sparse::dot_n(self.sqrt_row(i), &e[i..n], n - i).powi(2))
            .sum()
    }
}

/// `S` upper triangular with `S^T S = A` (Cholesky-Banachiewicz on the transposed
/// factor); `Err` names the failing pivot.
fn upper_cholesky(a: &DMatrix<f64>) -> std::result::Result<DMatrix<f64>, String> {
    let dim = a.nrows();
    let mut s = DMatrix::zeros(dim, dim);
    for i in 0..dim {
        let mut d = a[(i, i)];
        for k in 0..i {
            d -= s[(k, i)] * s[(k, i)];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(format!("pivot {i} is {d:e}"));
        }
        let sii = d.sqrt();
        s[(i, i)] = sii;
        for j in i + 1..dim {
            let mut v = a[(i, j)];
            for k in 0..i {
                v -= s[(k, i)] * s[(k, j)];
            }
            s[(i, j)] = v / sii;
        }
    }
    if s.iter().all(|v| v.is_finite()) {
        Ok(s)
    } else {
        Err("entries overflow the float range".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_root_reproduces_the_information() {
        let m = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0);
        let info = Information::pose(&m, "test").unwrap();
        let s = info.sqrt();
        let md = DMatrix::from_fn(3, 3, |r, c| m[(r, c)]);
        assert!((s.transpose() * &s - &md).norm() < 1e-12);
        assert_eq!(s[(1, 0)], 0.0);
        let e = [0.3, -1.0, 0.2];
        let ev = nalgebra::DVector::from_column_slice(&e);
        assert!((info.chi2(&e) - (ev.transpose() * &md * &ev)[0]).abs() < 1e-12);
        let mut w = e;
        info.whiten_in_place(&mut w);
        assert!((w.iter().map(|v| v * v).sum::<f64>() - info.chi2(&e)).abs() < 1e-12);
    }

    #[test]
    fn indefinite_information_is_an_error_naming_the_factor_and_eigenvalue() {
        let m = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let err = Information::pose(&m, "edge 3 -> 4").unwrap_err().to_string();
        // Eigenvalues of [[1, 2], [2, 1]] are 3 and -1.
        assert!(
            err.contains("edge 3 -> 4") && err.contains("pivot 1") && err.contains("smallest eigenvalue -1e0"),
            "{err}"
        );
    }

    #[test]
    fn nearest_spd_repair_clamps_the_negative_eigenvalue() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let (info, repaired) = Information::from_upper_repaired(&m, "e", InformationRepair::NearestSpd).unwrap();
        assert!(repaired);
        // Q diag(3, 3e-9) Q^T with Q = [1 1; 1 -1] / sqrt 2.
        let floor = 3e-9;
        let expect = DMatrix::from_row_slice(
            2,
            2,
            &[
                1.5 + floor / 2.0,
                1.5 - floor / 2.0,
                1.5 - floor / 2.0,
                1.5 + floor / 2.0,
            ],
        );
        assert!((info.matrix() - expect).norm() < 1e-12, "{}", info.matrix());
        let (_, untouched) =
            Information::from_upper_repaired(&DMatrix::identity(2, 2), "e", InformationRepair::NearestSpd).unwrap();
        assert!(!untouched);
    }

    #[test]
    fn subnormal_entries_are_zero() {
        let m = Matrix3::new(1.0, 0.0, 6.95335e-310, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let info = Information::pose(&m, "frh").unwrap();
        assert_eq!(info.matrix()[(0, 2)], 0.0);
    }

    #[test]
    fn square_root_form_gives_r_transpose_r() {
        let r = Matrix3::new(100.0, 0.0, 0.0, 0.0, 500.0, 0.0, 0.0, 0.0, 500.0);
        let info = Information::from_sqrt_upper(3, &r, "odometry").unwrap();
        assert!((info.matrix()[(0, 0)] - 1e4).abs() < 1e-9);
        assert!((info.matrix()[(2, 2)] - 2.5e5).abs() < 1e-6);
    }
}
