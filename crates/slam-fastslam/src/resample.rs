//! Particle weights in log space and the four classic resampling schemes.
//!
//! Weights are kept as log-weights and normalised with log-sum-exp, so likelihoods as small
//! as 1e-300 per observation (and far smaller products) never underflow to zero or NaN.
//! The schemes are those compared by Douc, Cappé & Moulines, *Comparison of resampling
//! schemes for particle filtering*, ISPA 2005: multinomial, stratified, systematic (the
//! "low variance sampler" of *Probabilistic Robotics* table 4.4) and residual.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// A resampling scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resampling {
    /// Low-variance (systematic): one uniform offset, M evenly spaced pointers.
    Systematic,
    /// Stratified: one uniform draw in each of M equal strata.
    Stratified,
    /// Residual: floor(M w_i) deterministic copies, the remainder drawn multinomially.
    Residual,
    /// Multinomial: M independent draws from the weights.
    Multinomial,
}

impl std::str::FromStr for Resampling {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "systematic" | "low-variance" => Ok(Self::Systematic),
            "stratified" => Ok(Self::Stratified),
            "residual" => Ok(Self::Residual),
            "multinomial" => Ok(Self::Multinomial),
            _ => Err(format!(
                "unknown resampling scheme `{s}` (systematic, stratified, residual, multinomial)"
            )),
        }
    }
}

/// `ln sum exp(x_i)`, computed as `m + ln sum exp(x_i - m)` with `m = max x_i`.
/// Returns negative infinity for an empty slice or all-negative-infinity input.
pub fn log_sum_exp(x: &[f64]) -> f64 {
    let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + x.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
}

/// Shift log-weights so that their exponentials sum to one. When every weight is
/// negative infinity (all particles impossible) they are reset to uniform.
pub fn normalize_log_weights(log_w: &mut [f64]) {
    let total = log_sum_exp(log_w);
    if total.is_finite() {
        for w in log_w.iter_mut() {
            *w -= total;
        }
    } else {
        let uniform = -(log_w.len() as f64).ln();
        log_w.iter_mut().for_each(|w| *w = uniform);
    }
}

/// Effective sample size `1 / sum w_i^2` of normalised log-weights (Kong, Liu & Wong 1994).
pub fn effective_sample_size(log_w: &[f64]) -> f64 {
    1.0 / log_w.iter().map(|w| (2.0 * w).exp()).sum::<f64>()
}

/// Cumulative sums of the weights, the last forced to exactly 1.
fn cumulative(weights: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    let mut c: Vec<f64> = weights
        .iter()
        .map(|w| {
            acc += w;
            acc
        })
        .collect();
    if let Some(last) = c.last_mut() {
        *last = 1.0;
    }
    c
}

/// Indices `i` with `cdf[i-1] <= u_k < cdf[i]` for sorted pointers `u`.
fn select_sorted(cdf: &[f64], pointers: impl Iterator<Item = f64>, out: &mut Vec<usize>) {
    let mut i = 0;
    for u in pointers {
        while i + 1 < cdf.len() && u >= cdf[i] {
            i += 1;
        }
        out.push(i);
    }
}

impl Resampling {
    /// Draw `weights.len()` parent indices from normalised log-weights. The indices come out
    /// sorted for the stratified, systematic and residual schemes.
    pub fn resample<R: Rng + ?Sized>(&self, log_w: &[f64], rng: &mut R) -> Vec<usize> {
        let m = log_w.len();
        let weights: Vec<f64> = log_w.iter().map(|w| w.exp()).collect();
        let mut out = Vec::with_capacity(m);
        if m == 0 {
            return out;
        }
        let mf = m as f64;
        match self {
            Resampling::Systematic => {
                let u0: f64 = rng.random::<f64>() / mf;
                select_sorted(&cumulative(&weights), (0..m).map(|k| u0 + k as f64 / mf), &mut out);
            }
            Resampling::Stratified => {
                let pointers: Vec<f64> = (0..m).map(|k| (k as f64 + rng.random::<f64>()) / mf).collect();
                select_sorted(&cumulative(&weights), pointers.into_iter(), &mut out);
            }
            Resampling::Multinomial => {
                let cdf = cumulative(&weights);
                for _ in 0..m {
                    let u: f64 = rng.random();
                    out.push(cdf.partition_point(|&c| c <= u).min(m - 1));
                }
            }
            Resampling::Residual => {
                let mut residual = Vec::with_capacity(m);
                for (i, w) in weights.iter().enumerate() {
                    let copies = (w * mf).floor();
                    out.extend(std::iter::repeat_n(i, copies as usize));
                    residual.push(w * mf - copies);
                }
                let left = m - out.len();
                let total: f64 = residual.iter().sum();
                if left > 0 && total > 0.0 {
                    let cdf = cumulative(&residual.iter().map(|r| r / total).collect::<Vec<_>>());
                    let mut extra = Vec::with_capacity(left);
                    for _ in 0..left {
                        let u: f64 = rng.random();
                        extra.push(cdf.partition_point(|&c| c <= u).min(m - 1));
                    }
                    out.extend(extra);
                    out.sort_unstable();
                }
                // Rounding can leave fewer than m copies with zero residual mass: fill with the heaviest.
                while out.len() < m {
                    let best = weights
                        .iter()
                        .enumerate()
                        .max_by(|a, b| a.1.total_cmp(b.1))
                        .map_or(0, |b| b.0);
                    out.push(best);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn log_weights_survive_tiny_likelihoods() {
        // Two particles, each with 50 observations of likelihood 1e-300 vs 2e-300.
        let mut log_w = vec![50.0 * 1e-300f64.ln(), 50.0 * 2e-300f64.ln()];
        normalize_log_weights(&mut log_w);
        let w: Vec<f64> = log_w.iter().map(|v| v.exp()).collect();
        assert!(w.iter().all(|v| v.is_finite()));
        let ratio = 2f64.powi(50);
        assert!((w[1] - ratio / (1.0 + ratio)).abs() < 1e-12, "{w:?}");
        assert!((effective_sample_size(&log_w) - 1.0).abs() < 1e-9);
        let mut all_impossible = vec![f64::NEG_INFINITY; 4];
        normalize_log_weights(&mut all_impossible);
        assert!((effective_sample_size(&all_impossible) - 4.0).abs() < 1e-12);
    }

    /// Expected copies of particle i are M w_i; the variance of the count is known per scheme
    /// (Douc et al. 2005): multinomial M w (1 - w); stratified, systematic and residual are
    /// at most that. Check the mean within 5 standard errors over many trials.
    #[test]
    fn every_scheme_is_unbiased() {
        let w = [0.05, 0.3, 0.15, 0.02, 0.28, 0.2];
        let m = w.len();
        let log_w: Vec<f64> = w.iter().map(|v: &f64| v.ln()).collect();
        let trials = 20_000;
        for scheme in [
            Resampling::Systematic,
            Resampling::Stratified,
            Resampling::Residual,
            Resampling::Multinomial,
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let mut counts = vec![0.0f64; m];
            let mut sq = vec![0.0f64; m];
            for _ in 0..trials {
                let idx = scheme.resample(&log_w, &mut rng);
                assert_eq!(idx.len(), m);
                let mut c = vec![0.0; m];
                for i in idx {
                    c[i] += 1.0;
                }
                for i in 0..m {
                    counts[i] += c[i];
                    sq[i] += c[i] * c[i];
                }
            }
            for i in 0..m {
                let mean = counts[i] / trials as f64;
                let var = sq[i] / trials as f64 - mean * mean;
                let expected = m as f64 * w[i];
                let multinomial_var = m as f64 * w[i] * (1.0 - w[i]);
                assert!(
                    var <= multinomial_var * 1.05 + 1e-9,
                    "{scheme:?} {i}: var {var} > {multinomial_var}"
                );
                let se = (multinomial_var / trials as f64).sqrt();
                assert!(
                    (mean - expected).abs() < 5.0 * se + 1e-12,
                    "{scheme:?} particle {i}: {mean} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn systematic_copies_are_within_one_of_the_expectation() {
        let w = [0.1, 0.4, 0.25, 0.25];
        let log_w: Vec<f64> = w.iter().map(|v: &f64| v.ln()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let idx = Resampling::Systematic.resample(&log_w, &mut rng);
            for (i, wi) in w.iter().enumerate() {
                let c = idx.iter().filter(|&&j| j == i).count() as f64;
                assert!((c - 4.0 * wi).abs() < 1.0 + 1e-12);
            }
        }
    }
}
