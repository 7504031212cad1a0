//! Association by the ids the observations carry (simulation, or datasets with ids).

use crate::chi2::ensure_positive;
use crate::error::{AssocError, Result};
use crate::problem::{Association, AssociationProblem, Associator, cholesky2};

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

/// Probability of the chi-square gate of [`GatedKnownIds`] built by name: a consistent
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

    /// The gate at probability `p` (in `(0, 1)`) for a 2-dimensional measurement, whose
    /// chi-square quantile has the closed form `-2 ln(1 - p)`.
    pub(crate) fn at_probability_2d(p: f64) -> Self {
        Self {
            threshold: -2.0 * (1.0 - p).ln(),
        }
    }

    /// The squared-distance threshold.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
}

impl Associator for GatedKnownIds {
    fn name(&self) -> &'static str {
        "known-gated"
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        let mut out = KnownIds.associate(problem)?;
        for (i, a) in out.iter_mut().enumerate() {
            let Association::Landmark(key) = *a else { continue };
            let Some(j) = problem.candidates.iter().position(|c| c.landmark == key) else {
                continue;
            };
            let s = &problem.candidates[j].innovation_covariance;
            let chol = cholesky2(s).ok_or_else(|| AssocError::NotPositiveDefinite {
                what: format!("candidate {j} (landmark {key})"),
            })?;
            let nu = problem.innovation(i, j);
            let d2 = nu.dot(&chol.solve(&nu));
            if !d2.is_finite() {
                return Err(AssocError::NonFinite {
                    what: format!("observation {i}"),
                });
            }
            if d2 > self.threshold {
                *a = Association::Rejected;
            }
        }
        Ok(out)
    }
}
