#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The multiple-hypothesis EKF: a bank of one is the single filter bit for bit; the
//! hypotheses' weights are the step likelihoods of their decisions (a Gaussian computed here
//! with finite-difference Jacobians, and `p0`); negative evidence removes a landmark in view
//! and unseen; a bad step changes nothing; on the `loop` world without ids the bank maps the
//! eight landmarks.

mod common;

use nalgebra::{DMatrix, DVector, Vector2};
use slam_assoc::{Associator, Jcbb};
use slam_core::{
    Decision, ExistenceModel, FieldOfView, Log, MeasurementModel, Observation, OnlineSlam, Point2, Pose2, Step,
};
use slam_ekf::{EkfConfig, EkfSlam, HypothesisConfig, MultiHypothesisEkf};

fn bank(log: &Log, config: HypothesisConfig) -> MultiHypothesisEkf {
    let filter = EkfSlam::for_log(log, Box::new(Jcbb::default()), EkfConfig::default()).unwrap();
    MultiHypothesisEkf::new(
        filter,
        Box::new(|_| Box::new(Jcbb::default()) as Box<dyn Associator>),
        config,
    )
    .unwrap()
}

fn sighting(time: f64, z: &[(f64, f64)]) -> Step {
    Step {
        time,
        control: None,
        observations: z
            .iter()
            .map(|&(r, b)| Observation {
                z: Vector2::new(r, b),
                id: None,
            })
            .collect(),
    }
}

/// Negative evidence all around the sensor within 20 m (the `loop` world's range), a new
/// landmark's count 1, removal below `remove_below`, detection probability `pd`.
fn all_around(remove_below: i32, pd: f64) -> ExistenceModel {
    ExistenceModel {
        view: FieldOfView {
            min_range: 0.0,
            max_range: 20.0,
            half_angle: std::f64::consts::PI,
        },
        initial: 1,
        remove_below,
        detection_probability: Some(pd),
    }
}

/// The `loop` world's models, starting at the origin with no steps.
fn empty_log() -> Log {
    let mut log = common::loop_world(0, 1).log;
    log.steps.clear();
    log
}

#[test]
fn a_bank_of_one_is_the_single_filter() {
    let mut sim = common::loop_world(501, 300);
    common::strip_ids(&mut sim.log);
    let mut single = EkfSlam::for_log(&sim.log, Box::new(Jcbb::default()), EkfConfig::default()).unwrap();
    let mut one = bank(&sim.log, HypothesisConfig::new(1));
    for s in &sim.log.steps {
        single.step(s).unwrap();
        one.step(s).unwrap();
    }
    assert_eq!(one.estimate(), single.estimate());
}

/// One landmark in the map, then a sighting inside its gate: the bank keeps the pairing and
/// the new landmark, and their log-weights differ by `ln N(nu; 0, S) - ln p0`, with `S = H P
/// H^T + R` from finite-difference Jacobians of the model.
#[test]
fn the_weights_are_the_step_likelihoods() {
    let log = empty_log();
    let p0 = 1e-3;
    let mut b = bank(
        &log,
        HypothesisConfig {
            new_landmark_likelihood: p0,
            ..HypothesisConfig::new(4)
        },
    );
    b.step(&sighting(1.0, &[(5.0, 0.3)])).unwrap();
    assert_eq!(
        b.log_weights(),
        vec![0.0],
        "one observation, no landmark to pair: one hypothesis"
    );
    let (mean, cov) = {
        let f = b.filter(0).unwrap();
        (
            DVector::from_column_slice(f.state().mean()),
            DMatrix::from_fn(5, 5, |r, c| f.state().covariance().get(r, c)),
        )
    };
    let z = Vector2::new(5.4, 0.35);
    b.step(&sighting(2.0, &[(z.x, z.y)])).unwrap();

    let model = log.measurement;
    let h = |x: &DVector<f64>| {
        model
            .predict(&Pose2::new(x[0], x[1], x[2]), &Point2::new(x[3], x[4]))
            .unwrap()
    };
    let mut jac = DMatrix::zeros(2, 5);
    for c in 0..5 {
        let e = 1e-6;
        let (mut up, mut down) = (mean.clone(), mean.clone());
        up[c] += e;
        down[c] -= e;
        let d = (h(&up) - h(&down)) / (2.0 * e);
        jac[(0, c)] = d.x;
        jac[(1, c)] = d.y;
    }
    let q = model.noise();
    let s = &jac * &cov * jac.transpose() + DMatrix::from_fn(2, 2, |r, c| q[(r, c)]);
    let nu = model.innovation(&z, &h(&mean));
    let nu = DVector::from_column_slice(nu.as_slice());
    let nis = (nu.transpose() * s.clone().try_inverse().unwrap() * &nu)[(0, 0)];
    let log_gaussian = -0.5 * nis - 0.5 * s.determinant().ln() - (2.0 * std::f64::consts::PI).ln();
    assert!(nis < 9.21, "the sighting lies inside the gate (NIS {nis})");

    let w = b.log_weights();
    assert_eq!(w.len(), 2, "paired and new: {w:?}");
    assert_eq!(b.filter(0).unwrap().landmark_count(), 1, "the pairing is the heavier");
    assert_eq!(b.filter(1).unwrap().landmark_count(), 2);
    let expected = p0.ln() - log_gaussian;
    assert!(
        (w[1] - expected).abs() < 1e-6,
        "log-weight of the new landmark {} against {expected}",
        w[1]
    );
}

/// With negative evidence (count 1 at the first sighting, removed below 0), a landmark in view
/// that two scans do not see leaves the map, and the one they see stays.
#[test]
fn negative_evidence_removes_a_landmark_in_view_and_unseen() {
    let log = empty_log();
    let mut b = bank(
        &log,
        HypothesisConfig {
            existence: Some(all_around(0, 0.9)),
            ..HypothesisConfig::new(4)
        },
    );
    b.step(&sighting(1.0, &[(5.0, 0.3)])).unwrap();
    b.step(&sighting(2.0, &[(6.0, -2.5)])).unwrap();
    assert_eq!(
        b.filter(0).unwrap().landmark_count(),
        2,
        "both in the map after one miss"
    );
    b.step(&sighting(3.0, &[(6.0, -2.5)])).unwrap();
    let f = b.filter(0).unwrap();
    assert_eq!(f.landmark_count(), 1, "the first landmark missed twice is removed");
    let l = f.landmark(0).unwrap().0;
    let expected = Point2::new(6.0 * (-2.5f64).cos(), 6.0 * (-2.5f64).sin());
    assert!(
        (l - expected).norm() < 1e-9,
        "the one seen stays: {l:?} against {expected:?}"
    );
}

#[test]
fn a_bad_step_changes_nothing() {
    let log = empty_log();
    let mut b = bank(&log, HypothesisConfig::new(4));
    b.step(&sighting(1.0, &[(5.0, 0.3)])).unwrap();
    b.step(&sighting(2.0, &[(5.4, 0.35)])).unwrap();
    let (estimate, weights) = (b.estimate(), b.log_weights());
    let err = b.step(&sighting(3.0, &[(5.0, f64::NAN)])).unwrap_err();
    assert!(err.to_string().contains("step 2"), "{err}");
    assert_eq!(b.estimate(), estimate);
    assert_eq!(b.log_weights(), weights);
}

#[test]
fn bad_settings_are_refused() {
    let log = empty_log();
    let make = |config: HypothesisConfig| {
        let filter = EkfSlam::for_log(&log, Box::new(Jcbb::default()), EkfConfig::default()).unwrap();
        MultiHypothesisEkf::new(
            filter,
            Box::new(|_| Box::new(Jcbb::default()) as Box<dyn Associator>),
            config,
        )
        .unwrap_err()
        .to_string()
    };
    assert!(make(HypothesisConfig::new(0)).contains("capacity 0"));
    let p0 = HypothesisConfig {
        new_landmark_likelihood: f64::NAN,
        ..HypothesisConfig::new(2)
    };
    assert!(make(p0).contains("p0"));
    let merge = HypothesisConfig {
        merge_below: -1.0,
        ..HypothesisConfig::new(2)
    };
    assert!(make(merge).contains("merge"));
    let mut stepped = EkfSlam::for_log(&log, Box::new(Jcbb::default()), EkfConfig::default()).unwrap();
    stepped.step(&sighting(1.0, &[(5.0, 0.3)])).unwrap();
    let err = MultiHypothesisEkf::new(
        stepped,
        Box::new(|_| Box::new(Jcbb::default()) as Box<dyn Associator>),
        HypothesisConfig::new(2),
    )
    .unwrap_err();
    assert!(err.to_string().contains("1 steps done"), "{err}");
}

/// The `loop` world's sensor reports every landmark within 20 m: its detection probability is
/// 1, and 0.99 keeps `1 - P_D` positive. (At 0.9, seed 5 ends with 9 landmarks; without the
/// detection weight, seed 0 with 31: nothing then makes a map pay for a second copy.)
const PD: f64 = 0.99;

/// A bank of 10 for the `loop` world: negative evidence all around, removal below -1, the
/// detection weight [`PD`].
fn loop_bank(log: &Log) -> MultiHypothesisEkf {
    bank(
        log,
        HypothesisConfig {
            existence: Some(all_around(-1, PD)),
            ..HypothesisConfig::new(10)
        },
    )
}

/// The `loop` world without ids, 10 seeds: a bank of 10 with the detection weight maps
/// exactly the eight landmarks and tracks the path with a median aligned ATE of at most
/// 0.2 m, as the single filter does (`unknown_association.rs`).
#[test]
fn on_the_loop_world_the_bank_maps_eight_landmarks() {
    let mut ates = Vec::new();
    for seed in 0..10 {
        let mut sim = common::loop_world(500 + seed, 500);
        common::strip_ids(&mut sim.log);
        let mut b = loop_bank(&sim.log);
        for s in &sim.log.steps {
            b.step(s).unwrap();
        }
        let est = b.estimate();
        assert_eq!(est.landmarks.len(), 8, "seed {seed}");
        assert_eq!(est.poses.len(), sim.truth.len(), "seed {seed}: the whole path");
        let path: Vec<Pose2> = est.poses.iter().map(|p| p.pose).collect();
        ates.push(common::aligned_ate(&path, &sim.truth));
    }
    ates.sort_by(f64::total_cmp);
    let median = 0.5 * (ates[4] + ates[5]);
    println!("bank of 10 on loop: median aligned ATE {median:.3} m ({ates:.3?})");
    assert!(median <= 0.2, "median ATE {median}");
}

/// The decision history is one lineage's: every landmark a decision pairs with was started by
/// an earlier decision of the history, every landmark of the final map was started in it, and
/// it holds one entry per step with observations.
#[test]
fn the_decision_history_is_the_heaviest_hypothesiss() {
    let mut sim = common::loop_world(503, 400);
    common::strip_ids(&mut sim.log);
    let mut b = loop_bank(&sim.log);
    for s in &sim.log.steps {
        b.step(s).unwrap();
    }
    let history = b.decision_history().unwrap();
    let observed: Vec<usize> = (0..sim.log.steps.len())
        .filter(|&k| !sim.log.steps[k].observations.is_empty())
        .collect();
    assert_eq!(history.iter().map(|(k, _)| *k).collect::<Vec<_>>(), observed);
    let mut started = std::collections::HashSet::new();
    for (k, decisions) in &history {
        for d in decisions {
            match d {
                Decision::New(key) => assert!(started.insert(*key), "step {k}: {key} started twice"),
                Decision::Matched(key) => assert!(started.contains(key), "step {k}: {key} never started"),
                Decision::Rejected => {}
            }
        }
    }
    let filter = b.filter(0).unwrap();
    for l in filter.state().landmarks() {
        assert!(
            started.contains(&l.key),
            "{} of the map was not started in the history",
            l.key
        );
    }
}
