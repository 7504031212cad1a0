//! `slam simulate --scenario NAME --seed N --out LOG.json`: write a simulated log.

use std::path::PathBuf;

use slam::sim::Scenario;
use slam::sim::datasets::write_log_json;

/// Arguments of `slam simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario: classroom, loop, clutter, city[:LANDMARKS].
    #[arg(long, value_name = "NAME")]
    pub scenario: String,
    /// Seed; the same seed gives the same log byte for byte.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file: the log interchange format (JSON, `format_version` 1; schema in
    /// docs/log.schema.json), which `slam run --log` reads.
    #[arg(long, value_name = "LOG.json")]
    pub out: PathBuf,
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    let scenario: Scenario = args.scenario.parse().map_err(|e| format!("{e}"))?;
    let log = scenario.generate(args.seed).map_err(|e| e.to_string())?;
    write_log_json(&args.out, &log).map_err(|e| e.to_string())?;
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    let landmarks = log.truth.as_ref().map_or(0, |t| t.landmarks.len());
    println!(
        "{}: {} steps, {observations} observations, {landmarks} landmarks -> {}",
        log.metadata.source,
        log.steps.len(),
        args.out.display()
    );
    Ok(())
}
