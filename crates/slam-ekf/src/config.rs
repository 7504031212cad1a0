//! Configuration of the filter: capacity, landmark candidates, mode.

use serde::{Deserialize, Serialize};
use slam_assoc::CandidatePolicy;
use slam_core::{FieldOfView, Pose2};

/// What the filter estimates: both pose and map (SLAM), or one of them with the other
/// known. The same filter handles all three: a known quantity simply has zero covariance
/// and no correlation, so the update's Kalman gain for it vanishes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Mode {
    /// Estimate pose and map.
    Slam,
    /// Localization in a known map: the landmarks are given with zero covariance, and
    /// observations of unknown landmarks are ignored.
    Localization,
    /// Mapping with known poses: step `k` (0-based) puts the robot at `poses[k]` with zero
    /// covariance instead of predicting with the control.
    Mapping {
        /// The pose at the end of every step.
        poses: Vec<Pose2>,
    },
}

/// How the observations of one step update the state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum UpdateMode {
    /// One batched update of all associated observations, linearized at the prediction:
    /// one pass over the covariance per step.
    #[default]
    Batched,
    /// One update per observation, each relinearized at the state its predecessors
    /// corrected (less linearization error, one pass over the covariance per observation).
    Sequential,
}

/// Where the filter evaluates its Jacobians.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Linearization {
    /// At the current estimate: the motion Jacobian at the corrected pose, measurement
    /// Jacobians at the predicted pose and the current landmark means (the standard EKF).
    Current,
    /// First estimates (FEJ-EKF; Huang, Mourikis & Roumeliotis, ISER 2008): the motion
    /// Jacobian between the previous and the new prediction
    /// ([`slam_core::MotionModel::first_estimates_pose_jacobian`]) and every measurement
    /// Jacobian at the landmark's first estimate, its position when it was initialized.
    /// The residuals still use the current estimate. This keeps the global pose
    /// unobservable, as it is, so the covariance does not shrink along it and the filter
    /// stays consistent over long runs, where the standard EKF grows overconfident.
    #[default]
    FirstEstimates,
}

/// Settings of [`crate::EkfSlam`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EkfConfig {
    /// Landmarks to reserve covariance room for up front (more are added with 1.5x growth).
    pub reserve_landmarks: usize,
    /// Landmark candidates: new landmarks provisional until confirmed, dropped when missed.
    pub candidates: Option<CandidatePolicy>,
    /// The sensor's view, for counting misses (needed when `candidates` drops on misses).
    pub view: Option<FieldOfView>,
    /// Batched or sequential update.
    pub update: UpdateMode,
    /// Where the Jacobians are evaluated.
    pub linearization: Linearization,
}

impl Default for EkfConfig {
    fn default() -> Self {
        Self {
            reserve_landmarks: 64,
            candidates: None,
            view: None,
            update: UpdateMode::Batched,
            linearization: Linearization::default(),
        }
    }
}
