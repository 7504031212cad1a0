//! Where a command's log comes from: `--scenario NAME [--seed N]`, `--dataset KIND[:PATH]` or
//! `--log FILE` (a log written by `slam simulate`, or any JSON log in that format).

use slam::core::Log;
use slam::sim::datasets::read_log_json;
use slam::sim::{Dataset, Scenario};

/// The log to process, simulated or loaded.
#[derive(Debug, Clone, clap::Args)]
pub struct Input {
    /// Simulate a scenario: classroom, loop, clutter, city[:LANDMARKS].
    #[arg(
        long,
        value_name = "NAME",
        required_unless_present_any = ["dataset", "log"],
        conflicts_with_all = ["dataset", "log"]
    )]
    pub scenario: Option<String>,
    /// Load a dataset: KIND[:PATH], KIND one of victoria-park, victoria-park-isam, utias,
    /// freiburg, city-trees; PATH defaults to the kind's folder under $SLAM_DATA_DIR
    /// (for utias: robot 1 of MRCLAM Dataset 1; utias:robot2 ... utias:robot5 pick another).
    #[arg(long, value_name = "KIND[:PATH]", conflicts_with = "log")]
    pub dataset: Option<String>,
    /// Read a log from a JSON file in the format `slam simulate --out` writes (`slam::core::Log`:
    /// the motion and measurement models with their noise, the start, the steps with their
    /// controls and observations, and optionally the ground truth).
    #[arg(long, value_name = "FILE")]
    pub log: Option<std::path::PathBuf>,
    /// Seed of the simulation (and of any random back end).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep only the steps up to this time, seconds (e.g. the first minute of a dataset).
    #[arg(long, value_name = "SECONDS")]
    pub until: Option<f64>,
}

impl Input {
    /// Simulate or load the log, validated.
    pub fn load(&self) -> Result<Log, String> {
        let mut log = match (&self.scenario, &self.dataset, &self.log) {
            (Some(name), _, _) => name
                .parse::<Scenario>()
                .and_then(|s| s.generate(self.seed))
                .map_err(|e| e.to_string())?,
            (None, Some(spec), _) => spec
                .parse::<Dataset>()
                .and_then(|d| d.load())
                .map_err(|e| e.to_string())?,
            (None, None, Some(path)) => read_log_json(path).map_err(|e| e.to_string())?,
            (None, None, None) => return Err("give --scenario NAME, --dataset KIND[:PATH] or --log FILE".into()),
        };
        for w in &log.metadata.warnings {
            eprintln!("warning: {w}");
        }
        if let Some(until) = self.until {
            log.steps.retain(|s| s.time <= until);
            if let Some(truth) = &mut log.truth {
                truth.poses.retain(|p| p.time <= until);
            }
        }
        log.validate().map_err(|e| format!("{}: {e}", log.metadata.name))?;
        Ok(log)
    }
}
