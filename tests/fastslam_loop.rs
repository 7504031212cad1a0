//! FastSLAM on the simulator's `loop` scenario, through the facade as a user would run it:
//! against the Python reference's accuracy and against EKF SLAM on the same seeds.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::sync::Arc;

use slam::assoc::KnownIds;
use slam::core::run_log;
use slam::ekf::{EkfConfig, EkfSlam};
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};
use slam::sim::metrics::median;
use slam::sim::{Scenario, evaluate};

/// Median aligned ATE over 10 seeds of `loop` (500 steps, 8 landmarks, known ids) with
/// 100 particles. The Python reference the issue names reaches 0.18-0.19 m.
fn median_ate(variant: Variant) -> f64 {
    let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
    let ates: Vec<f64> = (0..10)
        .map(|seed| {
            let log = Scenario::Loop.generate(seed).unwrap();
            let mut f = FastSlam::for_log(&log, known.clone(), FastSlamConfig::new(variant, 100, seed)).unwrap();
            let est = run_log(&mut f, &log).unwrap();
            let eval = evaluate(&log, &est);
            assert_eq!(eval.landmarks, 8);
            eval.ate_rmse.unwrap()
        })
        .collect();
    println!("{variant:?}: aligned ATE per seed {ates:.3?}");
    median(&ates).unwrap()
}

/// Median aligned ATE of EKF SLAM (known ids) on the same 10 seeds.
fn ekf_median_ate() -> f64 {
    let ates: Vec<f64> = (0..10)
        .map(|seed| {
            let log = Scenario::Loop.generate(seed).unwrap();
            let mut ekf = EkfSlam::for_log(&log, Box::new(KnownIds), EkfConfig::default()).unwrap();
            evaluate(&log, &run_log(&mut ekf, &log).unwrap()).ate_rmse.unwrap()
        })
        .collect();
    median(&ates).unwrap()
}

#[test]
fn fastslam2_median_aligned_ate_on_loop_is_below_the_python_reference_and_near_the_ekf() {
    let (m, ekf) = (median_ate(Variant::V2), ekf_median_ate());
    println!("FastSLAM 2.0 median {m:.3} m, EKF median {ekf:.3} m");
    assert!(m < 0.18, "FastSLAM 2.0 median aligned ATE {m}");
    assert!(m <= 1.5 * ekf, "FastSLAM 2.0 {m} vs EKF {ekf}: more than 1.5x");
}

#[test]
fn fastslam1_median_aligned_ate_on_loop_is_below_the_python_reference_and_near_the_ekf() {
    let (m, ekf) = (median_ate(Variant::V1), ekf_median_ate());
    println!("FastSLAM 1.0 median {m:.3} m, EKF median {ekf:.3} m");
    assert!(m < 0.18, "FastSLAM 1.0 median aligned ATE {m}");
    assert!(m <= 3.0 * ekf, "FastSLAM 1.0 {m} vs EKF {ekf}: more than 3x");
}
