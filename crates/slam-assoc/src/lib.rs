//! # slam-assoc
//!
//! Data association for SLAM: which observation belongs to which landmark, or to a new
//! one. Every strategy implements one [`Associator`] trait, called with an
//! [`AssociationProblem`] (the observations of a step and, per candidate landmark, the
//! predicted measurement and innovation covariance; for JCBB optionally the back end's
//! [`JointInnovation`]). EKF SLAM, FastSLAM (per particle) and a graph front end all call
//! it, so a strategy is swapped with one line:
//!
//! - [`KnownIds`]: the observation's id; [`GatedKnownIds`] rejects an id its landmark's
//!   chi-square gate refuses (a misread);
//! - [`NearestNeighbor`]: Euclidean distance in measurement space, gated;
//! - [`Mahalanobis`]: individual compatibility against a chi-square [`Gate`];
//! - [`Gnn`]: one-to-one minimum total Mahalanobis distance ([`min_cost_assignment`]);
//! - [`Jcbb`]: joint compatibility branch and bound (Neira & Tardos 2001), with the back
//!   end's joint covariance ([`SharedPoseInnovation`] when landmarks share only the pose);
//! - [`MaximumLikelihood`]: the most likely landmark or a new one below `p0`, or sampled;
//! - [`by_name`]: any of them from its command-line name ([`STRATEGIES`]);
//! - [`CandidateTracker`]: provisional landmarks confirmed after k sightings, dropped when
//!   missed m times in view.
//!
//! Innovations go through [`slam_core::MeasurementModel::innovation`], which wraps angles,
//! so a bearing of `pi - 0.01` and a predicted `-pi + 0.01` are 0.02 rad apart.

pub mod assignment;
pub mod candidates;
pub mod chi2;
pub mod error;
pub mod gate;
pub mod gnn;
pub mod jcbb;
pub mod known;
pub mod likelihood;
pub mod mahalanobis;
pub mod named;
pub mod nearest;
pub mod problem;
pub mod shared_pose;

pub use assignment::min_cost_assignment;
pub use candidates::{CandidatePolicy, CandidateTracker, TrackStatus, TrackerEvents};
pub use chi2::chi_square_quantile;
pub use error::{AssocError, Result};
pub use gate::Gate;
pub use gnn::Gnn;
pub use jcbb::Jcbb;
pub use known::{GatedKnownIds, KNOWN_ID_OUTLIER_PROBABILITY, KnownIds};
pub use likelihood::{LikelihoodSelection, MaximumLikelihood};
pub use mahalanobis::Mahalanobis;
pub use named::{NewLandmarkLikelihood, STRATEGIES, Strategy, by_name};
pub use nearest::NearestNeighbor;
pub use problem::{
    Association, AssociationProblem, Associator, AssociatorState, Candidate, JointInnovation, MEASUREMENT_DIM, Pairing,
    PairwiseDistances, check_resumed_strategy, restore_associator,
};
pub use shared_pose::{OnePose, PoseCorrelation, SharedPoseInnovation, SharedPoseTerm};
pub use slam_core::LandmarkKey;
