//! FastSLAM's settings: the variant, the particle count and resampling, where candidate
//! landmarks are searched, negative evidence and the weight floor.

use serde::{Deserialize, Serialize};
pub use slam_core::ExistenceModel;

use crate::error::{FastSlamError, Result};
use crate::resample::Resampling;

/// Which FastSLAM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variant {
    /// FastSLAM 1.0: proposal = motion model.
    V1,
    /// FastSLAM 2.0: proposal includes the current observations.
    V2,
}

impl Variant {
    /// The fraction of the particle count below which the effective sample size
    /// `N_eff = 1 / sum w_i^2` triggers resampling (Liu & Chen, JASA 1998): 0.5 for 1.0, 0.1
    /// for 2.0. 1.0 samples blind of the observations, so an observation leaves few
    /// particles with weight and they must be copied to stay where the posterior is. 2.0's
    /// proposal already samples there and its weights stay even (Grisetti, Stachniss &
    /// Burgard, T-RO 2007, section IV, on the improved proposal); each resampling then only
    /// drops distinct paths, which a particle filter for SLAM cannot recreate and needs at
    /// the next loop closure. 2.0's value was chosen on simulation, the median ATE over
    /// seeds of `loop` and `city` with 20 and 100 particles
    /// (`examples/resample_threshold_sweep.rs`); 1.0 keeps the customary M/2, which the
    /// same sweep does not improve on at both particle counts. A threshold below `1 / M`
    /// never triggers: `N_eff >= 1`.
    pub fn default_resample_threshold(self) -> f64 {
        match self {
            Variant::V1 => 0.5,
            Variant::V2 => 0.1,
        }
    }
}

/// Where a particle looks for the landmarks an observation may belong to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CandidateSearch {
    /// The landmark created for the observation's id (known association). Landmark keys are
    /// the ids.
    ById,
    /// Every landmark in the grid cells within `radius` of the observation's inverse-model
    /// position; the grid has square cells of side `cell_size` (unknown association).
    Spatial {
        /// Search radius, metres.
        radius: f64,
        /// Grid cell side, metres.
        cell_size: f64,
    },
}

impl CandidateSearch {
    /// The spatial search of an unknown association: every landmark within 5 m of the
    /// observation's inverse-model position, on a grid of 5 m cells (one to four cells a
    /// query).
    pub const SPATIAL: CandidateSearch = CandidateSearch::Spatial {
        radius: 5.0,
        cell_size: 5.0,
    };

    /// Where the candidates of `strategy` come from: by id for known ids, else
    /// [`CandidateSearch::SPATIAL`].
    pub fn for_strategy(strategy: slam_assoc::Strategy) -> Self {
        if strategy.uses_ids() {
            CandidateSearch::ById
        } else {
            CandidateSearch::SPATIAL
        }
    }
}

/// FastSLAM settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FastSlamConfig {
    /// 1.0 or 2.0.
    pub variant: Variant,
    /// Number of particles M.
    pub particles: usize,
    /// Resampling scheme.
    pub resampling: Resampling,
    /// Resample when the effective sample size falls below `resample_threshold * M`.
    pub resample_threshold: f64,
    /// Likelihood `p0` charged to a particle for starting a new landmark.
    pub new_landmark_likelihood: f64,
    /// Candidate landmark search.
    pub candidates: CandidateSearch,
    /// Negative evidence, if any.
    pub existence: Option<ExistenceModel>,
    /// Merge landmarks the sensor cannot tell apart: after each step, a landmark the step
    /// paired or started is fused ([`slam_core::LandmarkGaussian::fused`]) with the nearest
    /// other landmark of its particle, not observed at that step, whose predicted measurement
    /// from the particle's pose lies within this squared Mahalanobis distance of its own
    /// ([`slam_core::LandmarkGaussian::measurement_distance`]; a chi-square value, 2 degrees
    /// of freedom). With an unknown association a particle that started a landmark twice
    /// keeps both copies: each observation of the one point pairs with one copy and counts a
    /// miss for the other, so the existence counts cannot tell copies from neighbours. The
    /// merge is the pruning step of Gaussian-mixture map estimates (Vo & Ma, *The Gaussian
    /// mixture probability hypothesis density filter*, IEEE T-SP 54(11), 2006, table II;
    /// per particle in SLAM, Mullane, Vo, Adams & Vo, IEEE T-RO 27(2), 2011), judged in the
    /// sensor's measurement space rather than by the landmarks' own covariances, which a
    /// particle's fixed path makes far smaller than what the sensor resolves. Only with
    /// [`CandidateSearch::Spatial`] (known ids keep every id apart). `None`: never.
    #[serde(default)]
    pub merge_gate: Option<f64>,
    /// Lower bound on one observation's log-likelihood in the weight, so one outlier
    /// detection cannot wipe out an otherwise good particle (`None`: no bound).
    pub min_log_likelihood: Option<f64>,
    /// Seed of every random draw.
    pub seed: u64,
}

impl FastSlamConfig {
    /// FastSLAM `variant` with `particles` particles, systematic resampling when the ESS
    /// falls below [`Variant::default_resample_threshold`] `* M`, known ids, `p0` = [`slam_assoc::named::DEFAULT_P0`] (the `p0` of the `ml` strategy
    /// built by name), no negative evidence.
    pub fn new(variant: Variant, particles: usize, seed: u64) -> Self {
        Self {
            variant,
            particles,
            resampling: Resampling::Systematic,
            resample_threshold: variant.default_resample_threshold(),
            new_landmark_likelihood: slam_assoc::named::DEFAULT_P0,
            candidates: CandidateSearch::ById,
            existence: None,
            merge_gate: None,
            min_log_likelihood: None,
            seed,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let bad = |name, value, reason| Err(FastSlamError::InvalidConfig { name, value, reason });
        if self.particles == 0 {
            return bad("particles", 0.0, "need at least one particle");
        }
        if !(0.0..=1.0).contains(&self.resample_threshold) {
            return bad("resample_threshold", self.resample_threshold, "must be in [0, 1]");
        }
        if !(self.new_landmark_likelihood.is_finite() && self.new_landmark_likelihood > 0.0) {
            return bad(
                "new_landmark_likelihood",
                self.new_landmark_likelihood,
                "must be finite and > 0",
            );
        }
        if let CandidateSearch::Spatial { radius, cell_size } = self.candidates {
            if !(radius.is_finite() && radius > 0.0) {
                return bad("radius", radius, "must be finite and > 0");
            }
            if !(cell_size.is_finite() && cell_size > 0.0) {
                return bad("cell_size", cell_size, "must be finite and > 0");
            }
        }
        if let Some(gate) = self.merge_gate
            && !(gate.is_finite() && gate > 0.0)
        {
            return bad("merge_gate", gate, "must be finite and > 0");
        }
        if let Some(e) = self.existence {
            e.view.validate()?;
            if let Some(pd) = e.detection_probability
                && !(pd > 0.0 && pd < 1.0)
            {
                return bad("detection_probability", pd, "must be in (0, 1)");
            }
        }
        Ok(())
    }
}
