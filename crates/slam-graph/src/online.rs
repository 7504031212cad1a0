//! Graph SLAM from a [`Log`]: the full-SLAM front end.
//!
//! Every control's increment comes from the log's motion model: `x_k^-1 g(x_k, u)`, with the
//! motion model's state-space noise `R = V M V^T` rotated into the frame of `x_k`
//! (`Sigma = B R B^T`, `B = diag(R(theta_k)^T, 1)`, the Jacobian of `between` with respect
//! to its second argument). Poses are variables only at steps that observe something
//! (`keyframes`): the increments in between are composed into one SE(2) between factor.
//! Every observation becomes a landmark factor through the
//! measurement model; new landmarks are initialized from the inverse model. Association
//! goes through [`slam_assoc::Associator`], with each landmark's predicted measurement and an
//! innovation covariance `S = H_l Sigma_l H_l^T + H_x P_{j->k} H_x^T + Q`. `Sigma_l` is the
//! inverse of the landmark's information `sum J_l^T Q^-1 J_l` over its observations (pose
//! held fixed); between two solves each associated observation also moves the landmark's
//! value by that 2x2 EKF update (`K = Sigma_l H_l^T S_l^-1`, `S_l = H_l Sigma_l H_l^T + Q`,
//! the landmark update of FastSLAM, Montemerlo et al., AAAI 2002), so that the value always
//! reflects the information it is gated with. `P_{j->k}` is the odometry-only covariance of
//! the current pose `k` given the pose `j` of the landmark's last observation before the
//! last solve (its first one when it is younger), from a
//! dead-reckoned chain kept beside the estimate, so that a landmark last seen thousands of
//! steps ago (a loop closure) is gated with the drift accumulated since. This is the
//! GraphSLAM of Thrun & Montemerlo (IJRR 25(5/6), 2006), whose correspondence test (section
//! 3.5, eq. 25) uses the marginal covariance of the pose relative to the landmark, with the
//! sparse nonlinear solver of this crate.
//!
//! The whole graph is solved by Levenberg-Marquardt when the estimate is asked for (batch);
//! with [`GraphSlamConfig::solve_every`] it is also re-solved every k steps from the
//! previous solution (online mode), so the front end associates against a corrected map.

use std::sync::Mutex;

use nalgebra::{Matrix2, Matrix3};
use serde::{Deserialize, Serialize};
use slam_assoc::{Association, AssociationProblem, Associator};
use slam_core::{
    Estimate, EstimatedLandmark, EstimatedPose, LandmarkGaussian, LandmarkId, Log, MeasurementModel,
    MeasurementModelKind, MotionModel, MotionModelKind, OnlineSlam, Pose2, Start, Step,
};

use crate::error::{GraphError, Result};
use crate::factor::Factor;
use crate::graph::Graph;
use crate::key::{PointKey, PoseKey};
use crate::noise::Information;
use crate::optimizer::{GaussNewton, LevenbergMarquardt, Optimizer};
use crate::values::Values;

mod association;
mod chain;
mod checkpoint;
mod config;
mod joint;
mod keyframes;
mod smoothing;
use chain::ChainPose;
pub use checkpoint::GraphSlamCheckpoint;
pub use config::{Gating, GraphSlamConfig, ONLINE_SOLVE_EVERY, Solver};
use keyframes::{Pending, Waypoint};
use smoothing::Smoothed;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct LandmarkState {
    key: PointKey,
    id: Option<LandmarkId>,
    /// The position's covariance with the poses held fixed, updated by every observation
    /// so far ([`LandmarkGaussian`]); its mean is the landmark's value in the graph.
    covariance: Matrix2<f64>,
    /// Chain pose of the last observation before the last solve, or of the first one
    /// for a landmark made since (gating's `j`): the value moved by later observations
    /// (pose held fixed) is only as good as the drift since then.
    anchor: ChainPose,
    /// Chain pose of the last observation; the anchor from the next solve on.
    last_seen: ChainPose,
}

/// A landmark's value and covariance after one step's observations of it.
#[derive(Debug)]
struct LandmarkUpdate {
    index: usize,
    gaussian: LandmarkGaussian,
}

/// A landmark made by one step.
#[derive(Debug)]
struct NewLandmark {
    gaussian: LandmarkGaussian,
    id: Option<LandmarkId>,
}

/// The graph-SLAM front end; see the module documentation.
pub struct GraphSlam {
    config: GraphSlamConfig,
    motion: Box<dyn MotionModel>,
    measurement: std::sync::Arc<dyn MeasurementModel>,
    /// The models as data, when the front end was built from them ([`GraphSlam::for_log`]):
    /// what a checkpoint saves, and which of the graph's dedicated landmark factors applies.
    model_kinds: Option<(MotionModelKind, MeasurementModelKind)>,
    associator: Box<dyn Associator>,
    graph: Graph,
    values: Values,
    /// Time of each pose variable (keyframe), by key.
    times: Vec<f64>,
    /// Every step's pose, from its keyframe (the start, then each step with a control).
    waypoints: Vec<Waypoint>,
    /// The motion since the last keyframe.
    pending: Option<Pending>,
    /// The composed motion of each keyframe's between factor: `motions[k]` from pose `k` to
    /// pose `k + 1`.
    motions: Vec<Pending>,
    landmarks: Vec<LandmarkState>,
    /// The dead-reckoned chain's current pose and covariance `D_k`.
    chain: ChainPose,
    /// The chain pose of the last successful online solve (the start before the first).
    solved_at: ChainPose,
    steps_since_solve: usize,
    last_time: f64,
    /// Steps applied.
    steps: u64,
    /// The last batch solution, keyed by the number of factors it was computed for.
    solved: Mutex<Option<(usize, Values)>>,
    /// The incremental smoother (incremental mode).
    smoothed: Option<Smoothed>,
}

impl std::fmt::Debug for GraphSlam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GraphSlam")
            .field("poses", &self.times.len())
            .field("landmarks", &self.landmarks.len())
            .field("factors", &self.graph.len())
            .finish()
    }
}

/// A `slam-core` refusal of `what`, its cause kept as the source.
fn core_error(what: &'static str, source: slam_core::CoreError) -> GraphError {
    GraphError::Core { what, source }
}

fn invalid(name: &str, reason: impl Into<String>) -> GraphError {
    GraphError::InvalidParameter {
        name: name.into(),
        reason: reason.into(),
    }
}

impl GraphSlam {
    /// A front end for `log`'s models (as data, so it can be saved), anchored at its initial
    /// pose by a prior with the inverse of its initial covariance (or a tight 1e-9 variance
    /// when that is zero).
    pub fn for_log(log: &Log, associator: Box<dyn Associator>, config: GraphSlamConfig) -> Result<Self> {
        let mut front_end = Self::new(
            Box::new(log.motion),
            std::sync::Arc::new(log.measurement),
            associator,
            log.start(),
            config,
        )?;
        front_end.model_kinds = Some((log.motion, log.measurement));
        Ok(front_end)
    }

    /// A front end with any motion and measurement model, the crate's or a user-written
    /// one, starting at `start`: it uses the models only through their traits, and observes
    /// landmarks through [`crate::SensorFactor`]. It cannot be saved
    /// ([`slam_core::Checkpoint`]); [`GraphSlam::for_log`] can. The arguments are those of
    /// every back end's `new`, in the same order.
    pub fn new(
        motion: Box<dyn MotionModel>,
        measurement: std::sync::Arc<dyn MeasurementModel>,
        associator: Box<dyn Associator>,
        start: Start,
        config: GraphSlamConfig,
    ) -> Result<Self> {
        let Start {
            pose: initial_pose,
            covariance: initial_covariance,
            time: start_time,
        } = start;
        motion.validate().map_err(|source| core_error("motion model", source))?;
        measurement
            .validate()
            .map_err(|source| core_error("measurement model", source))?;
        start.validate().map_err(|source| core_error("start", source))?;
        let mut graph = Graph::new();
        let prior_cov = initial_covariance + Matrix3::identity() * 1e-9;
        let prior_info = prior_cov
            .try_inverse()
            .ok_or_else(|| invalid("initial covariance", "not invertible"))?;
        graph.add_factor(Factor::pose_prior(
            PoseKey(0),
            initial_pose,
            Information::pose(&slam_core::symmetrize(&prior_info), "initial pose prior")?,
        )?);
        let mut values = Values::new();
        values.insert(PoseKey(0), initial_pose);
        let smoothed = config
            .incremental
            .map(|params| Smoothed::start(params, graph.factors().to_vec(), values.clone()))
            .transpose()?;
        Ok(Self {
            config,
            motion,
            measurement,
            model_kinds: None,
            associator,
            graph,
            values,
            times: vec![start_time],
            waypoints: vec![Waypoint {
                time: start_time,
                key: PoseKey(0),
                offset: Pending::none(),
            }],
            pending: None,
            motions: Vec::new(),
            landmarks: Vec::new(),
            chain: ChainPose::start(initial_pose),
            solved_at: ChainPose::start(initial_pose),
            steps_since_solve: 0,
            last_time: start_time,
            steps: 0,
            solved: Mutex::new(None),
            smoothed,
        })
    }

    /// The factor graph built so far.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// The current values (dead reckoning and inverse-model landmarks, corrected by every
    /// online solve).
    pub fn values(&self) -> &Values {
        &self.values
    }

    fn current_key(&self) -> PoseKey {
        PoseKey(self.times.len() as u64 - 1)
    }

    fn current_pose(&self) -> Result<Pose2> {
        let key = self.current_key();
        self.value(key).ok_or(GraphError::MissingValue { key: key.into() })
    }

    /// The predicted pose and world-frame state noise `R` of one control from `pose`.
    fn motion(&self, pose: &Pose2, control: &slam_core::Control) -> Result<(Pose2, Matrix3<f64>)> {
        let core = |source| core_error("control", source);
        let predicted = self.motion.predict(pose, control).map_err(core)?;
        Ok((predicted, self.motion.state_noise(pose, control).map_err(core)?))
    }

    /// The increment of one control from `pose`, in its frame, with its covariance
    /// (floored by [`GraphSlamConfig::odometry_floor`]).
    fn increment(&self, pose: &Pose2, control: &slam_core::Control) -> Result<(Pose2, Matrix3<f64>)> {
        let (predicted, r) = self.motion(pose, control)?;
        let (increment, _, b) = pose.between_with_jacobians(&predicted);
        Ok((
            increment,
            b * r * b.transpose() + Matrix3::identity() * self.config.odometry_floor,
        ))
    }

    /// The chain advanced by one control, from its own dead-reckoned pose.
    fn advance_chain(&self, control: &slam_core::Control) -> Result<ChainPose> {
        let (predicted, r) = self.motion(&self.chain.pose, control)?;
        Ok(self.chain.advance(&self.chain.pose.between(&predicted), &r))
    }

    /// Solve the whole graph from the current values.
    /// A solve that ends above its starting cost (Gauss-Newton diverging on a stiff or
    /// badly initialized graph) gives back the starting values.
    fn solve(&self, values: Values) -> Result<Values> {
        let result = match self.config.solver {
            Solver::GaussNewton => GaussNewton::new(self.config.optimizer).optimize(&self.graph, values.clone())?,
            Solver::LevenbergMarquardt => {
                LevenbergMarquardt::new(self.config.optimizer).optimize(&self.graph, values.clone())?
            }
        };
        Ok(if result.final_cost <= result.initial_cost {
            result.values
        } else {
            values
        })
    }

    /// Everything one step adds, computed without touching the graph, so that a step that
    /// fails changes nothing.
    fn plan(&mut self, step: &Step) -> Result<Plan> {
        step.validate_with(self.motion.as_ref(), self.measurement.as_ref(), self.last_time)
            .map_err(|source| core_error("step", source))?;
        let keyframe = self.current_key();
        let mut plan = Plan {
            factors: Vec::new(),
            new_pose: None,
            new_landmarks: Vec::new(),
            updates: Vec::new(),
            chain: self.chain,
            closes_loop: false,
            pending: self.pending,
            waypoint: None,
            motion: None,
        };
        let keyframe_pose = self.current_pose()?;
        if let Some(control) = &step.control {
            let from = plan
                .pending
                .map_or(keyframe_pose, |p| keyframe_pose.compose(&p.relative));
            let (increment, covariance) = self.increment(&from, control)?;
            plan.pending = Some(match plan.pending {
                Some(pending) => pending.then(&increment, &covariance),
                None => Pending {
                    relative: increment,
                    covariance,
                },
            });
            plan.chain = self.advance_chain(control)?;
        }
        let waypoint = |key, offset| Waypoint {
            time: step.time,
            key,
            offset,
        };
        if step.observations.is_empty() {
            if step.control.is_some() {
                plan.waypoint = plan.pending.map(|p| waypoint(keyframe, p));
            }
            return Ok(plan);
        }
        // The step senses: the motion since the keyframe becomes a pose and its factor.
        let (pose, pose_key) = match plan.pending.take() {
            Some(pending) => {
                let key = PoseKey(keyframe.0 + 1);
                plan.factors.push(pending.factor(keyframe, key)?);
                let pose = keyframe_pose.compose(&pending.relative);
                plan.new_pose = Some(pose);
                plan.motion = Some(pending);
                (pose, key)
            }
            None => (keyframe_pose, keyframe),
        };
        if step.control.is_some() {
            plan.waypoint = Some(waypoint(pose_key, Pending::none()));
        }
        let (candidates, joint) = self.candidates(&pose, &plan.chain);
        let problem = AssociationProblem {
            observations: &step.observations,
            candidates: &candidates,
            model: self.measurement.as_ref(),
            joint: Some(&joint),
        };
        let decisions = self.associator.associate(&problem)?;
        let noise = self.measurement.noise().trace();
        plan.closes_loop = decisions.iter().any(|d| match d {
            Association::Landmark(index) => candidates
                .binary_search_by_key(index, |c| c.landmark)
                .is_ok_and(|c| joint.pose_part(c).trace() > noise),
            _ => false,
        });
        for (o, decision) in step.observations.iter().zip(decisions) {
            let index = match decision {
                Association::Rejected => continue,
                Association::Landmark(key) => {
                    let index = key.index();
                    let before = match plan.updates.iter().find(|u| u.index == index) {
                        Some(u) => u.gaussian,
                        None => {
                            let lm = &self.landmarks[index];
                            LandmarkGaussian {
                                mean: self
                                    .value(lm.key)
                                    .ok_or(GraphError::MissingValue { key: lm.key.into() })?,
                                covariance: lm.covariance,
                            }
                        }
                    };
                    let update = LandmarkUpdate {
                        index,
                        gaussian: before
                            .updated(self.measurement.as_ref(), &pose, &o.z)
                            .map_err(|source| core_error("observation", source))?,
                    };
                    match plan.updates.iter_mut().find(|u| u.index == index) {
                        Some(u) => *u = update,
                        None => plan.updates.push(update),
                    }
                    index
                }
                Association::New => {
                    plan.new_landmarks.push(NewLandmark {
                        gaussian: LandmarkGaussian::from_measurement(self.measurement.as_ref(), &pose, &o.z)
                            .map_err(|source| core_error("observation", source))?,
                        id: o.id,
                    });
                    self.landmarks.len() + plan.new_landmarks.len() - 1
                }
            };
            plan.factors
                .push(self.landmark_factor(pose_key, PointKey(index as u64), &o.z)?);
        }
        Ok(plan)
    }

    /// Apply a plan (cannot fail), then re-solve in online mode.
    fn apply(&mut self, step: &Step, plan: Plan) {
        if let Some(pose) = plan.new_pose {
            let key = PoseKey(self.current_key().0 + 1);
            self.values.insert(key, pose);
            self.times.push(step.time);
        }
        self.pending = plan.pending;
        self.waypoints.extend(plan.waypoint);
        self.motions.extend(plan.motion);
        for new in plan.new_landmarks {
            let key = PointKey(self.landmarks.len() as u64);
            self.values.insert(key, new.gaussian.mean);
            self.landmarks.push(LandmarkState {
                key,
                id: new.id,
                covariance: new.gaussian.covariance,
                anchor: plan.chain,
                last_seen: plan.chain,
            });
        }
        let incremental = self.smoothed.is_some();
        for update in plan.updates {
            if let Some(lm) = self.landmarks.get_mut(update.index) {
                self.values.insert(lm.key, update.gaussian.mean);
                lm.covariance = update.gaussian.covariance;
                lm.last_seen = plan.chain;
                if incremental {
                    lm.anchor = plan.chain;
                }
            }
        }
        for factor in plan.factors {
            self.graph.add_factor(factor);
        }
        self.chain = plan.chain;
        self.last_time = step.time;
        self.steps += 1;
        self.steps_since_solve += 1;
        if self.smoothed.is_some() {
            // Every step is solved (the landmarks seen now were anchored here above).
            self.solved_at = self.chain;
            return;
        }
        let closure = self.config.solve_on_loop_closure && plan.closes_loop;
        if let Some(k) = self.config.solve_every
            && (closure || self.steps_since_solve >= k.max(1))
        {
            // A failed intermediate solve keeps the unsolved values; the next one retries.
            if let Ok(values) = self.solve(self.values.clone()) {
                self.values = values;
                for lm in &mut self.landmarks {
                    lm.anchor = lm.last_seen;
                }
                self.solved_at = self.chain;
            }
            self.steps_since_solve = 0;
        }
    }

    /// The batch solution of the current graph (cached until the graph changes); in
    /// incremental mode, the smoother's estimate.
    pub fn solution(&self) -> Result<Values> {
        if let Some(smoothed) = &self.smoothed {
            return Ok(smoothed.smoother.estimate());
        }
        let factors = self.graph.len();
        if let Ok(cache) = self.solved.lock()
            && let Some((n, values)) = cache.as_ref()
            && *n == factors
        {
            return Ok(values.clone());
        }
        let values = self.solve(self.values.clone())?;
        if let Ok(mut cache) = self.solved.lock() {
            *cache = Some((factors, values.clone()));
        }
        Ok(values)
    }
}

/// What one step adds to the graph.
#[derive(Debug)]
struct Plan {
    factors: Vec<Factor>,
    new_pose: Option<Pose2>,
    new_landmarks: Vec<NewLandmark>,
    /// Existing landmarks observed, after the step's observations of them.
    updates: Vec<LandmarkUpdate>,
    /// The chain after the step.
    chain: ChainPose,
    /// Whether an observation was associated across a loop ([`GraphSlamConfig::solve_on_loop_closure`]).
    closes_loop: bool,
    /// The motion since the keyframe after the step (`None` when the step made a keyframe).
    pending: Option<Pending>,
    /// The step's pose, when it moved the robot.
    waypoint: Option<Waypoint>,
    /// The composed motion of the keyframe the step made.
    motion: Option<Pending>,
}

impl OnlineSlam for GraphSlam {
    type Error = GraphError;

    fn name(&self) -> &str {
        "graph"
    }

    /// Add the step's factors (and re-solve in online mode). A step that fails (bad input,
    /// an association error) adds nothing.
    fn step(&mut self, step: &Step) -> Result<()> {
        let plan = self.plan(step)?;
        let end = self.graph.len() + plan.factors.len();
        if let Some(smoothed) = &mut self.smoothed {
            let mut values = Values::new();
            if let Some(pose) = plan.new_pose {
                values.insert(PoseKey(self.times.len() as u64), pose);
            }
            for (i, new) in plan.new_landmarks.iter().enumerate() {
                values.insert(PointKey((self.landmarks.len() + i) as u64), new.gaussian.mean);
            }
            if !plan.factors.is_empty() {
                smoothed.update(plan.factors.clone(), values, end)?;
            }
        }
        self.apply(step, plan);
        Ok(())
    }

    /// The batch least-squares solution of every pose and landmark (without covariances:
    /// the marginals are computed on request, not per estimate). When the solve fails, the
    /// current (unsolved) values are returned.
    fn estimate(&self) -> Estimate {
        let values = self.solution().unwrap_or_else(|_| self.values.clone());
        let poses = self
            .waypoints
            .iter()
            .filter_map(|w| {
                let next = values.get(PoseKey(w.key.0 + 1));
                let motion = self.motions.get(w.key.0 as usize);
                values.get(w.key).map(|from| EstimatedPose {
                    time: w.time,
                    pose: w.pose(&from, next.as_ref().zip(motion)),
                    covariance: None,
                })
            })
            .collect();
        let landmarks = self
            .landmarks
            .iter()
            .filter_map(|lm| {
                values.get(lm.key).map(|position| EstimatedLandmark {
                    id: lm.id.unwrap_or(LandmarkId(lm.key.0 as usize)),
                    position,
                    covariance: None,
                })
            })
            .collect();
        Estimate {
            backend: "graph".into(),
            poses,
            landmarks,
        }
    }
}
