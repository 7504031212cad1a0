//! Trajectory and map error metrics: ATE, RPE, landmark RMSE, NEES/NIS with chi-square
//! consistency bounds.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use slam_core::{EstimatedLandmark, EstimatedPose, LandmarkPosition, Point2, Pose2, ReferencePose};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::error::{Result, SimError};

/// An estimated pose and the reference pose it is compared with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePair {
    /// The estimate.
    pub estimate: EstimatedPose,
    /// The reference (ground truth or GPS).
    pub reference: ReferencePose,
}

/// Pair every reference pose with the estimated pose nearest in time, when that is within
/// `max_dt` seconds. `estimate` must be sorted by time (as every back end returns it).
pub fn match_by_time(estimate: &[EstimatedPose], reference: &[ReferencePose], max_dt: f64) -> Vec<PosePair> {
    reference
        .iter()
        .filter_map(|r| {
            let i = estimate.partition_point(|e| e.time < r.time);
            let candidates = [i.checked_sub(1), Some(i)];
            candidates
                .into_iter()
                .flatten()
                .filter_map(|j| estimate.get(j))
                .min_by(|a, b| (a.time - r.time).abs().total_cmp(&(b.time - r.time).abs()))
                .filter(|e| (e.time - r.time).abs() <= max_dt)
                .map(|e| PosePair {
                    estimate: *e,
                    reference: *r,
                })
        })
        .collect()
}

/// The rigid motion `T` (rotation and translation, no scale) minimizing
/// `sum |target_i - T source_i|^2`: Horn's closed form (*Closed-form solution of absolute
/// orientation using unit quaternions*, JOSA A 4(4), 1987), which in the plane is
/// `theta = atan2(sum (s x t)_z, sum s . t)` on centred points and `t = mean_t - R mean_s`
/// (Umeyama, IEEE PAMI 13(4), 1991, eq. 40-42 without scale).
pub fn align_se2(source: &[Point2], target: &[Point2]) -> Result<Pose2> {
    if source.len() != target.len() || source.len() < 2 {
        return Err(SimError::Undefined {
            metric: "SE(2) alignment",
            reason: format!(
                "needs at least 2 point pairs, got {} and {}",
                source.len(),
                target.len()
            ),
        });
    }
    let n = source.len() as f64;
    let ms = source.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords) / n;
    let mt = target.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords) / n;
    let (mut cross, mut dot) = (0.0, 0.0);
    for (s, t) in source.iter().zip(target) {
        let (a, b) = (s.coords - ms, t.coords - mt);
        cross += a.x * b.y - a.y * b.x;
        dot += a.x * b.x + a.y * b.y;
    }
    let theta = cross.atan2(dot);
    let t = mt - slam_core::pose::rotation(theta) * ms;
    Ok(Pose2::new(t.x, t.y, theta))
}

/// Absolute trajectory error (Sturm et al., *A benchmark for the evaluation of RGB-D SLAM
/// systems*, IROS 2012, eq. 4): statistics of `|ref_i - T est_i|` over the matched
/// positions, with `T` the best SE(2) alignment or the identity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ate {
    /// Root mean square position error, metres.
    pub rmse: f64,
    /// Mean position error, metres.
    pub mean: f64,
    /// Largest position error, metres.
    pub max: f64,
    /// Number of matched positions.
    pub matched: usize,
    /// The alignment applied to the estimate (identity when unaligned).
    pub alignment: Pose2,
}

/// The ATE of `pairs`, after the best SE(2) alignment when `align` is true.
pub fn ate(pairs: &[PosePair], align: bool) -> Result<Ate> {
    if pairs.is_empty() {
        return Err(SimError::Undefined {
            metric: "ATE",
            reason: "no estimated pose matches a reference pose in time".into(),
        });
    }
    let est: Vec<Point2> = pairs.iter().map(|p| p.estimate.pose.position()).collect();
    let reference: Vec<Point2> = pairs.iter().map(|p| p.reference.position).collect();
    let alignment = if align {
        align_se2(&est, &reference)?
    } else {
        Pose2::identity()
    };
    let errors: Vec<f64> = est
        .iter()
        .zip(&reference)
        .map(|(e, r)| (r - alignment.transform_from(e)).norm())
        .collect();
    let n = errors.len() as f64;
    Ok(Ate {
        rmse: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        mean: errors.iter().sum::<f64>() / n,
        max: errors.iter().copied().fold(0.0, f64::max),
        matched: errors.len(),
        alignment,
    })
}

/// Relative pose error over `delta` matched poses (Sturm et al. 2012, eq. 2): for each `i`,
/// `E_i = (Q_i^-1 Q_{i+delta})^-1 (P_i^-1 P_{i+delta})`, reported as the RMS of its
/// translation and of its (wrapped) rotation. Independent of any global alignment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rpe {
    /// RMS translation error per `delta`, metres.
    pub translation_rmse: f64,
    /// RMS rotation error per `delta`, radians.
    pub rotation_rmse: f64,
    /// Number of relative poses compared.
    pub count: usize,
    /// Separation in matched poses.
    pub delta: usize,
}

/// The RPE of `pairs` over `delta`; needs reference headings (ground truth, not GPS).
pub fn rpe(pairs: &[PosePair], delta: usize) -> Result<Rpe> {
    let undefined = |reason: String| SimError::Undefined { metric: "RPE", reason };
    if delta == 0 || pairs.len() <= delta {
        return Err(undefined(format!(
            "needs more than delta = {delta} matched poses, got {}",
            pairs.len()
        )));
    }
    let reference = pairs
        .iter()
        .map(|p| {
            p.reference
                .heading
                .map(|h| Pose2::new(p.reference.position.x, p.reference.position.y, h))
        })
        .collect::<Option<Vec<Pose2>>>()
        .ok_or_else(|| undefined("the reference has no heading".into()))?;
    let (mut t2, mut r2) = (0.0, 0.0);
    let count = pairs.len() - delta;
    for i in 0..count {
        let q = reference[i].between(&reference[i + delta]);
        let p = pairs[i].estimate.pose.between(&pairs[i + delta].estimate.pose);
        let e = q.between(&p);
        t2 += e.translation().norm_squared();
        r2 += e.theta * e.theta;
    }
    Ok(Rpe {
        translation_rmse: (t2 / count as f64).sqrt(),
        rotation_rmse: (r2 / count as f64).sqrt(),
        count,
        delta,
    })
}

/// Map error: estimated landmarks matched to true ones by id, after applying `alignment`
/// (normally the trajectory's ATE alignment, so path and map share one frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkError {
    /// Root mean square position error over the matched landmarks, metres.
    pub rmse: f64,
    /// Estimated landmarks whose id is a true landmark.
    pub matched: usize,
    /// Estimated landmarks with an id that no true landmark has.
    pub unmatched: usize,
}

/// Landmark RMSE, matching by id; errors when no id matches.
pub fn landmark_rmse(
    estimated: &[EstimatedLandmark],
    truth: &[LandmarkPosition],
    alignment: &Pose2,
) -> Result<LandmarkError> {
    let by_id: std::collections::HashMap<_, _> = truth.iter().map(|l| (l.id, l.position)).collect();
    let errors: Vec<f64> = estimated
        .iter()
        .filter_map(|l| {
            by_id
                .get(&l.id)
                .map(|t| (t - alignment.transform_from(&l.position)).norm_squared())
        })
        .collect();
    if errors.is_empty() {
        return Err(SimError::Undefined {
            metric: "landmark RMSE",
            reason: format!(
                "none of the {} estimated landmarks has a true landmark's id",
                estimated.len()
            ),
        });
    }
    Ok(LandmarkError {
        rmse: (errors.iter().sum::<f64>() / errors.len() as f64).sqrt(),
        matched: errors.len(),
        unmatched: estimated.len() - errors.len(),
    })
}

/// Map error when the estimate's landmark ids are the back end's own (unknown
/// association): estimated landmarks (after `alignment`) and true ones are paired one to
/// one by the minimum-cost assignment of the costs `min(d, cutoff)^2`, and a pair at least
/// `cutoff` apart counts as unmatched. This is the assignment of the GOSPA metric
/// (Rahmathullah, Garcia-Fernandez & Svensson, *Generalized optimal sub-pattern assignment
/// metric*, FUSION 2017) with exponent 2; the RMSE is over the matched pairs, and an
/// estimated landmark left unmatched is spurious ([`LandmarkError::unmatched`]).
pub fn landmark_rmse_assigned(
    estimated: &[EstimatedLandmark],
    truth: &[LandmarkPosition],
    alignment: &Pose2,
    cutoff: f64,
) -> Result<LandmarkError> {
    if !(cutoff.is_finite() && cutoff > 0.0) {
        return Err(SimError::invalid("landmark assignment", format!("cutoff {cutoff} m")));
    }
    let positions: Vec<Point2> = estimated
        .iter()
        .map(|l| alignment.transform_from(&l.position))
        .collect();
    let capped = cutoff * cutoff;
    // Rows are the smaller side, as the assignment requires.
    let (rows, cols) = if positions.len() <= truth.len() {
        (positions.len(), truth.len())
    } else {
        (truth.len(), positions.len())
    };
    let distance2 = |r: usize, c: usize| {
        let (e, t) = if positions.len() <= truth.len() { (r, c) } else { (c, r) };
        (positions[e] - truth[t].position).norm_squared()
    };
    let cost: Vec<f64> = (0..rows * cols)
        .map(|i| distance2(i / cols, i % cols).min(capped))
        .collect();
    let errors: Vec<f64> = slam_assoc::min_cost_assignment(&cost, rows, cols)
        .into_iter()
        .enumerate()
        .map(|(r, c)| distance2(r, c))
        .filter(|d2| *d2 < capped)
        .collect();
    if errors.is_empty() {
        return Err(SimError::Undefined {
            metric: "landmark RMSE",
            reason: format!(
                "none of the {} estimated landmarks is within {cutoff} m of a true landmark",
                estimated.len()
            ),
        });
    }
    Ok(LandmarkError {
        rmse: (errors.iter().sum::<f64>() / errors.len() as f64).sqrt(),
        matched: errors.len(),
        unmatched: estimated.len() - errors.len(),
    })
}

/// Normalized squared error `e^T P^-1 e` (Bar-Shalom, Li & Kirubarajan, *Estimation with
/// Applications to Tracking and Navigation*, 2001, section 5.4.2): the NEES when `e` is the
/// estimation error and `P` the estimated covariance, the NIS when `e` is an innovation and
/// `P` its covariance `S`. Errors when `P` is not positive definite.
pub fn normalized_squared_error(error: &DVector<f64>, covariance: &DMatrix<f64>) -> Result<f64> {
    let g = slam_core::Gaussian::new(DVector::zeros(error.len()), covariance.clone())?;
    Ok(g.mahalanobis_squared(error)?)
}

/// The NEES of a pose estimate against a true pose, error `(x, y, theta)` with the angle
/// wrapped.
pub fn pose_nees(estimate: &Pose2, covariance: &Matrix3<f64>, truth: &Pose2) -> Result<f64> {
    let e: Vector3<f64> = truth.vector_difference(estimate);
    normalized_squared_error(
        &DVector::from_column_slice(e.as_slice()),
        &DMatrix::from_column_slice(3, 3, covariance.as_slice()),
    )
}

/// Two-sided acceptance interval of the average of `runs` independent NEES (or NIS) values
/// of dimension `dof`: `runs * average ~ chi^2(runs * dof)`, so the interval is
/// `[chi2inv((1 - confidence) / 2), chi2inv((1 + confidence) / 2)] / runs`
/// (Bar-Shalom et al. 2001, section 5.4.2, eq. 5.4.2-7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChiSquareBounds {
    /// Lower bound of the average.
    pub lower: f64,
    /// Upper bound of the average.
    pub upper: f64,
}

impl ChiSquareBounds {
    /// The bounds for `runs` averaged values of dimension `dof` at `confidence` (0.95).
    pub fn new(dof: usize, runs: usize, confidence: f64) -> Result<Self> {
        if dof == 0 || runs == 0 || !(confidence > 0.0 && confidence < 1.0) {
            return Err(SimError::invalid(
                "chi-square bounds",
                format!("dof = {dof}, runs = {runs}, confidence = {confidence}"),
            ));
        }
        let n = (dof * runs) as f64;
        let chi2 = ChiSquared::new(n).map_err(|e| SimError::invalid("chi-square bounds", e.to_string()))?;
        Ok(Self {
            lower: chi2.inverse_cdf(0.5 * (1.0 - confidence)) / runs as f64,
            upper: chi2.inverse_cdf(0.5 * (1.0 + confidence)) / runs as f64,
        })
    }

    /// Whether `value` lies in `[lower, upper]`.
    pub fn contains(&self, value: f64) -> bool {
        (self.lower..=self.upper).contains(&value)
    }
}

/// A consistency check over Monte Carlo runs: the run-averaged NEES (or NIS) at each time
/// index against its 95% bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Consistency {
    /// Average over runs at each time index.
    pub average: Vec<f64>,
    /// The 95% bounds of each average.
    pub bounds: ChiSquareBounds,
    /// Fraction of time indices whose average is inside the bounds (about 0.95 for a
    /// consistent filter).
    pub fraction_inside: f64,
    /// Mean of `average` over time (about `dof` for a consistent filter).
    pub overall_mean: f64,
}

/// Consistency of `values[run][time]` (every run the same length) of dimension `dof`.
pub fn consistency(values: &[Vec<f64>], dof: usize) -> Result<Consistency> {
    let runs = values.len();
    let len = values.first().map_or(0, Vec::len);
    if runs == 0 || len == 0 || values.iter().any(|v| v.len() != len) {
        return Err(SimError::invalid(
            "consistency input",
            "needs runs of equal, non-zero length",
        ));
    }
    let bounds = ChiSquareBounds::new(dof, runs, 0.95)?;
    let average: Vec<f64> = (0..len)
        .map(|t| values.iter().map(|run| run[t]).sum::<f64>() / runs as f64)
        .collect();
    let inside = average.iter().filter(|a| bounds.contains(**a)).count();
    Ok(Consistency {
        overall_mean: average.iter().sum::<f64>() / len as f64,
        fraction_inside: inside as f64 / len as f64,
        average,
        bounds,
    })
}
/// The median of `values` (the mean of the middle two for an even count), `None` when empty.
/// Monte Carlo summaries use it: a median over seeds is robust to one unlucky run.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}
