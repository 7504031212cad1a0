//! Monte Carlo runs: one closure per seed, in parallel, results in seed order.

use rayon::prelude::*;

/// Run `run(seed)` for every seed in `seeds` on rayon's thread pool and return the results
/// in the order of `seeds`. Each run gets only its seed, so the results do not depend on
/// the number of threads or on scheduling as long as `run` draws its randomness from
/// `ChaCha8Rng::seed_from_u64(seed)`.
pub fn monte_carlo<T, F>(seeds: impl IntoIterator<Item = u64>, run: F) -> Vec<T>
where
    T: Send,
    F: Fn(u64) -> T + Sync,
{
    let seeds: Vec<u64> = seeds.into_iter().collect();
    seeds.into_par_iter().map(&run).collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn draw(seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..1000).map(|_| rng.random::<f64>()).sum()
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let serial: Vec<f64> = (0..32).map(draw).collect();
        for threads in [1, 2, 5] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let parallel = pool.install(|| monte_carlo(0..32, draw));
            assert_eq!(parallel, serial, "{threads} threads");
        }
    }
}
