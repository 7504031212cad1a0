//! Individual compatibility: the nearest candidate in Mahalanobis distance, gated.

use crate::error::Result;
use crate::gate::Gate;
use crate::problem::{Association, AssociationProblem, Associator};

/// Each observation takes the candidate with the smallest `d^2 = nu^T S^-1 nu` when that
/// passes the chi-square gate (individual compatibility, Neira & Tardos 2001 eq. 4-5);
/// otherwise it starts a landmark or is rejected by [`Gate::unpaired`]. Observations are
/// decided independently, so two may take one landmark (see [`crate::Gnn`], [`crate::Jcbb`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Mahalanobis {
    gate: Gate,
}

impl Mahalanobis {
    /// A strategy with the given gate.
    pub fn new(gate: Gate) -> Self {
        Self { gate }
    }
}

impl Associator for Mahalanobis {
    fn name(&self) -> &'static str {
        "mahalanobis"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        let d = problem.distances()?;
        Ok((0..problem.observations.len())
            .map(|i| match d.nearest(i) {
                Some((j, d2)) if self.gate.accepts(d2) => Association::Landmark(problem.candidates[j].landmark),
                _ => self.gate.unpaired(&d, i),
            })
            .collect())
    }
}
