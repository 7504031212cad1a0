//! Nearest neighbour in measurement space, by Euclidean distance.

use crate::chi2::ensure_positive;
use crate::error::Result;
use crate::problem::{Association, AssociationProblem, Associator};

/// Each observation takes the candidate whose predicted measurement is nearest in
/// Euclidean distance `|nu|` (angle components wrapped), or starts a new landmark when
/// the nearest is farther than `gate`. Ignores the uncertainty, so it fails where
/// landmarks are close relative to the pose uncertainty; the baseline the other
/// strategies are compared against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearestNeighbor {
    gate: f64,
}

impl NearestNeighbor {
    /// A gate the caller has checked (a constant).
    pub(crate) fn with_valid_gate(gate: f64) -> Self {
        debug_assert!(gate.is_finite() && gate > 0.0);
        Self { gate }
    }

    /// A strategy with Euclidean gate `gate` (> 0, in measurement units).
    pub fn new(gate: f64) -> Result<Self> {
        Ok(Self {
            gate: ensure_positive("nearest-neighbour gate", gate)?,
        })
    }
}

impl Associator for NearestNeighbor {
    fn name(&self) -> &'static str {
        "nn"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        problem.validate()?;
        Ok((0..problem.observations.len())
            .map(|i| {
                (0..problem.candidates.len())
                    .map(|j| (j, problem.innovation(i, j).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .filter(|&(_, d)| d <= self.gate)
                    .map_or(Association::New, |(j, _)| {
                        Association::Landmark(problem.candidates[j].landmark)
                    })
            })
            .collect())
    }
}
