//! The settings of the graph front end ([`GraphSlamConfig`]): the solver, batch or
//! incremental solving, and where the association gate's drift term starts.

use serde::{Deserialize, Serialize};

use crate::incremental::IncrementalParams;
use crate::optimizer::OptimizerParams;
use crate::robust::RobustKernel;

/// Which nonlinear least-squares method solves the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Solver {
    /// Gauss-Newton: full steps. From an odometry initialization this converges in a few
    /// iterations on SLAM graphs whose motion factors are stiff (nearly rank-deficient
    /// noise, e.g. a velocity model with little lateral slip).
    GaussNewton,
    /// Levenberg-Marquardt: damped steps, safer from a poor initialization.
    LevenbergMarquardt,
}

/// Steps between two solves suggested for an unknown association (the `slam` command's
/// default then): the front end gates against the map of the last solve, so loops close
/// against a corrected map. Measured on Victoria Park (`tests/victoria_park.rs`).
pub const ONLINE_SOLVE_EVERY: usize = 1000;

/// Which pose `j` the drift term `H_x P_{j->k} H_x^T` of the association gate starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Gating {
    /// The pose of the last solve, for every landmark: the odometry since the map was last
    /// corrected. Tight; a landmark last seen long before the last solve (a loop closure)
    /// may be gated with too small an `S`.
    SinceLastSolve,
    /// Each landmark's own anchor, its last observation before the last solve (see the
    /// module documentation): the drift since it was last in view. Conservative: loop
    /// closures solved in between do not shrink it.
    SinceLastSighting,
}

/// Settings of the graph front end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraphSlamConfig {
    /// The method.
    pub solver: Solver,
    /// Optimizer settings for every solve.
    pub optimizer: OptimizerParams,
    /// Re-solve every this many steps (online mode); `None`: solve only at the end.
    pub solve_every: Option<usize>,
    /// Robust kernel on every landmark factor.
    pub robust: Option<RobustKernel>,
    /// Variance added to the diagonal of each odometry covariance before inversion, so that
    /// models with an exactly known component (e.g. world translation never turns) still
    /// give a finite information.
    pub odometry_floor: f64,
    /// Also re-solve right after a step that closes a loop: one that associates an
    /// observation with a landmark whose drift term `H_x P_{j->k} H_x^T` has a larger trace
    /// than the measurement noise `Q` (the odometry since its last sighting is less certain
    /// than the sensor), so that the next observations are gated from the corrected pose.
    pub solve_on_loop_closure: bool,
    /// Where the gate's drift term starts.
    pub gating: Gating,
    /// Incremental smoothing ([`crate::incremental`]): every step updates the estimate, and
    /// `solve_every` and `solve_on_loop_closure` are not used. `None`: batch solves.
    #[serde(default)]
    pub incremental: Option<IncrementalParams>,
}

impl Default for GraphSlamConfig {
    fn default() -> Self {
        Self {
            solver: Solver::GaussNewton,
            optimizer: OptimizerParams::default(),
            solve_every: None,
            robust: None,
            odometry_floor: 1e-9,
            solve_on_loop_closure: false,
            gating: Gating::SinceLastSolve,
            incremental: None,
        }
    }
}

impl GraphSlamConfig {
    /// The settings for a front end associating with `strategy`: with known ids, the
    /// defaults (one batch solve at the end, the exact optimum); with any other strategy,
    /// incremental smoothing ([`GraphSlamConfig::incremental_for_strategy`]), so every step
    /// associates against the smoothed estimate. Batch re-solves every k steps remain
    /// available ([`GraphSlamConfig::batch_for_strategy`]).
    /// Incremental by default because a batch re-solve costs the whole trajectory, so its
    /// step time grows with the run (the README's Victoria Park figures compare the two).
    pub fn for_strategy(strategy: slam_assoc::Strategy) -> Self {
        if strategy.uses_ids() {
            return Self::default();
        }
        Self::incremental_for_strategy(strategy)
    }

    /// Batch re-solves for a front end associating with `strategy`: with any strategy but
    /// known ids, a solve every [`ONLINE_SOLVE_EVERY`] steps and after every loop closure,
    /// gates that carry the odometry drift since each landmark was last seen, and the
    /// [`GraphSlamConfig::unknown_association_kernel`] on landmark factors; with known ids, the
    /// defaults.
    pub fn batch_for_strategy(strategy: slam_assoc::Strategy) -> Self {
        if strategy.uses_ids() {
            return Self::default();
        }
        Self {
            solve_every: Some(ONLINE_SOLVE_EVERY),
            solve_on_loop_closure: true,
            gating: Gating::SinceLastSighting,
            robust: Some(Self::unknown_association_kernel()),
            ..Self::default()
        }
    }

    /// The settings for a front end associating with `strategy` with incremental smoothing:
    /// every step associates against the smoothed estimate (GTSAM's default thresholds);
    /// with an unknown association, gates and robust kernel as
    /// [`GraphSlamConfig::batch_for_strategy`].
    pub fn incremental_for_strategy(strategy: slam_assoc::Strategy) -> Self {
        let known = strategy.uses_ids();
        Self {
            gating: if known {
                Gating::SinceLastSolve
            } else {
                Gating::SinceLastSighting
            },
            robust: (!known).then(Self::unknown_association_kernel),
            incremental: Some(IncrementalParams::default()),
            ..Self::default()
        }
    }

    /// The robust kernel on landmark factors when the association is unknown: a wrong
    /// association is an outlier the graph keeps for good, so it must not pull the whole
    /// map. Huber at 1.345 (95% efficiency on Gaussian errors, Huber 1964; the default width
    /// of [`RobustKernel::DEFAULT_WIDTHS`]). The README measures it on Victoria Park raw.
    pub fn unknown_association_kernel() -> RobustKernel {
        RobustKernel::Huber(1.345)
    }
}
