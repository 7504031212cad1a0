//! The scenarios against their documented parameters: determinism, structure, and noise
//! statistics (sample variances within Monte Carlo tolerance of the stated ones).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;

use slam_core::{Control, LandmarkId, Log, Point2, Pose2};
use slam_sim::{Scenario, monte_carlo};

fn true_poses(log: &Log) -> Vec<Pose2> {
    log.truth
        .as_ref()
        .unwrap()
        .poses
        .iter()
        .map(|p| Pose2::new(p.position.x, p.position.y, p.heading.unwrap()))
        .collect()
}

fn landmarks(log: &Log) -> HashMap<LandmarkId, Point2> {
    log.truth
        .as_ref()
        .unwrap()
        .landmarks
        .iter()
        .map(|l| (l.id, l.position))
        .collect()
}

/// Sample variance of each column.
fn variances(rows: &[Vec<f64>]) -> Vec<f64> {
    let n = rows.len() as f64;
    (0..rows[0].len())
        .map(|k| {
            let mean = rows.iter().map(|r| r[k]).sum::<f64>() / n;
            rows.iter().map(|r| (r[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)
        })
        .collect()
}

/// `sample / expected - 1` within 5 standard errors of a variance estimate, `sqrt(2 / n)`
/// (Gaussian; smaller for uniform noise).
fn assert_variance(what: &str, sample: f64, expected: f64, n: usize) {
    let tolerance = 5.0 * (2.0 / n as f64).sqrt();
    assert!(
        (sample / expected - 1.0).abs() < tolerance,
        "{what}: sample variance {sample:.6} vs {expected:.6} (n = {n}, tolerance {tolerance:.3})"
    );
}

/// Measurement residuals `z - h(true pose, true landmark)` of every identified observation.
fn measurement_residuals(log: &Log) -> Vec<Vec<f64>> {
    let poses = true_poses(log);
    let map = landmarks(log);
    let model = log.measurement.as_model();
    // Poses: the start, then one per step; observations of step k are made at pose k + 1,
    // except that a step without control stays at the previous pose.
    let mut rows = Vec::new();
    let mut k = 0;
    for step in &log.steps {
        if step.control.is_some() {
            k += 1;
        }
        for obs in step.observations.iter().filter(|o| o.id.is_some()) {
            let z = model.predict(&poses[k], &map[&obs.id.unwrap()]).unwrap();
            rows.push(model.innovation(&obs.z, &z).as_slice().to_vec());
        }
    }
    rows
}

#[test]
fn the_same_seed_gives_the_same_log_byte_for_byte() {
    for name in ["classroom", "loop", "clutter", "city:300"] {
        let scenario: Scenario = name.parse().unwrap();
        let a = serde_json::to_string(&scenario.generate(11).unwrap()).unwrap();
        let b = serde_json::to_string(&scenario.generate(11).unwrap()).unwrap();
        let c = serde_json::to_string(&scenario.generate(12).unwrap()).unwrap();
        assert_eq!(a, b, "{name}");
        let back: Log = serde_json::from_str(&a).unwrap();
        assert_eq!(back, scenario.generate(11).unwrap(), "{name}: JSON round trip is exact");
        assert_ne!(a, c, "{name}: another seed gives another log");
    }
}

#[test]
fn monte_carlo_logs_do_not_depend_on_the_thread_count() {
    let serial: Vec<String> = (0..6)
        .map(|s| serde_json::to_string(&Scenario::Clutter.generate(s).unwrap()).unwrap())
        .collect();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let parallel = pool.install(|| {
        monte_carlo(0..6, |s| {
            serde_json::to_string(&Scenario::Clutter.generate(s).unwrap()).unwrap()
        })
    });
    assert_eq!(parallel, serial);
}

#[test]
fn loop_matches_the_python_reference_parameters() {
    let log = Scenario::Loop.generate(1).unwrap();
    assert_eq!(log.steps.len(), 500);
    assert_eq!(landmarks(&log).len(), 8);
    assert!(landmarks(&log).values().any(|p| *p == Point2::new(-10.0, 15.0)));
    // The robot drives the commanded arc exactly: after 50 s at v = 1, omega = 0.1 it is at
    // (10 sin 5, 10 (1 - cos 5)) heading 5 rad.
    let end = *true_poses(&log).last().unwrap();
    assert!((end.x - 10.0 * 5f64.sin()).abs() < 1e-9 && (end.y - 10.0 * (1.0 - 5f64.cos())).abs() < 1e-9);
    assert!((log.steps[499].time - 50.0).abs() < 1e-9);
    // Observations only within 20 m of the true position.
    let poses = true_poses(&log);
    let map = landmarks(&log);
    for (k, step) in log.steps.iter().enumerate() {
        for obs in &step.observations {
            let d = (map[&obs.id.unwrap()] - poses[k + 1].position()).norm();
            assert!(d <= 20.0, "step {k}: landmark at {d} m reported");
        }
    }
}

#[test]
fn loop_noise_statistics_match_the_parameters() {
    let logs = monte_carlo(0..10, |s| Scenario::Loop.generate(s).unwrap());
    let controls: Vec<Vec<f64>> = logs
        .iter()
        .flat_map(|l| l.steps.iter())
        .map(|s| match s.control {
            Some(Control::Velocity { v, omega, .. }) => vec![v - 1.0, omega - 0.1],
            other => panic!("{other:?}"),
        })
        .collect();
    let var = variances(&controls);
    assert_variance("speed", var[0], 0.5f64.powi(2), controls.len());
    assert_variance("turn rate", var[1], 10f64.to_radians().powi(2), controls.len());
    let residuals: Vec<Vec<f64>> = logs.iter().flat_map(measurement_residuals).collect();
    let var = variances(&residuals);
    assert_variance("range", var[0], 0.09, residuals.len());
    assert_variance("bearing", var[1], 2f64.to_radians().powi(2), residuals.len());
}

#[test]
fn classroom_follows_the_exercise() {
    for seed in 0..20 {
        let log = Scenario::Classroom.generate(seed).unwrap();
        // 20 poses: the start (a step without control that senses) and 19 moves; the
        // last pose does not sense.
        assert_eq!(log.steps.len(), 20);
        assert!(log.steps[0].control.is_none());
        assert!(log.steps[19].observations.is_empty());
        assert_eq!(log.initial_pose, Pose2::new(50.0, 50.0, 0.0));
        let map = landmarks(&log);
        assert_eq!(map.len(), 5);
        assert!(
            map.values()
                .all(|p| p.x.fract() == 0.0 && p.y.fract() == 0.0 && (0.0..100.0).contains(&p.x))
        );
        let seen: std::collections::BTreeSet<_> = log
            .steps
            .iter()
            .flat_map(|s| &s.observations)
            .map(|o| o.id.unwrap())
            .collect();
        assert_eq!(seen.len(), 5, "seed {seed}: every landmark is seen");
        for p in true_poses(&log) {
            assert!((0.0..=100.0).contains(&p.x) && (0.0..=100.0).contains(&p.y), "{p:?}");
        }
        for step in &log.steps[1..] {
            let Some(Control::Translation { dx, dy }) = step.control else {
                panic!()
            };
            assert!(
                ((dx * dx + dy * dy).sqrt() - 20.0).abs() < 1e-9,
                "commanded moves have length 20"
            );
        }
        for obs in log.steps.iter().flat_map(|s| &s.observations) {
            assert!(obs.z[0].abs() <= 50.0 && obs.z[1].abs() <= 50.0);
        }
    }
}

#[test]
fn classroom_noise_is_uniform_with_half_width_two() {
    let logs = monte_carlo(0..200, |s| Scenario::Classroom.generate(s).unwrap());
    let mut motion = Vec::new();
    for log in &logs {
        let poses = true_poses(log);
        for (k, step) in log.steps.iter().enumerate().skip(1) {
            let Some(Control::Translation { dx, dy }) = step.control else {
                panic!()
            };
            motion.push(vec![poses[k].x - poses[k - 1].x - dx, poses[k].y - poses[k - 1].y - dy]);
        }
    }
    let residuals: Vec<Vec<f64>> = logs.iter().flat_map(measurement_residuals).collect();
    for (what, rows) in [("motion", &motion), ("measurement", &residuals)] {
        assert!(
            rows.iter().flatten().all(|e| e.abs() <= 2.0),
            "{what} noise exceeds the half-width"
        );
        let var = variances(rows);
        for v in var {
            assert_variance(what, v, 4.0 / 3.0, rows.len());
        }
    }
}

#[test]
fn clutter_has_ten_percent_misses_and_false_detections() {
    let logs = monte_carlo(0..20, |s| Scenario::Clutter.generate(s).unwrap());
    let mut reported = 0usize;
    let mut false_detections = 0usize;
    let mut in_view = 0usize;
    for log in &logs {
        let poses = true_poses(log);
        let map = landmarks(log);
        let model = log.measurement.as_model();
        for (k, step) in log.steps.iter().enumerate() {
            assert!(step.observations.iter().all(|o| o.id.is_none()), "unknown association");
            let pose = poses[k + 1];
            in_view += map.values().filter(|l| (*l - pose.position()).norm() <= 20.0).count();
            reported += step.observations.len();
            // A true detection is within 6 sigma of some landmark's prediction.
            false_detections += step
                .observations
                .iter()
                .filter(|o| {
                    !map.values().any(|l| {
                        let e = model.innovation(&o.z, &model.predict(&pose, l).unwrap());
                        (e[0] / 0.3).abs() < 6.0 && (e[1] / 2f64.to_radians()).abs() < 6.0
                    })
                })
                .count();
        }
    }
    let true_detections = reported - false_detections;
    let miss_rate = 1.0 - true_detections as f64 / in_view as f64;
    let clutter_rate = false_detections as f64 / in_view as f64;
    // ~ 40000 landmarks in view: binomial standard error of a 10% rate is 0.15%.
    assert!((miss_rate - 0.1).abs() < 0.01, "miss rate {miss_rate}");
    // A few false detections land near a landmark and count as true: allow 1% for that.
    assert!(
        (clutter_rate - 0.1).abs() < 0.015,
        "false detections per landmark in view {clutter_rate}"
    );
}

#[test]
fn city_scales_by_its_landmark_count() {
    for n in [100, 2000, 10_000] {
        let log = Scenario::City { landmarks: n }.generate(4).unwrap();
        let map = landmarks(&log);
        assert_eq!(map.len(), n);
        // Every tree is 3 m beside a street centreline (streets every 20 m).
        for p in map.values() {
            let off = |v: f64| (v - 20.0 * (v / 20.0).round()).abs();
            assert!((off(p.x) - 3.0).abs() < 1e-9 || (off(p.y) - 3.0).abs() < 1e-9, "{p}");
        }
        let observed: std::collections::BTreeSet<_> = log
            .steps
            .iter()
            .flat_map(|s| &s.observations)
            .map(|o| o.id.unwrap())
            .collect();
        assert!(
            observed.len() as f64 > 0.95 * n as f64,
            "{} of {n} trees seen",
            observed.len()
        );
        let controls: Vec<Vec<f64>> = log
            .steps
            .iter()
            .filter_map(|s| match s.control {
                Some(Control::Velocity { v, omega, .. }) => Some(vec![v, omega]),
                _ => None,
            })
            .collect();
        assert_eq!(controls.len(), log.steps.len());
        if n == 10_000 {
            let residuals = measurement_residuals(&log);
            let var = variances(&residuals);
            assert_variance("city range", var[0], 0.01, residuals.len());
            assert_variance("city bearing", var[1], 1f64.to_radians().powi(2), residuals.len());
        }
    }
}

#[test]
#[ignore = "10^5 landmarks: ~200k steps; run with cargo test -p slam-sim --release -- --ignored"]
fn city_generates_a_hundred_thousand_landmarks() {
    let log = Scenario::City { landmarks: 100_000 }.generate(1).unwrap();
    assert_eq!(landmarks(&log).len(), 100_000);
    // 0.5 trees per metre of street: 2 * 72 streets of 1420 m hold 102240 >= 10^5.
    assert_eq!(log.metadata.extra["blocks_per_side"], "71");
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    println!("city:100000: {} steps, {observations} observations", log.steps.len());
}
