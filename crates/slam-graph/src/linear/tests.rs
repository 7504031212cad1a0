//! Unit tests of `linear`.

use super::*;
use nalgebra::Vector2;
use slam_core::{Metadata, Observation, Step, WorldOffset, WorldTranslation};

#[test]
fn one_dimensional_classroom_example_is_exact() {
    // x0 = -3, move +5, move +3; L0 seen at 10, 5 and 2: x = [-3, 2, 5, 7].
    let c = |pose, distance| Constraint1d::Measurement {
        pose,
        landmark: 0,
        distance,
        variance: 1.0,
    };
    let g = LinearGraph1d {
        num_poses: 3,
        num_landmarks: 1,
        constraints: vec![
            Constraint1d::Absolute {
                var: Var1d::Pose(0),
                value: -3.0,
                variance: 1.0,
            },
            Constraint1d::Motion {
                from: 0,
                to: 1,
                delta: 5.0,
                variance: 1.0,
            },
            Constraint1d::Motion {
                from: 1,
                to: 2,
                delta: 3.0,
                variance: 1.0,
            },
            c(0, 10.0),
            c(1, 5.0),
            c(2, 2.0),
        ],
    };
    let s = g.solve().unwrap();
    for (got, want) in s.mean.iter().zip([-3.0, 2.0, 5.0, 7.0]) {
        assert!((got - want).abs() < 1e-12, "{:?}", s.mean);
    }
    // Covariance is the inverse of Omega: Omega * Sigma = I.
    let omega = [
        [3.0, -1.0, 0.0, -1.0],
        [-1.0, 3.0, -1.0, -1.0],
        [0.0, -1.0, 2.0, -1.0],
        [-1.0, -1.0, -1.0, 3.0],
    ];
    for (i, row) in omega.iter().enumerate() {
        for j in 0..4 {
            let v: f64 = row.iter().enumerate().map(|(k, o)| o * s.cov(k, j)).sum();
            assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
}

#[test]
fn inconsistent_measurements_give_the_weighted_average() {
    // x0 = 0 (variance 1e-6 ~ fixed), L0 seen at 4 (variance 1) and via x1 = x0 + 0 at 6
    // (variance 3): L0 = (4/1 + 6/3) / (1/1 + 1/3) = 4.5, up to the motion's weight.
    let g = LinearGraph1d {
        num_poses: 1,
        num_landmarks: 1,
        constraints: vec![
            Constraint1d::Absolute {
                var: Var1d::Pose(0),
                value: 0.0,
                variance: 1e-12,
            },
            Constraint1d::Measurement {
                pose: 0,
                landmark: 0,
                distance: 4.0,
                variance: 1.0,
            },
            Constraint1d::Measurement {
                pose: 0,
                landmark: 0,
                distance: 6.0,
                variance: 3.0,
            },
        ],
    };
    let s = g.solve().unwrap();
    assert!((s.mean[1] - 4.5).abs() < 1e-9, "{:?}", s.mean);
    assert!((s.cov(1, 1) - (0.75 + 1e-12)).abs() < 1e-9);
}

#[test]
fn unconstrained_and_gauge_free_problems_name_the_variable() {
    let motion = Constraint1d::Motion {
        from: 0,
        to: 1,
        delta: 1.0,
        variance: 1.0,
    };
    let g = LinearGraph1d {
        num_poses: 3,
        num_landmarks: 0,
        constraints: vec![motion],
    };
    assert_eq!(
        g.solve().unwrap_err(),
        LinearError::Unconstrained { variable: "x2".into() }
    );
    let g = LinearGraph1d {
        num_poses: 2,
        num_landmarks: 0,
        constraints: vec![motion],
    };
    assert!(matches!(g.solve().unwrap_err(), LinearError::Indeterminate { .. }));
    let g = LinearGraph1d {
        num_poses: 2,
        num_landmarks: 0,
        constraints: vec![Constraint1d::Motion {
            from: 0,
            to: 5,
            delta: 1.0,
            variance: 1.0,
        }],
    };
    assert!(matches!(
        g.solve().unwrap_err(),
        LinearError::UnknownVariable { constraint: 0, .. }
    ));
    let g = LinearGraph1d {
        num_poses: 2,
        num_landmarks: 0,
        constraints: vec![Constraint1d::Motion {
            from: 0,
            to: 1,
            delta: 1.0,
            variance: 0.0,
        }],
    };
    assert!(matches!(
        g.solve().unwrap_err(),
        LinearError::BadConstraint { constraint: 0, .. }
    ));
}

fn classroom_log(steps: Vec<Step>) -> Log {
    Log {
        metadata: Metadata::default(),
        motion: MotionModelKind::WorldTranslation(WorldTranslation::new(2.0, 2.0).unwrap()),
        measurement: MeasurementModelKind::WorldOffset(WorldOffset::new(1.0, 1.0).unwrap()),
        start_time: 0.0,
        initial_pose: Pose2::new(50.0, 50.0, 0.0),
        initial_covariance: Matrix3::zeros(),
        steps,
        truth: None,
    }
}

#[test]
fn two_dimensional_omega_xi_matches_hand_computed_solution() {
    // Pose 0 at (50, 50) (weight 1), moves (10, -5) (variance 4), sees landmark 3 at
    // offset (5, 5) before the move (variance 1) and (-5, 10) after it.
    let obs = |x, y| Observation {
        z: Vector2::new(x, y),
        id: Some(LandmarkId(3)),
    };
    let log = classroom_log(vec![
        Step {
            time: 0.0,
            control: None,
            observations: vec![obs(5.0, 5.0)],
        },
        Step {
            time: 1.0,
            control: Some(Control::Translation { dx: 10.0, dy: -5.0 }),
            observations: vec![obs(-5.0, 10.0)],
        },
    ]);
    let s = OmegaXi2d::from_log(&log).unwrap();
    assert_eq!(s.pose_times, vec![0.0, 1.0]);
    assert_eq!(s.landmark_ids, vec![LandmarkId(3)]);
    // Every constraint is consistent with x0 = (50, 50), x1 = (60, 45), L = (55, 55),
    // so that is the exact least-squares solution.
    let expected = [50.0, 50.0, 60.0, 45.0, 55.0, 55.0];
    for (got, want) in s.solution.mean.iter().zip(expected) {
        assert!((got - want).abs() < 1e-10, "{:?}", s.solution.mean);
    }
    let est = s.estimate(0.0);
    assert_eq!(est.poses.len(), 2);
    assert_eq!(est.landmarks[0].id, LandmarkId(3));
    // x axis of the 1-D problem: Omega = [[1+1+1/4, -1/4, -1], [-1/4, 1/4+1, -1], [-1, -1, 2]].
    let omega = [[2.25, -0.25, -1.0], [-0.25, 1.25, -1.0], [-1.0, -1.0, 2.0]];
    let sol = &s.solution;
    let idx = [0usize, 2, 4];
    for (i, row) in omega.iter().enumerate() {
        for j in 0..3 {
            let v: f64 = row.iter().zip(idx).map(|(o, k)| o * sol.cov(k, idx[j])).sum();
            assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
}

#[test]
fn omega_xi_rejects_nonlinear_logs_and_unknown_ids() {
    let mut log = classroom_log(vec![Step {
        time: 0.0,
        control: None,
        observations: vec![Observation {
            z: Vector2::new(1.0, 1.0),
            id: None,
        }],
    }]);
    assert!(matches!(OmegaXi2d::from_log(&log), Err(LinearError::NotLinear(m)) if m.contains("step 0")));
    log.measurement = MeasurementModelKind::RangeBearing(slam_core::RangeBearing::new(0.1, 0.1).unwrap());
    assert!(matches!(OmegaXi2d::from_log(&log), Err(LinearError::NotLinear(m)) if m.contains("range_bearing")));
}
