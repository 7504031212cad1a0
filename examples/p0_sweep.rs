//! The new-landmark likelihood `p0` of maximum-likelihood association, chosen on
//! simulation: FastSLAM 1.0 and 2.0 with `ml` on the simulated `loop` and `clutter`
//! scenarios, ids withheld, over seeds, for a range of `p0`. The shipped default
//! ([`slam::assoc::named::DEFAULT_P0`]) is the value with the lowest median ATE here;
//! Victoria Park, where it is reported, plays no part in the choice.
//!
//! `cargo run --release --example p0_sweep [-- --seeds N]`
//!
//! Prints the median aligned ATE (metres) and the median number of landmarks per scenario,
//! variant and `p0`, as in `slam run --backend fastslam{1,2} --assoc ml` (100 particles,
//! candidates from a 5 m spatial grid), and the `p0` with the lowest median ATE summed over
//! the four scenario-variant pairs.

use std::sync::Arc;

use slam::assoc::MaximumLikelihood;
use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
use slam::sim::{Scenario, evaluate, withhold_ids};

/// The values of `p0` tried.
const P0: [f64; 5] = [1e-5, 1e-4, 1e-3, 1e-2, 1e-1];

fn main() -> Result<(), slam::core::BoxError> {
    let mut args = std::env::args().skip(1);
    let mut seeds = 10u64;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().ok_or("--seeds needs a value")?.parse()?,
            _ => return Err(format!("unknown option {a} (--seeds N)").into()),
        }
    }
    println!("| scenario | variant | p0 | median ATE m | median landmarks |");
    println!("|---|---|---:|---:|---:|");
    let mut total = [0.0; P0.len()];
    for scenario in [Scenario::Loop, Scenario::Clutter] {
        let logs = (0..seeds)
            .map(|seed| scenario.generate(seed).map(|log| withhold_ids(&log).0))
            .collect::<Result<Vec<_>, _>>()?;
        for variant in [Variant::V1, Variant::V2] {
            for (i, p0) in P0.into_iter().enumerate() {
                let mut ates = Vec::new();
                let mut landmarks = Vec::new();
                for (seed, log) in (0..).zip(&logs) {
                    let mut config = FastSlamConfig::new(variant, 100, seed);
                    config.new_landmark_likelihood = p0;
                    config.candidates = CandidateSearch::Spatial {
                        radius: 5.0,
                        cell_size: 5.0,
                    };
                    let strategy = MaximumLikelihood::new(p0)?;
                    let factory: AssociatorFactory = Arc::new(move |_| Box::new(strategy.clone()));
                    let mut filter = FastSlam::for_log(log, config, factory)?;
                    let estimate = slam::core::run_log(&mut filter, log)?;
                    ates.push(evaluate(log, &estimate).ate_rmse.unwrap_or(f64::INFINITY));
                    landmarks.push(estimate.landmarks.len() as f64);
                }
                let median = |v: &[f64]| slam::sim::metrics::median(v).unwrap_or(f64::NAN);
                total[i] += median(&ates);
                println!(
                    "| {scenario:?} | {variant:?} | {p0:.0e} | {:.3} | {:.0} |",
                    median(&ates),
                    median(&landmarks)
                );
            }
        }
    }
    let best = (0..P0.len())
        .min_by(|&a, &b| total[a].total_cmp(&total[b]))
        .unwrap_or(0);
    println!(
        "lowest summed median ATE: p0 = {:.0e} ({:.3} m over the four pairs; shipped default {:.0e})",
        P0[best],
        total[best],
        slam::assoc::named::DEFAULT_P0
    );
    Ok(())
}
