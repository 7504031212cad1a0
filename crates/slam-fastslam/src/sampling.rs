//! Random streams and pose draws: every particle draws from its own ChaCha stream seeded
//! from (seed, step, particle), so a run repeats bit for bit whatever the thread count.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use slam_core::Pose2;

/// SplitMix64 (Steele, Lea & Flood, *Fast splittable pseudorandom number generators*,
/// OOPSLA 2014): a bijective mixer that turns (seed, step, particle) into independent seeds.
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stream `lane` (a particle, or `u64::MAX` for the filter's own draws) at `step`.
pub(crate) fn stream_seed(seed: u64, step: u64, lane: u64) -> u64 {
    splitmix64(seed ^ splitmix64(step ^ splitmix64(lane)))
}

/// A draw from `N(mean, cov)` on the pose's coordinates, `mean (+) d`, for a symmetric
/// positive semi-definite 3x3 `cov`: `d = L n` with the Cholesky factor `L` when `cov` is
/// positive definite, else `d = V (sqrt(max(lambda, 0)) .* n)` from the eigen decomposition
/// (a singular `cov`, e.g. the rank-2 noise of a two-component control).
pub(crate) fn sample_pose<R: Rng + ?Sized>(mean: &Pose2, cov: &Matrix3<f64>, rng: &mut R) -> Pose2 {
    let n = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
    let d: Vector3<f64> = match cov.cholesky() {
        Some(chol) => chol.l() * n,
        None => {
            let eig = cov.symmetric_eigen();
            eig.eigenvectors * Vector3::from_fn(|i, _| n[i] * eig.eigenvalues[i].max(0.0).sqrt())
        }
    };
    Pose2::new(mean.x + d[0], mean.y + d[1], mean.theta + d[2])
}
