//! The optimizer's working form of a graph: variables in slots, factors resolved to slots,
//! the gauge decided, the normal-equation structure laid out once.

use faer::Par;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use slam_core::{Point2, Pose2};

use crate::error::{GraphError, Result};
use crate::factor::{Factor, Measurement, Var};
use crate::graph::{Graph, var_of};
use crate::key::{Key, PoseKey};
use crate::sparse::{BlockPosition, NormalEquations};
use crate::values::Values;

/// How the gauge freedom (a global rigid motion leaves the relative factors unchanged)
/// was removed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Gauge {
    /// Variables fixed by the graph (g2o `FIX`).
    Fixed(Vec<Key>),
    /// At least one prior factor anchors the graph.
    Prior,
    /// Neither: the first (lowest-key) pose was held fixed.
    AnchoredFirstPose(PoseKey),
}

impl std::fmt::Display for Gauge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Gauge::Fixed(keys) => write!(f, "{} fixed variable(s)", keys.len()),
            Gauge::Prior => write!(f, "prior factor(s)"),
            Gauge::AnchoredFirstPose(k) => {
                write!(f, "no prior or fixed vertex: anchored the first pose ({k})")
            }
        }
    }
}

/// One factor's whitened, robust-weighted linearization (padded to 3x3).
#[derive(Debug, Clone, Copy, Default)]
struct Linearized {
    residual: Vector3<f64>,
    jacobians: [Matrix3<f64>; 2],
    cost: f64,
}

/// Where one factor's contributions go in `H`, resolved once: the diagonal block of each
/// free variable and the off-diagonal block of the pair.
#[derive(Debug, Clone, Copy)]
struct ScatterPlan {
    diagonal: [Option<(usize, BlockPosition)>; 2],
    off_diagonal: Option<OffDiagonal>,
}

/// The upper-triangle block `(row, col)` a two-variable factor fills; `swapped` when its
/// second variable is the block row.
#[derive(Debug, Clone, Copy)]
struct OffDiagonal {
    row: usize,
    col: usize,
    position: BlockPosition,
    swapped: bool,
}

pub(crate) struct Problem<'g> {
    graph: &'g Graph,
    pub(crate) keys: Vec<Key>,
    pub(crate) state: Vec<Var>,
    /// Free-variable index of each slot (`None` when fixed).
    pub(crate) free: Vec<Option<usize>>,
    factor_slots: Vec<[usize; 2]>,
    factor_arity: Vec<usize>,
    pub(crate) gauge: Gauge,
    pub(crate) eq: NormalEquations,
    plans: Vec<ScatterPlan>,
    linearized: Vec<Linearized>,
}

/// Union-find root with path halving.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl<'g> Problem<'g> {
    pub(crate) fn new(graph: &'g Graph, values: &Values, par: Par) -> Result<Self> {
        let keys: Vec<Key> = graph.keys().into_iter().collect();
        if let Some((k, _)) = values
            .poses()
            .map(|(k, v)| (Key::Pose(k), v.is_finite()))
            .chain(
                values
                    .points()
                    .map(|(k, p)| (Key::Point(k), p.x.is_finite() && p.y.is_finite())),
            )
            .find(|(k, finite)| !finite || keys.binary_search(k).is_err())
        {
            let reason = if keys.binary_search(&k).is_err() {
                "no factor constrains it"
            } else {
                "its initial value is not finite"
            };
            return Err(GraphError::Indeterminate {
                key: k,
                reason: reason.into(),
            });
        }
        let state = keys.iter().map(|&k| var_of(values, k)).collect::<Result<Vec<_>>>()?;
        let slot = |k: &Key| keys.binary_search(k).unwrap_or(0);
        let mut factor_slots = Vec::with_capacity(graph.len());
        let mut factor_arity = Vec::with_capacity(graph.len());
        for f in graph.factors() {
            let (k, n) = f.keys();
            factor_slots.push([slot(&k[0]), slot(&k[1])]);
            factor_arity.push(n);
        }

        // Gauge.
        let has_prior = graph
            .factors()
            .iter()
            .any(|f| matches!(f.measurement(), Measurement::PosePrior { .. }));
        let mut fixed = vec![false; keys.len()];
        for k in graph.fixed() {
            if let Ok(i) = keys.binary_search(k) {
                fixed[i] = true;
            }
        }
        let gauge = if !graph.fixed().is_empty() {
            Gauge::Fixed(graph.fixed().iter().copied().collect())
        } else if has_prior {
            Gauge::Prior
        } else {
            match keys.iter().position(|k| matches!(k, Key::Pose(_))) {
                Some(i) => {
                    fixed[i] = true;
                    match keys[i] {
                        Key::Pose(p) => Gauge::AnchoredFirstPose(p),
                        Key::Point(_) => Gauge::Prior,
                    }
                }
                None => Gauge::Prior,
            }
        };

        // Every connected component needs an anchor (a fixed variable or a prior).
        let mut parent: Vec<usize> = (0..keys.len()).collect();
        let mut anchored = fixed.clone();
        for (f, (s, &n)) in graph.factors().iter().zip(factor_slots.iter().zip(&factor_arity)) {
            if n == 2 {
                let (a, b) = (root(&mut parent, s[0]), root(&mut parent, s[1]));
                parent[a] = b;
            }
            if matches!(f.measurement(), Measurement::PosePrior { .. }) {
                anchored[s[0]] = true;
            }
        }
        let mut component_anchored = vec![false; keys.len()];
        for (i, &a) in anchored.iter().enumerate() {
            let r = root(&mut parent, i);
            component_anchored[r] |= a;
        }
        for (i, &key) in keys.iter().enumerate() {
            let r = root(&mut parent, i);
            if !component_anchored[r] {
                return Err(GraphError::Indeterminate {
                    key,
                    reason: "its part of the graph is not connected to any prior or fixed variable".into(),
                });
            }
        }

        let mut free = Vec::with_capacity(keys.len());
        let mut dims = Vec::new();
        for (i, k) in keys.iter().enumerate() {
            if fixed[i] {
                free.push(None);
            } else {
                free.push(Some(dims.len()));
                dims.push(k.dim());
            }
        }
        let mut pairs = Vec::with_capacity(factor_slots.len());
        for (s, &n) in factor_slots.iter().zip(&factor_arity) {
            if n == 2
                && let (Some(a), Some(b)) = (free[s[0]], free[s[1]])
            {
                pairs.push((a, b));
            }
        }
        let eq = NormalEquations::new(dims, &pairs, par)?;
        let plans = factor_slots
            .iter()
            .zip(&factor_arity)
            .map(|(s, &n)| {
                let fv = [free[s[0]], if n == 2 { free[s[1]] } else { None }];
                let diag = |v: Option<usize>| v.and_then(|v| eq.block(v, v).map(|p| (v, p)));
                let off_diagonal = match fv {
                    [Some(a), Some(b)] if a != b => {
                        let (row, col) = (a.min(b), a.max(b));
                        eq.block(row, col).map(|position| OffDiagonal {
                            row,
                            col,
                            position,
                            swapped: b < a,
                        })
                    }
                    _ => None,
                };
                ScatterPlan {
                    diagonal: [diag(fv[0]), diag(fv[1])],
                    off_diagonal,
                }
            })
            .collect();
        Ok(Self {
            graph,
            keys,
            state,
            free,
            factor_slots,
            factor_arity,
            gauge,
            eq,
            plans,
            linearized: vec![Linearized::default(); graph.len()],
        })
    }

    fn vars(&self, state: &[Var], i: usize) -> ([Var; 2], usize) {
        let s = self.factor_slots[i];
        ([state[s[0]], state[s[1]]], self.factor_arity[i])
    }

    /// Whitened, weighted linearization of factor `f` (index `i`) at `state`.
    fn linearize_one(f: &Factor, vars: &[Var]) -> Linearized {
        let Ok(ej) = f.error_jacobians(vars) else {
            return Linearized {
                cost: f64::NAN,
                ..Default::default()
            };
        };
        let s = f.information().sqrt();
        let mut residual = s * ej.error;
        let mut jacobians = [s * ej.jacobians[0], s * ej.jacobians[1]];
        let sq = residual.norm_squared();
        let cost = match f.robust() {
            None => sq,
            Some(kernel) => {
                let (rho, w) = kernel.evaluate(sq);
                let sw = w.sqrt();
                residual *= sw;
                jacobians[0] *= sw;
                jacobians[1] *= sw;
                rho
            }
        };
        Linearized {
            residual,
            jacobians,
            cost,
        }
    }

    /// The objective `sum_k rho_k(|r_k|^2)` at `state` (the g2o chi2 without kernels).
    pub(crate) fn cost(&self, state: &[Var]) -> Result<f64> {
        let total: f64 = self
            .graph
            .factors()
            .par_iter()
            .enumerate()
            .map(|(i, f)| {
                let (v, n) = self.vars(state, i);
                let ej = f.error_jacobians(&v[..n]);
                match ej {
                    Ok(ej) => {
                        let sq = f.information().chi2(&ej.error);
                        f.robust().map_or(sq, |k| k.evaluate(sq).0)
                    }
                    Err(_) => f64::NAN,
                }
            })
            .sum();
        self.check_finite(total, state)
    }

    fn check_finite(&self, total: f64, state: &[Var]) -> Result<f64> {
        if total.is_finite() {
            return Ok(total);
        }
        for (i, f) in self.graph.factors().iter().enumerate() {
            let (v, n) = self.vars(state, i);
            let bad = f
                .error_jacobians(&v[..n])
                .map_or(true, |ej| !f.information().chi2(&ej.error).is_finite());
            if bad {
                return Err(GraphError::NonFinite {
                    what: format!("error of factor {i} ({:?})", f.measurement()),
                    value: total,
                });
            }
        }
        Err(GraphError::NonFinite {
            what: "total cost".into(),
            value: total,
        })
    }

    /// Assemble `H` and `g` at the current state; returns the cost.
    pub(crate) fn linearize(&mut self) -> Result<f64> {
        let factors = self.graph.factors();
        let state = &self.state;
        let slots = &self.factor_slots;
        let arity = &self.factor_arity;
        self.linearized.par_iter_mut().enumerate().for_each(|(i, out)| {
            let s = slots[i];
            let v = [state[s[0]], state[s[1]]];
            *out = Self::linearize_one(&factors[i], &v[..arity[i]]);
        });
        let total: f64 = self.linearized.iter().map(|l| l.cost).sum();
        if !total.is_finite() {
            let state = self.state.clone();
            return self.check_finite(total, &state);
        }
        self.eq.clear();
        for (lin, plan) in self.linearized.iter().zip(&self.plans) {
            for (k, diag) in plan.diagonal.iter().enumerate() {
                if let Some((v, pos)) = *diag {
                    let jk = &lin.jacobians[k];
                    self.eq.add_gradient(v, &(jk.transpose() * lin.residual));
                    self.eq.add_block(pos, v, v, &(jk.transpose() * jk));
                }
            }
            if let Some(off) = plan.off_diagonal {
                let (jr, jc) = if off.swapped {
                    (&lin.jacobians[1], &lin.jacobians[0])
                } else {
                    (&lin.jacobians[0], &lin.jacobians[1])
                };
                self.eq
                    .add_block(off.position, off.row, off.col, &(jr.transpose() * jc));
            }
        }
        Ok(total)
    }

    /// `state (+) dx`: additive on `(x, y, theta)` (angle wrapped) and `(x, y)`.
    pub(crate) fn retract(&self, dx: &[f64]) -> Vec<Var> {
        self.state
            .iter()
            .zip(&self.free)
            .map(|(v, free)| match (v, free) {
                (_, None) => *v,
                (Var::Pose(p), Some(i)) => {
                    let o = self.eq.offset(*i);
                    Var::Pose(Pose2::new(p.x + dx[o], p.y + dx[o + 1], p.theta + dx[o + 2]))
                }
                (Var::Point(p), Some(i)) => {
                    let o = self.eq.offset(*i);
                    Var::Point(Point2::new(p.x + dx[o], p.y + dx[o + 1]))
                }
            })
            .collect()
    }

    /// The key of free variable `v`.
    pub(crate) fn key_of_free(&self, v: usize) -> Key {
        self.free
            .iter()
            .position(|f| *f == Some(v))
            .map_or(self.keys[0], |slot| self.keys[slot])
    }

    /// The state as [`Values`].
    pub(crate) fn values(&self) -> Values {
        let mut out = Values::new();
        for (k, v) in self.keys.iter().zip(&self.state) {
            match (k, v) {
                (Key::Pose(k), Var::Pose(p)) => {
                    out.insert(*k, *p);
                }
                (Key::Point(k), Var::Point(p)) => {
                    out.insert(*k, *p);
                }
                _ => {}
            }
        }
        out
    }
}
