//! `slam optimize FILE [--format auto|g2o|toro|isam] [--repair-information refuse|nearest-spd]
//! [--solver gn|lm] [--init file|odometry|chordal] [--robust gnc|gnc-tls|huber[:K]|cauchy[:C]|gm[:C]|dcs[:PHI]]
//! [--robust-factors loop-closures|all] [--out OUT.g2o] [--out-tum OUT.tum] [--marginals OUT.txt]
//! [--plot FILE.svg|FILE.png] [--json]`: batch
//! graph SLAM on a 2-D or 3-D pose graph or landmark graph.

use crate::cli::failure::Failure;
use slam::graph::Optimizer;
use std::path::PathBuf;
use std::time::Instant;

use slam::graph::io::{self, Format, g2o};
use slam::graph::{
    GaussNewton, GncParams, GraduatedNonConvexity, Graph, InformationRepair, IterationRecord, LevenbergMarquardt,
    OptimizationResult, OptimizerParams, RobustKernel, Robustify, Surrogate, Termination, Values, init, marginals,
};

/// What `--robust` asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Robust {
    /// Graduated non-convexity with this surrogate.
    Gnc(Surrogate),
    /// An IRLS kernel.
    Kernel(RobustKernel),
}

impl Robust {
    fn parse(spec: &str) -> Result<Self, String> {
        match spec.to_ascii_lowercase().as_str() {
            "gnc" | "gnc-gm" => Ok(Self::Gnc(Surrogate::GemanMcClure)),
            "gnc-tls" => Ok(Self::Gnc(Surrogate::TruncatedLeastSquares)),
            _ => RobustKernel::parse(spec)
                .map(Self::Kernel)
                .map_err(|e| format!("{e} (or gnc, gnc-tls)")),
        }
    }
}

/// Arguments of `slam optimize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The graph file: g2o 2-D (VERTEX_SE2, VERTEX_XY, EDGE_SE2, EDGE_SE2_XY, FIX) or 3-D
    /// (VERTEX_SE3:QUAT, VERTEX_TRACKXYZ, EDGE_SE3:QUAT, EDGE_SE3_TRACKXYZ), TORO or iSAM.
    pub file: PathBuf,
    /// The file format; `auto` detects it from the record tags.
    #[arg(long, default_value = "auto", value_parser = ["auto", "g2o", "toro", "isam"])]
    pub format: String,
    /// Information matrices that are not positive definite: `refuse` them (an error with
    /// the edge's line and smallest eigenvalue) or replace each by the `nearest-spd` matrix.
    #[arg(long, default_value = "refuse", value_parser = ["refuse", "nearest-spd"])]
    pub repair_information: String,
    /// Gauss-Newton (`gn`) or Levenberg-Marquardt (`lm`).
    #[arg(long, default_value = "lm", value_parser = ["gn", "lm"])]
    pub solver: String,
    /// Initial guess: the file's vertices, composed odometry, or chordal (LAGO-style).
    #[arg(long, default_value = "file", value_parser = ["file", "odometry", "chordal"])]
    pub init: String,
    /// Outlier robustness: `gnc` (graduated non-convexity, Geman-McClure surrogate),
    /// `gnc-tls` (truncated least squares surrogate), or an IRLS kernel `huber[:K]`,
    /// `cauchy[:C]`, `gm[:C]`, `dcs[:PHI]` (default widths 1.345, 2.3849, 1, 1 on the
    /// whitened error).
    #[arg(long, value_name = "gnc|gnc-tls|KERNEL[:WIDTH]")]
    pub robust: Option<String>,
    /// Which factors `--robust` applies to: only loop closures (between factors of
    /// non-consecutive poses; odometry is kept as is) or every factor.
    #[arg(long, default_value = "loop-closures", value_parser = ["loop-closures", "all"])]
    pub robust_factors: String,
    /// Iteration cap, of GNC's outer steps and of each of its solves too; 0 evaluates the
    /// start (and writes it with --out) without optimizing.
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction (GTSAM's
    /// default is 1e-5).
    #[arg(long, default_value_t = OptimizerParams::default().relative_tolerance)]
    pub relative_tolerance: f64,
    /// Threads for linearization and for the sparse factorization of landmark graphs (0 or
    /// 1: one; the pose-graph factorizations, 2-D and 3-D, are sequential).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Once the steps are in the quadratic regime, first try the last factor (a chord step,
    /// kept only when its gain ratio is within 5%; `slam_graph::optimizer`): fewer
    /// factorizations, the same chi2, a less converged state along weakly curved directions.
    #[arg(long)]
    pub reuse_factor: bool,
    /// Write the optimized graph here (g2o).
    #[arg(long, value_name = "OUT.g2o")]
    pub out: Option<PathBuf>,
    /// Write the optimized poses here as a TUM trajectory (`id x y z qx qy qz qw`, for evo).
    #[arg(long, value_name = "OUT.tum")]
    pub out_tum: Option<PathBuf>,
    /// Write every free variable's marginal covariance at the optimum here (`KIND ID DIM`
    /// and the upper triangle of its tangent covariance, one line each).
    #[arg(long, value_name = "OUT.txt")]
    pub marginals: Option<PathBuf>,
    /// With `--robust gnc` or `gnc-tls`: write the factors GNC rejected here, one line each
    /// (`LINE FROM TO WEIGHT`: the factor's line in the input, its variables, its final
    /// GNC weight).
    #[arg(long, value_name = "OUT.txt")]
    pub rejected: Option<PathBuf>,
    /// Plot the graph before and after (x-y), with its loop closures and, with GNC, the
    /// factors it rejected in red: SVG, or PNG when FILE ends in `.png`.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
    /// Exit with status 0 when the optimizer stops before convergence (its iteration cap,
    /// the damping limit, GNC's outer cap) instead of 3. The outputs are written either way.
    #[arg(long)]
    pub allow_unconverged: bool,
    /// End with one JSON object on the last line.
    #[arg(long)]
    pub json: bool,
}

/// Run the command: [`Failure::NotConverged`] after the outputs are written when the
/// optimizer stopped before convergence and `--allow-unconverged` is not given.
pub fn execute(args: &Args) -> Result<(), Failure> {
    let robust = args.robust.as_deref().map(Robust::parse).transpose()?;
    let scope = if args.robust_factors == "all" {
        Robustify::All
    } else {
        Robustify::LoopClosures
    };
    let t0 = Instant::now();
    if args.rejected.is_some() && !matches!(robust, Some(Robust::Gnc(_))) {
        return Err(Failure::Error(
            "--rejected lists the factors GNC rejects: it needs --robust gnc or gnc-tls".into(),
        ));
    }
    for out in args
        .out
        .iter()
        .chain(&args.out_tum)
        .chain(&args.marginals)
        .chain(&args.rejected)
        .chain(&args.plot)
    {
        crate::cli::input::refuse_overwrite(out, &args.file)?;
    }
    let format = match args.format.as_str() {
        "auto" => None,
        f => Some(f.parse::<Format>().map_err(|e| e.to_string())?),
    };
    let repair = if args.repair_information == "nearest-spd" {
        InformationRepair::NearestSpd
    } else {
        InformationRepair::Refuse
    };
    let (format, mut file) =
        io::read_any(&args.file, format, g2o::ReadOptions { repair }).map_err(|e| e.to_string())?;
    let load_seconds = t0.elapsed().as_secs_f64();
    // With --json, stdout holds only the JSON object; the report goes to stderr.
    let show = |line: String| {
        if args.json {
            eprintln!("{line}");
        } else {
            println!("{line}");
        }
    };
    // The report around the result; `--quiet` keeps only the summary line.
    let say = |line: String| {
        if !crate::cli::progress::quiet() {
            show(line);
        }
    };
    for w in &file.warnings {
        eprintln!("warning: {w}");
    }
    if file.repaired > 0 {
        say(format!(
            "repaired {} information matri(ces) that were not positive definite (nearest SPD)",
            file.repaired
        ));
    }
    if let Some(Robust::Kernel(kernel)) = robust {
        for f in file.graph.factors_mut() {
            if scope.applies_to(f) {
                f.set_robust(Some(kernel));
            }
        }
    }
    if robust.is_some() {
        let n = file.graph.factors().iter().filter(|f| scope.applies_to(f)).count();
        say(format!(
            "robust: {} on {n} factor(s) ({})",
            args.robust.as_deref().unwrap_or(""),
            args.robust_factors
        ));
        if n == 0 {
            eprintln!("warning: --robust applies to no factor; --robust-factors all robustifies every factor");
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
    if args.relative_tolerance.is_nan() || args.relative_tolerance < 0.0 {
        return Err(format!("--relative-tolerance {} must be >= 0", args.relative_tolerance).into());
    }
    let params = OptimizerParams {
        max_iterations: args.max_iterations,
        relative_tolerance: args.relative_tolerance,
        threads: args.threads,
        reuse_factor: args.reuse_factor,
        ..OptimizerParams::default()
    };
    let before = args.plot.as_ref().map(|_| initial.clone());
    let (result, outliers) = solve(args, robust, scope, params, &file.graph, initial)?;
    let final_chi2 = file.graph.chi2(&result.values).map_err(|e| e.to_string())?;

    say(format!("gauge: {}", result.gauge));
    say(format!(
        "{:>4} {:>18} {:>10} {:>10} {:>4} {:>6} {:>9}",
        "iter", "cost", "lambda", "|dx|", "rej", "factor", "time[s]"
    ));
    for r in &result.log {
        say(format!(
            "{:>4} {:>18.9e} {:>10.3e} {:>10.3e} {:>4} {:>6} {:>9.4}",
            r.iteration,
            r.cost,
            r.lambda,
            r.step_norm,
            r.rejected,
            if r.reused_factor { "kept" } else { "new" },
            r.seconds
        ));
    }
    let vertices = file.values.len();
    let edges = file.graph.len();
    show(format!(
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
    ));
    if let Some(report) = &outliers {
        say(format!("gnc: {}", report.summary));
    }
    if let Some(out) = &args.out {
        g2o::write(out, &file.graph, &result.values).map_err(|e| e.to_string())?;
        say(format!("wrote {}", out.display()));
    }
    if let Some(out) = &args.out_tum {
        io::tum::write(out, &result.values).map_err(|e| e.to_string())?;
        say(format!("wrote {}", out.display()));
    }
    if let Some(out) = &args.marginals {
        let m = marginals(&file.graph, &result.values).map_err(|e| e.to_string())?;
        io::covariances::write(out, &m).map_err(|e| e.to_string())?;
        say(format!(
            "wrote {} ({} marginal covariances)",
            out.display(),
            m.iter().count()
        ));
    }
    if let (Some(out), Some(report)) = (&args.rejected, &outliers) {
        let mut text = String::from("# line from to weight: the factors GNC rejected (weight < 0.5)\n");
        for &(index, weight) in &report.rejected {
            let keys = file.graph.factors()[index].keys();
            let names: Vec<String> = keys.iter().map(|k| k.to_string().replace(' ', ":")).collect();
            let line = file.factor_lines.get(index).copied().unwrap_or(0);
            text.push_str(&format!("{line} {} {weight:.6e}\n", names.join(" ")));
        }
        slam::core::persist::write_file(out, text.as_bytes()).map_err(|e| format!("{}: {e}", out.display()))?;
        say(format!(
            "wrote {} ({} rejected factors)",
            out.display(),
            report.rejected.len()
        ));
    }
    if let (Some(out), Some(before)) = (&args.plot, &before) {
        let rejected: Vec<usize> = outliers
            .iter()
            .flat_map(|r| r.rejected.iter().map(|(i, _)| *i))
            .collect();
        let name = args
            .file
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let title = format!("{name}: chi2 {initial_chi2:.4e} -> {final_chi2:.4e}");
        let plot = crate::cli::graph_plot::optimization_plot(&title, &file.graph, before, &result.values, &rejected);
        crate::cli::graph_plot::write(out, &plot)?;
        say(format!("wrote {}", out.display()));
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
            "robust_factors": args.robust_factors,
            "gnc_outliers": outliers.as_ref().map(|r| r.rejected.len()),
            "initial_chi2": initial_chi2,
            "final_chi2": final_chi2,
            "initial_cost": result.initial_cost,
            "final_cost": result.final_cost,
            "initial_error": 0.5 * initial_chi2,
            "final_error": 0.5 * final_chi2,
            "iterations": result.iterations,
            "reused_factor_iterations": result.log.iter().filter(|r| r.reused_factor).count(),
            "max_iterations": args.max_iterations,
            "converged": result.converged,
            "status": result.termination.to_string(),
            "format": format!("{format:?}").to_lowercase(),
            "repaired_information": file.repaired,
            "gauge": result.gauge.to_string(),
            "load_s": load_seconds,
            "init_seconds": init_seconds,
            "solve_seconds": result.solve_seconds,
            "solve_s": result.solve_seconds,
            "warnings": file.warnings,
        });
        println!("{json}");
    }
    // `--max-iterations 0` asks for no iteration (the chi2 of the start, or the start
    // itself with --init): nothing was meant to converge.
    if result.converged || args.allow_unconverged || args.max_iterations == 0 {
        return Ok(());
    }
    Err(Failure::NotConverged(format!(
        "{} after {} iterations (--max-iterations {})",
        result.termination, result.iterations, args.max_iterations
    )))
}

/// What GNC rejected: each factor (graph index) with its final weight, and a summary line.
struct GncReport {
    rejected: Vec<(usize, f64)>,
    summary: String,
}

/// Solve with the chosen optimizer; for GNC also what it rejected. GNC always uses Levenberg-Marquardt inside.
fn solve(
    args: &Args,
    robust: Option<Robust>,
    robustify: Robustify,
    params: OptimizerParams,
    graph: &Graph,
    initial: Values,
) -> Result<(OptimizationResult, Option<GncReport>), String> {
    match robust {
        Some(Robust::Gnc(surrogate)) => {
            // --max-iterations caps every loop: the outer steps, and the iterations of each.
            let gnc = GraduatedNonConvexity::new(GncParams::capped(surrogate, robustify, params));
            let result = gnc.optimize(graph, initial).map_err(|e| e.to_string())?;
            let candidates = result.robustified.iter().filter(|r| **r).count();
            let rejected: Vec<(usize, f64)> = result.outliers().into_iter().map(|i| (i, result.weights[i])).collect();
            let summary = format!(
                "{} of {candidates} robustified factors classified outliers (weight < 0.5); {} outer steps, final mu {:.4e}, {:.4} s ({})",
                rejected.len(),
                result.outer_iterations,
                result.mu,
                result.solve_seconds,
                result.termination
            );
            let mut optimization = result.optimization;
            if !result.converged && optimization.converged {
                optimization.converged = false;
                optimization.termination = Termination::IterationCap;
            }
            Ok((optimization, Some(GncReport { rejected, summary })))
        }
        _ => {
            let spinner = crate::cli::progress::iterations();
            let mut observer = |r: &IterationRecord| {
                spinner.set_message(format!(
                    "{} iteration {}: cost {:.9e}, lambda {:.2e}",
                    args.solver, r.iteration, r.cost, r.lambda
                ));
                spinner.tick();
            };
            let result = if args.solver == "gn" {
                GaussNewton::new(params).optimize_observed(graph, initial, &mut observer)
            } else {
                LevenbergMarquardt::new(params).optimize_observed(graph, initial, &mut observer)
            };
            spinner.finish_and_clear();
            result.map(|r| (r, None)).map_err(|e| e.to_string())
        }
    }
}
