//! Victoria Park (raw, unknown association) against GPS: the aligned position RMSE over the
//! whole run must stay below 5 m with the EKF deciding the association (`ekf-graph`), and
//! for FastSLAM 1.0 and 2.0 with maximum likelihood per particle (100 particles, seeds 0-4).
//! and for graph SLAM with its own front end (incremental smoothing). Positions are those of the GPS
//! antenna (the laser mount, `GPS_ANTENNA`). Skips, saying why, when the dataset
//! folder is absent. Run with `cargo test --release --test victoria_park -- --nocapture
//! --include-ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

mod common;

use slam::assoc::by_name;
use slam::core::{OnlineSlam, run_log};
use slam::ekf::EkfConfig;
use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam::sim::datasets::DatasetKind;
use slam::sim::evaluate;
use slam::smoothing::EkfAssociatedGraph;

/// The graph back end as `slam run --backend graph --dataset victoria-park` runs it: its
/// own front end with the default association for a log without ids (JCBB), incremental
/// smoothing, keyframes at the scans, Huber on the landmark factors. About 75 s in release.
#[test]
#[ignore = "about 75 s in release; run with --include-ignored"]
fn the_graph_front_end_on_victoria_park_is_below_five_metres() {
    let Some(log) = common::dataset(DatasetKind::VictoriaPark) else {
        return;
    };
    let strategy = slam::assoc::Strategy::default_for(&log, false);
    assert_eq!(strategy, slam::assoc::Strategy::Jcbb);
    let config = GraphSlamConfig::for_strategy(strategy);
    assert!(config.incremental.is_some());
    let started = std::time::Instant::now();
    let mut graph = GraphSlam::for_log(&log, strategy.build(0), config).unwrap();
    let estimate = run_log(&mut graph, &log).unwrap();
    let ate = evaluate(&log, &estimate).ate_rmse.unwrap();
    println!(
        "victoria park, graph (jcbb, incremental): {} steps, {} keyframes, in {:.1} s, aligned ATE {ate:.3} m, {} landmarks",
        log.steps.len(),
        graph.values().num_poses(),
        started.elapsed().as_secs_f64(),
        estimate.landmarks.len()
    );
    assert_eq!(
        estimate.poses.len(),
        log.steps.iter().filter(|s| s.control.is_some()).count() + 1
    );
    assert!(ate < 5.0, "aligned ATE {ate:.3} m");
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
            let mut filter = FastSlam::for_log(&log, factory, config).unwrap();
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
