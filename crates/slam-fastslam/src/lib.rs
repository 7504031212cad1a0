//! # slam-fastslam
//!
//! FastSLAM 1.0 and 2.0 (Montemerlo et al., AAAI 2002 and IJCAI 2003): a particle filter
//! over robot paths in which every particle carries its own map of independent 2x2
//! landmark EKFs. The maps are persistent trees shared between particles
//! ([`PersistentMap`]), so resampling copies pointers and an update copies O(log n) nodes.
//!
//! - [`FastSlam`]: the filter, an [`slam_core::OnlineSlam`]; [`FastSlamConfig`] its settings;
//! - [`Resampling`]: systematic, stratified, residual and multinomial resampling on
//!   log-weights;
//! - [`PersistentMap`]: the copy-on-write landmark tree;
//! - [`Path`]: a particle's path, shared with its ancestors;
//! - [`FastSlamCheckpoint`]: the filter's state file ([`slam_core::Checkpoint`]), each shared
//!   map node and path pose stored once.

mod association;
pub mod checkpoint;
pub mod config;
pub mod error;
mod evidence;
pub mod filter;
mod grid;
pub mod landmark;
mod merge;
pub mod particle;
pub mod path;
mod proposal;
pub mod resample;
mod sampling;
pub mod tree;

pub use checkpoint::{FastSlamCheckpoint, ParticleRecord};
pub use config::{CandidateSearch, ExistenceModel, FastSlamConfig, Variant};
pub use error::{FastSlamError, Result};
pub use filter::{FastSlam, PARALLEL_MIN_WORK};
pub use landmark::LandmarkFilter;
pub use particle::{AssociatorFactory, Particle};
pub use path::Path;
pub use resample::{Resampling, effective_sample_size, log_sum_exp, normalize_log_weights};
pub use tree::PersistentMap;
