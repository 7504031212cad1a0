//! Load and solve times on the public 2-D and 3-D pose graphs (`cargo bench -p slam-graph`),
//! and the incremental smoother's pose-by-pose replay of the 2-D ones.
//! Files that are absent are skipped with a message.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use slam_graph::Optimizer;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use slam_core::datasets::dataset_path;
use slam_graph::incremental::replay;
use slam_graph::io::g2o;
use slam_graph::{IncrementalParams, LevenbergMarquardt, OptimizerParams};

fn bench_file(c: &mut Criterion, name: &str, file: &str, replayed: bool) {
    let path = match dataset_path(file) {
        Ok(p) => p,
        Err(reason) => {
            println!("skipping {name}: {reason}");
            return;
        }
    };
    let mut group = c.benchmark_group(name);
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    group.bench_function("load", |b| b.iter(|| g2o::read(&path).unwrap()));
    let f = g2o::read(&path).unwrap();
    let lm = LevenbergMarquardt::new(OptimizerParams::default());
    group.bench_function("solve_lm", |b| {
        b.iter(|| {
            let r = lm.optimize(&f.graph, f.values.clone()).unwrap();
            assert!(r.converged);
            r
        })
    });
    if replayed {
        group.bench_function("replay_incremental", |b| {
            b.iter(|| replay(&f, IncrementalParams::default()).unwrap())
        });
    }
    group.finish();
}

fn graphs(c: &mut Criterion) {
    bench_file(c, "M3500", "pose_graph_2d/M3500.g2o", true);
    bench_file(c, "intel", "pose_graph_2d/intel.g2o", true);
    bench_file(c, "ais2klinik", "pose_graph_2d/ais2klinik.g2o", false);
    bench_file(c, "sphere2500", "pose_graph_3d/sphere2500.g2o", false);
}

criterion_group!(benches, graphs);
criterion_main!(benches);
