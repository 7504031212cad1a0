//! `slam eval --estimate EST.json --truth LOG.json [--json]`: metrics of a saved estimate.
//! An estimate written by `slam run --out` records what it was run on
//! ([`slam::sim::export::json::InputRecord`]); scoring it against another log is refused.

use std::path::PathBuf;

use slam::core::Log;
use slam::sim::datasets::read_log_json;
use slam::sim::evaluate;
use slam::sim::export::json::{EstimateFile, read_json};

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
    let file: EstimateFile = read_json(&args.estimate).map_err(|e| e.to_string())?;
    let log: Log = read_log_json(&args.truth).map_err(|e| e.to_string())?;
    if log.truth.is_none() {
        return Err(format!(
            "{}: the log has no reference to evaluate against",
            args.truth.display()
        ));
    }
    match &file.input {
        Some(input) => input
            .check(&log, &args.truth.display().to_string())
            .map_err(|e| format!("{}: {e}", args.estimate.display()))?,
        None => eprintln!(
            "warning: {} does not record the input it was run on (not written by `slam run --out`): it is scored as if it were {}",
            args.estimate.display(),
            args.truth.display()
        ),
    }
    let metrics = evaluate(&log, &file.estimate);
    if args.json {
        println!("{}", serde_json::to_string(&metrics).map_err(|e| e.to_string())?);
    } else {
        println!("{metrics}");
    }
    Ok(())
}
