//! Victoria Park (raw, unknown association) against GPS: the aligned position RMSE over the
//! whole run must stay below 5 m with the EKF deciding the association (`ekf-graph`), and
//! for FastSLAM 1.0 and 2.0 with maximum likelihood per particle (100 particles, seeds 0-4).
//! Graph SLAM with its own online front end does not reach it yet: its test is an expected
//! failure, which fails (asking to be flipped) once the front end gets below 5 m. Positions are those of the GPS
//! antenna (the laser mount, `GPS_ANTENNA`). Skips, saying why, when the dataset
//! folder is absent. Run with `cargo test --release --test victoria_park -- --nocapture
//! --include-ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

mod common;

use slam::assoc::by_name;
use slam::core::{OnlineSlam, run_log};
use slam::ekf::EkfConfig;
use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
use slam::graph::online::{GraphSlam, GraphSlamConfig, ONLINE_SOLVE_EVERY};
use slam::sim::datasets::DatasetKind;
use slam::sim::evaluate;
use slam::smoothing::EkfAssociatedGraph;

#[test]
#[ignore = "minutes in release; run with --include-ignored"]
fn expected_failure_the_graph_front_end_is_not_yet_below_five_metres() {
    let Some(log) = common::dataset(DatasetKind::VictoriaPark) else {
        return;
    };
    let config = GraphSlamConfig::for_strategy(slam::assoc::Strategy::Mahalanobis);
    let started = std::time::Instant::now();
    let mut graph = GraphSlam::for_log(&log, by_name("mahalanobis", 0).unwrap(), config).unwrap();
    let estimate = run_log(&mut graph, &log).unwrap();
    let ate = evaluate(&log, &estimate).ate_rmse.unwrap();
    println!(
        "victoria park, graph (mahalanobis, solve every {ONLINE_SOLVE_EVERY} and on loop closures): {} steps in {:.1} s, \
         aligned ATE {ate:.3} m, {} landmarks",
        log.steps.len(),
        started.elapsed().as_secs_f64(),
        estimate.landmarks.len()
    );
    // What is left: wrong associations after the first loop closure (step ~5200) that the
    // re-solves do not undo. When this assertion fails, the front end has reached the bound:
    // assert `ate < 5.0` instead and rename the test.
    assert!(
        ate >= 5.0,
        "the graph front end now reaches {ate:.3} m < 5 m: flip this expected failure"
    );
}

#[test]
#[ignore = "about half a minute in release; run with --include-ignored"]
fn victoria_park_smoothed_on_ekf_associations_is_below_five_metres() {
    let Some(log) = common::dataset(DatasetKind::VictoriaPark) else {
        return;
    };
    let started = std::time::Instant::now();
    let mut combined = EkfAssociatedGraph::for_log(
        &log,
        by_name("mahalanobis", 0).unwrap(),
        EkfConfig::default(),
        GraphSlamConfig::default(),
    )
    .unwrap();
    let estimate = run_log(&mut combined, &log).unwrap();
    let (smoothed, filtered) = (
        evaluate(&log, &estimate).ate_rmse.unwrap(),
        evaluate(&log, &combined.ekf().estimate()).ate_rmse.unwrap(),
    );
    println!(
        "victoria park, ekf-graph (mahalanobis): {} steps in {:.1} s, aligned ATE {smoothed:.3} m (its EKF {filtered:.3} m), {} landmarks",
        log.steps.len(),
        started.elapsed().as_secs_f64(),
        estimate.landmarks.len()
    );
    assert!(smoothed < 5.0, "aligned ATE {smoothed} m");
    assert!(smoothed < filtered, "smoothing {smoothed} m, filter {filtered} m");
}

#[test]
#[ignore = "about two minutes in release; run with --include-ignored"]
fn fastslam_with_maximum_likelihood_is_below_five_metres_on_every_seed() {
    // Seed 0 is the README's row; the seed changes every particle's draws, so each of
    // seeds 0-4 must hold the bound on its own.
    let Some(log) = common::dataset(DatasetKind::VictoriaPark) else {
        return;
    };
    for variant in [Variant::V1, Variant::V2] {
        let mut errors = Vec::new();
        for seed in 0..5 {
            let mut config = FastSlamConfig::new(variant, 100, seed);
            config.candidates = CandidateSearch::SPATIAL;
            let factory: AssociatorFactory = std::sync::Arc::new(|seed| by_name("ml", seed).unwrap());
            let started = std::time::Instant::now();
            let mut filter = FastSlam::for_log(&log, config, factory).unwrap();
            let estimate = run_log(&mut filter, &log).unwrap();
            let ate = evaluate(&log, &estimate).ate_rmse.unwrap();
            println!(
                "victoria park, {variant:?} (ml, 100 particles, seed {seed}): {:.1} s, aligned ATE {ate:.3} m, {} landmarks",
                started.elapsed().as_secs_f64(),
                estimate.landmarks.len()
            );
            errors.push(ate);
        }
        assert!(errors.iter().all(|&e| e < 5.0), "{variant:?}: aligned ATE {errors:?} m");
    }
}
