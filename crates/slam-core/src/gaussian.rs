//! Multivariate Gaussians with checked covariances.

use nalgebra::allocator::Allocator;
use nalgebra::{Cholesky, DMatrix, DVector, DefaultAllocator, Dim, Dyn, OMatrix, SMatrix};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result, ensure_finite};

/// Relative tolerance of the symmetry check: `|A_ij - A_ji| <= tol * max(1, max |A|)`.
pub const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// The symmetric part `(M + M^T) / 2` of a square matrix. A covariance propagated as
/// `A P A^T + Q` or updated in Joseph form drifts from symmetry by rounding; every back
/// end symmetrizes with this one function (fixed-size and heap matrices alike).
pub fn symmetrize<D: Dim>(m: &OMatrix<f64, D, D>) -> OMatrix<f64, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    (m + m.transpose()) * 0.5
}

/// Check that `m` is a valid covariance (finite, symmetric, positive definite) and return
/// its Cholesky factor. `what` names the matrix in the error.
pub fn check_covariance(what: &str, m: &DMatrix<f64>) -> Result<Cholesky<f64, Dyn>> {
    if m.nrows() != m.ncols() {
        return Err(CoreError::DimensionMismatch {
            what: format!("{what} (columns of a square matrix)"),
            expected: m.nrows(),
            found: m.ncols(),
        });
    }
    ensure_finite(what, m.iter())?;
    let scale = m.iter().fold(1.0f64, |acc, v| acc.max(v.abs()));
    for col in 0..m.ncols() {
        for row in 0..col {
            let (upper, lower) = (m[(row, col)], m[(col, row)]);
            if (upper - lower).abs() > SYMMETRY_TOLERANCE * scale {
                return Err(CoreError::NotSymmetric {
                    what: what.to_string(),
                    row,
                    col,
                    upper,
                    lower,
                });
            }
        }
    }
    Cholesky::new(m.clone()).ok_or_else(|| CoreError::NotPositiveDefinite { what: what.to_string() })
}

/// [`check_covariance`] for a fixed-size matrix, e.g. a 2x2 measurement noise.
pub fn check_covariance_fixed<const N: usize>(what: &str, m: &SMatrix<f64, N, N>) -> Result<()> {
    check_covariance(what, &DMatrix::from_column_slice(N, N, m.as_slice())).map(|_| ())
}

/// A multivariate normal distribution N(mean, covariance) whose covariance is known to be
/// symmetric positive definite: construction checks it, so every method can rely on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GaussianData", into = "GaussianData")]
pub struct Gaussian {
    mean: DVector<f64>,
    covariance: DMatrix<f64>,
    /// Lower Cholesky factor L with L L^T = covariance.
    chol_l: DMatrix<f64>,
}

/// Serialized form of a [`Gaussian`], validated on the way back in.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct GaussianData {
    mean: DVector<f64>,
    covariance: DMatrix<f64>,
}

impl TryFrom<GaussianData> for Gaussian {
    type Error = CoreError;
    fn try_from(d: GaussianData) -> Result<Self> {
        Gaussian::new(d.mean, d.covariance)
    }
}

impl From<Gaussian> for GaussianData {
    fn from(g: Gaussian) -> Self {
        GaussianData {
            mean: g.mean,
            covariance: g.covariance,
        }
    }
}

impl Gaussian {
    /// A Gaussian from its mean and covariance. Errors name the problem: a NaN or infinite
    /// entry in the mean or covariance, a size mismatch, an asymmetric covariance, or one
    /// that is not positive definite.
    pub fn new(mean: DVector<f64>, covariance: DMatrix<f64>) -> Result<Self> {
        ensure_finite("Gaussian mean", mean.iter())?;
        if covariance.nrows() != mean.len() {
            return Err(CoreError::DimensionMismatch {
                what: "Gaussian covariance rows".into(),
                expected: mean.len(),
                found: covariance.nrows(),
            });
        }
        let chol = check_covariance("Gaussian covariance", &covariance)?;
        Ok(Self {
            mean,
            covariance,
            chol_l: chol.l(),
        })
    }

    /// Dimension of the distribution.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The mean vector.
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// The covariance matrix.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.covariance
    }

    /// Squared Mahalanobis distance `(x - mu)^T Sigma^-1 (x - mu)`, by a triangular solve
    /// with the Cholesky factor (no explicit inverse).
    pub fn mahalanobis_squared(&self, x: &DVector<f64>) -> Result<f64> {
        let w = self.whiten(x)?;
        Ok(w.norm_squared())
    }

    /// Natural log of the density at `x`:
    /// `-(d^2 + k ln(2 pi) + ln det Sigma) / 2`, with `ln det Sigma = 2 sum ln L_ii`.
    pub fn log_density(&self, x: &DVector<f64>) -> Result<f64> {
        let d2 = self.mahalanobis_squared(x)?;
        let log_det: f64 = 2.0 * self.chol_l.diagonal().iter().map(|v| v.ln()).sum::<f64>();
        let k = self.dim() as f64;
        Ok(-0.5 * (d2 + k * (2.0 * std::f64::consts::PI).ln() + log_det))
    }

    /// Draw one sample `mu + L n` with `n ~ N(0, I)`.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> DVector<f64> {
        let n = DVector::from_fn(self.dim(), |_, _| StandardNormal.sample(rng));
        &self.mean + &self.chol_l * n
    }

    /// `L^-1 (x - mu)`: the whitened residual, whose squared norm is the Mahalanobis distance.
    fn whiten(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        if x.len() != self.dim() {
            return Err(CoreError::DimensionMismatch {
                what: "point evaluated under a Gaussian".into(),
                expected: self.dim(),
                found: x.len(),
            });
        }
        ensure_finite("point evaluated under a Gaussian", x.iter())?;
        let r = x - &self.mean;
        self.chol_l
            .solve_lower_triangular(&r)
            .ok_or_else(|| CoreError::NotPositiveDefinite {
                what: "Gaussian covariance (zero pivot in the Cholesky factor)".into(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::SeedableRng;

    fn cov2(a: f64, b: f64, c: f64, d: f64) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[a, b, c, d])
    }

    #[test]
    fn rejects_bad_covariances_naming_the_problem() {
        let mean = DVector::from_vec(vec![0.0, 0.0]);
        assert!(matches!(
            Gaussian::new(mean.clone(), cov2(1.0, 0.5, 0.4, 1.0)),
            Err(CoreError::NotSymmetric { row: 0, col: 1, .. })
        ));
        assert!(matches!(
            Gaussian::new(mean.clone(), cov2(1.0, 2.0, 2.0, 1.0)),
            Err(CoreError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            Gaussian::new(mean.clone(), cov2(1.0, f64::NAN, f64::NAN, 1.0)),
            Err(CoreError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            Gaussian::new(DVector::from_vec(vec![0.0, f64::INFINITY]), cov2(1.0, 0.0, 0.0, 1.0)),
            Err(CoreError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            Gaussian::new(DVector::from_vec(vec![0.0]), cov2(1.0, 0.0, 0.0, 1.0)),
            Err(CoreError::DimensionMismatch { .. })
        ));
        let msg = Gaussian::new(mean, cov2(1.0, 2.0, 2.0, 1.0)).unwrap_err().to_string();
        assert!(
            msg.contains("Gaussian covariance") && msg.contains("positive definite"),
            "{msg}"
        );
    }

    #[test]
    fn density_matches_closed_form_2d() {
        // Sigma = [[4, 1], [1, 2]], det = 7, Sigma^-1 = [[2, -1], [-1, 4]] / 7.
        let g = Gaussian::new(DVector::from_vec(vec![1.0, -1.0]), cov2(4.0, 1.0, 1.0, 2.0)).unwrap();
        let x = DVector::from_vec(vec![2.0, 1.0]); // r = (1, 2)
        let d2 = (2.0 * 1.0 - 2.0 * 1.0 * 2.0 + 4.0 * 4.0) / 7.0;
        assert_relative_eq!(g.mahalanobis_squared(&x).unwrap(), d2, epsilon = 1e-14);
        let expected = -0.5 * (d2 + 2.0 * (2.0 * std::f64::consts::PI).ln() + 7.0f64.ln());
        assert_relative_eq!(g.log_density(&x).unwrap(), expected, epsilon = 1e-14);
    }

    #[test]
    fn samples_have_the_stated_moments() {
        let g = Gaussian::new(DVector::from_vec(vec![1.0, -2.0]), cov2(4.0, 1.2, 1.2, 1.0)).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let samples: Vec<DVector<f64>> = (0..n).map(|_| g.sample(&mut rng)).collect();
        let mean = samples.iter().fold(DVector::zeros(2), |acc, s| acc + s) / n as f64;
        let cov = samples.iter().fold(DMatrix::zeros(2, 2), |acc, s| {
            acc + (s - &mean) * (s - &mean).transpose()
        }) / (n - 1) as f64;
        // Standard error of a sample mean is sigma / sqrt(n) ~ 0.0045 here; 5 sigma bound.
        assert!((mean[0] - 1.0).abs() < 5.0 * 2.0 / (n as f64).sqrt());
        assert!((mean[1] + 2.0).abs() < 5.0 * 1.0 / (n as f64).sqrt());
        // Var of a sample variance is 2 sigma^4 / n: 5 standard errors.
        assert!((cov[(0, 0)] - 4.0).abs() < 5.0 * (2.0 * 16.0 / n as f64).sqrt());
        assert!((cov[(1, 1)] - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt());
        assert!((cov[(0, 1)] - 1.2).abs() < 5.0 * ((4.0 + 1.44) / n as f64).sqrt());
    }

    #[test]
    fn serde_round_trip_and_validation() {
        let g = Gaussian::new(DVector::from_vec(vec![1.0, 2.0]), cov2(2.0, 0.1, 0.1, 1.0)).unwrap();
        let s = serde_json::to_string(&g).unwrap();
        let back: Gaussian = serde_json::from_str(&s).unwrap();
        assert_eq!(g, back);
        let bad = s.replace("2.0,0.1", "-2.0,0.1");
        assert!(serde_json::from_str::<Gaussian>(&bad).is_err());
    }
}
