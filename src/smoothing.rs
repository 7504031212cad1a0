//! EKF association, graph smoothing: [`EkfAssociatedGraph`].
//!
//! An EKF SLAM filter decides the data association online, with the joint covariance of
//! the pose and every landmark that its gate needs (the filter's strength); every
//! observation it associates or maps is handed, labelled with the filter's landmark key,
//! to a graph SLAM front end with known ids, whose batch solution smooths the whole path
//! (the smoother's strength: later observations correct earlier poses, and relinearization
//! removes the filter's linearization error). This is the filter front end / smoothing
//! back end split of full SLAM (Thrun, Burgard & Fox, *Probabilistic Robotics*, 2005,
//! ch. 11: GraphSLAM needs its correspondences decided, and an online filter is one way to
//! decide them). On Victoria Park raw with Mahalanobis association it reaches a lower
//! error against GPS than the filter alone (see the README).

use std::collections::HashMap;

use slam_assoc::{Associator, KnownIds};
use slam_core::{Estimate, LandmarkId, Log, OnlineSlam, Step};
use slam_ekf::{EkfConfig, EkfError, EkfSlam};
use slam_graph::GraphError;
use slam_graph::online::{GraphSlam, GraphSlamConfig};

/// An error of either half of [`EkfAssociatedGraph`].
#[derive(Debug, thiserror::Error)]
pub enum SmoothingError {
    /// The filter refused the step (or could not be built).
    #[error("EKF association: {0}")]
    Ekf(#[from] EkfError),
    /// The graph refused the labelled step (or could not be built).
    #[error("graph smoother: {0}")]
    Graph(#[from] GraphError),
}

/// EKF SLAM for the association and graph SLAM over every pose for the estimate (module
/// documentation). A step either changes both or, when either refuses it, neither.
pub struct EkfAssociatedGraph {
    ekf: EkfSlam,
    graph: GraphSlam,
}

impl std::fmt::Debug for EkfAssociatedGraph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EkfAssociatedGraph")
            .field("ekf", &self.ekf)
            .field("graph", &self.graph)
            .finish()
    }
}

impl EkfAssociatedGraph {
    /// Both halves for `log`'s models: the filter with `associator` and `ekf`, the graph
    /// with known ids (the filter's landmark keys) and `graph`.
    pub fn for_log(
        log: &Log,
        associator: Box<dyn Associator>,
        ekf: EkfConfig,
        graph: GraphSlamConfig,
    ) -> Result<Self, SmoothingError> {
        Ok(Self {
            ekf: EkfSlam::for_log(log, associator, ekf)?,
            graph: GraphSlam::for_log(log, Box::new(KnownIds), graph)?,
        })
    }

    /// Both halves with any models, the crate's or a user-written one: the filter `ekf`
    /// as built by the caller ([`EkfSlam::new`]), and a graph with `motion` and
    /// `measurement` (the filter's models, as objects) from `start`, with known ids and
    /// `graph` ([`GraphSlam::new`]).
    pub fn new(
        ekf: EkfSlam,
        motion: Box<dyn slam_core::MotionModel>,
        measurement: std::sync::Arc<dyn slam_core::MeasurementModel>,
        start: slam_core::Start,
        graph: GraphSlamConfig,
    ) -> Result<Self, SmoothingError> {
        Ok(Self {
            ekf,
            graph: GraphSlam::new(motion, measurement, Box::new(KnownIds), start, graph)?,
        })
    }

    /// The association half.
    pub fn ekf(&self) -> &EkfSlam {
        &self.ekf
    }

    /// The smoothing half.
    pub fn graph(&self) -> &GraphSlam {
        &self.graph
    }
}

impl OnlineSlam for EkfAssociatedGraph {
    type Error = SmoothingError;

    fn name(&self) -> &str {
        "ekf-graph"
    }

    /// Plan the filter's step, give the graph the observations the filter associated or
    /// mapped (id: the filter's landmark key; rejected ones are left out), then apply the
    /// filter's step. The graph's step is all or nothing, so a refusal by either leaves both
    /// as they were.
    fn step(&mut self, step: &Step) -> Result<(), SmoothingError> {
        let prepared = self.ekf.prepare_step(step)?;
        let mut labelled = step.clone();
        labelled.observations = prepared
            .outcomes()
            .iter()
            .filter_map(|o| {
                let key = o.landmark?;
                let mut observation = *step.observations.get(o.observation)?;
                observation.id = Some(LandmarkId(key.index()));
                Some(observation)
            })
            .collect();
        self.graph.step(&labelled)?;
        self.ekf.apply_step(prepared)?;
        Ok(())
    }

    /// The graph's batch solution. A landmark keeps the id of the observation that made it
    /// in the filter (known association); without one, its id is the filter's key.
    fn estimate(&self) -> Estimate {
        let ids: HashMap<usize, LandmarkId> = self
            .ekf
            .state()
            .landmarks()
            .iter()
            .filter_map(|slot| Some((slot.key.index(), slot.id?)))
            .collect();
        let mut estimate = self.graph.estimate();
        for landmark in &mut estimate.landmarks {
            if let Some(&id) = ids.get(&landmark.id.0) {
                landmark.id = id;
            }
        }
        Estimate {
            backend: self.name().into(),
            ..estimate
        }
    }
}
