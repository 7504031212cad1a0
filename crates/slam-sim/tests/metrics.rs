//! Metrics against closed forms, NEES against chi-square tables, TUM round trips.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{DMatrix, DVector, Matrix2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slam_core::{Estimate, EstimatedLandmark, EstimatedPose, LandmarkId, Point2, Pose2, ReferencePose};
use slam_sim::metrics::{
    ChiSquareBounds, align_se2, ate, consistency, landmark_rmse, landmark_rmse_assigned, match_by_time,
    normalized_squared_error, rpe,
};
use slam_sim::{DeadReckoning, Scenario, evaluate, monte_carlo};

/// The true path of `log` as an estimate (no covariance).
fn truth_as_estimate(log: &slam_core::Log) -> Estimate {
    let truth = log.truth.as_ref().unwrap();
    Estimate {
        backend: "truth".into(),
        poses: truth
            .poses
            .iter()
            .map(|p| EstimatedPose {
                time: p.time,
                pose: Pose2::new(p.position.x, p.position.y, p.heading.unwrap()),
                covariance: None,
            })
            .collect(),
        landmarks: truth
            .landmarks
            .iter()
            .map(|l| EstimatedLandmark {
                id: l.id,
                position: l.position,
                covariance: None,
            })
            .collect(),
    }
}

fn moved(estimate: &Estimate, t: &Pose2) -> Estimate {
    let mut out = estimate.clone();
    for p in &mut out.poses {
        p.pose = t.compose(&p.pose);
    }
    for l in &mut out.landmarks {
        l.position = t.transform_from(&l.position);
    }
    out
}

#[test]
fn metrics_of_the_truth_are_zero() {
    let log = Scenario::Loop.generate(2).unwrap();
    let m = evaluate(&log, &truth_as_estimate(&log));
    assert_eq!(m.matched_poses, 501);
    assert!(m.ate_rmse.unwrap() < 1e-12 && m.ate_rmse_unaligned.unwrap() == 0.0);
    assert!(m.rpe_translation.unwrap() < 1e-12 && m.rpe_rotation.unwrap() < 1e-12);
    assert!(m.landmark_rmse.unwrap() < 1e-12 && m.matched_landmarks == 8);
    assert!(m.nees_mean.is_none(), "no covariance, no NEES");
}

#[test]
fn poses_are_compared_at_the_reference_point_of_the_robot_frame() {
    // The reference tracks a point 3 m ahead and 0.5 m left of the robot origin (a GPS
    // antenna): the robot path itself scores zero, where without the reference point every
    // unaligned pose is off by the lever arm's length.
    let mut log = Scenario::Loop.generate(2).unwrap();
    let robot = truth_as_estimate(&log);
    let lever = Pose2::new(3.0, 0.5, 0.0);
    let truth = log.truth.as_mut().unwrap();
    for p in &mut truth.poses {
        let robot_pose = Pose2::new(p.position.x, p.position.y, p.heading.unwrap());
        p.position = robot_pose.compose(&lever).position();
    }
    let without = evaluate(&log, &robot).ate_rmse_unaligned.unwrap();
    log.truth.as_mut().unwrap().reference_point = nalgebra::Vector2::new(3.0, 0.5);
    let with = evaluate(&log, &robot);
    assert!(
        with.ate_rmse.unwrap() < 1e-9 && with.ate_rmse_unaligned.unwrap() < 1e-9,
        "{with:?}"
    );
    assert!(with.rpe_translation.unwrap() < 1e-9);
    assert!((without - 9.25f64.sqrt()).abs() < 1e-9, "{without}");
}

#[test]
fn a_rigidly_moved_copy_has_zero_aligned_error_and_the_offset_unaligned() {
    let log = Scenario::Loop.generate(2).unwrap();
    let truth = truth_as_estimate(&log);
    // A pure translation by (3, 4): unaligned ATE and landmark error are |d| = 5 exactly.
    let shifted = moved(&truth, &Pose2::new(3.0, 4.0, 0.0));
    let m = evaluate(&log, &shifted);
    assert!((m.ate_rmse_unaligned.unwrap() - 5.0).abs() < 1e-12);
    assert!(m.ate_rmse.unwrap() < 1e-9);
    assert!(m.rpe_translation.unwrap() < 1e-9, "RPE ignores a global motion");
    // A rotation too: aligned errors vanish, the alignment is the inverse motion.
    let t = Pose2::new(-7.0, 2.5, 1.1);
    let m = evaluate(&log, &moved(&truth, &t));
    assert!(m.ate_rmse.unwrap() < 1e-9 && m.landmark_rmse.unwrap() < 1e-9);
    let pairs = match_by_time(&moved(&truth, &t).poses, &log.truth.as_ref().unwrap().poses, 1e-9);
    let a = ate(&pairs, true).unwrap();
    assert!(a.alignment.compose(&t).vector_difference(&Pose2::identity()).norm() < 1e-9);
}

#[test]
fn aligned_ate_is_invariant_to_moving_a_noisy_estimate() {
    let log = Scenario::Loop.generate(5).unwrap();
    let mut dr = DeadReckoning::for_log(&log);
    let estimate = slam_core::run_log(&mut dr, &log).unwrap();
    let a = evaluate(&log, &estimate).ate_rmse.unwrap();
    let b = evaluate(&log, &moved(&estimate, &Pose2::new(100.0, -20.0, -2.0)))
        .ate_rmse
        .unwrap();
    assert!(a > 0.1 && (a - b).abs() < 1e-9 * a, "{a} vs {b}");
}

#[test]
fn alignment_is_the_least_squares_optimum() {
    // Perturbing the closed-form alignment in any direction increases the squared error.
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let source: Vec<Point2> = (0..30)
        .map(|_| Point2::new(rng.random_range(-9.0..9.0), rng.random_range(-9.0..9.0)))
        .collect();
    let t = Pose2::new(1.0, -2.0, 0.7);
    let target: Vec<Point2> = source
        .iter()
        .map(|p| t.transform_from(p) + nalgebra::Vector2::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)))
        .collect();
    let best = align_se2(&source, &target).unwrap();
    let cost = |a: &Pose2| -> f64 {
        source
            .iter()
            .zip(&target)
            .map(|(s, q)| (q - a.transform_from(s)).norm_squared())
            .sum()
    };
    let c0 = cost(&best);
    for d in [
        [1e-4, 0.0, 0.0],
        [0.0, 1e-4, 0.0],
        [0.0, 0.0, 1e-4],
        [-1e-4, 0.0, 0.0],
        [0.0, 0.0, -1e-4],
    ] {
        let p = Pose2::new(best.x + d[0], best.y + d[1], best.theta + d[2]);
        assert!(cost(&p) > c0);
    }
    assert!(best.vector_difference(&t).norm() < 0.2);
    assert!(align_se2(&source[..1], &target[..1]).is_err());
}

#[test]
fn rpe_of_a_constant_heading_bias_is_the_bias() {
    // Estimate = truth with each relative motion rotated by an extra 0.01 rad: the RPE over
    // delta = 1 has rotation error 0.01 exactly.
    let reference: Vec<ReferencePose> = (0..50)
        .map(|k| ReferencePose {
            time: k as f64,
            position: Point2::new(k as f64, 0.0),
            heading: Some(0.0),
        })
        .collect();
    let poses: Vec<EstimatedPose> = (0..50)
        .map(|k| {
            let theta = 0.01 * k as f64;
            let p = (0..k).fold(Pose2::identity(), |p, _| p.compose(&Pose2::new(1.0, 0.0, 0.01)));
            EstimatedPose {
                time: k as f64,
                pose: Pose2::new(p.x, p.y, theta),
                covariance: None,
            }
        })
        .collect();
    let r = rpe(&match_by_time(&poses, &reference, 0.1), 1).unwrap();
    assert!(
        (r.rotation_rmse - 0.01).abs() < 1e-12 && r.translation_rmse < 1e-12,
        "{r:?}"
    );
    assert_eq!(r.count, 49);
}

#[test]
fn landmark_rmse_matches_by_id() {
    let truth = [
        slam_core::LandmarkPosition {
            id: LandmarkId(3),
            position: Point2::new(0.0, 0.0),
        },
        slam_core::LandmarkPosition {
            id: LandmarkId(7),
            position: Point2::new(5.0, 5.0),
        },
    ];
    let est = [
        EstimatedLandmark {
            id: LandmarkId(7),
            position: Point2::new(5.0, 8.0),
            covariance: None,
        },
        EstimatedLandmark {
            id: LandmarkId(3),
            position: Point2::new(1.0, 0.0),
            covariance: None,
        },
        EstimatedLandmark {
            id: LandmarkId(9),
            position: Point2::new(100.0, 0.0),
            covariance: None,
        },
    ];
    let e = landmark_rmse(&est, &truth, &Pose2::identity()).unwrap();
    assert!((e.rmse - 5f64.sqrt()).abs() < 1e-12, "sqrt((9 + 1) / 2)");
    assert_eq!((e.matched, e.unmatched), (2, 1));
    assert!(landmark_rmse(&est[2..], &truth, &Pose2::identity()).is_err());
}

#[test]
fn assigned_landmark_rmse_pairs_one_to_one_within_the_cutoff() {
    let at = |id, x, y| slam_core::LandmarkPosition {
        id: LandmarkId(id),
        position: Point2::new(x, y),
    };
    let truth = [at(6, 0.0, 0.0), at(7, 2.0, 0.0), at(8, 20.0, 0.0)];
    let est = |x, y| EstimatedLandmark {
        id: LandmarkId(0),
        position: Point2::new(x, y),
        covariance: None,
    };
    // 0.1 m from 6, 0.2 m from 7, a duplicate of 6 at 0.3 m (one to one: unmatched),
    // and a spurious one 5 m from everything.
    let estimated = [est(0.1, 0.0), est(2.0, 0.2), est(-0.3, 0.0), est(10.0, 5.0)];
    let e = landmark_rmse_assigned(&estimated, &truth, &Pose2::identity(), 1.0).unwrap();
    assert!(
        (e.rmse - (0.05f64 / 2.0).sqrt()).abs() < 1e-12,
        "sqrt((0.01 + 0.04) / 2)"
    );
    assert_eq!((e.matched, e.unmatched), (2, 2));
    // The alignment is applied first: shifted by (-5, 0), the estimate at 25 m matches 8.
    let shifted = [est(25.0, 0.5)];
    let e = landmark_rmse_assigned(&shifted, &truth, &Pose2::new(-5.0, 0.0, 0.0), 1.0).unwrap();
    assert!((e.rmse - 0.5).abs() < 1e-12);
    // More true landmarks than estimates, and none within the cutoff.
    assert!(landmark_rmse_assigned(&estimated[3..], &truth, &Pose2::identity(), 1.0).is_err());
    assert!(landmark_rmse_assigned(&estimated, &truth, &Pose2::identity(), f64::NAN).is_err());
}

#[test]
fn chi_square_bounds_match_the_tables() {
    // chi2inv(0.025, 2) = 0.0506356, chi2inv(0.975, 2) = 7.37776 (Bar-Shalom et al. 2001,
    // table 1.5.4-1); chi2inv(0.975, 1) = 5.02389.
    let b = ChiSquareBounds::new(2, 1, 0.95).unwrap();
    assert!(
        (b.lower - 0.0506356).abs() < 1e-6 && (b.upper - 7.37776).abs() < 1e-5,
        "{b:?}"
    );
    assert!((ChiSquareBounds::new(1, 1, 0.95).unwrap().upper - 5.02389).abs() < 1e-5);
    // 50 runs of a 3-dof NEES: [chi2inv(0.025, 150), chi2inv(0.975, 150)] / 50
    // = [117.985, 185.800] / 50.
    let b = ChiSquareBounds::new(3, 50, 0.95).unwrap();
    assert!(
        (b.lower - 117.985 / 50.0).abs() < 1e-3 && (b.upper - 185.800 / 50.0).abs() < 1e-3,
        "{b:?}"
    );
    assert!(ChiSquareBounds::new(0, 1, 0.95).is_err());
}

#[test]
fn nees_of_correctly_sampled_errors_is_consistent() {
    // Errors drawn from N(0, P): the run-averaged NEES over 40 runs lies in its 95% bounds
    // at about 95% of 400 time indices, and its mean is the dimension.
    let p = DMatrix::from_row_slice(3, 3, &[2.0, 0.3, 0.1, 0.3, 1.0, -0.2, 0.1, -0.2, 0.5]);
    let g = slam_core::Gaussian::new(DVector::zeros(3), p.clone()).unwrap();
    let values: Vec<Vec<f64>> = (0..40)
        .map(|run| {
            let mut rng = ChaCha8Rng::seed_from_u64(run);
            (0..400)
                .map(|_| normalized_squared_error(&g.sample(&mut rng), &p).unwrap())
                .collect()
        })
        .collect();
    let c = consistency(&values, 3).unwrap();
    assert!((c.overall_mean - 3.0).abs() < 0.1, "{}", c.overall_mean);
    assert!((c.fraction_inside - 0.95).abs() < 0.04, "{}", c.fraction_inside);
    // Twice the covariance makes the filter look overconfident: NEES halves.
    let doubled = &p * 2.0;
    let half = normalized_squared_error(&DVector::from_vec(vec![1.0, -1.0, 0.5]), &doubled).unwrap();
    let full = normalized_squared_error(&DVector::from_vec(vec![1.0, -1.0, 0.5]), &p).unwrap();
    assert!((half * 2.0 - full).abs() < 1e-12);
}

#[test]
fn dead_reckoning_is_consistent_on_the_classroom_world() {
    // Linear motion with zero-mean noise of the model's variance: the position NEES averaged
    // over 100 runs has mean 2. (The heading never changes, so the pose NEES is 2-D.)
    let runs = monte_carlo(0..100, |seed| {
        let log = Scenario::Classroom.generate(seed).unwrap();
        let mut dr = DeadReckoning::for_log(&log);
        let estimate = slam_core::run_log(&mut dr, &log).unwrap();
        let truth = &log.truth.as_ref().unwrap().poses;
        // Pose k (k >= 2: after at least one move) against truth pose k - 1 (step 0 does
        // not move).
        (2..estimate.poses.len())
            .map(|k| {
                let e = truth[k - 1].position - estimate.poses[k].pose.position();
                let c: Matrix2<f64> = estimate.poses[k]
                    .covariance
                    .unwrap()
                    .fixed_view::<2, 2>(0, 0)
                    .into_owned();
                normalized_squared_error(
                    &DVector::from_column_slice(e.as_slice()),
                    &DMatrix::from_column_slice(2, 2, c.as_slice()),
                )
                .unwrap()
            })
            .collect::<Vec<f64>>()
    });
    let c = consistency(&runs, 2).unwrap();
    assert!((c.overall_mean - 2.0).abs() < 0.15, "mean NEES {}", c.overall_mean);
    assert!(c.fraction_inside > 0.8, "{c:?}");
}

#[test]
fn tum_files_round_trip() {
    let log = Scenario::Loop.generate(3).unwrap();
    let mut dr = DeadReckoning::for_log(&log);
    let estimate = slam_core::run_log(&mut dr, &log).unwrap();
    let dir = std::env::temp_dir().join(format!("slam-sim-tum-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("estimate.tum");
    let written = slam_sim::export::tum::estimate_trajectory(&estimate);
    slam_sim::export::tum::write_tum(&path, &written).unwrap();
    let read = slam_sim::export::tum::read_tum(&path).unwrap();
    assert_eq!(read.len(), written.len());
    for ((t0, p0), (t1, p1)) in written.iter().zip(&read) {
        assert_eq!(t0, t1);
        assert_eq!((p0.x, p0.y), (p1.x, p1.y));
        assert!(p0.vector_difference(p1).norm() < 1e-12);
    }
    // The file is what `evo` reads: 8 columns, z = 0, unit quaternion about z.
    let text = std::fs::read_to_string(&path).unwrap();
    let line: Vec<f64> = text
        .lines()
        .nth(5)
        .unwrap()
        .split(' ')
        .map(|f| f.parse().unwrap())
        .collect();
    assert_eq!(line.len(), 8);
    assert_eq!((line[3], line[4], line[5]), (0.0, 0.0, 0.0));
    assert!((line[6].powi(2) + line[7].powi(2) - 1.0).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).unwrap();
}
