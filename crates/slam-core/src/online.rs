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
}

/// Run every step of `log` through `slam` and return the final estimate. The first
/// failing step stops the run; the error says which step it was.
pub fn run_log<S: DynOnlineSlam + ?Sized>(slam: &mut S, log: &Log) -> Result<Estimate, BoxError> {
    for (i, step) in log.steps.iter().enumerate() {
        slam.dyn_step(step)
            .map_err(|e| -> BoxError { format!("{}: step {i} (t = {}): {e}", slam.dyn_name(), step.time).into() })?;
    }
    Ok(slam.dyn_estimate())
}
