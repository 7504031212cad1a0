//! `slam` with no arguments: the built-in default job. Simulate the `loop` scenario with a
//! fixed seed, run every back end on it, print one metrics table, and write each back end's
//! estimate, TUM trajectories and plot to `out/<backend>/`, plus `out/overlay.svg`.

use std::path::Path;
use std::time::Instant;

use slam::core::Estimate;
use slam::sim::export::svg;
use slam::sim::{Scenario, evaluate};

use crate::backends::{self, BackendOptions};
use crate::cli::run::{run_with_progress, write_outputs};

/// Seed of the default job's simulation and of every back end's random draws.
pub const DEFAULT_SEED: u64 = 7;

/// Where the default job writes its files.
pub const OUT_DIR: &str = "out";

/// Run the default job.
pub fn execute() -> Result<(), String> {
    let log = Scenario::Loop.generate(DEFAULT_SEED).map_err(|e| e.to_string())?;
    let out = Path::new(OUT_DIR);
    println!(
        "slam {}: the `loop` scenario (seed {DEFAULT_SEED}, {} steps, 8 landmarks, known ids), every back end",
        env!("CARGO_PKG_VERSION"),
        log.steps.len()
    );
    println!("(`slam --help` lists the commands; `slam run --help` runs one back end on a scenario or dataset)");
    println!();
    println!(
        "| {:<10} | {:>11} | {:>16} | {:>9} | {:>9} | {:>14} |",
        "back end", "ATE RMSE m", "landmark RMSE m", "landmarks", "NEES mean", "time"
    );
    println!(
        "|{:-<12}|{:->13}|{:->18}|{:->11}|{:->11}|{:->16}|",
        "", "", "", "", "", ""
    );
    let options = BackendOptions {
        seed: DEFAULT_SEED,
        ..BackendOptions::default()
    };
    let mut estimates: Vec<Estimate> = Vec::new();
    for &name in backends::BACKENDS {
        let mut slam = backends::build(name, &log, &options)?;
        let started = Instant::now();
        let estimate = run_with_progress(slam.as_mut(), &log, false)?;
        let seconds = started.elapsed().as_secs_f64();
        let metrics = evaluate(&log, &estimate);
        write_outputs(&out.join(name), &log, &estimate)?;
        let num = |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |x| format!("{x:.digits$}"));
        let time = if name.ends_with("graph") {
            format!("{:.1} ms total", seconds * 1e3)
        } else {
            format!("{:.1} us/step", seconds / log.steps.len().max(1) as f64 * 1e6)
        };
        println!(
            "| {:<10} | {:>11} | {:>16} | {:>9} | {:>9} | {:>14} |",
            name,
            num(metrics.ate_rmse, 3),
            num(metrics.landmark_rmse, 3),
            estimate.landmarks.len(),
            num(metrics.nees_mean, 2),
            time
        );
        estimates.push(estimate);
    }
    let overlay = out.join("overlay.svg");
    svg::overlay_plot("every back end on loop", log.truth.as_ref(), &estimates)
        .write(&overlay, 900.0)
        .map_err(|e| e.to_string())?;
    println!();
    println!(
        "ATE: aligned (best SE(2) fit) position RMSE against the true path. NEES: mean pose NEES (3 dof) where the back end gives covariances."
    );
    println!(
        "time: wall clock of the back end's one run in this process, first step to estimate, per step (graph back ends: the whole run)."
    );
    println!(
        "wrote {OUT_DIR}/<backend>/{{estimate.json,estimate.csv,landmarks.csv,estimate.tum,reference.tum,plot.svg,plot.png}} and {}",
        overlay.display()
    );
    Ok(())
}
