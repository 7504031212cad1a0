//! Gauss-Newton and Levenberg-Marquardt on the sparse normal equations.
//!
//! Each iteration linearizes every factor, assembles `H = J^T J` and `g = J^T r` in the
//! fixed block structure, and solves `(H + lambda I) dx = -g` by sparse Cholesky. Gauss-Newton
//! uses `lambda = 0` and takes every step. Levenberg-Marquardt starts from
//! `lambda = tau * max(diag H)` and updates it with Nielsen's gain-ratio rule
//! (Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*, 2004,
//! eqs. 3.13-3.14 and algorithm 3.16): with gain ratio
//! `rho = (F(x) - F(x + dx)) / (L(0) - L(dx))`, `L(0) - L(dx) = dx^T (lambda dx - g)` (chi2 units),
//! an accepted step (`rho > 0`) sets `lambda *= max(1/3, 1 - (2 rho - 1)^3)`, `nu = 2`; a
//! rejected one sets `lambda *= nu`, `nu *= 2`, and refactors without relinearizing.

use std::time::Instant;

use faer::Par;
use serde::{Deserialize, Serialize};

use crate::error::{GraphError, Result};
use crate::graph::Graph;
use crate::problem::{Gauge, Problem};
use crate::values::Values;

/// Stopping rules and damping settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimizerParams {
    /// Iteration cap (linearizations).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_tolerance: f64,
    /// Stop when the cost is below this.
    pub absolute_tolerance: f64,
    /// Stop when `|dx| <= step_tolerance * (|x| + step_tolerance)`.
    pub step_tolerance: f64,
    /// Levenberg-Marquardt: initial `lambda = tau` with diagonal damping, else
    /// `tau * max(diag H)`. The default 1e-15 makes the first trial an (almost) undamped
    /// Gauss-Newton step; damping only grows when steps are rejected. Pose graphs such as
    /// ais2klinik have weakly curved directions in which even `lambda = 1e-8 diag(H)`
    /// slows convergence from 8 to over 100 iterations.
    pub tau: f64,
    /// Levenberg-Marquardt: give up when `lambda` exceeds this.
    pub max_lambda: f64,
    /// Levenberg-Marquardt: damp with Marquardt's `diag(H)` (clamped to
    /// `[1e-6, 1e32]`, as in Ceres) instead of the identity.
    pub diagonal_damping: bool,
    /// Threads for linearization and factorization (0: rayon's default).
    pub threads: usize,
}

impl Default for OptimizerParams {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            relative_tolerance: 1e-10,
            absolute_tolerance: 1e-12,
            step_tolerance: 1e-10,
            tau: 1e-15,
            max_lambda: 1e16,
            diagonal_damping: true,
            threads: 0,
        }
    }
}

/// One line of the iteration log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 1-based iteration (linearization) number.
    pub iteration: usize,
    /// Objective (chi2, or robust cost) after the iteration.
    pub cost: f64,
    /// Damping used for the accepted (or last tried) step; 0 for Gauss-Newton.
    pub lambda: f64,
    /// Norm of the step.
    pub step_norm: f64,
    /// Rejected damping trials before the step was accepted.
    pub rejected: usize,
    /// Wall-clock seconds since the start of the optimization.
    pub seconds: f64,
}

/// What an optimizer returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizationResult {
    /// The optimized variables.
    pub values: Values,
    /// Objective at the start (chi2 when no robust kernel is attached).
    pub initial_cost: f64,
    /// Objective at the end.
    pub final_cost: f64,
    /// Iterations (linearizations) done.
    pub iterations: usize,
    /// True when a convergence test (not the cap or the damping limit) stopped it.
    pub converged: bool,
    /// Why it stopped.
    pub termination: String,
    /// How the gauge was fixed.
    pub gauge: Gauge,
    /// Per-iteration log.
    pub log: Vec<IterationRecord>,
    /// Wall-clock seconds of the whole optimization (setup included).
    pub solve_seconds: f64,
    /// Nonzeros of the Cholesky factor.
    pub factor_nnz: usize,
}

/// The damping strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Method {
    GaussNewton,
    LevenbergMarquardt,
}

/// Gauss-Newton: undamped steps.
#[derive(Debug, Clone, Copy, Default)]
pub struct GaussNewton {
    params: OptimizerParams,
}

/// Levenberg-Marquardt with Nielsen's damping update.
#[derive(Debug, Clone, Copy, Default)]
pub struct LevenbergMarquardt {
    params: OptimizerParams,
}

impl GaussNewton {
    /// With the given parameters.
    pub fn new(params: OptimizerParams) -> Self {
        Self { params }
    }

    /// Minimize the graph's objective from `initial`.
    pub fn optimize(&self, graph: &Graph, initial: Values) -> Result<OptimizationResult> {
        run(Method::GaussNewton, &self.params, graph, &initial)
    }
}

impl LevenbergMarquardt {
    /// With the given parameters.
    pub fn new(params: OptimizerParams) -> Self {
        Self { params }
    }

    /// Minimize the graph's objective from `initial`.
    pub fn optimize(&self, graph: &Graph, initial: Values) -> Result<OptimizationResult> {
        run(Method::LevenbergMarquardt, &self.params, graph, &initial)
    }
}

fn parallelism(threads: usize) -> Par {
    let n = if threads == 0 {
        rayon::current_num_threads()
    } else {
        threads
    };
    if n <= 1 { Par::Seq } else { Par::rayon(n) }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn state_norm(problem: &Problem<'_>) -> f64 {
    problem
        .state
        .iter()
        .map(|v| match v {
            crate::factor::Var::Pose(p) => p.x * p.x + p.y * p.y + p.theta * p.theta,
            crate::factor::Var::Point(p) => p.x * p.x + p.y * p.y,
        })
        .sum::<f64>()
        .sqrt()
}

fn run(method: Method, params: &OptimizerParams, graph: &Graph, initial: &Values) -> Result<OptimizationResult> {
    let start = Instant::now();
    let mut problem = Problem::new(graph, initial, parallelism(params.threads))?;
    let n = problem.eq.dim();
    let mut cost = problem.linearize()?;
    let initial_cost = cost;
    let mut log = Vec::new();
    let mut dx = vec![0.0; n];
    let mut damping = vec![1.0; n];
    let marquardt = params.diagonal_damping.then_some((1e-6, 1e32));
    let mut lambda = 0.0;
    let mut nu = 2.0;
    let mut converged = false;
    let mut termination = String::from("iteration cap reached");
    let mut iterations = 0;

    if n == 0 {
        termination = "no free variables".into();
        converged = true;
    } else {
        if method == Method::LevenbergMarquardt {
            lambda = if params.diagonal_damping {
                params.tau
            } else {
                params.tau * problem.eq.max_diagonal()
            };
            problem.eq.damping_diagonal(marquardt, &mut damping);
        }
        // The first factorization (at the starting damping, tiny by default) doubles as the
        // singularity check: a Hessian that is not positive definite names its variable.
        if let Err(e) = problem.eq.factorize(lambda, &damping) {
            return Err(GraphError::Indeterminate {
                key: problem.key_of_free(e.variable),
                reason: "the Hessian is not positive definite in its block".into(),
            });
        }
    }
    let mut factored_lambda = Some(lambda);
    while !converged && iterations < params.max_iterations && n > 0 {
        iterations += 1;
        let mut rejected = 0;
        let accepted = loop {
            if factored_lambda != Some(lambda) {
                if rejected == 0 {
                    problem.eq.damping_diagonal(marquardt, &mut damping);
                }
                if let Err(e) = problem.eq.factorize(lambda, &damping) {
                    if method == Method::GaussNewton {
                        return Err(GraphError::Indeterminate {
                            key: problem.key_of_free(e.variable),
                            reason: "the Hessian is not positive definite in its block".into(),
                        });
                    }
                    factored_lambda = None;
                    rejected += 1;
                    lambda *= nu;
                    nu *= 2.0;
                    if lambda > params.max_lambda {
                        break None;
                    }
                    continue;
                }
                factored_lambda = Some(lambda);
            }
            for (d, g) in dx.iter_mut().zip(&problem.eq.gradient) {
                *d = -g;
            }
            problem.eq.solve_in_place(&mut dx);
            if let Some(bad) = dx.iter().position(|d| !d.is_finite()) {
                return Err(GraphError::Indeterminate {
                    key: problem.key_of_free(problem.eq.variable_of_column(bad)),
                    reason: "the Newton step is not finite".into(),
                });
            }
            let trial = problem.retract(&dx);
            let trial_cost = problem.cost(&trial)?;
            if method == Method::GaussNewton {
                break Some((trial, trial_cost));
            }
            // Predicted decrease of chi2 = 2 (L(0) - L(dx)) = dx^T (lambda D dx - g).
            let predicted: f64 = dx
                .iter()
                .zip(&problem.eq.gradient)
                .zip(&damping)
                .map(|((d, g), w)| d * (lambda * w * d - g))
                .sum();
            let gain = (cost - trial_cost) / predicted;
            if gain > 0.0 && trial_cost <= cost {
                lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * gain - 1.0).powi(3));
                nu = 2.0;
                break Some((trial, trial_cost));
            }
            rejected += 1;
            lambda *= nu;
            nu *= 2.0;
            if lambda > params.max_lambda {
                break None;
            }
        };
        let step_norm = norm(&dx);
        let Some((trial, trial_cost)) = accepted else {
            termination = format!("damping exceeded {:e} without decrease", params.max_lambda);
            log.push(IterationRecord {
                iteration: iterations,
                cost,
                lambda,
                step_norm,
                rejected,
                seconds: start.elapsed().as_secs_f64(),
            });
            break;
        };
        let decrease = cost - trial_cost;
        let x_norm = state_norm(&problem);
        problem.state = trial;
        let old_cost = cost;
        log.push(IterationRecord {
            iteration: iterations,
            cost: trial_cost,
            lambda,
            step_norm,
            rejected,
            seconds: start.elapsed().as_secs_f64(),
        });
        if trial_cost <= params.absolute_tolerance {
            converged = true;
            termination = format!("cost {trial_cost:e} below the absolute tolerance");
        } else if decrease.abs() <= params.relative_tolerance * old_cost {
            converged = true;
            termination = format!(
                "relative cost decrease {:e} below {:e}",
                decrease.abs() / old_cost,
                params.relative_tolerance
            );
        } else if step_norm <= params.step_tolerance * (x_norm + params.step_tolerance) {
            converged = true;
            termination = format!("step norm {step_norm:e} below tolerance");
        }
        if converged {
            cost = problem.cost(&problem.state)?;
            break;
        }
        cost = problem.linearize()?;
        factored_lambda = None;
    }
    Ok(OptimizationResult {
        values: problem.values(),
        initial_cost,
        final_cost: cost,
        iterations,
        converged,
        termination,
        gauge: problem.gauge.clone(),
        log,
        solve_seconds: start.elapsed().as_secs_f64(),
        factor_nnz: problem.eq.factor_nnz(),
    })
}
