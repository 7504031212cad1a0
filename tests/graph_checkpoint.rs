//! Graph-SLAM front-end state files: stopped after k steps, saved, dropped and resumed, the
//! online front end (re-solving every 25 steps, unknown association) ends bit for bit where
//! the uninterrupted run ends (values, factors, bookkeeping); a rejected step leaves the
//! state byte for byte; bad files are refused.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use slam::assoc::by_name;
use slam::core::{Checkpoint, Control, Estimate, Log, OnlineSlam};
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam::sim::Scenario;

fn loop_log(seed: u64, steps: usize, ids: bool) -> Log {
    let mut log = Scenario::Loop.generate(seed).unwrap();
    log.steps.truncate(steps);
    if !ids {
        log.steps
            .iter_mut()
            .flat_map(|s| s.observations.iter_mut())
            .for_each(|o| o.id = None);
    }
    log
}

fn estimate_bits(e: &Estimate) -> Vec<u64> {
    let mut bits = Vec::new();
    for p in &e.poses {
        bits.extend([p.time, p.pose.x, p.pose.y, p.pose.theta].map(f64::to_bits));
    }
    for l in &e.landmarks {
        bits.push(l.id.0 as u64);
        bits.extend([l.position.x, l.position.y].map(f64::to_bits));
    }
    bits
}

fn assert_resume_is_lossless(log: &Log, strategy: &str, config: GraphSlamConfig, k: usize) {
    let mut whole = GraphSlam::for_log(log, by_name(strategy, 3).unwrap(), config).unwrap();
    for s in &log.steps {
        whole.step(s).unwrap();
    }
    let mut first = GraphSlam::for_log(log, by_name(strategy, 3).unwrap(), config).unwrap();
    for s in &log.steps[..k] {
        first.step(s).unwrap();
    }
    let path = std::env::temp_dir().join(format!("slam-graph-checkpoint-{}-{strategy}.json", std::process::id()));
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
    assert_resume_is_lossless(&loop_log(3, 300, false), "mahalanobis", config, 137);
}

#[test]
fn the_batch_front_end_resumes_bit_identically_with_sampled_association() {
    assert_resume_is_lossless(&loop_log(5, 200, false), "ml-sampled", GraphSlamConfig::default(), 90);
}

#[test]
fn a_rejected_step_leaves_the_state_byte_for_byte() {
    let log = loop_log(4, 60, true);
    let mut graph = GraphSlam::for_log(&log, by_name("known", 0).unwrap(), GraphSlamConfig::default()).unwrap();
    for s in &log.steps[..20] {
        graph.step(s).unwrap();
    }
    let before = graph.state_bytes().unwrap();
    let good = &log.steps[20];
    let observed = log.steps[20..].iter().position(|s| !s.observations.is_empty()).unwrap() + 20;
    let mut nan_control = good.clone();
    nan_control.control = Some(Control::Velocity {
        v: f64::NAN,
        omega: 0.1,
        dt: 0.1,
    });
    let mut inf_measurement = log.steps[observed].clone();
    inf_measurement.observations[0].z[1] = f64::NEG_INFINITY;
    let mut no_id = log.steps[observed].clone();
    no_id.observations[0].id = None;
    let mut back_in_time = good.clone();
    back_in_time.time = -1.0;
    for bad in [nan_control, inf_measurement, no_id, back_in_time] {
        assert!(graph.step(&bad).is_err());
        assert_eq!(graph.state_bytes().unwrap(), before, "changed by {bad:?}");
    }
    graph.step(good).unwrap();
    assert_ne!(graph.state_bytes().unwrap(), before);
}

#[test]
fn files_of_another_version_or_strategy_are_refused() {
    let log = loop_log(2, 30, true);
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
    let newer = text.replacen("\"version\":2", "\"version\":3", 1);
    let err = GraphSlam::resume_bytes(newer.as_bytes(), "g.json", by_name("known", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("g.json") && err.contains("version 3"), "{err}");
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
