//! The graph-SLAM front end on simulated logs, through the facade.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use slam::assoc::{KnownIds, Mahalanobis};
use slam::core::{Control, OnlineSlam, run_log};
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam::sim::{DeadReckoning, Scenario, evaluate};

#[test]
fn batch_graph_slam_on_loop_beats_dead_reckoning_and_maps_all_landmarks() {
    for seed in [1, 2] {
        let log = Scenario::Loop.generate(seed).unwrap();
        let mut graph = GraphSlam::for_log(&log, Box::new(KnownIds), GraphSlamConfig::default()).unwrap();
        let est = run_log(&mut graph, &log).unwrap();
        let eval = evaluate(&log, &est);
        let mut dr = DeadReckoning::for_log(&log);
        let dead = evaluate(&log, &run_log(&mut dr, &log).unwrap());
        let (ate, dr_ate) = (eval.ate_rmse.unwrap(), dead.ate_rmse.unwrap());
        println!(
            "seed {seed}: graph ATE {ate:.3} m, landmark RMSE {:?}, dead reckoning {dr_ate:.3} m",
            eval.landmark_rmse
        );
        assert_eq!(est.poses.len(), log.steps.len() + 1);
        assert_eq!(est.landmarks.len(), 8);
        assert!(
            ate < 0.1 && ate < 0.5 * dr_ate,
            "seed {seed}: {ate} vs dead reckoning {dr_ate}"
        );
        assert!(eval.landmark_rmse.unwrap() < 0.1);
    }
}

#[test]
fn online_mode_with_unknown_association_finds_the_eight_landmarks() {
    let mut log = Scenario::Loop.generate(3).unwrap();
    for s in &mut log.steps {
        for o in &mut s.observations {
            o.id = None;
        }
    }
    let config = GraphSlamConfig {
        solve_every: Some(50),
        ..GraphSlamConfig::default()
    };
    let mut graph = GraphSlam::for_log(&log, Box::new(Mahalanobis::default()), config).unwrap();
    let est = run_log(&mut graph, &log).unwrap();
    assert_eq!(est.landmarks.len(), 8, "{:?}", est.landmarks);
    assert!(evaluate(&log, &est).ate_rmse.unwrap() < 0.2);
}

#[test]
fn a_rejected_step_adds_nothing() {
    let log = Scenario::Loop.generate(4).unwrap();
    let mut graph = GraphSlam::for_log(&log, Box::new(KnownIds), GraphSlamConfig::default()).unwrap();
    for s in &log.steps[..20] {
        graph.step(s).unwrap();
    }
    let (factors, values) = (graph.graph().len(), graph.values().clone());
    let mut bad = log.steps[20].clone();
    bad.control = Some(Control::Velocity {
        v: f64::NAN,
        omega: 0.1,
        dt: 0.1,
    });
    assert!(graph.step(&bad).is_err());
    let mut bad = log.steps[20].clone();
    bad.observations[0].id = None; // known ids need an id
    assert!(graph.step(&bad).is_err());
    assert_eq!(graph.graph().len(), factors);
    assert_eq!(graph.values(), &values);
    graph.step(&log.steps[20]).unwrap();
    assert!(graph.graph().len() > factors);
}

#[test]
fn incremental_smoothing_follows_the_batch_solution() {
    // Known ids: the incremental estimate (GTSAM's default thresholds) ends within 2% of the
    // batch optimum's ATE. Unknown association: it finds the eight landmarks.
    for seed in [1, 2] {
        let log = Scenario::Loop.generate(seed).unwrap();
        let batch = evaluate(
            &log,
            &run_log(
                &mut GraphSlam::for_log(&log, Box::new(KnownIds), GraphSlamConfig::default()).unwrap(),
                &log,
            )
            .unwrap(),
        );
        let config = GraphSlamConfig::incremental_for_strategy(slam::assoc::Strategy::Known);
        let est = run_log(&mut GraphSlam::for_log(&log, Box::new(KnownIds), config).unwrap(), &log).unwrap();
        let incremental = evaluate(&log, &est);
        let (a, b) = (incremental.ate_rmse.unwrap(), batch.ate_rmse.unwrap());
        println!("seed {seed}: incremental ATE {a:.5} m, batch {b:.5} m");
        assert_eq!(est.poses.len(), log.steps.len() + 1);
        assert!((a - b).abs() <= 0.02 * b, "seed {seed}: {a} vs {b}");
    }
    let mut log = Scenario::Loop.generate(3).unwrap();
    for s in &mut log.steps {
        for o in &mut s.observations {
            o.id = None;
        }
    }
    let config = GraphSlamConfig::incremental_for_strategy(slam::assoc::Strategy::Mahalanobis);
    let est = run_log(
        &mut GraphSlam::for_log(&log, Box::new(Mahalanobis::default()), config).unwrap(),
        &log,
    )
    .unwrap();
    assert_eq!(est.landmarks.len(), 8, "{:?}", est.landmarks);
    assert!(evaluate(&log, &est).ate_rmse.unwrap() < 0.2);
}

#[test]
fn a_world_offset_sensor_is_solved_through_the_generic_sensor_factor() {
    // The loop world seen by a world-frame offset sensor (landmark minus robot position,
    // sigma 0.3 m per axis, seeded): the front end has no dedicated factor for it and uses
    // the measurement model's own error and Jacobians (`SensorFactor`).
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut log = Scenario::Loop.generate(3).unwrap();
    let sigma = 0.3;
    log.measurement =
        slam::core::MeasurementModelKind::WorldOffset(slam::core::WorldOffset::new(sigma, sigma).unwrap());
    let truth = log.truth.clone().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::new(0.0, sigma).unwrap();
    for step in &mut log.steps {
        let pose = truth.poses.iter().find(|p| (p.time - step.time).abs() < 1e-9).unwrap();
        for o in &mut step.observations {
            let landmark = truth.landmarks.iter().find(|l| Some(l.id) == o.id).unwrap();
            let offset = landmark.position - pose.position;
            o.z = offset + nalgebra::Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng));
        }
    }
    let mut graph = GraphSlam::for_log(&log, Box::new(KnownIds), GraphSlamConfig::default()).unwrap();
    let eval = evaluate(&log, &run_log(&mut graph, &log).unwrap());
    let mut ekf = slam::ekf::EkfSlam::for_log(&log, Box::new(KnownIds), slam::ekf::EkfConfig::default()).unwrap();
    let ekf_eval = evaluate(&log, &run_log(&mut ekf, &log).unwrap());
    let dead = evaluate(&log, &run_log(&mut DeadReckoning::for_log(&log), &log).unwrap());
    let (ate, ekf_ate, dr_ate) = (
        eval.ate_rmse.unwrap(),
        ekf_eval.ate_rmse.unwrap(),
        dead.ate_rmse.unwrap(),
    );
    let (map, ekf_map) = (eval.landmark_rmse.unwrap(), ekf_eval.landmark_rmse.unwrap());
    println!("graph ATE {ate:.3} m, map {map:.3} m; EKF {ekf_ate:.3} m, {ekf_map:.3} m; dead reckoning {dr_ate:.3} m");
    assert_eq!(eval.matched_landmarks, 8);
    assert!(ate < 0.5 * dr_ate, "{ate} vs dead reckoning {dr_ate}");
    // The smoother uses every measurement at every pose, the filter only forward: it is at
    // least as good, up to the noise of one run.
    assert!(ate < 1.1 * ekf_ate && map < 1.1 * ekf_map, "{eval:?} vs {ekf_eval:?}");
}
