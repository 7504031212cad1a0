//! Chi-square quantiles for gates and consistency bands.

use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::error::{AssocError, Result};

/// Check that `p` is a probability strictly between 0 and 1.
pub(crate) fn ensure_probability(name: &'static str, p: f64) -> Result<()> {
    if p.is_finite() && p > 0.0 && p < 1.0 {
        Ok(())
    } else {
        Err(AssocError::InvalidParameter {
            name,
            value: p,
            reason: "must be a probability strictly between 0 and 1",
        })
    }
}

/// Check that a gate, threshold or likelihood is finite and positive; it is returned.
pub(crate) fn ensure_positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(AssocError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// The `p` quantile of the chi-square distribution with `dof` degrees of freedom: the
/// value a squared Mahalanobis distance of a `dof`-dimensional Gaussian stays below with
/// probability `p` (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to
/// Tracking and Navigation*, 2001, section 1.4.17). Computed by `statrs`.
pub fn chi_square_quantile(p: f64, dof: usize) -> Result<f64> {
    ensure_probability("probability", p)?;
    let dist = ChiSquared::new(dof as f64).map_err(|_| AssocError::InvalidParameter {
        name: "degrees of freedom",
        value: dof as f64,
        reason: "must be at least 1",
    })?;
    Ok(dist.inverse_cdf(p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn matches_tabulated_quantiles() {
        // Standard tables: chi2_{0.95}(2) = 5.991, chi2_{0.99}(2) = 9.210, chi2_{0.95}(1) = 3.841.
        assert_relative_eq!(chi_square_quantile(0.95, 2).unwrap(), 5.991_464_547, epsilon = 1e-6);
        assert_relative_eq!(chi_square_quantile(0.99, 2).unwrap(), 9.210_340_372, epsilon = 1e-6);
        assert_relative_eq!(chi_square_quantile(0.95, 1).unwrap(), 3.841_458_821, epsilon = 1e-6);
        assert!(chi_square_quantile(1.0, 2).is_err());
        assert!(chi_square_quantile(0.5, 0).is_err());
    }
}
