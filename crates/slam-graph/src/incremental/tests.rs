#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use nalgebra::{DMatrix, Vector3, Vector6};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use slam_core::{Point2, Pose2, Pose3};

use super::*;
use crate::factor::Measurement;
use crate::key::{PointKey, Pose3Key, PoseKey};
use crate::noise::Information;
use crate::optimizer::{GaussNewton, Optimizer, OptimizerParams};
use crate::robust::RobustKernel;
use crate::{Graph, marginals};

/// Parameters that make every update a full Gauss-Newton step: relinearize everything
/// that moved, back-substitute everywhere.
const EXACT: IncrementalParams = IncrementalParams {
    relinearize_threshold: 0.0,
    relinearize_skip: 1,
    wildfire_threshold: 0.0,
};

/// A 2-D world: poses around a square loop, odometry, loop closures every few poses back
/// to the start, and landmarks seen from nearby poses; the factors listed with the step
/// (pose) that introduces them, and initial values from noisy odometry.
struct World2 {
    /// (step, factor) with `step` the largest pose id of the factor.
    factors: Vec<(u64, Factor)>,
    initial: Values,
}

fn world2(poses: u64, seed: u64, robust: Option<RobustKernel>) -> World2 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let truth: Vec<Pose2> = (0..poses)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / poses as f64;
            Pose2::new(5.0 * a.cos(), 5.0 * a.sin(), a + std::f64::consts::FRAC_PI_2)
        })
        .collect();
    let landmarks: Vec<Point2> = (0..6)
        .map(|j| {
            let a = j as f64 * std::f64::consts::TAU / 6.0;
            Point2::new(7.0 * a.cos(), 7.0 * a.sin())
        })
        .collect();
    let odo_info = Information::pose(&Matrix3::from_diagonal(&Vector3::new(400.0, 400.0, 2500.0)), "odometry").unwrap();
    let point_info = Information::isotropic(2, 0.1, "landmark").unwrap();
    let mut factors = vec![(
        0,
        Factor::pose_prior(PoseKey(0), truth[0], Information::isotropic(3, 1e-3, "prior").unwrap()).unwrap(),
    )];
    let mut initial = Values::new();
    initial.insert(PoseKey(0), truth[0]);
    let noisy = |rng: &mut ChaCha8Rng, p: Pose2, s: f64| {
        Pose2::new(
            p.x + s * noise.sample(rng),
            p.y + s * noise.sample(rng),
            p.theta + 0.4 * s * noise.sample(rng),
        )
    };
    for k in 1..poses {
        let z = noisy(
            &mut rng,
            truth[k as usize - 1].inverse().compose(&truth[k as usize]),
            0.05,
        );
        let guess = initial.get(PoseKey(k - 1)).unwrap().compose(&z);
        initial.insert(PoseKey(k), guess);
        factors.push((
            k,
            Factor::between(PoseKey(k - 1), PoseKey(k), z, odo_info.clone()).unwrap(),
        ));
        if k % 5 == 0 && k >= 10 {
            let j = k - 10 + rng.random_range(0..3);
            let z = noisy(&mut rng, truth[j as usize].inverse().compose(&truth[k as usize]), 0.05);
            let f = Factor::between(PoseKey(j), PoseKey(k), z, odo_info.clone()).unwrap();
            factors.push((k, f.with_robust(robust)));
        }
        for (l, p) in landmarks.iter().enumerate() {
            let t = truth[k as usize];
            if (p - Point2::new(t.x, t.y)).norm() < 4.0 {
                let local = t.inverse() * *p;
                let z = Point2::new(
                    local.x + 0.1 * noise.sample(&mut rng),
                    local.y + 0.1 * noise.sample(&mut rng),
                );
                if initial.get(PointKey(l as u64)).is_none() {
                    initial.insert(PointKey(l as u64), guess * z);
                }
                let f = Factor::pose_point(PoseKey(k), PointKey(l as u64), z, point_info.clone()).unwrap();
                factors.push((k, f.with_robust(robust)));
            }
        }
    }
    World2 { factors, initial }
}

use nalgebra::Matrix3;

/// The new values of the variables that `factors` introduce.
fn new_values(smoother: &IncrementalSmoother, factors: &[Factor], initial: &Values) -> Values {
    let mut out = Values::new();
    for f in factors {
        for k in f.keys() {
            if smoother.estimate_of(*k).is_none() && !out.contains(*k) {
                k.insert_into(&mut out, initial.var(*k).unwrap()).unwrap();
            }
        }
    }
    out
}

fn batch_optimum(factors: &[Factor], initial: &Values) -> (Graph, Values) {
    let mut graph = Graph::new();
    for f in factors {
        graph.add_factor(f.clone());
    }
    // Converged to round-off, so that 1e-9 compares the two solvers, not a stopping rule.
    let params = OptimizerParams {
        max_iterations: 100,
        relative_tolerance: 0.0,
        absolute_tolerance: 0.0,
        step_tolerance: 1e-15,
        ..OptimizerParams::default()
    };
    let result = GaussNewton::new(params).optimize(&graph, initial.clone()).unwrap();
    (graph, result.values)
}

/// Largest difference between two estimates (tangent coordinates).
fn difference(a: &Values, b: &Values) -> f64 {
    let mut worst: f64 = 0.0;
    for (k, va) in a.iter() {
        let vb = b.var(k).unwrap();
        let mut d = vec![0.0; va.dim()];
        va.local(&vb, &mut d).unwrap();
        worst = d.iter().fold(worst, |w, x| w.max(x.abs()));
    }
    worst
}

/// Iterate empty updates (full Gauss-Newton steps with `EXACT`) until nothing moves.
fn converge(smoother: &mut IncrementalSmoother) {
    for _ in 0..20 {
        let before = smoother.estimate();
        smoother.update(Vec::new(), &Values::new()).unwrap();
        if difference(&before, &smoother.estimate()) < 1e-13 {
            break;
        }
    }
}

fn replay_world(world: &World2, params: IncrementalParams) -> IncrementalSmoother {
    let mut smoother = IncrementalSmoother::new(params).unwrap();
    let last = world.factors.last().map_or(0, |(s, _)| *s);
    for step in 0..=last {
        let factors: Vec<Factor> = world
            .factors
            .iter()
            .filter(|(s, _)| *s == step)
            .map(|(_, f)| f.clone())
            .collect();
        let values = new_values(&smoother, &factors, &world.initial);
        smoother.update(factors, &values).unwrap();
    }
    smoother
}

#[test]
fn pose_by_pose_then_gauss_newton_steps_reach_the_batch_optimum() {
    let world = world2(40, 1, None);
    let all: Vec<Factor> = world.factors.iter().map(|(_, f)| f.clone()).collect();
    let (graph, optimum) = batch_optimum(&all, &world.initial);
    let mut smoother = replay_world(&world, EXACT);
    converge(&mut smoother);
    let estimate = smoother.estimate();
    assert_eq!(estimate.len(), optimum.len());
    assert!(
        difference(&estimate, &optimum) < 1e-9,
        "{}",
        difference(&estimate, &optimum)
    );
    let (chi2, best) = (smoother.chi2().unwrap(), graph.chi2(&optimum).unwrap());
    assert!((chi2 - best).abs() <= 1e-9 * best, "{chi2} vs {best}");
}

#[test]
fn default_thresholds_end_near_the_batch_optimum() {
    let world = world2(60, 2, None);
    let all: Vec<Factor> = world.factors.iter().map(|(_, f)| f.clone()).collect();
    let (graph, optimum) = batch_optimum(&all, &world.initial);
    let best = graph.chi2(&optimum).unwrap();
    // Steps below the relinearization threshold stay linearized where they were: the
    // estimate is one Gauss-Newton step from those points, not the exact optimum. Checked
    // every update, the default threshold ends 0.6% above the optimum here; checked every
    // 10 updates (the default skip), the last 9 poses have had one step, and 15% above.
    let params = IncrementalParams {
        relinearize_skip: 1,
        ..IncrementalParams::default()
    };
    let chi2 = replay_world(&world, params).chi2().unwrap();
    assert!(chi2 >= best * (1.0 - 1e-9) && chi2 < best * 1.01, "{chi2} vs {best}");
    let chi2 = replay_world(&world, IncrementalParams::default()).chi2().unwrap();
    assert!(chi2 >= best * (1.0 - 1e-9) && chi2 < best * 1.2, "{chi2} vs {best}");
}

#[test]
fn robust_kernels_reach_the_batch_irls_optimum() {
    let world = world2(40, 3, Some(RobustKernel::Huber(1.345)));
    let all: Vec<Factor> = world.factors.iter().map(|(_, f)| f.clone()).collect();
    let (_, optimum) = batch_optimum(&all, &world.initial);
    let mut smoother = replay_world(&world, EXACT);
    converge(&mut smoother);
    assert!(difference(&smoother.estimate(), &optimum) < 1e-8);
}

#[test]
fn marginal_covariances_match_the_batch_factorization() {
    let world = world2(30, 4, None);
    let mut smoother = replay_world(&world, EXACT);
    converge(&mut smoother);
    let graph = {
        let mut g = Graph::new();
        for f in smoother.factors() {
            g.add_factor(f.clone());
        }
        g
    };
    let batch = marginals(&graph, &smoother.estimate()).unwrap();
    for key in [Key::Pose(PoseKey(29)), Key::Pose(PoseKey(7)), Key::Point(PointKey(2))] {
        let incremental = smoother.marginal_covariance(key).unwrap();
        let reference: &DMatrix<f64> = batch.covariance(key).unwrap();
        let error = (&incremental - reference).norm() / reference.norm();
        assert!(error < 1e-8, "{key}: relative error {error}");
    }
}

#[test]
fn three_dimensional_poses_reach_the_batch_optimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, 0.02).unwrap();
    let n = 25u64;
    let truth: Vec<Pose3> = (0..n)
        .map(|k| {
            let a = k as f64 * 0.3;
            Pose3::exp(&Vector6::new(
                3.0 * a.cos(),
                3.0 * a.sin(),
                0.1 * k as f64,
                0.0,
                0.05 * a,
                a,
            ))
        })
        .collect();
    let info = Information::isotropic(6, 0.05, "between").unwrap();
    let mut factors =
        vec![Factor::pose3_prior(Pose3Key(0), truth[0], Information::isotropic(6, 1e-3, "prior").unwrap()).unwrap()];
    let mut initial = Values::new();
    initial.insert(Pose3Key(0), truth[0]);
    let mut noisy = |p: Pose3| p.compose(&Pose3::exp(&Vector6::from_fn(|_, _| noise.sample(&mut rng))));
    for k in 1..n {
        let z = noisy(truth[k as usize - 1].inverse().compose(&truth[k as usize]));
        initial.insert(Pose3Key(k), initial.get(Pose3Key(k - 1)).unwrap().compose(&z));
        factors.push(Factor::between3(Pose3Key(k - 1), Pose3Key(k), z, info.clone()).unwrap());
        if k >= 8 && k % 4 == 0 {
            let z = noisy(truth[k as usize - 8].inverse().compose(&truth[k as usize]));
            factors.push(Factor::between3(Pose3Key(k - 8), Pose3Key(k), z, info.clone()).unwrap());
        }
    }
    let (_, optimum) = batch_optimum(&factors, &initial);
    let mut smoother = IncrementalSmoother::new(EXACT).unwrap();
    for f in &factors {
        let values = new_values(&smoother, std::slice::from_ref(f), &initial);
        smoother.update(vec![f.clone()], &values).unwrap();
    }
    converge(&mut smoother);
    assert!(difference(&smoother.estimate(), &optimum) < 1e-9);
}

#[test]
fn a_failed_update_leaves_the_smoother_as_it_was() {
    let world = world2(20, 6, None);
    let mut smoother = replay_world(&world, IncrementalParams::default());
    let before = smoother.estimate();
    let chi2 = smoother.chi2().unwrap();
    // A factor on a variable without a value.
    let info = Information::isotropic(3, 0.1, "odometry").unwrap();
    let dangling = Factor::between(PoseKey(19), PoseKey(500), Pose2::new(1.0, 0.0, 0.0), info.clone()).unwrap();
    assert!(matches!(
        smoother.update(vec![dangling], &Values::new()),
        Err(GraphError::MissingValue {
            key: Key::Pose(PoseKey(500))
        })
    ));
    // A pose attached to nothing (its block is singular): named.
    let mut lone = Values::new();
    lone.insert(PoseKey(600), Pose2::identity());
    lone.insert(PoseKey(601), Pose2::identity());
    let free = Factor::between(PoseKey(600), PoseKey(601), Pose2::new(1.0, 0.0, 0.0), info.clone()).unwrap();
    let err = smoother.update(vec![free], &lone).unwrap_err();
    assert!(
        matches!(
            err,
            GraphError::Indeterminate {
                key: Key::Pose(PoseKey(600 | 601)),
                ..
            }
        ),
        "{err}"
    );
    // A new value no factor uses.
    assert!(matches!(
        smoother.update(Vec::new(), &lone),
        Err(GraphError::Indeterminate { .. })
    ));
    assert_eq!(smoother.estimate(), before);
    assert_eq!(smoother.chi2().unwrap(), chi2);
    // And it goes on.
    let mut next = Values::new();
    next.insert(PoseKey(20), before.get(PoseKey(19)).unwrap());
    let ok = Factor::between(PoseKey(19), PoseKey(20), Pose2::new(0.5, 0.0, 0.1), info).unwrap();
    assert_eq!(smoother.update(vec![ok], &next).unwrap().variables_added, 1);
    assert_eq!(smoother.len(), before.len() + 1);
}

#[test]
fn the_first_update_needs_an_anchor() {
    let mut smoother = IncrementalSmoother::new(IncrementalParams::default()).unwrap();
    let mut values = Values::new();
    values.insert(PoseKey(0), Pose2::identity());
    values.insert(PoseKey(1), Pose2::new(1.0, 0.0, 0.0));
    let info = Information::isotropic(3, 0.1, "odometry").unwrap();
    let f = Factor::between(PoseKey(0), PoseKey(1), Pose2::new(1.0, 0.0, 0.0), info).unwrap();
    assert!(matches!(
        smoother.update(vec![f], &values),
        Err(GraphError::Indeterminate { .. })
    ));
    assert!(smoother.is_empty());
}

/// Factors of `world` in an order that keeps every added factor connected to what is
/// already there (the prior first) and every new variable determined: factor `order[i]`
/// is taken at the first pass where it may be.
fn connected_order(factors: &[Factor], order: &[usize]) -> Vec<usize> {
    let mut known = std::collections::HashSet::new();
    let mut taken = vec![false; factors.len()];
    let mut out = vec![0];
    taken[0] = true;
    known.extend(factors[0].keys().iter().copied());
    while out.len() < factors.len() {
        for &i in order {
            // A landmark observation determines a new landmark, not a new pose.
            let keys = factors[i].keys();
            let determined = match factors[i].measurement() {
                Measurement::PosePoint { pose, .. } => known.contains(&Key::Pose(*pose)),
                _ => keys.iter().any(|k| known.contains(k)),
            };
            if !taken[i] && determined {
                taken[i] = true;
                out.push(i);
                known.extend(factors[i].keys().iter().copied());
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn any_insertion_order_reaches_the_batch_optimum(
        order in Just((0..0usize).collect::<Vec<_>>()).prop_flat_map(|_| {
            let n = world2(16, 7, None).factors.len();
            Just((0..n).collect::<Vec<usize>>()).prop_shuffle()
        }),
        chunk in 1usize..5,
    ) {
        let world = world2(16, 7, None);
        let factors: Vec<Factor> = world.factors.iter().map(|(_, f)| f.clone()).collect();
        let (_, optimum) = batch_optimum(&factors, &world.initial);
        let sequence = connected_order(&factors, &order);
        let mut smoother = IncrementalSmoother::new(EXACT).unwrap();
        for group in sequence.chunks(chunk) {
            let new: Vec<Factor> = group.iter().map(|&i| factors[i].clone()).collect();
            let values = new_values(&smoother, &new, &world.initial);
            smoother.update(new, &values).unwrap();
        }
        converge(&mut smoother);
        prop_assert!(difference(&smoother.estimate(), &optimum) < 1e-9);
    }
}
