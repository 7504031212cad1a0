//! `slam optimize FILE [--solver gn|lm] [--init file|odometry|chordal] [--robust KERNEL:W]
//! [--out OUT.g2o] [--json]`: batch graph SLAM on a g2o file.

use std::path::PathBuf;
use std::time::Instant;

use slam::graph::io::g2o;
use slam::graph::{GaussNewton, LevenbergMarquardt, OptimizerParams, RobustKernel, init};

/// Arguments of `slam optimize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The g2o file (VERTEX_SE2, VERTEX_XY, EDGE_SE2, EDGE_SE2_XY, FIX).
    pub file: PathBuf,
    /// Gauss-Newton (`gn`) or Levenberg-Marquardt (`lm`).
    #[arg(long, default_value = "lm", value_parser = ["gn", "lm"])]
    pub solver: String,
    /// Initial guess: the file's vertices, composed odometry, or chordal (LAGO-style).
    #[arg(long, default_value = "file", value_parser = ["file", "odometry", "chordal"])]
    pub init: String,
    /// Robust kernel on every factor: huber:K, cauchy:C, gm:C or dcs:PHI.
    #[arg(long, value_name = "KERNEL:WIDTH")]
    pub robust: Option<String>,
    /// Iteration cap.
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Write the optimized graph here (g2o).
    #[arg(long, value_name = "OUT.g2o")]
    pub out: Option<PathBuf>,
    /// End with one JSON object on the last line.
    #[arg(long)]
    pub json: bool,
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    let kernel = args
        .robust
        .as_deref()
        .map(RobustKernel::parse)
        .transpose()
        .map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let mut file = g2o::read(&args.file).map_err(|e| e.to_string())?;
    let load_seconds = t0.elapsed().as_secs_f64();
    for w in &file.warnings {
        eprintln!("warning: {w}");
    }
    if kernel.is_some() {
        for f in file.graph.factors_mut() {
            *f = f.with_robust(kernel);
        }
    }
    let t1 = Instant::now();
    let initial = match args.init.as_str() {
        "odometry" => init::odometry_initialization(&file.graph, &file.values),
        "chordal" => init::chordal_initialization(&file.graph, &file.values),
        _ => Ok(file.values.clone()),
    }
    .map_err(|e| e.to_string())?;
    let init_seconds = t1.elapsed().as_secs_f64();
    let initial_chi2 = file.graph.chi2(&initial).map_err(|e| e.to_string())?;
    let params = OptimizerParams {
        max_iterations: args.max_iterations,
        ..OptimizerParams::default()
    };
    let result = if args.solver == "gn" {
        GaussNewton::new(params).optimize(&file.graph, initial)
    } else {
        LevenbergMarquardt::new(params).optimize(&file.graph, initial)
    }
    .map_err(|e| e.to_string())?;
    let final_chi2 = file.graph.chi2(&result.values).map_err(|e| e.to_string())?;

    println!("gauge: {}", result.gauge);
    println!(
        "{:>4} {:>18} {:>10} {:>10} {:>4} {:>9}",
        "iter", "cost", "lambda", "|dx|", "rej", "time[s]"
    );
    for r in &result.log {
        println!(
            "{:>4} {:>18.9e} {:>10.3e} {:>10.3e} {:>4} {:>9.4}",
            r.iteration, r.cost, r.lambda, r.step_norm, r.rejected, r.seconds
        );
    }
    let vertices = file.values.len();
    let edges = file.graph.len();
    println!(
        "{}: {vertices} vertices, {edges} edges; chi2 {initial_chi2:.9e} -> {final_chi2:.9e} in {} iterations, {:.4} s ({}{})",
        args.file.display(),
        result.iterations,
        result.solve_seconds,
        if result.converged {
            "converged: "
        } else {
            "not converged: "
        },
        result.termination
    );
    if let Some(out) = &args.out {
        g2o::write(out, &file.graph, &result.values).map_err(|e| e.to_string())?;
        println!("wrote {}", out.display());
    }
    if args.json {
        let json = serde_json::json!({
            "peer": "slam",
            "file": args.file.display().to_string(),
            "vertices": vertices,
            "edges": edges,
            "solver": args.solver,
            "init": args.init,
            "robust": args.robust,
            "initial_chi2": initial_chi2,
            "final_chi2": final_chi2,
            "initial_cost": result.initial_cost,
            "final_cost": result.final_cost,
            "initial_error": 0.5 * initial_chi2,
            "final_error": 0.5 * final_chi2,
            "iterations": result.iterations,
            "max_iterations": args.max_iterations,
            "converged": result.converged,
            "status": result.termination,
            "gauge": result.gauge.to_string(),
            "load_s": load_seconds,
            "init_seconds": init_seconds,
            "solve_seconds": result.solve_seconds,
            "solve_s": result.solve_seconds,
            "warnings": file.warnings,
        });
        println!("{json}");
    }
    Ok(())
}
