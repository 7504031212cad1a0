//! Graph SLAM: the whole path and map as a (sparse) least-squares problem.
//!
//! The nonlinear back end follows the factor-graph formulation of Dellaert & Kaess,
//! *Factor graphs for robot perception* (2017), and the g2o file conventions
//! (Kümmerle et al., *g2o: a general framework for graph optimization*, ICRA 2011):
//!
//! - [`variable`]: the [`Variable`] trait (tangent dimension, retraction, local
//!   coordinates) for SE(2), SE(3), R^2 and R^3;
//! - [`key`]: typed variable keys ([`PoseKey`], [`PointKey`], [`Pose3Key`],
//!   [`Point3Key`], any of them as a [`Key`]) and values ([`Var`]);
//! - [`values`]: [`Values`], the estimate of every variable;
//! - [`noise`]: [`Information`] matrices of any size and their square roots (whitening);
//! - [`factor`]: [`Factor`]s of any arity (SE(2) and SE(3) priors and between factors,
//!   pose-landmark, range-bearing, range-bearing-elevation) and [`FactorModel`], the
//!   extension point for a user's own factor;
//! - [`conformance`]: the finite-difference checks every variable and factor passes;
//! - [`robust`]: [`RobustKernel`]s applied by IRLS;
//! - [`gnc`]: [`GraduatedNonConvexity`] (GNC with Geman-McClure and TLS surrogates);
//! - [`consistency`]: pairwise consistency of loop closures with the odometry;
//! - [`outliers`]: random outlier loop closures and rejection statistics;
//! - [`graph`]: [`Graph`], factors plus fixed variables;
//! - [`incremental`]: [`IncrementalSmoother`], incremental smoothing on a Bayes tree (iSAM2);
//! - [`optimizer`]: the [`Optimizer`] trait, [`GaussNewton`] and [`LevenbergMarquardt`] on
//!   sparse normal equations;
//! - [`init`]: odometry and chordal initial values (LAGO-style for SE(2), the chordal
//!   relaxation with SO(3) projection for SE(3));
//! - [`mod@marginals`]: marginal covariances from the sparse factorization;
//! - [`io`]: g2o (2-D and 3-D), TORO and iSAM reading and writing, format detection, TUM
//!   trajectories.
//!
//! ```
//! use slam_graph::{Factor, Graph, Information, LevenbergMarquardt, Optimizer, OptimizerParams, PoseKey, Values};
//! use slam_core::Pose2;
//! let info = Information::isotropic(3, 0.1, "odometry").unwrap();
//! let mut graph = Graph::new();
//! graph.add_factor(Factor::between(PoseKey(0), PoseKey(1), Pose2::new(1.0, 0.0, 0.0), info).unwrap());
//! let mut values = Values::new();
//! values.insert(PoseKey(0), Pose2::identity());
//! values.insert(PoseKey(1), Pose2::new(0.5, 0.3, 0.2));
//! let result = LevenbergMarquardt::new(OptimizerParams::default()).optimize(&graph, values).unwrap();
//! let p1 = result.values.get(PoseKey(1)).unwrap();
//! assert!((p1.x - 1.0).abs() < 1e-9 && p1.y.abs() < 1e-9);
//! ```

mod block_cholesky;
mod chordal3;
pub mod conformance;
pub mod consistency;
pub mod error;
pub mod factor;
mod factors;
pub mod gnc;
pub mod graph;
pub mod incremental;
pub mod init;
pub mod io;
pub mod key;
pub mod linear;
pub mod marginals;
pub mod noise;
pub mod online;
pub mod optimizer;
pub mod outliers;
mod problem;
pub mod robust;
mod sparse;
pub mod values;
pub mod variable;

pub use consistency::ConsistencyParams;
pub use error::{GraphError, Result};
pub use factor::{CustomFactor, Factor, FactorModel, Linearization, Measurement, Vars};
pub use factors::sensor::SensorFactor;
pub use gnc::{GncParams, GncResult, GncStart, GraduatedNonConvexity, InlierThreshold, Robustify, Surrogate};
pub use graph::Graph;
pub use incremental::{IncrementalParams, IncrementalSmoother, UpdateResult};
pub use key::{Key, Point3Key, PointKey, Pose3Key, PoseKey, Var, VarAccess, VariableKey};
pub use marginals::{MarginalSolver, Marginals, marginals};
pub use noise::{Information, InformationRepair};
pub use optimizer::{
    Damping, GaussNewton, IterationObserver, IterationRecord, LevenbergMarquardt, OptimizationResult, Optimizer,
    OptimizerParams, Termination, Verdict,
};
pub use outliers::{Classification, InjectedOutliers, OutlierCount, OutlierParams, inject_outliers};
pub use problem::Gauge;
pub use robust::RobustKernel;
pub use values::Values;
pub use variable::Variable;
