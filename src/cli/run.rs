//! `slam run --backend NAME (--scenario NAME | --dataset KIND[:PATH]) [--seed N] [--out DIR]
//! [--solve-every K | --incremental] [--report FILE.html] [--decisions FILE] [--json]`: run a back end over a log, print its
//! metrics, optionally write the estimate (JSON, CSV), the TUM trajectories and an SVG plot.
//!
//! With an association strategy other than `known`, the observations' ids are withheld
//! from the back end ([`slam::sim::withhold_ids`]), the map is scored by position
//! ([`LandmarkMatching::Assigned`]), and `--decisions` judges every decision against the
//! withheld ids ([`slam::sim::DecisionLog`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use slam::core::{DynOnlineSlam, Estimate, Log};
use slam::sim::export::{csv, json, svg, tum};
use slam::sim::{DecisionLog, Evaluation, LandmarkMatching, evaluate_with, withhold_ids};

use crate::backends::{self, BackendOptions};
use crate::cli::input::Input;

/// Arguments of `slam run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Back end: odometry (dead reckoning, the baseline), ekf, fastslam1, fastslam2, graph,
    /// ekf-graph (graph SLAM on the EKF's associations).
    #[arg(long, default_value = "odometry", value_parser = clap::builder::PossibleValuesParser::new(backends::BACKENDS))]
    pub backend: String,
    /// Data association: known, known-gated (ids, with misreads beyond a 99.99% chi-square
    /// gate rejected), nn, mahalanobis, gnn, jcbb, ml, ml-sampled. Default: known ids when
    /// every observation of the log has one; otherwise ml for fastslam1/fastslam2 and jcbb
    /// for the other back ends.
    #[arg(long, value_name = "STRATEGY", value_parser = clap::builder::PossibleValuesParser::new(slam::assoc::STRATEGIES))]
    pub assoc: Option<String>,
    /// Particles of the FastSLAM back ends. More hold rarer association hypotheses until later
    /// sightings judge them: on UTIAS MRCLAM with the ids withheld, robot 1 comes within 1.5x of
    /// its known-id run at 1000, not at 100 (README, "Robot 1 needs more particles, not another model").
    #[arg(long, default_value_t = backends::DEFAULT_PARTICLES, value_parser = crate::cli::ranges::particles)]
    pub particles: usize,
    /// FastSLAM: resample when the effective sample size falls below this fraction of the
    /// particles, 0 to 1 (default: 0.5 for fastslam1, 0.1 for fastslam2).
    #[arg(long, value_name = "FRACTION", value_parser = crate::cli::ranges::fraction)]
    pub resample_threshold: Option<f64>,
    /// Graph back end: batch re-solves of the whole graph every K steps (and after each loop
    /// closure) instead of the default: incremental smoothing with an unknown association,
    /// one solve at the end with known ids.
    #[arg(long, value_name = "K", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub solve_every: Option<usize>,
    /// Graph back end: incremental smoothing (iSAM2 on a Bayes tree), the estimate updated
    /// at every step, also with known ids (the default with an unknown association).
    #[arg(long)]
    pub incremental: bool,
    /// Negative evidence of FastSLAM and of the EKF with --hypotheses (Montemerlo 2003, section 3.5): a landmark within RANGE
    /// metres (MIN..MAX for a sensor that sees nothing closer than MIN) and HALF_ANGLE
    /// radians of the sensor's axis that a step with observations does
    /// not see loses one count (it starts at 1 and gains one per sighting), and leaves the
    /// particle's (or hypothesis's) map below REMOVE_BELOW. With DETECTION (a probability P_D
    /// strictly between 0 and 1), each particle's or hypothesis's weight is also multiplied by
    /// P_D for every landmark in view it observed and by 1 - P_D for every one it did not
    /// (the multi-target measurement model). Off by default.
    #[arg(long, value_name = "RANGE,HALF_ANGLE,REMOVE_BELOW[,DETECTION]", value_parser = crate::cli::ranges::existence)]
    pub existence: Option<slam::fastslam::ExistenceModel>,
    /// New-landmark likelihood p0: an observation whose likelihood under every landmark of
    /// the map is below it starts a landmark (`--assoc ml`, `ml-sampled`), and a FastSLAM
    /// particle's weight takes the factor p0 for each landmark it starts. Default 1e-3, chosen
    /// on the simulated `loop`; on UTIAS MRCLAM, 1e-4 was chosen on robot 2 (README, "FastSLAM
    /// 2.0 with sampled association and negative evidence"). The EKF with --hypotheses weighs
    /// each observation it pairs with no landmark by p0. Other back ends take it only with
    /// `ml` or `ml-sampled`.
    #[arg(long, value_name = "P0", value_parser = crate::cli::ranges::p0)]
    pub p0: Option<slam::assoc::NewLandmarkLikelihood>,
    /// FastSLAM with an unknown association: after each step, fuse a landmark the step
    /// paired or started with the nearest other landmark of its particle whose predicted
    /// measurement is within squared Mahalanobis D2 of its own (the covariance of the
    /// difference of two measurements; a chi-square value, 2 degrees of freedom): copies of
    /// one landmark that the sensor cannot tell apart become one. Off by default; on UTIAS
    /// MRCLAM, 4 was chosen on robot 2 (README, "FastSLAM 2.0 with sampled association and
    /// negative evidence").
    #[arg(long, value_name = "D2", value_parser = crate::cli::ranges::merge_gate)]
    pub merge: Option<f64>,
    /// EKF: keep up to K association hypotheses, each a whole filter, branching at every
    /// scan on the single-observation alternatives inside the 99% gate and weighted by how
    /// well each explains the observations (multiple hypothesis tracking; Reid 1979, Cox &
    /// Leonard 1994); the estimate is the heaviest's. A run costs about K times the single
    /// filter's. Not saved by --save-state.
    #[arg(long, value_name = "K", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=10_000))]
    pub hypotheses: Option<usize>,
    /// The log to process.
    #[command(flatten)]
    pub input: Input,
    /// Folder for estimate.json, estimate.csv, landmarks.csv, estimate.tum, reference.tum
    /// (when the log has a reference path), plot.svg and errors.svg with their PNG
    /// renderings, errors.csv and metrics.json.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the run as one self-contained HTML page: the plot with a time slider that
    /// moves the robot and its covariance ellipse along the path, the metrics table and the
    /// error over time.
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<PathBuf>,
    /// With an unknown association: write every decision, judged against the withheld
    /// ids, to FILE (CSV), and print the verdicts over time and per true id.
    #[arg(long, value_name = "FILE")]
    pub decisions: Option<PathBuf>,
    /// Save the back end's whole state to FILE every `--save-every` steps and after the
    /// last one (atomically: an interrupted save leaves the previous file), for `--resume`.
    /// Back ends ekf, fastslam1, fastslam2 and graph.
    #[arg(long, value_name = "FILE")]
    pub save_state: Option<PathBuf>,
    /// With --save-state: the steps between two saves.
    #[arg(long, value_name = "K", default_value_t = DEFAULT_SAVE_EVERY, requires = "save_state",
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub save_every: usize,
    /// Continue the run a `--save-state` FILE was saved from, at the step after it, with the
    /// same --backend, input and --assoc: the result is bit-identical to the uninterrupted run.
    /// A file that is not a state file, is of another back end or version, is truncated or is
    /// past the end of the log is refused with the reason. With an unknown association, the
    /// decision counts printed cover the resumed steps only.
    #[arg(long, value_name = "FILE", conflicts_with = "decisions")]
    pub resume: Option<PathBuf>,
    /// Print one JSON object with the metrics as the last line.
    #[arg(long)]
    pub json: bool,
}

/// Steps between two saves of `--save-state` unless `--save-every` says otherwise.
pub const DEFAULT_SAVE_EVERY: usize = 1000;

/// Time windows of the printed decision table.
const DECISION_WINDOWS: usize = 5;

/// What one run produced.
struct Outcome {
    estimate: Estimate,
    metrics: Evaluation,
    /// With an unknown association: the decisions against the withheld ids.
    decisions: Option<DecisionLog>,
    seconds: f64,
}

/// Build the back end and run it over `log`: with an unknown association on a log without
/// ids withheld, every decision is recorded against the ids.
fn run(args: &Args, log: &Log) -> Result<Outcome, String> {
    let options = BackendOptions {
        assoc: Some(assoc_of(args, log)),
        seed: args.input.seed,
        particles: args.particles,
        resample_threshold: args.resample_threshold,
        solve_every: args.solve_every,
        incremental: args.incremental,
        existence: args.existence,
        p0: args.p0,
        merge: args.merge,
        hypotheses: args.hypotheses,
    };
    let strategy = options.strategy()?;
    let unknown = !strategy.uses_ids();
    let (input, withheld) = if unknown {
        let (input, ids) = withhold_ids(log);
        (std::borrow::Cow::Owned(input), Some(ids))
    } else {
        (std::borrow::Cow::Borrowed(log), None)
    };
    let mut decisions = withheld.as_ref().map(|_| DecisionLog::new());
    let mut record = |i: usize, slam: &dyn DynOnlineSlam| {
        let (Some(ids), Some(log)) = (&withheld, decisions.as_mut()) else {
            return Ok(());
        };
        let Some(d) = slam.dyn_decisions() else { return Ok(()) };
        log.record(i, input.steps[i].time, &ids[i], &d)
            .map_err(|e| e.to_string())
    };
    let show = !args.json;
    let started = Instant::now();
    let (estimate, reports) = if args.save_state.is_some() || args.resume.is_some() {
        let (mut slam, first) = match &args.resume {
            Some(path) => resumed(path, args, &options, input.steps.len())?,
            None => (backends::build_checkpointed(&args.backend, &input, &options)?, 0),
        };
        let last = input.steps.len().saturating_sub(1);
        let estimate = run_steps(slam.as_mut(), &input, first, show, |i, slam| {
            record(i, slam)?;
            match &args.save_state {
                Some(path) if (i + 1) % args.save_every == 0 || i == last => slam
                    .dyn_save_state(path)
                    .map_err(|e| format!("--save-state after {} steps: {e}", i + 1)),
                _ => Ok(()),
            }
        })?;
        (estimate, slam.dyn_decisions().is_some())
    } else {
        let mut slam = backends::build(&args.backend, &input, &options)?;
        let estimate = run_steps(slam.as_mut(), &input, 0, show, |i, slam| record(i, slam))?;
        // A back end whose estimate can rest on other decisions than it reported step by step
        // gives those at the end.
        if let (Some(history), Some(ids)) = (slam.dyn_decision_history(), &withheld) {
            let mut log = DecisionLog::new();
            for (i, d) in history {
                log.record(i, input.steps[i].time, &ids[i], &d)
                    .map_err(|e| e.to_string())?;
            }
            decisions = Some(log);
        }
        (estimate, slam.dyn_decisions().is_some())
    };
    let seconds = started.elapsed().as_secs_f64();
    let matching = LandmarkMatching::for_run(unknown);
    Ok(Outcome {
        metrics: evaluate_with(log, &estimate, matching),
        estimate,
        decisions: decisions.filter(|_| reports),
        seconds,
    })
}

/// The back end of `--resume FILE` and the number of steps it has done: the next step of
/// the log to give it.
fn resumed(
    path: &Path,
    args: &Args,
    options: &BackendOptions,
    steps: usize,
) -> Result<(Box<dyn slam::core::DynCheckpoint>, usize), String> {
    let slam = backends::resume(path, &args.backend, options)?;
    let done = slam.dyn_steps_done();
    match usize::try_from(done) {
        Ok(first) if first <= steps => Ok((slam, first)),
        _ => Err(format!(
            "{}: the state was saved after {done} steps, and the log has only {steps}: it is not a state of a run on this log",
            path.display()
        )),
    }
}

/// The association strategy of the run: `--assoc`, else the log's default for the back end
/// ([`slam::assoc::Strategy::default_for`]).
fn assoc_of(args: &Args, log: &Log) -> String {
    match &args.assoc {
        Some(name) => name.clone(),
        None => backends::default_association(&args.backend, log).name().to_string(),
    }
}

/// What was run, for `metrics.json`: back end, association, parameters, seed, input (with
/// the FNV-1a hash of a file's bytes) and the tool's version.
fn run_description(args: &Args, assoc: &str) -> serde_json::Value {
    let input = &args.input;
    let file = |path: &Option<PathBuf>| {
        path.as_ref().map(|p| {
            let hash = std::fs::read(p)
                .map(|bytes| format!("{:016x}", slam::core::fingerprint::fnv1a64(&bytes)))
                .ok();
            serde_json::json!({ "path": p.display().to_string(), "fnv1a64": hash })
        })
    };
    serde_json::json!({
        "backend": args.backend,
        "assoc": assoc,
        "particles": args.particles,
        "resample_threshold": args.resample_threshold,
        "solve_every": args.solve_every,
        "incremental": args.incremental,
        "existence": args.existence,
        "p0": args.p0.map(|p| p.get()),
        "merge": args.merge,
        "hypotheses": args.hypotheses,
        "seed": input.seed,
        "scenario": input.scenario,
        "dataset": input.dataset,
        "log": file(&input.log),
        "odometry": file(&input.odometry),
        "observations": file(&input.observations),
        "reference": file(&input.reference),
        "landmarks": file(&input.landmarks),
        "motion": input.motion,
        "sensor": input.sensor,
        "until": input.until,
        "version": env!("CARGO_PKG_VERSION"),
    })
}

/// Run the command.
pub fn execute(args: &Args) -> Result<(), String> {
    for output in args.report.iter().chain(&args.decisions).chain(&args.save_state) {
        args.input.refuse_overwrite(output)?;
    }
    let log = args.input.load()?;
    let Outcome {
        estimate,
        metrics,
        decisions,
        seconds,
    } = run(args, &log)?;
    let summary = decisions.as_ref().map(|d| d.summary(DECISION_WINDOWS));
    let report = summary_json(&log, &metrics, seconds, summary.as_ref())?;
    if let Some(dir) = &args.out {
        write_outputs(dir, &log, &estimate)?;
        let err = |e: slam::sim::SimError| e.to_string();
        let errors = slam::sim::evaluation::errors_over_time(&log, &estimate);
        csv::write_errors_csv(&dir.join("errors.csv"), &errors).map_err(err)?;
        let title = format!("{} on {}: error over time", estimate.backend, log.metadata.name);
        let plot = slam::sim::export::error_plot::error_plot(&title, &errors, 900.0).map_err(err)?;
        write_plot(dir, "errors", &plot)?;
        let mut record: serde_json::Value = serde_json::from_str(&report).map_err(|e| e.to_string())?;
        if let Some(object) = record.as_object_mut() {
            object.insert("run".into(), run_description(args, &assoc_of(args, &log)));
        }
        let text = serde_json::to_string_pretty(&record).map_err(|e| e.to_string())?;
        slam::core::persist::write_file(&dir.join("metrics.json"), text.as_bytes())
            .map_err(|e| format!("{}: {e}", dir.join("metrics.json").display()))?;
    }
    if let Some(path) = &args.report {
        write_report(path, &log, &estimate, &metrics)?;
    }
    if let Some(path) = &args.decisions {
        let log = decisions.as_ref().ok_or_else(|| {
            format!(
                "--decisions: back end `{}` does not report its decisions, or the association is known ids",
                args.backend
            )
        })?;
        log.write_csv(path).map_err(|e| e.to_string())?;
    }
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{} on {} ({} steps, {seconds:.3} s)",
            args.backend,
            log.metadata.name,
            log.steps.len()
        );
        println!("{metrics}");
        if let (Some(path), Some(summary)) = (&args.decisions, &summary) {
            println!(
                "\ndecisions against the withheld ids (all of them in {}):\n{summary}",
                path.display()
            );
        }
        if let Some(dir) = args.out.as_ref().filter(|_| !crate::cli::progress::quiet()) {
            println!(
                "wrote {}/{{estimate.json,estimate.csv,landmarks.csv,estimate.tum,plot.svg,plot.png,errors.csv,errors.svg,errors.png,metrics.json}}",
                dir.display()
            );
        }
    }
    Ok(())
}

/// Step through the log, with a progress bar on a terminal.
pub(crate) fn run_with_progress(slam: &mut dyn DynOnlineSlam, log: &Log, show: bool) -> Result<Estimate, String> {
    run_steps(slam, log, 0, show, |_, _| Ok(()))
}

/// [`run_with_progress`] from step `first` on, calling `after(i, slam)` after step `i`.
fn run_steps<S: DynOnlineSlam + ?Sized>(
    slam: &mut S,
    log: &Log,
    first: usize,
    show: bool,
    mut after: impl FnMut(usize, &S) -> Result<(), String>,
) -> Result<Estimate, String> {
    let bar = if show {
        crate::cli::progress::steps(log.steps.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let estimate = slam::core::run_log_from(slam, log, first, |i, slam| {
        after(i, slam)?;
        if i % 1024 == 0 {
            bar.set_position(i as u64);
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    Ok(estimate)
}

fn summary_json(
    log: &Log,
    metrics: &Evaluation,
    seconds: f64,
    decisions: Option<&slam::sim::DecisionSummary>,
) -> Result<String, String> {
    let mut value = serde_json::to_value(metrics).map_err(|e| e.to_string())?;
    if let Some(object) = value.as_object_mut() {
        if let Some(d) = decisions {
            object.insert(
                "decisions".into(),
                serde_json::to_value(d.total).map_err(|e| e.to_string())?,
            );
        }
        object.insert("input".into(), log.metadata.name.clone().into());
        object.insert("steps".into(), log.steps.len().into());
        object.insert("seconds".into(), seconds.into());
        object.insert("warnings".into(), log.metadata.warnings.clone().into());
    }
    serde_json::to_string(&value).map_err(|e| e.to_string())
}

pub(crate) fn write_outputs(dir: &Path, log: &Log, estimate: &Estimate) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let err = |e: slam::sim::SimError| e.to_string();
    let file = json::EstimateFile {
        estimate: estimate.clone(),
        input: Some(json::InputRecord::of(log)),
    };
    json::write_json(&dir.join("estimate.json"), &file).map_err(err)?;
    csv::write_poses_csv(&dir.join("estimate.csv"), &estimate.poses).map_err(err)?;
    csv::write_landmarks_csv(&dir.join("landmarks.csv"), &estimate.landmarks).map_err(err)?;
    // The TUM pair is for external scoring (evo): the estimate goes at the point the
    // reference records (the GPS antenna on Victoria Park), as `evaluate` compares it.
    let mut trajectory = tum::estimate_trajectory(estimate);
    if let Some(truth) = log.truth.as_ref().filter(|t| !t.poses.is_empty()) {
        for (_, pose) in &mut trajectory {
            *pose = truth.reference_pose_of(pose, None).0;
        }
        tum::write_tum(&dir.join("reference.tum"), &tum::reference_trajectory(truth)).map_err(err)?;
    }
    tum::write_tum(&dir.join("estimate.tum"), &trajectory).map_err(err)?;
    let (title, shown) = aligned(log, estimate);
    let plot = svg::estimate_plot(&title, log.truth.as_ref(), &shown).to_svg(900.0);
    write_plot(dir, "plot", &plot)
}

/// The estimate as the plots show it, with their title: after its ATE alignment, the frame
/// the headline ATE scores it in (unchanged without a reference).
fn aligned<'a>(log: &Log, estimate: &'a Estimate) -> (String, std::borrow::Cow<'a, Estimate>) {
    match slam::sim::ate_alignment(log, estimate) {
        Some(t) => (
            format!(
                "{} on {} (aligned to the reference as for the ATE)",
                estimate.backend, log.metadata.name
            ),
            std::borrow::Cow::Owned(slam::sim::transformed(estimate, &t)),
        ),
        None => (
            format!("{} on {}", estimate.backend, log.metadata.name),
            std::borrow::Cow::Borrowed(estimate),
        ),
    }
}

/// The run as one self-contained HTML page ([`slam::sim::export::report`]).
fn write_report(path: &Path, log: &Log, estimate: &Estimate, metrics: &Evaluation) -> Result<(), String> {
    let (title, shown) = aligned(log, estimate);
    let plot = svg::estimate_plot(&title, log.truth.as_ref(), &shown);
    let errors = slam::sim::evaluation::errors_over_time(log, estimate);
    let errors_svg =
        slam::sim::export::error_plot::error_plot("error over time", &errors, 900.0).map_err(|e| e.to_string())?;
    let page = slam::sim::export::report::html_report(&title, &plot, &shown, metrics, &errors_svg);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    slam::core::persist::write_file(path, page.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// Write a plot as `DIR/NAME.svg` and its rendering `DIR/NAME.png`.
pub(crate) fn write_plot(dir: &Path, name: &str, svg: &str) -> Result<(), String> {
    let svg_path = dir.join(format!("{name}.svg"));
    slam::core::persist::write_file(&svg_path, svg.as_bytes()).map_err(|e| format!("{}: {e}", svg_path.display()))?;
    slam::sim::export::png::write_png(&dir.join(format!("{name}.png")), svg).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests;
