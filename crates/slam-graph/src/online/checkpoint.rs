//! Saving and resuming the graph front end ([`slam_core::Checkpoint`]): the factor graph,
//! the values, the front end's bookkeeping (keyframe times, every step's waypoint, the motion
//! since the last keyframe, landmark information and gating
//! anchors, the dead-reckoned chain with its covariance, steps since the last solve), the cached batch solution and the
//! association strategy's own state. The strategy object is passed back in on resume and
//! checked by name; every factor is re-validated on the way in.

use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use slam_assoc::{Associator, AssociatorState};
use slam_core::{Checkpoint, CoreError, MeasurementModel, MeasurementModelKind, MotionModel, MotionModelKind};

use super::smoothing::{Smoothed, UpdateHistory};
use super::{ChainPose, GraphSlam, GraphSlamConfig, LandmarkState, Pending, Waypoint};
use crate::error::{GraphError, Result};
use crate::factor::Factor;
use crate::graph::Graph;
use crate::key::PoseKey;
use crate::values::Values;

/// The payload of a graph-SLAM state file (fields are the front end's internals).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraphSlamCheckpoint {
    config: GraphSlamConfig,
    motion: MotionModelKind,
    measurement: MeasurementModelKind,
    associator: String,
    associator_state: AssociatorState,
    graph: Graph,
    values: Values,
    times: Vec<f64>,
    waypoints: Vec<Waypoint>,
    pending: Option<Pending>,
    motions: Vec<Pending>,
    landmarks: Vec<LandmarkState>,
    chain: ChainPose,
    solved_at: ChainPose,
    steps_since_solve: usize,
    last_time: f64,
    steps: u64,
    solved: Option<(usize, Values)>,
    /// Incremental mode: what rebuilds the smoother.
    #[serde(default)]
    history: Option<UpdateHistory>,
}

fn state_error(reason: impl Into<String>) -> GraphError {
    GraphError::InvalidParameter {
        name: "state file".into(),
        reason: reason.into(),
    }
}

impl GraphSlamCheckpoint {
    /// Check the models, that every pose, landmark and factor variable has a value, and
    /// that every factor passes the checks of its constructor.
    fn check(&self) -> Result<()> {
        let model = |what| move |source| GraphError::Core { what, source };
        self.motion.validate().map_err(model("state file: motion model"))?;
        self.measurement
            .validate()
            .map_err(model("state file: measurement model"))?;
        if self.times.is_empty() {
            return Err(state_error("no pose times (the start pose always has one)"));
        }
        if let Some(k) = (0..self.times.len() as u64).find(|&k| self.values.get(PoseKey(k)).is_none()) {
            return Err(GraphError::MissingValue { key: PoseKey(k).into() });
        }
        if let Some(w) = self.waypoints.iter().find(|w| w.key.0 >= self.times.len() as u64) {
            return Err(GraphError::MissingValue { key: w.key.into() });
        }
        if let Some(lm) = self.landmarks.iter().find(|lm| self.values.get(lm.key).is_none()) {
            return Err(GraphError::MissingValue { key: lm.key.into() });
        }
        if let Some(key) = self.graph.keys().into_iter().find(|k| !self.values.contains(*k)) {
            return Err(GraphError::MissingValue { key });
        }
        for (i, f) in self.graph.factors().iter().enumerate() {
            let rebuilt = Factor::new(f.measurement().clone(), f.information().clone())
                .map_err(|e| state_error(format!("factor {i}: {e}")))?
                .with_robust(f.robust());
            if rebuilt != *f {
                return Err(state_error(format!(
                    "factor {i}: stored information does not match its matrix"
                )));
            }
        }
        Ok(())
    }
}

impl Checkpoint for GraphSlam {
    type State = GraphSlamCheckpoint;
    /// The association strategy, rebuilt (e.g. by [`slam_assoc::by_name`]) with the name it
    /// had when saved.
    type Resources = Box<dyn Associator>;
    const STATE_VERSION: u32 = 5;
    const BACKENDS: &'static [&'static str] = &["graph"];

    fn steps_done(&self) -> u64 {
        self.steps
    }

    fn checkpoint(&self) -> Result<GraphSlamCheckpoint> {
        let solved = self
            .solved
            .lock()
            .map_err(|_| state_error("the cached solution's lock is poisoned"))?
            .clone();
        let (motion, measurement) = self.model_kinds.ok_or_else(|| {
            state_error("a front end built from model objects (GraphSlam::new) cannot be saved; build it with GraphSlam::for_log")
        })?;
        Ok(GraphSlamCheckpoint {
            config: self.config,
            motion,
            measurement,
            associator: self.associator.name().to_string(),
            associator_state: self.associator.state(),
            graph: self.graph.clone(),
            values: self.values.clone(),
            times: self.times.clone(),
            waypoints: self.waypoints.clone(),
            pending: self.pending,
            motions: self.motions.clone(),
            landmarks: self.landmarks.clone(),
            chain: self.chain,
            solved_at: self.solved_at,
            steps_since_solve: self.steps_since_solve,
            last_time: self.last_time,
            steps: self.steps,
            solved,
            history: self.smoothed.as_ref().map(|s| s.history.clone()),
        })
    }

    fn restore(saved: GraphSlamCheckpoint, mut associator: Box<dyn Associator>) -> Result<Self> {
        saved.check()?;
        slam_assoc::restore_associator(associator.as_mut(), &saved.associator, &saved.associator_state)
            .map_err(GraphError::ResumedAssociator)?;
        let smoothed = match (saved.config.incremental, saved.history) {
            (Some(params), Some(history)) => Some(Smoothed::replay(params, &saved.graph, history)?),
            (None, None) => None,
            _ => {
                return Err(state_error(
                    "incremental mode without its update history, or the reverse",
                ));
            }
        };
        Ok(GraphSlam {
            config: saved.config,
            motion: Box::new(saved.motion),
            measurement: std::sync::Arc::new(saved.measurement),
            model_kinds: Some((saved.motion, saved.measurement)),
            associator,
            graph: saved.graph,
            values: saved.values,
            times: saved.times,
            waypoints: saved.waypoints,
            pending: saved.pending,
            motions: saved.motions,
            landmarks: saved.landmarks,
            chain: saved.chain,
            solved_at: saved.solved_at,
            steps_since_solve: saved.steps_since_solve,
            last_time: saved.last_time,
            steps: saved.steps,
            solved: Mutex::new(saved.solved),
            smoothed,
        })
    }

    fn state_error(error: CoreError) -> GraphError {
        match error {
            CoreError::StateFile { path, reason } => GraphError::Io { path, reason },
            source => GraphError::Core {
                what: "state file",
                source,
            },
        }
    }
}
