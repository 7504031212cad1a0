//! The extension point for a user's own factor ([`slam_graph::FactorModel`] wrapped by
//! [`Factor::custom`]), with the factor of `examples/custom_factor.rs`, built here from that
//! file: a GPS fix of an antenna at a lever arm on an SE(2) pose. Its Jacobians pass the
//! conformance check and a wrong one does not, it is optimized with the built-in factors
//! (exactly, on a zero-residual problem), robust kernels apply to it, and a factor naming a
//! variable twice is rejected.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;
use std::sync::Arc;

use nalgebra::{Matrix2x3, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slam_core::{Pose2, wrap_angle};
use slam_graph::conformance::check_factor;
use slam_graph::{
    Factor, FactorModel, GaussNewton, Graph, GraphError, Information, Key, LevenbergMarquardt, Linearization,
    Optimizer, OptimizerParams, PoseKey, RobustKernel, Values, Vars,
};

/// The example's factor, `e = t + R(theta) lever - z` (the test builds the example's file as a
/// module, so this is the factor users read).
#[allow(dead_code)]
#[path = "../examples/custom_factor.rs"]
mod example;
use example::GpsFix;

/// [`GpsFix`] with the mistake the conformance check must catch: its Jacobian leaves out
/// the lever-arm column `dR/dtheta lever`.
#[derive(Debug)]
struct WithoutLeverColumn(GpsFix);

impl FactorModel for WithoutLeverColumn {
    fn keys(&self) -> Vec<Key> {
        self.0.keys()
    }

    fn dim(&self) -> usize {
        self.0.dim()
    }

    fn linearize(&self, vars: &Vars<'_>, out: &mut Linearization<'_>) -> slam_graph::Result<()> {
        self.0.linearize(vars, out)?;
        out.set_jacobian(0, &Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0))
    }
}

const LEVER: Vector2<f64> = Vector2::new(0.7, -0.3);

fn gps_sigma() -> Information {
    Information::isotropic(2, 0.5, "gps").unwrap()
}

fn odometry_sigma() -> Information {
    Information::isotropic(3, 0.05, "odometry").unwrap()
}

/// The exact antenna position of `x`.
fn antenna(x: &Pose2) -> Vector2<f64> {
    x.translation() + x.rotation() * LEVER
}

fn gps(pose: u64, z: Vector2<f64>, wrong_jacobian: bool) -> Factor {
    let model = GpsFix(PoseKey(pose), LEVER, z);
    if wrong_jacobian {
        Factor::custom(Arc::new(WithoutLeverColumn(model)), gps_sigma()).unwrap()
    } else {
        Factor::custom(Arc::new(model), gps_sigma()).unwrap()
    }
}

/// Test poses, including headings near +-pi where the retraction wraps the angle.
fn poses() -> Vec<Pose2> {
    vec![
        Pose2::new(0.3, -1.2, 0.8),
        Pose2::new(2.0, 0.5, -2.2),
        Pose2::new(-4.0, 1.0, 3.0),
        Pose2::new(1.0, 7.0, -3.0),
        Pose2::new(0.0, 0.0, PI - 1e-3),
        Pose2::new(5.0, -3.0, 1e-3 - PI),
        Pose2::identity(),
    ]
}

#[test]
fn gps_fix_jacobian_passes_the_conformance_check() {
    let z = Vector2::new(1.5, -2.0);
    for (i, x) in poses().iter().enumerate() {
        let mut v = Values::new();
        v.insert(PoseKey(0), *x);
        let f = gps(0, z, false);
        let worst = check_factor(&format!("GPS fix at {x:?}"), &f, &v, 1e-6).unwrap();
        assert!(worst < 1e-6, "pose {i}: {worst:e}");
        // The error alone (no Jacobians requested) is the same error.
        let (e, blocks) = f.linearize(&v, true).unwrap();
        assert_eq!(blocks.len(), 1);
        assert_eq!((blocks[0].nrows(), blocks[0].ncols()), (2, 3));
        assert_eq!(f.error(&v).unwrap(), e);
        assert!((e - (antenna(x) - z)).norm() < 1e-15);
    }
}

#[test]
fn gps_fix_with_a_wrong_jacobian_fails_the_conformance_check() {
    let z = Vector2::new(1.5, -2.0);
    for x in poses() {
        let mut v = Values::new();
        v.insert(PoseKey(0), x);
        let result = check_factor("wrong GPS fix", &gps(0, z, true), &v, 1e-6);
        let message = result.expect_err("a Jacobian without the lever-arm column must fail");
        // The mismatch is in the heading column (2), the one the lever arm fills.
        assert!(message.starts_with("wrong GPS fix, d e / d pose 0"), "{message}");
        assert!(message.contains(", 2) analytic 0 vs numeric"), "{message}");
    }
}

/// A random walk of `n` SE(2) poses that turns through +-pi more than once.
fn random_walk(rng: &mut ChaCha8Rng, n: usize) -> Vec<Pose2> {
    let mut poses = vec![Pose2::new(1.0, -2.0, 2.5)];
    while poses.len() < n {
        let step = Pose2::new(
            rng.random_range(0.5..1.5),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.2..0.9),
        );
        poses.push(poses[poses.len() - 1].compose(&step));
    }
    poses
}

/// Odometry between consecutive poses and a GPS fix on every `gps_every`-th pose, exact
/// measurements of `truth`.
fn graph_of(truth: &[Pose2], gps_every: usize) -> Graph {
    let mut graph = Graph::new();
    for (i, w) in truth.windows(2).enumerate() {
        let (a, b) = (PoseKey(i as u64), PoseKey(i as u64 + 1));
        graph.add_factor(Factor::between(a, b, w[0].between(&w[1]), odometry_sigma()).unwrap());
    }
    for (i, x) in truth.iter().enumerate().step_by(gps_every) {
        graph.add_factor(gps(i as u64, antenna(x), false));
    }
    graph
}

fn perturbed(rng: &mut ChaCha8Rng, truth: &[Pose2]) -> Values {
    let mut values = Values::new();
    for (i, x) in truth.iter().enumerate() {
        let dx = rng.random_range(-0.5..0.5);
        let dy = rng.random_range(-0.5..0.5);
        let dt = rng.random_range(-0.3..0.3);
        values.insert(PoseKey(i as u64), Pose2::new(x.x + dx, x.y + dy, x.theta + dt));
    }
    values
}

/// The largest position and heading errors of `values` against `truth`.
fn max_error(values: &Values, truth: &[Pose2]) -> (f64, f64) {
    let mut worst = (0.0_f64, 0.0_f64);
    for (i, t) in truth.iter().enumerate() {
        let x = values.get(PoseKey(i as u64)).unwrap();
        worst.0 = worst.0.max((x.translation() - t.translation()).norm());
        worst.1 = worst.1.max(wrap_angle(x.theta - t.theta).abs());
    }
    worst
}

#[test]
fn odometry_and_gps_fixes_recover_the_true_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let truth = random_walk(&mut rng, 30);
    assert!(
        truth.windows(2).any(|w| (w[1].theta - w[0].theta).abs() > 3.0),
        "the walk crosses +-pi"
    );
    // Every third pose has a fix: the custom factors alone fix the gauge (no prior, no FIX).
    let graph = graph_of(&truth, 3);
    let initial = perturbed(&mut rng, &truth);
    assert!(max_error(&initial, &truth).0 > 0.1);
    let params = OptimizerParams::default();
    let lm = LevenbergMarquardt::new(params)
        .optimize(&graph, initial.clone())
        .unwrap();
    let gn = GaussNewton::new(params).optimize(&graph, initial).unwrap();
    for (name, result) in [("LM", lm), ("GN", gn)] {
        assert!(result.converged, "{name}: {}", result.termination);
        assert_eq!(result.gauge, slam_graph::Gauge::Prior, "{name}");
        let (dt, dtheta) = max_error(&result.values, &truth);
        assert!(
            dt < 1e-8 && dtheta < 1e-8,
            "{name}: position {dt:e}, heading {dtheta:e}"
        );
        assert!(result.final_cost < 1e-12, "{name}: {}", result.final_cost);
    }
}

#[test]
fn a_robust_kernel_downweights_a_gross_gps_outlier() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let truth = random_walk(&mut rng, 12);
    let outlier = 6;
    let robust = |kernel: Option<RobustKernel>| {
        let mut graph = graph_of(&truth, 1);
        for f in graph.factors_mut() {
            if f.keys() == [Key::Pose(PoseKey(outlier))] {
                // 10 m off: 20 sigma.
                *f = gps(
                    outlier,
                    antenna(&truth[outlier as usize]) + Vector2::new(8.0, -6.0),
                    false,
                );
            }
            if f.keys().len() == 1 {
                f.set_robust(kernel);
            }
        }
        let result = LevenbergMarquardt::new(OptimizerParams::default())
            .optimize(&graph, perturbed(&mut rng.clone(), &truth))
            .unwrap();
        assert!(result.converged, "{kernel:?}: {}", result.termination);
        max_error(&result.values, &truth).0
    };
    let plain = robust(None);
    let huber = robust(Some(RobustKernel::Huber(1.0)));
    assert!(plain > 0.5, "least squares is pulled off by the outlier: {plain}");
    assert!(huber < 0.1, "Huber bounds the outlier's pull: {huber}");
    assert!(huber * 5.0 < plain, "Huber {huber} vs least squares {plain}");

    // `with_robust` on a custom factor keeps its kernel.
    let f = gps(0, Vector2::zeros(), false).with_robust(Some(RobustKernel::Huber(1.0)));
    assert_eq!(f.robust(), Some(RobustKernel::Huber(1.0)));
}

/// A factor on two poses that names the same one twice.
#[derive(Debug)]
struct Twice;

impl FactorModel for Twice {
    fn keys(&self) -> Vec<Key> {
        vec![Key::Pose(PoseKey(3)), Key::Pose(PoseKey(3))]
    }

    fn dim(&self) -> usize {
        3
    }

    fn linearize(&self, _: &Vars<'_>, _: &mut Linearization<'_>) -> slam_graph::Result<()> {
        unreachable!("a factor that names a variable twice is never built")
    }
}

#[test]
fn a_custom_factor_naming_a_variable_twice_is_rejected() {
    let err = Factor::custom(Arc::new(Twice), odometry_sigma()).unwrap_err();
    assert!(
        matches!(&err, GraphError::InvalidParameter { name, .. } if name == "keys"),
        "{err}"
    );
    // So is an information matrix of the wrong size.
    let model = GpsFix(PoseKey(0), LEVER, Vector2::zeros());
    let err = Factor::custom(Arc::new(model), odometry_sigma()).unwrap_err();
    assert!(
        matches!(&err, GraphError::InvalidParameter { name, .. } if name == "information"),
        "{err}"
    );
}

#[test]
fn a_start_at_the_optimum_is_converged_without_a_step() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let truth = random_walk(&mut rng, 12);
    let graph = graph_of(&truth, 3);
    let mut at_truth = Values::new();
    for (i, x) in truth.iter().enumerate() {
        at_truth.insert(PoseKey(i as u64), *x);
    }
    let params = OptimizerParams::default();
    for (name, result) in [
        (
            "LM",
            LevenbergMarquardt::new(params)
                .optimize(&graph, at_truth.clone())
                .unwrap(),
        ),
        (
            "GN",
            GaussNewton::new(params).optimize(&graph, at_truth.clone()).unwrap(),
        ),
    ] {
        assert!(
            result.initial_cost <= params.absolute_tolerance,
            "{name}: {}",
            result.initial_cost
        );
        assert!(result.converged, "{name}: {}", result.termination);
        assert!(
            matches!(result.termination, slam_graph::Termination::AbsoluteCost { .. }),
            "{name}: {}",
            result.termination
        );
        assert_eq!(result.iterations, 0, "{name}");
        assert_eq!(result.values, at_truth, "{name}: the values are returned as given");
    }
}

/// The documented extension example exists (the build fails without it) and adds its
/// factor type in at most 60 lines, as the README says; `cargo test` also builds it.
#[test]
fn the_custom_factor_example_is_at_most_60_lines() {
    let example = include_str!("../examples/custom_factor.rs");
    let lines = example.lines().count();
    assert!(lines <= 60, "examples/custom_factor.rs has {lines} lines");
    assert!(
        example.contains("impl FactorModel for"),
        "the example implements FactorModel"
    );
}
