//! Independent per-component noise for controls and measurements.

use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};

/// Zero-mean noise with independent components.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "distribution", rename_all = "snake_case")]
pub enum Noise {
    /// Normal with standard deviation `sigma[i]` on component `i`.
    Gaussian {
        /// Standard deviations.
        sigma: Vec<f64>,
    },
    /// Uniform on `[-half_width[i], half_width[i]]` (variance `half_width^2 / 3`), the
    /// noise of the classroom Omega/Xi exercise.
    Uniform {
        /// Half-widths.
        half_width: Vec<f64>,
    },
}

impl Noise {
    /// Number of components.
    pub fn dim(&self) -> usize {
        match self {
            Noise::Gaussian { sigma } => sigma.len(),
            Noise::Uniform { half_width } => half_width.len(),
        }
    }

    /// Standard deviation of each component (`half_width / sqrt(3)` for uniform noise), the
    /// value a Gaussian model of this noise uses.
    pub fn standard_deviations(&self) -> Vec<f64> {
        match self {
            Noise::Gaussian { sigma } => sigma.clone(),
            Noise::Uniform { half_width } => half_width.iter().map(|h| h / 3f64.sqrt()).collect(),
        }
    }

    /// Check that every scale is finite and non-negative, and that there are `dim` of them.
    pub fn validate(&self, what: &str, dim: usize) -> Result<()> {
        let scales = match self {
            Noise::Gaussian { sigma } => sigma,
            Noise::Uniform { half_width } => half_width,
        };
        if scales.len() != dim {
            return Err(SimError::invalid(
                what,
                format!("{} noise components for a {dim}-component quantity", scales.len()),
            ));
        }
        if let Some(s) = scales.iter().find(|s| !s.is_finite() || **s < 0.0) {
            return Err(SimError::invalid(
                what,
                format!("noise scale {s} must be finite and >= 0"),
            ));
        }
        Ok(())
    }

    /// One draw, one value per component.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        match self {
            Noise::Gaussian { sigma } => sigma
                .iter()
                .map(|s| s * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng))
                .collect(),
            Noise::Uniform { half_width } => half_width
                .iter()
                .map(|h| h * (2.0 * rng.random::<f64>() - 1.0))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn sample_variance(noise: &Noise, n: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut sum = vec![0.0; noise.dim()];
        let mut sum2 = vec![0.0; noise.dim()];
        for _ in 0..n {
            for (i, v) in noise.sample(&mut rng).into_iter().enumerate() {
                sum[i] += v;
                sum2[i] += v * v;
            }
        }
        (0..noise.dim())
            .map(|i| sum2[i] / n as f64 - (sum[i] / n as f64).powi(2))
            .collect()
    }

    #[test]
    fn sample_variances_match_the_parameters() {
        // 40000 draws: the relative standard error of a variance estimate is about
        // sqrt(2 / n) = 0.7% (Gaussian) and less for the uniform; 4% is > 5 sigma.
        let n = 40_000;
        for noise in [
            Noise::Gaussian { sigma: vec![0.3, 0.05] },
            Noise::Uniform {
                half_width: vec![2.0, 0.5],
            },
        ] {
            let var = sample_variance(&noise, n);
            for (v, s) in var.iter().zip(noise.standard_deviations()) {
                assert!((v / (s * s) - 1.0).abs() < 0.04, "{noise:?}: {v} vs {}", s * s);
            }
        }
    }

    #[test]
    fn uniform_draws_stay_inside_the_half_width() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let noise = Noise::Uniform { half_width: vec![2.0] };
        assert!((0..10_000).all(|_| noise.sample(&mut rng)[0].abs() <= 2.0));
    }

    #[test]
    fn validation_names_the_quantity() {
        let err = Noise::Gaussian { sigma: vec![1.0] }
            .validate("control noise", 2)
            .unwrap_err();
        assert!(err.to_string().contains("control noise"), "{err}");
        assert!(Noise::Gaussian { sigma: vec![-1.0] }.validate("x", 1).is_err());
    }
}
