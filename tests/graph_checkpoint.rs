//! Graph-SLAM front-end state files: stopped after k steps, saved, dropped and resumed, the
//! online front end (re-solving every 25 steps, unknown association) ends bit for bit where
//! the uninterrupted run ends (values, factors, bookkeeping), in batch and in incremental
//! mode; a rejected step leaves the state byte for byte; bad files are refused.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use slam::assoc::by_name;
use slam::core::{Checkpoint, Log, OnlineSlam};
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam_sim::test_support::{BadSteps, assert_rejected_steps_leave_the_state, estimate_bits, loop_log};

fn assert_resume_is_lossless(log: &Log, strategy: &str, config: GraphSlamConfig, k: usize) {
    let mut whole = GraphSlam::for_log(log, by_name(strategy, 3).unwrap(), config).unwrap();
    for s in &log.steps {
        whole.step(s).unwrap();
    }
    let mut first = GraphSlam::for_log(log, by_name(strategy, 3).unwrap(), config).unwrap();
    for s in &log.steps[..k] {
        first.step(s).unwrap();
    }
    let mode = if config.incremental.is_some() {
        "incremental"
    } else {
        "batch"
    };
    let path = std::env::temp_dir().join(format!(
        "slam-graph-checkpoint-{}-{strategy}-{mode}.json",
        std::process::id()
    ));
    first.save_state(&path).unwrap();
    drop(first);
    let mut resumed = GraphSlam::resume(&path, by_name(strategy, 77).unwrap()).unwrap();
    assert_eq!(resumed.steps_done(), k as u64);
    for s in &log.steps[k..] {
        resumed.step(s).unwrap();
    }
    assert_eq!(resumed.graph(), whole.graph());
    let (a, b) = (resumed.estimate(), whole.estimate());
    assert_eq!(estimate_bits(&a), estimate_bits(&b), "{strategy}");
    assert!(b.landmarks.len() >= 8, "{strategy}: {} landmarks", b.landmarks.len());
    assert_eq!(resumed.state_bytes().unwrap(), whole.state_bytes().unwrap());
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn the_online_front_end_resumes_bit_identically_with_unknown_association() {
    let config = GraphSlamConfig {
        solve_every: Some(25),
        ..GraphSlamConfig::default()
    };
    // Stopped between two solves: the accumulated odometry covariance and the count since
    // the last solve carry over.
    assert_resume_is_lossless(&loop_log(3, Some(300), false).unwrap(), "mahalanobis", config, 137);
}

#[test]
fn the_incremental_front_end_resumes_bit_identically() {
    // The smoother is rebuilt by replaying its updates from the values they added.
    let config = GraphSlamConfig::incremental_for_strategy(slam::assoc::Strategy::Mahalanobis);
    assert_resume_is_lossless(&loop_log(3, Some(300), false).unwrap(), "mahalanobis", config, 137);
}

#[test]
fn a_rejected_step_leaves_the_incremental_state_byte_for_byte() {
    let log = loop_log(4, Some(60), true).unwrap();
    let config = GraphSlamConfig::incremental_for_strategy(slam::assoc::Strategy::Known);
    let mut graph = GraphSlam::for_log(&log, by_name("known", 0).unwrap(), config).unwrap();
    let bad = BadSteps {
        component: 1,
        measurement: f64::NEG_INFINITY,
        time: -1.0,
    };
    assert_rejected_steps_leave_the_state(&mut graph, &log, 20, bad).unwrap();
}

#[test]
fn the_batch_front_end_resumes_bit_identically_with_sampled_association() {
    assert_resume_is_lossless(
        &loop_log(5, Some(200), false).unwrap(),
        "ml-sampled",
        GraphSlamConfig::default(),
        90,
    );
}

#[test]
fn a_rejected_step_leaves_the_state_byte_for_byte() {
    let log = loop_log(4, Some(60), true).unwrap();
    let mut graph = GraphSlam::for_log(&log, by_name("known", 0).unwrap(), GraphSlamConfig::default()).unwrap();
    let bad = BadSteps {
        component: 1,
        measurement: f64::NEG_INFINITY,
        time: -1.0,
    };
    assert_rejected_steps_leave_the_state(&mut graph, &log, 20, bad).unwrap();
}

#[test]
fn files_of_another_version_or_strategy_are_refused() {
    let log = loop_log(2, Some(30), true).unwrap();
    let mut graph = GraphSlam::for_log(&log, by_name("known", 0).unwrap(), GraphSlamConfig::default()).unwrap();
    for s in &log.steps {
        graph.step(s).unwrap();
    }
    let bytes = graph.state_bytes().unwrap();
    let text = String::from_utf8(bytes.clone()).unwrap();
    let err = GraphSlam::resume_bytes(&bytes, "g.json", by_name("jcbb", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("`known`") && err.contains("`jcbb`"), "{err}");
    let newer = text.replacen("\"version\":5", "\"version\":6", 1);
    let err = GraphSlam::resume_bytes(newer.as_bytes(), "g.json", by_name("known", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("g.json") && err.contains("version 6"), "{err}");
    let ekf = text.replacen("\"backend\":\"graph\"", "\"backend\":\"ekf\"", 1);
    let err = GraphSlam::resume_bytes(ekf.as_bytes(), "g.json", by_name("known", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("`ekf`"), "{err}");
    // A pose time without a pose value is caught on the way in, not at the next step.
    let poses = graph.values().num_poses();
    let extra_time = text.replacen("\"times\":[", "\"times\":[-1.0,", 1);
    let err = GraphSlam::resume_bytes(extra_time.as_bytes(), "g.json", by_name("known", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!("x{poses}")) || err.contains(&poses.to_string()),
        "{err}"
    );
}
