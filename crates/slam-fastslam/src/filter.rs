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

use nalgebra::Matrix3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use slam_assoc::Association;
use slam_core::{
    ControlNoise, Estimate, EstimatedLandmark, EstimatedPose, LandmarkId, LandmarkKey, Log, MeasurementModel,
    MeasurementModelKind, MotionModel, MotionModelKind, OnlineSlam, Pose2, Start, Step, symmetrize,
};

use crate::config::{CandidateSearch, FastSlamConfig, Variant};
use crate::error::{FastSlamError, Result};
use crate::grid::{add_to_cell, cell_of, remove_from_cell};
use crate::landmark::{LandmarkFilter, initial_landmark, log_normal2, updated_landmark};
use crate::particle::{AssociatorFactory, Pairing, Particle, ParticlePlan};
use crate::path::Path;
use crate::resample::{effective_sample_size, normalize_log_weights};
use crate::sampling::sample_pose;
use crate::tree::{PersistentMap, node_bytes};
use slam_core::seeding::{splitmix64, stream_seed};

/// The FastSLAM filter.
pub struct FastSlam {
    pub(crate) config: FastSlamConfig,
    pub(crate) motion: Box<dyn MotionModel>,
    pub(crate) measurement: Box<dyn MeasurementModel>,
    /// The models as data, when the filter was built from them ([`FastSlam::for_log`]):
    /// what a checkpoint saves (model objects are code and cannot be written).
    pub(crate) model_kinds: Option<(MotionModelKind, MeasurementModelKind)>,
    pub(crate) associator: AssociatorFactory,
    pub(crate) particles: Vec<Particle>,
    pub(crate) step_index: u64,
    pub(crate) last_time: f64,
    pub(crate) mean_path: Vec<EstimatedPose>,
    pub(crate) resample_count: usize,
    /// The last step's decisions of the particle that weighed most after it (not saved by
    /// a checkpoint: empty after a restore until the next step).
    pub(crate) last_decisions: Vec<slam_core::Decision>,
    /// One plan per particle, reused from step to step (working memory, not state).
    pub(crate) plans: Vec<ParticlePlan>,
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

/// Particle-observation pairs (`M * (1 + observations)`) a step must have before its
/// particles are planned on rayon's pool: below it, handing the step to the pool and back
/// costs about what the second thread saves. On a 2-core machine (README, "FastSLAM
/// speed") two threads are as fast as one at 10 particles on `loop` (work 10-70 a step)
/// and faster from 30 particles on, so every step of a filter with 100 particles or more
/// goes to the pool.
pub const PARALLEL_MIN_WORK: usize = 100;

/// Run `f` on every item of `items` with its index: on rayon's pool in chunks of about
/// `len / threads` (one task per thread, no per-item scheduling) when `parallel`, else on
/// the calling thread. Stops at the first error.
fn for_each_particle<T: Send>(
    items: &mut [T],
    parallel: bool,
    f: impl Fn(usize, &mut T) -> Result<()> + Sync + Send,
) -> Result<()> {
    if !parallel {
        return items.iter_mut().enumerate().try_for_each(|(i, t)| f(i, t));
    }
    let chunk = items.len().div_ceil(rayon::current_num_threads()).max(1);
    items
        .par_iter_mut()
        .enumerate()
        .with_min_len(chunk)
        .try_for_each(|(i, t)| f(i, t))
}

impl FastSlam {
    /// A filter with every particle at `initial_pose` (sampled from `initial_covariance`
    /// when it is not zero), with any motion and measurement model, the crate's or a
    /// user-written one: the filter uses them only through their traits. A filter built
    /// this way cannot be saved ([`slam_core::Checkpoint`]); [`FastSlam::for_log`] can.
    /// The arguments are those of every back end's `new`, in the same order.
    pub fn new(
        motion: Box<dyn MotionModel>,
        measurement: Box<dyn MeasurementModel>,
        associator: AssociatorFactory,
        start: Start,
        config: FastSlamConfig,
    ) -> Result<Self> {
        let Start {
            pose: initial_pose,
            covariance: initial_covariance,
            time: start_time,
        } = start;
        config.validate()?;
        motion.validate()?;
        measurement.validate()?;
        start.validate()?;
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
            model_kinds: None,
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
            plans: Vec::new(),
        })
    }

    /// A filter for `log`: its models (as data, so the filter can be saved), start pose and
    /// start time.
    pub fn for_log(log: &Log, associator: AssociatorFactory, config: FastSlamConfig) -> Result<Self> {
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

    /// The settings it runs with (on a resumed filter, the ones it was saved with).
    pub fn config(&self) -> &FastSlamConfig {
        &self.config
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

    /// A log-likelihood term with the configured floor (`min_log_likelihood`).
    pub(crate) fn floored(&self, log_likelihood: f64) -> f64 {
        self.config
            .min_log_likelihood
            .map_or(log_likelihood, |floor| log_likelihood.max(floor))
    }

    /// Propagate, associate, update and weight particle `index` into `plan`, without
    /// changing the particle: what [`FastSlam::apply_plan`] then writes. `noise` is the
    /// step's control noise, factored once for every particle.
    fn plan_particle(
        &self,
        index: usize,
        step: &Step,
        noise: Option<&ControlNoise>,
        plan: &mut ParticlePlan,
    ) -> Result<()> {
        let seed = stream_seed(self.config.seed, self.step_index, index as u64);
        // The particle's stream, seeded only at a step that draws (2.0 draws at observations
        // only; seeding is a tenth of a blind step).
        let stream = || ChaCha8Rng::seed_from_u64(seed);
        let old = &self.particles[index];
        plan.reset(old);
        // The strategy draws from its own stream (a sampled one), not from `stream`.
        let mut associator = (self.associator)(splitmix64(seed));
        let observations = &step.observations;
        // The 2.0 proposal weighs the associated observations itself (`proposal_log_w`).
        let pending = old.pose_covariance.iter().any(|v| *v != 0.0);
        let proposal_log_w = match (self.config.variant, noise) {
            (Variant::V2, noise) if noise.is_some() || pending => {
                // The pose Gaussian: the last one propagated through this step's motion,
                // `mu = g(mu, u)`, `Sigma = G Sigma G^T + R`.
                let (predicted, sigma) = match noise {
                    Some(noise) => {
                        let lin = self.motion.linearize(&old.pose, noise.control())?;
                        let r = noise.state_noise(&lin);
                        let g = lin.jac_pose;
                        let sigma = g * old.pose_covariance * g.transpose() + r;
                        (lin.pose, symmetrize(&sigma))
                    }
                    None => (old.pose, old.pose_covariance),
                };
                if observations.is_empty() {
                    // Nothing to condition on: keep the Gaussian, sample at the next
                    // observation (its proposal then covers the whole interval).
                    plan.pose = predicted;
                    plan.pose_covariance = sigma;
                    Some(0.0)
                } else {
                    let noise = (Some(&sigma), Some(sigma));
                    self.decide(old, &predicted, observations, noise, associator.as_mut(), plan)?;
                    let (pose, log_w) = self.sample_proposal(
                        &predicted,
                        &sigma,
                        observations,
                        &plan.pairings,
                        &plan.candidates,
                        &mut stream(),
                    )?;
                    plan.pose = pose;
                    Some(log_w)
                }
            }
            (_, noise) => {
                let mut motion_noise = None;
                if let Some(noise) = noise {
                    plan.pose = self.motion.predict(&old.pose, &noise.sample(&mut stream()))?;
                    if associator.uses_joint_innovation() {
                        let lin = self.motion.linearize(&old.pose, noise.control())?;
                        motion_noise = Some(noise.state_noise(&lin));
                    }
                }
                let pose = plan.pose;
                self.decide(
                    old,
                    &pose,
                    observations,
                    (None, motion_noise),
                    associator.as_mut(),
                    plan,
                )?;
                None
            }
        };
        let mut log_w = proposal_log_w.unwrap_or(0.0);
        let pose = plan.pose;
        for (i, o) in observations.iter().enumerate() {
            let Some(&Pairing { association, candidate }) = plan.pairings.get(i) else {
                break;
            };
            match association {
                Association::Landmark(key) => {
                    let set = &plan.candidates;
                    // 1.0 weighs (and first updates) with the association's linearization.
                    let paired = candidate
                        .filter(|_| proposal_log_w.is_none())
                        .map(|c| (c, set.innovation(c, self.measurement.as_ref(), &o.z)));
                    if let Some((_, p)) = &paired {
                        log_w += self.floored(log_normal2(&p.innovation, &p.covariance)?);
                    }
                    let key = key.0;
                    let written = plan.writes.iter().any(|(k, _)| *k == key);
                    let updated = match paired {
                        // 1.0 updates at the pose it associated at: a landmark not yet
                        // updated this step reuses that linearization.
                        Some((c, p)) if !written => Some(updated_landmark(&set.filters[c], key, &p)?),
                        _ => match plan.landmark(old, key, candidate.map(|c| set.filters[c])) {
                            Some(lm) => {
                                let innovation = lm.gaussian.innovation(self.measurement.as_ref(), &pose, &o.z)?;
                                Some(updated_landmark(&lm, key, &innovation)?)
                            }
                            None => None,
                        },
                    };
                    // Named by the observation that started it, as in every particle.
                    let origin = updated.map_or(LandmarkKey(key), |u| u.origin);
                    if let Some(updated) = updated {
                        plan.writes.push((key, updated));
                    }
                    plan.seen.push(key);
                    plan.decisions.push(slam_core::Decision::Matched(origin));
                }
                Association::New => {
                    log_w += self.config.new_landmark_likelihood.ln();
                    let key = match (self.config.candidates, o.id) {
                        (CandidateSearch::ById, Some(id)) => id.0 as u64,
                        _ => {
                            plan.next_key += 1;
                            plan.next_key - 1
                        }
                    };
                    let existence = self.config.existence.map_or(1, |e| e.initial);
                    let origin = LandmarkKey::of_origin(self.step_index, i);
                    let lm = initial_landmark(self.measurement.as_ref(), &pose, o, existence, origin)?;
                    plan.writes.push((key, lm));
                    plan.seen.push(key);
                    plan.decisions.push(slam_core::Decision::New(origin));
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
        // Negative evidence, at steps whose sensor reported (at the others it saw nothing).
        if let Some(e) = self.config.existence.filter(|_| !observations.is_empty()) {
            self.unseen_in_view(old, &pose, &plan.seen, &e, &mut plan.unseen);
            if let Some(pd) = e.detection_probability {
                // Landmarks observed, each once (a strategy may give one two observations).
                let pairings = &plan.pairings;
                let detected = (0..pairings.len())
                    .filter(|&i| {
                        let a = pairings[i].association;
                        matches!(a, Association::Landmark(_)) && !pairings[..i].iter().any(|q| q.association == a)
                    })
                    .count();
                log_w += plan.unseen.len() as f64 * (1.0 - pd).ln() + detected as f64 * pd.ln();
            }
        }
        // A drawn association is weighed with its hypotheses summed out (exact for
        // observations that share no pose uncertainty: 1.0, or one 2.0 observation).
        plan.log_weight = old.log_weight + log_w + plan.association_log_weight;
        Ok(())
    }

    /// Write `plan` into `particle` (the one it was planned from), in place: tree nodes are
    /// copied only where another particle still shares them. Then negative evidence, the
    /// merge of landmarks the sensor cannot tell apart, and the path. Cannot fail.
    fn apply_plan(&self, particle: &mut Particle, plan: &ParticlePlan, time: f64) {
        particle.pose = plan.pose;
        particle.pose_covariance = plan.pose_covariance;
        particle.log_weight = plan.log_weight;
        particle.next_key = plan.next_key;
        for &(key, lm) in &plan.writes {
            let new_cell = self.cell_of(&lm.gaussian.mean);
            let old_cell = match particle.landmarks.get_mut(key) {
                Some(slot) => {
                    let old_cell = self.cell_of(&slot.gaussian.mean);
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
        if let Some(existence) = &self.config.existence {
            self.apply_negative_evidence(particle, &plan.unseen, existence);
        }
        if let Some(gate) = self.config.merge_gate {
            self.merge_unresolved(particle, plan.writes.iter().map(|(key, _)| *key), &plan.seen, gate);
        }
        particle.path.push(time, particle.pose);
    }

    /// The grid cell of a landmark at `p`, when the candidates are searched on a grid.
    pub(crate) fn cell_of(&self, p: &slam_core::Point2) -> Option<u64> {
        match self.config.candidates {
            CandidateSearch::Spatial { cell_size, .. } => Some(cell_of(p, cell_size)),
            CandidateSearch::ById => None,
        }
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

    /// Plan every particle's step, then (only when every plan succeeded) write them all.
    /// On the pool (more than one thread and at least [`PARALLEL_MIN_WORK`]), both passes
    /// run in one region of it, so a step hands work to the pool once.
    fn plan_and_apply(&mut self, step: &Step) -> Result<()> {
        let noise = step
            .control
            .map(|c| ControlNoise::new(self.motion.as_ref(), &c))
            .transpose()?;
        let mut plans = std::mem::take(&mut self.plans);
        plans.resize_with(self.particles.len(), ParticlePlan::default);
        let work = self.particles.len().saturating_mul(1 + step.observations.len());
        let parallel = rayon::current_num_threads() > 1 && work >= PARALLEL_MIN_WORK;
        let run = |filter: &mut FastSlam, plans: &mut Vec<ParticlePlan>| -> Result<()> {
            let this = &*filter;
            for_each_particle(plans, parallel, |i, plan| {
                this.plan_particle(i, step, noise.as_ref(), plan)
            })?;
            let mut particles = std::mem::take(&mut filter.particles);
            let (this, plans) = (&*filter, &*plans);
            let applied = for_each_particle(&mut particles, parallel, |i, p| {
                this.apply_plan(p, &plans[i], step.time);
                Ok(())
            });
            filter.particles = particles;
            applied
        };
        let result = if parallel {
            rayon::scope(|_| run(self, &mut plans))
        } else {
            run(self, &mut plans)
        };
        self.plans = plans;
        result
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
        step.validate_with(self.motion.as_ref(), self.measurement.as_ref(), self.last_time)?;
        self.plan_and_apply(step)?;
        let mut log_w: Vec<f64> = self.particles.iter().map(|p| p.log_weight).collect();
        normalize_log_weights(&mut log_w);
        let heaviest = (0..log_w.len()).fold(0, |b, i| if log_w[i] > log_w[b] { i } else { b });
        if let Some(plan) = self.plans.get(heaviest) {
            self.last_decisions.clone_from(&plan.decisions);
        }
        for (p, w) in self.particles.iter_mut().zip(&log_w) {
            p.log_weight = *w;
        }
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
                position: lm.gaussian.mean,
                covariance: Some(lm.gaussian.covariance),
            })
            .collect();
        Estimate {
            backend: self.name().to_string(),
            poses: self.mean_path.clone(),
            landmarks,
        }
    }
}
