//! `slam eval --estimate EST.json --truth LOG.json [--json]`: metrics of a saved estimate.

use std::path::PathBuf;

use slam::core::{Estimate, Log};
use slam::sim::datasets::read_log_json;
use slam::sim::evaluate;
use slam::sim::export::json::read_json;

/// Arguments of `slam eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The estimate (JSON, as `slam run --out` writes it).
    #[arg(long, value_name = "EST.json")]
    pub estimate: PathBuf,
    /// The log with the reference (JSON, as `slam simulate` writes it).
    #[arg(long, value_name = "LOG.json")]
    pub truth: PathBuf,
    /// Print the metrics as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    let estimate: Estimate = read_json(&args.estimate).map_err(|e| e.to_string())?;
    let log: Log = read_log_json(&args.truth).map_err(|e| e.to_string())?;
    if log.truth.is_none() {
        return Err(format!(
            "{}: the log has no reference to evaluate against",
            args.truth.display()
        ));
    }
    let metrics = evaluate(&log, &estimate);
    if args.json {
        println!("{}", serde_json::to_string(&metrics).map_err(|e| e.to_string())?);
    } else {
        println!("{metrics}");
    }
    Ok(())
}
