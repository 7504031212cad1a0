//! Every back end by name, built for a log with the settings its strategy calls for: what
//! `slam run --backend NAME --assoc A` builds, and what the Python bindings build. The
//! policy (FastSLAM's candidate search, the graph's incremental or batch solving, by the
//! association strategy) is the back-end crates' own (`CandidateSearch::for_strategy`,
//! `GraphSlamConfig::for_strategy`); this module only names them. Each back-end crate adds
//! one arm to [`build`] and its name to [`BACKENDS`].

use std::path::Path;

use slam::core::{DynCheckpoint, DynOnlineSlam, Log};

/// Settings shared by every back end's constructor; each back end adds the knobs it takes
/// (a seed for particle sampling, an association strategy, ...). Dead reckoning takes none.
#[derive(Debug, Clone)]
pub struct BackendOptions {
    /// Data-association strategy (`slam::assoc::STRATEGIES`); `None` means known ids.
    pub assoc: Option<String>,
    /// Seed of every random draw of the back end (particles, sampled association).
    pub seed: u64,
    /// Number of particles of the FastSLAM back ends.
    pub particles: usize,
    /// FastSLAM resamples when the effective sample size falls below this fraction of the
    /// particles; `None`: the variant's default ([`slam::fastslam::Variant::default_resample_threshold`]).
    pub resample_threshold: Option<f64>,
    /// Batch re-solve interval of the graph back end, in steps; `None`: incremental smoothing
    /// when association is unknown, a single solve at the end with known ids.
    pub solve_every: Option<usize>,
    /// Graph back end: incremental smoothing at every step (iSAM2,
    /// [`slam::graph::online::GraphSlamConfig::incremental_for_strategy`]) instead of batch
    /// solves.
    pub incremental: bool,
    /// FastSLAM negative evidence (`slam run --existence`); `None`: landmarks are never
    /// removed.
    pub existence: Option<slam::fastslam::ExistenceModel>,
    /// New-landmark likelihood of the `ml` and `ml-sampled` strategies and of FastSLAM's
    /// weight (`slam run --p0`); `None`: [`slam::assoc::named::DEFAULT_P0`].
    pub p0: Option<slam::assoc::NewLandmarkLikelihood>,
    /// FastSLAM with an unknown association: merge landmarks the sensor cannot tell apart
    /// (`slam run --merge`, [`slam::fastslam::FastSlamConfig::merge_gate`]); `None`: never.
    pub merge: Option<f64>,
    /// EKF: a bank of this many association hypotheses (`slam run --hypotheses`,
    /// [`slam::ekf::MultiHypothesisEkf`]); `None`: the single filter.
    pub hypotheses: Option<usize>,
}

impl Default for BackendOptions {
    fn default() -> Self {
        Self {
            assoc: None,
            seed: 0,
            particles: DEFAULT_PARTICLES,
            resample_threshold: None,
            solve_every: None,
            incremental: false,
            existence: None,
            p0: None,
            merge: None,
            hypotheses: None,
        }
    }
}

/// Particles of the FastSLAM back ends unless `--particles` says otherwise.
pub const DEFAULT_PARTICLES: usize = 100;

impl BackendOptions {
    /// The association strategy these options name (known ids by default).
    pub fn associator(&self) -> Result<Box<dyn slam::assoc::Associator>, String> {
        Ok(self.strategy()?.build_with(self.seed, self.new_landmark_likelihood()))
    }

    /// The new-landmark likelihood `p0` ([`BackendOptions::p0`], else the default).
    pub fn new_landmark_likelihood(&self) -> slam::assoc::NewLandmarkLikelihood {
        self.p0.unwrap_or_default()
    }

    /// Whether back end `backend` takes these options: a hypothesis bank
    /// ([`BackendOptions::hypotheses`]) is the EKF's; negative evidence
    /// ([`BackendOptions::existence`]) weighs FastSLAM's particles and the EKF's hypotheses;
    /// `p0` is the new-landmark likelihood of their weights and of the strategies that
    /// have one ([`slam::assoc::Strategy::uses_p0`]); and the merge of landmarks is
    /// FastSLAM's under an unknown association (known ids keep every id apart). The error names the option and the back
    /// end, so that a setting is never ignored.
    pub fn check(&self, backend: &str) -> Result<(), String> {
        let fastslam = backend.starts_with("fastslam");
        if self.hypotheses.is_some() && backend != "ekf" {
            return Err(format!(
                "hypotheses (--hypotheses) are the EKF's association hypotheses; back end `{backend}` has none"
            ));
        }
        let weighed = fastslam || self.hypotheses.is_some();
        if self.existence.is_some() && !weighed {
            return Err(format!(
                "existence (--existence) is the negative evidence of FastSLAM and of the EKF with --hypotheses; back end `{backend}` has none"
            ));
        }
        let strategy = self.strategy()?;
        if self.merge.is_some() && (!fastslam || strategy.uses_ids()) {
            return Err(format!(
                "merge (--merge) joins the landmarks of a FastSLAM particle under an unknown association; back end `{backend}` with `{strategy}` has none"
            ));
        }
        if self.p0.is_some() && !weighed && !strategy.uses_p0() {
            return Err(format!(
                "p0 (--p0) is the new-landmark likelihood of --assoc ml and ml-sampled and of the weights of FastSLAM and of the EKF with --hypotheses; back end `{backend}` with `{strategy}` has none"
            ));
        }
        Ok(())
    }

    /// The EKF's hypothesis bank settings for [`BackendOptions::hypotheses`] `capacity`:
    /// `p0`, the negative evidence and the seed of these options.
    pub fn hypothesis_config(&self, capacity: usize) -> slam::ekf::HypothesisConfig {
        slam::ekf::HypothesisConfig {
            new_landmark_likelihood: self.new_landmark_likelihood().get(),
            existence: self.existence,
            seed: self.seed,
            ..slam::ekf::HypothesisConfig::new(capacity)
        }
    }

    /// The association strategy these options name, as a [`slam::assoc::Strategy`].
    pub fn strategy(&self) -> Result<slam::assoc::Strategy, String> {
        slam::assoc::Strategy::parse(self.assoc.as_deref().unwrap_or("known")).map_err(|e| e.to_string())
    }

    /// The graph back end's settings for the strategy
    /// ([`slam::graph::online::GraphSlamConfig::for_strategy`]: incremental with an unknown
    /// association, one batch solve with known ids;
    /// [`slam::graph::online::GraphSlamConfig::incremental_for_strategy`] with
    /// [`BackendOptions::incremental`]; batch re-solves every [`BackendOptions::solve_every`]
    /// steps, [`slam::graph::online::GraphSlamConfig::batch_for_strategy`], when that is given).
    pub fn graph_config(&self) -> Result<slam::graph::online::GraphSlamConfig, String> {
        let strategy = self.strategy()?;
        if self.incremental {
            if self.solve_every.is_some() {
                return Err("--incremental updates the estimate every step; it takes no --solve-every".into());
            }
            return Ok(slam::graph::online::GraphSlamConfig::incremental_for_strategy(strategy));
        }
        Ok(match self.solve_every {
            Some(k) => slam::graph::online::GraphSlamConfig {
                solve_every: Some(k),
                ..slam::graph::online::GraphSlamConfig::batch_for_strategy(strategy)
            },
            None => slam::graph::online::GraphSlamConfig::for_strategy(strategy),
        })
    }
}

/// The association a back end uses when none is named: known ids when every observation
/// of `log` has one; otherwise the strategy [`slam::assoc::Strategy::default_for`] picks,
/// per particle for FastSLAM.
pub fn default_association(backend: &str, log: &Log) -> slam::assoc::Strategy {
    slam::assoc::Strategy::default_for(log, backend.starts_with("fastslam"))
}

/// The names [`build`] accepts.
/// `ekf-graph`: the EKF associates, graph SLAM smooths ([`slam::smoothing`]).
pub const BACKENDS: &[&str] = &["odometry", "ekf", "fastslam1", "fastslam2", "graph", "ekf-graph"];

/// Build the back end `name` for `log` (its motion and measurement models, its start).
pub fn build(name: &str, log: &Log, options: &BackendOptions) -> Result<Box<dyn DynOnlineSlam>, String> {
    options.check(name)?;
    match name {
        "odometry" => Ok(Box::new(slam::sim::DeadReckoning::for_log(log))),
        "ekf-graph" => slam::smoothing::EkfAssociatedGraph::for_log(
            log,
            options.associator()?,
            slam::ekf::EkfConfig::default(),
            slam::graph::online::GraphSlamConfig {
                solve_every: options.solve_every,
                ..slam::graph::online::GraphSlamConfig::default()
            },
        )
        .map(|g| Box::new(g) as Box<dyn DynOnlineSlam>)
        .map_err(|e| e.to_string()),
        "ekf" if let Some(capacity) = options.hypotheses => {
            let filter = slam::ekf::EkfSlam::for_log(log, options.associator()?, slam::ekf::EkfConfig::default())
                .map_err(|e| e.to_string())?;
            let (strategy, p0) = (options.strategy()?, options.new_landmark_likelihood());
            slam::ekf::MultiHypothesisEkf::new(
                filter,
                Box::new(move |stream| strategy.build_with(stream, p0)),
                options.hypothesis_config(capacity),
            )
            .map(|f| Box::new(f) as Box<dyn DynOnlineSlam>)
            .map_err(|e| e.to_string())
        }
        other => checkpointed(other, log, options).map(|b| b as Box<dyn DynOnlineSlam>),
    }
}

/// The back ends whose whole state `slam run --save-state` writes and `--resume` reads
/// ([`slam::core::Checkpoint`]).
pub const CHECKPOINTED: &[&str] = &["ekf", "fastslam1", "fastslam2", "graph"];

/// Why `name` cannot be saved and resumed.
fn not_checkpointed(name: &str) -> String {
    if BACKENDS.contains(&name) {
        format!(
            "back end `{name}` has no state file to save or resume (those that do: {})",
            CHECKPOINTED.join(", ")
        )
    } else {
        format!("unknown back end `{name}` (known: {})", BACKENDS.join(", "))
    }
}

/// Build one of the [`CHECKPOINTED`] back ends for `log`, as [`build`] does.
pub fn build_checkpointed(name: &str, log: &Log, options: &BackendOptions) -> Result<Box<dyn DynCheckpoint>, String> {
    options.check(name)?;
    checkpointed(name, log, options)
}

/// [`build_checkpointed`] once the options are checked.
fn checkpointed(name: &str, log: &Log, options: &BackendOptions) -> Result<Box<dyn DynCheckpoint>, String> {
    if options.hypotheses.is_some() {
        return Err(HYPOTHESES_NOT_SAVED.into());
    }
    match name {
        "ekf" => slam::ekf::EkfSlam::for_log(log, options.associator()?, slam::ekf::EkfConfig::default())
            .map(|f| Box::new(f) as Box<dyn DynCheckpoint>)
            .map_err(|e| e.to_string()),
        "fastslam1" => fastslam(slam::fastslam::Variant::V1, log, options),
        "fastslam2" => fastslam(slam::fastslam::Variant::V2, log, options),
        "graph" => slam::graph::online::GraphSlam::for_log(log, options.associator()?, options.graph_config()?)
            .map(|g| Box::new(g) as Box<dyn DynCheckpoint>)
            .map_err(|e| e.to_string()),
        other => Err(not_checkpointed(other)),
    }
}

/// Why a hypothesis bank cannot be saved or resumed.
const HYPOTHESES_NOT_SAVED: &str = "the EKF's hypothesis bank (--hypotheses) has no state file to save or resume";

/// Resume back end `name` from the state file at `path`, rebuilding what the file cannot
/// hold (the associator) from `options`. A file that is not a state file, is of another
/// back end or layout version, or does not read back whole is refused with the reason.
pub fn resume(path: &Path, name: &str, options: &BackendOptions) -> Result<Box<dyn DynCheckpoint>, String> {
    use slam::core::Checkpoint;
    if !CHECKPOINTED.contains(&name) {
        return Err(not_checkpointed(name));
    }
    options.check(name)?;
    if options.hypotheses.is_some() {
        return Err(HYPOTHESES_NOT_SAVED.into());
    }
    let source = path.display().to_string();
    let bytes = slam::core::persist::read_file(path).map_err(|e| e.to_string())?;
    let header = slam::core::persist::StateHeader::parse(&bytes, &source).map_err(|e| e.to_string())?;
    if header.backend != name {
        return Err(format!(
            "{source}: the state file is of back end `{}`, not `{name}`: resume it with --backend {}",
            header.backend, header.backend
        ));
    }
    match name {
        "ekf" => slam::ekf::EkfSlam::resume_bytes(&bytes, &source, options.associator()?)
            .map(|f| Box::new(f) as Box<dyn DynCheckpoint>)
            .map_err(|e| e.to_string()),
        "graph" => slam::graph::online::GraphSlam::resume_bytes(&bytes, &source, options.associator()?)
            .map(|g| Box::new(g) as Box<dyn DynCheckpoint>)
            .map_err(|e| e.to_string()),
        _ => {
            let f = slam::fastslam::FastSlam::resume_bytes(&bytes, &source, fastslam_associators(options)?)
                .map_err(|e| e.to_string())?;
            check_resumed_settings(f.config(), options, &source)?;
            Ok(Box::new(f))
        }
    }
}

/// A FastSLAM state resumes with the settings it was saved with: `--existence` and `--merge`
/// may be left out (the saved ones hold) but not changed, and the new-landmark likelihood
/// must be the saved one, since the association strategies are built afresh from `--p0`.
fn check_resumed_settings(
    saved: &slam::fastslam::FastSlamConfig,
    options: &BackendOptions,
    source: &str,
) -> Result<(), String> {
    let changed = |flag: &str, given: String, kept: String| {
        Err(format!(
            "{source}: the state was saved with {flag} {kept}, not {given}: a resumed run keeps the settings it was saved with"
        ))
    };
    let shown = |v: Option<String>| v.unwrap_or_else(|| "off".into());
    if let Some(gate) = options.merge
        && saved.merge_gate != Some(gate)
    {
        return changed(
            "--merge",
            gate.to_string(),
            shown(saved.merge_gate.map(|g| g.to_string())),
        );
    }
    if let Some(e) = options.existence
        && saved.existence != Some(e)
    {
        return changed(
            "--existence",
            format!("{e:?}"),
            shown(saved.existence.map(|e| format!("{e:?}"))),
        );
    }
    let p0 = options.new_landmark_likelihood().get();
    if p0 != saved.new_landmark_likelihood {
        return changed("--p0", p0.to_string(), saved.new_landmark_likelihood.to_string());
    }
    Ok(())
}

/// FastSLAM with `options.particles` particles; known ids search candidates by id, any other
/// strategy through the spatial index, with one associator per particle and step (seeded).
fn fastslam(
    variant: slam::fastslam::Variant,
    log: &Log,
    options: &BackendOptions,
) -> Result<Box<dyn DynCheckpoint>, String> {
    use slam::fastslam::{CandidateSearch, FastSlam, FastSlamConfig};
    let mut config = FastSlamConfig::new(variant, options.particles, options.seed);
    if let Some(threshold) = options.resample_threshold {
        config.resample_threshold = threshold;
    }
    config.candidates = CandidateSearch::for_strategy(options.strategy()?);
    config.existence = options.existence;
    config.merge_gate = options.merge;
    config.new_landmark_likelihood = options.new_landmark_likelihood().get();
    FastSlam::for_log(log, fastslam_associators(options)?, config)
        .map(|f| Box::new(f) as Box<dyn DynCheckpoint>)
        .map_err(|e| e.to_string())
}

/// FastSLAM's associators: the strategy of `options`, one per particle and step, built from
/// a seed.
fn fastslam_associators(options: &BackendOptions) -> Result<slam::fastslam::AssociatorFactory, String> {
    let (strategy, p0) = (options.strategy()?, options.new_landmark_likelihood());
    Ok(std::sync::Arc::new(move |seed| strategy.build_with(seed, p0)))
}
