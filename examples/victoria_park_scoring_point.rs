//! Where on the vehicle Victoria Park's GPS fixes are: the sweep behind the README's
//! paragraph "Victoria Park's GPS is at the laser".
//!
//! `cargo run --release --example victoria_park_scoring_point`
//!
//! Runs the EKF (`mahalanobis`, the README's row) once over Victoria Park raw, then scores its
//! path against the GPS fixes with the reference point of the vehicle frame
//! ([`slam::core::GroundTruth::reference_point`]) on a grid of lever arms, at zero clock
//! offset, and at the laser mount and the rear axle over a range of clock offsets (the GPS
//! times shifted). Prints the aligned position RMSE at the laser mount, at the rear axle,
//! the best lever arm of the grid, and the best clock offset at each of the two points. Skips,
//! saying why, without the data folder.

use slam::core::{GroundTruth, Log};
use slam::sim::datasets::DatasetKind;
use slam::sim::datasets::victoria_park::GPS_ANTENNA;
use slam::sim::evaluate;

/// The lever-arm grid, metres: x from the rear axle forward, y to the left.
const LEVER_X: (f64, f64, f64) = (0.0, 5.0, 0.25);
const LEVER_Y: (f64, f64, f64) = (-1.0, 1.5, 0.25);
/// Clock offsets tried at the rear axle, seconds.
const OFFSETS: (f64, f64, f64) = (-2.0, 2.0, 0.25);

fn grid((from, to, step): (f64, f64, f64)) -> impl Iterator<Item = f64> {
    let n = ((to - from) / step).round() as usize;
    (0..=n).map(move |i| from + step * i as f64)
}

/// `log` with the reference at `point` of the vehicle frame and its times shifted by `offset`.
fn scored_at(log: &Log, point: (f64, f64), offset: f64) -> Log {
    let mut moved = log.clone();
    if let Some(truth) = moved.truth.as_mut() {
        *truth = GroundTruth {
            reference_point: [point.0, point.1].into(),
            poses: truth
                .poses
                .iter()
                .map(|p| slam::core::ReferencePose {
                    time: p.time + offset,
                    ..*p
                })
                .collect(),
            ..truth.clone()
        };
    }
    moved
}

fn main() -> Result<(), slam::core::BoxError> {
    let kind = DatasetKind::VictoriaPark;
    let dir = match slam::core::datasets::dataset_path(kind.default_folder()) {
        Ok(dir) => dir,
        Err(reason) => {
            println!("skipping: {reason}");
            return Ok(());
        }
    };
    let log = kind.load(&dir)?;
    let mut ekf = slam::ekf::EkfSlam::for_log(&log, slam::assoc::by_name("mahalanobis", 0)?, Default::default())?;
    let estimate = slam::core::run_log(&mut ekf, &log)?;
    let ate = |point: (f64, f64), offset: f64| {
        evaluate(&scored_at(&log, point, offset), &estimate)
            .ate_rmse
            .unwrap_or(f64::NAN)
    };
    println!("laser mount {GPS_ANTENNA:?}: {:.2} m", ate(GPS_ANTENNA, 0.0));
    println!("rear axle (0, 0): {:.2} m", ate((0.0, 0.0), 0.0));
    let mut best = ((0.0, 0.0), f64::INFINITY);
    for x in grid(LEVER_X) {
        for y in grid(LEVER_Y) {
            let e = ate((x, y), 0.0);
            if e < best.1 {
                best = ((x, y), e);
            }
        }
    }
    let (bx, by) = best.0;
    println!(
        "best lever arm of the grid: ({bx:.2}, {by:.2}), {:.2} m, {:.2} m from the laser mount",
        best.1,
        (bx - GPS_ANTENNA.0).hypot(by - GPS_ANTENNA.1)
    );
    for (name, point) in [("laser mount", GPS_ANTENNA), ("rear axle", (0.0, 0.0))] {
        let mut best = (0.0, f64::INFINITY);
        for offset in grid(OFFSETS) {
            let e = ate(point, offset);
            if e < best.1 {
                best = (offset, e);
            }
        }
        println!(
            "{name}, best clock offset (GPS times shifted): {:+.2} s, {:.2} m",
            best.0, best.1
        );
    }
    Ok(())
}
