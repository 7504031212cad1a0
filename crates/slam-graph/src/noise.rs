//! Gaussian noise in information form, whitened through its Cholesky factor.
//!
//! A factor with error `e` and information `Omega` contributes `e^T Omega e` to the g2o chi2.
//! With `Omega = L L^T` (Cholesky) and `S = L^T`, the whitened residual `r = S e` has
//! `r^T r = e^T Omega e`, and whitened Jacobians are `S J` (Dellaert & Kaess, *Factor graphs
//! for robot perception*, 2017, sec. 2.3, "square-root information").

use nalgebra::{Matrix2, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{GraphError, Result};

/// A `dim x dim` (1 <= dim <= 3) symmetric positive-definite information matrix and its
/// upper-triangular square root `S` (`S^T S = Omega`). Stored padded in 3x3 matrices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Information {
    dim: usize,
    information: Matrix3<f64>,
    sqrt: Matrix3<f64>,
}

/// Subnormal entries (below `f64::MIN_POSITIVE` in magnitude, such as the `6.95e-310`
/// garbage in FRH.g2o) are read as zero.
fn flush_subnormal(v: f64) -> f64 {
    if v.abs() < f64::MIN_POSITIVE { 0.0 } else { v }
}

impl Information {
    /// From the upper triangle of a `dim x dim` information matrix (the lower triangle of
    /// `upper` is ignored). `what` names the factor in the error when the matrix is not
    /// finite or not positive definite.
    pub fn from_upper(dim: usize, upper: &Matrix3<f64>, what: &str) -> Result<Self> {
        if !(1..=3).contains(&dim) {
            return Err(GraphError::InvalidParameter {
                name: "information dimension".into(),
                reason: format!("{what}: {dim} is not in 1..=3"),
            });
        }
        let mut info = Matrix3::zeros();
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
        let sqrt = upper_cholesky(dim, &info).map_err(|detail| GraphError::NotPositiveDefinite {
            what: what.to_string(),
            detail,
        })?;
        Ok(Self {
            dim,
            information: info,
            sqrt,
        })
    }

    /// A 3x3 information matrix (pose errors `(x, y, theta)`).
    pub fn pose(information: &Matrix3<f64>, what: &str) -> Result<Self> {
        Self::from_upper(3, information, what)
    }

    /// A 2x2 information matrix (point errors, range-bearing errors).
    pub fn point(information: &Matrix2<f64>, what: &str) -> Result<Self> {
        let mut m = Matrix3::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(information);
        Self::from_upper(2, &m, what)
    }

    /// Isotropic information `I / sigma^2`.
    pub fn isotropic(dim: usize, sigma: f64, what: &str) -> Result<Self> {
        let w = 1.0 / (sigma * sigma);
        Self::from_upper(dim, &(Matrix3::identity() * w), what)
    }

    /// From an upper-triangular square-root information `R` with `Omega = R^T R`, as the
    /// iSAM text format stores it (the lower triangle of `r` is ignored). `R` is kept as the
    /// square root (rows with a negative diagonal are negated, which leaves `R^T R`
    /// unchanged), so writing it back reproduces the file; a zero diagonal entry is not
    /// positive definite.
    pub fn from_sqrt_upper(dim: usize, r: &Matrix3<f64>, what: &str) -> Result<Self> {
        let mut sqrt = Matrix3::zeros();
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
            dim,
            information: sqrt.transpose() * sqrt,
            sqrt,
        })
    }

    /// Dimension of the error this information weighs.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The information matrix (padded with zeros to 3x3).
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.information
    }

    /// The upper-triangular square root `S`, `S^T S = Omega` (padded to 3x3).
    pub fn sqrt(&self) -> &Matrix3<f64> {
        &self.sqrt
    }

    /// `e^T Omega e`.
    pub fn chi2(&self, e: &Vector3<f64>) -> f64 {
        (self.sqrt * e).norm_squared()
    }
}

/// `S` upper triangular with `S^T S = A` for the leading `dim x dim` block of `A`
/// (Cholesky-Banachiewicz on the transposed factor); `Err` names the failing pivot.
fn upper_cholesky(dim: usize, a: &Matrix3<f64>) -> std::result::Result<Matrix3<f64>, String> {
    let mut s = Matrix3::zeros();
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
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_root_reproduces_the_information() {
        let m = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0);
        let info = Information::pose(&m, "test").unwrap();
        let s = info.sqrt();
        assert!((s.transpose() * s - m).norm() < 1e-12);
        assert_eq!(s[(1, 0)], 0.0);
        let e = Vector3::new(0.3, -1.0, 0.2);
        assert!((info.chi2(&e) - (e.transpose() * m * e)[0]).abs() < 1e-12);
    }

    #[test]
    fn indefinite_information_is_an_error_naming_the_factor() {
        let m = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let err = Information::pose(&m, "edge 3 -> 4").unwrap_err();
        assert!(
            err.to_string().contains("edge 3 -> 4") && err.to_string().contains("pivot 1"),
            "{err}"
        );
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
