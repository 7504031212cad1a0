//! Is miscalibrated odometry why unknown association fails on UTIAS MRCLAM? An upper bound:
//! scale every robot's odometry by gains fitted on its own ground truth (an oracle no
//! filter has), and run the EKF with the ids known and withheld, before and after.
//!
//! The gains are the least-squares fits, over consecutive 1 s windows, of the ground-truth
//! forward displacement (along the window's mean heading) and heading change to the
//! integrated odometry `sum v dt` and `sum omega dt`: the constant-gain odometry error that
//! self-calibrating filters estimate online (Martinelli, Tomatis & Siegwart,
//! *Simultaneous localization and odometry self calibration for mobile robot*, Autonomous
//! Robots 22(1), 2007). If even the true gains leave unknown association failing, adding
//! them to the filter's state cannot fix it.
//!
//! `cargo run --release --example utias_odometry_scale` (reads the dataset folder of
//! [`slam::datasets::data_dir`]; about 12 s). Prints one row per robot and association: ATE (m),
//! landmarks in the map (15 true), landmark RMSE (m), mean pose NEES, as `slam run
//! --backend ekf --dataset utias:robotN --assoc A` scores them.

use slam::assoc::Strategy;
use slam::core::{BoxError, Control, Log, angle::wrap_angle};
use slam::sim::datasets::{UTIAS_ROBOTS, load_utias, utias_robot_folder};
use slam::sim::{LandmarkMatching, evaluate_with, withhold_ids};

/// Ground-truth steps per fitting window (1 s at 50 Hz).
const WINDOW: usize = 50;

/// The odometry gains `(k_v, k_omega)` of `log`, fitted on its ground truth (module docs).
fn fitted_gains(log: &Log) -> Option<(f64, f64)> {
    let truth = &log.truth.as_ref()?.poses;
    let (mut v_cross, mut v_sq, mut w_cross, mut w_sq) = (0.0, 0.0, 0.0, 0.0);
    // Reference row k and step k share the time 0.02 k; step k carries the odometry from
    // row k - 1 to row k.
    for k in (0..log.steps.len().min(truth.len()).saturating_sub(WINDOW)).step_by(WINDOW) {
        let (a, b) = (&truth[k], &truth[k + WINDOW]);
        let (Some(ha), Some(hb)) = (a.heading, b.heading) else {
            continue;
        };
        let turn = wrap_angle(hb - ha);
        let mid = ha + turn / 2.0;
        let d = b.position - a.position;
        let forward = d.x * mid.cos() + d.y * mid.sin();
        let (mut distance, mut rotation) = (0.0, 0.0);
        for step in &log.steps[k + 1..=k + WINDOW] {
            if let Some(Control::Velocity { v, omega, dt }) = step.control {
                distance += v * dt;
                rotation += omega * dt;
            }
        }
        v_cross += forward * distance;
        v_sq += distance * distance;
        w_cross += turn * rotation;
        w_sq += rotation * rotation;
    }
    (v_sq > 0.0 && w_sq > 0.0).then(|| (v_cross / v_sq, w_cross / w_sq))
}

/// `log` with every velocity control scaled by the gains.
fn scaled(log: &Log, (k_v, k_omega): (f64, f64)) -> Log {
    let mut out = log.clone();
    for step in &mut out.steps {
        if let Some(Control::Velocity { v, omega, .. }) = &mut step.control {
            *v *= k_v;
            *omega *= k_omega;
        }
    }
    out
}

/// One EKF run as `slam run` scores it: `(ATE, landmarks, landmark RMSE, NEES)`.
fn ekf_run(log: &Log, strategy: Strategy) -> Result<(f64, usize, f64, f64), BoxError> {
    let unknown = strategy != Strategy::Known;
    let input = if unknown { withhold_ids(log).0 } else { log.clone() };
    let mut ekf = slam::ekf::EkfSlam::for_log(&input, strategy.build(0), Default::default())?;
    let estimate = slam::core::run_log(&mut ekf, &input)?;
    let e = evaluate_with(log, &estimate, LandmarkMatching::for_run(unknown));
    let nan = f64::NAN;
    Ok((
        e.ate_rmse.unwrap_or(nan),
        e.landmarks,
        e.landmark_rmse.unwrap_or(nan),
        e.nees_mean.unwrap_or(nan),
    ))
}

fn main() -> Result<(), BoxError> {
    println!("| robot | gains k_v, k_omega | association | odometry as recorded | odometry scaled by the gains |");
    println!("|---|---|---|---|---|");
    for robot in 1..=UTIAS_ROBOTS {
        let dir = slam::datasets::dataset_path(&utias_robot_folder(robot))?;
        let log = load_utias(&dir)?;
        let gains = fitted_gains(&log).ok_or("the log has no ground-truth headings to fit")?;
        let calibrated = scaled(&log, gains);
        for strategy in [Strategy::Known, Strategy::Mahalanobis, Strategy::Jcbb] {
            let cell = |(ate, landmarks, map, nees): (f64, usize, f64, f64)| {
                format!("{ate:.3} m, {landmarks} lm, map {map:.3} m, NEES {nees:.1}")
            };
            println!(
                "| {robot} | {:.3}, {:.3} | {strategy} | {} | {} |",
                gains.0,
                gains.1,
                cell(ekf_run(&log, strategy)?),
                cell(ekf_run(&calibrated, strategy)?)
            );
        }
    }
    Ok(())
}
