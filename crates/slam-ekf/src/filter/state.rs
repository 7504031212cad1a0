//! What the EKF filter holds and reports: its landmark slots, the outcome of each
//! observation, the step's update report, and the state that changes as it runs.

use serde::{Deserialize, Serialize};
use slam_assoc::{Association, CandidateTracker};
use slam_core::{EstimatedPose, LandmarkId, LandmarkKey, Point2, Pose2};

use crate::covariance::Covariance;
use crate::update::UpdateScratch;

/// A landmark in the state vector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkSlot {
    /// The filter's stable key (what associators return).
    pub key: LandmarkKey,
    /// The id of the observation that created it, or of the known map.
    pub id: Option<LandmarkId>,
    /// The landmark's position when it was initialized: the linearization point of its
    /// measurement Jacobians under [`crate::Linearization::FirstEstimates`].
    pub first_estimate: Point2,
}

/// The result of one observation in the last update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObservationOutcome {
    /// Index of the observation in its step.
    pub observation: usize,
    /// What association decided (for `Landmark`, the key).
    pub association: Association,
    /// Normalized innovation squared `nu^T S^-1 nu` of an associated observation.
    pub nis: Option<f64>,
    /// The key of the landmark the observation updated (`Landmark`) or created (`New`);
    /// `None` when it was rejected. With these keys as ids, a log carries the filter's
    /// data association to another back end (e.g. a graph smoother).
    #[serde(default)]
    pub landmark: Option<LandmarkKey>,
}

/// What the last step did: per-observation outcomes and the joint NIS of the batched
/// update (chi-square with `dof` degrees of freedom when the filter is consistent).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateReport {
    /// One entry per observation.
    pub outcomes: Vec<ObservationOutcome>,
    /// `nu^T S^-1 nu` of all associated observations together.
    pub joint_nis: f64,
    /// Degrees of freedom of `joint_nis` (2 per associated observation).
    pub dof: usize,
}

/// Everything that changes as the filter runs; compared bit for bit by the tests that
/// check a rejected step changes nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfState {
    pub(crate) mean: Vec<f64>,
    pub(crate) cov: Covariance,
    pub(crate) landmarks: Vec<LandmarkSlot>,
    pub(crate) next_key: usize,
    pub(crate) time: f64,
    pub(crate) steps: usize,
    /// The pose predicted for the last step before its update (`x_k|k-1`), the first
    /// estimate of the next motion Jacobian.
    pub(crate) prior_pose: Pose2,
    pub(crate) path: Vec<EstimatedPose>,
    pub(crate) report: UpdateReport,
    pub(crate) tracker: Option<CandidateTracker>,
    pub(crate) scratch: UpdateScratch,
}

impl EkfState {
    /// The state mean `(x, y, theta, l1x, l1y, ...)`.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The joint covariance.
    pub fn covariance(&self) -> &Covariance {
        &self.cov
    }

    /// The landmarks, in state order.
    pub fn landmarks(&self) -> &[LandmarkSlot] {
        &self.landmarks
    }
}
