//! # slam
//!
//! One facade over the SLAM toolkit's crates, so a user depends on one package:
//!
//! | module | crate | what it holds |
//! |---|---|---|
//! | [`core`] | `slam-core` | SE(2) geometry, Gaussians, motion and measurement models, `Log`/`Estimate`, `OnlineSlam` |
//! | [`assoc`] | `slam-assoc` | data association strategies |
//! | [`ekf`] | `slam-ekf` | EKF SLAM |
//! | [`fastslam`] | `slam-fastslam` | FastSLAM 1.0 and 2.0 |
//! | [`graph`] | `slam-graph` | graph SLAM, g2o I/O |
//! | [`sim`] | `slam-sim` | simulator, dataset loaders, metrics, exports |
//!
//! [`smoothing`] combines two back ends: EKF SLAM decides the association and graph SLAM
//! smooths the whole path ([`smoothing::EkfAssociatedGraph`]).
//!
//! ```
//! use slam::core::{Pose2, Point2};
//! let robot = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
//! let seen = robot.transform_to(&Point2::new(1.0, 5.0));
//! assert!((seen.x - 3.0).abs() < 1e-12 && seen.y.abs() < 1e-12);
//! ```

// `slam::...` paths resolve inside this crate too, as in the command-line tool's modules.
extern crate self as slam;

pub use slam_assoc as assoc;
pub use slam_core as core;
pub use slam_ekf as ekf;
pub use slam_fastslam as fastslam;
pub use slam_graph as graph;
pub use slam_sim as sim;

pub use slam_core::datasets;

pub mod backends;
pub mod smoothing;

/// The `slam` command-line tool (feature `cli`): public for the binary and the fuzz target
/// of its argument parser, not a stable API.
#[cfg(feature = "cli")]
#[doc(hidden)]
pub mod cli;

#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
