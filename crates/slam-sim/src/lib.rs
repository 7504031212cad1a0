//! Simulation, public-dataset loaders, metrics and exports.
//!
//! The simulator, loaders and metrics arrive with the simulator issue.
