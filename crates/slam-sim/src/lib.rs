//! # slam-sim
//!
//! Everything the SLAM back ends are tested and compared on:
//!
//! - [`simulator`], [`world`], [`sensor`], [`noise`]: a robot with a motion model and
//!   control noise in a world of point landmarks, a sensor with field of view, range, noise,
//!   misses, clutter and known or unknown association, recorded as a [`slam_core::Log`];
//! - [`scenarios`]: the named scenarios `classroom`, `loop`, `city[:N]` and `clutter`;
//! - [`montecarlo`]: N seeds in parallel, deterministic per seed;
//! - [`datasets`]: the public datasets (Freiburg course, UTIAS MRCLAM, Victoria Park raw and
//!   iSAM, City Trees) loaded into `Log`s;
//! - [`dead_reckoning`]: the odometry-only baseline ([`DeadReckoning`], an
//!   [`slam_core::OnlineSlam`]);
//! - [`metrics`] and [`evaluation`]: ATE, RPE, landmark RMSE (by id, or by one-to-one
//!   assignment when the ids are the back end's own), NEES/NIS with chi-square bounds;
//! - [`decisions`]: a log's ids withheld from the back end, and every association decision
//!   judged against them (correct, wrong, new, rejected; over time and per id);
//! - [`export`]: TUM, CSV, JSON and SVG output;
//! - `test_support` (cargo feature `test-support`): helpers shared by the back ends'
//!   state-file tests.
//!
//! ```
//! use slam_sim::{DeadReckoning, Scenario, evaluate};
//! let log = Scenario::Loop.generate(7).unwrap();
//! let mut dr = DeadReckoning::for_log(&log);
//! let estimate = slam_core::run_log(&mut dr, &log).unwrap();
//! let metrics = evaluate(&log, &estimate);
//! assert!(metrics.ate_rmse.unwrap() > 0.0);
//! ```

pub mod datasets;
pub mod dead_reckoning;
pub mod decisions;
pub mod error;
pub mod evaluation;
pub mod export;
pub mod metrics;
pub mod montecarlo;
pub mod noise;
pub mod scenarios;
pub mod sensor;
pub mod simulator;
pub mod world;

#[cfg(feature = "test-support")]
pub mod test_support;

pub use datasets::Dataset;
pub use dead_reckoning::DeadReckoning;
pub use decisions::{DecisionLog, DecisionSummary, Verdict, withhold_ids};
pub use error::{Result, SimError};
pub use evaluation::{Evaluation, LandmarkMatching, ate_alignment, evaluate, evaluate_with, transformed};
pub use montecarlo::monte_carlo;
pub use noise::Noise;
pub use scenarios::Scenario;
pub use sensor::{Sensor, Visibility};
pub use simulator::{ControlNoiseOn, Driver, Replay, Robot, Sensing, SimulatedRun, Simulation};
pub use world::World;
