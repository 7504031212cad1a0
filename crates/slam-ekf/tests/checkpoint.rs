#![allow(clippy::unwrap_used, clippy::expect_used)]
//! EKF SLAM state files: a run stopped after k steps, saved, dropped and resumed from the
//! file ends bit for bit where the uninterrupted run ends (mean, covariance, landmark keys,
//! report, candidate tracker, the sampled strategy's generator); a rejected step leaves the
//! saved state byte for byte as it was; files of another version or strategy are refused.

use std::path::PathBuf;

use slam_assoc::{CandidatePolicy, by_name};
use slam_core::{Checkpoint, Control, Estimate, Log, OnlineSlam, Pose2};
use slam_ekf::{EkfConfig, EkfError, EkfSlam, ViewRegion};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slam-ekf-checkpoint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn loop_log(seed: u64, ids: bool) -> Log {
    let mut log = slam_sim::Scenario::Loop.generate(seed).unwrap();
    if !ids {
        log.steps
            .iter_mut()
            .flat_map(|s| s.observations.iter_mut())
            .for_each(|o| o.id = None);
    }
    log
}

/// Every number of an estimate, as bits.
fn estimate_bits(e: &Estimate) -> Vec<u64> {
    let mut bits = Vec::new();
    for p in &e.poses {
        bits.extend([p.time, p.pose.x, p.pose.y, p.pose.theta].map(f64::to_bits));
        bits.extend(p.covariance.unwrap().iter().map(|v| v.to_bits()));
    }
    for l in &e.landmarks {
        bits.push(l.id.0 as u64);
        bits.extend([l.position.x, l.position.y].map(f64::to_bits));
        bits.extend(l.covariance.unwrap().iter().map(|v| v.to_bits()));
    }
    bits
}

/// Run `log` through once, and again stopped after `k` steps, saved, dropped and resumed
/// with a freshly built strategy (another seed: the file must restore its generator).
fn assert_resume_is_lossless(log: &Log, strategy: &str, config: EkfConfig, k: usize) {
    let mut whole = EkfSlam::from_log(log, by_name(strategy, 11).unwrap(), config.clone()).unwrap();
    for s in &log.steps {
        whole.step(s).unwrap();
    }
    let mut first = EkfSlam::from_log(log, by_name(strategy, 11).unwrap(), config).unwrap();
    for s in &log.steps[..k] {
        first.step(s).unwrap();
    }
    let path = scratch(&format!("{strategy}-{k}.json"));
    first.save_state(&path).unwrap();
    drop(first);
    let mut resumed = EkfSlam::resume(&path, by_name(strategy, 999).unwrap()).unwrap();
    assert_eq!(resumed.steps_done(), k as u64);
    for s in &log.steps[k..] {
        resumed.step(s).unwrap();
    }
    assert_eq!(
        estimate_bits(&resumed.estimate()),
        estimate_bits(&whole.estimate()),
        "{strategy}"
    );
    let (a, b) = (resumed.state(), whole.state());
    assert_eq!(
        a.covariance()
            .to_dense()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>(),
        b.covariance()
            .to_dense()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
    assert_eq!(resumed.last_report(), whole.last_report());
    assert_eq!(
        resumed.state_bytes().unwrap(),
        whole.state_bytes().unwrap(),
        "{strategy}"
    );
    assert!(
        whole.landmark_count() >= 8,
        "{strategy}: {} landmarks",
        whole.landmark_count()
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn a_resumed_run_is_bit_identical_with_known_ids() {
    assert_resume_is_lossless(&loop_log(3, true), "known", EkfConfig::default(), 240);
}

#[test]
fn a_resumed_run_is_bit_identical_with_candidates_and_covariance_growth() {
    // Unknown association with landmark candidates (the tracker's counts are state), and a
    // covariance reserved for 2 landmarks so that it grows before and after the stop.
    let config = EkfConfig {
        reserve_landmarks: 2,
        candidates: Some(CandidatePolicy {
            confirm_after: 3,
            window: 20,
            drop_after_misses: Some(30),
        }),
        view: Some(ViewRegion {
            max_range: 20.0,
            half_angle: std::f64::consts::PI,
        }),
        ..EkfConfig::default()
    };
    assert_resume_is_lossless(&loop_log(5, false), "mahalanobis", config, 77);
}

#[test]
fn a_resumed_run_is_bit_identical_with_sampled_association() {
    // The sampled maximum-likelihood strategy draws from a generator: its position is saved.
    assert_resume_is_lossless(&loop_log(6, false), "ml-sampled", EkfConfig::default(), 150);
}

#[test]
fn a_rejected_step_leaves_the_saved_state_byte_for_byte() {
    let log = loop_log(4, true);
    let mut ekf = EkfSlam::from_log(&log, by_name("known", 0).unwrap(), EkfConfig::default()).unwrap();
    for s in &log.steps[..60] {
        ekf.step(s).unwrap();
    }
    let before = ekf.state_bytes().unwrap();
    let good = &log.steps[60];
    let observed = log.steps[60..].iter().position(|s| !s.observations.is_empty()).unwrap() + 60;
    let mut bad_steps = Vec::new();
    let mut nan_control = good.clone();
    nan_control.control = Some(Control::Velocity {
        v: f64::NAN,
        omega: 0.1,
        dt: 0.1,
    });
    bad_steps.push(nan_control);
    let mut inf_measurement = log.steps[observed].clone();
    inf_measurement.observations[0].z[1] = f64::INFINITY;
    bad_steps.push(inf_measurement);
    let mut no_id = log.steps[observed].clone();
    no_id.observations[0].id = None;
    bad_steps.push(no_id);
    let mut back_in_time = good.clone();
    back_in_time.time = -1.0;
    bad_steps.push(back_in_time);
    for bad in &bad_steps {
        assert!(ekf.step(bad).is_err());
        assert_eq!(ekf.state_bytes().unwrap(), before, "changed by {bad:?}");
    }
    ekf.step(good).unwrap();
    assert_ne!(ekf.state_bytes().unwrap(), before);
}

#[test]
fn files_of_another_version_or_strategy_are_refused() {
    let log = loop_log(2, true);
    let mut ekf = EkfSlam::from_log(&log, by_name("known", 0).unwrap(), EkfConfig::default()).unwrap();
    for s in &log.steps[..10] {
        ekf.step(s).unwrap();
    }
    let bytes = ekf.state_bytes().unwrap();
    let text = String::from_utf8(bytes.clone()).unwrap();
    let newer = text.replacen("\"version\":1", "\"version\":2", 1);
    let err = EkfSlam::resume_bytes(newer.as_bytes(), "s.json", by_name("known", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("s.json") && err.contains("version 2"), "{err}");
    let other = text.replacen("\"backend\":\"ekf\"", "\"backend\":\"graph\"", 1);
    let err = EkfSlam::resume_bytes(other.as_bytes(), "s.json", by_name("known", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("`graph`"), "{err}");
    let err = EkfSlam::resume_bytes(&bytes, "s.json", by_name("jcbb", 0).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("`known`") && err.contains("`jcbb`"), "{err}");
    let truncated = &bytes[..bytes.len() / 2];
    assert!(matches!(
        EkfSlam::resume_bytes(truncated, "s.json", by_name("known", 0).unwrap()),
        Err(EkfError::State(_))
    ));
    let missing = EkfSlam::resume(&scratch("absent.json"), by_name("known", 0).unwrap());
    assert!(missing.unwrap_err().to_string().contains("absent.json"));
    // A filter built from model objects has no models to write.
    let objects = EkfSlam::new(
        Box::new(log.motion),
        Box::new(log.measurement),
        by_name("known", 0).unwrap(),
        Pose2::identity(),
        nalgebra::Matrix3::zeros(),
        0.0,
        EkfConfig::default(),
    )
    .unwrap();
    assert!(objects.state_bytes().unwrap_err().to_string().contains("from_log"));
}
