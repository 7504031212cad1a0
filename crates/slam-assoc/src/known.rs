//! Association by the ids the observations carry (simulation, or datasets with ids).

use crate::error::{AssocError, Result};
use crate::problem::{Association, AssociationProblem, Associator};

/// Uses each observation's [`slam_core::Observation::id`]: the candidate created for that id,
/// or a new landmark when no candidate has it. An observation without an id is an error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct KnownIds;

impl Associator for KnownIds {
    fn name(&self) -> &'static str {
        "known"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        // One allocation of the final size (collecting `Result`s cannot reserve it).
        let mut out = Vec::with_capacity(problem.observations.len());
        for (i, o) in problem.observations.iter().enumerate() {
            let id = o.id.ok_or(AssocError::MissingId { observation: i })?;
            out.push(
                problem
                    .candidates
                    .iter()
                    .find(|c| c.id == Some(id))
                    .map_or(Association::New, |c| Association::Landmark(c.landmark)),
            );
        }
        Ok(out)
    }
}
