//! Check 3 of `cargo xtask verify`: on `loop` with noise-free measurements, every
//! associator at its shipped default builds the map the ids give (EKF, graph, FastSLAM).

use super::*;

/// Landmark positions of an estimate, sorted, for comparing maps whose ids differ.
fn sorted_landmarks(e: &Estimate) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = e.landmarks.iter().map(|l| (l.position.x, l.position.y)).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    v
}

/// `log` with every measurement replaced by its noise-free value from the true pose and the
/// true landmark (the controls keep their noise).
fn clean_measurements(mut log: Log) -> Result<Log, BoxError> {
    use slam::core::MeasurementModel;
    let truth = log.truth.clone().ok_or("the log has no ground truth")?;
    if truth.poses.len() != log.steps.len() + 1 {
        return Err("ground truth is not one pose per step".into());
    }
    for (step, reference) in log.steps.iter_mut().zip(&truth.poses[1..]) {
        let pose = slam::core::Pose2::new(
            reference.position.x,
            reference.position.y,
            reference.heading.ok_or("no true heading")?,
        );
        for o in &mut step.observations {
            let id = o.id.ok_or("observation without id")?;
            let l = truth
                .landmarks
                .iter()
                .find(|l| l.id == id)
                .ok_or("unknown landmark id")?;
            o.z = log.measurement.predict(&pose, &l.position)?;
        }
    }
    Ok(log)
}

/// Check 3 (EKF, graph): on `loop` with noise-free measurements (well-separated landmarks)
/// the associators (nearest neighbour, Mahalanobis, GNN, JCBB), at their shipped defaults
/// ([`slam::assoc::by_name`]), find the associations the ids give, so the back end builds
/// the same map without ids as with `KnownIds`.
pub fn association_invariance() -> Vec<CheckResult> {
    let run = |backend: &str, log: &Log, strategy: &str| -> Result<Estimate, BoxError> {
        let assoc = || slam::assoc::by_name(strategy, 0);
        Ok(match backend {
            "ekf" => run_log(&mut EkfSlam::for_log(log, assoc()?, EkfConfig::default())?, log)?,
            "graph" => {
                let config = GraphSlamConfig {
                    solve_every: Some(50),
                    ..GraphSlamConfig::default()
                };
                run_log(&mut GraphSlam::for_log(log, assoc()?, config)?, log)?
            }
            _ => return Err(format!("unknown back end {backend}").into()),
        })
    };
    let all = &["nn", "mahalanobis", "gnn", "jcbb"][..];
    [("ekf", all), ("graph", all)]
        .into_iter()
        .map(|(backend, strategies)| {
            let name = format!("{backend}: {} map = known-ids map (clean loop)", strategies.join("/"));
            // The filters apply identical updates in identical order: bit-identical maps. The
            // graph's landmark keys come in another order, so the same graph is solved with
            // another variable ordering, equal up to the solver's tolerance.
            let tolerance = if backend == "graph" { 1e-3 } else { 1e-9 };
            let result = (|| -> Result<(f64, &str), BoxError> {
                let log = clean_measurements(Scenario::Loop.generate(5)?)?;
                let reference = sorted_landmarks(&run(backend, &log, "known")?);
                let mut unknown = log.clone();
                unknown
                    .steps
                    .iter_mut()
                    .flat_map(|s| s.observations.iter_mut())
                    .for_each(|o| o.id = None);
                let mut worst = (0.0f64, "all");
                for &strategy in strategies {
                    let map = sorted_landmarks(&run(backend, &unknown, strategy)?);
                    if map.len() != reference.len() {
                        return Err(
                            format!("{strategy}: {} landmarks, known ids {}", map.len(), reference.len()).into(),
                        );
                    }
                    for (a, b) in map.iter().zip(&reference) {
                        let d = (a.0 - b.0).abs().max((a.1 - b.1).abs());
                        if d.is_nan() || d > worst.0 {
                            worst = (d, strategy);
                        }
                    }
                }
                Ok(worst)
            })();
            match result {
                Ok((d, strategy)) => row(
                    name,
                    format!("same map (<= {tolerance:.0e} m)"),
                    format!("{d:.1e} m (worst: {strategy})"),
                    d <= tolerance,
                ),
                Err(e) => failed(name, e),
            }
        })
        .collect()
}

/// Whether `particle` decided every observation so far as the ids do: one landmark per id
/// seen, each updated once per later observation of its id (its existence count, with
/// negative evidence off, is its number of observations).
fn decided_as_ids(particle: &slam::fastslam::Particle, observed: &std::collections::HashMap<usize, i32>) -> bool {
    let mut ids = std::collections::HashSet::new();
    particle.landmarks().len() == observed.len()
        && particle.landmarks().iter().all(|(_, lm)| {
            lm.id
                .is_some_and(|id| ids.insert(id.0) && observed.get(&id.0) == Some(&lm.existence))
        })
}

/// An associator that counts its decisions that differ from the observations' ids (the
/// candidate created for the id, or a new landmark when the particle has none).
struct IdAudit {
    inner: Box<dyn slam::assoc::Associator>,
    off: Arc<std::sync::atomic::AtomicUsize>,
}

impl slam::assoc::Associator for IdAudit {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn uses_joint_innovation(&self) -> bool {
        self.inner.uses_joint_innovation()
    }

    fn associate(
        &mut self,
        problem: &slam::assoc::AssociationProblem<'_>,
    ) -> slam::assoc::Result<Vec<slam::assoc::Association>> {
        use slam::assoc::Association;
        let decisions = self.inner.associate(problem)?;
        let off = problem
            .observations
            .iter()
            .zip(&decisions)
            .filter(|(o, d)| {
                let by_id = problem.candidates.iter().find(|c| o.id.is_some() && c.id == o.id);
                **d != by_id.map_or(Association::New, |c| Association::Landmark(c.landmark))
            })
            .count();
        self.off.fetch_add(off, std::sync::atomic::Ordering::Relaxed);
        Ok(decisions)
    }
}

/// Check 3 (FastSLAM): the same clean `loop`, association per particle over a spatial
/// grid. A particle whose pose sample is far off sees true pairings beyond the 99% gate
/// and starts a landmark where the ids pair: it decides otherwise, and through its weight
/// changes the later resampling draws, so maps are not compared. What is asserted: after
/// every step the best particle has decided every observation so far as the ids do, and
/// the particles that have not hold at most 1% of the weight. (The observations keep
/// their ids for this bookkeeping; the associators do not read them. The count of
/// off-id decisions shows how many such particles arose.)
pub fn fastslam_association_invariance() -> Vec<CheckResult> {
    use slam::fastslam::CandidateSearch;
    use std::sync::atomic::{AtomicUsize, Ordering};
    const OFF_WEIGHT: f64 = 0.01;
    let strategies = ["nn", "mahalanobis", "gnn", "jcbb"];
    [Variant::V1, Variant::V2]
        .into_iter()
        .map(|variant| {
            let backend = if variant == Variant::V1 {
                "fastslam1"
            } else {
                "fastslam2"
            };
            let name = format!("{backend}: {} decide as the ids (clean loop)", strategies.join("/"));
            let result = (|| -> Result<(f64, usize), BoxError> {
                let log = clean_measurements(Scenario::Loop.generate(5)?)?;
                let mut worst = 0.0f64;
                let off = Arc::new(AtomicUsize::new(0));
                for strategy in strategies {
                    let parsed = slam::assoc::Strategy::parse(strategy)?;
                    let mut config = FastSlamConfig::new(variant, 20, 1);
                    config.candidates = CandidateSearch::SPATIAL;
                    let counter = off.clone();
                    let factory: AssociatorFactory = Arc::new(move |seed| {
                        Box::new(IdAudit {
                            inner: parsed.build(seed),
                            off: counter.clone(),
                        })
                    });
                    let mut filter = FastSlam::for_log(&log, factory, config)?;
                    let mut observed = std::collections::HashMap::new();
                    for (k, step) in log.steps.iter().enumerate() {
                        filter.step(step)?;
                        for o in &step.observations {
                            *observed.entry(o.id.ok_or("observation without id")?.0).or_insert(0) += 1;
                        }
                        if !decided_as_ids(filter.best_particle(), &observed) {
                            return Err(format!("{strategy}: the best particle at step {k} decided otherwise").into());
                        }
                        let weight: f64 = filter
                            .particles()
                            .iter()
                            .filter(|p| !decided_as_ids(p, &observed))
                            .map(|p| p.log_weight().exp())
                            .sum();
                        worst = worst.max(weight);
                    }
                }
                Ok((worst, off.load(Ordering::Relaxed)))
            })();
            match result {
                Ok((w, off)) => row(
                    name,
                    format!("best particle; others <= {OFF_WEIGHT} of weight"),
                    format!("others {w:.1e} ({off} off-id decisions in all)"),
                    w <= OFF_WEIGHT,
                ),
                Err(e) => failed(name, e),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The NEES check separates the two filters: the standard EKF fails it, FEJ passes.
    #[test]
    fn the_nees_check_fails_the_standard_ekf_and_passes_fej() {
        let runs = 20;
        let fej = loop_nees(runs, Linearization::FirstEstimates).unwrap();
        let standard = loop_nees(runs, Linearization::Current).unwrap();
        println!(
            "FEJ {:.1}% inside (mean {:.3}), standard {:.1}% inside (mean {:.3})",
            100.0 * fej.fraction_inside,
            fej.overall_mean,
            100.0 * standard.fraction_inside,
            standard.overall_mean
        );
        assert!(fej.fraction_inside >= NEES_MIN_INSIDE, "{}", fej.fraction_inside);
        assert!(
            standard.fraction_inside < NEES_MIN_INSIDE,
            "{}",
            standard.fraction_inside
        );
        assert_eq!(ekf_loop_nees(runs).pass, Some(true));
    }
}
