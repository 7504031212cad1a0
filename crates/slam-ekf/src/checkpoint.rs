//! Saving and resuming EKF SLAM ([`slam_core::Checkpoint`]): the whole state (mean,
//! covariance entries and capacity, landmark keys, path, last report, candidate tracker),
//! the models, the settings and the association strategy's own state go into the state
//! file; the strategy object itself is passed back in on resume and checked by name.
//!
//! The update buffers ([`crate::update`]'s scratch) are not saved: every update clears and
//! refills them before reading, so they carry nothing from one step to the next.

use serde::{Deserialize, Serialize};
use slam_assoc::{Associator, AssociatorState, CandidateTracker};
use slam_core::{Checkpoint, CoreError, EstimatedPose, MeasurementModelKind, MotionModel, MotionModelKind, Pose2};

use crate::config::{EkfConfig, Mode};
use crate::covariance::Covariance;
use crate::error::{EkfError, Result};
use crate::filter::{EkfSlam, EkfState, LandmarkSlot, UpdateReport};
use crate::update::UpdateScratch;

/// The covariance as stored: its size, its reserved capacity and its `dim x dim` entries
/// row-major (all of them, so even a last-bit asymmetry survives).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CovarianceRecord {
    /// Size of the matrix.
    pub dim: usize,
    /// Reserved rows and columns ([`Covariance::capacity`]).
    pub capacity: usize,
    /// The entries, row-major.
    pub entries: Vec<f64>,
}

/// The payload of an EKF state file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EkfCheckpoint {
    /// The motion model.
    pub(crate) motion: MotionModelKind,
    /// The measurement model.
    pub(crate) measurement: MeasurementModelKind,
    /// Name of the association strategy ([`Associator::name`]).
    pub(crate) associator: String,
    /// Its mutable state ([`Associator::state`]).
    pub(crate) associator_state: AssociatorState,
    /// The settings.
    pub(crate) config: EkfConfig,
    /// SLAM, localization or mapping.
    pub(crate) mode: Mode,
    /// State mean `(x, y, theta, l1x, l1y, ...)`.
    pub(crate) mean: Vec<f64>,
    /// Joint covariance.
    pub(crate) covariance: CovarianceRecord,
    /// Landmarks in state order.
    pub(crate) landmarks: Vec<LandmarkSlot>,
    /// Key of the next new landmark.
    pub(crate) next_key: usize,
    /// Time of the last step.
    pub(crate) time: f64,
    /// Steps applied.
    pub(crate) steps: usize,
    /// The last step's predicted pose, the first estimate of the next motion Jacobian.
    pub(crate) prior_pose: Pose2,
    /// The pose after every step.
    pub(crate) path: Vec<EstimatedPose>,
    /// What the last step did.
    pub(crate) report: UpdateReport,
    /// Landmark candidate bookkeeping.
    pub(crate) tracker: Option<CandidateTracker>,
}

fn state_error(reason: impl Into<String>) -> EkfError {
    EkfError::State(CoreError::StateFile {
        path: "ekf state".into(),
        reason: reason.into(),
    })
}

fn covariance_record(cov: &Covariance) -> CovarianceRecord {
    CovarianceRecord {
        dim: cov.dim(),
        capacity: cov.capacity(),
        entries: cov.to_dense(),
    }
}

fn covariance_from(record: &CovarianceRecord) -> Result<Covariance> {
    let n = record.dim;
    if record.entries.len() != n * n || record.capacity < n {
        return Err(state_error(format!(
            "covariance of size {n} (capacity {}) has {} entries",
            record.capacity,
            record.entries.len()
        )));
    }
    let mut cov = Covariance::zeros(n, record.capacity);
    for (i, v) in record.entries.iter().enumerate() {
        cov.set(i / n, i % n, *v);
    }
    Ok(cov)
}

impl EkfCheckpoint {
    /// Check the sizes agree, so a resumed filter cannot index out of its state.
    fn check(&self) -> Result<()> {
        let n = 3 + 2 * self.landmarks.len();
        if self.mean.len() != n || self.covariance.dim != n {
            return Err(state_error(format!(
                "{} landmarks need a mean and covariance of size {n}, found {} and {}",
                self.landmarks.len(),
                self.mean.len(),
                self.covariance.dim
            )));
        }
        if self.path.is_empty() {
            return Err(state_error("the path is empty (it always holds the start pose)"));
        }
        if let Some(bad) = self.landmarks.iter().find(|l| l.key.index() >= self.next_key) {
            return Err(state_error(format!(
                "landmark key {} is not below the next key {}",
                bad.key, self.next_key
            )));
        }
        self.motion.validate().map_err(EkfError::State)?;
        slam_core::MeasurementModel::validate(&self.measurement).map_err(EkfError::State)?;
        Ok(())
    }
}

impl Checkpoint for EkfSlam {
    type State = EkfCheckpoint;
    /// The association strategy, rebuilt (e.g. by [`slam_assoc::by_name`]) with the name it
    /// had when saved.
    type Resources = Box<dyn Associator>;
    const STATE_VERSION: u32 = 1;
    const BACKENDS: &'static [&'static str] = &["ekf"];

    fn steps_done(&self) -> u64 {
        self.state.steps as u64
    }

    /// Fails for a filter built from model objects ([`EkfSlam::new`]): only models given as
    /// data ([`EkfSlam::for_log`]) can be written to the file.
    fn checkpoint(&self) -> Result<EkfCheckpoint> {
        let (motion, measurement) = self.model_kinds.ok_or_else(|| {
            state_error(
                "a filter built from model objects (EkfSlam::new) cannot be saved; build it with EkfSlam::for_log",
            )
        })?;
        let st = &self.state;
        Ok(EkfCheckpoint {
            motion,
            measurement,
            associator: self.associator.name().to_string(),
            associator_state: self.associator.state(),
            config: self.config.clone(),
            mode: self.mode.clone(),
            mean: st.mean.clone(),
            covariance: covariance_record(&st.cov),
            landmarks: st.landmarks.clone(),
            next_key: st.next_key,
            time: st.time,
            steps: st.steps,
            prior_pose: st.prior_pose,
            path: st.path.clone(),
            report: st.report.clone(),
            tracker: st.tracker.clone(),
        })
    }

    fn restore(saved: EkfCheckpoint, mut associator: Box<dyn Associator>) -> Result<Self> {
        saved.check()?;
        slam_assoc::restore_associator(associator.as_mut(), &saved.associator, &saved.associator_state).map_err(
            |source| EkfError::Associator {
                what: "state file",
                source,
            },
        )?;
        let cov = covariance_from(&saved.covariance)?;
        Ok(EkfSlam {
            motion: Box::new(saved.motion),
            measurement: Box::new(saved.measurement),
            associator,
            config: saved.config,
            mode: saved.mode,
            state: EkfState {
                mean: saved.mean,
                cov,
                landmarks: saved.landmarks,
                next_key: saved.next_key,
                time: saved.time,
                steps: saved.steps,
                prior_pose: saved.prior_pose,
                path: saved.path,
                report: saved.report,
                tracker: saved.tracker,
                scratch: UpdateScratch::default(),
            },
            model_kinds: Some((saved.motion, saved.measurement)),
        })
    }

    fn state_error(error: CoreError) -> EkfError {
        EkfError::State(error)
    }
}
