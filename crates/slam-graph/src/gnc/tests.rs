//! Unit tests of `gnc`.

use nalgebra::Matrix3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slam_core::Pose2;

use super::*;
use crate::key::PoseKey;
use crate::noise::Information;
use crate::outliers::{Classification, OutlierCount, OutlierParams, inject_outliers, position_ate};

#[test]
fn weight_updates_match_hand_computations() {
    let gm = Surrogate::GemanMcClure;
    // c^2 = 4, mu = 2: w = (8 / (8 + s))^2; s = 8 gives 1/4, s = 0 gives 1.
    assert!((gm.evaluate(8.0, 4.0, 2.0).1 - 0.25).abs() < 1e-15);
    assert!((gm.evaluate(0.0, 4.0, 2.0).1 - 1.0).abs() < 1e-15);
    // rho = 8 * 8 / 16 = 4.
    assert!((gm.evaluate(8.0, 4.0, 2.0).0 - 4.0).abs() < 1e-15);
    // c^2 = 1, mu = 1, s = 3: w = (1 / 4)^2.
    assert!((gm.evaluate(3.0, 1.0, 1.0).1 - 0.0625).abs() < 1e-15);

    let tls = Surrogate::TruncatedLeastSquares;
    // c^2 = 4, mu = 1: the band is [2, 8].
    assert_eq!(tls.evaluate(1.0, 4.0, 1.0), (1.0, 1.0));
    assert_eq!(tls.evaluate(9.0, 4.0, 1.0), (4.0, 0.0));
    // s = 4: w = c sqrt(mu (mu + 1)) / |r| - mu = 2 sqrt(2) / 2 - 1.
    let (rho, w) = tls.evaluate(4.0, 4.0, 1.0);
    assert!((w - (2f64.sqrt() - 1.0)).abs() < 1e-15, "{w}");
    // rho = 2 c |r| sqrt(2) - (c^2 + s) = 8 sqrt(2) - 8.
    assert!((rho - (8.0 * 2f64.sqrt() - 8.0)).abs() < 1e-12, "{rho}");
    // mu = 3, c^2 = 1: band [0.75, 4/3]; s = 1: w = sqrt(12) - 3.
    assert!((tls.evaluate(1.0, 1.0, 3.0).1 - (12f64.sqrt() - 3.0)).abs() < 1e-15);
}

#[test]
fn weights_are_the_surrogate_derivatives_and_the_limits_are_the_robust_costs() {
    for surrogate in [Surrogate::GemanMcClure, Surrogate::TruncatedLeastSquares] {
        for mu in [0.05, 0.7, 1.0, 4.0, 100.0] {
            for s in [0.01, 0.3, 1.0, 1.9, 2.2, 3.5, 10.0, 400.0] {
                let h = 1e-7 * s;
                let d = (surrogate.evaluate(s + h, 2.0, mu).0 - surrogate.evaluate(s - h, 2.0, mu).0) / (2.0 * h);
                let w = surrogate.evaluate(s, 2.0, mu).1;
                assert!((d - w).abs() < 1e-6, "{surrogate:?} mu {mu} s {s}: {d} vs {w}");
                assert!((0.0..=1.0).contains(&w), "{surrogate:?} mu {mu} s {s}: {w}");
            }
        }
    }
    // GM at mu = 1 is the Geman-McClure kernel with c^2 = 2.
    for s in [0.1, 2.0, 50.0] {
        let a = Surrogate::GemanMcClure.evaluate(s, 2.0, 1.0);
        let b = RobustKernel::GemanMcClure(2f64.sqrt()).evaluate(s);
        assert!((a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12, "{a:?} {b:?}");
    }
    // TLS for large mu is min(s, c^2); for tiny mu no factor is cut off below
    // s = (mu + 1) / mu c^2.
    let tls = Surrogate::TruncatedLeastSquares;
    assert!((tls.evaluate(1.5, 2.0, 1e9).0 - 1.5).abs() < 1e-6);
    assert_eq!(tls.evaluate(2.5, 2.0, 1e9).0, 2.0);
    assert!(tls.evaluate(150.0, 2.0, 1e-2).1 > 0.0);
    assert_eq!(tls.evaluate(203.0, 2.0, 1e-2).1, 0.0);
}

#[test]
fn thresholds_are_chi_square_quantiles() {
    // chi2 inverse CDF at 0.99: 9.2103 (2 dof), 11.3449 (3 dof).
    let t = InlierThreshold::Chi2Quantile(0.99);
    assert!((t.value(2).unwrap() - 9.2103).abs() < 1e-3);
    assert!((t.value(3).unwrap() - 11.3449).abs() < 1e-3);
    assert_eq!(InlierThreshold::Chi2(5.0).value(3).unwrap(), 5.0);
    assert!(InlierThreshold::Chi2Quantile(1.0).value(3).is_err());
    assert!(InlierThreshold::Chi2(-1.0).value(3).is_err());
}

/// Four laps of a 4 m square in 1 m steps (16 poses a lap), each pose after the first
/// lap closing a loop to the pose one lap earlier; measurements with uniform noise
/// (about 0.04 chi2 per factor, as small against the inlier threshold as in M3500).
fn square_laps(seed: u64) -> (Graph, Values) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let truth: Vec<Pose2> = (0..64)
        .map(|k| {
            let (side, step) = ((k % 16) / 4, (k % 4) as f64);
            let theta = std::f64::consts::FRAC_PI_2 * side as f64;
            let corner = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)][side];
            Pose2::new(corner.0 + step * theta.cos(), corner.1 + step * theta.sin(), theta)
        })
        .collect();
    let info = Information::pose(
        &Matrix3::from_diagonal(&nalgebra::Vector3::new(400.0, 400.0, 2500.0)),
        "t",
    )
    .unwrap();
    let mut noisy = |a: &Pose2, b: &Pose2| {
        let d = a.between(b);
        Pose2::new(
            d.x + rng.random_range(-0.01..0.01),
            d.y + rng.random_range(-0.01..0.01),
            d.theta + rng.random_range(-0.004..0.004),
        )
    };
    let mut graph = Graph::new();
    let mut values = Values::new();
    values.insert(PoseKey(0), truth[0]);
    for k in 1..truth.len() {
        let z = noisy(&truth[k - 1], &truth[k]);
        let prev = values.get(PoseKey(k as u64 - 1)).unwrap();
        values.insert(PoseKey(k as u64), prev.compose(&z));
        graph.add_factor(Factor::between(PoseKey(k as u64 - 1), PoseKey(k as u64), z, info.clone()).unwrap());
    }
    for k in 16..truth.len() {
        let z = noisy(&truth[k - 16], &truth[k]);
        graph.add_factor(Factor::between(PoseKey(k as u64 - 16), PoseKey(k as u64), z, info.clone()).unwrap());
    }
    (graph, values)
}

/// [`square_laps`] with half as many outlier loop closures as loop closures added.
fn half_outliers(graph: &Graph) -> crate::outliers::InjectedOutliers {
    inject_outliers(
        graph,
        &OutlierParams {
            count: OutlierCount::FractionOfLoopClosures(0.5),
            max_translation: 5.0,
            seed: 11,
        },
    )
    .unwrap()
}

#[test]
fn gnc_recovers_the_outlier_free_optimum_and_zeroes_the_outliers() {
    let (graph, initial) = square_laps(3);
    let reference = LevenbergMarquardt::default().optimize(&graph, initial.clone()).unwrap();
    let injected = half_outliers(&graph);
    assert_eq!(injected.outliers.len(), 24);
    // Plain least squares is pulled far off by the outliers.
    let plain = LevenbergMarquardt::default()
        .optimize(&injected.graph, initial.clone())
        .unwrap();
    assert!(position_ate(&plain.values, &reference.values).unwrap() > 0.3);
    // With the refit on the kept factors, both surrogates end at least squares on the
    // inliers, from either start (24 outliers among 72 loop closures is few enough for
    // the least-squares start here; M3500 at 50% is not, see the data tests).
    let starts = [GncStart::LeastSquares, GncParams::default().start];
    for (start, surrogate) in starts
        .into_iter()
        .flat_map(|st| [Surrogate::GemanMcClure, Surrogate::TruncatedLeastSquares].map(|su| (st, su)))
    {
        let tolerance = 1e-6;
        let gnc = GraduatedNonConvexity::new(GncParams {
            surrogate,
            start,
            ..GncParams::default()
        });
        let result = gnc.optimize(&injected.graph, initial.clone()).unwrap();
        let ate = position_ate(result.values(), &reference.values).unwrap();
        assert!(
            ate < tolerance,
            "{start:?} {surrogate:?}: ATE {ate} ({})",
            result.termination
        );
        for &i in &injected.outliers {
            assert!(
                result.weights[i] < 1e-3,
                "{surrogate:?}: outlier {i} weight {}",
                result.weights[i]
            );
        }
        let candidates: Vec<usize> = (0..injected.graph.len())
            .filter(|&i| is_loop_closure(&injected.graph.factors()[i]))
            .collect();
        assert_eq!(candidates.len(), 48 + 24);
        let c = Classification::new(&candidates, &result.outliers(), &injected.outliers);
        assert_eq!((c.rejected, c.kept), (24, 48), "{surrogate:?}");
        // Odometry is not robustified and keeps weight 1.
        assert!(result.weights[..63].iter().all(|&w| w == 1.0));
    }
}

#[test]
fn the_outer_cap_ends_gnc_unconverged() {
    let (graph, initial) = square_laps(3);
    let injected = half_outliers(&graph);
    let run = |max_outer_iterations| {
        GraduatedNonConvexity::new(GncParams {
            start: GncStart::LeastSquares,
            max_outer_iterations,
            ..GncParams::default()
        })
        .optimize(&injected.graph, initial.clone())
        .unwrap()
    };
    let full = run(GncParams::default().max_outer_iterations);
    assert!(full.converged, "{}", full.termination);
    assert!(full.outer_iterations > 2, "{} outer steps", full.outer_iterations);
    let capped = run(2);
    assert_eq!(capped.outer_iterations, 2);
    assert!(!capped.converged);
    assert!(
        capped.termination.contains("outer iteration cap 2 reached"),
        "{}",
        capped.termination
    );
}

#[test]
fn without_outliers_gnc_is_least_squares() {
    let (graph, initial) = square_laps(5);
    let reference = LevenbergMarquardt::default().optimize(&graph, initial.clone()).unwrap();
    let result = GraduatedNonConvexity::default().optimize(&graph, initial).unwrap();
    assert!(position_ate(result.values(), &reference.values).unwrap() < 1e-6);
    assert!(result.outliers().is_empty());
    assert!(result.weights.iter().all(|&w| w > 0.9));
}

#[test]
fn rejects_bad_parameters() {
    let (graph, initial) = square_laps(1);
    let gnc = GraduatedNonConvexity::new(GncParams {
        mu_step: 1.0,
        ..GncParams::default()
    });
    assert!(matches!(
        gnc.optimize(&graph, initial),
        Err(GraphError::InvalidParameter { .. })
    ));
}
