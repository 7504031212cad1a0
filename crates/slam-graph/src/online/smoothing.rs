//! The incremental mode of the graph front end: every step's factors and new variables go
//! to an [`IncrementalSmoother`] (iSAM2), so the estimate the next step associates against
//! is always the smoothed one, with no batch re-solve.
//!
//! The smoother is rebuilt from a checkpoint by replaying the same updates from the same
//! initial values (the updates are deterministic), so a resumed run continues bit for bit.

use serde::{Deserialize, Serialize};

use super::GraphSlam;
use crate::error::{GraphError, Result};
use crate::factor::Factor;
use crate::graph::Graph;
use crate::incremental::{IncrementalParams, IncrementalSmoother};
use crate::key::{VarAccess, VariableKey};
use crate::values::Values;

/// The smoother with what rebuilds it.
#[derive(Debug, Clone)]
pub(super) struct Smoothed {
    pub(super) smoother: IncrementalSmoother,
    pub(super) history: UpdateHistory,
}

/// Every variable's value when it entered the smoother, and the number of factors of the
/// graph after each update.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct UpdateHistory {
    pub(super) initial: Values,
    pub(super) ends: Vec<usize>,
}

impl Smoothed {
    /// A smoother holding `factors` and `values` (the first update).
    pub(super) fn start(params: IncrementalParams, factors: Vec<Factor>, values: Values) -> Result<Self> {
        let mut smoothed = Self {
            smoother: IncrementalSmoother::new(params)?,
            history: UpdateHistory::default(),
        };
        let end = factors.len();
        smoothed.update(factors, values, end)?;
        Ok(smoothed)
    }

    /// One update; `end` is the graph's factor count after it.
    pub(super) fn update(&mut self, factors: Vec<Factor>, values: Values, end: usize) -> Result<()> {
        self.smoother.update(factors, &values)?;
        for (key, var) in values.iter() {
            key.insert_into(&mut self.history.initial, var)?;
        }
        self.history.ends.push(end);
        Ok(())
    }

    /// The smoother `history` built on `graph`, replayed.
    pub(super) fn replay(params: IncrementalParams, graph: &Graph, history: UpdateHistory) -> Result<Self> {
        let mut smoother = IncrementalSmoother::new(params)?;
        let mut start = 0;
        for &end in &history.ends {
            let factors = graph
                .factors()
                .get(start..end)
                .ok_or_else(|| GraphError::InvalidParameter {
                    name: "state file".into(),
                    reason: format!("update history ends at factor {end}, the graph has {}", graph.len()),
                })?;
            let mut values = Values::new();
            for key in factors.iter().flat_map(|f| f.keys().iter().copied()) {
                if smoother.estimate_of(key).is_none() && !values.contains(key) {
                    let var = history.initial.var(key).ok_or(GraphError::MissingValue { key })?;
                    key.insert_into(&mut values, var)?;
                }
            }
            smoother.update(factors.to_vec(), &values)?;
            start = end;
        }
        Ok(Self { smoother, history })
    }
}

impl GraphSlam {
    /// The current estimate of a variable: the smoother's in incremental mode, else the
    /// values.
    pub(super) fn value<K: VariableKey>(&self, key: K) -> Option<K::Value>
    where
        K::Value: VarAccess,
    {
        match &self.smoothed {
            Some(s) => s.smoother.get(key),
            None => self.values.get(key),
        }
    }
}
