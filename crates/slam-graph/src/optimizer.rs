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
//!
//! **Chord steps.** Near the optimum the Hessian hardly changes from one iterate to the
//! next, and the last Cholesky factor is nearly that of the new `H`. After an accepted step
//! that lowered the cost by at most [`CHORD_MODEL_TOLERANCE`] (5%) and whose quadratic model
//! predicted that decrease to within the same 5% (gain ratio `rho` in [0.95, 1.05]), the
//! next iteration first solves with the factor it already has, `(H_old + lambda D) dx =
//! -g(x)` (the chord, or simplified Newton, method: Kelley, *Iterative Methods for Linear
//! and Nonlinear Equations*, SIAM 1995, section 5.4; reusing a factor over several steps is
//! Shamanskii's method). The step is kept when it lowers the cost and its own gain ratio,
//! against the model of the factor it was solved with, is within the same 5%; otherwise
//! the iteration factors `H(x)` and takes the usual step, having spent one triangular solve
//! and one cost evaluation. A model that predicts its step's decrease to 5% has a Hessian
//! close to the true one along that step, and the step's decrease is then close to
//! Newton's: on sphere2500 the kept chord step of the sixth iteration (gain ratio 0.981)
//! lowered chi2 by 2.344e-3 where the Newton step lowered it by 2.396e-3. Every stopping
//! rule applies to a chord step as to any other. At GTSAM's stopping rule (relative
//! decrease 1e-5) the last iteration on sphere2500 and on torus3D is a chord step, which
//! saves the factorization, about 70% of a 3-D iteration (README, pose-graph section).
//! Chord steps are opt-in ([`OptimizerParams::reuse_factor`]): the gain ratio tests the
//! cost, not the state, and on M3500 two chord steps of 5.9e-3 and 6.8e-3 (Newton's were
//! 6.9e-3 and 4.8e-5) ended the run at the same chi2 (to 1e-9) with poses 1.8e-6 from the
//! converged ones. Tested against the current Newton system instead, they fail: at GTSAM's
//! rule the kept chord step of sphere2500 has norm 0.111 where Newton's has 0.0286, and
//! refining it toward Newton's with the old factor takes six preconditioned conjugate
//! gradient iterations (iterative refinement diverges), more than the factorization it saves
//! (README, "Chord steps").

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
    /// Threads for faer's sparse factorization and for linearization, on rayon's pool (0
    /// or 1: one); the block factorizations of pose graphs (3x3 for SE(2), 6x6 for SE(3))
    /// are sequential. The
    /// default is sequential: on few cores faer's parallel supernodal Cholesky loses more to
    /// synchronisation than it gains, and so does the linearization loop (the README's
    /// pose-graph section gives the measurements).
    pub threads: usize,
    /// Try the last Cholesky factor first once the steps are in the quadratic regime (chord
    /// steps, module docs). Off by default: a kept chord step lowers the cost as much as
    /// Newton's, but along weakly curved directions it can move the state further than
    /// Newton's step, so at a strict tolerance the final state is less converged (M3500:
    /// poses 1.8e-6 from GTSAM's converged ones, against under 1e-6 without).
    #[serde(default)]
    pub reuse_factor: bool,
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
            reuse_factor: false,
        }
    }
}

/// Largest `|rho - 1|` (gain ratio: actual over predicted cost decrease) of a step after
/// which the next iteration tries the last factor first, and of a chord step that is kept;
/// also the largest relative cost decrease of a step after which a chord step is tried
/// (module docs, "Chord steps").
pub const CHORD_MODEL_TOLERANCE: f64 = 0.05;

/// Whether a step's actual cost decrease is its predicted one within
/// [`CHORD_MODEL_TOLERANCE`].
fn model_is_accurate(actual: f64, predicted: f64) -> bool {
    predicted > 0.0 && (actual / predicted - 1.0).abs() <= CHORD_MODEL_TOLERANCE
}

/// Predicted decrease of chi2 of a step `dx` solved with damping `lambda` and diagonal
/// `d`: `2 (L(0) - L(dx)) = dx^T (lambda D dx - g)`.
fn predicted_decrease(dx: &[f64], gradient: &[f64], d: &[f64], lambda: f64) -> f64 {
    dx.iter()
        .zip(gradient)
        .zip(d)
        .map(|((dx, g), w)| dx * (lambda * w * dx - g))
        .sum()
}

/// `dx = -(H + lambda D)^-1 g` with the last factorization, whichever `H` it was of.
fn solve_for_step(problem: &mut Problem<'_>, dx: &mut [f64]) {
    for (d, g) in dx.iter_mut().zip(&problem.eq.gradient) {
        *d = -g;
    }
    problem.eq.solve_in_place(dx);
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
    /// Whether the step was solved with the previous iteration's factor (a chord step,
    /// module docs) instead of a new factorization.
    pub reused_factor: bool,
    /// Wall-clock seconds since the start of the optimization.
    pub seconds: f64,
}

/// Why an optimizer stopped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Termination {
    /// The graph has no free variable: nothing to do.
    NoFreeVariables,
    /// The cost fell below [`OptimizerParams::absolute_tolerance`].
    AbsoluteCost {
        /// The final cost.
        cost: f64,
    },
    /// An accepted step lowered the cost by less than [`OptimizerParams::relative_tolerance`].
    RelativeDecrease {
        /// The relative decrease of the last step.
        decrease: f64,
    },
    /// The step was shorter than [`OptimizerParams::step_tolerance`] relative to the state.
    SmallStep {
        /// Norm of the last step.
        step_norm: f64,
    },
    /// [`OptimizerParams::max_iterations`] linearizations were done.
    IterationCap,
    /// Levenberg-Marquardt's damping passed [`OptimizerParams::max_lambda`] without a
    /// step that lowers the cost.
    DampingLimit,
    /// Gauss-Newton's Hessian stopped being positive definite at `variable` after the
    /// start (which passed the check): the steps diverged (from a start far from the
    /// optimum the linearized step can be kilometres, and at the wild point it leads to,
    /// round-off makes the Hessian indefinite). The result is the lowest-cost iterate.
    Diverged {
        /// The variable at the failing pivot.
        variable: crate::key::Key,
    },
}

impl Termination {
    /// True for the convergence tests (not the cap or the damping limit).
    pub fn converged(&self) -> bool {
        !matches!(
            self,
            Termination::IterationCap | Termination::DampingLimit | Termination::Diverged { .. }
        )
    }
}

impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Termination::NoFreeVariables => write!(f, "no free variables"),
            Termination::AbsoluteCost { cost } => write!(f, "cost {cost:e} below the absolute tolerance"),
            Termination::RelativeDecrease { decrease } => {
                write!(f, "relative cost decrease {decrease:e} below tolerance")
            }
            Termination::SmallStep { step_norm } => write!(f, "step norm {step_norm:e} below tolerance"),
            Termination::IterationCap => write!(f, "iteration cap reached"),
            Termination::DampingLimit => write!(f, "damping limit reached without decrease"),
            Termination::Diverged { variable } => write!(
                f,
                "diverged: the Hessian is not positive definite at {variable} after the steps raised the cost (the lowest-cost iterate is kept)"
            ),
        }
    }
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
    /// `termination.converged()`: a convergence test (not the cap or the damping limit)
    /// stopped it.
    pub converged: bool,
    /// Why it stopped.
    pub termination: Termination,
    /// How the gauge was fixed.
    pub gauge: Gauge,
    /// Per-iteration log.
    pub log: Vec<IterationRecord>,
    /// Wall-clock seconds of the whole optimization (setup included).
    pub solve_seconds: f64,
    /// Nonzeros of the Cholesky factor.
    pub factor_nnz: usize,
}

/// Sees every iteration as it ends (a progress bar, a log, a plot): any
/// `FnMut(&IterationRecord)` is one.
pub trait IterationObserver {
    /// Called after each iteration with its record.
    fn on_iteration(&mut self, record: &IterationRecord);
}

impl<F: FnMut(&IterationRecord)> IterationObserver for F {
    fn on_iteration(&mut self, record: &IterationRecord) {
        self(record)
    }
}

/// The damping state of one run: `lambda` and Nielsen's growth factor `nu`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    /// The damping of the next trial (0: undamped).
    pub lambda: f64,
    /// The factor `lambda` grows by at the next rejection.
    pub nu: f64,
}

/// An optimizer's decision on a trial step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Take the step.
    Accept,
    /// Try again with the (updated) damping, without relinearizing.
    Reject,
    /// Stop: no acceptable step.
    GiveUp,
}

/// A nonlinear least-squares optimizer on the sparse normal equations. The iteration
/// (linearize, assemble, factor `H + lambda D`, solve, retract, judge the step, test
/// convergence) is the provided [`Optimizer::optimize_observed`]; an optimizer says how
/// it damps and judges steps.
pub trait Optimizer {
    /// Stopping rules and damping settings.
    fn params(&self) -> &OptimizerParams;
    /// The damping of the first trial, given the largest diagonal entry of `H`.
    fn initial_damping(&self, max_diagonal: f64) -> f64;
    /// Judge a trial step: the cost before and after it and the decrease the linear
    /// model predicted (`dx^T (lambda D dx - g)`, chi2 units); update `damping`.
    fn judge(&self, damping: &mut Damping, cost: f64, trial_cost: f64, predicted: f64) -> Verdict;
    /// The damped system was not positive definite: update `damping` and retry
    /// ([`Verdict::Reject`]) or fail ([`Verdict::GiveUp`], an indeterminate-system error).
    fn on_singular(&self, damping: &mut Damping) -> Verdict;

    /// Minimize the graph's objective from `initial`.
    fn optimize(&self, graph: &Graph, initial: Values) -> Result<OptimizationResult> {
        self.optimize_observed(graph, initial, &mut |_: &IterationRecord| {})
    }

    /// [`Optimizer::optimize`], calling `observer` after every iteration.
    fn optimize_observed(
        &self,
        graph: &Graph,
        initial: Values,
        observer: &mut dyn IterationObserver,
    ) -> Result<OptimizationResult> {
        run(self, graph, &initial, observer)
    }
}

/// Gauss-Newton: undamped steps, every one taken.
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
}

impl Optimizer for GaussNewton {
    fn params(&self) -> &OptimizerParams {
        &self.params
    }
    fn initial_damping(&self, _: f64) -> f64 {
        0.0
    }
    fn judge(&self, _: &mut Damping, _: f64, _: f64, _: f64) -> Verdict {
        Verdict::Accept
    }
    fn on_singular(&self, _: &mut Damping) -> Verdict {
        Verdict::GiveUp
    }
}

impl LevenbergMarquardt {
    /// With the given parameters.
    pub fn new(params: OptimizerParams) -> Self {
        Self { params }
    }

    fn grow(&self, damping: &mut Damping) -> Verdict {
        damping.lambda *= damping.nu;
        damping.nu *= 2.0;
        if damping.lambda > self.params.max_lambda {
            Verdict::GiveUp
        } else {
            Verdict::Reject
        }
    }
}

impl Optimizer for LevenbergMarquardt {
    fn params(&self) -> &OptimizerParams {
        &self.params
    }
    fn initial_damping(&self, max_diagonal: f64) -> f64 {
        if self.params.diagonal_damping {
            self.params.tau
        } else {
            self.params.tau * max_diagonal
        }
    }
    /// Nielsen's rule: with gain `rho = (F(x) - F(x + dx)) / predicted`, accept when
    /// `rho > 0` and set `lambda *= max(1/3, 1 - (2 rho - 1)^3)`, `nu = 2`; else
    /// `lambda *= nu`, `nu *= 2`.
    fn judge(&self, damping: &mut Damping, cost: f64, trial_cost: f64, predicted: f64) -> Verdict {
        let gain = (cost - trial_cost) / predicted;
        if gain > 0.0 && trial_cost <= cost {
            damping.lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * gain - 1.0).powi(3));
            damping.nu = 2.0;
            Verdict::Accept
        } else {
            self.grow(damping)
        }
    }
    fn on_singular(&self, damping: &mut Damping) -> Verdict {
        self.grow(damping)
    }
}

fn parallelism(threads: usize) -> Par {
    if threads <= 1 { Par::Seq } else { Par::rayon(threads) }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn state_norm(problem: &Problem<'_>) -> f64 {
    problem.state.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt()
}

fn run<O: Optimizer + ?Sized>(
    optimizer: &O,
    graph: &Graph,
    initial: &Values,
    observer: &mut dyn IterationObserver,
) -> Result<OptimizationResult> {
    let params = optimizer.params();
    let start = Instant::now();
    let mut problem = Problem::new(graph, initial, parallelism(params.threads))?;
    let n = problem.eq.dim();
    let mut cost = problem.linearize()?;
    let initial_cost = cost;
    let mut log = Vec::new();
    let mut dx = vec![0.0; n];
    let mut diagonal = vec![1.0; n];
    let marquardt = params.diagonal_damping.then_some((1e-6, 1e32));
    let mut damping = Damping { lambda: 0.0, nu: 2.0 };
    let mut termination = Termination::IterationCap;
    let mut iterations = 0;
    let singular = |problem: &Problem<'_>, variable: usize| GraphError::Indeterminate {
        key: problem.key_of_free(variable),
        reason: "the Hessian is not positive definite in its block".into(),
    };

    if n == 0 {
        termination = Termination::NoFreeVariables;
    } else {
        damping.lambda = optimizer.initial_damping(problem.eq.max_diagonal());
        problem.eq.damping_diagonal(marquardt, &mut diagonal);
        // The first factorization (at the starting damping, tiny by default) doubles as the
        // singularity check: a Hessian that is not positive definite names its variable.
        if let Err(e) = problem.eq.factorize(damping.lambda, &diagonal) {
            return Err(singular(&problem, e.variable));
        }
        // A start already at zero cost (within the tolerance) is the optimum: no step can
        // lower it, and stepping would only end at the damping limit.
        if cost <= params.absolute_tolerance {
            termination = Termination::AbsoluteCost { cost };
        }
    }
    let mut factored_lambda = Some(damping.lambda);
    // The lowest-cost iterate left for a costlier one (Gauss-Newton takes every step), and
    // the variable at which the Hessian failed after it.
    let mut lowest: Option<(Vec<crate::key::Var>, f64)> = None;
    let mut diverged = None;
    // Whether the last factor may serve the next step (module docs, "Chord steps").
    let mut chord_ready = false;
    while termination == Termination::IterationCap && iterations < params.max_iterations && n > 0 {
        iterations += 1;
        let mut rejected = 0;
        let mut chord = None;
        if let (true, Some(lambda)) = (std::mem::take(&mut chord_ready), factored_lambda) {
            solve_for_step(&mut problem, &mut dx);
            if dx.iter().all(|d| d.is_finite()) {
                let trial_cost = problem.try_step(&dx)?;
                let predicted = predicted_decrease(&dx, &problem.eq.gradient, &diagonal, lambda);
                if trial_cost < cost && model_is_accurate(cost - trial_cost, predicted) {
                    chord = Some((trial_cost, predicted));
                }
            }
            if chord.is_none() {
                factored_lambda = None;
            }
        }
        let reused_factor = chord.is_some();
        let accepted = if chord.is_some() {
            chord
        } else {
            loop {
                if factored_lambda != Some(damping.lambda) {
                    if rejected == 0 {
                        problem.eq.damping_diagonal(marquardt, &mut diagonal);
                    }
                    if let Err(e) = problem.eq.factorize(damping.lambda, &diagonal) {
                        factored_lambda = None;
                        rejected += 1;
                        match optimizer.on_singular(&mut damping) {
                            Verdict::Accept | Verdict::Reject => continue,
                            // Not at the start, which passed the check: after a step that
                            // raised the cost this is divergence, reported as such with the
                            // lowest-cost iterate; after steps that only lowered it, a
                            // singular system.
                            Verdict::GiveUp if damping.lambda == 0.0 && lowest.is_some() => {
                                diverged = Some(e.variable);
                                break None;
                            }
                            Verdict::GiveUp if damping.lambda == 0.0 => return Err(singular(&problem, e.variable)),
                            Verdict::GiveUp => break None,
                        }
                    }
                    factored_lambda = Some(damping.lambda);
                }
                solve_for_step(&mut problem, &mut dx);
                if let Some(bad) = dx.iter().position(|d| !d.is_finite()) {
                    return Err(GraphError::Indeterminate {
                        key: problem.key_of_free(problem.eq.variable_of_column(bad)),
                        reason: "the Newton step is not finite".into(),
                    });
                }
                let trial_cost = problem.try_step(&dx)?;
                let predicted = predicted_decrease(&dx, &problem.eq.gradient, &diagonal, damping.lambda);
                match optimizer.judge(&mut damping, cost, trial_cost, predicted) {
                    Verdict::Accept => break Some((trial_cost, predicted)),
                    Verdict::Reject => rejected += 1,
                    Verdict::GiveUp => break None,
                }
            }
        };
        let step_norm = norm(&dx);
        let Some((trial_cost, predicted)) = accepted else {
            termination = match (diverged, lowest.take()) {
                (Some(variable), Some((state, lowest_cost))) => {
                    problem.state = state;
                    cost = lowest_cost;
                    Termination::Diverged {
                        variable: problem.key_of_free(variable),
                    }
                }
                _ => Termination::DampingLimit,
            };
            let record = IterationRecord {
                iteration: iterations,
                cost,
                lambda: damping.lambda,
                step_norm,
                rejected,
                reused_factor,
                seconds: start.elapsed().as_secs_f64(),
            };
            observer.on_iteration(&record);
            log.push(record);
            break;
        };
        let decrease = cost - trial_cost;
        let x_norm = state_norm(&problem);
        if trial_cost > cost && lowest.as_ref().is_none_or(|(_, c)| cost < *c) {
            lowest = Some((problem.state.clone(), cost));
        }
        problem.accept_step();
        let old_cost = cost;
        let record = IterationRecord {
            iteration: iterations,
            cost: trial_cost,
            lambda: damping.lambda,
            step_norm,
            rejected,
            reused_factor,
            seconds: start.elapsed().as_secs_f64(),
        };
        observer.on_iteration(&record);
        log.push(record);
        chord_ready = params.reuse_factor
            && model_is_accurate(decrease, predicted)
            && decrease <= CHORD_MODEL_TOLERANCE * old_cost;
        if trial_cost <= params.absolute_tolerance {
            termination = Termination::AbsoluteCost { cost: trial_cost };
        } else if decrease.abs() <= params.relative_tolerance * old_cost {
            termination = Termination::RelativeDecrease {
                decrease: decrease.abs() / old_cost,
            };
        } else if step_norm <= params.step_tolerance * (x_norm + params.step_tolerance) {
            termination = Termination::SmallStep { step_norm };
        }
        if termination != Termination::IterationCap {
            cost = trial_cost;
            break;
        }
        cost = trial_cost;
        problem.assemble();
        if !chord_ready {
            factored_lambda = None;
        }
    }
    Ok(OptimizationResult {
        values: problem.values(),
        initial_cost,
        final_cost: cost,
        iterations,
        converged: termination.converged(),
        termination,
        gauge: problem.gauge.clone(),
        log,
        solve_seconds: start.elapsed().as_secs_f64(),
        factor_nnz: problem.eq.factor_nnz(),
    })
}
