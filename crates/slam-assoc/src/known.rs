//! Association by the ids the observations carry (simulation, or datasets with ids).

use crate::chi2::ensure_positive;
use crate::error::{AssocError, Result};
use crate::problem::{Association, AssociationProblem, Associator, cholesky2};

/// Uses each observation's [`slam_core::Observation::id`]: the candidate created for that id,
/// or a new landmark when no candidate has it. An observation without an id is an error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct KnownIds;

/// The candidate carrying observation `i`'s id, if any (an observation without an id is an
/// error): the one lookup of [`KnownIds`] and [`GatedKnownIds`].
fn candidate_of_id(problem: &AssociationProblem<'_>, i: usize) -> Result<Option<usize>> {
    let id = problem.observations[i]
        .id
        .ok_or(AssocError::MissingId { observation: i })?;
    Ok(problem.candidates.iter().position(|c| c.id == Some(id)))
}

impl Associator for KnownIds {
    fn name(&self) -> &'static str {
        "known"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        // One allocation of the final size (collecting `Result`s cannot reserve it): this
        // runs per particle and step in FastSLAM.
        let mut out = Vec::with_capacity(problem.observations.len());
        for i in 0..problem.observations.len() {
            out.push(candidate_of_id(problem, i)?.map_or(Association::New, |j| {
                Association::Landmark(problem.candidates[j].landmark)
            }));
        }
        Ok(out)
    }

    /// Ids alone decide.
    fn uses_predictions(&self) -> bool {
        false
    }
}

/// Probability of the chi-square gate of [`GatedKnownIds::default`]: a consistent
/// filter loses one true observation in 10,000 to it. Chosen on principle, as the loosest
/// of the usual validation-gate levels: on UTIAS MRCLAM (where barcodes are misread) the
/// 99% gate rejected true sightings of robot 5 while its EKF was overconfident and lost the
/// map (README, "Unknown association on UTIAS").
pub const KNOWN_ID_OUTLIER_PROBABILITY: f64 = 0.9999;

/// [`KnownIds`] that rejects misread ids: an observation whose squared Mahalanobis distance
/// to the landmark of its id exceeds `threshold` (individual compatibility, Neira & Tardos,
/// *Data association in stochastic mapping using the joint compatibility test*, IEEE T-RA
/// 17(6), 2001, eq. 4) is [`Association::Rejected`]. A misread barcode names another
/// landmark than the one seen; trusted, it drags that landmark (and the pose) towards the
/// one seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GatedKnownIds {
    threshold: f64,
}

impl GatedKnownIds {
    /// Reject pairings whose squared distance exceeds `threshold` (positive).
    pub fn new(threshold: f64) -> Result<Self> {
        Ok(Self {
            threshold: ensure_positive("known-id outlier gate", threshold)?,
        })
    }

    /// The gate at chi-square probability `p` for a `dof`-dimensional measurement.
    pub fn with_probability(p: f64, dof: usize) -> Result<Self> {
        Self::new(crate::chi2::chi_square_quantile(p, dof)?)
    }

    /// The squared-distance threshold.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
}

impl Default for GatedKnownIds {
    /// The 2-dof chi-square gate at [`KNOWN_ID_OUTLIER_PROBABILITY`], `-2 ln(1 - 0.9999)`
    /// (range-bearing measurements; [`GatedKnownIds::with_probability`] gives any other).
    fn default() -> Self {
        Self {
            threshold: 18.420_680_743_952_367,
        }
    }
}

impl Associator for GatedKnownIds {
    fn name(&self) -> &'static str {
        "known-gated"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        let mut out = Vec::with_capacity(problem.observations.len());
        for i in 0..problem.observations.len() {
            let Some(j) = candidate_of_id(problem, i)? else {
                out.push(Association::New);
                continue;
            };
            let c = &problem.candidates[j];
            let chol = cholesky2(&c.innovation_covariance).ok_or_else(|| AssocError::NotPositiveDefinite {
                what: format!("candidate {j} (landmark {})", c.landmark),
            })?;
            let nu = problem.innovation(i, j);
            let d2 = nu.dot(&chol.solve(&nu));
            if !d2.is_finite() {
                return Err(AssocError::NonFinite {
                    what: format!("observation {i}"),
                });
            }
            out.push(if d2 > self.threshold {
                Association::Rejected
            } else {
                Association::Landmark(c.landmark)
            });
        }
        Ok(out)
    }
}
