//! The new-landmark likelihood `p0` of maximum-likelihood association, chosen on
//! simulation: every back end that takes `--assoc ml` (EKF, FastSLAM 1.0 and 2.0, the graph
//! front end) on the simulated `loop` and `clutter` scenarios, ids withheld, over seeds, for
//! a range of `p0`. The real datasets it is reported on play no part in the choice.
//!
//! The shipped default ([`slam::assoc::named::DEFAULT_P0`]) is the largest `p0` at which
//! every back end's median map of `loop` holds exactly its true landmarks: a larger `p0`
//! starts landmarks more readily, which guards against merging two landmarks into one (the
//! error a filter cannot undo), up to the point where it starts spurious ones. The median
//! ATE does not single out a value (summed over the eight scenario and back-end pairs it
//! is least at 1e-2, where `loop` maps hold 10-12 landmarks for 8); the example prints both.
//!
//! `cargo run --release --example p0_sweep [-- --seeds N]`
//!
//! Prints the median aligned ATE (metres) and the median number of landmarks per scenario,
//! back end and `p0`, as in `slam run --backend B --assoc ml` (FastSLAM: 100 particles,
//! candidates from a 5 m spatial grid, `p0` also in the weight; the graph front end: a
//! solve every 1000 steps and at loop closures, gated with the drift since each landmark
//! was last seen), and the `p0` with the lowest summed median ATE.

use std::sync::Arc;

use slam::assoc::MaximumLikelihood;
use slam::core::{BoxError, DynOnlineSlam, Log};
use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam::sim::{Scenario, evaluate, withhold_ids};

/// The back ends that take `--assoc ml`.
const BACKENDS: [&str; 4] = ["ekf", "fastslam1", "fastslam2", "graph"];

/// Back end `name` for `log` with `ml` at `p0`, as `slam run --backend name --assoc ml` builds it.
fn build(name: &str, log: &Log, p0: f64, seed: u64) -> Result<Box<dyn DynOnlineSlam>, BoxError> {
    let strategy = MaximumLikelihood::new(p0)?;
    Ok(match name {
        "ekf" => Box::new(slam::ekf::EkfSlam::for_log(
            log,
            Box::new(strategy),
            Default::default(),
        )?),
        "graph" => {
            let config = GraphSlamConfig::for_strategy(slam::assoc::Strategy::MaximumLikelihood);
            Box::new(GraphSlam::for_log(log, Box::new(strategy), config)?)
        }
        _ => {
            let variant = if name == "fastslam1" { Variant::V1 } else { Variant::V2 };
            let mut config = FastSlamConfig::new(variant, 100, seed);
            config.new_landmark_likelihood = p0;
            config.candidates = CandidateSearch::SPATIAL;
            let factory: AssociatorFactory = Arc::new(move |_| Box::new(strategy.clone()));
            Box::new(FastSlam::for_log(log, factory, config)?)
        }
    })
}

/// The values of `p0` tried.
const P0: [f64; 5] = [1e-5, 1e-4, 1e-3, 1e-2, 1e-1];

fn main() -> Result<(), BoxError> {
    let mut args = std::env::args().skip(1);
    let mut seeds = 10u64;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().ok_or("--seeds needs a value")?.parse()?,
            _ => return Err(format!("unknown option {a} (--seeds N)").into()),
        }
    }
    println!("| scenario | back end | p0 | median ATE m | median landmarks |");
    println!("|---|---|---:|---:|---:|");
    let mut total = [0.0; P0.len()];
    // Whether every back end's median `loop` map has the true number of landmarks.
    let mut exact = [true; P0.len()];
    for scenario in [Scenario::Loop, Scenario::Clutter] {
        let logs = (0..seeds)
            .map(|seed| scenario.generate(seed).map(|log| withhold_ids(&log).0))
            .collect::<Result<Vec<_>, _>>()?;
        let true_landmarks = logs
            .first()
            .and_then(|l| l.truth.as_ref())
            .map_or(0, |t| t.landmarks.len()) as f64;
        for backend in BACKENDS {
            for (i, p0) in P0.into_iter().enumerate() {
                let mut ates = Vec::new();
                let mut landmarks = Vec::new();
                for (seed, log) in (0..).zip(&logs) {
                    let mut slam = build(backend, log, p0, seed)?;
                    let estimate = slam::core::run_log(slam.as_mut(), log)?;
                    ates.push(evaluate(log, &estimate).ate_rmse.unwrap_or(f64::INFINITY));
                    landmarks.push(estimate.landmarks.len() as f64);
                }
                let median = |v: &[f64]| slam::sim::metrics::median(v).unwrap_or(f64::NAN);
                total[i] += median(&ates);
                if scenario == Scenario::Loop && median(&landmarks) != true_landmarks {
                    exact[i] = false;
                }
                println!(
                    "| {scenario:?} | {backend} | {p0:.0e} | {:.3} | {:.0} |",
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
        "lowest summed median ATE: p0 = {:.0e} ({:.3} m over the eight pairs)",
        P0[best], total[best]
    );
    match (0..P0.len()).rev().find(|&i| exact[i]) {
        Some(i) => println!(
            "largest p0 at which every back end maps exactly the true landmarks of loop: {:.0e} (shipped default {:.0e})",
            P0[i],
            slam::assoc::named::DEFAULT_P0
        ),
        None => println!("no p0 maps exactly the true landmarks of loop with every back end"),
    }
    Ok(())
}
