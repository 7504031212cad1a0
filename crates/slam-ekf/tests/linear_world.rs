#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The linear world (world-frame translation, world-frame offsets, Gaussian noise), where
//! the EKF is the exact Kalman filter: its final means and covariances equal the batch
//! least-squares solution of the dense linear normal equations (the filtering marginal of
//! the full smoothing posterior), and every landmark's covariance determinant never
//! increases after initialization (prediction leaves landmark marginals alone, updates
//! only shrink them). Localization-only and mapping-only are checked the same way.

mod common;

use nalgebra::{DMatrix, DVector, Matrix2};
use slam_assoc::KnownIds;
use slam_core::{Control, MeasurementModel, MotionModel, OnlineSlam, Pose2};
use slam_ekf::{EkfConfig, EkfSlam, UpdateMode};

/// Dense linear least squares over positions `x_1..x_T` (x_0 is the known start) and the
/// landmarks: odometry factors `x_t - x_{t-1} = u_t` with covariance `M`, observations
/// `l_j - x_t = z` with covariance `R`. Known poses or a known map enter as constants.
struct Batch {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    poses: usize,
}

fn batch(sim: &common::Sim, known_map: bool, known_poses: bool) -> Batch {
    let log = &sim.log;
    let t = log.steps.len();
    let m = sim.landmarks.len();
    let poses = if known_poses { 0 } else { t };
    let landmarks = if known_map { 0 } else { m };
    let n = 2 * (poses + landmarks);
    let mut lambda = DMatrix::<f64>::zeros(n, n);
    let mut eta = DVector::<f64>::zeros(n);
    let pose_var = |k: usize| (k >= 1 && !known_poses).then(|| 2 * (k - 1));
    let lm_var = |j: usize| (!known_map).then(|| 2 * (poses + j));
    let x_known = |k: usize| sim.truth[k].translation();
    // One scalar factor a^T v = b with variance s2 per axis; entries (index, coefficient).
    let mut add = |terms: &[(Option<usize>, f64)], constant: f64, b: f64, s2: f64| {
        let rhs = b - constant;
        for &(i, ci) in terms {
            let Some(i) = i else { continue };
            eta[i] += ci * rhs / s2;
            for &(j, cj) in terms {
                if let Some(j) = j {
                    lambda[(i, j)] += ci * cj / s2;
                }
            }
        }
    };
    let motion = log.motion;
    let r = log.measurement.noise();
    for (k, step) in log.steps.iter().enumerate() {
        let u = step.control.unwrap();
        let Control::Translation { dx, dy } = u else { panic!() };
        let mcov = motion.control_covariance(&u).unwrap();
        for axis in 0..2 {
            let d = [dx, dy][axis];
            // x_{k+1} - x_k = d; x_0 = initial pose (known).
            let cur = pose_var(k + 1).map(|i| i + axis);
            let prev = pose_var(k).map(|i| i + axis);
            let mut constant = 0.0;
            if known_poses {
                constant += x_known(k + 1)[axis] - x_known(k)[axis];
            } else if k == 0 {
                constant -= log.initial_pose.translation()[axis];
            }
            if !known_poses {
                add(&[(cur, 1.0), (prev, -1.0)], constant, d, mcov[(axis, axis)]);
            }
        }
        for o in &step.observations {
            let j = o.id.unwrap().0;
            for axis in 0..2 {
                let mut constant = 0.0;
                let lm = lm_var(j).map(|i| i + axis);
                if known_map {
                    constant += sim.landmarks[j].coords[axis];
                }
                let x = pose_var(k + 1).map(|i| i + axis);
                if known_poses {
                    constant -= x_known(k + 1)[axis];
                }
                add(&[(lm, 1.0), (x, -1.0)], constant, o.z[axis], r[(axis, axis)]);
            }
        }
    }
    let cov = lambda
        .clone()
        .cholesky()
        .expect("normal equations are positive definite")
        .inverse();
    let mean = &cov * eta;
    Batch { mean, cov, poses }
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-9 * (b.abs().max(scale))
}

fn ekf(sim: &common::Sim) -> EkfSlam {
    EkfSlam::for_log(&sim.log, Box::new(KnownIds), EkfConfig::default()).unwrap()
}

/// Map the EKF's landmark slots to landmark ids.
fn slot_of(ekf: &EkfSlam, id: usize) -> usize {
    ekf.state()
        .landmarks()
        .iter()
        .position(|l| l.id.map(|i| i.0) == Some(id))
        .unwrap()
}

#[test]
fn ekf_equals_batch_least_squares() {
    for mode in [UpdateMode::Batched, UpdateMode::Sequential] {
        ekf_equals_batch_least_squares_with(mode);
    }
}

fn ekf_equals_batch_least_squares_with(update: UpdateMode) {
    let sim = common::linear_world(11, 40);
    let config = EkfConfig {
        update,
        ..EkfConfig::default()
    };
    let mut f = EkfSlam::for_log(&sim.log, Box::new(KnownIds), config).unwrap();
    for s in &sim.log.steps {
        f.step(s).unwrap();
    }
    let b = batch(&sim, false, false);
    let m = sim.landmarks.len();
    assert_eq!(f.landmark_count(), m, "every landmark is seen in this world");
    // Final pose block: batch variables 2(T-1), 2(T-1)+1; landmarks after the poses.
    let xi = 2 * (b.poses - 1);
    let index = |state: usize| -> usize {
        if state < 2 {
            xi + state
        } else {
            let slot = (state - 3) / 2;
            let id = f.state().landmarks()[slot].id.unwrap().0;
            2 * (b.poses + id) + (state - 3) % 2
        }
    };
    let states: Vec<usize> = (0..2).chain(3..3 + 2 * m).collect();
    let mean = f.state().mean();
    let cov = f.state().covariance();
    let cov_scale = b.cov.abs().max();
    for &r in &states {
        assert!(
            close(mean[r], b.mean[index(r)], 1.0),
            "mean {r}: ekf {} batch {}",
            mean[r],
            b.mean[index(r)]
        );
        for &c in &states {
            let (e, want) = (cov.get(r, c), b.cov[(index(r), index(c))]);
            assert!(
                close(e, want, cov_scale),
                "{update:?} cov ({r}, {c}): ekf {e} batch {want}"
            );
        }
    }
    // The heading is never observed nor moved: it keeps its zero variance.
    assert_eq!(cov.get(2, 2), 0.0);
}

#[test]
fn landmark_covariance_determinants_never_increase() {
    for seed in 0..5 {
        let sim = common::linear_world(20 + seed, 60);
        let mut f = ekf(&sim);
        let mut last: Vec<Option<f64>> = vec![None; sim.landmarks.len()];
        let mut checks = 0;
        for s in &sim.log.steps {
            f.step(s).unwrap();
            for (id, last) in last.iter_mut().enumerate() {
                let Some(slot) = f.state().landmarks().iter().position(|l| l.id.map(|i| i.0) == Some(id)) else {
                    continue;
                };
                let det = f.landmark(slot).unwrap().1.determinant();
                if let Some(prev) = *last {
                    assert!(
                        det <= prev * (1.0 + 1e-12),
                        "seed {seed} landmark {id}: det {prev} -> {det}"
                    );
                    checks += 1;
                }
                *last = Some(det);
            }
        }
        assert!(checks > 100);
    }
}

#[test]
fn localization_in_a_known_map_equals_batch_and_leaves_the_map_alone() {
    let sim = common::linear_world(31, 40);
    let map = &sim.log.truth.as_ref().unwrap().landmarks;
    let mut f = ekf(&sim).with_known_map(map).unwrap();
    let before: Vec<f64> = f.state().mean()[3..].to_vec();
    for s in &sim.log.steps {
        f.step(s).unwrap();
    }
    assert_eq!(&f.state().mean()[3..], &before[..], "known landmarks never move");
    for slot in 0..map.len() {
        assert_eq!(f.landmark(slot).unwrap().1, Matrix2::zeros());
    }
    let b = batch(&sim, true, false);
    let xi = 2 * (b.poses - 1);
    let p = f.pose_covariance();
    for r in 0..2 {
        assert!(close(f.state().mean()[r], b.mean[xi + r], 1.0));
        for c in 0..2 {
            assert!(
                close(p[(r, c)], b.cov[(xi + r, xi + c)], b.cov.abs().max()),
                "({r},{c})"
            );
        }
    }
}

#[test]
fn mapping_with_known_poses_equals_batch() {
    let sim = common::linear_world(41, 40);
    let poses: Vec<Pose2> = sim.truth[1..].to_vec();
    let mut f = ekf(&sim).with_known_poses(poses).unwrap();
    for s in &sim.log.steps {
        f.step(s).unwrap();
    }
    let b = batch(&sim, false, true);
    for id in 0..sim.landmarks.len() {
        let (l, p) = f.landmark(slot_of(&f, id)).unwrap();
        for r in 0..2 {
            assert!(close(l.coords[r], b.mean[2 * id + r], 1.0), "landmark {id}");
            for c in 0..2 {
                assert!(close(p[(r, c)], b.cov[(2 * id + r, 2 * id + c)], b.cov.abs().max()));
            }
        }
    }
    assert_eq!(f.pose(), *sim.truth.last().unwrap());
    assert_eq!(f.pose_covariance(), nalgebra::Matrix3::zeros());
}
