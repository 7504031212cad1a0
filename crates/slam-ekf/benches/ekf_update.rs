//! Speed of EKF SLAM.
//!
//! - `update/n`: one update (one range-bearing observation of a mapped landmark, no
//!   prediction) with n = 100, 1000, 3000 landmarks, whose covariance is fully dense;
//! - `bandwidth/n`: one pass reading and writing a matrix of the same size (the memory
//!   bound an O(n^2) update cannot beat);
//! - `loop_step`: a whole 500-step `loop` run with unknown association and Mahalanobis
//!   gating, reported per step by dividing by 500.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector2};
use slam_assoc::{KnownIds, Mahalanobis};
use slam_core::{
    Control, LandmarkId, MeasurementModel, Observation, OnlineSlam, Point2, Pose2, RangeBearing, Step, VelocityMotion,
};
use slam_ekf::{EkfConfig, EkfSlam};

/// A filter with `n` landmarks on a circle, all correlated through the pose, and the
/// step that re-observes landmark 0.
fn filter_with(n: usize) -> (EkfSlam, Step) {
    let sensor = RangeBearing::new(0.3, 0.03).unwrap();
    let mut ekf = EkfSlam::new(
        Box::new(VelocityMotion::new(0.5, 0.2).unwrap()),
        Box::new(sensor),
        Box::new(KnownIds),
        slam_core::Start {
            covariance: Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.1, 0.01)),
            ..slam_core::Start::at(Pose2::identity())
        },
        EkfConfig {
            reserve_landmarks: n,
            ..EkfConfig::default()
        },
    )
    .unwrap();
    let landmark = |j: usize| {
        let a = j as f64 * 0.7;
        Point2::new((5.0 + j as f64 * 0.01) * a.cos(), (5.0 + j as f64 * 0.01) * a.sin())
    };
    let observations = (0..n)
        .map(|j| Observation {
            z: sensor.predict(&Pose2::identity(), &landmark(j)).unwrap(),
            id: Some(LandmarkId(j)),
        })
        .collect();
    ekf.step(&Step {
        time: 0.0,
        control: None,
        observations,
    })
    .unwrap();
    // One motion step correlates the pose with everything (and fills the cross terms).
    ekf.step(&Step {
        time: 0.1,
        control: Some(Control::Velocity {
            v: 1.0,
            omega: 0.1,
            dt: 0.1,
        }),
        observations: Vec::new(),
    })
    .unwrap();
    let reobserve = Step {
        time: 0.1,
        control: None,
        observations: vec![Observation {
            z: sensor.predict(&ekf.pose(), &landmark(0)).unwrap() + Vector2::new(0.05, 0.001),
            id: Some(LandmarkId(0)),
        }],
    };
    (ekf, reobserve)
}

fn bench_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("ekf");
    group.sample_size(10);
    for n in [100usize, 1000, 3000] {
        let (mut ekf, step) = filter_with(n);
        group.bench_with_input(BenchmarkId::new("update", n), &n, |b, _| {
            b.iter(|| ekf.step(black_box(&step)).unwrap())
        });
        drop(ekf);
        let dim = 3 + 2 * n;
        let mut matrix: Vec<f64> = (0..dim * dim).map(|i| (i % 97) as f64).collect();
        group.bench_with_input(BenchmarkId::new("bandwidth", n), &n, |b, _| {
            b.iter(|| {
                let s = black_box(0.999_999);
                for v in matrix.iter_mut() {
                    *v *= s;
                }
            })
        });
    }
    group.finish();
}

fn bench_loop(c: &mut Criterion) {
    let mut sim = common::loop_world(7, 500);
    common::strip_ids(&mut sim.log);
    c.bench_function("ekf/loop_500_steps_mahalanobis", |b| {
        b.iter(|| {
            let mut ekf = EkfSlam::for_log(&sim.log, Box::new(Mahalanobis::default()), EkfConfig::default()).unwrap();
            for s in &sim.log.steps {
                ekf.step(s).unwrap();
            }
            black_box(ekf.landmark_count())
        })
    });
}

criterion_group!(benches, bench_update, bench_loop);
criterion_main!(benches);
