//! EKF SLAM on the simulator's scenarios, through the facade as a user would run it:
//! `loop` with unknown association (Mahalanobis gating and JCBB) keeps exactly the eight
//! landmarks and a median aligned ATE over 10 seeds of at most 0.2 m; with known ids the
//! average pose NEES of 50 Monte Carlo runs is inside the 95% chi-square band (the default
//! first-estimates Jacobians keep the filter consistent); on the linear
//! `classroom` world no landmark's covariance determinant ever grows after initialization.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use slam::assoc::{Associator, Jcbb, KnownIds, Mahalanobis};
use slam::core::{OnlineSlam, Pose2, run_log};
use slam::ekf::{EkfConfig, EkfSlam};
use slam::sim::metrics::{ChiSquareBounds, median, pose_nees};
use slam::sim::{Scenario, evaluate};

fn median_ate_without_ids(make: fn() -> Box<dyn Associator>) -> f64 {
    let ates: Vec<f64> = (0..10)
        .map(|seed| {
            let mut log = Scenario::Loop.generate(seed).unwrap();
            for s in &mut log.steps {
                for o in &mut s.observations {
                    o.id = None;
                }
            }
            let mut ekf = EkfSlam::for_log(&log, make(), EkfConfig::default()).unwrap();
            let est = run_log(&mut ekf, &log).unwrap();
            let eval = evaluate(&log, &est);
            assert_eq!(eval.landmarks, 8, "seed {seed}: spurious or missing landmarks");
            eval.ate_rmse.unwrap()
        })
        .collect();
    println!("aligned ATE per seed {ates:.3?}");
    median(&ates).unwrap()
}

#[test]
fn loop_with_mahalanobis_gating_keeps_eight_landmarks_and_tracks_the_path() {
    let m = median_ate_without_ids(|| Box::new(Mahalanobis::default()));
    assert!(m <= 0.2, "median aligned ATE {m}");
}

#[test]
fn loop_with_jcbb_keeps_eight_landmarks_and_tracks_the_path() {
    let m = median_ate_without_ids(|| Box::new(Jcbb::default()));
    assert!(m <= 0.2, "median aligned ATE {m}");
}

#[test]
fn loop_average_pose_nees_is_bounded_by_the_95_percent_band() {
    let runs = 50;
    let steps = 500;
    // Per-step NEES summed over runs; the first step is left out: its pose covariance is
    // the rank-2 image of the 2-D control noise, so a 3-dof NEES is undefined there.
    let mut sums = vec![0.0; steps - 1];
    for seed in 0..runs {
        let log = Scenario::Loop.generate(5000 + seed as u64).unwrap();
        assert_eq!(log.steps.len(), steps);
        let mut ekf = EkfSlam::for_log(&log, Box::new(KnownIds), EkfConfig::default()).unwrap();
        let est = run_log(&mut ekf, &log).unwrap();
        let truth = &log.truth.as_ref().unwrap().poses;
        for (k, sum) in sums.iter_mut().enumerate() {
            let (e, t) = (&est.poses[k + 2], &truth[k + 2]);
            assert!((e.time - t.time).abs() < 1e-9);
            let t_pose = Pose2::new(t.position.x, t.position.y, t.heading.unwrap());
            *sum += pose_nees(&e.pose, &e.covariance.unwrap(), &t_pose).unwrap();
        }
    }
    let anees: Vec<f64> = sums.iter().map(|s| s / runs as f64).collect();
    let mean = anees.iter().sum::<f64>() / anees.len() as f64;
    let band = ChiSquareBounds::new(3, runs, 0.95).unwrap();
    let inside = anees.iter().filter(|a| band.contains(**a)).count() as f64 / anees.len() as f64;
    println!(
        "average pose NEES {mean:.3} in [{:.3}, {:.3}]; {:.1}% of steps inside",
        band.lower,
        band.upper,
        100.0 * inside
    );
    assert!(
        band.contains(mean),
        "average NEES {mean} vs [{}, {}]",
        band.lower,
        band.upper
    );
}

#[test]
fn classroom_landmark_covariance_determinants_never_increase() {
    for seed in 0..10 {
        let log = Scenario::Classroom.generate(seed).unwrap();
        let mut ekf = EkfSlam::for_log(&log, Box::new(KnownIds), EkfConfig::default()).unwrap();
        let mut last = std::collections::BTreeMap::new();
        for step in &log.steps {
            ekf.step(step).unwrap();
            for (slot, l) in ekf.state().landmarks().iter().enumerate() {
                let det = ekf.landmark(slot).unwrap().1.determinant();
                if let Some(&prev) = last.get(&l.key) {
                    assert!(
                        det <= prev * (1.0 + 1e-12),
                        "seed {seed} landmark {:?}: {prev} -> {det}",
                        l.id
                    );
                }
                last.insert(l.key, det);
            }
        }
        assert_eq!(
            ekf.estimate().landmarks.len(),
            log.truth.as_ref().unwrap().landmarks.len()
        );
    }
}
