//! Saving and resuming FastSLAM ([`slam_core::Checkpoint`]).
//!
//! The particles' landmark maps, grid indexes and paths are persistent structures shared
//! between particles; the state file stores each distinct node once ([`NodeTable`],
//! [`PathTable`]) and every particle as references into those tables, so a resumed filter
//! shares exactly what the saved one shared (same memory, same copy-on-write behaviour) and
//! the file grows with the distinct nodes, not with M full maps.
//!
//! Random numbers need no saved generator: every draw comes from a stream seeded by
//! (seed, step, particle) ([`crate::filter`]), and the step counter is saved. The
//! association strategy is built afresh per particle and step by the factory, so it holds
//! no state across steps either; the factory is passed back in on resume and checked by the
//! name of the strategy it builds.

use serde::{Deserialize, Serialize};
use slam_core::{
    Checkpoint, CoreError, EstimatedPose, MeasurementModel, MeasurementModelKind, MotionModel, MotionModelKind, Pose2,
};

use crate::config::FastSlamConfig;
use crate::error::{FastSlamError, Result, malformed_state};
use crate::filter::FastSlam;
use crate::landmark::LandmarkFilter;
use crate::particle::{AssociatorFactory, Particle};
use crate::path::{PathRecord, PathTable, PathTableReader, PathTableWriter};
use crate::tree::{MapRecord, NodeTable, NodeTableReader, NodeTableWriter};

/// One particle of a state file: its pose and weight, and its maps and path as references
/// into the shared tables of [`FastSlamCheckpoint`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticleRecord {
    /// Pose sample.
    pub(crate) pose: Pose2,
    /// Motion noise accumulated since the pose was last sampled (FastSLAM 2.0).
    pub(crate) pose_covariance: nalgebra::Matrix3<f64>,
    /// Normalised log-weight.
    pub(crate) log_weight: f64,
    /// Its landmark map in [`FastSlamCheckpoint::landmark_nodes`].
    pub(crate) landmarks: MapRecord,
    /// Its grid index in [`FastSlamCheckpoint::cell_nodes`].
    pub(crate) cells: MapRecord,
    /// Its path in [`FastSlamCheckpoint::path_nodes`].
    pub(crate) path: PathRecord,
    /// Key of its next new landmark.
    pub(crate) next_key: u64,
}

/// The payload of a FastSLAM state file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FastSlamCheckpoint {
    /// Settings (variant, particle count, seed, ...).
    pub(crate) config: FastSlamConfig,
    /// The motion model.
    pub(crate) motion: MotionModelKind,
    /// The measurement model.
    pub(crate) measurement: MeasurementModelKind,
    /// Name of the strategy the associator factory builds.
    pub(crate) associator: String,
    /// Every distinct landmark-map node of every particle.
    pub(crate) landmark_nodes: NodeTable<LandmarkFilter>,
    /// Every distinct grid-index node.
    pub(crate) cell_nodes: NodeTable<Vec<u64>>,
    /// Every distinct path pose.
    pub(crate) path_nodes: PathTable,
    /// The particles.
    pub(crate) particles: Vec<ParticleRecord>,
    /// Steps applied (also the step number in the random streams).
    pub(crate) step_index: u64,
    /// Time of the last step.
    pub(crate) last_time: f64,
    /// The weighted mean pose after every step.
    pub(crate) mean_path: Vec<EstimatedPose>,
    /// Resampling events so far.
    pub(crate) resample_count: usize,
}

/// The strategy name a factory builds (the seed only matters to sampled strategies).
fn strategy_name(factory: &AssociatorFactory) -> String {
    factory(0).name().to_string()
}

impl Checkpoint for FastSlam {
    type State = FastSlamCheckpoint;
    /// The per-particle association factory, building the strategy it built when saved.
    type Resources = AssociatorFactory;
    /// 2: the trees are 8-ary (base-8 digits in the node tables) and particles carry the
    /// 2.0 pose covariance; files of version 1 are refused.
    const STATE_VERSION: u32 = 3;
    const BACKENDS: &'static [&'static str] = &["fastslam1", "fastslam2"];

    fn steps_done(&self) -> u64 {
        self.step_index
    }

    fn checkpoint(&self) -> Result<FastSlamCheckpoint> {
        let mut landmarks = NodeTableWriter::default();
        let mut cells = NodeTableWriter::default();
        let mut paths = PathTableWriter::default();
        let particles = self
            .particles
            .iter()
            .map(|p| ParticleRecord {
                pose: p.pose,
                pose_covariance: p.pose_covariance,
                log_weight: p.log_weight,
                landmarks: landmarks.add(&p.landmarks),
                cells: cells.add(&p.cells),
                path: paths.add(&p.path),
                next_key: p.next_key,
            })
            .collect();
        let (motion, measurement) = self.model_kinds.ok_or_else(|| {
            malformed_state(
                "models",
                "a filter built from model objects (FastSlam::new) cannot be saved; build it with FastSlam::for_log"
                    .into(),
            )
        })?;
        Ok(FastSlamCheckpoint {
            config: self.config,
            motion,
            measurement,
            associator: strategy_name(&self.associator),
            landmark_nodes: landmarks.finish(),
            cell_nodes: cells.finish(),
            path_nodes: paths.finish(),
            particles,
            step_index: self.step_index,
            last_time: self.last_time,
            mean_path: self.mean_path.clone(),
            resample_count: self.resample_count,
        })
    }

    fn restore(saved: FastSlamCheckpoint, associator: AssociatorFactory) -> Result<Self> {
        saved.config.validate()?;
        saved.motion.validate()?;
        saved.measurement.validate()?;
        // Each particle rebuilds its strategy every step, so only the name is saved.
        slam_assoc::check_resumed_strategy(associator(0).as_ref(), &saved.associator)
            .map_err(FastSlamError::ResumedAssociator)?;
        if saved.particles.len() != saved.config.particles || saved.mean_path.is_empty() {
            return Err(malformed_state(
                "state",
                format!(
                    "{} particles (configured {}) and {} mean poses",
                    saved.particles.len(),
                    saved.config.particles,
                    saved.mean_path.len()
                ),
            ));
        }
        let landmarks = NodeTableReader::new(saved.landmark_nodes)?;
        let cells = NodeTableReader::new(saved.cell_nodes)?;
        let paths = PathTableReader::new(saved.path_nodes)?;
        let particles = saved
            .particles
            .iter()
            .map(|p| {
                Ok(Particle {
                    pose: p.pose,
                    pose_covariance: p.pose_covariance,
                    log_weight: p.log_weight,
                    landmarks: landmarks.map(&p.landmarks)?,
                    cells: cells.map(&p.cells)?,
                    path: paths.path(&p.path)?,
                    next_key: p.next_key,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(FastSlam {
            last_decisions: Vec::new(),
            config: saved.config,
            motion: Box::new(saved.motion),
            measurement: Box::new(saved.measurement),
            model_kinds: Some((saved.motion, saved.measurement)),
            associator,
            particles,
            step_index: saved.step_index,
            last_time: saved.last_time,
            mean_path: saved.mean_path,
            resample_count: saved.resample_count,
            plans: Vec::new(),
        })
    }

    fn state_error(error: CoreError) -> FastSlamError {
        FastSlamError::Core(error)
    }
}
