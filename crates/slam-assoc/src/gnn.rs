//! Global nearest neighbour: the one-to-one assignment of minimum total distance.

use crate::assignment::min_cost_assignment;
use crate::error::Result;
use crate::gate::Gate;
use crate::problem::{Association, AssociationProblem, Associator};

/// Global nearest neighbour (Bar-Shalom & Fortmann, *Tracking and Data Association*,
/// 1988): among the gated pairings, the one-to-one assignment minimising the total
/// squared Mahalanobis distance, so two observations never take one landmark. Each
/// observation may also stay unassigned at cost equal to the association gate, solved
/// exactly by [`min_cost_assignment`] on the observations x (candidates + one "none"
/// column per observation) cost matrix. An unassigned observation is decided by
/// [`Gate::unpaired_excluding`], blind to the landmarks the assignment gave to others.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Gnn {
    gate: Gate,
}

impl Gnn {
    /// A strategy with the given gate.
    pub fn new(gate: Gate) -> Self {
        Self { gate }
    }
}

impl Associator for Gnn {
    fn name(&self) -> &'static str {
        "gnn"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        let d = problem.distances()?;
        let (n, m) = (problem.observations.len(), problem.candidates.len());
        if n == 0 {
            return Ok(Vec::new());
        }
        // Gated-out pairs cost more than any assignment that uses "none" columns instead.
        let forbidden = self.gate.association * (n as f64 + 1.0) * 4.0;
        let cols = m + n;
        let mut cost = vec![self.gate.association; n * cols];
        for i in 0..n {
            for j in 0..m {
                let d2 = d.get(i, j);
                cost[i * cols + j] = if self.gate.accepts(d2) { d2 } else { forbidden };
            }
        }
        let assignment = min_cost_assignment(&cost, n, cols);
        let paired = |i: usize, j: usize| j < m && self.gate.accepts(d.get(i, j));
        let mut taken = vec![false; m];
        for (i, &j) in assignment.iter().enumerate() {
            if paired(i, j) {
                taken[j] = true;
            }
        }
        Ok(assignment
            .iter()
            .enumerate()
            .map(|(i, &j)| {
                if paired(i, j) {
                    Association::Landmark(problem.candidates[j].landmark)
                } else {
                    self.gate.unpaired_excluding(&d, i, &taken)
                }
            })
            .collect())
    }
}
