//! Criterion benchmarks of the slam-core hot paths: pose composition and model
//! linearization (called per particle per step by FastSLAM and per update by the EKF).

use criterion::{Criterion, criterion_group, criterion_main};
use slam::core::{Control, MeasurementModel, MotionModel, Point2, Pose2, RangeBearing, VelocityMotion};
use std::hint::black_box;

fn bench_models(c: &mut Criterion) {
    let a = Pose2::new(1.0, 2.0, 0.3);
    let b = Pose2::new(-0.5, 0.2, 1.1);
    c.bench_function("pose2 compose with jacobians", |bench| {
        bench.iter(|| black_box(black_box(a).compose_with_jacobians(black_box(&b))))
    });
    let Ok(vel) = VelocityMotion::new(0.5, 0.1) else { return };
    let u = Control::Velocity {
        v: 1.0,
        omega: 0.1,
        dt: 0.1,
    };
    c.bench_function("velocity model linearize", |bench| {
        bench.iter(|| black_box(vel.linearize(black_box(&a), black_box(&u))))
    });
    let Ok(rb) = RangeBearing::new(0.3, 0.03) else { return };
    let l = Point2::new(10.0, -2.0);
    c.bench_function("range-bearing linearize", |bench| {
        bench.iter(|| black_box(rb.linearize(black_box(&a), black_box(&l))))
    });
}

criterion_group!(benches, bench_models);
criterion_main!(benches);
