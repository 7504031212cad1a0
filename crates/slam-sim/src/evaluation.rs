//! All metrics of one estimate against one log's reference, as one serializable record.

use serde::{Deserialize, Serialize};
use slam_core::{Estimate, EstimatedPose, Log, Pose2};

use crate::metrics::{PosePair, ate, landmark_rmse, landmark_rmse_assigned, match_by_time, pose_nees, rpe};

/// Largest time difference, seconds, at which an estimated pose is paired with a reference
/// pose (GPS fixes fall between the estimate's steps).
pub const DEFAULT_MAX_DT: f64 = 0.05;

/// Poses whose covariance has `min eigenvalue <= NEES_MIN_CONDITION * max eigenvalue` are
/// left out of the NEES mean: a numerically singular covariance (the start, or the first
/// steps of a two-input motion model, whose covariance has rank 2) turns second-order errors
/// into arbitrarily large NEES values.
pub const NEES_MIN_CONDITION: f64 = 1e-9;

/// Separation, in matched poses, of the relative pose error.
pub const DEFAULT_RPE_DELTA: usize = 10;

/// The metrics of one run. `None` where a metric is undefined (no reference, no heading
/// for RPE/NEES, no covariance, no landmark ids shared with the truth).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Back end that produced the estimate.
    pub backend: String,
    /// Number of estimated poses.
    pub poses: usize,
    /// Estimated poses matched to a reference pose by time.
    pub matched_poses: usize,
    /// ATE RMSE after the best SE(2) alignment, metres.
    pub ate_rmse: Option<f64>,
    /// ATE RMSE without alignment (meaningful when the start is anchored), metres.
    pub ate_rmse_unaligned: Option<f64>,
    /// Largest aligned position error, metres.
    pub ate_max: Option<f64>,
    /// RPE translation RMSE over [`DEFAULT_RPE_DELTA`] matched poses, metres.
    pub rpe_translation: Option<f64>,
    /// RPE rotation RMSE over [`DEFAULT_RPE_DELTA`] matched poses, radians.
    pub rpe_rotation: Option<f64>,
    /// Position error of the last matched pose, unaligned, metres.
    pub final_position_error: Option<f64>,
    /// Landmark RMSE (matched by [`LandmarkMatching`], in the ATE-aligned frame), metres.
    pub landmark_rmse: Option<f64>,
    /// Number of estimated landmarks.
    pub landmarks: usize,
    /// Estimated landmarks matched to true ones.
    pub matched_landmarks: usize,
    /// Mean pose NEES over the matched poses with a reference heading and a covariance that
    /// is not numerically singular (see [`NEES_MIN_CONDITION`]); 3 for a consistent estimator.
    pub nees_mean: Option<f64>,
}

/// How estimated landmarks are paired with the true ones for the map error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LandmarkMatching {
    /// By id: the estimate's ids are the observations' ids (known association).
    ById,
    /// One to one by position within `cutoff` metres ([`landmark_rmse_assigned`]): the
    /// estimate's ids are the back end's own (unknown association).
    Assigned {
        /// Largest distance of a matched pair, metres.
        cutoff: f64,
    },
}

/// Cutoff of [`LandmarkMatching::Assigned`] that `slam run` uses with an unknown
/// association, metres.
pub const DEFAULT_MATCH_CUTOFF: f64 = 1.0;

impl LandmarkMatching {
    /// How a run's map is scored: by id when the back end saw the log's ids, else one to
    /// one by position within [`DEFAULT_MATCH_CUTOFF`] (the ids were withheld, so the
    /// estimate's ids are the back end's own).
    pub fn for_run(ids_withheld: bool) -> Self {
        if ids_withheld {
            Self::Assigned {
                cutoff: DEFAULT_MATCH_CUTOFF,
            }
        } else {
            Self::ById
        }
    }
}

/// Evaluate `estimate` against the reference of `log` (its ground truth or GPS), landmarks
/// matched by id. Poses are compared at the reference's point of the robot frame
/// ([`slam_core::GroundTruth::reference_point`], e.g. a GPS antenna), so a lever arm does
/// not count as error.
pub fn evaluate(log: &Log, estimate: &Estimate) -> Evaluation {
    evaluate_with(log, estimate, LandmarkMatching::ById)
}

/// The estimated poses matched by time to the reference poses of `log`, each estimate
/// moved to the reference's point of the robot frame.
fn reference_pairs(log: &Log, estimate: &Estimate) -> Vec<PosePair> {
    log.truth
        .as_ref()
        .map(|t| {
            let at_reference: Vec<EstimatedPose> = estimate
                .poses
                .iter()
                .map(|p| {
                    let (pose, covariance) = t.reference_pose_of(&p.pose, p.covariance.as_ref());
                    EstimatedPose { pose, covariance, ..*p }
                })
                .collect();
            match_by_time(&at_reference, &t.poses, DEFAULT_MAX_DT)
        })
        .unwrap_or_default()
}

/// The position error of one matched pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    /// Time of the reference pose, seconds.
    pub time: f64,
    /// Position error after the ATE alignment of the whole path, metres.
    pub aligned: f64,
    /// Position error without alignment, metres.
    pub unaligned: f64,
    /// The pose NEES, where the reference has a heading and the estimate a covariance that
    /// is not numerically singular (the terms of [`Evaluation::nees_mean`]).
    pub nees: Option<f64>,
}

/// The error of every estimated pose matched to the reference of `log`, in time order: the
/// terms whose RMS is [`Evaluation::ate_rmse`] (aligned) and
/// [`Evaluation::ate_rmse_unaligned`]. Empty without a reference.
pub fn errors_over_time(log: &Log, estimate: &Estimate) -> Vec<PoseError> {
    let pairs = reference_pairs(log, estimate);
    let alignment = ate(&pairs, true).map_or_else(|_| Pose2::identity(), |a| a.alignment);
    pairs
        .iter()
        .map(|p| {
            let reference = p.reference.position;
            let position = p.estimate.pose.position();
            PoseError {
                time: p.reference.time,
                aligned: (reference - alignment.transform_from(&position)).norm(),
                unaligned: (reference - position).norm(),
                nees: conditioned_nees(p),
            }
        })
        .collect()
}

/// The rigid SE(2) transform that the aligned ATE applies to `estimate` ([`crate::metrics::align_se2`]
/// over the matched positions), or `None` where nothing matches a reference pose.
pub fn ate_alignment(log: &Log, estimate: &Estimate) -> Option<Pose2> {
    ate(&reference_pairs(log, estimate), true).ok().map(|a| a.alignment)
}

/// `estimate` moved by the rigid transform `t`: every pose `t * x`, every landmark `t(l)`,
/// covariances rotated with it (`J P J^T`, `J = diag(R, 1)` for a pose, `R P R^T` for a
/// landmark). With `t` = [`ate_alignment`], the estimate as the aligned ATE sees it.
pub fn transformed(estimate: &Estimate, t: &Pose2) -> Estimate {
    let r = t.rotation();
    let mut j = nalgebra::Matrix3::identity();
    j.fixed_view_mut::<2, 2>(0, 0).copy_from(&r);
    Estimate {
        backend: estimate.backend.clone(),
        poses: estimate
            .poses
            .iter()
            .map(|p| EstimatedPose {
                time: p.time,
                pose: t.compose(&p.pose),
                covariance: p.covariance.map(|c| j * c * j.transpose()),
            })
            .collect(),
        landmarks: estimate
            .landmarks
            .iter()
            .map(|l| slam_core::EstimatedLandmark {
                id: l.id,
                position: t.transform_from(&l.position),
                covariance: l.covariance.map(|c| r * c * r.transpose()),
            })
            .collect(),
    }
}

/// [`evaluate`] with landmarks paired by `matching`.
pub fn evaluate_with(log: &Log, estimate: &Estimate, matching: LandmarkMatching) -> Evaluation {
    let pairs = reference_pairs(log, estimate);
    let aligned = ate(&pairs, true).ok();
    let alignment = aligned.map_or_else(Pose2::identity, |a| a.alignment);
    let landmarks = log.truth.as_ref().and_then(|t| match matching {
        LandmarkMatching::ById => landmark_rmse(&estimate.landmarks, &t.landmarks, &alignment).ok(),
        LandmarkMatching::Assigned { cutoff } => {
            landmark_rmse_assigned(&estimate.landmarks, &t.landmarks, &alignment, cutoff).ok()
        }
    });
    let rpe = rpe(&pairs, DEFAULT_RPE_DELTA).ok();
    Evaluation {
        backend: estimate.backend.clone(),
        poses: estimate.poses.len(),
        matched_poses: pairs.len(),
        ate_rmse: aligned.map(|a| a.rmse),
        ate_rmse_unaligned: ate(&pairs, false).ok().map(|a| a.rmse),
        ate_max: aligned.map(|a| a.max),
        rpe_translation: rpe.map(|r| r.translation_rmse),
        rpe_rotation: rpe.map(|r| r.rotation_rmse),
        final_position_error: pairs
            .last()
            .map(|p| (p.reference.position - p.estimate.pose.position()).norm()),
        landmark_rmse: landmarks.map(|l| l.rmse),
        landmarks: estimate.landmarks.len(),
        matched_landmarks: landmarks.map_or(0, |l| l.matched),
        nees_mean: nees_mean(&pairs),
    }
}

/// The pose NEES of a pair with a reference heading and a covariance that is not
/// numerically singular ([`NEES_MIN_CONDITION`]).
fn conditioned_nees(p: &PosePair) -> Option<f64> {
    let heading = p.reference.heading?;
    let cov = p.estimate.covariance?;
    let eig = cov.symmetric_eigenvalues();
    (eig.min() > NEES_MIN_CONDITION * eig.max()).then_some(())?;
    let truth = Pose2::new(p.reference.position.x, p.reference.position.y, heading);
    pose_nees(&p.estimate.pose, &cov, &truth).ok()
}

fn nees_mean(pairs: &[PosePair]) -> Option<f64> {
    let values: Vec<f64> = pairs.iter().filter_map(conditioned_nees).collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

impl std::fmt::Display for Evaluation {
    /// One metric per line, `name: value`, `-` where undefined.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let show = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4}"));
        writeln!(f, "backend:              {}", self.backend)?;
        writeln!(
            f,
            "poses:                {} ({} matched to the reference)",
            self.poses, self.matched_poses
        )?;
        writeln!(
            f,
            "ATE RMSE aligned:     {} m (max {} m)",
            show(self.ate_rmse),
            show(self.ate_max)
        )?;
        writeln!(f, "ATE RMSE unaligned:   {} m", show(self.ate_rmse_unaligned))?;
        writeln!(f, "final position error: {} m", show(self.final_position_error))?;
        writeln!(
            f,
            "RPE (delta {DEFAULT_RPE_DELTA}):       {} m, {} rad",
            show(self.rpe_translation),
            show(self.rpe_rotation)
        )?;
        writeln!(
            f,
            "landmarks:            {} ({} matched), RMSE {} m",
            self.landmarks,
            self.matched_landmarks,
            show(self.landmark_rmse)
        )?;
        write!(f, "pose NEES mean:       {} (3 when consistent)", show(self.nees_mean))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::{Matrix2, Matrix3};
    use slam_core::{EstimatedLandmark, LandmarkId, OnlineSlam, Point2};

    /// Moved by its own ATE alignment, an estimate's unaligned ATE is its aligned ATE.
    #[test]
    fn the_aligned_estimate_has_the_aligned_ate_without_alignment() {
        let log = crate::Scenario::Loop.generate(3).unwrap();
        let mut odometry = crate::DeadReckoning::for_log(&log);
        for step in &log.steps {
            odometry.step(step).unwrap();
        }
        let estimate = odometry.estimate();
        let before = evaluate(&log, &estimate);
        let t = ate_alignment(&log, &estimate).unwrap();
        let after = evaluate(&log, &transformed(&estimate, &t));
        let (aligned, moved) = (before.ate_rmse.unwrap(), after.ate_rmse_unaligned.unwrap());
        assert!(aligned < before.ate_rmse_unaligned.unwrap());
        assert!((moved - aligned).abs() <= 1e-9 * aligned, "{moved} against {aligned}");
    }

    /// A quarter turn and a shift move a pose, a landmark and their covariances as rigid
    /// motions do.
    #[test]
    fn a_transform_moves_poses_landmarks_and_covariances() {
        let estimate = Estimate {
            backend: "test".into(),
            poses: vec![EstimatedPose {
                time: 0.0,
                pose: Pose2::new(1.0, 0.0, 0.0),
                covariance: Some(Matrix3::from_diagonal(&nalgebra::Vector3::new(4.0, 1.0, 0.1))),
            }],
            landmarks: vec![EstimatedLandmark {
                id: LandmarkId(0),
                position: Point2::new(1.0, 0.0),
                covariance: Some(Matrix2::new(4.0, 0.0, 0.0, 1.0)),
            }],
        };
        let moved = transformed(&estimate, &Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
        let p = &moved.poses[0];
        assert!((p.pose.x - 1.0).abs() < 1e-12 && (p.pose.y - 3.0).abs() < 1e-12);
        assert!((p.pose.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let c = p.covariance.unwrap();
        assert!((c[(0, 0)] - 1.0).abs() < 1e-12 && (c[(1, 1)] - 4.0).abs() < 1e-12 && (c[(2, 2)] - 0.1).abs() < 1e-12);
        let l = &moved.landmarks[0];
        assert!((l.position.x - 1.0).abs() < 1e-12 && (l.position.y - 3.0).abs() < 1e-12);
        let c = l.covariance.unwrap();
        assert!((c[(0, 0)] - 1.0).abs() < 1e-12 && (c[(1, 1)] - 4.0).abs() < 1e-12);
    }
}
