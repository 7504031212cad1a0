//! FastSLAM on the simulator's `loop` scenario, through the facade as a user would run it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::sync::Arc;

use slam::assoc::KnownIds;
use slam::core::run_log;
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};
use slam::sim::{Scenario, evaluate};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median aligned ATE over 10 seeds of `loop` (500 steps, 8 landmarks, known ids) with
/// 100 particles. The Python reference the issue names reaches 0.18-0.19 m.
fn median_ate(variant: Variant) -> f64 {
    let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
    let ates: Vec<f64> = (0..10)
        .map(|seed| {
            let log = Scenario::Loop.generate(seed).unwrap();
            let mut f = FastSlam::for_log(&log, FastSlamConfig::new(variant, 100, seed), known.clone()).unwrap();
            let est = run_log(&mut f, &log).unwrap();
            let eval = evaluate(&log, &est);
            assert_eq!(eval.landmarks, 8);
            eval.ate_rmse.unwrap()
        })
        .collect();
    println!("{variant:?}: aligned ATE per seed {ates:.3?}");
    median(ates)
}

#[test]
fn fastslam2_median_aligned_ate_on_loop_is_below_the_python_reference() {
    let m = median_ate(Variant::V2);
    assert!(m < 0.18, "FastSLAM 2.0 median aligned ATE {m}");
}

#[test]
fn fastslam1_median_aligned_ate_on_loop_is_below_the_python_reference() {
    let m = median_ate(Variant::V1);
    assert!(m < 0.18, "FastSLAM 1.0 median aligned ATE {m}");
}
