//! The back ends `slam run --backend NAME` can build. Each back-end crate adds one arm to
//! [`build`] and its name to [`BACKENDS`].

use slam::core::{DynOnlineSlam, Log};

/// Settings shared by every back end's constructor; each back end adds the knobs it takes
/// (a seed for particle sampling, an association strategy, ...). Dead reckoning takes none.
#[derive(Debug, Clone, Default)]
pub struct BackendOptions {
    /// Data-association strategy (`slam::assoc::STRATEGIES`); `None` means known ids.
    pub assoc: Option<String>,
    /// Seed of a random association strategy (`ml-sampled`).
    pub seed: u64,
}

impl BackendOptions {
    /// The association strategy these options name (known ids by default).
    pub fn associator(&self) -> Result<Box<dyn slam::assoc::Associator>, String> {
        slam::assoc::by_name(self.assoc.as_deref().unwrap_or("known"), self.seed).map_err(|e| e.to_string())
    }
}

/// The names [`build`] accepts.
pub const BACKENDS: &[&str] = &["odometry", "ekf"];

/// Build the back end `name` for `log` (its motion and measurement models, its start).
pub fn build(name: &str, log: &Log, options: &BackendOptions) -> Result<Box<dyn DynOnlineSlam>, String> {
    match name {
        "odometry" => Ok(Box::new(slam::sim::DeadReckoning::for_log(log))),
        "ekf" => slam::ekf::EkfSlam::from_log(log, options.associator()?, slam::ekf::EkfConfig::default())
            .map(|f| Box::new(f) as Box<dyn DynOnlineSlam>)
            .map_err(|e| e.to_string()),
        other => Err(format!("unknown back end `{other}` (known: {})", BACKENDS.join(", "))),
    }
}
