//! Optimizer behaviour on small graphs with known answers: gauge handling, indeterminate
//! systems, closed-form linear solutions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix2, Vector2};
use slam_core::{Point2, Pose2};
use slam_graph::Optimizer;
use slam_graph::{
    Factor, Gauge, GaussNewton, Graph, GraphError, Information, Key, LevenbergMarquardt, OptimizerParams, PointKey,
    PoseKey, Values,
};

fn odo() -> Information {
    Information::isotropic(3, 0.1, "odometry").unwrap()
}

#[test]
fn two_landmark_measurements_give_the_information_weighted_mean() {
    // Pose 0 fixed at the origin, landmark seen twice: l = (O1 + O2)^-1 (O1 z1 + O2 z2).
    let o1 = Matrix2::new(4.0, 1.0, 1.0, 2.0);
    let o2 = Matrix2::new(1.0, -0.5, -0.5, 3.0);
    let (z1, z2) = (Vector2::new(2.0, 1.0), Vector2::new(2.5, 0.2));
    let mut graph = Graph::new();
    graph.fix(PoseKey(0));
    for (z, o) in [(z1, o1), (z2, o2)] {
        let info = Information::point(&o, "obs").unwrap();
        graph.add_factor(Factor::pose_point(PoseKey(0), PointKey(0), Point2::from(z), info).unwrap());
    }
    let mut values = Values::new();
    values.insert(PoseKey(0), Pose2::identity());
    values.insert(PointKey(0), Point2::new(10.0, -3.0));
    let result = GaussNewton::new(OptimizerParams::default())
        .optimize(&graph, values)
        .unwrap();
    let expected = (o1 + o2).try_inverse().unwrap() * (o1 * z1 + o2 * z2);
    let l = result.values.get(PointKey(0)).unwrap();
    assert!((l.coords - expected).norm() < 1e-12, "{l} vs {expected}");
    assert_eq!(result.gauge, Gauge::Fixed(vec![Key::Pose(PoseKey(0))]));
    assert!(result.converged);
}

#[test]
fn consistent_loop_reaches_zero_and_anchors_the_first_pose() {
    // A square: four moves of (1, 0, pi/2) close exactly.
    let step = Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
    let mut graph = Graph::new();
    let mut values = Values::new();
    let mut truth = Pose2::new(0.1, -0.2, 0.3);
    for i in 0..4u64 {
        graph.add_factor(Factor::between(PoseKey(i), PoseKey((i + 1) % 4), step, odo()).unwrap());
        let noise = if i == 0 { 0.0 } else { 0.2 };
        values.insert(
            PoseKey(i),
            Pose2::new(truth.x + noise, truth.y - noise, truth.theta + noise),
        );
        truth = truth.compose(&step);
    }
    let start = values.get(PoseKey(0)).unwrap();
    let result = LevenbergMarquardt::new(OptimizerParams::default())
        .optimize(&graph, values)
        .unwrap();
    assert!(result.final_cost < 1e-12, "{}", result.final_cost);
    assert_eq!(result.gauge, Gauge::AnchoredFirstPose(Key::Pose(PoseKey(0))));
    assert!(result.gauge.to_string().contains("anchored the first pose"));
    assert_eq!(result.values.get(PoseKey(0)).unwrap(), start);
    let p2 = result.values.get(PoseKey(2)).unwrap();
    let expected = start.compose(&step).compose(&step);
    assert!(p2.vector_difference(&expected).norm() < 1e-6);
    assert!(!result.log.is_empty() && result.log.iter().all(|r| r.cost.is_finite()));
}

#[test]
fn a_variable_no_factor_constrains_is_an_error_naming_it() {
    let mut graph = Graph::new();
    graph.add_factor(Factor::between(PoseKey(0), PoseKey(1), Pose2::identity(), odo()).unwrap());
    let mut values = Values::new();
    values.insert(PoseKey(0), Pose2::identity());
    values.insert(PoseKey(1), Pose2::identity());
    values.insert(PointKey(9), Point2::origin());
    let err = GaussNewton::default().optimize(&graph, values).unwrap_err();
    assert!(
        matches!(
            err,
            GraphError::Indeterminate {
                key: Key::Point(PointKey(9)),
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("landmark 9"));
}

#[test]
fn a_disconnected_part_without_anchor_is_an_error_naming_it() {
    let mut graph = Graph::new();
    graph.add_factor(Factor::between(PoseKey(0), PoseKey(1), Pose2::identity(), odo()).unwrap());
    graph.add_factor(Factor::between(PoseKey(5), PoseKey(6), Pose2::identity(), odo()).unwrap());
    let mut values = Values::new();
    for k in [0, 1, 5, 6] {
        values.insert(PoseKey(k), Pose2::identity());
    }
    let err = LevenbergMarquardt::default().optimize(&graph, values).unwrap_err();
    assert!(
        matches!(
            err,
            GraphError::Indeterminate {
                key: Key::Pose(PoseKey(5)),
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_landmark_at_the_sensor_is_singular_and_named() {
    // Range-bearing at range zero: the bearing Jacobian is undefined, so the landmark's
    // block cannot be factored and the error names it rather than returning NaN.
    let mut graph = Graph::new();
    graph.fix(PoseKey(0));
    let info = Information::point(&Matrix2::identity(), "rb").unwrap();
    graph.add_factor(Factor::range_bearing(PoseKey(0), PointKey(3), 1.0, 0.0, info).unwrap());
    let mut values = Values::new();
    values.insert(PoseKey(0), Pose2::identity());
    values.insert(PointKey(3), Point2::origin());
    let err = GaussNewton::default().optimize(&graph, values).unwrap_err();
    assert!(
        matches!(
            err,
            GraphError::Indeterminate {
                key: Key::Point(PointKey(3)),
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn missing_initial_value_is_reported() {
    let mut graph = Graph::new();
    graph.add_factor(Factor::between(PoseKey(0), PoseKey(1), Pose2::identity(), odo()).unwrap());
    let mut values = Values::new();
    values.insert(PoseKey(0), Pose2::identity());
    let err = GaussNewton::default().optimize(&graph, values).unwrap_err();
    assert_eq!(
        err,
        GraphError::MissingValue {
            key: Key::Pose(PoseKey(1))
        }
    );
}

#[test]
fn prior_gauge_and_levenberg_marquardt_recover_from_a_bad_start() {
    let mut graph = Graph::new();
    graph.add_factor(Factor::pose_prior(PoseKey(0), Pose2::new(1.0, 2.0, 0.3), odo()).unwrap());
    let step = Pose2::new(1.0, 0.5, 0.4);
    for i in 0..5u64 {
        graph.add_factor(Factor::between(PoseKey(i), PoseKey(i + 1), step, odo()).unwrap());
    }
    let mut values = Values::new();
    for i in 0..6u64 {
        values.insert(PoseKey(i), Pose2::new(-3.0, 4.0, 2.5 * i as f64));
    }
    let result = LevenbergMarquardt::default().optimize(&graph, values).unwrap();
    assert_eq!(result.gauge, Gauge::Prior);
    assert!(result.final_cost < 1e-16, "{result:?}");
    let mut expected = Pose2::new(1.0, 2.0, 0.3);
    for i in 1..6u64 {
        expected = expected.compose(&step);
        assert!(
            result
                .values
                .get(PoseKey(i))
                .unwrap()
                .vector_difference(&expected)
                .norm()
                < 1e-8
        );
    }
}

/// Two laps of a 20 m square (1 m steps) with odometry whose length and turn errors vary
/// deterministically from step to step, and a loop closure from every pose of the second
/// lap to the pose of the first lap at the same place; the start is the odometry chain.
fn two_lap_square() -> (Graph, Values) {
    let true_pose = |i: u64| {
        let (side, along) = ((i % 80) / 20, (i % 20) as f64);
        let corner = [(0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0)][side as usize];
        let heading = side as f64 * std::f64::consts::FRAC_PI_2;
        Pose2::new(
            corner.0 + along * heading.cos(),
            corner.1 + along * heading.sin(),
            heading,
        )
    };
    let mut graph = Graph::new();
    let mut values = Values::new();
    let mut start = true_pose(0);
    values.insert(PoseKey(0), start);
    for i in 0..159u64 {
        let t = true_pose(i).between(&true_pose(i + 1));
        let k = i as f64;
        let measured = Pose2::new(
            t.x * (1.0 + 0.02 * (1.3 * k).sin()),
            t.y + 0.01 * (0.7 * k).cos(),
            t.theta + 0.01 * (1.9 * k).sin(),
        );
        graph.add_factor(Factor::between(PoseKey(i), PoseKey(i + 1), measured, odo()).unwrap());
        start = start.compose(&measured);
        values.insert(PoseKey(i + 1), start);
    }
    for i in 80..160u64 {
        let closure = true_pose(i - 80).between(&true_pose(i));
        graph.add_factor(Factor::between(PoseKey(i - 80), PoseKey(i), closure, odo()).unwrap());
    }
    (graph, values)
}

#[test]
fn chord_steps_reach_the_optimum_that_factoring_every_iteration_reaches() {
    let (graph, values) = two_lap_square();
    let params = |reuse_factor| OptimizerParams {
        reuse_factor,
        ..OptimizerParams::default()
    };
    let runs = [
        (
            GaussNewton::new(params(true)).optimize(&graph, values.clone()).unwrap(),
            GaussNewton::new(params(false))
                .optimize(&graph, values.clone())
                .unwrap(),
        ),
        (
            LevenbergMarquardt::new(params(true))
                .optimize(&graph, values.clone())
                .unwrap(),
            LevenbergMarquardt::new(params(false))
                .optimize(&graph, values.clone())
                .unwrap(),
        ),
    ];
    for (reused, factored) in runs {
        assert!(reused.converged && factored.converged);
        assert!(
            reused.log.iter().any(|r| r.reused_factor),
            "no chord step: {:?}",
            reused.log
        );
        assert!(factored.log.iter().all(|r| !r.reused_factor));
        // Every kept step lowered the cost.
        let mut cost = reused.initial_cost;
        for r in &reused.log {
            assert!(r.cost < cost, "{r:?} after cost {cost}");
            cost = r.cost;
        }
        let (a, b) = (reused.final_cost, factored.final_cost);
        assert!((a - b).abs() <= 1e-9 * b, "chi2 {a} with chord steps, {b} without");
        for i in 0..160u64 {
            let (p, q) = (
                reused.values.get(PoseKey(i)).unwrap(),
                factored.values.get(PoseKey(i)).unwrap(),
            );
            assert!(p.vector_difference(&q).norm() < 1e-6, "pose {i}: {p:?} vs {q:?}");
        }
    }
}
