#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The `loop` world without ids: Mahalanobis gating, GNN and JCBB build a map of exactly
//! the eight landmarks and track the path with a median aligned ATE over 10 seeds of at
//! most 0.2 m; with bearings near +-pi the map is still right.

mod common;

use slam_assoc::{Associator, Gnn, Jcbb, KnownIds, Mahalanobis};
use slam_core::{OnlineSlam, Pose2};
use slam_ekf::{EkfConfig, EkfSlam};

fn run(seed: u64, associator: Box<dyn Associator>, ids: bool) -> (usize, f64) {
    let mut sim = common::loop_world(seed, 500);
    if !ids {
        common::strip_ids(&mut sim.log);
    }
    let mut ekf = EkfSlam::for_log(&sim.log, associator, EkfConfig::default()).unwrap();
    for s in &sim.log.steps {
        ekf.step(s).unwrap();
    }
    let est = ekf.estimate();
    let path: Vec<Pose2> = est.poses.iter().map(|p| p.pose).collect();
    (est.landmarks.len(), common::aligned_ate(&path, &sim.truth))
}

type MakeAssociator = fn() -> Box<dyn Associator>;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2])
}

#[test]
fn unknown_association_finds_eight_landmarks_and_tracks_the_path() {
    let strategies: [(&str, MakeAssociator); 4] = [
        ("known", || Box::new(KnownIds)),
        ("mahalanobis", || Box::new(Mahalanobis::default())),
        ("gnn", || Box::new(Gnn::default())),
        ("jcbb", || Box::new(Jcbb::default())),
    ];
    for (name, make) in strategies {
        let mut ates = Vec::new();
        for seed in 0..10 {
            let (landmarks, ate) = run(500 + seed, make(), name == "known");
            assert_eq!(landmarks, 8, "{name} seed {seed}: {landmarks} landmarks in the map");
            ates.push(ate);
        }
        let m = median(ates.clone());
        println!("{name}: median aligned ATE over 10 seeds {m:.3} m (all: {ates:.3?})");
        assert!(m <= 0.2, "{name}: median ATE {m}");
    }
}
