//! The EKF SLAM filter: construction, and the step (predict, associate, augment,
//! update) that either applies completely or leaves the state untouched; the state types are
//! in `state`, the writing of a planned step in `commit`.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3};
use slam_assoc::{Association, AssociationProblem, Associator, Candidate, CandidateTracker, JointInnovation, Pairing};
use slam_core::{
    Control, Decision, Estimate, EstimatedLandmark, EstimatedPose, InverseMeasurement, LandmarkId, LandmarkKey,
    LandmarkPosition, Log, MeasurementLinearization, MeasurementModel, MeasurementModelKind, MotionModel,
    MotionModelKind, OnlineSlam, Point2, Pose2, Start, Step,
};

use crate::config::{EkfConfig, Linearization, Mode};
use crate::covariance::Covariance;
use crate::error::{EkfError, Result, at};
use crate::innovation::{LinearizedLandmark, PredictedBlocks};
use crate::noise::check_definite;
use crate::predict::{PredictedPose, known, predict, unchanged};
use crate::update::{SparseJacobian, UpdateScratch, augment};

mod commit;
mod state;
pub use state::{EkfState, LandmarkSlot, ObservationOutcome, UpdateReport};

/// EKF SLAM (Smith, Self & Cheeseman, 1990; *Probabilistic Robotics* ch. 10): the robot
/// pose and every landmark in one Gaussian with dense covariance. Prediction is O(n),
/// an update of k observations O(k n^2) in one pass over the covariance, landmark
/// augmentation O(n). Association is any [`Associator`].
pub struct EkfSlam {
    pub(crate) motion: Box<dyn MotionModel>,
    pub(crate) measurement: Box<dyn MeasurementModel>,
    pub(crate) associator: Box<dyn Associator>,
    pub(crate) config: EkfConfig,
    pub(crate) mode: Mode,
    pub(crate) state: EkfState,
    /// The models as data, when the filter was built from them ([`EkfSlam::for_log`]):
    /// what a checkpoint saves. `None` for filters built from model objects.
    pub(crate) model_kinds: Option<(MotionModelKind, MeasurementModelKind)>,
}

impl std::fmt::Debug for EkfSlam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EkfSlam")
            .field("motion", &self.motion)
            .field("measurement", &self.measurement)
            .field("associator", &self.associator.name())
            .field("config", &self.config)
            .field("landmarks", &self.state.landmarks.len())
            .finish()
    }
}

/// A step planned by [`EkfSlam::prepare_step`] from the filter's state, not yet applied.
pub struct PreparedStep {
    step: Step,
    /// The filter's step count when it was planned.
    at: usize,
    pub(crate) plan: StepPlan,
}

impl std::fmt::Debug for PreparedStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PreparedStep")
            .field("at", &self.at)
            .field("outcomes", &self.plan.outcomes)
            .finish()
    }
}

impl PreparedStep {
    /// Per observation: what the association decided, and the key of the landmark it will
    /// update or create ([`ObservationOutcome::landmark`]). The NIS values are those of the
    /// batched update (the sequential update computes its own when applied).
    pub fn outcomes(&self) -> &[ObservationOutcome] {
        &self.plan.outcomes
    }
}

/// The plan of one step, computed before anything is written.
pub(crate) struct StepPlan {
    pub(crate) predicted: PredictedPose,
    pub(crate) outcomes: Vec<ObservationOutcome>,
    new_landmarks: Vec<(usize, InverseMeasurement)>,
    rows: Vec<SparseJacobian>,
    /// The observation of each row of `rows`.
    paired: Vec<usize>,
    /// Lower Cholesky factor of the joint innovation covariance of the pairings.
    pub(crate) chol_l: DMatrix<f64>,
    nu: DVector<f64>,
    /// `nu^T S^-1 nu` of the pairings together.
    pub(crate) joint_nis: f64,
    /// The landmarks the step's pairings update.
    pub(crate) seen: Vec<LandmarkKey>,
    /// Per observation, the landmarks inside its individual 99% gate (filled only for a
    /// plan asked for its alternatives: [`Decide::WithAlternatives`]).
    pub(crate) gated: Vec<Vec<LandmarkKey>>,
}

/// Who decides a planned step's association.
#[derive(Clone, Copy)]
pub(crate) enum Decide<'a> {
    /// The filter's associator.
    Associator,
    /// The associator, and list each observation's gated landmarks ([`StepPlan::gated`]).
    WithAlternatives,
    /// These decisions, one per observation (a landmark that is not a candidate this step
    /// is rejected).
    Given(&'a [Association]),
}

/// Squared Mahalanobis distance inside which a landmark is an alternative for an
/// observation: the chi-square 99% point for 2 degrees of freedom.
const ALTERNATIVE_GATE: f64 = 9.210_340_371_976_184;

impl EkfSlam {
    /// A filter with any motion and measurement model, the crate's or a user-written one,
    /// starting at `start` (a zero covariance is allowed: the start then defines the
    /// frame). It cannot be saved ([`slam_core::Checkpoint`]); [`EkfSlam::for_log`] can.
    /// Every back end's `new` takes the same arguments in this order.
    pub fn new(
        motion: Box<dyn MotionModel>,
        measurement: Box<dyn MeasurementModel>,
        associator: Box<dyn Associator>,
        start: Start,
        config: EkfConfig,
    ) -> Result<Self> {
        let Start {
            pose: initial_pose,
            covariance: initial_covariance,
            time: start_time,
        } = start;
        motion.validate().map_err(at("motion model"))?;
        measurement.validate().map_err(at("measurement model"))?;
        check_definite(|| "measurement noise".into(), &measurement.noise())?;
        start.validate().map_err(at("start"))?;
        let tracker = config
            .candidates
            .map(CandidateTracker::new)
            .transpose()
            .map_err(|source| EkfError::Associator {
                what: "candidate policy",
                source,
            })?;
        let mut cov = Covariance::zeros(3, 3 + 2 * config.reserve_landmarks);
        for r in 0..3 {
            for c in 0..3 {
                cov.set(r, c, 0.5 * (initial_covariance[(r, c)] + initial_covariance[(c, r)]));
            }
        }
        let state = EkfState {
            mean: vec![initial_pose.x, initial_pose.y, initial_pose.theta],
            cov,
            landmarks: Vec::new(),
            next_key: 0,
            time: start_time,
            steps: 0,
            prior_pose: initial_pose,
            path: vec![EstimatedPose {
                time: start_time,
                pose: initial_pose,
                covariance: Some(initial_covariance),
            }],
            report: UpdateReport::default(),
            tracker,
            scratch: UpdateScratch::default(),
        };
        Ok(Self {
            motion,
            measurement,
            associator,
            config,
            mode: Mode::Slam,
            state,
            model_kinds: None,
        })
    }

    /// A filter for a log: its models, initial pose and covariance and start time.
    pub fn for_log(log: &Log, associator: Box<dyn Associator>, config: EkfConfig) -> Result<Self> {
        let mut filter = Self::new(
            Box::new(log.motion),
            Box::new(log.measurement),
            associator,
            log.start(),
            config,
        )?;
        filter.model_kinds = Some((log.motion, log.measurement));
        Ok(filter)
    }

    /// Localization-only: put the known `map` in the state with zero covariance (so the
    /// update never moves it) and ignore observations of landmarks not in it. Call before
    /// the first step.
    pub fn with_known_map(mut self, map: &[LandmarkPosition]) -> Result<Self> {
        if self.state.steps > 0 || !self.state.landmarks.is_empty() {
            return Err(EkfError::Config("a known map must be set before the first step".into()));
        }
        for (k, l) in map.iter().enumerate() {
            if !(l.position.x.is_finite() && l.position.y.is_finite()) {
                return Err(EkfError::Config(format!(
                    "known map landmark {k} ({}) is not finite",
                    l.id
                )));
            }
            let at_landmark = InverseMeasurement {
                landmark: l.position,
                jac_pose: nalgebra::Matrix2x3::zeros(),
                jac_measurement: Matrix2::zeros(),
            };
            augment(
                &mut self.state.mean,
                &mut self.state.cov,
                &at_landmark,
                &Matrix2::zeros(),
            );
            self.state.landmarks.push(LandmarkSlot {
                key: LandmarkKey::of_index(self.state.next_key),
                id: Some(l.id),
                first_estimate: l.position,
            });
            self.state.next_key += 1;
        }
        self.mode = Mode::Localization;
        Ok(self)
    }

    /// Mapping-only: step `k` puts the robot at `poses[k]`, known exactly.
    pub fn with_known_poses(mut self, poses: Vec<Pose2>) -> Result<Self> {
        if let Some(k) = poses.iter().position(|p| !p.is_finite()) {
            return Err(EkfError::Config(format!("known pose {k} is not finite")));
        }
        let p = &mut self.state.cov;
        for r in 0..3 {
            for c in 0..3 {
                p.set(r, c, 0.0);
            }
        }
        self.mode = Mode::Mapping { poses };
        Ok(self)
    }

    /// The filter's state (mean, covariance, landmarks).
    pub fn state(&self) -> &EkfState {
        &self.state
    }

    /// The current pose estimate.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.state.mean[0], self.state.mean[1], self.state.mean[2])
    }

    /// The current pose covariance.
    pub fn pose_covariance(&self) -> Matrix3<f64> {
        self.state.cov.block::<3, 3>(0, 0)
    }

    /// Number of landmarks in the state.
    pub fn landmark_count(&self) -> usize {
        self.state.landmarks.len()
    }

    /// Mean and covariance of the landmark in slot `slot`.
    pub fn landmark(&self, slot: usize) -> Option<(Point2, Matrix2<f64>)> {
        (slot < self.state.landmarks.len()).then(|| {
            let i = 3 + 2 * slot;
            (
                Point2::new(self.state.mean[i], self.state.mean[i + 1]),
                self.state.cov.block::<2, 2>(i, i),
            )
        })
    }

    /// Validate and plan `step` (prediction, association, the update) without changing the
    /// filter: the first half of [`OnlineSlam::step`]. A caller that runs the filter beside
    /// another estimator can read the step's association ([`PreparedStep::outcomes`]),
    /// prepare its own step from it, and apply both only when both succeeded.
    pub fn prepare_step(&mut self, step: &Step) -> Result<PreparedStep> {
        self.validate(step)?;
        Ok(PreparedStep {
            step: step.clone(),
            at: self.state.steps,
            plan: self.plan(step, Decide::Associator)?,
        })
    }

    /// [`EkfSlam::prepare_step`] with the association decided by `decide`.
    pub(crate) fn prepare_step_by(&mut self, step: &Step, decide: Decide<'_>) -> Result<PreparedStep> {
        self.validate(step)?;
        Ok(PreparedStep {
            step: step.clone(),
            at: self.state.steps,
            plan: self.plan(step, decide)?,
        })
    }

    /// A second filter in the same state, with its own `associator`, for a filter whose
    /// models are data ([`EkfSlam::for_log`]; `None` for one built from model objects, which
    /// cannot be copied). The path is copied too: a caller that forks often keeps it short.
    pub(crate) fn fork(&self, associator: Box<dyn Associator>) -> Option<Self> {
        let (motion, measurement) = self.model_kinds?;
        Some(Self {
            motion: Box::new(motion),
            measurement: Box::new(measurement),
            associator,
            config: self.config.clone(),
            mode: self.mode.clone(),
            state: self.state.clone(),
            model_kinds: self.model_kinds,
        })
    }

    /// Apply a step prepared from the current state: the second half of
    /// [`OnlineSlam::step`]. A step prepared before the filter last changed is refused and
    /// changes nothing.
    pub fn apply_step(&mut self, prepared: PreparedStep) -> Result<()> {
        if prepared.at != self.state.steps {
            return Err(EkfError::StalePreparedStep {
                prepared_at: prepared.at,
                now: self.state.steps,
            });
        }
        self.commit(&prepared.step, prepared.plan);
        Ok(())
    }

    /// What the last step's update did, with its NIS values.
    pub fn last_report(&self) -> &UpdateReport {
        &self.state.report
    }

    /// The association strategy's name.
    pub fn associator_name(&self) -> &'static str {
        self.associator.name()
    }

    /// The measurement of landmark `slot` predicted from `pose`, with its Jacobians at the
    /// configured linearization point; `None` where the model cannot be linearized.
    fn linearize_landmark(&self, pose: &Pose2, slot: usize) -> Option<MeasurementLinearization> {
        linearize_at(
            self.measurement.as_ref(),
            self.config.linearization,
            pose,
            &self.state,
            slot,
        )
    }

    pub(crate) fn landmark_point(&self, slot: usize) -> Point2 {
        Point2::new(self.state.mean[3 + 2 * slot], self.state.mean[4 + 2 * slot])
    }

    /// Check the step's inputs: time order, control kind and finiteness, finite
    /// measurements, a positive definite measurement noise.
    fn validate(&self, step: &Step) -> Result<()> {
        let k = self.state.steps;
        step.validate_with(self.motion.as_ref(), self.measurement.as_ref(), self.state.time)
            .map_err(at(format!("step {k}")))?;
        check_definite(|| format!("measurement noise at step {k}"), &self.measurement.noise())
    }

    fn predicted_pose(&self, control: Option<&Control>) -> Result<PredictedPose> {
        let k = self.state.steps;
        let pose = self.pose();
        match (&self.mode, control) {
            (Mode::Mapping { poses }, _) => {
                let p = poses.get(k).ok_or_else(|| {
                    EkfError::Config(format!(
                        "mapping with known poses: no pose for step {k} ({} given)",
                        poses.len()
                    ))
                })?;
                Ok(known(*p, &self.state.cov))
            }
            (_, Some(u)) => {
                let first =
                    (self.config.linearization == Linearization::FirstEstimates).then_some(&self.state.prior_pose);
                predict(self.motion.as_ref(), &pose, &self.state.cov, u, first, k)
            }
            (_, None) => Ok(unchanged(pose, &self.state.cov)),
        }
    }

    /// Everything the step will do, computed from the current state without changing it.
    fn plan(&mut self, step: &Step, decide: Decide<'_>) -> Result<StepPlan> {
        let k = self.state.steps;
        let predicted = self.predicted_pose(step.control.as_ref())?;
        let noise = self.measurement.noise();
        let mut landmarks = Vec::with_capacity(self.state.landmarks.len());
        for slot in 0..self.state.landmarks.len() {
            // A landmark at the sensor origin cannot be linearized: not a candidate this step.
            if let Some(lin) = self.linearize_landmark(&predicted.pose, slot) {
                landmarks.push(LinearizedLandmark { slot, lin });
            }
        }
        let blocks = PredictedBlocks {
            pxx: predicted.pxx,
            cross: &predicted.cross,
            cov: &self.state.cov,
            landmarks: &landmarks,
            noise,
        };
        let candidates: Vec<Candidate> = landmarks
            .iter()
            .enumerate()
            .map(|(c, l)| Candidate {
                landmark: self.state.landmarks[l.slot].key,
                id: self.state.landmarks[l.slot].id,
                predicted: l.lin.z,
                innovation_covariance: blocks.individual(c),
            })
            .collect();
        let problem = AssociationProblem {
            observations: &step.observations,
            candidates: &candidates,
            model: self.measurement.as_ref(),
            joint: Some(&blocks),
        };
        let decisions = match decide {
            Decide::Given(given) => given.to_vec(),
            Decide::Associator | Decide::WithAlternatives => {
                self.associator
                    .associate(&problem)
                    .map_err(|source| EkfError::Association {
                        step: k,
                        strategy: self.associator.name(),
                        source,
                    })?
            }
        };
        let gated = match decide {
            Decide::WithAlternatives => {
                let d = problem.distances().map_err(|source| EkfError::Association {
                    step: k,
                    strategy: self.associator.name(),
                    source,
                })?;
                (0..step.observations.len())
                    .map(|i| {
                        (0..candidates.len())
                            .filter(|&c| d.get(i, c) < ALTERNATIVE_GATE)
                            .map(|c| candidates[c].landmark)
                            .collect()
                    })
                    .collect()
            }
            _ => Vec::new(),
        };
        let mut pairings = Vec::new();
        let mut new_landmarks = Vec::new();
        let mut outcomes = Vec::with_capacity(decisions.len());
        for (i, d) in decisions.iter().enumerate() {
            let mut association = *d;
            match *d {
                Association::Landmark(key) => match candidates.iter().position(|c| c.landmark == key) {
                    Some(candidate) => pairings.push(Pairing {
                        observation: i,
                        candidate,
                    }),
                    None => association = Association::Rejected,
                },
                Association::New if self.mode == Mode::Localization => association = Association::Rejected,
                Association::New => {
                    let inv = self
                        .measurement
                        .inverse(&predicted.pose, &step.observations[i].z)
                        .map_err(at(format!("step {k} observation {i} (new landmark)")))?;
                    new_landmarks.push((i, inv));
                }
                Association::Rejected => {}
            }
            outcomes.push(ObservationOutcome {
                observation: i,
                association,
                nis: None,
                landmark: match association {
                    Association::Landmark(key) => Some(key),
                    _ => None,
                },
            });
        }
        let s = blocks.joint_innovation_covariance(&pairings);
        let chol_l = nalgebra::Cholesky::new(s.clone())
            .ok_or_else(|| EkfError::NotPositiveDefinite {
                what: format!("joint innovation covariance at step {k}"),
                kind: "",
                detail: format!("{} pairings", pairings.len()),
            })?
            .l();
        let mut nu = DVector::zeros(2 * pairings.len());
        let mut rows = Vec::with_capacity(pairings.len());
        for (a, p) in pairings.iter().enumerate() {
            let v = problem.innovation(p.observation, p.candidate);
            nu[2 * a] = v[0];
            nu[2 * a + 1] = v[1];
            let block: Matrix2<f64> = s.fixed_view::<2, 2>(2 * a, 2 * a).into_owned();
            outcomes[p.observation].nis = block.try_inverse().map(|inv| v.dot(&(inv * v)));
            let l = &landmarks[p.candidate];
            rows.push(SparseJacobian {
                slot: l.slot,
                jac_pose: l.lin.jac_pose,
                jac_landmark: l.lin.jac_landmark,
            });
        }
        let w = chol_l.solve_lower_triangular(&nu).unwrap_or_else(|| nu.clone());
        let seen = pairings.iter().map(|p| candidates[p.candidate].landmark).collect();
        // The keys `commit` gives the new landmarks, in this order.
        for (j, (i, _)) in new_landmarks.iter().enumerate() {
            if let Some(o) = outcomes.get_mut(*i) {
                o.landmark = Some(LandmarkKey::of_index(self.state.next_key + j));
            }
        }
        Ok(StepPlan {
            gated,
            predicted,
            outcomes,
            new_landmarks,
            rows,
            paired: pairings.iter().map(|p| p.observation).collect(),
            chol_l,
            joint_nis: w.norm_squared(),
            nu,
            seen,
        })
    }
}

/// The measurement of landmark `slot` predicted from `pose` and the current landmark mean,
/// with Jacobians there (`Current`) or at the landmark's first estimate (`FirstEstimates`).
fn linearize_at(
    model: &dyn MeasurementModel,
    linearization: Linearization,
    pose: &Pose2,
    st: &EkfState,
    slot: usize,
) -> Option<MeasurementLinearization> {
    let l = 3 + 2 * slot;
    let mut lin = model.linearize(pose, &Point2::new(st.mean[l], st.mean[l + 1])).ok()?;
    if linearization == Linearization::FirstEstimates {
        let first = model.linearize(pose, &st.landmarks[slot].first_estimate).ok()?;
        lin.jac_pose = first.jac_pose;
        lin.jac_landmark = first.jac_landmark;
    }
    Some(lin)
}

impl OnlineSlam for EkfSlam {
    type Error = EkfError;

    fn name(&self) -> &str {
        "ekf"
    }

    /// Predict with the control, associate the observations, add new landmarks, and apply
    /// one batched update; on any error nothing is changed.
    fn step(&mut self, step: &Step) -> Result<()> {
        let prepared = self.prepare_step(step)?;
        self.apply_step(prepared)
    }

    fn estimate(&self) -> Estimate {
        let mut landmarks: Vec<EstimatedLandmark> = self
            .state
            .landmarks
            .iter()
            .enumerate()
            .filter(|(_, l)| self.is_confirmed(l.key))
            .filter_map(|(slot, l)| {
                self.landmark(slot).map(|(position, cov)| EstimatedLandmark {
                    id: l.id.unwrap_or(LandmarkId(l.key.index())),
                    position,
                    covariance: Some(cov),
                })
            })
            .collect();
        landmarks.sort_by_key(|l| l.id);
        Estimate {
            backend: "ekf".into(),
            poses: self.state.path.clone(),
            landmarks,
        }
    }

    /// The last update's outcomes ([`EkfSlam::last_report`]) as decisions.
    fn decisions(&self) -> Option<Vec<Decision>> {
        Some(
            self.state
                .report
                .outcomes
                .iter()
                .map(|o| match (o.association, o.landmark) {
                    (Association::Landmark(key), _) => Decision::Matched(key),
                    (Association::New, Some(key)) => Decision::New(key),
                    _ => Decision::Rejected,
                })
                .collect(),
        )
    }
}
