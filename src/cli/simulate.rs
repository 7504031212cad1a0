//! `slam simulate --scenario NAME --seed N (--out LOG.json | --tables DIR)`: write a simulated
//! log, as JSON or as the tables `slam run --odometry ... --observations ...` reads.

use std::path::PathBuf;

use slam::sim::Scenario;
use slam::sim::datasets::{write_csv_pair, write_log_json};

/// Arguments of `slam simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario: classroom, loop, clutter, city[:LANDMARKS].
    #[arg(long, value_name = "NAME", value_parser = crate::cli::input::scenario_name)]
    pub scenario: String,
    /// Seed; the same seed gives the same log byte for byte.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file: the log interchange format (JSON, `format_version` 1; schema in
    /// docs/log.schema.json), which `slam run --log` reads.
    #[arg(long, value_name = "LOG.json", required_unless_present = "tables")]
    pub out: Option<PathBuf>,
    /// Also (or instead) write the log as tables into DIR: odometry.csv, observations.csv,
    /// reference.csv and landmarks.csv, and print the `slam run` flags that read them.
    #[arg(long, value_name = "DIR")]
    pub tables: Option<PathBuf>,
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    let scenario: Scenario = args.scenario.parse().map_err(|e| format!("{e}"))?;
    let log = scenario.generate(args.seed).map_err(|e| e.to_string())?;
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    let landmarks = log.truth.as_ref().map_or(0, |t| t.landmarks.len());
    let counts = format!(
        "{}: {} steps, {observations} observations, {landmarks} landmarks",
        log.metadata.source,
        log.steps.len()
    );
    if let Some(out) = &args.out {
        write_log_json(out, &log).map_err(|e| e.to_string())?;
        if !crate::cli::progress::quiet() {
            println!("{counts} -> {}", out.display());
        }
    }
    if let Some(dir) = &args.tables {
        let (motion, sensor) = write_csv_pair(&log, dir).map_err(|e| e.to_string())?;
        let d = dir.display();
        if crate::cli::progress::quiet() {
            return Ok(());
        }
        println!(
            "{counts} -> {d}/{{odometry,observations,reference,landmarks}}.csv\nread them with: \
             slam run --odometry {d}/odometry.csv --observations {d}/observations.csv --motion {motion} \
             --sensor {sensor} --reference {d}/reference.csv --landmarks {d}/landmarks.csv --initial-pose {},{},{}",
            log.initial_pose.x, log.initial_pose.y, log.initial_pose.theta
        );
    }
    Ok(())
}
