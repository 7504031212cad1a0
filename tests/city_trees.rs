//! FastSLAM on City Trees 10000 (iSAM, 10,000 odometry steps, 100 landmarks, known ids)
//! against EKF SLAM on the same log: the median over seeds 0-9 at 100 particles, each
//! variant at its default resampling threshold
//! ([`slam::fastslam::Variant::default_resample_threshold`], chosen on simulation, not
//! here). FastSLAM 1.0 does not hold this log yet: its test is an expected failure, which
//! fails (asking to be flipped) once 1.0 comes within 3x of the EKF. Skips, saying why,
//! when the dataset folder is absent.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

mod common;

use std::sync::Arc;

use slam::assoc::KnownIds;
use slam::core::{Log, run_log};
use slam::ekf::{EkfConfig, EkfSlam};
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};
use slam::sim::datasets::DatasetKind;
use slam::sim::evaluate;
use slam::sim::metrics::median;

/// Median aligned ATE and median landmark RMSE over seeds 0-9, 100 particles.
fn fastslam_medians(log: &Log, variant: Variant) -> (f64, f64) {
    let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
    let (ates, maps): (Vec<f64>, Vec<f64>) = (0..10)
        .map(|seed| {
            let config = FastSlamConfig::new(variant, 100, seed);
            let mut filter = FastSlam::for_log(log, known.clone(), config).unwrap();
            let e = evaluate(log, &run_log(&mut filter, log).unwrap());
            (e.ate_rmse.unwrap(), e.landmark_rmse.unwrap())
        })
        .unzip();
    println!("{variant:?}: aligned ATE per seed {ates:.2?}, landmark RMSE {maps:.2?}");
    (median(&ates).unwrap(), median(&maps).unwrap())
}

/// The EKF's aligned ATE (one joint Gaussian, no seed): 1.294 m.
fn ekf_ate(log: &Log) -> f64 {
    let mut ekf = EkfSlam::for_log(log, Box::new(KnownIds), EkfConfig::default()).unwrap();
    evaluate(log, &run_log(&mut ekf, log).unwrap()).ate_rmse.unwrap()
}

#[test]
fn fastslam2_holds_city_trees_within_1_5x_of_the_ekf_with_a_map_below_two_metres() {
    let Some(log) = common::dataset(DatasetKind::CityTrees) else {
        return;
    };
    let ((ate, map), ekf) = (fastslam_medians(&log, Variant::V2), ekf_ate(&log));
    println!(
        "FastSLAM 2.0: median ATE {ate:.3} m ({:.2}x the EKF's {ekf:.3} m), median landmark RMSE {map:.3} m",
        ate / ekf
    );
    // Measured 1.880 m (1.45x) and 1.557 m; at the former default threshold (0.5) 3.33 m
    // and 2.93 m.
    assert!(
        ate <= 1.5 * ekf,
        "FastSLAM 2.0 median ATE {ate} m against the EKF's {ekf} m"
    );
    assert!(map < 2.0, "FastSLAM 2.0 median landmark RMSE {map} m");
}

#[test]
fn expected_failure_fastslam1_is_not_yet_within_three_times_the_ekf() {
    let Some(log) = common::dataset(DatasetKind::CityTrees) else {
        return;
    };
    let ((ate, map), ekf) = (fastslam_medians(&log, Variant::V1), ekf_ate(&log));
    println!("FastSLAM 1.0: median ATE {ate:.3} m against the EKF's {ekf:.3} m, median landmark RMSE {map:.3} m");
    // Measured 33.5 m: worse than dead reckoning (28.5 m). When this assertion fails, 1.0
    // has reached the bound: assert `ate <= 3.0 * ekf` instead and rename the test.
    assert!(
        ate > 3.0 * ekf,
        "FastSLAM 1.0 now reaches {ate:.3} m <= 3x the EKF's {ekf:.3} m: flip this expected failure"
    );
}
