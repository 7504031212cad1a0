//! Replay a pose graph through the [`IncrementalSmoother`] pose by pose, as a robot would
//! build it, timing every update: the benchmark of iSAM (Kaess et al. 2008, 2012) and of
//! `../shared/peers/gtsam_isam2_bench.py`, which does the same with GTSAM's `ISAM2`.
//!
//! Step `k` adds pose `k` (poses in id order) with every factor whose latest pose is `k`
//! (its odometry and its loop closures to earlier poses). Pose `k` starts at the current
//! estimate of pose `k - 1` composed with the odometry between them, or at the file's
//! vertex when there is no such edge. Unless the file has a prior, the first pose gets one
//! at its file value, with the peer's variances (SE(2): 1e-6 m^2, 1e-8 rad^2; SE(3):
//! 1e-4 m^2, 1e-6 rad^2), so both solve the same problem.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::{IncrementalParams, IncrementalSmoother, UpdateResult};
use crate::error::{GraphError, Result};
use crate::factor::{Factor, Measurement};
use crate::io::GraphFile;
use crate::key::{Key, Pose3Key, PoseKey, Var};
use crate::noise::Information;
use crate::values::Values;

/// What a replay measured.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    /// Updates (one per pose with a factor to an earlier one).
    pub steps: usize,
    /// Seconds of every update, in order.
    pub step_seconds: Vec<f64>,
    /// What every update did, in the same order.
    pub step_updates: Vec<UpdateResult>,
    /// The g2o chi2 `sum e^T Omega e` of the file's factors at the final estimate.
    pub chi2: f64,
    /// Variables re-eliminated, summed over the updates.
    pub reeliminated: usize,
    /// Variables relinearized, summed over the updates.
    pub relinearized: usize,
    /// True when the replay added the prior on the first pose.
    pub added_prior: bool,
    /// The final estimate.
    #[serde(skip)]
    pub estimate: Values,
}

impl ReplayReport {
    /// Total update time.
    pub fn total_seconds(&self) -> f64 {
        self.step_seconds.iter().sum()
    }

    /// The slowest update.
    pub fn max_step_seconds(&self) -> f64 {
        self.step_seconds.iter().copied().fold(0.0, f64::max)
    }

    /// The `q`-quantile of the update times, linearly interpolated between order statistics
    /// (numpy's default `percentile`, as the peer computes it).
    pub fn step_quantile(&self, q: f64) -> f64 {
        let mut sorted = self.step_seconds.clone();
        sorted.sort_by(f64::total_cmp);
        let Some(last) = sorted.len().checked_sub(1) else {
            return 0.0;
        };
        let rank = q.clamp(0.0, 1.0) * last as f64;
        let (lo, hi) = (rank.floor() as usize, rank.ceil() as usize);
        sorted[lo] + (sorted[hi] - sorted[lo]) * (rank - lo as f64)
    }

    /// Mean update time over the last 10% of the steps divided by that over the first 10%
    /// (1 when per-step cost does not grow with the graph).
    pub fn growth(&self) -> f64 {
        self.growth_of(|_| true)
    }

    /// [`ReplayReport::growth`] over the updates of one kind only: those that add one
    /// factor (the odometry to the new pose, no loop closure) and relinearize nothing.
    /// Their work does not depend on the data's loop closures, so this is the growth the
    /// graph's size alone causes; the mean over all updates also grows with how many loop
    /// closures the last tenth holds and how far back they reach.
    pub fn odometry_growth(&self) -> f64 {
        self.growth_of(|u| u.factors_added == 1 && u.relinearized == 0)
    }

    /// Mean time of the updates that `kind` selects among the last 10% of the steps,
    /// divided by the same among the first 10% (NaN when a tenth has none).
    fn growth_of(&self, kind: impl Fn(&UpdateResult) -> bool) -> f64 {
        let len = self.step_seconds.len();
        let n = (len / 10).max(1).min(len);
        let mean = |range: std::ops::Range<usize>| {
            let (sum, count) = range
                .filter(|&k| self.step_updates.get(k).is_none_or(&kind))
                .fold((0.0, 0usize), |(s, c), k| (s + self.step_seconds[k], c + 1));
            sum / count as f64
        };
        mean(len - n..len) / mean(0..n)
    }
}

/// The id of a pose key (SE(2) or SE(3)).
fn pose_id(key: &Key) -> Option<u64> {
    match key {
        Key::Pose(PoseKey(id)) | Key::Pose3(Pose3Key(id)) => Some(*id),
        _ => None,
    }
}

/// The initial value of pose `id`: the estimate of `id - 1` composed with the odometry
/// factor between them, when there is one.
fn guess(smoother: &IncrementalSmoother, factors: &[Factor], id: u64, file_value: Var) -> Var {
    let previous = id.checked_sub(1);
    for f in factors {
        let estimate = |k: Key| smoother.estimate_of(k);
        match (f.measurement(), previous) {
            (Measurement::Between { from, to, measured }, Some(p)) if from.0 == p && to.0 == id => {
                if let Some(Var::Pose(x)) = estimate(Key::Pose(*from)) {
                    return Var::Pose(x.compose(measured));
                }
            }
            (Measurement::Between { from, to, measured }, Some(p)) if to.0 == p && from.0 == id => {
                if let Some(Var::Pose(x)) = estimate(Key::Pose(*to)) {
                    return Var::Pose(x.compose(&measured.inverse()));
                }
            }
            (Measurement::Between3 { from, to, measured }, Some(p)) if from.0 == p && to.0 == id => {
                if let Some(Var::Pose3(x)) = estimate(Key::Pose3(*from)) {
                    return Var::Pose3(x.compose(measured));
                }
            }
            (Measurement::Between3 { from, to, measured }, Some(p)) if to.0 == p && from.0 == id => {
                if let Some(Var::Pose3(x)) = estimate(Key::Pose3(*to)) {
                    return Var::Pose3(x.compose(&measured.inverse()));
                }
            }
            _ => {}
        }
    }
    file_value
}

/// The peer's prior on the first pose, at its file value.
fn first_prior(key: Key, value: Var) -> Result<Factor> {
    let diagonal = |d: &[f64]| DMatrix::from_diagonal(&DVector::from_row_slice(d));
    match (key, value) {
        (Key::Pose(k), Var::Pose(p)) => Factor::pose_prior(
            k,
            p,
            Information::from_upper_matrix(&diagonal(&[1e6, 1e6, 1e8]), "prior on the first pose")?,
        ),
        (Key::Pose3(k), Var::Pose3(p)) => Factor::pose3_prior(
            k,
            p,
            Information::from_upper_matrix(&diagonal(&[1e4, 1e4, 1e4, 1e6, 1e6, 1e6]), "prior on the first pose")?,
        ),
        _ => Err(GraphError::InvalidParameter {
            name: "replay".into(),
            reason: format!("{key} is not a pose"),
        }),
    }
}

/// Replay `file`'s pose graph pose by pose (see the module documentation).
pub fn replay(file: &GraphFile, params: IncrementalParams) -> Result<ReplayReport> {
    let mut by_step: BTreeMap<u64, Vec<Factor>> = BTreeMap::new();
    for f in file.graph.factors() {
        let mut latest = None;
        for k in f.keys() {
            let id = pose_id(k).ok_or_else(|| GraphError::InvalidParameter {
                name: "replay".into(),
                reason: format!("replay takes pose graphs; {k} is not a pose"),
            })?;
            latest = latest.max(Some(id));
        }
        if let Some(id) = latest {
            by_step.entry(id).or_default().push(f.clone());
        }
    }
    let poses: Vec<(Key, Var)> = file.values.iter().filter(|(k, _)| pose_id(k).is_some()).collect();
    let has_prior = file.graph.factors().iter().any(|f| f.keys().len() == 1);
    let mut smoother = IncrementalSmoother::new(params)?;
    let mut step_seconds = Vec::with_capacity(poses.len());
    let mut step_updates = Vec::with_capacity(poses.len());
    // A pose with no factor to earlier ones waits for the first step that constrains it.
    let mut values = Values::new();
    for (i, &(key, file_value)) in poses.iter().enumerate() {
        let id = pose_id(&key).unwrap_or(0);
        let mut factors = by_step.remove(&id).unwrap_or_default();
        let value = guess(&smoother, &factors, id, file_value);
        key.insert_into(&mut values, value)?;
        if i == 0 && !has_prior {
            factors.push(first_prior(key, file_value)?);
        }
        if factors.is_empty() {
            continue;
        }
        let started = Instant::now();
        let update = smoother.update(factors, &std::mem::take(&mut values))?;
        step_seconds.push(started.elapsed().as_secs_f64());
        step_updates.push(update);
    }
    if let Some((key, _)) = values.iter().next() {
        return Err(GraphError::Indeterminate {
            key,
            reason: "no factor of the graph constrains it".into(),
        });
    }
    let estimate = smoother.estimate();
    Ok(ReplayReport {
        steps: step_seconds.len(),
        step_seconds,
        chi2: file.graph.chi2(&estimate)?,
        reeliminated: step_updates.iter().map(|u| u.reeliminated).sum(),
        relinearized: step_updates.iter().map(|u| u.relinearized).sum(),
        step_updates,
        added_prior: !has_prior,
        estimate,
    })
}
