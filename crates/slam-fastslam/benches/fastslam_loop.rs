//! Speed of FastSLAM as a newcomer meets it: every iteration builds a fresh filter and runs
//! the whole 500-step `loop` scenario (8 landmarks, known ids, 100 particles), so the
//! filter's own start (its first allocations, growing its plans) is inside the timing;
//! divide by 500 for the time per step. `cargo bench -p slam-fastslam`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use slam_assoc::KnownIds;
use slam_core::run_log;
use slam_fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};

fn loop_run(c: &mut Criterion) {
    let log = slam_sim::test_support::loop_log(7, None, true).unwrap();
    let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
    let mut group = c.benchmark_group("loop_run_fresh_filter");
    group.sample_size(20);
    for (name, variant) in [("fastslam1", Variant::V1), ("fastslam2", Variant::V2)] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut filter = FastSlam::for_log(&log, known.clone(), FastSlamConfig::new(variant, 100, 7)).unwrap();
                black_box(run_log(&mut filter, &log).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, loop_run);
criterion_main!(benches);
