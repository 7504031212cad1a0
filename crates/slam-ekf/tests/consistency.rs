#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Monte Carlo consistency of EKF SLAM on the `loop` world with known ids: the average
//! pose NEES over 50 runs lies inside the two-sided 95% chi-square band (Bar-Shalom, Li &
//! Kirubarajan 2001, section 5.4.2: `N * ANEES ~ chi2(N * 3)`).

mod common;

use slam_assoc::KnownIds;
use slam_core::OnlineSlam;
use slam_ekf::{EkfConfig, EkfSlam};
use statrs::distribution::{ChiSquared, ContinuousCDF};

#[test]
fn average_pose_nees_is_inside_the_95_percent_band() {
    let runs = 50;
    let steps = 500;
    let mut nees_sum = vec![0.0; steps];
    for seed in 0..runs {
        let sim = common::loop_world(1000 + seed, steps);
        let mut ekf = EkfSlam::from_log(&sim.log, Box::new(KnownIds), EkfConfig::default()).unwrap();
        for step in &sim.log.steps {
            ekf.step(step).unwrap();
        }
        let est = ekf.estimate();
        assert_eq!(est.landmarks.len(), 8);
        for (k, sum) in nees_sum.iter_mut().enumerate() {
            *sum += common::pose_nees(&est.poses[k + 1], &sim.truth[k + 1]);
        }
    }
    let dof = 3.0 * runs as f64;
    let chi = ChiSquared::new(dof).unwrap();
    let (lo, hi) = (
        chi.inverse_cdf(0.025) / runs as f64,
        chi.inverse_cdf(0.975) / runs as f64,
    );
    // After the first step the pose covariance is the rank-2 image of the 2-D control
    // noise (V M V^T), so the 3-dof NEES is defined from the second step on.
    let anees: Vec<f64> = nees_sum[1..].iter().map(|s| s / runs as f64).collect();
    let n = anees.len() as f64;
    let mean = anees.iter().sum::<f64>() / n;
    let inside = anees.iter().filter(|&&a| a >= lo && a <= hi).count() as f64 / n;
    println!(
        "pose ANEES over {runs} runs x {steps} steps: time-average {mean:.3}, 95% band [{lo:.3}, {hi:.3}], \
         {:.1}% of steps inside the band",
        100.0 * inside
    );
    assert!(
        mean > lo && mean < hi,
        "time-averaged ANEES {mean} outside [{lo}, {hi}]"
    );
}
