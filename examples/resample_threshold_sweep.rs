//! FastSLAM's resampling threshold, chosen on simulation: FastSLAM 1.0 and 2.0 with known
//! ids and 20 or 100 particles on the simulated `loop` and `city` scenarios, over seeds,
//! resampling whenever the
//! effective sample size `N_eff = 1 / sum w_i^2` falls below `threshold * M` (Liu & Chen,
//! *Sequential Monte Carlo methods for dynamic systems*, JASA 1998; Grisetti, Stachniss &
//! Burgard, *Improved techniques for grid mapping with Rao-Blackwellized particle filters*,
//! T-RO 2007, section IV). Every resampling replaces the particle set by copies of fewer
//! distinct paths; a particle filter for SLAM cannot recreate a path it has dropped, so each
//! one spent makes the set poorer at the next loop closure. The real datasets the threshold
//! is reported on (City Trees, Victoria Park) play no part in the choice.
//!
//! `cargo run --release --example resample_threshold_sweep [-- --seeds N]`
//!
//! Prints, per scenario, particle count, variant and threshold, the median aligned ATE, the
//! median landmark RMSE and the median number of resamplings, then per variant the
//! threshold with the lowest summed median ATE over the two scenarios and two particle
//! counts (the shipped defaults, [`slam::fastslam::Variant::default_resample_threshold`]).
//! A threshold must hold at small particle counts too: below one particle (`threshold * M
//! < 1`) the effective sample size never falls under it and the filter never resamples.

use std::sync::Arc;

use slam::core::BoxError;
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};
use slam::sim::{Scenario, evaluate};

/// The thresholds tried (a fraction of the particle count).
const THRESHOLDS: [f64; 5] = [0.75, 0.5, 0.25, 0.1, 0.05];

/// The particle counts tried.
const PARTICLES: [usize; 2] = [20, 100];

fn main() -> Result<(), BoxError> {
    let mut args = std::env::args().skip(1);
    let mut seeds = 5u64;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().ok_or("--seeds needs a value")?.parse()?,
            _ => return Err(format!("unknown option {a} (--seeds N)").into()),
        }
    }
    println!(
        "| scenario | particles | variant | threshold | median ATE m | median landmark RMSE m | median resamplings |"
    );
    println!("|---|---:|---|---:|---:|---:|---:|");
    let median = |v: &[f64]| slam::sim::metrics::median(v).unwrap_or(f64::NAN);
    // Summed median ATE per variant (1.0, 2.0) and threshold.
    let mut total = [[0.0; THRESHOLDS.len()]; 2];
    for scenario in [Scenario::Loop, Scenario::City { landmarks: 1000 }] {
        let logs = (0..seeds)
            .map(|seed| scenario.generate(seed))
            .collect::<Result<Vec<_>, _>>()?;
        for (v, variant) in [Variant::V1, Variant::V2].into_iter().enumerate() {
            for (i, threshold) in THRESHOLDS.into_iter().enumerate() {
                for particles in PARTICLES {
                    let (mut ates, mut maps, mut resamplings) = (Vec::new(), Vec::new(), Vec::new());
                    for (seed, log) in (0..).zip(&logs) {
                        let mut config = FastSlamConfig::new(variant, particles, seed);
                        config.resample_threshold = threshold;
                        let factory: AssociatorFactory = Arc::new(|_| Box::new(slam::assoc::KnownIds));
                        let mut filter = FastSlam::for_log(log, factory, config)?;
                        let estimate = slam::core::run_log(&mut filter, log)?;
                        let e = evaluate(log, &estimate);
                        ates.push(e.ate_rmse.unwrap_or(f64::INFINITY));
                        maps.push(e.landmark_rmse.unwrap_or(f64::INFINITY));
                        resamplings.push(filter.resample_count() as f64);
                    }
                    total[v][i] += median(&ates);
                    println!(
                        "| {scenario} | {particles} | {variant:?} | {threshold} | {:.3} | {:.3} | {:.0} |",
                        median(&ates),
                        median(&maps),
                        median(&resamplings)
                    );
                }
            }
        }
    }
    for (v, variant) in [Variant::V1, Variant::V2].into_iter().enumerate() {
        let best = (0..THRESHOLDS.len())
            .min_by(|&a, &b| total[v][a].total_cmp(&total[v][b]))
            .unwrap_or(0);
        println!(
            "{variant:?}: lowest summed median ATE at threshold {} ({:.3} m over the two scenarios and particle counts; shipped default {})",
            THRESHOLDS[best],
            total[v][best],
            variant.default_resample_threshold()
        );
    }
    Ok(())
}
