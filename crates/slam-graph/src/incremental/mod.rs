//! Incremental smoothing: [`IncrementalSmoother`], iSAM2 on a Bayes tree.
//!
//! The estimate is kept as a Bayes tree, the factored square-root information of the whole
//! graph organised by its elimination (Kaess, Johannsson, Roberts, Ila, Leonard & Dellaert,
//! *iSAM2: Incremental smoothing and mapping using the Bayes tree*, IJRR 31(2), 2012). A clique
//! holds one or more frontal variables (a fundamental supernode of the elimination: a chain
//! of variables each of whose separators is the next variable plus the next one's
//! separator), their Gaussian conditional given the separator
//! `R delta_f + S delta_sep = d` (the variables eliminated after them that their
//! elimination connected them to), and the marginal factor it passed up to its parent, the
//! clique of the separator variable eliminated first. Every update
//!
//! 1. adds the new variables and factors, and relinearizes, every `relinearize_skip` updates,
//!    the variables whose step exceeds `relinearize_threshold` (fluid relinearization,
//!    Algorithm 5 of the paper): `theta_v <- theta_v (+) delta_v`, and every factor on them is
//!    linearized again;
//! 2. removes the top of the tree, the cliques of the new factors' variables and of the
//!    lowest variable of every relinearized factor, with all their ancestors (Algorithm 4);
//! 3. re-eliminates that part from its factors and from the marginals cached in the
//!    subtrees below it (the orphans, which are re-attached unchanged), in an approximate
//!    minimum degree order (Amestoy, Davis & Duff 1996) with the new factors' variables
//!    last (the constrained ordering of section 5.2: the next updates touch the newest
//!    variables, and they are then at the root);
//! 4. back-substitutes from the root, descending into a clique only when it was
//!    re-eliminated or its separator moved by more than `wildfire_threshold` (partial state
//!    updates, Algorithm 7).
//!
//! The factors are kept in information (Hessian) form (`hessian`); every variable and
//! factor of the core works, robust kernels included (their IRLS weights are those of the
//! linearization point). The supernodes are found by a symbolic pass over the re-eliminated top
//! (`tree`), and the tree holds no symbolic structure beyond each clique's frontals and
//! separator. The gauge comes from the factors:
//! the first update needs a prior (or the elimination names the variable it cannot
//! determine).
//!
//! An update that fails (a variable the factors do not determine, an error that is not
//! finite) returns the error and leaves the smoother as it was.

mod covariance;
mod hessian;
pub mod replay;
mod tree;

use std::collections::HashMap;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{GraphError, Result};
use crate::factor::Factor;
use crate::key::{Key, Var, VarAccess, VariableKey};
use crate::values::Values;
use hessian::{Conditional, HessianFactor};
pub use replay::{ReplayReport, replay};

/// Settings of [`IncrementalSmoother`] (GTSAM's `ISAM2Params` defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IncrementalParams {
    /// Relinearize a variable when some component of its step exceeds this.
    pub relinearize_threshold: f64,
    /// Check for relinearization every this many updates (1: every update).
    pub relinearize_skip: usize,
    /// Back-substitution stops descending below cliques whose separator moved less than this
    /// (0: every clique, every update).
    pub wildfire_threshold: f64,
}

impl Default for IncrementalParams {
    fn default() -> Self {
        Self {
            relinearize_threshold: 0.1,
            relinearize_skip: 10,
            wildfire_threshold: 0.001,
        }
    }
}

/// What one [`IncrementalSmoother::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct UpdateResult {
    /// New variables.
    pub variables_added: usize,
    /// New factors.
    pub factors_added: usize,
    /// Variables whose linearization point moved.
    pub relinearized: usize,
    /// Variables of the re-eliminated top of the tree.
    pub reeliminated: usize,
    /// Cliques whose step was recomputed by back-substitution.
    pub back_substituted: usize,
}

/// A clique of the Bayes tree: the conditional of its frontal variables given its
/// separator, and the marginal it passed up.
#[derive(Debug, Clone)]
struct Clique {
    /// Frontal variables, in elimination order (the blocks of the conditional's `R`).
    frontals: Vec<usize>,
    /// Separator variables, in the order of the conditional's `S` blocks.
    separator: Vec<usize>,
    conditional: Conditional,
    marginal: HessianFactor,
    parent: Option<usize>,
    children: Vec<usize>,
}

/// A factor of the re-elimination: where its Hessian form is.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// The cached linearization of factor `i`.
    Cached(usize),
    /// Linearization `i` of this update.
    Fresh(usize),
    /// The marginal of an orphan clique.
    Orphan(usize),
    /// The marginal of the `i`-th clique made by this update.
    Made(usize),
}

/// Incremental smoothing and mapping on a Bayes tree; see the module documentation.
#[derive(Debug, Clone, Default)]
pub struct IncrementalSmoother {
    params: IncrementalParams,
    keys: Vec<Key>,
    index: HashMap<Key, usize>,
    /// Linearization point of each variable.
    theta: Vec<Var>,
    dims: Vec<usize>,
    /// Offset of each variable's step in `delta`.
    offsets: Vec<usize>,
    delta: Vec<f64>,
    /// The variables whose step back-substitution has rewritten since the last
    /// relinearization check, each once (`unchecked_mark`): the only ones that check can
    /// find above the threshold, since every other step is what that check saw.
    unchecked: Vec<usize>,
    unchecked_mark: Vec<bool>,
    factors: Vec<Factor>,
    factor_slots: Vec<Vec<usize>>,
    linearized: Vec<HessianFactor>,
    /// The factors on each variable.
    var_factors: Vec<Vec<usize>>,
    /// The cliques (`None`: a free slot, listed in `free_cliques`).
    cliques: Vec<Option<Clique>>,
    free_cliques: Vec<usize>,
    /// The clique of each variable (`usize::MAX` before its first elimination).
    clique_of: Vec<usize>,
    /// Scratch marks of cliques, like `mark`.
    clique_mark: Vec<u64>,
    /// Elimination position of each variable (increasing over the updates).
    position: Vec<u64>,
    next_position: u64,
    updates: usize,
    /// Scratch marks, `mark[v] == generation` when set in this pass.
    mark: Vec<u64>,
    /// Scratch index of each variable of the top (in the top, then in its order).
    slot: Vec<usize>,
    /// Scratch for back-substitution: a separator's steps, a clique's step.
    buffer: (Vec<f64>, Vec<f64>),
    generation: u64,
}

impl IncrementalSmoother {
    /// An empty smoother.
    pub fn new(params: IncrementalParams) -> Result<Self> {
        let valid = |t: f64| t >= 0.0; // false for NaN; infinity: never
        if !valid(params.relinearize_threshold) || !valid(params.wildfire_threshold) || params.relinearize_skip == 0 {
            return Err(GraphError::InvalidParameter {
                name: "incremental parameters".into(),
                reason: format!("thresholds must be >= 0 and the skip >= 1, got {params:?}"),
            });
        }
        Ok(Self {
            params,
            ..Self::default()
        })
    }

    /// The settings.
    pub fn params(&self) -> &IncrementalParams {
        &self.params
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// True before the first variable.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The factors so far, in insertion order.
    pub fn factors(&self) -> &[Factor] {
        &self.factors
    }

    /// The current estimate of one variable, `theta (+) delta`.
    pub fn estimate_of(&self, key: Key) -> Option<Var> {
        self.index.get(&key).map(|&v| self.value(v))
    }

    /// The current estimate of one variable by its typed key, like [`Values::get`]:
    /// `smoother.get(PoseKey(3))` is a [`slam_core::Pose2`].
    pub fn get<K: VariableKey>(&self, key: K) -> Option<K::Value>
    where
        K::Value: VarAccess,
    {
        let var = self.estimate_of(key.into())?;
        var.get::<K::Value>().ok().copied()
    }

    /// The current estimate of every variable.
    pub fn estimate(&self) -> Values {
        let mut out = Values::new();
        for (v, k) in self.keys.iter().enumerate() {
            // Keys and values are inserted together, so the kinds agree.
            let _ = k.insert_into(&mut out, self.value(v));
        }
        out
    }

    /// The g2o chi2 `sum e^T Omega e` of every factor at the current estimate.
    pub fn chi2(&self) -> Result<f64> {
        let values = self.estimate();
        self.factors.iter().map(|f| f.chi2(&values)).sum()
    }

    fn value(&self, v: usize) -> Var {
        let o = self.offsets[v];
        self.theta[v].retract(&self.delta[o..o + self.dims[v]])
    }

    fn next_generation(&mut self) -> u64 {
        self.generation += 1;
        self.mark.resize(self.keys.len(), 0);
        self.clique_mark.resize(self.cliques.len(), 0);
        self.generation
    }

    /// Add `new_factors` and the `new_values` of the variables they introduce, and update
    /// the estimate. Every key of a new factor must be a variable already in the smoother
    /// or one of `new_values`; every new value must be used by a new factor.
    pub fn update(&mut self, new_factors: Vec<Factor>, new_values: &Values) -> Result<UpdateResult> {
        let (n_vars, n_factors) = (self.keys.len(), self.factors.len());
        let mut moved = Vec::new();
        let outcome = self.try_update(new_factors, new_values, &mut moved);
        if outcome.is_err() {
            self.roll_back(n_vars, n_factors, &moved);
        }
        outcome
    }

    /// Undo the additions of a failed update and the relinearizations `moved` (variable,
    /// previous linearization point, previous step).
    fn roll_back(&mut self, n_vars: usize, n_factors: usize, moved: &[(usize, Var, Vec<f64>)]) {
        for (v, theta, delta) in moved {
            self.theta[*v] = *theta;
            let o = self.offsets[*v];
            self.delta[o..o + delta.len()].copy_from_slice(delta);
        }
        for slots in &self.factor_slots[n_factors..] {
            for &v in slots {
                if let Some(list) = self.var_factors.get_mut(v) {
                    list.retain(|&f| f < n_factors);
                }
            }
        }
        self.factors.truncate(n_factors);
        self.factor_slots.truncate(n_factors);
        for k in &self.keys[n_vars..] {
            self.index.remove(k);
        }
        self.keys.truncate(n_vars);
        self.theta.truncate(n_vars);
        self.dims.truncate(n_vars);
        self.delta
            .truncate(self.offsets.get(n_vars).copied().unwrap_or(self.delta.len()));
        self.offsets.truncate(n_vars);
        self.var_factors.truncate(n_vars);
        self.clique_of.truncate(n_vars);
        self.position.truncate(n_vars);
        self.unchecked_mark.truncate(n_vars);
    }

    fn add_variables(&mut self, new_values: &Values) -> Result<()> {
        for (key, var) in new_values.iter() {
            if self.index.contains_key(&key) {
                return Err(GraphError::InvalidParameter {
                    name: "new values".into(),
                    reason: format!("{key} is already a variable of the smoother"),
                });
            }
            if !var.is_finite() {
                return Err(GraphError::Indeterminate {
                    key,
                    reason: "its initial value is not finite".into(),
                });
            }
            let v = self.keys.len();
            self.index.insert(key, v);
            self.keys.push(key);
            self.theta.push(var);
            self.dims.push(var.dim());
            self.offsets.push(self.delta.len());
            self.delta.extend(std::iter::repeat_n(0.0, var.dim()));
            self.var_factors.push(Vec::new());
            self.clique_of.push(usize::MAX);
            self.position.push(0);
            self.unchecked_mark.push(false);
        }
        Ok(())
    }

    fn add_factors(&mut self, new_factors: Vec<Factor>, first_new_var: usize) -> Result<()> {
        for f in new_factors {
            let slots = f
                .keys()
                .iter()
                .map(|k| self.index.get(k).copied().ok_or(GraphError::MissingValue { key: *k }))
                .collect::<Result<Vec<_>>>()?;
            let i = self.factors.len();
            for &v in &slots {
                self.var_factors[v].push(i);
            }
            self.factors.push(f);
            self.factor_slots.push(slots);
        }
        if let Some(v) = (first_new_var..self.keys.len()).find(|&v| self.var_factors[v].is_empty()) {
            return Err(GraphError::Indeterminate {
                key: self.keys[v],
                reason: "no factor of the update constrains it".into(),
            });
        }
        Ok(())
    }

    fn linearize(&self, i: usize) -> Result<HessianFactor> {
        let slots = &self.factor_slots[i];
        let dims: Vec<usize> = slots.iter().map(|&v| self.dims[v]).collect();
        HessianFactor::linearize(&self.factors[i], &self.theta, slots, &dims).ok_or_else(|| GraphError::NonFinite {
            what: format!(
                "error of factor {i} ({:?}) at its linearization point",
                self.factors[i].measurement()
            ),
            value: f64::NAN,
        })
    }

    fn try_update(
        &mut self,
        new_factors: Vec<Factor>,
        new_values: &Values,
        moved: &mut Vec<(usize, Var, Vec<f64>)>,
    ) -> Result<UpdateResult> {
        let (n_vars, n_factors) = (self.keys.len(), self.factors.len());
        self.add_variables(new_values)?;
        self.add_factors(new_factors, n_vars)?;

        // Fluid relinearization of the variables whose step is large. Only the steps
        // rewritten since the last check can have grown past the threshold (a variable
        // relinearized then is in that update's top, so its step was rewritten too): the
        // same variables, in the same order, as a scan of all of them, without its O(n).
        let check = self.updates % self.params.relinearize_skip == 0;
        if check {
            self.unchecked.sort_unstable();
            for &v in &self.unchecked {
                let o = self.offsets[v];
                let step = &self.delta[o..o + self.dims[v]];
                if step.iter().any(|d| d.abs() > self.params.relinearize_threshold) {
                    moved.push((v, self.theta[v], step.to_vec()));
                    self.theta[v] = self.theta[v].retract(step);
                }
            }
        }
        let generation = self.next_generation();
        for &(v, ..) in moved.iter() {
            self.mark[v] = generation;
        }
        let mut relinearized_factors = Vec::new();
        for &(v, ..) in moved.iter() {
            for &f in &self.var_factors[v] {
                // Listed once: by its first moved variable.
                let first_moved = self.factor_slots[f].iter().find(|&&u| self.mark[u] == generation);
                if first_moved == Some(&v) && f < n_factors {
                    relinearized_factors.push(f);
                }
            }
        }
        let fresh_ids: Vec<usize> = relinearized_factors
            .iter()
            .copied()
            .chain(n_factors..self.factors.len())
            .collect();
        let fresh = fresh_ids
            .iter()
            .map(|&i| self.linearize(i))
            .collect::<Result<Vec<_>>>()?;

        // The top of the tree: the cliques to re-eliminate, with every ancestor.
        let generation = self.next_generation();
        let mut top: Vec<usize> = (n_vars..self.keys.len()).collect();
        for &v in &top {
            self.mark[v] = generation;
        }
        let mut starts: Vec<usize> = Vec::new();
        for &f in &fresh_ids {
            let slots = &self.factor_slots[f];
            if f >= n_factors {
                starts.extend(slots.iter().copied().filter(|&v| v < n_vars));
            } else if let Some(&lowest) = slots.iter().min_by_key(|&&v| self.position[v]) {
                starts.push(lowest);
            }
        }
        let mut removed: Vec<usize> = Vec::new();
        for start in starts {
            let mut at = Some(self.clique_of[start]).filter(|&c| c != usize::MAX);
            while let Some(c) = at {
                if self.clique_mark[c] == generation {
                    break;
                }
                self.clique_mark[c] = generation;
                removed.push(c);
                let Some(clique) = self.cliques[c].as_ref() else { break };
                for &v in &clique.frontals {
                    self.mark[v] = generation;
                    top.push(v);
                }
                at = clique.parent;
            }
        }
        let orphans: Vec<usize> = removed
            .iter()
            .filter_map(|&c| self.cliques[c].as_ref())
            .flat_map(|c| c.children.iter().copied())
            .filter(|&c| self.clique_mark[c] != generation)
            .collect();

        // The factors of the top: those whose variables are all in it.
        let fresh_of: HashMap<usize, usize> = fresh_ids.iter().enumerate().map(|(k, &f)| (f, k)).collect();
        let mut sources: Vec<(Source, Vec<usize>)> = Vec::new();
        for &v in &top {
            for &f in &self.var_factors[v] {
                let slots = &self.factor_slots[f];
                // Taken once: by its first variable.
                if slots[0] == v && slots.iter().all(|&u| self.mark[u] == generation) {
                    let source = fresh_of.get(&f).map_or(Source::Cached(f), |&k| Source::Fresh(k));
                    sources.push((source, slots.clone()));
                }
            }
        }
        for &o in &orphans {
            if let Some(c) = &self.cliques[o] {
                sources.push((Source::Orphan(o), c.separator.clone()));
            }
        }

        let mut slot = std::mem::take(&mut self.slot);
        slot.resize(self.keys.len(), 0);
        for (i, &v) in top.iter().enumerate() {
            slot[v] = i;
        }
        let order = self.constrained_order(&top, &sources, n_factors, &slot);
        if let Ok(order) = &order {
            for (p, &v) in order.iter().enumerate() {
                slot[v] = p;
            }
        }
        let made = order.and_then(|order| Ok((self.eliminate_top(&order, &sources, &fresh, &slot)?, order)));
        self.slot = slot;
        let (made, order) = made?;

        // Commit: nothing below can fail.
        let result = UpdateResult {
            variables_added: self.keys.len() - n_vars,
            factors_added: self.factors.len() - n_factors,
            relinearized: moved.len(),
            reeliminated: top.len(),
            back_substituted: 0,
        };
        let mut fresh = fresh.into_iter();
        for &f in &fresh_ids {
            if let Some(h) = fresh.next() {
                if f < self.linearized.len() {
                    self.linearized[f] = h;
                } else {
                    self.linearized.push(h);
                }
            }
        }
        let made = self.commit(&order, made, &removed, &orphans);
        self.updates += 1;
        if check {
            for v in self.unchecked.drain(..) {
                self.unchecked_mark[v] = false;
            }
        }
        let back_substituted = self.back_substitute(&made, moved.iter().map(|m| m.0));
        Ok(UpdateResult {
            back_substituted,
            ..result
        })
    }

    /// An AMD order of the top's variables with the new factors' variables last.
    fn constrained_order(
        &self,
        top: &[usize],
        sources: &[(Source, Vec<usize>)],
        n_factors: usize,
        local: &[usize],
    ) -> Result<Vec<usize>> {
        if top.is_empty() {
            return Ok(Vec::new());
        }
        let mut rows_of: Vec<Vec<usize>> = vec![Vec::new(); top.len()];
        for (_, vars) in sources {
            for (a, va) in vars.iter().enumerate() {
                for vb in &vars[a + 1..] {
                    let (la, lb) = (local[*va], local[*vb]);
                    if la != lb {
                        rows_of[la.max(lb)].push(la.min(lb));
                    }
                }
            }
        }
        for r in &mut rows_of {
            r.sort_unstable();
            r.dedup();
        }
        let (order, ..) = crate::sparse::block_amd_ordering(&rows_of)?;
        let mut last = vec![false; top.len()];
        for slots in &self.factor_slots[n_factors..] {
            for v in slots {
                last[local[*v]] = true;
            }
        }
        let (free, constrained): (Vec<usize>, Vec<usize>) = order.iter().partition(|&&l| !last[l]);
        Ok(free.iter().chain(&constrained).map(|&l| top[l]).collect())
    }

    /// The marginal covariance of one variable (in its tangent space at the estimate), from
    /// the Bayes tree (`covariance`).
    pub fn marginal_covariance(&self, key: Key) -> Result<DMatrix<f64>> {
        let &v = self.index.get(&key).ok_or(GraphError::MissingValue { key })?;
        covariance::marginal(self, v)
    }
}

#[cfg(test)]
mod tests;
