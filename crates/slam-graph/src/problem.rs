//! The optimizer's working form of a graph: variables in slots, factors resolved to slots,
//! the gauge decided, the normal-equation structure laid out once, and flat arenas that
//! hold every factor's whitened residual and Jacobian blocks, at the current state and at
//! the trial step (a trial's cost is evaluated by linearizing there, so that an accepted
//! step is linearized once).

use faer::Par;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{GraphError, Result};
use crate::factor::{Factor, Linearization, Vars};
use crate::graph::Graph;
use crate::key::{Key, Var};
use crate::sparse::{BlockPosition, NormalEquations};
use crate::values::Values;

/// How the gauge freedom (a global rigid motion leaves the relative factors unchanged)
/// was removed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Gauge {
    /// Variables fixed by the graph (g2o `FIX`).
    Fixed(Vec<Key>),
    /// At least one prior (single-variable) factor anchors the graph.
    Prior,
    /// Neither: the first (lowest-key) pose was held fixed.
    AnchoredFirstPose(Key),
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

/// One `J_row^T J_col` product a factor adds to `H`: the factor-local indices of the two
/// variables and the block it lands in (`row` is the block row).
#[derive(Debug, Clone, Copy)]
struct Scatter {
    row_key: usize,
    col_key: usize,
    row: usize,
    col: usize,
    position: BlockPosition,
}

pub(crate) struct Problem<'g> {
    graph: &'g Graph,
    pub(crate) keys: Vec<Key>,
    pub(crate) state: Vec<Var>,
    /// Free-variable index of each slot (`None` when fixed).
    pub(crate) free: Vec<Option<usize>>,
    /// Slots of every factor's variables, flattened (factor `i`: `slot_start[i]..slot_start[i + 1]`).
    slots: Vec<usize>,
    /// Tangent dimension of each entry of `slots`.
    dims: Vec<usize>,
    slot_start: Vec<usize>,
    /// Start of factor `i`'s residual and Jacobians in `arena` (`arena_start[i + 1]` ends it).
    arena_start: Vec<usize>,
    /// Residual dimension of factor `i` (kept here so that assembly reads no factor).
    residual_dims: Vec<usize>,
    arena: Vec<f64>,
    costs: Vec<f64>,
    /// A trial step's state, and every factor linearized there (`arena`'s and `costs`'
    /// layout): kept, so that an accepted step's linearization is not computed again.
    trial: Vec<Var>,
    trial_arena: Vec<f64>,
    trial_costs: Vec<f64>,
    /// Gradient terms `(factor-local key, free variable)`, flattened like `slots`.
    gradients: Vec<(usize, usize)>,
    gradient_start: Vec<usize>,
    scatters: Vec<Scatter>,
    scatter_start: Vec<usize>,
    pub(crate) gauge: Gauge,
    pub(crate) eq: NormalEquations,
    /// Linearize on rayon's pool (`par` is not sequential). On this 2-core machine the
    /// sequential loop was as fast on M3500 and intel and 30% faster on ais2klinik (median
    /// of 7 runs: 0.074 against 0.106 s), so it is the default with the optimizer's default threads.
    parallel: bool,
}

/// Union-find root with path halving.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn is_pose(k: &Key) -> bool {
    matches!(k, Key::Pose(_) | Key::Pose3(_))
}

impl<'g> Problem<'g> {
    pub(crate) fn new(graph: &'g Graph, values: &Values, par: Par) -> Result<Self> {
        let keys = graph.sorted_keys();
        // `values` iterates in key order too, so one merge finds the state, the first value
        // that no factor constrains or that is not finite, and the first key without one.
        let mut state = Vec::with_capacity(keys.len());
        let (mut bad, mut missing) = (None, None);
        let mut next = 0;
        for (k, v) in values.iter() {
            while next < keys.len() && keys[next] < k {
                missing = missing.or(Some(keys[next]));
                next += 1;
            }
            if keys.get(next) == Some(&k) {
                if !v.is_finite() {
                    bad = bad.or(Some((k, "its initial value is not finite")));
                }
                state.push(v);
                next += 1;
            } else {
                bad = bad.or(Some((k, "no factor constrains it")));
            }
        }
        if let Some((key, reason)) = bad {
            return Err(GraphError::Indeterminate {
                key,
                reason: reason.into(),
            });
        }
        if let Some(&key) = missing.as_ref().or(keys.get(next)) {
            return Err(GraphError::MissingValue { key });
        }
        let slot = |k: &Key| keys.binary_search(k).unwrap_or(0);
        let mut slots = Vec::new();
        let mut dims = Vec::new();
        let mut slot_start = Vec::with_capacity(graph.len() + 1);
        let mut arena_start = Vec::with_capacity(graph.len() + 1);
        let mut arena_len = 0;
        let residual_dims: Vec<usize> = graph.factors().iter().map(Factor::dim).collect();
        for f in graph.factors() {
            slot_start.push(slots.len());
            arena_start.push(arena_len);
            let mut total = 0;
            for k in f.keys() {
                slots.push(slot(k));
                dims.push(k.dim());
                total += k.dim();
            }
            arena_len += f.dim() * (1 + total);
        }
        slot_start.push(slots.len());
        arena_start.push(arena_len);

        // Gauge.
        let is_prior = |f: &Factor| f.keys().len() == 1;
        let has_prior = graph.factors().iter().any(is_prior);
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
            match keys.iter().position(is_pose) {
                Some(i) => {
                    fixed[i] = true;
                    Gauge::AnchoredFirstPose(keys[i])
                }
                None => Gauge::Prior,
            }
        };

        // Every connected component needs an anchor (a fixed variable or a prior).
        let mut parent: Vec<usize> = (0..keys.len()).collect();
        let mut anchored = fixed.clone();
        for (i, f) in graph.factors().iter().enumerate() {
            let s = &slots[slot_start[i]..slot_start[i + 1]];
            for w in s.windows(2) {
                let (a, b) = (root(&mut parent, w[0]), root(&mut parent, w[1]));
                parent[a] = b;
            }
            if is_prior(f) {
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
        let mut free_dims = Vec::new();
        for (i, k) in keys.iter().enumerate() {
            if fixed[i] {
                free.push(None);
            } else {
                free.push(Some(free_dims.len()));
                free_dims.push(k.dim());
            }
        }
        // The free variables of one factor, (factor-local index, free index); one buffer
        // for every factor.
        let mut fv: Vec<(usize, usize)> = Vec::new();
        let free_of = |i: usize, fv: &mut Vec<(usize, usize)>| {
            fv.clear();
            let s = &slots[slot_start[i]..slot_start[i + 1]];
            fv.extend(s.iter().enumerate().filter_map(|(k, &s)| free[s].map(|v| (k, v))));
        };
        let mut pairs = Vec::with_capacity(slots.len());
        for i in 0..graph.len() {
            free_of(i, &mut fv);
            for (a, &(_, va)) in fv.iter().enumerate() {
                for &(_, vb) in &fv[a + 1..] {
                    pairs.push((va, vb));
                }
            }
        }
        let eq = NormalEquations::new(free_dims, &pairs, par)?;
        let mut gradients = Vec::with_capacity(slots.len());
        let mut gradient_start = Vec::with_capacity(graph.len() + 1);
        let mut scatters = Vec::with_capacity(slots.len() + pairs.len());
        let mut scatter_start = Vec::with_capacity(graph.len() + 1);
        for i in 0..graph.len() {
            gradient_start.push(gradients.len());
            scatter_start.push(scatters.len());
            free_of(i, &mut fv);
            for (a, &(ka, va)) in fv.iter().enumerate() {
                gradients.push((ka, va));
                for &(kb, vb) in &fv[a..] {
                    if let Some((position, swapped)) = eq.block(va, vb) {
                        let ((row_key, row), (col_key, col)) = if swapped {
                            ((kb, vb), (ka, va))
                        } else {
                            ((ka, va), (kb, vb))
                        };
                        scatters.push(Scatter {
                            row_key,
                            col_key,
                            row,
                            col,
                            position,
                        });
                    }
                }
            }
        }
        gradient_start.push(gradients.len());
        scatter_start.push(scatters.len());
        Ok(Self {
            graph,
            keys,
            trial: state.clone(),
            state,
            free,
            slots,
            dims,
            slot_start,
            arena_start,
            residual_dims,
            arena: vec![0.0; arena_len],
            costs: vec![0.0; graph.len()],
            trial_arena: vec![0.0; arena_len],
            trial_costs: vec![0.0; graph.len()],
            gradients,
            gradient_start,
            scatters,
            scatter_start,
            gauge,
            eq,
            parallel: !matches!(par, Par::Seq),
        })
    }

    fn factor_slots(&self, i: usize) -> (&[usize], &[usize]) {
        let r = self.slot_start[i]..self.slot_start[i + 1];
        (&self.slots[r.clone()], &self.dims[r])
    }

    /// Linearize factor `f` at `vars` into `out` (residual then Jacobians), whitened and
    /// robust-weighted; returns its cost (NaN when its error function fails).
    pub(crate) fn linearize_one(f: &Factor, vars: &Vars<'_>, dims: &[usize], out: &mut [f64]) -> f64 {
        // The residual dimension as a constant for the built-in sizes (see `assemble`).
        match f.dim() {
            3 => Self::linearize_sized(f, vars, dims, out, 3),
            6 => Self::linearize_sized(f, vars, dims, out, 6),
            2 => Self::linearize_sized(f, vars, dims, out, 2),
            m => Self::linearize_sized(f, vars, dims, out, m),
        }
    }

    #[inline(always)]
    fn linearize_sized(f: &Factor, vars: &Vars<'_>, dims: &[usize], out: &mut [f64], m: usize) -> f64 {
        let (residual, jacobians) = out.split_at_mut(m);
        if f.measurement()
            .linearize(vars, &mut Linearization::new(residual, Some(jacobians), dims))
            .is_err()
        {
            return f64::NAN;
        }
        let info = f.information();
        info.whiten_sized(residual, m);
        for col in jacobians.chunks_exact_mut(m) {
            info.whiten_sized(col, m);
        }
        let sq: f64 = residual[..m].iter().map(|r| r * r).sum();
        match f.robust() {
            None => sq,
            Some(kernel) => {
                let (rho, w) = kernel.evaluate(sq);
                let sw = w.sqrt();
                for v in out.iter_mut() {
                    *v *= sw;
                }
                rho
            }
        }
    }

    fn factor_cost(&self, f: &Factor, i: usize, state: &[Var], buffer: &mut Vec<f64>) -> f64 {
        let (slots, dims) = self.factor_slots(i);
        buffer.clear();
        buffer.resize(f.dim(), 0.0);
        let ok = f
            .measurement()
            .linearize(&Vars::new(state, slots), &mut Linearization::new(buffer, None, dims));
        if ok.is_err() {
            return f64::NAN;
        }
        let sq = f.information().chi2(buffer);
        f.robust().map_or(sq, |k| k.evaluate(sq).0)
    }

    fn check_finite(&self, total: f64, state: &[Var]) -> Result<f64> {
        if total.is_finite() {
            return Ok(total);
        }
        let mut buffer = Vec::new();
        for (i, f) in self.graph.factors().iter().enumerate() {
            if !self.factor_cost(f, i, state, &mut buffer).is_finite() {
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

    /// Linearize every factor at `state` into `arena` (laid out by `arena_start`) and its
    /// cost into `costs`, in parallel; returns the total cost, or the error naming the
    /// first factor whose cost is not finite.
    fn linearize_into(&self, state: &[Var], arena: &mut [f64], costs: &mut [f64]) -> Result<f64> {
        let factors = self.graph.factors();
        let mut chunks: Vec<&mut [f64]> = Vec::with_capacity(factors.len());
        let mut rest = arena;
        for w in self.arena_start.windows(2) {
            let (head, tail) = rest.split_at_mut(w[1] - w[0]);
            chunks.push(head);
            rest = tail;
        }
        let (slots, dims, slot_start) = (&self.slots, &self.dims, &self.slot_start);
        let one = |(i, (out, cost)): (usize, (&mut &mut [f64], &mut f64))| {
            let r = slot_start[i]..slot_start[i + 1];
            let vars = Vars::new(state, &slots[r.clone()]);
            *cost = Self::linearize_one(&factors[i], &vars, &dims[r], out);
        };
        if self.parallel {
            chunks
                .par_iter_mut()
                .zip(costs.par_iter_mut())
                .enumerate()
                .for_each(one);
        } else {
            chunks.iter_mut().zip(costs.iter_mut()).enumerate().for_each(one);
        }
        let total: f64 = costs.iter().sum();
        self.check_finite(total, state)
    }

    /// Assemble `H` and `g` at the current state; returns the cost.
    pub(crate) fn linearize(&mut self) -> Result<f64> {
        let mut arena = std::mem::take(&mut self.arena);
        let mut costs = std::mem::take(&mut self.costs);
        let total = self.linearize_into(&self.state, &mut arena, &mut costs);
        self.arena = arena;
        self.costs = costs;
        let total = total?;
        self.assemble();
        Ok(total)
    }

    /// The cost at the trial state `state (+) dx`, which is linearized there and kept
    /// ([`Problem::accept_step`] takes it), so that the linearization an accepted step
    /// needs next is this evaluation, not another (an optimizer evaluates each trial's
    /// cost anyway; only a rejected step's Jacobians are spent for nothing).
    pub(crate) fn try_step(&mut self, dx: &[f64]) -> Result<f64> {
        let mut trial = std::mem::take(&mut self.trial);
        self.retract_into(dx, &mut trial);
        let mut arena = std::mem::take(&mut self.trial_arena);
        let mut costs = std::mem::take(&mut self.trial_costs);
        let total = self.linearize_into(&trial, &mut arena, &mut costs);
        self.trial = trial;
        self.trial_arena = arena;
        self.trial_costs = costs;
        total
    }

    /// Move to the state of the last [`Problem::try_step`], with its linearization; `H` and
    /// `g` are those of the previous state until [`Problem::assemble`].
    pub(crate) fn accept_step(&mut self) {
        std::mem::swap(&mut self.state, &mut self.trial);
        std::mem::swap(&mut self.arena, &mut self.trial_arena);
        std::mem::swap(&mut self.costs, &mut self.trial_costs);
    }

    /// `H` and `g` from the linearization of the current state.
    pub(crate) fn assemble(&mut self) {
        self.eq.clear();
        for i in 0..self.residual_dims.len() {
            // The residual dimension, and the variables' dimension where all of the factor's
            // variables share it, as constants for the built-in factors' sizes, so that the
            // inner products below are unrolled (one body, specialized by inlining).
            let dims = &self.dims[self.slot_start[i]..self.slot_start[i + 1]];
            let all = |d: usize| dims.iter().all(|&x| x == d);
            match self.residual_dims[i] {
                3 if all(3) => self.assemble_factor::<3>(i, 3),
                6 if all(6) => self.assemble_factor::<6>(i, 6),
                3 => self.assemble_factor::<0>(i, 3),
                6 => self.assemble_factor::<0>(i, 6),
                2 => self.assemble_factor::<0>(i, 2),
                m => self.assemble_factor::<0>(i, m),
            }
        }
    }

    /// Add factor `i`'s `J^T r` and `J^T J` blocks (residual dimension `m`) to `g` and `H`;
    /// `D` is the dimension of every one of its variables, or 0 when they differ.
    #[inline(always)]
    fn assemble_factor<const D: usize>(&mut self, i: usize, m: usize) {
        let base = self.arena_start[i];
        let (residual, rest) = self.arena[base..self.arena_start[i + 1]].split_at(m);
        let dims = &self.dims[self.slot_start[i]..self.slot_start[i + 1]];
        let block = |k: usize| -> &[f64] {
            let (start, len) = if D > 0 {
                (m * D * k, m * D)
            } else {
                (m * dims[..k].iter().sum::<usize>(), m * dims[k])
            };
            &rest[start..start + len]
        };
        for &(k, v) in &self.gradients[self.gradient_start[i]..self.gradient_start[i + 1]] {
            self.eq.add_gradient(v, block(k), residual, m);
        }
        for s in &self.scatters[self.scatter_start[i]..self.scatter_start[i + 1]] {
            self.eq
                .add_jtj(s.position, s.row, s.col, block(s.row_key), block(s.col_key), m);
        }
    }

    /// `out = state (+) dx`: every free variable retracted by its block of `dx`.
    fn retract_into(&self, dx: &[f64], out: &mut Vec<Var>) {
        out.clear();
        out.extend(self.state.iter().zip(&self.free).map(|(v, free)| match free {
            None => *v,
            Some(i) => {
                let o = self.eq.offset(*i);
                v.retract(&dx[o..o + v.dim()])
            }
        }));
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
            // Keys and state come from the same values, so the kinds agree.
            let _ = k.insert_into(&mut out, *v);
        }
        out
    }
}
