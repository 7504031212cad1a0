//! `slam outliers IN.g2o (--fraction F | --count K) [--seed N] [--max-translation T]
//! --out OUT.g2o [--indices IDX.txt]`: add random outlier loop closures to a g2o graph.

use std::path::PathBuf;

use slam::graph::io::g2o;
use slam::graph::{OutlierCount, OutlierParams, inject_outliers};

/// Arguments of `slam outliers`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The input g2o file.
    pub file: PathBuf,
    /// Outliers as a fraction of the file's loop closures (0.3: 30%).
    #[arg(long, conflicts_with = "count", required_unless_present = "count", value_parser = crate::cli::ranges::outlier_fraction)]
    pub fraction: Option<f64>,
    /// Exactly this many outliers.
    #[arg(long, value_parser = crate::cli::ranges::outlier_count)]
    pub count: Option<usize>,
    /// Seed (ChaCha8); the same seed gives the same file.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The measured translation of an outlier is uniform in [-T, T]^2 (m).
    #[arg(long, default_value_t = 10.0, value_name = "T", value_parser = crate::cli::ranges::translation)]
    pub max_translation: f64,
    /// Output g2o file: the input's vertices and edges, then the outlier edges.
    #[arg(long, value_name = "OUT.g2o")]
    pub out: PathBuf,
    /// Also write the 0-based edge indices of the outliers here, one per line.
    #[arg(long, value_name = "IDX.txt")]
    pub indices: Option<PathBuf>,
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    let count = match (args.fraction, args.count) {
        (_, Some(k)) => OutlierCount::Count(k),
        (Some(f), None) => OutlierCount::FractionOfLoopClosures(f),
        (None, None) => return Err("give --fraction or --count".into()),
    };
    let file = g2o::read(&args.file).map_err(|e| e.to_string())?;
    for w in &file.warnings {
        eprintln!("warning: {w}");
    }
    let injected = inject_outliers(
        &file.graph,
        &OutlierParams {
            count,
            max_translation: args.max_translation,
            seed: args.seed,
        },
    )
    .map_err(|e| e.to_string())?;
    g2o::write(&args.out, &injected.graph, &file.values).map_err(|e| e.to_string())?;
    let range = match (injected.outliers.first(), injected.outliers.last()) {
        (Some(a), Some(b)) => format!("edge indices {a}..={b} (0-based, file order)"),
        _ => "none".into(),
    };
    println!(
        "{}: {} edges, {} loop closures; added {} outlier loop closures (seed {}): {range} -> {}",
        args.file.display(),
        file.graph.len(),
        injected.loop_closures,
        injected.outliers.len(),
        args.seed,
        args.out.display()
    );
    if let Some(path) = &args.indices {
        let text: String = injected.outliers.iter().map(|i| format!("{i}\n")).collect();
        slam::core::persist::write_file(path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
