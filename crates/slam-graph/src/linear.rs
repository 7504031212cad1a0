//! Linear graph SLAM: the classroom Omega/Xi formulation.
//!
//! When motion and measurements are linear in the unknowns with Gaussian noise, full SLAM
//! is one weighted linear least-squares problem. Each constraint `a^T x = b` with variance
//! `s^2` adds `a a^T / s^2` to the information matrix `Omega` and `a b / s^2` to the
//! information vector `Xi`; the posterior mean solves `Omega mu = Xi` and its covariance is
//! `Omega^-1` (Thrun & Montemerlo, *The GraphSLAM algorithm*, IJRR 25(5/6), 2006, eqs. 4-8;
//! Thrun, Burgard & Fox, *Probabilistic Robotics*, 2005, table 11.2). The system is solved
//! by Cholesky factorization (faer); a variable that no constraint reaches, or a gauge
//! freedom, is reported by name.

use std::collections::BTreeMap;

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, Side};
use nalgebra::{Matrix2, Matrix3};
use slam_core::{
    Control, Estimate, EstimatedLandmark, EstimatedPose, LandmarkId, Log, MeasurementModelKind, MotionModelKind,
    Point2, Pose2,
};
use thiserror::Error;

/// Errors of the linear solvers.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LinearError {
    /// A constraint refers to a variable index that does not exist.
    #[error("constraint {constraint} refers to {variable}, but the problem has only {available} of that kind")]
    UnknownVariable {
        /// Index of the constraint in the input order.
        constraint: usize,
        /// The variable, e.g. `x7` or `L3`.
        variable: String,
        /// How many variables of that kind the problem has.
        available: usize,
    },
    /// A variance is not finite and positive, or a value is not finite.
    #[error("constraint {constraint}: {reason}")]
    BadConstraint {
        /// Index of the constraint.
        constraint: usize,
        /// What is wrong.
        reason: String,
    },
    /// No constraint involves this variable.
    #[error("variable {variable} is not constrained by anything: add a motion or measurement that involves it")]
    Unconstrained {
        /// The variable, e.g. `x3` or `L0.y`.
        variable: String,
    },
    /// Omega is singular although every variable appears somewhere: the problem has a gauge
    /// freedom (nothing fixes the origin) or a disconnected part.
    #[error(
        "information matrix is singular at {variable}: nothing anchors it to the rest (add an absolute constraint on the first pose)"
    )]
    Indeterminate {
        /// The variable at the failing Cholesky pivot.
        variable: String,
    },
    /// The log cannot be expressed as a linear problem.
    #[error("log is not linear: {0}")]
    NotLinear(String),
}

/// A variable of the 1-D problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Var1d {
    /// Robot position at time step `t`.
    Pose(usize),
    /// Position of landmark `k`.
    Landmark(usize),
}

/// One constraint of the 1-D classroom problem, with the variance of its noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Constraint1d {
    /// `var = value`.
    Absolute {
        /// The constrained variable.
        var: Var1d,
        /// Its value.
        value: f64,
        /// Noise variance.
        variance: f64,
    },
    /// `x_to - x_from = delta` (motion).
    Motion {
        /// Earlier pose index.
        from: usize,
        /// Later pose index.
        to: usize,
        /// Displacement.
        delta: f64,
        /// Noise variance.
        variance: f64,
    },
    /// `L_landmark - x_pose = distance` (measurement).
    Measurement {
        /// Pose index.
        pose: usize,
        /// Landmark index.
        landmark: usize,
        /// Measured signed distance from the pose to the landmark.
        distance: f64,
        /// Noise variance.
        variance: f64,
    },
}

/// The solution of a linear problem: the mean and the full covariance `Omega^-1`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSolution {
    /// Posterior mean `mu = Omega^-1 Xi`, in the problem's variable order.
    pub mean: Vec<f64>,
    /// Posterior covariance `Omega^-1` (row-major, `n x n`).
    pub covariance: Vec<f64>,
    /// Number of unknowns `n`.
    pub dim: usize,
}

impl LinearSolution {
    /// Covariance entry `(i, j)`.
    pub fn cov(&self, i: usize, j: usize) -> f64 {
        self.covariance[i * self.dim + j]
    }
}

/// The 1-D classroom problem: `num_poses` positions `x_t`, `num_landmarks` positions `L_k`,
/// unknowns ordered `[x_0 .. x_{T-1}, L_0 .. L_{K-1}]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearGraph1d {
    /// Number of poses.
    pub num_poses: usize,
    /// Number of landmarks.
    pub num_landmarks: usize,
    /// The constraints.
    pub constraints: Vec<Constraint1d>,
}

impl LinearGraph1d {
    /// Build the normal equations `(A^T W A) x = A^T W b`, `W = diag(1 / variance)`, and
    /// solve them by Cholesky.
    pub fn solve(&self) -> Result<LinearSolution, LinearError> {
        let n = self.num_poses + self.num_landmarks;
        let mut system = NormalEquations::new(n);
        for (c, constraint) in self.constraints.iter().enumerate() {
            let index = |var: Var1d| -> Result<usize, LinearError> {
                match var {
                    Var1d::Pose(t) if t < self.num_poses => Ok(t),
                    Var1d::Landmark(k) if k < self.num_landmarks => Ok(self.num_poses + k),
                    Var1d::Pose(t) => Err(LinearError::UnknownVariable {
                        constraint: c,
                        variable: format!("x{t}"),
                        available: self.num_poses,
                    }),
                    Var1d::Landmark(k) => Err(LinearError::UnknownVariable {
                        constraint: c,
                        variable: format!("L{k}"),
                        available: self.num_landmarks,
                    }),
                }
            };
            let (terms, value, variance) = match *constraint {
                Constraint1d::Absolute { var, value, variance } => (vec![(index(var)?, 1.0)], value, variance),
                Constraint1d::Motion {
                    from,
                    to,
                    delta,
                    variance,
                } => (
                    vec![(index(Var1d::Pose(from))?, -1.0), (index(Var1d::Pose(to))?, 1.0)],
                    delta,
                    variance,
                ),
                Constraint1d::Measurement {
                    pose,
                    landmark,
                    distance,
                    variance,
                } => (
                    vec![
                        (index(Var1d::Pose(pose))?, -1.0),
                        (index(Var1d::Landmark(landmark))?, 1.0),
                    ],
                    distance,
                    variance,
                ),
            };
            system.add(c, &terms, value, variance)?;
        }
        system.solve(|i| {
            if i < self.num_poses {
                format!("x{i}")
            } else {
                format!("L{}", i - self.num_poses)
            }
        })
    }
}

/// Dense weighted normal equations `Omega x = Xi`, accumulated one scalar constraint at a time.
#[derive(Debug, Clone)]
struct NormalEquations {
    omega: Mat<f64>,
    xi: Mat<f64>,
}

impl NormalEquations {
    fn new(n: usize) -> Self {
        Self {
            omega: Mat::zeros(n, n),
            xi: Mat::zeros(n, 1),
        }
    }

    /// Add the scalar constraint `sum_k a_k x_{i_k} = value` with noise `variance`.
    fn add(&mut self, constraint: usize, terms: &[(usize, f64)], value: f64, variance: f64) -> Result<(), LinearError> {
        if !(variance.is_finite() && variance > 0.0) {
            return Err(LinearError::BadConstraint {
                constraint,
                reason: format!("variance {variance} must be finite and > 0"),
            });
        }
        if !value.is_finite() {
            return Err(LinearError::BadConstraint {
                constraint,
                reason: format!("value {value} is not finite"),
            });
        }
        let w = 1.0 / variance;
        for &(i, ai) in terms {
            for &(j, aj) in terms {
                self.omega[(i, j)] += w * ai * aj;
            }
            self.xi[(i, 0)] += w * ai * value;
        }
        Ok(())
    }

    /// Solve by Cholesky; `name(i)` names unknown `i` in errors.
    fn solve(self, name: impl Fn(usize) -> String) -> Result<LinearSolution, LinearError> {
        let n = self.omega.nrows();
        if let Some(i) = (0..n).find(|&i| self.omega[(i, i)] == 0.0) {
            return Err(LinearError::Unconstrained { variable: name(i) });
        }
        let llt = self.omega.llt(Side::Lower).map_err(|e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                LinearError::Indeterminate { variable: name(index) }
            }
        })?;
        let mean = llt.solve(&self.xi);
        let cov = llt.inverse();
        Ok(LinearSolution {
            mean: (0..n).map(|i| mean[(i, 0)]).collect(),
            covariance: (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| cov[(i, j)])
                .collect(),
            dim: n,
        })
    }
}

/// The 2-D classroom problem built from a [`Log`] with [`MotionModelKind::WorldTranslation`]
/// motion and [`MeasurementModelKind::WorldOffset`] measurements and known landmark ids.
///
/// Unknowns are interleaved `(x, y)` pairs: poses `0..=P` (the initial pose and one per step
/// that has a control), then landmarks in increasing id order. Weights are the inverse
/// variances of the log's models (`1 / sigma^2` per axis). The initial pose is anchored at
/// `log.initial_pose` with the inverse of the x and y variances of `log.initial_covariance`;
/// when those are zero the classroom convention applies: weight 1 per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct OmegaXi2d {
    /// The solution, in the variable order above.
    pub solution: LinearSolution,
    /// Time of each pose variable.
    pub pose_times: Vec<f64>,
    /// Landmark id of each landmark variable.
    pub landmark_ids: Vec<LandmarkId>,
}

impl OmegaXi2d {
    /// Accumulate Omega and Xi from the log and solve.
    pub fn from_log(log: &Log) -> Result<Self, LinearError> {
        let MotionModelKind::WorldTranslation(motion) = log.motion else {
            return Err(LinearError::NotLinear(format!(
                "motion model is {}, Omega/Xi needs world_translation",
                slam_core::MotionModel::name(&log.motion)
            )));
        };
        let MeasurementModelKind::WorldOffset(sensor) = log.measurement else {
            return Err(LinearError::NotLinear(format!(
                "measurement model is {}, Omega/Xi needs world_offset",
                slam_core::MeasurementModel::name(&log.measurement)
            )));
        };
        let mut landmark_index = BTreeMap::new();
        let mut pose_times = vec![log.start_time];
        for (s, step) in log.steps.iter().enumerate() {
            if step.control.is_some() {
                pose_times.push(step.time);
            }
            for (k, obs) in step.observations.iter().enumerate() {
                let id = obs.id.ok_or_else(|| {
                    LinearError::NotLinear(format!(
                        "step {s} observation {k} has no landmark id (Omega/Xi needs known association)"
                    ))
                })?;
                landmark_index.insert(id, 0usize);
            }
        }
        let landmark_ids: Vec<LandmarkId> = landmark_index.keys().copied().collect();
        for (i, id) in landmark_ids.iter().enumerate() {
            landmark_index.insert(*id, i);
        }
        let num_poses = pose_times.len();
        let mut system = NormalEquations::new(2 * (num_poses + landmark_ids.len()));
        let mut constraint = 0;
        let prior_var = |v: f64| if v > 0.0 { v } else { 1.0 };
        let p0 = log.initial_pose;
        for (axis, value) in [p0.x, p0.y].into_iter().enumerate() {
            let var = prior_var(log.initial_covariance[(axis, axis)]);
            system.add(constraint, &[(axis, 1.0)], value, var)?;
            constraint += 1;
        }
        let motion_var = [motion.sigma_x.powi(2), motion.sigma_y.powi(2)];
        let sensor_var = [sensor.sigma_x.powi(2), sensor.sigma_y.powi(2)];
        let mut pose = 0usize;
        for step in &log.steps {
            match step.control {
                Some(Control::Translation { dx, dy }) => {
                    for (axis, delta) in [dx, dy].into_iter().enumerate() {
                        let (a, b) = (2 * pose + axis, 2 * (pose + 1) + axis);
                        system.add(constraint, &[(a, -1.0), (b, 1.0)], delta, motion_var[axis])?;
                        constraint += 1;
                    }
                    pose += 1;
                }
                Some(other) => {
                    return Err(LinearError::NotLinear(format!(
                        "control of kind {} in a world_translation log",
                        other.kind_name()
                    )));
                }
                None => {}
            }
            for obs in &step.observations {
                let l = obs
                    .id
                    .and_then(|id| landmark_index.get(&id))
                    .copied()
                    .unwrap_or_default();
                for (axis, &var) in sensor_var.iter().enumerate() {
                    let (a, b) = (2 * pose + axis, 2 * (num_poses + l) + axis);
                    system.add(constraint, &[(a, -1.0), (b, 1.0)], obs.z[axis], var)?;
                    constraint += 1;
                }
            }
        }
        let solution = system.solve(|i| {
            let (var, axis) = (i / 2, if i % 2 == 0 { "x" } else { "y" });
            if var < num_poses {
                format!("pose {var}.{axis}")
            } else {
                format!("landmark {}.{axis}", landmark_ids[var - num_poses])
            }
        })?;
        Ok(Self {
            solution,
            pose_times,
            landmark_ids,
        })
    }

    /// Mean and 2x2 covariance of unknown pair `v` (pose `v`, or landmark `v - poses`).
    fn pair(&self, v: usize) -> (Point2, Matrix2<f64>) {
        let s = &self.solution;
        let (i, j) = (2 * v, 2 * v + 1);
        (
            Point2::new(s.mean[i], s.mean[j]),
            Matrix2::new(s.cov(i, i), s.cov(i, j), s.cov(j, i), s.cov(j, j)),
        )
    }

    /// The solution as an [`Estimate`]: every pose (heading unchanged from the start, with
    /// zero heading variance, since translation motion never turns) and every landmark,
    /// with their marginal covariances.
    pub fn estimate(&self, initial_heading: f64) -> Estimate {
        let poses = self
            .pose_times
            .iter()
            .enumerate()
            .map(|(v, &time)| {
                let (p, c) = self.pair(v);
                let mut cov = Matrix3::zeros();
                cov.fixed_view_mut::<2, 2>(0, 0).copy_from(&c);
                EstimatedPose {
                    time,
                    pose: Pose2::new(p.x, p.y, initial_heading),
                    covariance: Some(cov),
                }
            })
            .collect();
        let landmarks = self
            .landmark_ids
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let (position, c) = self.pair(self.pose_times.len() + k);
                EstimatedLandmark {
                    id,
                    position,
                    covariance: Some(c),
                }
            })
            .collect();
        Estimate {
            backend: "omega-xi".into(),
            poses,
            landmarks,
        }
    }
}

#[cfg(test)]
mod tests;
