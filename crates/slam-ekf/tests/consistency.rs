#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Monte Carlo consistency of EKF SLAM on the `loop` world with known ids: the pose NEES
//! averaged over 50 runs (`N * ANEES ~ chi2(3 N)` for a consistent filter, Bar-Shalom, Li &
//! Kirubarajan 2001, section 5.4.2), then over the 500 steps.
//!
//! With Jacobians at the current estimate, the standard EKF is optimistic on this world
//! (heading noise 10 deg/s): over disjoint sets of 50 seeds its time-averaged ANEES is 3.08,
//! 4.02 and 3.70 against the 95% band [2.36, 3.72], and it grows along the run, the known
//! EKF-SLAM inconsistency (Bailey et al., *Consistency of the EKF-SLAM algorithm*, IROS 2006;
//! Huang, Mourikis & Roumeliotis, ICRA 2008). The default first-estimates Jacobians
//! (FEJ-EKF) remove it: the test asserts their ANEES is inside the band for every set, and
//! below the standard EKF's.

mod common;

use slam_assoc::KnownIds;
use slam_core::OnlineSlam;
use slam_ekf::{EkfConfig, EkfSlam, Linearization};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Time-averaged ANEES of 50 runs with seeds `first..first + 50` and the fraction of steps
/// whose ANEES is inside the band.
fn anees(first: u64, runs: usize, band: (f64, f64), linearization: Linearization) -> (f64, f64) {
    let steps = 500;
    let mut nees_sum = vec![0.0; steps];
    for seed in 0..runs as u64 {
        let sim = common::loop_world(first + seed, steps);
        let config = EkfConfig {
            linearization,
            ..EkfConfig::default()
        };
        let mut ekf = EkfSlam::for_log(&sim.log, Box::new(KnownIds), config).unwrap();
        for step in &sim.log.steps {
            ekf.step(step).unwrap();
        }
        let est = ekf.estimate();
        assert_eq!(est.landmarks.len(), 8);
        for (k, sum) in nees_sum.iter_mut().enumerate() {
            *sum += common::pose_nees(&est.poses[k + 1], &sim.truth[k + 1]);
        }
    }
    // After the first step the pose covariance is the rank-2 image of the 2-D control
    // noise (V M V^T), so the 3-dof NEES is defined from the second step on.
    let per_step: Vec<f64> = nees_sum[1..].iter().map(|s| s / runs as f64).collect();
    let n = per_step.len() as f64;
    let inside = per_step.iter().filter(|&&a| a >= band.0 && a <= band.1).count() as f64 / n;
    (per_step.iter().sum::<f64>() / n, inside)
}

#[test]
fn average_pose_nees_is_inside_the_95_percent_band() {
    let runs = 50;
    let chi = ChiSquared::new(3.0 * runs as f64).unwrap();
    let band = (
        chi.inverse_cdf(0.025) / runs as f64,
        chi.inverse_cdf(0.975) / runs as f64,
    );
    for first in [1000, 100, 0] {
        let (mean, inside) = anees(first, runs, band, Linearization::FirstEstimates);
        let (standard, _) = anees(first, runs, band, Linearization::Current);
        println!(
            "seeds {first}..{}: time-averaged ANEES {mean:.3} (standard EKF {standard:.3}), 95% band [{:.3}, {:.3}], {:.1}% of steps inside",
            first + runs as u64,
            band.0,
            band.1,
            100.0 * inside
        );
        assert!(band.0 < mean && mean < band.1, "ANEES {mean} vs band {band:?}");
        assert!(
            mean < standard,
            "FEJ ANEES {mean} not below the standard EKF's {standard}"
        );
    }
}
