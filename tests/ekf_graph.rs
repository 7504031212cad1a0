//! `EkfAssociatedGraph`: the graph half sees exactly the filter's associations, known ids
//! survive, and a refused step changes neither half (Victoria Park: `victoria_park.rs`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use slam::assoc::{KnownIds, by_name};
use slam::core::{Checkpoint, LandmarkId, Log, OnlineSlam, run_log};
use slam::ekf::{EkfConfig, EkfSlam};
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam::sim::test_support::BadSteps;
use slam::sim::{Scenario, evaluate};
use slam::smoothing::EkfAssociatedGraph;

/// The combined back end for `log` with association `strategy` and default settings.
fn ekf_graph(log: &Log, strategy: &str) -> EkfAssociatedGraph {
    EkfAssociatedGraph::for_log(
        log,
        by_name(strategy, 0).unwrap(),
        EkfConfig::default(),
        GraphSlamConfig::default(),
    )
    .unwrap()
}

fn unlabelled_loop(seed: u64) -> Log {
    let mut log = Scenario::Loop.generate(seed).unwrap();
    for o in log.steps.iter_mut().flat_map(|s| s.observations.iter_mut()) {
        o.id = None;
    }
    log
}

/// The independent path: run the EKF alone, label each step's observations with the keys
/// of its last report, then run graph SLAM with known ids on that log.
fn relabelled_by_a_separate_filter(log: &Log) -> Log {
    let mut ekf = EkfSlam::for_log(log, by_name("mahalanobis", 0).unwrap(), EkfConfig::default()).unwrap();
    let mut labelled = log.clone();
    for (step, out) in log.steps.iter().zip(labelled.steps.iter_mut()) {
        ekf.step(step).unwrap();
        out.observations = ekf
            .last_report()
            .outcomes
            .iter()
            .filter_map(|o| {
                let mut obs = step.observations[o.observation];
                obs.id = Some(LandmarkId(o.landmark?.index()));
                Some(obs)
            })
            .collect();
    }
    labelled
}

#[test]
fn the_graph_half_is_graph_slam_on_the_filters_associations() {
    for seed in [1, 5] {
        let log = unlabelled_loop(seed);
        let mut combined = ekf_graph(&log, "mahalanobis");
        let estimate = run_log(&mut combined, &log).unwrap();
        let labelled = relabelled_by_a_separate_filter(&log);
        let mut graph = GraphSlam::for_log(&labelled, Box::new(KnownIds), GraphSlamConfig::default()).unwrap();
        let reference = run_log(&mut graph, &labelled).unwrap();
        assert_eq!(estimate.poses, reference.poses);
        assert_eq!(
            estimate.landmarks, reference.landmarks,
            "unknown ids: the filter's keys"
        );
        assert_eq!(estimate.backend, "ekf-graph");
        let (smoothed, filtered) = (
            evaluate(&log, &estimate).ate_rmse.unwrap(),
            evaluate(&log, &combined.ekf().estimate()).ate_rmse.unwrap(),
        );
        println!("loop seed {seed}: ekf-graph ATE {smoothed:.4} m, its EKF {filtered:.6} m");
        assert_eq!(estimate.landmarks.len(), 8);
        assert!(smoothed < 0.1, "{smoothed}");
    }
}

#[test]
fn with_known_ids_the_landmarks_keep_theirs() {
    let log = Scenario::Loop.generate(3).unwrap();
    let mut combined = ekf_graph(&log, "known");
    let estimate = run_log(&mut combined, &log).unwrap();
    let eval = evaluate(&log, &estimate);
    println!("loop seed 3, known ids: landmark RMSE {:?}", eval.landmark_rmse);
    let mut ids: Vec<usize> = estimate.landmarks.iter().map(|l| l.id.0).collect();
    ids.sort_unstable();
    let mut truth: Vec<usize> = log.truth.as_ref().unwrap().landmarks.iter().map(|l| l.id.0).collect();
    truth.sort_unstable();
    assert_eq!(ids, truth);
    assert!(eval.landmark_rmse.unwrap() < 0.1);
}

#[test]
fn a_refused_step_changes_neither_half() {
    let log = unlabelled_loop(2);
    let mut combined = ekf_graph(&log, "mahalanobis");
    for s in &log.steps[..30] {
        combined.step(s).unwrap();
    }
    let (ekf_before, graph_before) = (
        combined.ekf().state_bytes().unwrap(),
        combined.graph().state_bytes().unwrap(),
    );
    let spoil = BadSteps {
        component: 0,
        measurement: f64::INFINITY,
        time: 0.0,
    };
    let [nan_control, inf_measurement, _without_id, back_in_time] = spoil.steps(&log, 30).unwrap();
    // Without an id is how every observation of this log comes: not a bad step here.
    for bad in [nan_control, inf_measurement, back_in_time] {
        assert!(combined.step(&bad).is_err(), "{bad:?}");
    }
    assert_eq!(combined.ekf().state_bytes().unwrap(), ekf_before);
    assert_eq!(combined.graph().state_bytes().unwrap(), graph_before);
    combined.step(&log.steps[30]).unwrap();
    assert_ne!(combined.graph().state_bytes().unwrap(), graph_before);
}
