//! Graduated non-convexity (GNC) for outlier-robust pose graphs.
//!
//! Yang, Antonante, Tzoumas & Carlone, *Graduated Non-Convexity for Robust Spatial
//! Perception: From Non-Minimal Solvers to Global Outlier Rejection*, IEEE RA-L 5(2), 2020.
//! A non-convex robust cost `rho` (Geman-McClure or truncated least squares) is replaced by a
//! surrogate `rho_mu` that is convex (quadratic) for one extreme of the control parameter
//! `mu` and equals `rho` at the other. GNC solves the least-squares problem first, then
//! minimizes `sum_k rho_mu(s_k)` for a sequence of `mu` that moves towards the original
//! cost, each time warm-started from the previous solution, where `s_k = e_k^T Omega_k e_k`
//! is the squared whitened error of factor `k`.
//!
//! By the Black-Rangarajan duality the minimization at fixed `mu` alternates a weighted
//! least-squares step and the closed-form weight update `w_k = rho_mu'(s_k)`. Here each outer
//! step runs [`LevenbergMarquardt`] with the surrogate attached as a [`RobustKernel::Gnc`]
//! kernel, so that alternation happens at every linearization (IRLS, see [`crate::robust`])
//! and every accepted step lowers the surrogate cost.
//!
//! With `c^2` the inlier threshold (chi2 scale):
//! - Geman-McClure: `rho_mu(s) = mu c^2 s / (mu c^2 + s)`, `w = (mu c^2 / (s + mu c^2))^2`,
//!   `mu_0 = 2 s_max / c^2`, `mu <- max(1, mu / k)`, done at `mu = 1` (the GM cost itself);
//! - truncated least squares: `rho_mu(s) = s` for `s <= mu/(mu+1) c^2`,
//!   `2 c sqrt(s mu (mu+1)) - mu (c^2 + s)` up to `s <= (mu+1)/mu c^2`, else `c^2`;
//!   `w = 1`, `c sqrt(mu (mu+1) / s) - mu`, `0` on those pieces;
//!   `mu_0 = c^2 / (2 s_max - c^2)`, `mu <- k mu`, done when the weights are binary.
//!
//! The default step `k = 1.4`, the relative cost tolerance and the binary-weight tolerance
//! follow the paper's experiments and GTSAM's `GncParams` (read, not copied).
//! In pose graphs typically only the loop closures are robustified: the odometry chain is
//! trusted and keeps the graph connected however many loop closures are rejected
//! ([`Robustify::LoopClosures`], the default).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::consistency::{ConsistencyParams, loop_closure_support};
use crate::error::{GraphError, Result};
use crate::factor::{Factor, Measurement};
use crate::graph::Graph;
use crate::optimizer::{LevenbergMarquardt, OptimizationResult, Optimizer, OptimizerParams};
use crate::robust::RobustKernel;
use crate::values::Values;

/// The robust cost that GNC graduates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Surrogate {
    /// Geman-McClure, `rho(s) = c^2 s / (c^2 + s)`; `mu` decreases from `mu_0` to 1.
    GemanMcClure,
    /// Truncated least squares, `rho(s) = min(s, c^2)`; `mu` increases from `mu_0` to infinity.
    TruncatedLeastSquares,
}

impl Surrogate {
    /// `(rho_mu(s), w)`: the surrogate cost at squared whitened error `s` with threshold
    /// `c2 = c^2` and control parameter `mu`, and its derivative `w = d rho_mu / ds`, which is
    /// the GNC weight update of Yang et al. (2020) for this surrogate (module docs).
    pub fn evaluate(&self, s: f64, c2: f64, mu: f64) -> (f64, f64) {
        match self {
            Self::GemanMcClure => {
                let m = mu * c2;
                let d = m + s;
                (m * s / d, (m / d) * (m / d))
            }
            Self::TruncatedLeastSquares => {
                if s <= mu / (mu + 1.0) * c2 {
                    (s, 1.0)
                } else if s <= (mu + 1.0) / mu * c2 {
                    let root = (c2 * mu * (mu + 1.0)).sqrt();
                    (2.0 * root * s.sqrt() - mu * (c2 + s), root / s.sqrt() - mu)
                } else {
                    (c2, 0.0)
                }
            }
        }
    }

    /// The starting control parameter for the largest ratio `s_k / c_k^2` of the
    /// least-squares solution; `None` when every factor already is an inlier of the
    /// original cost's convex range (nothing to graduate).
    fn initial_mu(&self, max_ratio: f64) -> Option<f64> {
        match self {
            Self::GemanMcClure => (2.0 * max_ratio > 1.0).then_some(2.0 * max_ratio),
            Self::TruncatedLeastSquares => (2.0 * max_ratio > 1.0).then(|| 1.0 / (2.0 * max_ratio - 1.0)),
        }
    }

    /// The next control parameter, step factor `k > 1`.
    fn next_mu(&self, mu: f64, k: f64) -> f64 {
        match self {
            Self::GemanMcClure => (mu / k).max(1.0),
            Self::TruncatedLeastSquares => mu * k,
        }
    }

    /// True when `mu` has reached the original cost (GM at `mu = 1`; TLS never does).
    fn mu_converged(&self, mu: f64) -> bool {
        match self {
            Self::GemanMcClure => mu <= 1.0,
            Self::TruncatedLeastSquares => false,
        }
    }
}

/// The inlier threshold `c^2` on the chi2 scale of `s = e^T Omega e`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum InlierThreshold {
    /// The quantile of the chi-square distribution with the factor's error dimension as
    /// degrees of freedom (e.g. 0.99: 11.34 for a 3-dof SE(2) error).
    Chi2Quantile(f64),
    /// The same `c^2` for every factor.
    Chi2(f64),
}

impl InlierThreshold {
    /// `c^2` for an error of dimension `dof`.
    pub fn value(&self, dof: usize) -> Result<f64> {
        let bad = |reason: String| GraphError::InvalidParameter {
            name: "inlier threshold".into(),
            reason,
        };
        match *self {
            Self::Chi2(c2) if c2.is_finite() && c2 > 0.0 => Ok(c2),
            Self::Chi2(c2) => Err(bad(format!("chi2 value {c2} must be finite and > 0"))),
            Self::Chi2Quantile(p) if p > 0.0 && p < 1.0 => ChiSquared::new(dof as f64)
                .map(|d| d.inverse_cdf(p))
                .map_err(|e| bad(format!("chi-square with {dof} dof: {e}"))),
            Self::Chi2Quantile(p) => Err(bad(format!("quantile {p} must be in (0, 1)"))),
        }
    }
}

/// Which factors GNC robustifies; the others keep their plain (or own robust) cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Robustify {
    /// Only loop closures ([`is_loop_closure`]): odometry and priors are trusted.
    LoopClosures,
    /// Every factor.
    All,
}

impl Robustify {
    /// True when this policy robustifies `factor`.
    pub fn applies_to(&self, factor: &Factor) -> bool {
        match self {
            Self::LoopClosures => is_loop_closure(factor),
            Self::All => true,
        }
    }
}

/// A loop closure: an SE(2) between factor whose poses are not consecutive (`|j - i| != 1`);
/// consecutive between factors are odometry, as in the g2o and TORO pose-graph files.
pub fn is_loop_closure(factor: &Factor) -> bool {
    match factor.measurement() {
        Measurement::Between { from, to, .. } => from.0.abs_diff(to.0) != 1,
        _ => false,
    }
}

/// Where GNC starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum GncStart {
    /// Yang et al.'s algorithm 1: least squares on every factor, and `mu_0` from the
    /// largest residual of that solution (their remark 5), so the first surrogate is convex.
    /// Many random outlier loop closures (30-50% of them on M3500) distort that solution so
    /// far that the continuation ends in a wrong minimum.
    LeastSquares,
    /// Least squares on the odometry and the loop closures that at least `min_support`
    /// nearby loop closures agree with ([`crate::consistency::loop_closure_support`]), the
    /// others left out; `mu_0` from the largest residual of the robustified factors in that
    /// set, then GNC on every factor. The start is then undistorted by outliers (random
    /// outliers rarely have a consistent neighbour), and the left-out loop closures are
    /// judged by their residuals there: the pairwise-consistency screening that Kimera-RPGO
    /// runs before GNC (Rosinol et al., ICRA 2020; Mangelson et al., ICRA 2018). Falls back
    /// to [`GncStart::LeastSquares`] when no robustified factor has the support.
    ConsistentLoopClosures {
        /// The cycle test.
        consistency: ConsistencyParams,
        /// How many consistent neighbours a loop closure needs to be in the start. One
        /// lets a random outlier in now and then: with noisy odometry a short cycle's gate
        /// is wide, and an outlier that lands near a true loop closure passes with it by
        /// chance. Two make that chance negligible while keeping most inliers (README,
        /// outlier robustness). 0 admits every loop closure: the least-squares start.
        min_support: usize,
    },
}

/// Settings of [`GraduatedNonConvexity`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GncParams {
    /// The graduated cost.
    pub surrogate: Surrogate,
    /// The inlier threshold `c^2`.
    pub threshold: InlierThreshold,
    /// The factor `k > 1` by which `mu` changes each outer step (1.4 in the paper).
    pub mu_step: f64,
    /// Cap on outer steps (one `mu` each).
    pub max_outer_iterations: usize,
    /// Stop when the surrogate cost changes by less than this fraction between outer steps.
    pub relative_cost_tolerance: f64,
    /// TLS: stop when every weight is within this of 0 or 1.
    pub weight_tolerance: f64,
    /// Which factors are robustified.
    pub robustify: Robustify,
    /// The starting solution and `mu_0`.
    pub start: GncStart,
    /// After the last step, least squares on the factors GNC kept (robustified factors with
    /// weight >= 1/2 and every other factor), the others left out. GNC's decision is binary
    /// in the limit (Yang et al., sec. IV), but at `mu = 1` the Geman-McClure cost still
    /// down-weights inliers near the threshold, `w = (c^2 / (c^2 + s))^2`, and gives
    /// outliers a small weight; the refit removes both biases. TLS ends with binary
    /// weights, so the refit changes it by the weight tolerance only.
    pub refit_inliers: bool,
    /// The Levenberg-Marquardt settings of each outer step (a few iterations suffice, the
    /// next step starts where this one stopped).
    pub inner: OptimizerParams,
    /// The Levenberg-Marquardt settings of the initial least-squares solve and of the last
    /// step (run to convergence).
    pub outer: OptimizerParams,
}

impl Default for GncParams {
    fn default() -> Self {
        Self {
            surrogate: Surrogate::GemanMcClure,
            threshold: InlierThreshold::Chi2Quantile(0.99),
            mu_step: 1.4,
            max_outer_iterations: 100,
            relative_cost_tolerance: 1e-5,
            weight_tolerance: 1e-4,
            robustify: Robustify::LoopClosures,
            start: GncStart::ConsistentLoopClosures {
                consistency: ConsistencyParams::default(),
                min_support: 2,
            },
            refit_inliers: true,
            inner: OptimizerParams {
                max_iterations: 10,
                relative_tolerance: 1e-6,
                ..OptimizerParams::default()
            },
            outer: OptimizerParams::default(),
        }
    }
}

impl GncParams {
    /// The defaults with `surrogate` on the factors `robustify` names, and `params` for the
    /// final solve, whose iteration cap also caps every loop: the outer (continuation)
    /// steps and the iterations of each inner solve. What `slam optimize --robust gnc` and
    /// the Python bindings run.
    pub fn capped(surrogate: Surrogate, robustify: Robustify, params: OptimizerParams) -> Self {
        let defaults = Self::default();
        Self {
            surrogate,
            robustify,
            max_outer_iterations: params.max_iterations,
            inner: OptimizerParams {
                max_iterations: defaults.inner.max_iterations.min(params.max_iterations),
                ..defaults.inner
            },
            outer: params,
            ..defaults
        }
    }
}

/// What [`GraduatedNonConvexity::optimize`] returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GncResult {
    /// The last Levenberg-Marquardt run: the refit on the inliers when
    /// [`GncParams::refit_inliers`] is set (its cost is their chi2), else the last GNC step
    /// (its cost is the final surrogate's).
    pub optimization: OptimizationResult,
    /// Per factor (graph order): the GNC weight `w_k` in `[0, 1]` at the last GNC step
    /// (before any refit); 1 for factors that are not robustified.
    pub weights: Vec<f64>,
    /// Per factor: whether it was robustified.
    pub robustified: Vec<bool>,
    /// The final control parameter.
    pub mu: f64,
    /// Outer steps done (after the initial least-squares solve).
    pub outer_iterations: usize,
    /// Why the outer loop stopped.
    pub termination: String,
    /// The outer loop ended on one of its tests (`mu` at its limit, binary weights, a
    /// settled surrogate cost) before [`GncParams::max_outer_iterations`], and the last
    /// least-squares run converged ([`OptimizationResult::converged`]).
    pub converged: bool,
    /// Wall-clock seconds of the whole run.
    pub solve_seconds: f64,
}

impl GncResult {
    /// The solution.
    pub fn values(&self) -> &Values {
        &self.optimization.values
    }

    /// Indices of the robustified factors with weight below 1/2: the factors GNC rejected.
    pub fn outliers(&self) -> Vec<usize> {
        self.weights
            .iter()
            .zip(&self.robustified)
            .enumerate()
            .filter(|(_, (w, r))| **r && **w < 0.5)
            .map(|(i, _)| i)
            .collect()
    }
}

/// Graduated non-convexity on top of [`LevenbergMarquardt`] (Yang et al., RA-L 2020,
/// algorithm 1 with the GM and TLS surrogates; see the module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct GraduatedNonConvexity {
    params: GncParams,
}

/// The chi2 term `s_k = e_k^T Omega_k e_k` of every factor at `values` (graph order; robust
/// kernels not applied): the terms of [`Graph::chi2`].
pub fn squared_errors(graph: &Graph, values: &Values) -> Result<Vec<f64>> {
    graph.factors().iter().map(|f| f.chi2(values)).collect()
}

/// The factors of `graph` with `keep` set, and its fixed variables.
fn subgraph(graph: &Graph, keep: &[bool]) -> Graph {
    let mut sub = Graph::new();
    for &key in graph.fixed() {
        sub.fix(key);
    }
    for (f, _) in graph.factors().iter().zip(keep).filter(|(_, k)| **k) {
        sub.add_factor(f.clone());
    }
    sub
}

impl GraduatedNonConvexity {
    /// With the given settings.
    pub fn new(params: GncParams) -> Self {
        Self { params }
    }

    /// The settings.
    pub fn params(&self) -> &GncParams {
        &self.params
    }

    fn validate(&self) -> Result<()> {
        let p = &self.params;
        let bad = |name: &str, reason: String| {
            Err(GraphError::InvalidParameter {
                name: name.into(),
                reason,
            })
        };
        if !(p.mu_step.is_finite() && p.mu_step > 1.0) {
            return bad("mu step", format!("{} must be finite and > 1", p.mu_step));
        }
        if !(p.relative_cost_tolerance >= 0.0 && p.weight_tolerance >= 0.0) {
            return bad(
                "GNC tolerance",
                format!(
                    "cost {} and weight {} tolerances must be >= 0",
                    p.relative_cost_tolerance, p.weight_tolerance
                ),
            );
        }
        Ok(())
    }

    /// The solution GNC starts from ([`GncStart`]), which robustified factors set `mu_0`
    /// (those in the start's least-squares set), and
    /// a note for the termination message. `working` is `graph` without robust kernels on
    /// the robustified factors.
    fn starting_solution(
        &self,
        graph: &Graph,
        working: &Graph,
        robustified: &[bool],
        initial: Values,
    ) -> Result<(OptimizationResult, Vec<bool>, String)> {
        let least_squares = |initial: Values, note: String| -> Result<(OptimizationResult, Vec<bool>, String)> {
            let result = LevenbergMarquardt::new(self.params.outer).optimize(working, initial)?;
            Ok((result, robustified.to_vec(), note))
        };
        let GncStart::ConsistentLoopClosures {
            consistency,
            min_support,
        } = self.params.start
        else {
            return least_squares(initial, "least-squares start".into());
        };
        let support = loop_closure_support(graph, &consistency)?;
        let trusted: Vec<bool> = robustified
            .iter()
            .zip(&support)
            .map(|(&r, &n)| r && n >= min_support)
            .collect();
        let kept = trusted.iter().filter(|&&t| t).count();
        let total = robustified.iter().filter(|&&r| r).count();
        if kept == 0 {
            return least_squares(
                initial,
                format!("no loop closure among {total} with {min_support} consistent neighbours: least-squares start"),
            );
        }
        let keep: Vec<bool> = robustified.iter().zip(&trusted).map(|(&r, &t)| !r || t).collect();
        match LevenbergMarquardt::new(self.params.outer).optimize(&subgraph(working, &keep), initial.clone()) {
            Ok(result) => Ok((
                result,
                trusted,
                format!("start from {kept} of {total} robustified factors with {min_support}+ consistent neighbours"),
            )),
            // Leaving factors out can leave a variable unconstrained.
            Err(GraphError::Indeterminate { key, .. }) => least_squares(
                initial,
                format!("{key:?} unconstrained without the inconsistent loop closures: least-squares start"),
            ),
            Err(e) => Err(e),
        }
    }

    /// Run GNC from `initial`. Factors of `graph` that are robustified lose any kernel they
    /// had (the surrogate replaces it); the others are optimized as they are.
    pub fn optimize(&self, graph: &Graph, initial: Values) -> Result<GncResult> {
        self.validate()?;
        let start = Instant::now();
        let p = &self.params;
        let robustified: Vec<bool> = graph.factors().iter().map(|f| p.robustify.applies_to(f)).collect();
        let thresholds = graph
            .factors()
            .iter()
            .map(|f| p.threshold.value(f.dim()))
            .collect::<Result<Vec<_>>>()?;
        let mut working = graph.clone();
        let attach = |working: &mut Graph, mu: Option<f64>| {
            for ((f, &r), &c2) in working.factors_mut().iter_mut().zip(&robustified).zip(&thresholds) {
                if r {
                    *f = f.clone().with_robust(mu.map(|mu| RobustKernel::Gnc {
                        surrogate: p.surrogate,
                        threshold: c2,
                        mu,
                    }));
                }
            }
        };
        attach(&mut working, None);
        let (mut result, in_start, start_note) = self.starting_solution(graph, &working, &robustified, initial)?;
        let mut s = squared_errors(graph, &result.values)?;
        let max_ratio = s
            .iter()
            .zip(&thresholds)
            .zip(&in_start)
            .filter(|(_, t)| **t)
            .map(|((s, c2), _)| s / c2)
            .fold(0.0, f64::max);
        let weights_at = |s: &[f64], mu: f64| -> Vec<f64> {
            s.iter()
                .zip(&thresholds)
                .zip(&robustified)
                .map(|((&s, &c2), &r)| if r { p.surrogate.evaluate(s, c2, mu).1 } else { 1.0 })
                .collect()
        };
        let screened = in_start != robustified;
        let mu0 = match p.surrogate.initial_mu(max_ratio) {
            Some(mu) => mu,
            // Left-out factors are still to be judged: start at the original cost's scale.
            None if screened => 1.0,
            None => {
                return Ok(GncResult {
                    converged: result.converged,
                    optimization: result,
                    weights: vec![1.0; graph.len()],
                    robustified,
                    mu: 0.0,
                    outer_iterations: 0,
                    termination: format!("{start_note}; every robustified factor is an inlier of it"),
                    solve_seconds: start.elapsed().as_secs_f64(),
                });
            }
        };
        let mut mu = mu0;
        let mut outer_iterations = 0;
        let mut previous_cost: Option<f64> = None;
        let mut capped = false;
        let termination = loop {
            outer_iterations += 1;
            attach(&mut working, Some(mu));
            result = LevenbergMarquardt::new(p.inner).optimize(&working, result.values)?;
            s = squared_errors(graph, &result.values)?;
            let weights = weights_at(&s, mu);
            let cost = result.final_cost;
            let cost_converged = previous_cost
                .is_some_and(|c| (c - cost).abs() <= p.relative_cost_tolerance * c.abs().max(f64::MIN_POSITIVE));
            let binary = p.surrogate == Surrogate::TruncatedLeastSquares
                && weights.iter().all(|w| w.min(1.0 - w) <= p.weight_tolerance);
            previous_cost = Some(cost);
            if p.surrogate.mu_converged(mu) {
                break format!("mu reached {mu}");
            }
            if binary {
                break format!("weights binary within {:e} at mu {mu:e}", p.weight_tolerance);
            }
            if cost_converged {
                break format!(
                    "surrogate cost changed by less than {:e} at mu {mu:e}",
                    p.relative_cost_tolerance
                );
            }
            if outer_iterations >= p.max_outer_iterations {
                capped = true;
                break format!("outer iteration cap {} reached at mu {mu:e}", p.max_outer_iterations);
            }
            mu = p.surrogate.next_mu(mu, p.mu_step);
        };
        result = LevenbergMarquardt::new(p.outer).optimize(&working, result.values)?;
        s = squared_errors(graph, &result.values)?;
        let weights = weights_at(&s, mu);
        let mut termination = format!("{start_note}; mu_0 {mu0:e}; {termination}");
        if p.refit_inliers {
            let keep: Vec<bool> = robustified
                .iter()
                .zip(&weights)
                .map(|(&r, &w)| !r || w >= 0.5)
                .collect();
            attach(&mut working, None);
            match LevenbergMarquardt::new(p.outer).optimize(&subgraph(&working, &keep), result.values.clone()) {
                Ok(refit) => result = refit,
                Err(GraphError::Indeterminate { key, .. }) => {
                    termination.push_str(&format!("; no refit ({key:?} unconstrained by the inliers)"));
                }
                Err(e) => return Err(e),
            }
        }
        Ok(GncResult {
            converged: !capped && result.converged,
            weights,
            optimization: result,
            robustified,
            mu,
            outer_iterations,
            termination,
            solve_seconds: start.elapsed().as_secs_f64(),
        })
    }
}

#[cfg(test)]
mod tests;
