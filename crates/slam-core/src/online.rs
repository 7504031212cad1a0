//! The interface every online back end implements.

use crate::data::{Estimate, Log, Step};

/// An error from any back end, boxed, for code that mixes back ends.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// An estimator that consumes a log one [`Step`] at a time (EKF SLAM, FastSLAM, the
/// graph front end). A user changes back end by changing one constructor.
///
/// Contract: `step` either applies the whole step or returns an error and leaves the
/// estimator exactly as it was (a rejected step loses nothing).
pub trait OnlineSlam {
    /// The back end's error type.
    type Error: std::error::Error + Send + Sync + 'static;

    /// Short name of the back end, e.g. `ekf` or `fastslam2`.
    fn name(&self) -> &str;

    /// Apply one step: predict with its control, then update with its observations.
    fn step(&mut self, step: &Step) -> Result<(), Self::Error>;

    /// The current estimate: the path so far and the map.
    fn estimate(&self) -> Estimate;

    /// What the last step decided for each of its observations, in their order, for back
    /// ends that associate observations themselves; `None` for those that do not report
    /// it. The landmark keys are the back end's own (the ids of [`Estimate::landmarks`]
    /// when association is unknown).
    fn decisions(&self) -> Option<Vec<Decision>> {
        None
    }

    /// The decisions behind the current estimate, `(step index, decisions)` for every step
    /// with observations, for a back end whose estimate can change which past decisions it
    /// rests on (a bank of association hypotheses, whose heaviest changes as it runs); `None`
    /// when the decisions each step reported ([`OnlineSlam::decisions`]) are those the estimate
    /// rests on.
    fn decision_history(&self) -> Option<Vec<(usize, Vec<Decision>)>> {
        None
    }
}

/// A back end's own name for one landmark of its map: the EKF's slot, a FastSLAM particle's
/// map key, the graph front end's landmark index. It is what an associator hands back
/// ([`Decision`], `slam_assoc::Association::Landmark`); it is not the landmark's id in the
/// data ([`crate::LandmarkId`]), which an unknown association does not know.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct LandmarkKey(pub u64);

impl LandmarkKey {
    /// The key as an index into a back end's landmark table.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The key of the landmark at `index` of a back end's table.
    pub fn of_index(index: usize) -> Self {
        Self(index as u64)
    }

    /// The key that names a landmark by the observation that started it: observation
    /// `observation` (its index in the step, below 2^23) of step `step` (below 2^40). A
    /// back end whose hypotheses start landmarks independently (FastSLAM's particles, each
    /// numbering its own map) reports these in its [`Decision`]s, so that a key names the
    /// same landmark in every hypothesis that holds it, and a decision log can label it by
    /// that observation even when the hypothesis that started it was not the one reported.
    /// Distinct from every [`LandmarkKey::of_index`] key of a table smaller than 2^63.
    pub fn of_origin(step: u64, observation: usize) -> Self {
        Self(ORIGIN_FLAG | (step & STEP_MASK) << OBSERVATION_BITS | (observation as u64 & OBSERVATION_MASK))
    }

    /// The step and observation of a key made by [`LandmarkKey::of_origin`].
    pub fn origin(self) -> Option<(u64, usize)> {
        (self.0 & ORIGIN_FLAG != 0).then_some((
            (self.0 & !ORIGIN_FLAG) >> OBSERVATION_BITS,
            (self.0 & OBSERVATION_MASK) as usize,
        ))
    }
}

/// The bit that marks a [`LandmarkKey::of_origin`] key.
const ORIGIN_FLAG: u64 = 1 << 63;
/// Bits of the observation index in a [`LandmarkKey::of_origin`] key.
const OBSERVATION_BITS: u32 = 23;
/// The observation index's bits of a [`LandmarkKey::of_origin`] key.
const OBSERVATION_MASK: u64 = (1 << OBSERVATION_BITS) - 1;
/// The largest step of a [`LandmarkKey::of_origin`] key, as a mask.
const STEP_MASK: u64 = (1 << (63 - OBSERVATION_BITS)) - 1;

/// The number; a [`LandmarkKey::of_origin`] key as `sSTEPoOBSERVATION` (`s636o0`: the first
/// observation of step 636).
impl std::fmt::Display for LandmarkKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.origin() {
            Some((step, observation)) => write!(f, "s{step}o{observation}"),
            None => write!(f, "{}", self.0),
        }
    }
}

/// The data-association decision a back end took for one observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Decision {
    /// The observation updated the landmark with this key.
    Matched(LandmarkKey),
    /// The observation started the landmark with this key.
    New(LandmarkKey),
    /// The observation was not used (ambiguous, an outlier, or outside the map's mode).
    Rejected,
}

/// Object-safe form of [`OnlineSlam`] with boxed errors, implemented for every
/// `OnlineSlam`, so a `Vec<Box<dyn DynOnlineSlam>>` can hold different back ends.
/// Its methods carry a `dyn_` prefix so that they never clash with [`OnlineSlam`]'s
/// when both traits are in scope.
pub trait DynOnlineSlam {
    /// See [`OnlineSlam::name`].
    fn dyn_name(&self) -> &str;
    /// See [`OnlineSlam::step`].
    fn dyn_step(&mut self, step: &Step) -> Result<(), BoxError>;
    /// See [`OnlineSlam::estimate`].
    fn dyn_estimate(&self) -> Estimate;
    /// See [`OnlineSlam::decisions`].
    fn dyn_decisions(&self) -> Option<Vec<Decision>>;
    /// See [`OnlineSlam::decision_history`].
    fn dyn_decision_history(&self) -> Option<Vec<(usize, Vec<Decision>)>>;
}

impl<T: OnlineSlam> DynOnlineSlam for T {
    fn dyn_name(&self) -> &str {
        OnlineSlam::name(self)
    }
    fn dyn_step(&mut self, step: &Step) -> Result<(), BoxError> {
        OnlineSlam::step(self, step).map_err(|e| Box::new(e) as BoxError)
    }
    fn dyn_estimate(&self) -> Estimate {
        OnlineSlam::estimate(self)
    }
    fn dyn_decisions(&self) -> Option<Vec<Decision>> {
        OnlineSlam::decisions(self)
    }
    fn dyn_decision_history(&self) -> Option<Vec<(usize, Vec<Decision>)>> {
        OnlineSlam::decision_history(self)
    }
}

/// Run every step of `log` through `slam` and return the final estimate. The first
/// failing step stops the run; the error says which step it was.
pub fn run_log<S: DynOnlineSlam + ?Sized>(slam: &mut S, log: &Log) -> Result<Estimate, BoxError> {
    run_log_with(slam, log, |_, _| Ok(()))
}

/// [`run_log`], calling `after(i, slam)` once step `i` is done (a progress bar, a decision
/// log, a checkpoint every k steps); an error from `after` stops the run.
pub fn run_log_with<S, F>(slam: &mut S, log: &Log, after: F) -> Result<Estimate, BoxError>
where
    S: DynOnlineSlam + ?Sized,
    F: FnMut(usize, &S) -> Result<(), BoxError>,
{
    run_log_from(slam, log, 0, after)
}

/// [`run_log_with`] from step `first` on: for an estimator resumed from a state file saved
/// after `first` steps of `log` ([`Checkpoint::steps_done`]). A `first` past the end runs
/// no step.
pub fn run_log_from<S, F>(slam: &mut S, log: &Log, first: usize, mut after: F) -> Result<Estimate, BoxError>
where
    S: DynOnlineSlam + ?Sized,
    F: FnMut(usize, &S) -> Result<(), BoxError>,
{
    for (i, step) in log.steps.iter().enumerate().skip(first) {
        slam.dyn_step(step)
            .map_err(|e| -> BoxError { format!("{}: step {i} (t = {}): {e}", slam.dyn_name(), step.time).into() })?;
        after(i, slam)?;
    }
    Ok(slam.dyn_estimate())
}

/// An online estimator whose whole state can be saved to a [`crate::persist::StateFile`] and
/// resumed: a run stopped after step k and resumed from the file continues bit for bit as
/// the uninterrupted run. What a file cannot hold (the association strategy objects) the
/// caller passes back in as [`Checkpoint::Resources`]; the back end checks they fit.
pub trait Checkpoint: OnlineSlam + Sized {
    /// The serializable state: the payload of the state file.
    type State: serde::Serialize + serde::de::DeserializeOwned;
    /// What resuming needs besides the file (e.g. the associator, rebuilt by name).
    type Resources;
    /// Layout version of [`Checkpoint::State`]; raise it whenever the layout changes.
    const STATE_VERSION: u32;
    /// The back-end names ([`OnlineSlam::name`]) this type writes and reads.
    const BACKENDS: &'static [&'static str];

    /// Number of steps consumed so far.
    fn steps_done(&self) -> u64;

    /// A copy of the whole state.
    fn checkpoint(&self) -> Result<Self::State, Self::Error>;

    /// The estimator a state was taken from, with `resources` for what the file cannot hold.
    fn restore(state: Self::State, resources: Self::Resources) -> Result<Self, Self::Error>;

    /// How this back end reports a state-file error.
    fn state_error(error: crate::CoreError) -> Self::Error;

    /// The state file as JSON bytes (checked to read back).
    fn state_bytes(&self) -> Result<Vec<u8>, Self::Error> {
        let file =
            crate::persist::StateFile::new(self.name(), Self::STATE_VERSION, self.steps_done(), self.checkpoint()?);
        file.encode().map_err(Self::state_error)
    }

    /// Save the state to `path`, atomically ([`crate::persist::write_atomic`]).
    fn save_state(&self, path: &std::path::Path) -> Result<(), Self::Error> {
        let bytes = self.state_bytes()?;
        crate::persist::write_atomic(path, &bytes).map_err(Self::state_error)
    }

    /// Resume from state-file bytes (`source` names them in errors).
    fn resume_bytes(bytes: &[u8], source: &str, resources: Self::Resources) -> Result<Self, Self::Error> {
        let expected = crate::persist::Expected {
            backends: Self::BACKENDS,
            version: Self::STATE_VERSION,
        };
        let file =
            crate::persist::StateFile::<Self::State>::decode(bytes, source, expected).map_err(Self::state_error)?;
        let resumed = Self::restore(file.payload, resources)?;
        if resumed.name() != file.backend || resumed.steps_done() != file.steps {
            return Err(Self::state_error(crate::CoreError::StateFile {
                path: source.into(),
                reason: format!(
                    "header says `{}` after {} steps, payload is `{}` after {} steps",
                    file.backend,
                    file.steps,
                    resumed.name(),
                    resumed.steps_done()
                ),
            }));
        }
        Ok(resumed)
    }

    /// Resume from the state file at `path`.
    fn resume(path: &std::path::Path, resources: Self::Resources) -> Result<Self, Self::Error> {
        let bytes = crate::persist::read_file(path).map_err(Self::state_error)?;
        Self::resume_bytes(&bytes, &path.display().to_string(), resources)
    }
}

/// Object-safe form of [`Checkpoint`]'s saving half, for code that holds a back end as a
/// trait object (`Box<dyn DynCheckpoint>`) and saves whichever back end it runs.
pub trait DynCheckpoint: DynOnlineSlam {
    /// See [`Checkpoint::steps_done`].
    fn dyn_steps_done(&self) -> u64;
    /// See [`Checkpoint::save_state`].
    fn dyn_save_state(&self, path: &std::path::Path) -> Result<(), BoxError>;
}

impl<T: Checkpoint> DynCheckpoint for T {
    fn dyn_steps_done(&self) -> u64 {
        self.steps_done()
    }
    fn dyn_save_state(&self, path: &std::path::Path) -> Result<(), BoxError> {
        self.save_state(path).map_err(|e| Box::new(e) as BoxError)
    }
}
