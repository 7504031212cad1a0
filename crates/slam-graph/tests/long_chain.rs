//! A 200,000-pose odometry chain, the far end's marginal information about 1e-16 of the
//! Hessian's scale (its position variance grows as sigma_theta^2 d^2 n^3 / 3): Gauss-Newton
//! and Levenberg-Marquardt converge to the exact optimum (zero error: a chain has no loop to
//! disagree with) from a start near it, and from one kilometres away round-off never makes
//! the system "indeterminate".

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use nalgebra::Matrix3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use slam_core::Pose2;
use slam_graph::{
    Factor, GaussNewton, Graph, Information, LevenbergMarquardt, Optimizer, OptimizerParams, PoseKey, Termination,
    Values,
};

const POSES: usize = 200_000;

/// The chain: odometry of 1 m steps turning slowly, with noise of 0.05 m and 0.01 rad, and
/// its information. `near`: the start is the composed odometry plus 0.1 m / 0.01 rad of
/// noise per pose (the fixed first pose exact); else the composed true motion, kilometres
/// from the optimum at the far end.
fn chain(near: bool) -> (Graph, Values) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (step, turn) = (Normal::new(0.0, 0.05).unwrap(), Normal::new(0.0, 0.01).unwrap());
    let information = Information::pose(
        &Matrix3::from_diagonal(&nalgebra::Vector3::new(400.0, 400.0, 1e4)),
        "odometry",
    )
    .unwrap();
    let mut graph = Graph::new();
    let mut values = Values::new();
    let (mut odometry, mut truth) = (Pose2::identity(), Pose2::identity());
    for i in 0..POSES {
        let start = if near && i == 0 {
            Pose2::identity()
        } else if near {
            Pose2::new(
                odometry.x + 2.0 * step.sample(&mut rng),
                odometry.y + 2.0 * step.sample(&mut rng),
                odometry.theta + turn.sample(&mut rng),
            )
        } else {
            truth
        };
        values.insert(PoseKey(i as u64), start);
        let motion = Pose2::new(1.0, 0.0, 0.01 * (i as f64 / 500.0).sin());
        let measured = Pose2::new(
            motion.x + step.sample(&mut rng),
            motion.y + step.sample(&mut rng),
            motion.theta + turn.sample(&mut rng),
        );
        if i + 1 < POSES {
            graph.add_factor(
                Factor::between(PoseKey(i as u64), PoseKey(i as u64 + 1), measured, information.clone()).unwrap(),
            );
        }
        odometry = odometry.compose(&measured);
        truth = truth.compose(&motion);
    }
    // The gauge: the first pose fixed, as `slam optimize` anchors a file without a prior.
    graph.fix(PoseKey(0));
    (graph, values)
}

fn report(name: &str, result: &slam_graph::OptimizationResult) {
    println!(
        "{name}: chi2 {:.3e} -> {:.3e} in {} iterations ({}), {:.2} s",
        result.initial_cost, result.final_cost, result.iterations, result.termination, result.solve_seconds
    );
}

#[test]
fn gauss_newton_and_levenberg_marquardt_converge_on_a_200000_pose_chain() {
    let (graph, initial) = chain(true);
    for (name, result) in [
        (
            "GN",
            GaussNewton::new(OptimizerParams::default()).optimize(&graph, initial.clone()),
        ),
        (
            "LM",
            LevenbergMarquardt::new(OptimizerParams::default()).optimize(&graph, initial),
        ),
    ] {
        let result = result.unwrap();
        report(name, &result);
        assert!(result.converged, "{name}: {}", result.termination);
        // A chain has no loop: its optimum has zero error.
        assert!(result.final_cost < 1e-12, "{name}: chi2 {}", result.final_cost);
        assert!(result.iterations <= 6, "{name}: {} iterations", result.iterations);
    }
}

/// From the composed true motion, headings radians off at the far end, the first
/// Gauss-Newton step is tens of kilometres and raises chi2 from 6e5 to 4e9; at that wild
/// linearization point round-off makes the next Hessian indefinite. That was reported as
/// an "indeterminate system" (a missing constraint), which it is not: Gauss-Newton now
/// reports divergence and returns its lowest-cost iterate, the start. Levenberg-Marquardt
/// descends, and from the chordal initialization converges at once.
#[test]
#[ignore = "about 20 s in release: cargo test --release -p slam-graph --test long_chain -- --ignored"]
fn a_far_start_of_the_200000_pose_chain_is_not_called_indeterminate() {
    let (graph, initial) = chain(false);
    let gn = GaussNewton::new(OptimizerParams::default())
        .optimize(&graph, initial.clone())
        .unwrap();
    report("GN from the far start", &gn);
    assert!(
        matches!(gn.termination, Termination::Diverged { .. }),
        "{}",
        gn.termination
    );
    assert!(!gn.converged);
    assert_eq!(gn.final_cost, gn.initial_cost, "the start is the lowest-cost iterate");
    assert_eq!(graph.chi2(&gn.values).unwrap(), gn.initial_cost);
    let lm = LevenbergMarquardt::new(OptimizerParams::default())
        .optimize(&graph, initial.clone())
        .unwrap();
    report("LM from the far start", &lm);
    assert!(lm.final_cost < 1e-3 * lm.initial_cost, "chi2 {}", lm.final_cost);
    // The chordal (LAGO-style) initialization removes the far start's heading errors first.
    let chordal = slam_graph::init::chordal_initialization(&graph, &initial).unwrap();
    let lm = LevenbergMarquardt::new(OptimizerParams::default())
        .optimize(&graph, chordal)
        .unwrap();
    report("LM from the chordal initialization of the far start", &lm);
    assert!(lm.converged, "{}", lm.termination);
    assert!(lm.final_cost < 1e-12, "chi2 {}", lm.final_cost);
}
