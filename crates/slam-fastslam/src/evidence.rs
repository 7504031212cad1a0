//! Negative evidence (Montemerlo, *FastSLAM*, PhD thesis, CMU 2003, section 3.5): a
//! landmark predicted inside the sensor's range and field of view that is not observed loses
//! existence evidence, and a landmark whose evidence falls too low leaves the particle's map.

use slam_core::{Point2, Pose2};

use crate::config::{CandidateSearch, ExistenceModel};
use crate::filter::FastSlam;
use crate::grid::{query_cells, remove_from_cell};
use crate::particle::Particle;

impl FastSlam {
    /// Landmarks within range and field of view that were not seen lose one count and are
    /// removed below the threshold.
    pub(crate) fn apply_negative_evidence(&self, particle: &mut Particle, seen: &[u64], e: &ExistenceModel) {
        let pose = particle.pose;
        let in_view: Vec<u64> = match self.config.candidates {
            CandidateSearch::Spatial { cell_size, .. } => {
                let mut keys = Vec::new();
                query_cells(
                    &particle.cells,
                    &pose.position(),
                    e.view.max_range,
                    cell_size,
                    &mut keys,
                );
                keys
            }
            CandidateSearch::ById => particle.landmarks.iter().map(|(k, _)| k).collect(),
        };
        for key in in_view {
            if seen.contains(&key) {
                continue;
            }
            let Some(lm) = particle.landmarks.get(key) else {
                continue;
            };
            if !self.in_view(&pose, &lm.gaussian.mean, e) {
                continue;
            }
            let mean = lm.gaussian.mean;
            let remove = match particle.landmarks.get_mut(key) {
                Some(slot) => {
                    slot.existence -= 1;
                    slot.existence < e.remove_below
                }
                None => false,
            };
            if remove {
                particle.landmarks.remove(key);
                if let Some(cell) = self.cell_of(&mean) {
                    remove_from_cell(&mut particle.cells, cell, key);
                }
            }
        }
    }

    /// Whether a landmark at `l` is inside the sensor's range and field of view from `pose`,
    /// in the sensor's own frame (range-bearing sensors may be mounted off the robot origin).
    fn in_view(&self, pose: &Pose2, l: &Point2, e: &ExistenceModel) -> bool {
        e.view.contains(self.measurement.as_ref(), pose, l)
    }
}
