//! Merging the landmarks of a particle that the sensor cannot tell apart
//! ([`crate::FastSlamConfig::merge_gate`]).

use nalgebra::Matrix2;
use slam_core::Pose2;

use crate::config::CandidateSearch;
use crate::filter::FastSlam;
use crate::grid::{add_to_cell, query_cells, remove_from_cell};
use crate::landmark::LandmarkFilter;
use crate::particle::Particle;

/// The largest eigenvalue of a symmetric 2x2 matrix (closed form).
fn largest_eigenvalue(m: &Matrix2<f64>) -> f64 {
    let half_trace = 0.5 * (m[(0, 0)] + m[(1, 1)]);
    let half_gap = 0.5 * (m[(0, 0)] - m[(1, 1)]);
    half_trace + (half_gap * half_gap + m[(0, 1)] * m[(1, 0)]).max(0.0).sqrt()
}

impl FastSlam {
    /// Each landmark of `keys` still in `particle`, fused with the nearest other landmark of
    /// the particle whose [`slam_core::LandmarkGaussian::measurement_distance`] from the
    /// particle's pose is below `gate` and that the step did not observe (`seen`: two
    /// landmarks that one scan paired with two observations are two, however close; mutual
    /// exclusion, as GNN and JCBB assume). The one kept is the one with the larger existence
    /// count (the older on a tie), with the fused Gaussian and the larger count; the other
    /// leaves the map. A pair whose distance or fusion cannot be computed is left apart, so
    /// the merge cannot fail. Without a spatial index (known ids) nothing is merged.
    ///
    /// The candidates are the landmarks within the association's search radius
    /// ([`CandidateSearch::Spatial`]), screened in the plane: to first order `d^2 = Delta^T
    /// (Sigma_a + Sigma_b + 2 G Q G^T)^-1 Delta` for the landmarks' offset `Delta` (`G` the
    /// inverse model's Jacobian at `a`), which is at least `|Delta|^2 / (lambda_max(Sigma_a +
    /// 2 G Q G^T) + tr Sigma_b)`; a landmark whose offset exceeds twice the distance at which
    /// that bound reaches the gate (room for the linearization) is not tested. The screen
    /// takes both landmarks' covariances, so a pair is not missed for being written from the
    /// wider one's side.
    pub(crate) fn merge_unresolved(
        &self,
        particle: &mut Particle,
        keys: impl IntoIterator<Item = u64>,
        seen: &[u64],
        gate: f64,
    ) {
        let CandidateSearch::Spatial { radius, cell_size } = self.config.candidates else {
            return;
        };
        let model = self.measurement.as_ref();
        let pose = particle.pose;
        let mut near = Vec::new();
        for key in keys {
            let Some(a) = particle.landmarks.get(key).copied() else {
                continue;
            };
            let Some(spread) = self.measurement_spread(&a, &pose) else {
                continue;
            };
            near.clear();
            query_cells(&particle.cells, &a.gaussian.mean, radius, cell_size, &mut near);
            let mut nearest: Option<(u64, f64)> = None;
            for &other in &near {
                let Some(b) = particle
                    .landmarks
                    .get(other)
                    .filter(|_| other != key && !seen.contains(&other))
                else {
                    continue;
                };
                let offset = (b.gaussian.mean - a.gaussian.mean).norm_squared();
                if offset > 4.0 * gate * (spread + b.gaussian.covariance.trace()) {
                    continue;
                }
                if let Ok(d2) = a.gaussian.measurement_distance(&b.gaussian, model, &pose)
                    && d2 < gate
                    && nearest.is_none_or(|(_, best)| d2 < best)
                {
                    nearest = Some((other, d2));
                }
            }
            if let Some((other, _)) = nearest {
                self.merge_pair(particle, key, other);
            }
        }
    }

    /// `lambda_max(Sigma_a + 2 G Q G^T)`: how far, in the plane, the sensor's view of
    /// landmark `a` from `pose` spreads (`None` where the model cannot be evaluated).
    fn measurement_spread(&self, a: &LandmarkFilter, pose: &Pose2) -> Option<f64> {
        let model = self.measurement.as_ref();
        let z = model.linearize(pose, &a.gaussian.mean).ok()?.z;
        let g = model.inverse(pose, &z).ok()?.jac_measurement;
        let spread = largest_eigenvalue(&(a.gaussian.covariance + g * model.noise() * g.transpose() * 2.0));
        spread.is_finite().then_some(spread)
    }

    /// Landmarks `a` and `b` of `particle` as one (see [`FastSlam::merge_unresolved`]).
    fn merge_pair(&self, particle: &mut Particle, a: u64, b: u64) {
        let (Some(la), Some(lb)) = (particle.landmarks.get(a).copied(), particle.landmarks.get(b).copied()) else {
            return;
        };
        let Ok(fused) = la.gaussian.fused(&lb.gaussian) else {
            return;
        };
        let first = |l: &LandmarkFilter| (l.existence, std::cmp::Reverse(l.origin));
        let ((keep, kept), (gone, lost)) = if first(&lb) > first(&la) {
            ((b, lb), (a, la))
        } else {
            ((a, la), (b, lb))
        };
        particle.landmarks.remove(gone);
        if let Some(cell) = self.cell_of(&lost.gaussian.mean) {
            remove_from_cell(&mut particle.cells, cell, gone);
        }
        if let (Some(from), Some(to)) = (self.cell_of(&kept.gaussian.mean), self.cell_of(&fused.mean))
            && from != to
        {
            remove_from_cell(&mut particle.cells, from, keep);
            add_to_cell(&mut particle.cells, to, keep);
        }
        if let Some(slot) = particle.landmarks.get_mut(keep) {
            *slot = LandmarkFilter {
                gaussian: fused,
                existence: kept.existence.max(lost.existence),
                ..kept
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_eigenvalue_is_the_closed_form_of_a_symmetric_2x2() {
        let m = Matrix2::new(3.0, 1.0, 1.0, 2.0);
        let expected = m.symmetric_eigen().eigenvalues.max();
        assert!((largest_eigenvalue(&m) - expected).abs() < 1e-12);
        assert!((largest_eigenvalue(&Matrix2::new(2.0, 0.0, 0.0, 5.0)) - 5.0).abs() < 1e-15);
    }
}
