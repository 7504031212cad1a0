//! `slam replay FILE [--relinearize-threshold T] [--relinearize-skip K] [--wildfire-threshold W]
//! [--json] [--step-times CSV]`: feed a 2-D or 3-D pose graph to the incremental smoother pose
//! by pose and report the update times and the final chi2 (`slam_graph::incremental::replay`).

use std::path::PathBuf;

use slam::graph::IncrementalParams;
use slam::graph::incremental::replay;
use slam::graph::io::{self, g2o};

/// Arguments of `slam replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The pose graph: g2o 2-D or 3-D, TORO or iSAM (format detected from the records).
    pub file: PathBuf,
    /// Relinearize a variable when a component of its step exceeds this (GTSAM's
    /// `relinearizeThreshold`).
    #[arg(long, default_value_t = IncrementalParams::default().relinearize_threshold)]
    pub relinearize_threshold: f64,
    /// Look for variables to relinearize every this many updates (`relinearizeSkip`).
    #[arg(long, default_value_t = IncrementalParams::default().relinearize_skip)]
    pub relinearize_skip: usize,
    /// Back-substitution skips subtrees whose separator moved less than this.
    #[arg(long, default_value_t = IncrementalParams::default().wildfire_threshold)]
    pub wildfire_threshold: f64,
    /// Print one JSON object (the peer's keys) instead of the report.
    #[arg(long)]
    pub json: bool,
    /// Also write every update's time to this CSV file, one row per update in order:
    /// `step,seconds,factors,relinearized,reeliminated,back_substituted` (the factors it
    /// added, the variables it relinearized and re-eliminated, the cliques it
    /// back-substituted), to see where a replay's time goes.
    #[arg(long, value_name = "CSV")]
    pub step_times: Option<PathBuf>,
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    let (_, file) = io::read_any(&args.file, None, g2o::ReadOptions::default()).map_err(|e| e.to_string())?;
    for w in &file.warnings {
        eprintln!("warning: {w}");
    }
    let params = IncrementalParams {
        relinearize_threshold: args.relinearize_threshold,
        relinearize_skip: args.relinearize_skip,
        wildfire_threshold: args.wildfire_threshold,
    };
    let report = replay(&file, params).map_err(|e| format!("{}: {e}", args.file.display()))?;
    let (total, max, p99) = (
        report.total_seconds(),
        report.max_step_seconds(),
        report.step_quantile(0.99),
    );
    if let Some(path) = &args.step_times {
        let mut csv = String::from("step,seconds,factors,relinearized,reeliminated,back_substituted\n");
        for (k, (s, u)) in report.step_seconds.iter().zip(&report.step_updates).enumerate() {
            csv += &format!(
                "{k},{s:e},{},{},{},{}\n",
                u.factors_added, u.relinearized, u.reeliminated, u.back_substituted
            );
        }
        slam::core::persist::write_file(path, csv.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if args.json {
        let json = serde_json::json!({
            "peer": "slam-incremental",
            "file": args.file.display().to_string(),
            "steps": report.steps,
            "total_s": total,
            "max_step_s": max,
            "p99_step_s": p99,
            "chi2": report.chi2,
            "growth_last_first_tenth": report.growth(),
            "odometry_growth_last_first_tenth": report.odometry_growth(),
            "reeliminated": report.reeliminated,
            "relinearized": report.relinearized,
            "params": params,
        });
        println!("{json}");
    } else {
        println!(
            "{}: {} updates in {total:.3} s (max {:.2} ms, p99 {:.2} ms); chi2 {:.9e}; per-step time last/first tenth {:.2} \
             ({:.2} over the odometry-only updates); {} variables re-eliminated, {} relinearized",
            args.file.display(),
            report.steps,
            max * 1e3,
            p99 * 1e3,
            report.chi2,
            report.growth(),
            report.odometry_growth(),
            report.reeliminated,
            report.relinearized
        );
    }
    Ok(())
}
