//! The MRCLAM cameras' range and bearing errors and the robots' command lag, measured against
//! the ground truth, and what the EKF does with robot 2's fits (issue 23's diagnosis).
//!
//! - **Residuals.** Every measurement with a barcode is compared with the range and bearing
//!   of its subject's surveyed position seen from the robot's ground-truth pose at its step
//!   (reference row `k` and step `k` share the time `0.02 k`). Misread barcodes make the
//!   residuals heavy-tailed, so the spread is the robust scale `1.4826 MAD` (the median
//!   absolute deviation, scaled to a Gaussian's standard deviation; Rousseeuw & Croux,
//!   *Alternatives to the median absolute deviation*, JASA 88(424), 1993), printed with the
//!   share of residuals beyond four of it.
//! - **Measurement lag.** A measurement stamped `tau` late is compared with a heading turned
//!   `omega tau` too far, so its bearing residual is `omega tau` plus noise: `tau` is the
//!   least-squares slope of the bearing residual on the true turn rate (residuals within 0.3
//!   rad), and the spread is printed per band of turn rate.
//! - **Command lag.** The odometry is the commanded velocity; the lag is the shift, in steps,
//!   that maximizes the correlation of the commanded turn rate with the true one (the ground
//!   truth's heading change over 0.4 s, centred).
//! - **Heading drift.** Over consecutive 2 s windows, the true heading change minus the
//!   integrated commanded turn rate, its RMS per band of angle turned (`sum |omega| dt`), with
//!   the commands as recorded and delayed by the command lag; and the loader's motion-noise
//!   fit from it, `var = sigma_omega^2 dt T + turn_variance * turned` (the variance of
//!   `VelocityMotion` summed over a window of length `T`): the intercept from the windows
//!   that do not turn, the slope by weighted least squares over the others.
//! - **EKF.** `slam run --backend ekf` with the ids known and withheld (`mahalanobis`,
//!   `jcbb`), on the log as loaded, with the camera noise set to robot 2's robust fit, and
//!   with the commands delayed by robot 2's command lag and the motion noise fitted again on
//!   robot 2 after the delay. Robot 2 is the robot the motion noise is fitted on.
//!
//! `cargo run --release --example utias_sensor_noise` (reads the dataset folder of
//! [`slam::datasets::data_dir`]; about a minute).

use slam::assoc::Strategy;
use slam::core::{
    BoxError, Control, Log, MeasurementModelKind, MotionModelKind, RangeBearing, VelocityMotion, angle::wrap_angle,
};
use slam::sim::datasets::{UTIAS_DT, UTIAS_ROBOTS, load_utias, utias_robot_folder};
use slam::sim::{LandmarkMatching, evaluate_with, withhold_ids};

/// The robot the fits are taken from (the motion noise's robot).
const FIT_ROBOT: usize = 2;
/// Half the window of the true turn rate, steps (0.2 s).
const RATE_HALF_WINDOW: usize = 10;
/// The command lags tried, steps.
const MAX_COMMAND_LAG: usize = 20;
/// Bands of true turn rate for the bearing spread, rad/s (the last is open).
const RATE_BANDS: [f64; 5] = [0.0, 0.1, 0.2, 0.3, 0.4];
/// Window of the heading drift, steps (2 s).
const DRIFT_WINDOW: usize = 100;
/// Bands of the angle turned in a window, rad (the first is "not turning", the last is open).
const TURN_BANDS: [f64; 4] = [0.0, 0.05, 0.3, 0.6];
/// Windows whose heading drift exceeds this are left out (a gap in the ground truth).
const MAX_DRIFT: f64 = 0.5;

/// Median, robust scale and the share of `r` beyond four of it.
fn spread(r: &[f64]) -> (f64, f64, f64) {
    let median_of = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let median = median_of(r.to_vec());
    let sigma = 1.4826 * median_of(r.iter().map(|x| (x - median).abs()).collect());
    let tail = r.iter().filter(|x| (*x - median).abs() > 4.0 * sigma).count() as f64 / r.len() as f64;
    (median, sigma, tail)
}

/// The true turn rate at row `k` (centred over [`RATE_HALF_WINDOW`] rows each side).
fn true_rate(log: &Log, k: usize) -> Option<f64> {
    let p = &log.truth.as_ref()?.poses;
    let (a, b) = (p.get(k.checked_sub(RATE_HALF_WINDOW)?)?, p.get(k + RATE_HALF_WINDOW)?);
    Some(wrap_angle(b.heading? - a.heading?) / (b.time - a.time))
}

/// One identified measurement: range and bearing residuals and the true turn rate.
struct Residual {
    range: f64,
    bearing: f64,
    rate: Option<f64>,
}

fn residuals(log: &Log) -> Result<Vec<Residual>, BoxError> {
    let truth = log.truth.as_ref().ok_or("the log has no ground truth")?;
    let mut out = Vec::new();
    for (k, (step, reference)) in log.steps.iter().zip(&truth.poses).enumerate() {
        let Some(heading) = reference.heading else { continue };
        for o in &step.observations {
            let Some(landmark) = o.id.and_then(|id| truth.landmarks.iter().find(|l| l.id == id)) else {
                continue;
            };
            let d = landmark.position - reference.position;
            out.push(Residual {
                range: o.z.x - d.norm(),
                bearing: wrap_angle(o.z.y - (d.y.atan2(d.x) - heading)),
                rate: true_rate(log, k),
            });
        }
    }
    Ok(out)
}

/// Least-squares slope of the bearing residual on the turn rate, seconds.
fn measurement_lag(r: &[Residual]) -> f64 {
    let (xy, xx) = r
        .iter()
        .filter(|e| e.bearing.abs() < 0.3)
        .filter_map(|e| e.rate.map(|w| (w * e.bearing, w * w)))
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    xy / xx
}

/// The shift (steps) of the commands that best correlates them with the true turn rate.
fn command_lag(log: &Log) -> usize {
    let correlation = |lag: usize| {
        let (mut xy, mut xx, mut yy) = (0.0, 0.0, 0.0);
        for (k, step) in log.steps.iter().enumerate() {
            let (Some(Control::Velocity { omega, .. }), Some(rate)) = (step.control, true_rate(log, k + lag)) else {
                continue;
            };
            xy += omega * rate;
            xx += omega * omega;
            yy += rate * rate;
        }
        xy / (xx * yy).sqrt()
    };
    (0..=MAX_COMMAND_LAG)
        .max_by(|&a, &b| correlation(a).total_cmp(&correlation(b)))
        .unwrap_or(0)
}

/// Heading drift per band of [`TURN_BANDS`]: `(RMS, mean angle turned, windows)`, with the
/// commands taken `lag` steps earlier.
fn heading_drift(log: &Log, lag: usize) -> Vec<(f64, f64, usize)> {
    let Some(truth) = log.truth.as_ref() else {
        return Vec::new();
    };
    let p = &truth.poses;
    let mut bands = vec![(0.0, 0.0, 0usize); TURN_BANDS.len()];
    let n = log.steps.len().min(p.len());
    for k in (lag + 1..n.saturating_sub(DRIFT_WINDOW)).step_by(DRIFT_WINDOW) {
        let (Some(h0), Some(h1)) = (p[k].heading, p[k + DRIFT_WINDOW].heading) else {
            continue;
        };
        let (mut turn, mut turned) = (0.0, 0.0);
        for step in &log.steps[k + 1 - lag..=k + DRIFT_WINDOW - lag] {
            if let Some(Control::Velocity { omega, dt, .. }) = step.control {
                turn += omega * dt;
                turned += omega.abs() * dt;
            }
        }
        let drift = wrap_angle(wrap_angle(h1 - h0) - turn);
        if drift.abs() > MAX_DRIFT {
            continue;
        }
        let band = TURN_BANDS.iter().rposition(|&low| turned >= low).unwrap_or(0);
        bands[band].0 += drift * drift;
        bands[band].1 += turned;
        bands[band].2 += 1;
    }
    bands
        .into_iter()
        .map(|(sq, turned, n)| ((sq / n as f64).sqrt(), turned / n as f64, n))
        .collect()
}

/// `(sigma_omega, turn_variance)` from [`heading_drift`]'s bands (module documentation).
fn motion_fit(bands: &[(f64, f64, usize)]) -> (f64, f64) {
    let still = bands[0].0 * bands[0].0;
    let (num, den) = bands[1..].iter().fold((0.0, 0.0), |(num, den), &(rms, turned, n)| {
        (
            num + n as f64 * turned * (rms * rms - still),
            den + n as f64 * turned * turned,
        )
    });
    let window = DRIFT_WINDOW as f64 * UTIAS_DT;
    ((still / (UTIAS_DT * window)).sqrt(), num / den)
}

/// `log` with the camera noise `(sigma_range, sigma_bearing)`.
fn with_noise(log: &Log, (sigma_range, sigma_bearing): (f64, f64)) -> Result<Log, BoxError> {
    let mut out = log.clone();
    out.measurement = MeasurementModelKind::RangeBearing(RangeBearing::new(sigma_range, sigma_bearing)?);
    Ok(out)
}

/// `log` with every command applied `lag` steps later (the first `lag` steps stand still).
fn delayed(log: &Log, lag: usize) -> Log {
    let mut out = log.clone();
    for (k, step) in out.steps.iter_mut().enumerate() {
        step.control = match k.checked_sub(lag) {
            Some(source) => log.steps[source].control,
            None => step.control.map(|c| match c {
                Control::Velocity { dt, .. } => Control::Velocity { v: 0.0, omega: 0.0, dt },
                other => other,
            }),
        };
    }
    out
}

/// One EKF run as `slam run` scores it.
fn ekf_run(log: &Log, strategy: Strategy) -> Result<String, BoxError> {
    let unknown = !strategy.uses_ids();
    let input = if unknown { withhold_ids(log).0 } else { log.clone() };
    let mut ekf = slam::ekf::EkfSlam::for_log(&input, strategy.build(0), Default::default())?;
    let estimate = slam::core::run_log(&mut ekf, &input)?;
    let e = evaluate_with(log, &estimate, LandmarkMatching::for_run(unknown));
    let nan = f64::NAN;
    Ok(format!(
        "{:.3} m, {} lm, map {:.3} m",
        e.ate_rmse.unwrap_or(nan),
        e.landmarks,
        e.landmark_rmse.unwrap_or(nan)
    ))
}

fn main() -> Result<(), BoxError> {
    let logs = (1..=UTIAS_ROBOTS)
        .map(|robot| Ok(load_utias(&slam::datasets::dataset_path(&utias_robot_folder(robot))?)?))
        .collect::<Result<Vec<Log>, BoxError>>()?;
    let bands: Vec<String> = RATE_BANDS.iter().map(|w| format!("{w:.1}")).collect();
    println!(
        "| robot | measurements | range: median, robust sigma, beyond 4 sigma | bearing: the same | measurement lag | bearing robust sigma at |omega| from {} rad/s | command lag |",
        bands.join(" / ")
    );
    println!("|---|---:|---|---|---:|---|---:|");
    let mut fit = None;
    for (i, log) in logs.iter().enumerate() {
        let r = residuals(log)?;
        let (range, bearing): (Vec<f64>, Vec<f64>) = r.iter().map(|e| (e.range, e.bearing)).unzip();
        let ((rm, rs, rt), (bm, bs, bt)) = (spread(&range), spread(&bearing));
        let by_band: Vec<String> = RATE_BANDS
            .iter()
            .enumerate()
            .map(|(b, &low)| {
                let high = RATE_BANDS.get(b + 1).copied().unwrap_or(f64::INFINITY);
                let band: Vec<f64> = r
                    .iter()
                    .filter(|e| e.rate.is_some_and(|w| (low..high).contains(&w.abs())))
                    .map(|e| e.bearing)
                    .collect();
                if band.is_empty() {
                    "-".into()
                } else {
                    format!("{:.4}", spread(&band).1)
                }
            })
            .collect();
        let lag = command_lag(log);
        println!(
            "| {} | {} | {rm:+.3} m, {rs:.3} m, {:.1}% | {bm:+.4} rad, {bs:.4} rad, {:.1}% | {:.0} ms | {} | {lag} ({:.0} ms) |",
            i + 1,
            r.len(),
            100.0 * rt,
            100.0 * bt,
            1000.0 * measurement_lag(&r),
            by_band.join(" / "),
            1000.0 * UTIAS_DT * lag as f64
        );
        if i + 1 == FIT_ROBOT {
            fit = Some(((rs, bs), lag));
        }
    }
    let ((noise, command), MeasurementModelKind::RangeBearing(assumed)) =
        (fit.ok_or("no fitting robot")?, &logs[0].measurement)
    else {
        return Err("the UTIAS loader's sensor is not range-bearing".into());
    };
    let bands: Vec<String> = TURN_BANDS.iter().map(|w| format!("{w:.2}")).collect();
    println!();
    println!(
        "| robot | heading drift over 2 s, RMS at turned from {} rad: as recorded | commands {command} steps later | fit as recorded | fit {command} steps later |",
        bands.join(" / ")
    );
    println!("|---|---|---|---|---|");
    let mut refit = None;
    for (i, log) in logs.iter().enumerate() {
        let (now, later) = (heading_drift(log, 0), heading_drift(log, command));
        let cell = |b: &[(f64, f64, usize)]| {
            b.iter()
                .map(|(rms, ..)| format!("{rms:.3}"))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let ((s0, t0), (s1, t1)) = (motion_fit(&now), motion_fit(&later));
        println!(
            "| {} | {} | {} | {s0:.3} rad/s, {t0:.4} rad | {s1:.3} rad/s, {t1:.4} rad |",
            i + 1,
            cell(&now),
            cell(&later)
        );
        if i + 1 == FIT_ROBOT {
            refit = Some((s1, t1));
        }
    }
    let (sigma_omega, turn_variance) = refit.ok_or("no fitting robot")?;
    println!();
    println!(
        "| robot | association | as loaded ({:.3} m, {:.3} rad) | robot {FIT_ROBOT}'s camera noise ({:.3} m, {:.4} rad) | commands {command} steps later, motion noise ({sigma_omega:.3} rad/s, {turn_variance:.4} rad) |",
        assumed.sigma_range, assumed.sigma_bearing, noise.0, noise.1
    );
    println!("|---|---|---|---|---|");
    for (i, log) in logs.iter().enumerate() {
        let fitted = with_noise(log, noise)?;
        let mut later = delayed(log, command);
        let MotionModelKind::Velocity(motion) = &log.motion else {
            return Err("the UTIAS loader's motion model is not velocity".into());
        };
        later.motion = MotionModelKind::Velocity(VelocityMotion::with_turn_variance(
            motion.sigma_v,
            sigma_omega,
            turn_variance,
        )?);
        for strategy in [Strategy::Known, Strategy::Mahalanobis, Strategy::Jcbb] {
            println!(
                "| {} | {strategy} | {} | {} | {} |",
                i + 1,
                ekf_run(log, strategy)?,
                ekf_run(&fitted, strategy)?,
                ekf_run(&later, strategy)?
            );
        }
    }
    Ok(())
}
