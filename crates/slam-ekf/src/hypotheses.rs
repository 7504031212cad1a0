//! Multiple-hypothesis EKF SLAM: a bank of EKFs, each with its own data-association
//! history, weighted by how well that history explains the observations.
//!
//! An EKF commits to one association per observation. Where the pose is uncertain a wrong
//! pairing can lie inside the gate and look as likely as the right one, and once taken it
//! cannot be undone: the filter's covariance shrinks around it. Multiple hypothesis
//! tracking keeps the alternatives until later observations judge them (Reid, *An
//! algorithm for tracking multiple targets*, IEEE T-AC 24(6), 1979; for a mobile robot's
//! map, Cox & Leonard, *Modeling a dynamic environment using a Bayesian multiple hypothesis
//! approach*, Artificial Intelligence 66(2), 1994). Each hypothesis is a whole EKF. At a step
//! with observations, every hypothesis proposes its associator's decisions and each of their
//! single-observation alternatives inside the individual 99% gate (another landmark, a new
//! one instead of a pairing, a pairing instead of a new one). A child's weight is its
//! parent's times the likelihood of the step under the child's decisions,
//!
//! `p(z | d) = N(nu; 0, S) * p0^u * prod_in_view P_D^seen (1 - P_D)^missed`,
//!
//! with `nu`, `S` the joint innovation and its covariance of the pairings, `u` the number of
//! observations paired with no landmark (new or rejected), `p0` the density of such an
//! observation in measurement space, and the last factor the detection model of the map's
//! landmarks, seen or in view and missed ([`ExistenceModel::detection_probability`], Mahler
//! 2007, section 12.3).
//! Each hypothesis is a whole association history (Reid's hypothesis-oriented MHT); the
//! `capacity` heaviest children are kept, a beam; a child whose pose estimate lies within
//! [`HypothesisConfig::merge_below`] (squared Mahalanobis distance) of a heavier kept one with
//! a map of the same size predicts the same observations and is dropped, so that the beam
//! holds different hypotheses rather than copies of one. Every landmark a step pairs takes
//! the factor `P_D`, and every one in view that it does not pair `1 - P_D`, as a FastSLAM
//! particle does; the existence counts use the same view from the same predicted pose.

use std::collections::{BTreeMap, HashSet};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use slam_assoc::{Association, Associator};
use slam_core::seeding::stream_seed;
use slam_core::{Decision, Estimate, EstimatedPose, ExistenceModel, LandmarkKey, OnlineSlam, Pose2, Step, wrap_angle};

use crate::error::{EkfError, Result};
use crate::filter::{Decide, EkfSlam, PreparedStep};

/// Settings of [`MultiHypothesisEkf`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HypothesisConfig {
    /// The most hypotheses kept after a step (the beam width): a computing budget, as a
    /// particle filter's particle count is. 1 is the single EKF.
    pub capacity: usize,
    /// `p0`: the likelihood of an observation of no landmark in the map (new, or rejected),
    /// a density in the sensor's measurement space, as the `ml` strategies use it.
    pub new_landmark_likelihood: f64,
    /// Negative evidence: the detection weight ([`ExistenceModel::detection_probability`])
    /// and the counts that remove a landmark of a hypothesis's map when in view and unseen.
    pub existence: Option<ExistenceModel>,
    /// Two hypotheses whose pose estimates lie strictly within this squared Mahalanobis
    /// distance (under the heavier one's pose covariance) and whose maps hold as many
    /// landmarks are one: the lighter is dropped. 0 keeps every child (and with a pose known
    /// exactly, mapping with known poses, nothing is dropped).
    pub merge_below: f64,
    /// Seed of the associators' random streams (a sampling strategy's draws), one stream per
    /// kept child and step ([`slam_core::seeding::stream_seed`]).
    pub seed: u64,
}

impl HypothesisConfig {
    /// `capacity` hypotheses, `p0` 1e-3 (the `ml` strategies' default, chosen on the
    /// simulated `loop`), no negative evidence, hypotheses merged within a squared
    /// Mahalanobis distance of 1 of pose, seed 0.
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity,
            new_landmark_likelihood: 1e-3,
            existence: None,
            merge_below: 1.0,
            seed: 0,
        }
    }

    /// Check the settings: a capacity of at least 1, a finite positive `p0`, a finite
    /// non-negative merge distance, and a valid existence model.
    pub fn validate(&self) -> Result<()> {
        if self.capacity == 0 {
            return Err(EkfError::Config(
                "a hypothesis bank holds at least 1 hypothesis (capacity 0)".into(),
            ));
        }
        if !(self.new_landmark_likelihood.is_finite() && self.new_landmark_likelihood > 0.0) {
            return Err(EkfError::Config(format!(
                "the new-landmark likelihood p0 must be finite and positive, not {}",
                self.new_landmark_likelihood
            )));
        }
        if !(self.merge_below.is_finite() && self.merge_below >= 0.0) {
            return Err(EkfError::Config(format!(
                "the hypothesis merge distance must be finite and non-negative, not {}",
                self.merge_below
            )));
        }
        if let Some(e) = &self.existence {
            e.view.validate().map_err(|source| EkfError::Model {
                context: "existence view".into(),
                source,
            })?;
            if let Some(p) = e.detection_probability
                && !(p > 0.0 && p < 1.0)
            {
                return Err(EkfError::Config(format!(
                    "the detection probability P_D must lie strictly between 0 and 1, not {p}"
                )));
            }
        }
        Ok(())
    }
}

/// One entry of a list shared with the hypotheses that descend from it (a path's pose, a
/// step's decisions), newest first.
struct Node<T> {
    value: T,
    previous: Option<Arc<Node<T>>>,
}

/// A shared list: its newest entry, or `None` when empty.
type Shared<T> = Option<Arc<Node<T>>>;

/// The values of a shared list, oldest first.
fn collect<T: Clone>(mut node: Option<&Node<T>>) -> Vec<T> {
    let mut out = Vec::new();
    while let Some(n) = node {
        out.push(n.value.clone());
        node = n.previous.as_deref();
    }
    out.reverse();
    out
}

/// Prepend `value` to the shared list `list`.
fn push<T>(list: &mut Shared<T>, value: T) {
    *list = Some(Arc::new(Node {
        value,
        previous: list.take(),
    }));
}

/// One association history: its filter (whose own path is kept empty), its log-weight
/// relative to the heaviest, its path, its decisions at the steps with observations, and its
/// landmarks' existence counts.
struct Hypothesis {
    filter: EkfSlam,
    log_weight: f64,
    path: Shared<EstimatedPose>,
    decided: Shared<(usize, Vec<Decision>)>,
    counts: BTreeMap<LandmarkKey, i32>,
}

impl Hypothesis {
    /// After a step: move the poses the filter appended into the shared path, and record the
    /// step's decisions when it had observations.
    fn record(&mut self, observed: bool) {
        for pose in self.filter.state.path.drain(..) {
            push(&mut self.path, pose);
        }
        if observed && let Some(d) = self.filter.decisions() {
            push(&mut self.decided, (self.filter.state.steps - 1, d));
        }
    }
}

/// Builds the associator of a kept child from a stream seed: called for every child the bank
/// keeps at every step with observations, so an associator's state (a sampling strategy's
/// stream) lasts one step, as a FastSLAM particle's does.
pub type AssociatorSource = Box<dyn Fn(u64) -> Box<dyn Associator> + Send + Sync>;

/// A bank of EKF SLAM filters, one per data-association hypothesis (module docs). Its
/// estimate is the heaviest hypothesis's.
pub struct MultiHypothesisEkf {
    hypotheses: Vec<Hypothesis>,
    config: HypothesisConfig,
    associators: AssociatorSource,
}

impl std::fmt::Debug for MultiHypothesisEkf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MultiHypothesisEkf")
            .field("config", &self.config)
            .field("hypotheses", &self.hypotheses.len())
            .finish()
    }
}

impl MultiHypothesisEkf {
    /// A bank that starts with `filter` as its one hypothesis. The filter must be built from
    /// a log ([`EkfSlam::for_log`]: its models are data, so it can be copied) and not have
    /// stepped; `associators` makes the associator of every copy.
    pub fn new(filter: EkfSlam, associators: AssociatorSource, config: HypothesisConfig) -> Result<Self> {
        config.validate()?;
        if filter.state.steps > 0 {
            return Err(EkfError::Config(format!(
                "a hypothesis bank starts from a filter that has not stepped ({} steps done)",
                filter.state.steps
            )));
        }
        if filter.model_kinds.is_none() {
            return Err(EkfError::Config(
                "a hypothesis bank copies its filter, which needs the models as data (EkfSlam::for_log)".into(),
            ));
        }
        let mut first = Hypothesis {
            filter,
            log_weight: 0.0,
            path: None,
            decided: None,
            counts: BTreeMap::new(),
        };
        first.record(false);
        Ok(Self {
            hypotheses: vec![first],
            config,
            associators,
        })
    }

    /// The hypotheses' log-weights, heaviest first (the heaviest is 0).
    pub fn log_weights(&self) -> Vec<f64> {
        self.hypotheses.iter().map(|h| h.log_weight).collect()
    }

    /// The filter of hypothesis `i` (0 is the heaviest); its path is empty (the bank keeps
    /// the paths: [`OnlineSlam::estimate`]).
    pub fn filter(&self, i: usize) -> Option<&EkfSlam> {
        self.hypotheses.get(i).map(|h| &h.filter)
    }

    /// `log p(z | d)` of a planned step (module docs): the joint Gaussian of its pairings,
    /// `p0` for each observation paired with no landmark, and the detection factor of the
    /// landmarks in view from the predicted pose.
    fn log_likelihood(&self, filter: &EkfSlam, prepared: &PreparedStep) -> f64 {
        let plan = &prepared.plan;
        let paired = plan.seen.len() as f64;
        let half_log_det: f64 = (0..plan.chol_l.nrows()).map(|r| plan.chol_l[(r, r)].ln()).sum();
        let unpaired = plan.outcomes.len() as f64 - paired;
        let mut ll = -0.5 * plan.joint_nis - half_log_det - paired * std::f64::consts::TAU.ln()
            + unpaired * self.config.new_landmark_likelihood.ln();
        if let Some(e) = &self.config.existence
            && let Some(pd) = e.detection_probability
        {
            let missed = Self::missed_in_view(filter, e, &plan.predicted.pose, &plan.seen).len();
            ll += paired * pd.ln() + missed as f64 * (1.0 - pd).ln();
        }
        ll
    }

    /// The landmarks of `filter`'s map in `e`'s view from `pose` that `seen` does not hold.
    fn missed_in_view(filter: &EkfSlam, e: &ExistenceModel, pose: &Pose2, seen: &[LandmarkKey]) -> Vec<LandmarkKey> {
        (0..filter.state.landmarks.len())
            .filter(|&slot| {
                let key = filter.state.landmarks[slot].key;
                !seen.contains(&key)
                    && e.view
                        .contains(filter.measurement.as_ref(), pose, &filter.landmark_point(slot))
            })
            .map(|slot| filter.state.landmarks[slot].key)
            .collect()
    }

    /// The children of hypothesis `h`: its associator's decisions and their
    /// single-observation alternatives, each planned, with its log-weight.
    fn children(&mut self, h: usize, step: &Step, out: &mut Vec<(usize, f64, PreparedStep)>) -> Result<()> {
        let base = self.hypotheses[h]
            .filter
            .prepare_step_by(step, Decide::WithAlternatives)?;
        let decisions: Vec<Association> = base.outcomes().iter().map(|o| o.association).collect();
        let gated = base.plan.gated.clone();
        let parent = self.hypotheses[h].log_weight;
        out.push((h, parent + self.log_likelihood(&self.hypotheses[h].filter, &base), base));
        let used: HashSet<LandmarkKey> = decisions
            .iter()
            .filter_map(|a| match a {
                Association::Landmark(k) => Some(*k),
                _ => None,
            })
            .collect();
        for (i, decision) in decisions.iter().enumerate() {
            let free = gated[i]
                .iter()
                .filter(|g| !used.contains(g))
                .map(|&g| Association::Landmark(g));
            let alternatives: Vec<Association> = match decision {
                Association::Landmark(_) => std::iter::once(Association::New).chain(free).collect(),
                Association::New => free.collect(),
                Association::Rejected => free.chain(std::iter::once(Association::New)).collect(),
            };
            for alternative in alternatives {
                let mut given = decisions.clone();
                given[i] = alternative;
                // An alternative the filter cannot plan (a landmark it cannot start there, a joint
                // covariance that is not positive definite) is not a child.
                let filter = &mut self.hypotheses[h].filter;
                let Ok(prepared) = filter.prepare_step_by(step, Decide::Given(&given)) else {
                    continue;
                };
                let ll = self.log_likelihood(&self.hypotheses[h].filter, &prepared);
                if ll.is_finite() {
                    out.push((h, parent + ll, prepared));
                }
            }
        }
        Ok(())
    }

    /// Hypothesis `h`'s existence counts after a step with observations: one more for each
    /// landmark the step paired (`seen`), one less for each in view from the step's predicted
    /// pose that it did not (`missed`, found before the step was applied); the landmarks whose
    /// count fell below the threshold are removed. A landmark the step started begins at the
    /// initial count.
    fn count_existence(h: &mut Hypothesis, e: &ExistenceModel, seen: &[LandmarkKey], missed: &[LandmarkKey]) {
        let mut removed = Vec::new();
        for l in &h.filter.state.landmarks {
            let Some(count) = h.counts.get_mut(&l.key) else {
                h.counts.insert(l.key, e.initial);
                continue;
            };
            if seen.contains(&l.key) {
                *count = count.saturating_add(1);
            } else if missed.contains(&l.key) {
                *count = count.saturating_sub(1);
                if *count < e.remove_below {
                    removed.push(l.key);
                }
            }
        }
        for key in removed {
            if let Some(slot) = h.filter.state.landmarks.iter().position(|l| l.key == key) {
                h.filter.remove_slot(slot);
            }
            h.counts.remove(&key);
        }
    }

    /// Whether `a`'s pose lies within the merge distance of `b`'s (under `b`'s covariance)
    /// and both maps hold as many landmarks.
    fn same(&self, a: &EkfSlam, b: &EkfSlam) -> bool {
        if a.state.landmarks.len() != b.state.landmarks.len() {
            return false;
        }
        let (pa, pb) = (a.pose(), b.pose());
        let d = nalgebra::Vector3::new(pa.x - pb.x, pa.y - pb.y, wrap_angle(pa.theta - pb.theta));
        b.pose_covariance()
            .try_inverse()
            .is_some_and(|inv| d.dot(&(inv * d)) < self.config.merge_below)
    }
}

impl OnlineSlam for MultiHypothesisEkf {
    type Error = EkfError;

    fn name(&self) -> &str {
        "ekf"
    }

    /// Step every hypothesis; at a step with observations, branch each on its association
    /// alternatives and keep the heaviest distinct children. On any error the hypotheses are
    /// as they were (only a sampling associator's stream may have moved on).
    fn step(&mut self, step: &Step) -> Result<()> {
        let observed = !step.observations.is_empty();
        let existence = self.config.existence;
        let missed = |filter: &EkfSlam, prepared: &PreparedStep| match &existence {
            Some(e) if observed => Self::missed_in_view(filter, e, &prepared.plan.predicted.pose, &prepared.plan.seen),
            _ => Vec::new(),
        };
        if !observed || self.config.capacity == 1 {
            let mut prepared = Vec::with_capacity(self.hypotheses.len());
            for h in &mut self.hypotheses {
                prepared.push(h.filter.prepare_step(step)?);
            }
            for (h, p) in self.hypotheses.iter_mut().zip(prepared) {
                let (seen, unseen) = (p.plan.seen.clone(), missed(&h.filter, &p));
                h.filter.apply_step(p)?;
                if let Some(e) = &existence
                    && observed
                {
                    Self::count_existence(h, e, &seen, &unseen);
                }
                h.record(observed);
            }
            return Ok(());
        }
        let mut children = Vec::new();
        for h in 0..self.hypotheses.len() {
            self.children(h, step, &mut children)?;
        }
        children.sort_by(|a, b| b.1.total_cmp(&a.1));
        let heaviest = children[0].1;
        let at = self.hypotheses[0].filter.state.steps as u64;
        let mut kept: Vec<Hypothesis> = Vec::with_capacity(self.config.capacity);
        for (rank, (parent, log_weight, prepared)) in children.into_iter().enumerate() {
            if kept.len() == self.config.capacity {
                break;
            }
            let source = &self.hypotheses[parent];
            let associator = (self.associators)(stream_seed(self.config.seed, at, rank as u64));
            let Some(filter) = source.filter.fork(associator) else {
                return Err(EkfError::Config("a hypothesis's filter could not be copied".into()));
            };
            let (seen, unseen) = (prepared.plan.seen.clone(), missed(&source.filter, &prepared));
            let mut child = Hypothesis {
                filter,
                log_weight: log_weight - heaviest,
                path: source.path.clone(),
                decided: source.decided.clone(),
                counts: source.counts.clone(),
            };
            child.filter.apply_step(prepared)?;
            if let Some(e) = &existence {
                Self::count_existence(&mut child, e, &seen, &unseen);
            }
            if kept.iter().any(|k| self.same(&child.filter, &k.filter)) {
                continue;
            }
            child.record(true);
            kept.push(child);
        }
        self.hypotheses = kept;
        Ok(())
    }

    /// The heaviest hypothesis's estimate, with its whole path.
    fn estimate(&self) -> Estimate {
        let best = &self.hypotheses[0];
        let mut estimate = best.filter.estimate();
        estimate.poses = collect(best.path.as_deref());
        estimate
    }

    /// The heaviest hypothesis's decisions at the last step (a later step may make another
    /// hypothesis the heaviest: [`OnlineSlam::decision_history`] gives the decisions the
    /// estimate rests on).
    fn decisions(&self) -> Option<Vec<Decision>> {
        self.hypotheses[0].filter.decisions()
    }

    /// The heaviest hypothesis's decisions at every step with observations.
    fn decision_history(&self) -> Option<Vec<(usize, Vec<Decision>)>> {
        Some(collect(self.hypotheses[0].decided.as_deref()))
    }
}
