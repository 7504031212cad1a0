//! FastSLAM 1.0 and 2.0.
//!
//! Each particle carries a pose sample, a log-weight, its path and a map of independent
//! 2x2 landmark EKFs (Montemerlo, Thrun, Koller & Wegbreit, *FastSLAM*, AAAI 2002):
//!
//! - **1.0**: sample the pose from the motion model, associate and update each landmark
//!   EKF at the sample, weight by `N(nu; 0, S)` with `S = H_l Sigma H_l^T + Q`
//!   (Thrun, Burgard & Fox, *Probabilistic Robotics*, table 13.1).
//! - **2.0**: the proposal includes the current observations: starting from the motion
//!   prediction `x^ = g(x, u)` with process noise `R`, each associated observation updates
//!   the pose Gaussian as a Kalman step with the landmark-inflated noise
//!   `Q_j = Q + H_l Sigma_j H_l^T`; the pose is sampled from the result and the importance
//!   weight is `prod_j N(z_j; h(mu_{j-1}, l_j), H_x Sigma_{j-1} H_x^T + Q_j)`, with
//!   `mu_{j-1}, Sigma_{j-1}` the pose Gaussian after the first `j - 1` observations
//!   (`mu_0 = x^`, `Sigma_0 = R`): the chain rule `p(z_1..z_k) = prod_j p(z_j | z_1..z_{j-1})`,
//!   exact in the linear-Gaussian case, which for one observation is the weight
//!   `N(z; h(x^, l), H_x R H_x^T + Q)` of Montemerlo, Thrun, Koller & Wegbreit, *FastSLAM
//!   2.0*, IJCAI 2003, eqs. 12-17 and 23-25. (The product of those one-observation weights
//!   counts the shared motion noise `R` once per observation and biases the estimate.)
//!   Between observations a 2.0 particle carries a pose Gaussian instead of a sample: a step
//!   without observations propagates it, `x^ = g(x^, u)`, `R = G R G^T + V M V^T`, and the
//!   next observation's proposal starts from it, so `x^, R` are the motion model over the
//!   whole interval since the pose was last sampled, `p(x_t | x_{t-k}, u_{t-k+1..t})` with
//!   the intermediate poses (which no observation constrains) marginalized out. With
//!   controls faster than the sensor (Victoria Park: encoders at 40 Hz, laser at 5 Hz) the
//!   one-step `R` would leave the observations almost nothing to correct, and 2.0 would
//!   degrade to 1.0 sampling the rest of the interval blind. (The same propagation is the
//!   `predict` step of T. Bailey's FastSLAM 2.0 reference code, which samples only in its
//!   observation step.)
//!
//! Association goes through the [`slam_assoc::Associator`] trait, once per particle, with
//! candidates from the particle's own map: by id, or from a spatial grid index that is a
//! persistent map itself. New landmarks cost a factor `p0` in the weight; landmarks in view
//! but not seen lose existence evidence and are removed when it falls too low (negative
//! evidence, Montemerlo 2003 thesis, section 3.5). Particles are processed in parallel
//! (rayon) with per-particle random streams derived from the seed, the step and the particle
//! index, so a run is bit-for-bit repeatable whatever the thread count.

use std::collections::HashSet;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use slam_assoc::{Association, AssociationProblem, Associator, Candidate, SharedPoseInnovation, SharedPoseTerm};
use slam_core::{
    Estimate, EstimatedLandmark, EstimatedPose, LandmarkId, Log, MeasurementModel, MeasurementModelKind, MotionModel,
    MotionModelKind, Observation, OnlineSlam, Point2, Pose2, Step, wrap_angle,
};

use crate::error::{FastSlamError, Result};
use crate::path::Path;
use crate::resample::{Resampling, effective_sample_size, normalize_log_weights};
use crate::tree::{PersistentMap, node_bytes};

/// Which FastSLAM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variant {
    /// FastSLAM 1.0: proposal = motion model.
    V1,
    /// FastSLAM 2.0: proposal includes the current observations.
    V2,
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

/// Negative evidence: a landmark inside the sensor's range and field of view that is not
/// observed loses one count; one that is observed gains one; it is removed below `remove_below`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExistenceModel {
    /// Sensor range, metres.
    pub max_range: f64,
    /// Half-angle of the field of view, radians (pi for all around).
    pub half_fov: f64,
    /// Count of a new landmark.
    pub initial: i32,
    /// Removal threshold.
    pub remove_below: i32,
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
    /// Lower bound on one observation's log-likelihood in the weight, so one outlier
    /// detection cannot wipe out an otherwise good particle (`None`: no bound).
    pub min_log_likelihood: Option<f64>,
    /// Seed of every random draw.
    pub seed: u64,
}

impl FastSlamConfig {
    /// FastSLAM `variant` with `particles` particles, systematic resampling at ESS < M/2,
    /// known ids, `p0` = [`slam_assoc::named::DEFAULT_P0`] (the `p0` of the `ml` strategy
    /// built by name), no negative evidence.
    pub fn new(variant: Variant, particles: usize, seed: u64) -> Self {
        Self {
            variant,
            particles,
            resampling: Resampling::Systematic,
            resample_threshold: 0.5,
            new_landmark_likelihood: slam_assoc::named::DEFAULT_P0,
            candidates: CandidateSearch::ById,
            existence: None,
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
        if let Some(e) = self.existence
            && !(e.max_range.is_finite() && e.max_range > 0.0)
        {
            return bad("max_range", e.max_range, "must be finite and > 0");
        }
        Ok(())
    }
}

/// One landmark's EKF inside one particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkFilter {
    /// Mean position.
    pub mean: Point2,
    /// 2x2 covariance.
    pub covariance: Matrix2<f64>,
    /// The observation id it was created for, when known.
    pub id: Option<LandmarkId>,
    /// Existence count (negative evidence).
    pub existence: i32,
}

/// Builds the association strategy for one particle at one step from a seed (so a sampled
/// strategy draws from its own stream): `Arc::new(|_| Box::new(KnownIds))`.
pub type AssociatorFactory = Arc<dyn Fn(u64) -> Box<dyn Associator> + Send + Sync>;

/// One particle.
#[derive(Debug, Clone)]
pub struct Particle {
    /// Current pose sample (2.0: the mean of the pose Gaussian between observations).
    pub pose: Pose2,
    /// FastSLAM 2.0: covariance of the motion noise accumulated since the pose was last
    /// sampled (zero right after a sample, always zero in 1.0). Steps without observations
    /// propagate the pose Gaussian `(pose, pose_covariance)` instead of sampling, so the
    /// proposal at the next observation sees all the motion noise since the last one.
    pub pose_covariance: Matrix3<f64>,
    /// Normalised log-weight.
    pub log_weight: f64,
    /// Landmark filters by key.
    pub landmarks: PersistentMap<LandmarkFilter>,
    /// Spatial index: grid cell -> keys of the landmarks whose mean is in it.
    pub(crate) cells: PersistentMap<Vec<u64>>,
    /// The path of this particle.
    pub path: Path,
    pub(crate) next_key: u64,
}

/// One particle's step, planned from the particle without changing it.
struct ParticlePlan {
    pose: Pose2,
    pose_covariance: Matrix3<f64>,
    log_weight: f64,
    /// Landmark filters to write, in order (updated or new).
    writes: Vec<(u64, LandmarkFilter)>,
    /// Keys of the landmarks observed (negative evidence spares them).
    seen: Vec<u64>,
    next_key: u64,
    /// What the particle decided for each observation, with the keys it used or created.
    decisions: Vec<slam_core::Decision>,
}

impl ParticlePlan {
    /// Landmark `key` as this plan leaves it so far: its last write, else `before` (the
    /// filter the step started from), else `particle`'s.
    fn landmark(&self, particle: &Particle, key: u64, before: Option<LandmarkFilter>) -> Option<LandmarkFilter> {
        self.writes
            .iter()
            .rev()
            .find(|(k, _)| *k == key)
            .map(|(_, lm)| *lm)
            .or(before)
            .or_else(|| particle.landmarks.get(key).copied())
    }
}

/// SplitMix64 (Steele, Lea & Flood, *Fast splittable pseudorandom number generators*,
/// OOPSLA 2014): a bijective mixer that turns (seed, step, particle) into independent seeds.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn stream_seed(seed: u64, step: u64, lane: u64) -> u64 {
    splitmix64(seed ^ splitmix64(step ^ splitmix64(lane)))
}

/// Draw from N(mean, cov) for a symmetric positive semi-definite `cov` (singular allowed,
/// e.g. zero turn noise): `mean + L n` with the Cholesky factor L when `cov` is positive
/// definite, else `mean + V sqrt(max(lambda, 0)) n` from the eigen decomposition.
fn sample_psd<R: Rng + ?Sized>(mean: &DVector<f64>, cov: &DMatrix<f64>, rng: &mut R) -> DVector<f64> {
    let n = DVector::from_fn(mean.len(), |_, _| StandardNormal.sample(rng));
    if let Some(chol) = cov.clone().cholesky() {
        return mean + chol.l() * n;
    }
    let eig = cov.clone().symmetric_eigen();
    let scaled = DVector::from_fn(mean.len(), |i, _| n[i] * eig.eigenvalues[i].max(0.0).sqrt());
    mean + eig.eigenvectors * scaled
}

/// [`sample_psd`] for a pose: `mean (+) L n` on the stack when the 3x3 covariance is positive
/// definite (the usual case), the eigen route otherwise.
fn sample_pose<R: Rng + ?Sized>(mean: &Pose2, cov: &Matrix3<f64>, rng: &mut R) -> Pose2 {
    let d: Vector3<f64> = match cov.cholesky() {
        Some(chol) => chol.l() * Vector3::from_fn(|_, _| StandardNormal.sample(rng)),
        None => {
            let m = DVector::zeros(3);
            let s = sample_psd(&m, &DMatrix::from_column_slice(3, 3, cov.as_slice()), rng);
            Vector3::new(s[0], s[1], s[2])
        }
    };
    Pose2::new(mean.x + d[0], mean.y + d[1], mean.theta + d[2])
}

/// `ln N(nu; 0, S)` for a 2x2 S, or an error naming S when it is not positive definite.
fn log_normal2(nu: &Vector2<f64>, s: &Matrix2<f64>) -> Result<f64> {
    let det = s.determinant();
    let inv = s
        .try_inverse()
        .filter(|_| det > 0.0 && det.is_finite())
        .ok_or_else(|| {
            FastSlamError::Core(slam_core::CoreError::NotPositiveDefinite {
                what: "landmark innovation covariance S".into(),
            })
        })?;
    Ok(-0.5 * nu.dot(&(inv * nu)) - (2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln())
}

fn symmetrize2(m: &Matrix2<f64>) -> Matrix2<f64> {
    0.5 * (m + m.transpose())
}

/// Grid cell index of the coordinate `v` for cells of side `cell` (clamped to +-(2^31 - 1),
/// which only widens the search that far out).
fn cell_index(v: f64, cell: f64) -> i64 {
    const LIMIT: f64 = 2_147_483_647.0;
    (v / cell).floor().clamp(-LIMIT, LIMIT) as i64
}

/// Key of grid cell `(ix, iy)`: each index zigzag-encoded (0, -1, 1, -2, .. to 0, 1, 2,
/// 3, ..) and their bits interleaved (Morton's Z-order, IBM technical report, 1966), so the
/// key, and with it the depth of the cells' tree, grows with the mapped area around the
/// origin rather than with the coordinate range, and neighbouring cells share subtrees.
fn cell_key(ix: i64, iy: i64) -> u64 {
    fn spread(v: u64) -> u64 {
        let mut v = v & 0xFFFF_FFFF;
        v = (v | (v << 16)) & 0x0000_FFFF_0000_FFFF;
        v = (v | (v << 8)) & 0x00FF_00FF_00FF_00FF;
        v = (v | (v << 4)) & 0x0F0F_0F0F_0F0F_0F0F;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        (v | (v << 1)) & 0x5555_5555_5555_5555
    }
    let zigzag = |i: i64| ((i << 1) ^ (i >> 63)) as u64;
    spread(zigzag(ix)) | (spread(zigzag(iy)) << 1)
}

/// The FastSLAM filter.
pub struct FastSlam {
    pub(crate) config: FastSlamConfig,
    pub(crate) motion: MotionModelKind,
    pub(crate) measurement: MeasurementModelKind,
    pub(crate) associator: AssociatorFactory,
    pub(crate) particles: Vec<Particle>,
    pub(crate) step_index: u64,
    pub(crate) last_time: f64,
    pub(crate) mean_path: Vec<EstimatedPose>,
    pub(crate) resample_count: usize,
    /// The last step's decisions of the particle that weighed most after it (not saved by
    /// a checkpoint: empty after a restore until the next step).
    pub(crate) last_decisions: Vec<slam_core::Decision>,
}

impl std::fmt::Debug for FastSlam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FastSlam")
            .field("config", &self.config)
            .field("particles", &self.particles.len())
            .field("steps", &self.step_index)
            .finish()
    }
}

/// What a particle decided for its observations at one step, before its map is updated.
struct Decision {
    association: Association,
    /// The landmark it was paired with, as the map held it at association time.
    paired: Option<PairedLandmark>,
}

/// A pairing's landmark filter and its innovation, for the update and the weight.
#[derive(Clone, Copy)]
struct PairedLandmark {
    /// The landmark filter before this step.
    filter: LandmarkFilter,
    /// Innovation `z - h(x, l)` at association time.
    innovation: Vector2<f64>,
    /// `H_l Sigma H_l^T + Q` at association time (the 1.0 weight's covariance).
    covariance: Matrix2<f64>,
}

/// One step's candidates for one particle, in one order: what the associator sees, the
/// joint-covariance terms, and the landmark filters they were linearized from.
struct CandidateSet {
    candidates: Vec<Candidate>,
    joint: SharedPoseInnovation,
    filters: Vec<LandmarkFilter>,
}

impl FastSlam {
    /// A filter with every particle at `initial_pose` (sampled from `initial_covariance`
    /// when it is not zero).
    pub fn new(
        config: FastSlamConfig,
        motion: MotionModelKind,
        measurement: MeasurementModelKind,
        initial_pose: Pose2,
        initial_covariance: Matrix3<f64>,
        start_time: f64,
        associator: AssociatorFactory,
    ) -> Result<Self> {
        config.validate()?;
        motion.validate()?;
        measurement.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(config.seed, u64::MAX, 0));
        let m = config.particles;
        let particles = (0..m)
            .map(|_| {
                let pose = if initial_covariance.iter().all(|v| *v == 0.0) {
                    initial_pose
                } else {
                    sample_pose(&initial_pose, &initial_covariance, &mut rng)
                };
                Particle {
                    pose,
                    pose_covariance: Matrix3::zeros(),
                    log_weight: -(m as f64).ln(),
                    landmarks: PersistentMap::new(),
                    cells: PersistentMap::new(),
                    path: Path::start(start_time, pose),
                    next_key: 0,
                }
            })
            .collect();
        Ok(Self {
            config,
            motion,
            measurement,
            associator,
            particles,
            step_index: 0,
            last_time: start_time,
            mean_path: vec![EstimatedPose {
                time: start_time,
                pose: initial_pose,
                covariance: Some(initial_covariance),
            }],
            resample_count: 0,
            last_decisions: Vec::new(),
        })
    }

    /// A filter for `log`: its models, start pose and start time.
    pub fn for_log(log: &Log, config: FastSlamConfig, associator: AssociatorFactory) -> Result<Self> {
        Self::new(
            config,
            log.motion,
            log.measurement,
            log.initial_pose,
            log.initial_covariance,
            log.start_time,
            associator,
        )
    }

    /// The particles.
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// Number of resampling events so far.
    pub fn resample_count(&self) -> usize {
        self.resample_count
    }

    /// The particle with the largest weight.
    pub fn best_particle(&self) -> &Particle {
        let mut best = &self.particles[0];
        for p in &self.particles[1..] {
            if p.log_weight > best.log_weight {
                best = p;
            }
        }
        best
    }

    /// Memory actually used by the particles' landmark maps (unique nodes, shared ones
    /// counted once) against `M` full copies of those maps, in bytes.
    pub fn map_memory(&self) -> (usize, usize) {
        let mut unique = HashSet::new();
        let mut full = 0usize;
        for p in &self.particles {
            p.landmarks.for_each_node(&mut |addr| {
                unique.insert(addr);
                full += 1;
            });
        }
        let node = node_bytes::<LandmarkFilter>();
        (unique.len() * node, full * node)
    }

    /// The candidate landmarks of `observations` in `particle`'s map, linearized at `pose`:
    /// `S = H_l Sigma H_l^T + Q`, plus `H_x R H_x^T` when `pose_noise` is the proposal's
    /// `R` (2.0 associates before sampling the pose); and per candidate the terms of the
    /// joint innovation covariance through the pose.
    fn candidates_for(
        &self,
        particle: &Particle,
        pose: &Pose2,
        observations: &[Observation],
        pose_noise: Option<&Matrix3<f64>>,
        joint_pose_noise: Option<Matrix3<f64>>,
    ) -> Result<CandidateSet> {
        let mut keys: Vec<u64> = Vec::new();
        match self.config.candidates {
            CandidateSearch::ById => keys.extend(observations.iter().filter_map(|o| o.id).map(|id| id.0 as u64)),
            CandidateSearch::Spatial { radius, cell_size } => {
                for o in observations {
                    let Ok(inv) = self.measurement.inverse(pose, &o.z) else {
                        continue;
                    };
                    query_cells(&particle.cells, &inv.landmark, radius, cell_size, &mut keys);
                }
            }
        }
        keys.sort_unstable();
        keys.dedup();
        let q = self.measurement.noise();
        let mut out = Vec::with_capacity(keys.len());
        let mut terms = Vec::with_capacity(keys.len());
        let mut filters = Vec::with_capacity(keys.len());
        for key in keys {
            let Some(lm) = particle.landmarks.get(key) else {
                continue;
            };
            let Ok(lin) = self.measurement.linearize(pose, &lm.mean) else {
                continue;
            };
            let independent = lin.jac_landmark * lm.covariance * lin.jac_landmark.transpose() + q;
            let mut s = independent;
            if let Some(r) = pose_noise {
                s += lin.jac_pose * r * lin.jac_pose.transpose();
            }
            out.push(Candidate {
                landmark: key as usize,
                id: lm.id,
                predicted: lin.z,
                innovation_covariance: symmetrize2(&s),
            });
            terms.push(SharedPoseTerm {
                jac_pose: lin.jac_pose,
                independent,
            });
            filters.push(*lm);
        }
        // Without a control the pose is known: the joint covariance is block-diagonal.
        Ok(CandidateSet {
            candidates: out,
            joint: SharedPoseInnovation {
                pose_covariance: joint_pose_noise.unwrap_or_else(Matrix3::zeros),
                terms,
            },
            filters,
        })
    }

    /// Associate `observations` for `particle` at `pose`. `pose_noise` enters each
    /// candidate's `S` (see [`FastSlam::candidates_for`]); `joint_pose_noise` is the pose
    /// covariance JCBB's joint test shares between pairings. 1.0 passes the motion noise
    /// `R` only there: its particle conditions on its sampled pose, so each pairing's gate
    /// and weight use `H_l Sigma H_l^T + Q` (Thrun et al., *Probabilistic Robotics*, table
    /// 13.2), but a sample off by the motion noise shifts every innovation of the step
    /// together, and a joint test blind to that rejects hypotheses the individual gates
    /// accept.
    fn decide(
        &self,
        particle: &Particle,
        pose: &Pose2,
        observations: &[Observation],
        pose_noise: Option<&Matrix3<f64>>,
        joint_pose_noise: Option<Matrix3<f64>>,
        seed: u64,
    ) -> Result<Vec<Decision>> {
        let set = self.candidates_for(particle, pose, observations, pose_noise, joint_pose_noise)?;
        let mut associator = (self.associator)(seed);
        let problem = AssociationProblem {
            observations,
            candidates: &set.candidates,
            model: &self.measurement,
            joint: Some(&set.joint),
        };
        let decisions = associator.associate(&problem)?;
        Ok(decisions
            .into_iter()
            .zip(observations)
            .map(|(association, o)| {
                let paired = match association {
                    Association::Landmark(key) => {
                        set.candidates
                            .iter()
                            .position(|c| c.landmark == key)
                            .map(|i| PairedLandmark {
                                filter: set.filters[i],
                                innovation: self.measurement.innovation(&o.z, &set.candidates[i].predicted),
                                covariance: symmetrize2(&set.joint.terms[i].independent),
                            })
                    }
                    _ => None,
                };
                Decision { association, paired }
            })
            .collect())
    }

    /// FastSLAM 2.0 proposal: Kalman updates of the pose Gaussian by each associated
    /// observation, then one sample; also the log importance weight of those observations,
    /// `sum_j ln N(nu_j; 0, S_j)` with each innovation and its covariance taken before the
    /// observation's own update (module docs), each term floored like the 1.0 weights.
    fn sample_proposal(
        &self,
        predicted: &Pose2,
        process_noise: &Matrix3<f64>,
        observations: &[Observation],
        decisions: &[Decision],
        rng: &mut ChaCha8Rng,
    ) -> Result<(Pose2, f64)> {
        let mut log_w = 0.0;
        let q = self.measurement.noise();
        let mut mu = *predicted;
        let mut sigma = *process_noise;
        for (o, d) in observations.iter().zip(decisions) {
            let (Association::Landmark(_), Some(paired)) = (d.association, d.paired) else {
                continue;
            };
            let lm = paired.filter;
            let lin = self.measurement.linearize(&mu, &lm.mean)?;
            let q_j = lin.jac_landmark * lm.covariance * lin.jac_landmark.transpose() + q;
            let h: Matrix2x3<f64> = lin.jac_pose;
            let s = symmetrize2(&(h * sigma * h.transpose() + q_j));
            let Some(s_inv) = s.try_inverse() else { continue };
            let k = sigma * h.transpose() * s_inv;
            let nu = self.measurement.innovation(&o.z, &lin.z);
            log_w += self.floored(log_normal2(&nu, &s)?);
            let dx: Vector3<f64> = k * nu;
            mu = Pose2::new(mu.x + dx[0], mu.y + dx[1], mu.theta + dx[2]);
            let i_kh = Matrix3::identity() - k * h;
            sigma = i_kh * sigma * i_kh.transpose() + k * q_j * k.transpose();
            sigma = 0.5 * (sigma + sigma.transpose());
        }
        Ok((sample_pose(&mu, &sigma, rng), log_w))
    }

    /// A log-likelihood term with the configured floor (`min_log_likelihood`).
    fn floored(&self, log_likelihood: f64) -> f64 {
        self.config
            .min_log_likelihood
            .map_or(log_likelihood, |floor| log_likelihood.max(floor))
    }

    /// Propagate, associate, update and weight one particle, without changing it: what
    /// [`FastSlam::apply_plan`] then writes.
    fn plan_particle(&self, index: usize, step: &Step) -> Result<ParticlePlan> {
        let seed = stream_seed(self.config.seed, self.step_index, index as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let old = &self.particles[index];
        let observations = &step.observations;
        // The 2.0 proposal weighs the associated observations itself (`proposal_log_w`).
        let mut pose_covariance = Matrix3::zeros();
        let pending = old.pose_covariance.iter().any(|v| *v != 0.0);
        let (pose, decisions, proposal_log_w) = match (self.config.variant, step.control) {
            (Variant::V2, control) if control.is_some() || pending => {
                // The pose Gaussian: the last one propagated through this step's motion,
                // `mu = g(mu, u)`, `Sigma = G Sigma G^T + R`.
                let (predicted, sigma) = match control {
                    Some(control) => {
                        let lin = self.motion.linearize(&old.pose, &control)?;
                        let r = self.motion.state_noise(&old.pose, &control)?;
                        let g = lin.jac_pose;
                        let sigma = g * old.pose_covariance * g.transpose() + r;
                        (lin.pose, 0.5 * (sigma + sigma.transpose()))
                    }
                    None => (old.pose, old.pose_covariance),
                };
                if observations.is_empty() {
                    // Nothing to condition on: keep the Gaussian, sample at the next
                    // observation (its proposal then covers the whole interval).
                    pose_covariance = sigma;
                    (predicted, Vec::new(), Some(0.0))
                } else {
                    let decisions = self.decide(
                        old,
                        &predicted,
                        observations,
                        Some(&sigma),
                        Some(sigma),
                        splitmix64(seed),
                    )?;
                    let (pose, log_w) = self.sample_proposal(&predicted, &sigma, observations, &decisions, &mut rng)?;
                    (pose, decisions, Some(log_w))
                }
            }
            (_, control) => {
                let mut pose = old.pose;
                let mut motion_noise = None;
                if let Some(control) = control {
                    let u = DVector::from_vec(control.values());
                    let noisy = sample_psd(&u, &self.motion.control_covariance(&control)?, &mut rng);
                    let noisy = control.with_values(noisy.as_slice()).unwrap_or(control);
                    pose = self.motion.predict(&old.pose, &noisy)?;
                    motion_noise = Some(self.motion.state_noise(&old.pose, &control)?);
                }
                let decisions = self.decide(old, &pose, observations, None, motion_noise, splitmix64(seed))?;
                (pose, decisions, None)
            }
        };
        let mut plan = ParticlePlan {
            pose,
            pose_covariance,
            log_weight: 0.0,
            writes: Vec::new(),
            seen: Vec::with_capacity(observations.len()),
            next_key: old.next_key,
            decisions: Vec::with_capacity(observations.len()),
        };
        let mut log_w = proposal_log_w.unwrap_or(0.0);
        for (o, d) in observations.iter().zip(&decisions) {
            match d.association {
                Association::Landmark(key) => {
                    if let (None, Some(p)) = (proposal_log_w, d.paired) {
                        log_w += self.floored(log_normal2(&p.innovation, &p.covariance)?);
                    }
                    let key = key as u64;
                    if let Some(lm) = plan.landmark(old, key, d.paired.map(|p| p.filter)) {
                        let updated = self.updated_landmark(&pose, key, &lm, &o.z)?;
                        plan.writes.push((key, updated));
                    }
                    plan.seen.push(key);
                    plan.decisions.push(slam_core::Decision::Matched(key as usize));
                }
                Association::New => {
                    log_w += self.config.new_landmark_likelihood.ln();
                    let (key, lm) = self.new_landmark(&pose, &mut plan.next_key, o)?;
                    plan.writes.push((key, lm));
                    plan.seen.push(key);
                    plan.decisions.push(slam_core::Decision::New(key as usize));
                }
                // An observation the particle's map does not explain costs p0 whether it
                // starts a landmark or is dropped: a particle must not gain weight by
                // rejecting what fits it badly.
                Association::Rejected => {
                    log_w += self.config.new_landmark_likelihood.ln();
                    plan.decisions.push(slam_core::Decision::Rejected);
                }
            }
        }
        plan.log_weight = old.log_weight + log_w;
        Ok(plan)
    }

    /// Write `plan` into `particle` (the one it was planned from), in place: tree nodes are
    /// copied only where another particle still shares them. Then negative evidence and
    /// the path. Cannot fail.
    fn apply_plan(&self, particle: &mut Particle, plan: ParticlePlan, time: f64) -> Vec<slam_core::Decision> {
        particle.pose = plan.pose;
        particle.pose_covariance = plan.pose_covariance;
        particle.log_weight = plan.log_weight;
        particle.next_key = plan.next_key;
        for (key, lm) in plan.writes {
            let new_cell = self.cell_of(&lm.mean);
            let old_cell = match particle.landmarks.get_mut(key) {
                Some(slot) => {
                    let old_cell = self.cell_of(&slot.mean);
                    *slot = lm;
                    old_cell
                }
                None => {
                    particle.landmarks.insert(key, lm);
                    None
                }
            };
            match (old_cell, new_cell) {
                (Some(from), Some(to)) if from != to => {
                    remove_from_cell(&mut particle.cells, from, key);
                    add_to_cell(&mut particle.cells, to, key);
                }
                (None, Some(to)) => add_to_cell(&mut particle.cells, to, key),
                _ => {}
            }
        }
        if let Some(existence) = self.config.existence {
            self.apply_negative_evidence(particle, &plan.seen, &existence);
        }
        particle.path.push(time, particle.pose);
        plan.decisions
    }

    /// The 2x2 EKF update of landmark `key` (filter `lm`) by `z` from `pose`, Joseph form;
    /// its existence count goes up by one.
    fn updated_landmark(
        &self,
        pose: &Pose2,
        key: u64,
        lm: &LandmarkFilter,
        z: &Vector2<f64>,
    ) -> Result<LandmarkFilter> {
        let lin = self.measurement.linearize(pose, &lm.mean)?;
        let h = lin.jac_landmark;
        let q = self.measurement.noise();
        let s = symmetrize2(&(h * lm.covariance * h.transpose() + q));
        let s_inv = s.try_inverse().ok_or_else(|| {
            FastSlamError::Core(slam_core::CoreError::NotPositiveDefinite {
                what: format!("innovation covariance of landmark {key}"),
            })
        })?;
        let k = lm.covariance * h.transpose() * s_inv;
        let nu = self.measurement.innovation(z, &lin.z);
        let i_kh = Matrix2::identity() - k * h;
        Ok(LandmarkFilter {
            mean: lm.mean + k * nu,
            covariance: symmetrize2(&(i_kh * lm.covariance * i_kh.transpose() + k * q * k.transpose())),
            existence: lm.existence.saturating_add(1),
            ..*lm
        })
    }

    fn cell_of(&self, p: &Point2) -> Option<u64> {
        match self.config.candidates {
            CandidateSearch::Spatial { cell_size, .. } => {
                Some(cell_key(cell_index(p.x, cell_size), cell_index(p.y, cell_size)))
            }
            CandidateSearch::ById => None,
        }
    }

    /// A landmark initialised from the inverse measurement model at `pose`: mean `g(x, z)`,
    /// covariance `G_z Q G_z^T`; its key is the observation's id with known ids, else the
    /// next free key (`next_key` advances).
    fn new_landmark(&self, pose: &Pose2, next_key: &mut u64, o: &Observation) -> Result<(u64, LandmarkFilter)> {
        let inv = self.measurement.inverse(pose, &o.z)?;
        let q = self.measurement.noise();
        let covariance = symmetrize2(&(inv.jac_measurement * q * inv.jac_measurement.transpose()));
        let key = match (self.config.candidates, o.id) {
            (CandidateSearch::ById, Some(id)) => id.0 as u64,
            _ => {
                let k = *next_key;
                *next_key += 1;
                k
            }
        };
        let lm = LandmarkFilter {
            mean: inv.landmark,
            covariance,
            id: o.id,
            existence: self.config.existence.map_or(1, |e| e.initial),
        };
        Ok((key, lm))
    }

    /// Landmarks within range and field of view that were not seen lose one count and are
    /// removed below the threshold.
    fn apply_negative_evidence(&self, particle: &mut Particle, seen: &[u64], e: &ExistenceModel) {
        let pose = particle.pose;
        let in_view: Vec<u64> = match self.config.candidates {
            CandidateSearch::Spatial { cell_size, .. } => {
                let mut keys = Vec::new();
                query_cells(&particle.cells, &pose.position(), e.max_range, cell_size, &mut keys);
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
            if !self.in_view(&pose, &lm.mean, e) {
                continue;
            }
            let mean = lm.mean;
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
        let (range, bearing) = match &self.measurement {
            MeasurementModelKind::RangeBearing(rb) => match rb.predict(pose, l) {
                Ok(z) => (z[0], z[1]),
                Err(_) => return false,
            },
            _ => {
                let local = pose.transform_to(l);
                (local.coords.norm(), local.y.atan2(local.x))
            }
        };
        range <= e.max_range && wrap_angle(bearing).abs() <= e.half_fov
    }

    /// Weighted mean pose and its weighted sample covariance (heading by circular mean).
    fn mean_pose(&self, time: f64) -> EstimatedPose {
        let (mut x, mut y, mut s, mut c) = (0.0, 0.0, 0.0, 0.0);
        for p in &self.particles {
            let w = p.log_weight.exp();
            x += w * p.pose.x;
            y += w * p.pose.y;
            s += w * p.pose.theta.sin();
            c += w * p.pose.theta.cos();
        }
        let mean = Pose2::new(x, y, s.atan2(c));
        let mut cov = Matrix3::zeros();
        for p in &self.particles {
            let d = p.pose.vector_difference(&mean);
            cov += p.log_weight.exp() * (d * d.transpose() + p.pose_covariance);
        }
        EstimatedPose {
            time,
            pose: mean,
            covariance: Some(cov),
        }
    }
}

fn add_to_cell(cells: &mut PersistentMap<Vec<u64>>, cell: u64, key: u64) {
    match cells.get_mut(cell) {
        Some(list) => list.push(key),
        None => {
            cells.insert(cell, vec![key]);
        }
    }
}

fn remove_from_cell(cells: &mut PersistentMap<Vec<u64>>, cell: u64, key: u64) {
    let empty = match cells.get_mut(cell) {
        Some(list) => {
            list.retain(|&k| k != key);
            list.is_empty()
        }
        None => false,
    };
    if empty {
        cells.remove(cell);
    }
}

/// Keys of the landmarks in the grid cells overlapping the disc of `radius` around `center`.
fn query_cells(cells: &PersistentMap<Vec<u64>>, center: &Point2, radius: f64, cell: f64, out: &mut Vec<u64>) {
    let (x0, x1) = (cell_index(center.x - radius, cell), cell_index(center.x + radius, cell));
    let (y0, y1) = (cell_index(center.y - radius, cell), cell_index(center.y + radius, cell));
    for ix in x0..=x1 {
        for iy in y0..=y1 {
            if let Some(list) = cells.get(cell_key(ix, iy)) {
                out.extend_from_slice(list);
            }
        }
    }
}

impl OnlineSlam for FastSlam {
    type Error = FastSlamError;

    fn name(&self) -> &str {
        match self.config.variant {
            Variant::V1 => "fastslam1",
            Variant::V2 => "fastslam2",
        }
    }

    /// One step for every particle in parallel; on any error the filter is unchanged.
    fn step(&mut self, step: &Step) -> Result<()> {
        step.validate_with(&self.motion, &self.measurement, self.last_time)?;
        let plans: Vec<ParticlePlan> = (0..self.particles.len())
            .into_par_iter()
            .map(|i| self.plan_particle(i, step))
            .collect::<Result<_>>()?;
        // Every particle planned its step: only now is anything written.
        let mut particles = std::mem::take(&mut self.particles);
        let mut decisions: Vec<Vec<slam_core::Decision>> = particles
            .par_iter_mut()
            .zip(plans)
            .map(|(p, plan)| self.apply_plan(p, plan, step.time))
            .collect();
        let mut log_w: Vec<f64> = particles.iter().map(|p| p.log_weight).collect();
        normalize_log_weights(&mut log_w);
        let heaviest = (0..log_w.len()).fold(0, |b, i| if log_w[i] > log_w[b] { i } else { b });
        self.last_decisions = decisions.swap_remove(heaviest);
        for (p, w) in particles.iter_mut().zip(&log_w) {
            p.log_weight = *w;
        }
        self.particles = particles;
        self.mean_path.push(self.mean_pose(step.time));
        let m = self.particles.len();
        if effective_sample_size(&log_w) < self.config.resample_threshold * m as f64 {
            let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(self.config.seed, self.step_index, u64::MAX));
            let parents = self.config.resampling.resample(&log_w, &mut rng);
            let uniform = -(m as f64).ln();
            // Each parent's last child takes the parent itself, the others share its nodes:
            // a parent with one child is then its sole owner and updates in place.
            let mut children = vec![0usize; m];
            for &i in &parents {
                if let Some(c) = children.get_mut(i) {
                    *c += 1;
                }
            }
            let mut slots: Vec<Option<Particle>> = std::mem::take(&mut self.particles).into_iter().map(Some).collect();
            self.particles = parents
                .into_iter()
                .filter_map(|i| {
                    let c = children.get_mut(i)?;
                    *c -= 1;
                    let slot = slots.get_mut(i)?;
                    let mut p = if *c == 0 { slot.take() } else { slot.clone() }?;
                    p.log_weight = uniform;
                    Some(p)
                })
                .collect();
            self.resample_count += 1;
        }
        self.last_time = step.time;
        self.step_index += 1;
        Ok(())
    }

    /// The decisions of the particle that weighed most after the last step. Particles keep
    /// their own landmark keys, so when the heaviest particle changes from one step to the
    /// next, equal keys of two steps may name landmarks of different particles.
    fn decisions(&self) -> Option<Vec<slam_core::Decision>> {
        Some(self.last_decisions.clone())
    }

    /// The weighted mean path (with the particle spread as covariance) and the map of the
    /// most likely particle.
    fn estimate(&self) -> Estimate {
        let best = self.best_particle();
        let landmarks = best
            .landmarks
            .iter()
            .map(|(key, lm)| EstimatedLandmark {
                id: lm.id.unwrap_or(LandmarkId(key as usize)),
                position: lm.mean,
                covariance: Some(lm.covariance),
            })
            .collect();
        Estimate {
            backend: self.name().to_string(),
            poses: self.mean_path.clone(),
            landmarks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_keys_are_distinct_and_grow_with_the_distance_from_the_origin() {
        let mut seen = HashSet::new();
        for ix in -64..64 {
            for iy in -64..64 {
                let key = cell_key(ix, iy);
                assert!(seen.insert(key), "({ix}, {iy}) repeats key {key}");
                // |i| <= 64: zigzag < 2^7 per axis, so the key has at most 14 bits.
                assert!(key < 1 << 14, "({ix}, {iy}) -> {key}");
            }
        }
        let far = i64::from(i32::MAX);
        let corners = [(far, far), (-far, -far), (far, -far), (-far, far)];
        let keys: HashSet<u64> = corners.iter().map(|&(x, y)| cell_key(x, y)).collect();
        assert_eq!(keys.len(), 4);
        assert_eq!(cell_index(-0.5, 5.0), -1);
        assert_eq!(cell_index(1e300, 5.0), far);
        assert_eq!(cell_index(-1e300, 5.0), -far);
    }
}
