//! # slam-ekf
//!
//! EKF SLAM: the robot pose and every landmark in one joint Gaussian with a dense
//! covariance ([`Covariance`], row-major with reserved capacity). [`EkfSlam`] implements
//! [`slam_core::OnlineSlam`]:
//!
//! - prediction touches only the pose block and the pose-landmark cross covariances, O(n);
//! - the update of all observations of a step is one batched update that reads only the
//!   pose and paired landmark columns for `P H^T` and applies the exactly symmetric
//!   rank-2k form `P -= V V^T` (equal to the Joseph form for the optimal gain), O(k n^2);
//! - new landmarks come from the inverse measurement model with cross covariances
//!   `G_x P_x,:`, written in place while the reserved capacity lasts;
//! - association is any [`slam_assoc::Associator`] (the filter supplies the joint
//!   innovation covariance to JCBB); landmark candidates are optional ([`EkfConfig`]);
//! - localization-only ([`EkfSlam::with_known_map`]) and mapping-only
//!   ([`EkfSlam::with_known_poses`]) are configurations of the same filter;
//! - [`EkfSlam::last_report`] gives the NIS of every update;
//! - a step rejected for bad input leaves the state ([`EkfSlam::state`]) unchanged;
//! - [`slam_core::Checkpoint`]: the whole filter saves to a state file ([`EkfCheckpoint`])
//!   and resumes bit for bit;
//! - [`MultiHypothesisEkf`]: a bank of filters, one per data-association hypothesis, branched
//!   on the alternatives inside the gate and weighted by the step likelihood of each
//!   (multiple hypothesis tracking; Reid 1979, Cox & Leonard 1994).

mod checkpoint;
pub mod config;
pub mod covariance;
pub mod error;
mod filter;
mod hypotheses;
mod innovation;
mod noise;
mod predict;
mod update;

pub use checkpoint::{CovarianceRecord, EkfCheckpoint};
pub use config::{EkfConfig, Linearization, Mode, UpdateMode};
pub use covariance::Covariance;
pub use error::{EkfError, Result};
pub use filter::{EkfSlam, EkfState, LandmarkSlot, ObservationOutcome, PreparedStep, UpdateReport};
pub use hypotheses::{AssociatorSource, HypothesisConfig, MultiHypothesisEkf};
