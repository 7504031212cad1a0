//! The cross-crate consistency checks of `cargo xtask verify`: each compares back ends with
//! each other or with an independent reference, and reports expected against measured.

use slam::graph::Optimizer;
use std::sync::Arc;

use slam::assoc::KnownIds;
use slam::core::{BoxError, DynOnlineSlam, Estimate, Log, OnlineSlam, run_log};
use slam::ekf::{EkfConfig, EkfSlam, Linearization};
use slam::fastslam::{AssociatorFactory, FastSlam, FastSlamConfig, Variant};
use slam::graph::linear::OmegaXi2d;
use slam::graph::online::{GraphSlam, GraphSlamConfig};
use slam::graph::{LevenbergMarquardt, OptimizerParams};
use slam::sim::metrics::{consistency, pose_nees};
use slam::sim::{Scenario, evaluate};
use statrs::distribution::{ContinuousCDF, StudentsT};

mod association;
mod incremental;
pub use association::{association_invariance, fastslam_association_invariance};
pub use incremental::incremental_equals_batch;

/// One row of the verification table.
pub struct CheckResult {
    /// What is checked.
    pub name: String,
    /// The expectation, as text.
    pub expected: String,
    /// What was measured, as text.
    pub measured: String,
    /// Whether the expectation holds; `None` when the check was skipped (data absent).
    pub pass: Option<bool>,
}

fn row(name: impl Into<String>, expected: impl Into<String>, measured: impl Into<String>, pass: bool) -> CheckResult {
    CheckResult {
        name: name.into(),
        expected: expected.into(),
        measured: measured.into(),
        pass: Some(pass),
    }
}

fn failed(name: impl Into<String>, error: impl std::fmt::Display) -> CheckResult {
    row(name, "runs", format!("error: {error}"), false)
}

/// Largest absolute difference of two equally long slices, relative to the largest
/// magnitude of the reference.
pub(crate) fn relative_difference(a: &[f64], reference: &[f64]) -> f64 {
    let scale = reference
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    a.iter().zip(reference).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
}

/// Means and covariances of the final pose and of every landmark, flattened in id order.
fn final_marginals(e: &Estimate) -> Option<(Vec<f64>, Vec<f64>)> {
    let pose = e.poses.last()?;
    let mut means = vec![pose.pose.x, pose.pose.y];
    let c = pose.covariance?;
    let mut covs = vec![c[(0, 0)], c[(0, 1)], c[(1, 1)]];
    for l in &e.landmarks {
        means.extend([l.position.x, l.position.y]);
        let c = l.covariance?;
        covs.extend([c[(0, 0)], c[(0, 1)], c[(1, 1)]]);
    }
    Some((means, covs))
}

/// The check `name`: the largest of `difference(seed)` over `seeds` seeds is at most 1e-9
/// (relative); an error of any seed fails it.
pub(crate) fn worst_over_seeds(
    name: &str,
    seeds: u64,
    difference: impl Fn(u64) -> Result<f64, BoxError>,
) -> CheckResult {
    let mut worst = 0.0f64;
    for seed in 0..seeds {
        match difference(seed) {
            Ok(d) => worst = worst.max(d),
            Err(e) => return failed(name, e),
        }
    }
    row(
        name,
        "<= 1e-9 relative",
        format!("{worst:.2e} over {seeds} seeds"),
        worst <= 1e-9,
    )
}

/// Check 1: in the linear-Gaussian case the Kalman filter's final estimate is exactly the
/// marginal of the batch least-squares posterior (the classroom world, known ids).
pub fn linear_gaussian_equivalence(seeds: u64) -> CheckResult {
    let name = "EKF = Omega/Xi marginals (classroom, linear-Gaussian)";
    worst_over_seeds(name, seeds, |seed| {
        let mut log = Scenario::Classroom.generate(seed)?;
        // The same prior for both: unit variance on x and y, heading known.
        log.initial_covariance = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 0.0));
        let mut ekf = EkfSlam::for_log(&log, Box::new(KnownIds), EkfConfig::default())?;
        let filtered = run_log(&mut ekf, &log)?;
        let batch = OmegaXi2d::from_log(&log)?.estimate(log.initial_pose.theta);
        let ((m1, c1), (m2, c2)) = (
            final_marginals(&filtered).ok_or("EKF estimate lacks covariances")?,
            final_marginals(&batch).ok_or("Omega/Xi estimate lacks covariances")?,
        );
        if m1.len() != m2.len() {
            return Err(format!("EKF has {} numbers, Omega/Xi {}", m1.len(), m2.len()).into());
        }
        Ok(relative_difference(&m1, &m2).max(relative_difference(&c1, &c2)))
    })
}

/// The particle-weighted mean of the final pose position and of every landmark, in id order
/// (`sum_i w_i x_i`, Montemerlo et al., IJCAI 2003: the particle set represents the full
/// posterior, so its weighted mean estimates the posterior mean).
fn fastslam_mean(f: &FastSlam) -> Result<Vec<f64>, BoxError> {
    let mut sums: std::collections::BTreeMap<usize, (f64, f64, f64)> = Default::default();
    let (mut x, mut y) = (0.0, 0.0);
    for p in f.particles() {
        let w = p.log_weight().exp();
        x += w * p.pose().x;
        y += w * p.pose().y;
        for (_, lm) in p.landmarks().iter() {
            let id = lm.id.ok_or("a FastSLAM landmark without an id on a known-ids run")?;
            let e = sums.entry(id.0).or_insert((0.0, 0.0, 0.0));
            *e = (e.0 + w * lm.gaussian.mean.x, e.1 + w * lm.gaussian.mean.y, e.2 + w);
        }
    }
    let mut out = vec![x, y];
    for (_, (lx, ly, w)) in sums {
        out.extend([lx / w, ly / w]);
    }
    Ok(out)
}

/// The EKF's final pose position and landmark means, in id order.
pub(crate) fn ekf_means(e: &Estimate) -> Option<Vec<f64>> {
    let pose = e.poses.last()?;
    let mut landmarks: Vec<_> = e.landmarks.iter().collect();
    landmarks.sort_by_key(|l| l.id.0);
    let mut out = vec![pose.pose.x, pose.pose.y];
    out.extend(landmarks.iter().flat_map(|l| [l.position.x, l.position.y]));
    Some(out)
}

/// Check 2: on the linear-Gaussian `classroom` world the EKF mean is the exact posterior mean,
/// so FastSLAM 2.0 with many particles must agree with it within the Monte Carlo error. Runs
/// `runs` independent seeds of `particles` particles on one log; for every coordinate (final
/// pose position, each landmark) the mean difference to the EKF over the runs is tested with
/// Student's t on `runs - 1` degrees of freedom at family-wise level 1% (Bonferroni over the
/// coordinates): `|mean d| <= t_q s / sqrt(runs)`, `s` the spread of the runs.
pub fn fastslam_linear_mean(particles: usize, runs: u64) -> CheckResult {
    let name = format!("FastSLAM 2.0 mean = EKF mean (classroom, {particles} particles, {runs} runs)");
    let result = (|| -> Result<(f64, f64, f64), BoxError> {
        let log = Scenario::Classroom.generate(0)?;
        let mut ekf = EkfSlam::for_log(&log, Box::new(KnownIds), EkfConfig::default())?;
        let reference = ekf_means(&run_log(&mut ekf, &log)?).ok_or("the EKF gave no pose")?;
        let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
        let mut differences: Vec<Vec<f64>> = Vec::new();
        for seed in 0..runs {
            let mut f = FastSlam::for_log(&log, known.clone(), FastSlamConfig::new(Variant::V2, particles, seed))?;
            run_log(&mut f, &log)?;
            let mean = fastslam_mean(&f)?;
            if mean.len() != reference.len() {
                return Err(format!("FastSLAM has {} numbers, the EKF {}", mean.len(), reference.len()).into());
            }
            differences.push(mean.iter().zip(&reference).map(|(a, b)| a - b).collect());
        }
        let n = runs as f64;
        let coordinates = reference.len();
        let t = StudentsT::new(0.0, 1.0, n - 1.0)?.inverse_cdf(1.0 - 0.005 / coordinates as f64);
        let (mut worst_ratio, mut worst_difference, mut bound_at_worst) = (0.0f64, 0.0, 0.0);
        for c in 0..coordinates {
            let d: Vec<f64> = differences.iter().map(|run| run[c]).collect();
            let mean = d.iter().sum::<f64>() / n;
            let spread = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let bound = t * spread / n.sqrt();
            let ratio = mean.abs() / bound.max(f64::MIN_POSITIVE);
            if ratio > worst_ratio {
                (worst_ratio, worst_difference, bound_at_worst) = (ratio, mean.abs(), bound);
            }
        }
        Ok((worst_ratio, worst_difference, bound_at_worst))
    })();
    match result {
        Ok((ratio, difference, bound)) => row(
            name,
            "|mean diff| <= t * s / sqrt(runs)",
            format!("worst {difference:.2e} m vs bound {bound:.2e} m"),
            ratio <= 1.0,
        ),
        Err(e) => failed(name, e),
    }
}

/// Share of the steps whose Monte Carlo average NEES must lie inside its band
/// ([`ekf_loop_nees`]): a consistent filter has about 95% inside; 90% leaves room for the
/// sampling of a finite number of runs.
pub const NEES_MIN_INSIDE: f64 = 0.9;

/// The average NEES at every step of `loop` (known ids) over `runs` Monte Carlo runs of the
/// EKF with `linearization` (the first two steps left out: their covariance is rank 2).
pub fn loop_nees(runs: u64, linearization: Linearization) -> Result<slam::sim::metrics::Consistency, BoxError> {
    let mut values = Vec::new();
    for seed in 0..runs {
        let log = Scenario::Loop.generate(5000 + seed)?;
        let config = EkfConfig {
            linearization,
            ..EkfConfig::default()
        };
        let mut ekf = EkfSlam::for_log(&log, Box::new(KnownIds), config)?;
        let estimate = run_log(&mut ekf, &log)?;
        let truth = &log.truth.as_ref().ok_or("loop has no truth")?.poses;
        let mut run = Vec::new();
        for (e, t) in estimate.poses.iter().zip(truth).skip(2) {
            let heading = t.heading.ok_or("loop truth has no heading")?;
            let covariance = e.covariance.ok_or("EKF pose without covariance")?;
            let truth = slam::core::Pose2::new(t.position.x, t.position.y, heading);
            run.push(pose_nees(&e.pose, &covariance, &truth)?);
        }
        values.push(run);
    }
    Ok(consistency(&values, 3)?)
}

/// Check 4 (consistency): at every step of `loop`, the EKF's pose NEES averaged over `runs`
/// Monte Carlo runs is tested against the two-sided 95% chi-square band of a 3-dof NEES
/// averaged over `runs` runs (Bar-Shalom, Li & Kirubarajan 2001, sec. 5.4.2); the filter
/// passes when at least [`NEES_MIN_INSIDE`] of the steps are inside. The standard EKF
/// (`Linearization::Current`) grows overconfident and fails this; the default
/// first-estimates EKF passes (the tests below run both).
pub fn ekf_loop_nees(runs: u64) -> CheckResult {
    let name = format!("EKF on loop: pose NEES per step ({runs} runs)");
    match loop_nees(runs, Linearization::default()) {
        Ok(c) => row(
            name,
            format!(
                ">= {:.0}% of steps in [{:.3}, {:.3}]",
                100.0 * NEES_MIN_INSIDE,
                c.bounds.lower,
                c.bounds.upper
            ),
            format!("{:.1}% inside, mean {:.3}", 100.0 * c.fraction_inside, c.overall_mean),
            c.fraction_inside >= NEES_MIN_INSIDE,
        ),
        Err(e) => failed(name, e),
    }
}

/// Check 4: every back end on `loop` (known ids) below its ATE bound.
pub fn loop_accuracy(seeds: u64) -> Vec<CheckResult> {
    let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
    type Build = Box<dyn Fn(&Log, u64) -> Result<Box<dyn DynOnlineSlam>, BoxError>>;
    let backends: Vec<(&str, f64, Build)> = vec![
        (
            "ekf",
            0.2,
            Box::new(|log: &Log, _| {
                Ok(Box::new(EkfSlam::for_log(log, Box::new(KnownIds), EkfConfig::default())?) as _)
            }),
        ),
        (
            "fastslam1",
            0.2,
            Box::new({
                let known = known.clone();
                move |log: &Log, seed| {
                    let f = FastSlam::for_log(log, known.clone(), FastSlamConfig::new(Variant::V1, 100, seed))?;
                    Ok(Box::new(f) as _)
                }
            }),
        ),
        (
            "fastslam2",
            0.2,
            Box::new(move |log: &Log, seed| {
                let f = FastSlam::for_log(log, known.clone(), FastSlamConfig::new(Variant::V2, 100, seed))?;
                Ok(Box::new(f) as _)
            }),
        ),
        (
            "graph",
            0.15,
            Box::new(|log: &Log, _| {
                Ok(Box::new(GraphSlam::for_log(log, Box::new(KnownIds), GraphSlamConfig::default())?) as _)
            }),
        ),
    ];
    backends
        .into_iter()
        .map(|(name, bound, build)| {
            let check = format!("{name} on loop: aligned ATE");
            let mut worst = 0.0f64;
            for seed in 0..seeds {
                let run = (|| -> Result<(f64, usize), BoxError> {
                    let log = Scenario::Loop.generate(seed)?;
                    let mut slam = build(&log, seed)?;
                    let estimate = run_log(slam.as_mut(), &log)?;
                    let eval = evaluate(&log, &estimate);
                    Ok((eval.ate_rmse.ok_or("no ATE")?, estimate.landmarks.len()))
                })();
                match run {
                    Ok((ate, 8)) => worst = worst.max(ate),
                    Ok((_, n)) => return row(check, "8 landmarks", format!("{n} landmarks (seed {seed})"), false),
                    Err(e) => return failed(check, e),
                }
            }
            row(
                check,
                format!("< {bound} m, 8 landmarks"),
                format!("max {worst:.3} m over {seeds} seeds"),
                worst < bound,
            )
        })
        .collect()
}

/// Checks 5 and 6: g2o files read, solved to the reference chi2 of the data README, written,
/// read back and re-evaluated to the same chi2. Skipped when the data folder is absent.
pub fn reference_optima() -> Vec<CheckResult> {
    [
        ("pose_graph_2d/M3500.g2o", 137.912951),
        ("pose_graph_2d/intel.g2o", 45.0046958),
    ]
    .into_iter()
    .flat_map(|(file, reference)| {
        let name = format!("{file}: final chi2 = reference");
        let path = match slam::core::datasets::dataset_path(file) {
            Ok(p) => p,
            Err(reason) => {
                return vec![CheckResult {
                    name,
                    expected: format!("{reference}"),
                    measured: format!("skipped: {reason}"),
                    pass: None,
                }];
            }
        };
        let run = (|| -> Result<(f64, f64), BoxError> {
            let f = slam::graph::io::g2o::read(&path)?;
            let solved = LevenbergMarquardt::new(OptimizerParams::default()).optimize(&f.graph, f.values.clone())?;
            let chi2 = f.graph.chi2(&solved.values)?;
            let out = std::env::temp_dir().join(format!("xtask-verify-{}.g2o", std::process::id()));
            slam::graph::io::g2o::write(&out, &f.graph, &solved.values)?;
            let back = slam::graph::io::g2o::read(&out)?;
            std::fs::remove_file(&out)?;
            Ok((chi2, back.graph.chi2(&back.values)?))
        })();
        match run {
            Err(e) => vec![failed(name, e)],
            Ok((chi2, reread)) => {
                let rel = (chi2 - reference).abs() / reference;
                let round = (reread - chi2).abs() / chi2;
                vec![
                    row(
                        name,
                        format!("{reference} (1e-6 rel)"),
                        format!("{chi2:.6} ({rel:.1e})"),
                        rel < 1e-6,
                    ),
                    row(
                        format!("{file}: written, read back, same chi2"),
                        "1e-12 rel",
                        format!("{round:.1e}"),
                        round < 1e-12,
                    ),
                ]
            }
        }
    })
    .collect()
}

/// Check 5 (TUM): an estimate written as TUM and read back gives the same poses.
pub fn tum_round_trip() -> CheckResult {
    let name = "TUM written and read back (loop, graph estimate)";
    let run = (|| -> Result<f64, BoxError> {
        let log = Scenario::Loop.generate(0)?;
        let mut graph = GraphSlam::for_log(&log, Box::new(KnownIds), GraphSlamConfig::default())?;
        let estimate = run_log(&mut graph, &log)?;
        let poses = slam::sim::export::tum::estimate_trajectory(&estimate);
        let text = slam::sim::export::tum::to_tum_string(&poses);
        let back = slam::sim::export::tum::parse_tum(&text, std::path::Path::new("<memory>"))?;
        if back.len() != poses.len() {
            return Err(format!("{} poses written, {} read", poses.len(), back.len()).into());
        }
        Ok(poses
            .iter()
            .zip(&back)
            .map(|((t1, p1), (t2, p2))| (t1 - t2).abs().max(p1.vector_difference(p2).amax()))
            .fold(0.0, f64::max))
    })();
    match run {
        Ok(d) => row(name, "<= 1e-9", format!("{d:.1e}"), d <= 1e-9),
        Err(e) => failed(name, e),
    }
}
