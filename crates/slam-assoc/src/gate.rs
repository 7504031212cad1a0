//! The chi-square gate shared by the Mahalanobis, GNN and JCBB strategies.

use crate::chi2::{chi_square_quantile, ensure_positive, ensure_probability};
use crate::error::{AssocError, Result};
use crate::problem::{Association, MEASUREMENT_DIM, PairwiseDistances};

/// Two thresholds on the squared Mahalanobis distance `d^2 = nu^T S^-1 nu`:
/// a pairing is individually compatible when `d^2 < association`; an observation that is
/// left unpaired starts a new landmark when its nearest `d^2` exceeds `new_landmark`, and
/// is rejected as ambiguous otherwise (the two-gate scheme of Bailey's EKF-SLAM toolbox
/// and of *Probabilistic Robotics* section 10.3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    /// Largest `d^2` of an individually compatible pairing.
    pub association: f64,
    /// Smallest nearest `d^2` at which an unpaired observation starts a landmark.
    pub new_landmark: f64,
}

impl Gate {
    /// Gates from probabilities: `association = chi2_{p_assoc}(2)`,
    /// `new_landmark = chi2_{p_new}(2)`; `p_new >= p_assoc`.
    pub fn from_probabilities(p_association: f64, p_new_landmark: f64) -> Result<Self> {
        ensure_probability("association probability", p_association)?;
        ensure_probability("new-landmark probability", p_new_landmark)?;
        Self::from_thresholds(
            chi_square_quantile(p_association, MEASUREMENT_DIM)?,
            chi_square_quantile(p_new_landmark, MEASUREMENT_DIM)?,
        )
    }

    /// Gates from squared-distance thresholds; `0 < association <= new_landmark`.
    pub fn from_thresholds(association: f64, new_landmark: f64) -> Result<Self> {
        ensure_positive("association gate", association)?;
        if !(new_landmark.is_finite() && new_landmark >= association) {
            return Err(AssocError::InvalidParameter {
                name: "new-landmark gate",
                value: new_landmark,
                reason: "must be finite and at least the association gate",
            });
        }
        Ok(Self {
            association,
            new_landmark,
        })
    }

    /// Whether a pairing with squared distance `d2` is individually compatible.
    pub fn accepts(&self, d2: f64) -> bool {
        d2 < self.association
    }

    /// The decision for observation `i` when no landmark was assigned to it.
    pub fn unpaired(&self, distances: &PairwiseDistances, i: usize) -> Association {
        self.unpaired_excluding(distances, i, &[])
    }

    /// [`Gate::unpaired`] under mutual exclusion: a landmark gives at most one observation
    /// per scan, so the landmarks `taken` by the step's other observations cannot be this
    /// one's and do not make it ambiguous (the exclusivity of GNN's and JCBB's
    /// interpretations, Neira & Tardos 2001, section II).
    pub fn unpaired_excluding(&self, distances: &PairwiseDistances, i: usize, taken: &[bool]) -> Association {
        match distances.nearest_free(i, taken) {
            Some((_, d2)) if d2 <= self.new_landmark => Association::Rejected,
            _ => Association::New,
        }
    }
}

impl Default for Gate {
    /// 99% association gate (9.21) and a `1 - 1e-6` new-landmark gate (27.6), so that a
    /// consistent filter making thousands of observations starts no spurious landmark.
    fn default() -> Self {
        Self {
            association: 9.210_340_371_976_182,
            new_landmark: 27.631_021_115_928_547,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn default_matches_the_quantiles() {
        let g = Gate::from_probabilities(0.99, 1.0 - 1e-6).unwrap();
        assert_relative_eq!(g.association, Gate::default().association, epsilon = 1e-9);
        assert_relative_eq!(g.new_landmark, Gate::default().new_landmark, epsilon = 1e-6);
        assert!(Gate::from_probabilities(0.99, 0.95).is_err());
        assert!(Gate::from_thresholds(-1.0, 2.0).is_err());
    }
}
