//! What the graph front end hands its associator: each landmark's predicted measurement and
//! innovation covariances ([`super::joint`]), and the factor of an associated observation.

use slam_assoc::Candidate;
use slam_core::{LandmarkKey, MeasurementModelKind, Point2, Pose2};

use super::chain::{ChainPose, frame_turn};
use super::joint::{CandidateTerms, ChainCorrelation, RelativeInnovation};
use super::{Gating, GraphSlam, invalid};
use crate::error::Result;
use crate::factor::Factor;
use crate::factors::sensor::SensorFactor;
use crate::key::{PointKey, PoseKey};
use crate::noise::Information;

impl GraphSlam {
    /// The landmark factor of one observation from pose `pose` of landmark `point`: the
    /// generic [`SensorFactor`] of the measurement model (error the negated innovation,
    /// Jacobians the model's), or, for the built-in models of a log
    /// ([`GraphSlam::for_log`]), the graph's dedicated factor with the same error and
    /// Jacobians written out (no dynamic dispatch in the solver's loop).
    pub(super) fn landmark_factor(&self, pose: PoseKey, point: PointKey, z: &nalgebra::Vector2<f64>) -> Result<Factor> {
        let info = self
            .measurement
            .noise()
            .try_inverse()
            .ok_or_else(|| invalid("measurement noise", "not invertible"))?;
        let info = Information::point(&info, self.measurement.name())?;
        let factor = match self.model_kinds.map(|(_, m)| m) {
            Some(MeasurementModelKind::RangeBearing(rb)) => {
                Factor::range_bearing_from(pose, point, z[0], z[1], rb.sensor_offset, info)?
            }
            Some(MeasurementModelKind::RobotFrameOffset(_)) => {
                Factor::pose_point(pose, point, Point2::new(z[0], z[1]), info)?
            }
            _ => {
                let sensor = SensorFactor::new(self.measurement.clone(), pose, point, *z);
                Factor::custom(std::sync::Arc::new(sensor), info)?
            }
        };
        Ok(factor.with_robust(self.config.robust))
    }

    /// Candidates for association: every landmark, linearized at `pose` (the estimate of
    /// the chain pose `chain`), with their single and joint innovation covariances
    /// ([`joint`]).
    pub(super) fn candidates(&self, pose: &Pose2, chain: &ChainPose) -> (Vec<Candidate>, RelativeInnovation) {
        let mut joint = RelativeInnovation {
            correlation: ChainCorrelation {
                chain: *chain,
                turn: frame_turn(pose.theta - chain.pose.theta),
            },
            noise: self.measurement.noise(),
            terms: Vec::with_capacity(self.landmarks.len()),
        };
        let mut candidates = Vec::with_capacity(self.landmarks.len());
        for (index, lm) in self.landmarks.iter().enumerate() {
            let Some(position) = self.value(lm.key) else {
                continue;
            };
            let Ok(lin) = self.measurement.linearize(pose, &position) else {
                continue;
            };
            joint.terms.push(CandidateTerms {
                jac_pose: lin.jac_pose,
                landmark: lin.jac_landmark * lm.covariance * lin.jac_landmark.transpose(),
                anchor: joint.correlation.anchor(match self.config.gating {
                    Gating::SinceLastSolve => &self.solved_at,
                    Gating::SinceLastSighting => &lm.anchor,
                }),
            });
            candidates.push(Candidate {
                landmark: LandmarkKey::of_index(index),
                id: lm.id,
                predicted: lin.z,
                innovation_covariance: joint.innovation_covariance(candidates.len()),
            });
        }
        (candidates, joint)
    }
}
