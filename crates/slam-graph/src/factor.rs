//! Factors: measurements that constrain any number of variables, each with an error
//! function, analytic Jacobians, an information matrix and an optional robust kernel.
//!
//! A factor's Jacobians are taken with respect to the tangent step of each of its
//! variables at zero (`d e(x_k (+) delta) / d delta`, see [`crate::variable`]), one block
//! per variable, `dim x Variable::DIM`, with no padding. The built-in measurements are the
//! variants of [`Measurement`], one file each in `factors/`, dispatched by `match`. A
//! user's own factor implements [`FactorModel`] and goes in [`Measurement::Custom`]
//! (see `examples/custom_factor.rs`); noise, robust kernels and every solver apply to it
//! as to the built-ins.

use std::fmt;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Dim, Matrix, RawStorage};
use serde::{Deserialize, Serialize};
use slam_core::{Point2, Point3, Pose2, Pose3};

use crate::error::{GraphError, Result};
use crate::factors;
use crate::key::{Key, Point3Key, PointKey, Pose3Key, PoseKey, Var, VarAccess};
use crate::noise::Information;
use crate::robust::RobustKernel;
use crate::values::Values;

/// The values of a factor's variables, in [`Factor::keys`] order.
#[derive(Debug, Clone, Copy)]
pub struct Vars<'a> {
    state: &'a [Var],
    slots: &'a [usize],
}

impl<'a> Vars<'a> {
    /// Variable `k` of the factor is `state[slots[k]]`.
    pub(crate) fn new(state: &'a [Var], slots: &'a [usize]) -> Self {
        Self { state, slots }
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// True when the factor has no variables.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Variable `k` as a [`Var`].
    pub fn var(&self, k: usize) -> Result<&'a Var> {
        self.slots
            .get(k)
            .and_then(|&s| self.state.get(s))
            .ok_or_else(|| GraphError::InvalidParameter {
                name: "vars".into(),
                reason: format!("the factor has {} variable(s), not {}", self.slots.len(), k + 1),
            })
    }

    /// Variable `k` as its type, e.g. `vars.get::<Pose2>(0)?`.
    pub fn get<V: VarAccess>(&self, k: usize) -> Result<&'a V> {
        self.var(k)?.get::<V>()
    }
}

/// Where a factor writes its (unwhitened) error and Jacobians: `dim` error entries and,
/// when asked for, one `dim x d_k` block per variable (column-major).
#[derive(Debug)]
pub struct Linearization<'a> {
    error: &'a mut [f64],
    jacobians: Option<&'a mut [f64]>,
    dims: &'a [usize],
}

fn shape_error(what: String) -> GraphError {
    GraphError::InvalidParameter {
        name: "factor output".into(),
        reason: what,
    }
}

impl<'a> Linearization<'a> {
    /// Output slots: `error` of the residual dimension, `jacobians` of `error.len() *
    /// sum(dims)` entries (or none, when only the error is wanted).
    pub(crate) fn new(error: &'a mut [f64], jacobians: Option<&'a mut [f64]>, dims: &'a [usize]) -> Self {
        Self { error, jacobians, dims }
    }

    /// True when the caller wants Jacobians (not only the error).
    pub fn wants_jacobians(&self) -> bool {
        self.jacobians.is_some()
    }

    /// The error vector, to write in place.
    pub fn error_mut(&mut self) -> &mut [f64] {
        self.error
    }

    /// Write the error `e` (a column of the residual dimension).
    #[inline]
    pub fn set_error<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(&mut self, e: &Matrix<f64, R, C, S>) -> Result<()> {
        if e.len() != self.error.len() {
            return Err(shape_error(format!(
                "error of {} entries for a factor of dimension {}",
                e.len(),
                self.error.len()
            )));
        }
        copy_column_major(e, self.error);
        Ok(())
    }

    /// Write `d e / d delta_k`, the Jacobian with respect to variable `k`'s tangent step
    /// (`dim x d_k`). Ignored when Jacobians are not wanted.
    #[inline]
    pub fn set_jacobian<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
        &mut self,
        k: usize,
        j: &Matrix<f64, R, C, S>,
    ) -> Result<()> {
        let m = self.error.len();
        let Some(out) = self.jacobians.as_deref_mut() else {
            return Ok(());
        };
        let Some(&d) = self.dims.get(k) else {
            return Err(shape_error(format!(
                "Jacobian {k} of a factor with {} variable(s)",
                self.dims.len()
            )));
        };
        if j.nrows() != m || j.ncols() != d {
            return Err(shape_error(format!(
                "Jacobian {k} is {}x{}, needs {m}x{d}",
                j.nrows(),
                j.ncols()
            )));
        }
        let start = m * self.dims.iter().take(k).sum::<usize>();
        let Some(block) = out.get_mut(start..start + m * d) else {
            return Err(shape_error(format!("Jacobian {k} does not fit the output")));
        };
        copy_column_major(j, block);
        Ok(())
    }
}

/// `out = vec(a)`, column by column (`out.len() == a.len()`): indexed, because nalgebra's
/// generic element iterator costs several times the copy for small fixed-size matrices.
#[inline(always)]
fn copy_column_major<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(a: &Matrix<f64, R, C, S>, out: &mut [f64]) {
    let rows = a.nrows();
    for (c, column) in out.chunks_exact_mut(rows).enumerate().take(a.ncols()) {
        for (r, o) in column.iter_mut().enumerate() {
            *o = a[(r, c)];
        }
    }
}

/// A user's own factor: its variables, its error dimension, and its error with the
/// Jacobians of the error with respect to each variable's tangent step (`x_k (+) delta`,
/// [`crate::Variable::retract`]). Noise and robust kernels are added by [`Factor`]; the
/// error here is unwhitened. [`crate::conformance::check_factor`] checks the Jacobians
/// against central differences.
pub trait FactorModel: fmt::Debug + Send + Sync {
    /// The variables, in the order `linearize` receives them.
    fn keys(&self) -> Vec<Key>;
    /// The dimension of the error.
    fn dim(&self) -> usize;
    /// Write the error, and the Jacobians when [`Linearization::wants_jacobians`].
    fn linearize(&self, vars: &Vars<'_>, out: &mut Linearization<'_>) -> Result<()>;
}

/// A shared user factor (compared by identity; not serializable).
#[derive(Debug, Clone)]
pub struct CustomFactor(pub Arc<dyn FactorModel>);

impl PartialEq for CustomFactor {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// What a factor measures, with the variables it involves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Measurement {
    /// A prior on an SE(2) pose: `e = (x - x_p, y - y_p, wrap(theta - theta_p))`.
    PosePrior {
        /// The pose.
        pose: PoseKey,
        /// Its prior mean.
        prior: Pose2,
    },
    /// An SE(2) relative pose (odometry or loop closure), g2o `EDGE_SE2`:
    /// `E = Z^-1 (X_i^-1 X_j)`, `e = (E.x, E.y, wrap(E.theta))`.
    Between {
        /// Pose `i`.
        from: PoseKey,
        /// Pose `j`.
        to: PoseKey,
        /// `Z`, pose `j` measured in the frame of pose `i`.
        measured: Pose2,
    },
    /// A landmark position in the robot frame, g2o `EDGE_SE2_XY`: `e = R_i^T (l - t_i) - z`.
    PosePoint {
        /// The observing pose.
        pose: PoseKey,
        /// The landmark.
        point: PointKey,
        /// `z`, the landmark in the robot frame.
        measured: Point2,
    },
    /// Range and bearing of a landmark from a sensor mounted at `sensor` in the robot frame:
    /// with `S = X * sensor` and `d = R_S^T (l - t_S)`,
    /// `e = (|d| - range, wrap(atan2(d_y, d_x) - bearing))`.
    RangeBearing {
        /// The observing pose.
        pose: PoseKey,
        /// The landmark.
        point: PointKey,
        /// Measured range (m).
        range: f64,
        /// Measured bearing (rad).
        bearing: f64,
        /// Pose of the sensor in the robot frame (identity for a sensor at the origin).
        #[serde(default)]
        sensor: Pose2,
    },
    /// A prior on an SE(3) pose, g2o `EDGE_SE3_PRIOR`: `E = Z^-1 X`, `e = (t(E), q(E).xyz)`
    /// with the quaternion's `w >= 0`.
    Pose3Prior {
        /// The pose.
        pose: Pose3Key,
        /// Its prior mean `Z`.
        prior: Pose3,
    },
    /// An SE(3) relative pose, g2o `EDGE_SE3:QUAT`: `E = Z^-1 (X_i^-1 X_j)`,
    /// `e = (t(E), q(E).xyz)` with `w >= 0` (the rotation part is about half the angle).
    Between3 {
        /// Pose `i`.
        from: Pose3Key,
        /// Pose `j`.
        to: Pose3Key,
        /// `Z`, pose `j` measured in the frame of pose `i`.
        measured: Pose3,
    },
    /// A 3-D point in the frame of a sensor at `sensor` on the pose, g2o
    /// `EDGE_SE3_TRACKXYZ`: `e = (X S)^-1 l - z`.
    Pose3Point {
        /// The observing pose.
        pose: Pose3Key,
        /// The point.
        point: Point3Key,
        /// `z`, the point in the sensor frame.
        measured: Point3,
        /// Pose of the sensor in the body frame.
        #[serde(default = "Pose3::identity")]
        sensor: Pose3,
    },
    /// Range, bearing (azimuth) and elevation of a 3-D point from a sensor at `sensor` on
    /// the pose: with `d = (X S)^-1 l`, `e = (|d| - range, wrap(atan2(d_y, d_x) - bearing),
    /// wrap(atan2(d_z, |d_xy|) - elevation))`.
    RangeBearingElevation {
        /// The observing pose.
        pose: Pose3Key,
        /// The point.
        point: Point3Key,
        /// Measured range (m).
        range: f64,
        /// Measured azimuth (rad).
        bearing: f64,
        /// Measured elevation (rad).
        elevation: f64,
        /// Pose of the sensor in the body frame.
        #[serde(default = "Pose3::identity")]
        sensor: Pose3,
    },
    /// A user's factor ([`FactorModel`]).
    #[serde(skip)]
    Custom(CustomFactor),
}

impl Measurement {
    /// The variables, in the order the error function takes them.
    pub fn keys(&self) -> Vec<Key> {
        match self {
            Measurement::PosePrior { pose, .. } => vec![Key::Pose(*pose)],
            Measurement::Between { from, to, .. } => vec![Key::Pose(*from), Key::Pose(*to)],
            Measurement::PosePoint { pose, point, .. } | Measurement::RangeBearing { pose, point, .. } => {
                vec![Key::Pose(*pose), Key::Point(*point)]
            }
            Measurement::Pose3Prior { pose, .. } => vec![Key::Pose3(*pose)],
            Measurement::Between3 { from, to, .. } => vec![Key::Pose3(*from), Key::Pose3(*to)],
            Measurement::Pose3Point { pose, point, .. } | Measurement::RangeBearingElevation { pose, point, .. } => {
                vec![Key::Pose3(*pose), Key::Point3(*point)]
            }
            Measurement::Custom(c) => c.0.keys(),
        }
    }

    /// The error dimension.
    pub fn dim(&self) -> usize {
        match self {
            Measurement::PosePrior { .. } | Measurement::Between { .. } => 3,
            Measurement::PosePoint { .. } | Measurement::RangeBearing { .. } => 2,
            Measurement::Pose3Prior { .. } | Measurement::Between3 { .. } => 6,
            Measurement::Pose3Point { .. } | Measurement::RangeBearingElevation { .. } => 3,
            Measurement::Custom(c) => c.0.dim(),
        }
    }

    /// The numbers that must be finite.
    fn numbers(&self) -> Vec<f64> {
        let pose3 = |p: &Pose3| {
            let q = p.rotation.coords;
            [p.translation.x, p.translation.y, p.translation.z, q.x, q.y, q.z, q.w]
        };
        match self {
            Measurement::PosePrior { prior: p, .. } | Measurement::Between { measured: p, .. } => {
                vec![p.x, p.y, p.theta]
            }
            Measurement::PosePoint { measured, .. } => vec![measured.x, measured.y],
            Measurement::RangeBearing {
                range, bearing, sensor, ..
            } => vec![*range, *bearing, sensor.x, sensor.y, sensor.theta],
            Measurement::Pose3Prior { prior: p, .. } | Measurement::Between3 { measured: p, .. } => pose3(p).to_vec(),
            Measurement::Pose3Point { measured, sensor, .. } => {
                let mut v = measured.coords.as_slice().to_vec();
                v.extend(pose3(sensor));
                v
            }
            Measurement::RangeBearingElevation {
                range,
                bearing,
                elevation,
                sensor,
                ..
            } => {
                let mut v = vec![*range, *bearing, *elevation];
                v.extend(pose3(sensor));
                v
            }
            Measurement::Custom(_) => Vec::new(),
        }
    }

    /// Error and Jacobians at `vars` (static dispatch over the built-ins).
    pub fn linearize(&self, vars: &Vars<'_>, out: &mut Linearization<'_>) -> Result<()> {
        match self {
            Measurement::PosePrior { prior, .. } => factors::prior2::linearize(prior, vars, out),
            Measurement::Between { measured, .. } => factors::between2::linearize(measured, vars, out),
            Measurement::PosePoint { measured, .. } => factors::pose_point2::linearize(measured, vars, out),
            Measurement::RangeBearing {
                range, bearing, sensor, ..
            } => factors::range_bearing::linearize(*range, *bearing, sensor, vars, out),
            Measurement::Pose3Prior { prior, .. } => factors::prior3::linearize(prior, vars, out),
            Measurement::Between3 { measured, .. } => factors::between3::linearize(measured, vars, out),
            Measurement::Pose3Point { measured, sensor, .. } => {
                factors::pose_point3::linearize(measured, sensor, vars, out)
            }
            Measurement::RangeBearingElevation {
                range,
                bearing,
                elevation,
                sensor,
                ..
            } => factors::range_bearing_elevation::linearize([*range, *bearing, *elevation], sensor, vars, out),
            Measurement::Custom(c) => c.0.linearize(vars, out),
        }
    }
}

/// A factor: a measurement, its information and an optional robust kernel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Factor {
    measurement: Measurement,
    keys: Vec<Key>,
    information: Information,
    robust: Option<RobustKernel>,
}

impl Factor {
    /// A factor from a measurement and an information matrix of its error dimension.
    /// Non-finite measurement numbers, a wrong information size, and a variable named
    /// twice are errors.
    pub fn new(measurement: Measurement, information: Information) -> Result<Self> {
        let dim = measurement.dim();
        let what = || format!("{measurement:?}");
        if information.dim() != dim {
            return Err(GraphError::InvalidParameter {
                name: "information".into(),
                reason: format!(
                    "{}: needs a {dim}x{dim} information, got {1}x{1}",
                    what(),
                    information.dim()
                ),
            });
        }
        if let Some(&value) = measurement.numbers().iter().find(|v| !v.is_finite()) {
            return Err(GraphError::NonFinite { what: what(), value });
        }
        let keys = measurement.keys();
        if let Some((i, k)) = keys.iter().enumerate().find(|(i, k)| keys[..*i].contains(k)) {
            return Err(GraphError::InvalidParameter {
                name: "keys".into(),
                reason: format!("{}: variable {k} is named twice (position {i})", what()),
            });
        }
        Ok(Self {
            measurement,
            keys,
            information,
            robust: None,
        })
    }

    /// A user's factor ([`FactorModel`]) with its information.
    pub fn custom(model: Arc<dyn FactorModel>, information: Information) -> Result<Self> {
        Self::new(Measurement::Custom(CustomFactor(model)), information)
    }

    /// Prior on an SE(2) pose.
    pub fn pose_prior(pose: PoseKey, prior: Pose2, information: Information) -> Result<Self> {
        Self::new(Measurement::PosePrior { pose, prior }, information)
    }

    /// SE(2) between factor.
    pub fn between(from: PoseKey, to: PoseKey, measured: Pose2, information: Information) -> Result<Self> {
        Self::new(Measurement::Between { from, to, measured }, information)
    }

    /// Landmark position in the robot frame.
    pub fn pose_point(pose: PoseKey, point: PointKey, measured: Point2, information: Information) -> Result<Self> {
        Self::new(Measurement::PosePoint { pose, point, measured }, information)
    }

    /// Landmark range and bearing from a sensor at the robot origin.
    pub fn range_bearing(
        pose: PoseKey,
        point: PointKey,
        range: f64,
        bearing: f64,
        information: Information,
    ) -> Result<Self> {
        Self::range_bearing_from(pose, point, range, bearing, Pose2::identity(), information)
    }

    /// Landmark range and bearing from a sensor mounted at `sensor` in the robot frame
    /// (e.g. the Victoria Park laser, 3.78 m ahead of and 0.5 m beside the rear axle).
    pub fn range_bearing_from(
        pose: PoseKey,
        point: PointKey,
        range: f64,
        bearing: f64,
        sensor: Pose2,
        information: Information,
    ) -> Result<Self> {
        Self::new(
            Measurement::RangeBearing {
                pose,
                point,
                range,
                bearing,
                sensor,
            },
            information,
        )
    }

    /// Prior on an SE(3) pose.
    pub fn pose3_prior(pose: Pose3Key, prior: Pose3, information: Information) -> Result<Self> {
        Self::new(Measurement::Pose3Prior { pose, prior }, information)
    }

    /// SE(3) between factor.
    pub fn between3(from: Pose3Key, to: Pose3Key, measured: Pose3, information: Information) -> Result<Self> {
        Self::new(Measurement::Between3 { from, to, measured }, information)
    }

    /// A 3-D point measured in the frame of a sensor at `sensor` on the pose.
    pub fn pose3_point(
        pose: Pose3Key,
        point: Point3Key,
        measured: Point3,
        sensor: Pose3,
        information: Information,
    ) -> Result<Self> {
        Self::new(
            Measurement::Pose3Point {
                pose,
                point,
                measured,
                sensor,
            },
            information,
        )
    }

    /// Range, azimuth and elevation of a 3-D point from a sensor at `sensor` on the pose.
    pub fn range_bearing_elevation(
        pose: Pose3Key,
        point: Point3Key,
        [range, bearing, elevation]: [f64; 3],
        sensor: Pose3,
        information: Information,
    ) -> Result<Self> {
        Self::new(
            Measurement::RangeBearingElevation {
                pose,
                point,
                range,
                bearing,
                elevation,
                sensor,
            },
            information,
        )
    }

    /// The same factor with a robust kernel (or none).
    pub fn with_robust(mut self, kernel: Option<RobustKernel>) -> Self {
        self.robust = kernel;
        self
    }

    /// Attach a robust kernel (or remove it) in place.
    pub fn set_robust(&mut self, kernel: Option<RobustKernel>) {
        self.robust = kernel;
    }

    /// The measurement.
    pub fn measurement(&self) -> &Measurement {
        &self.measurement
    }

    /// The information.
    pub fn information(&self) -> &Information {
        &self.information
    }

    /// The robust kernel, if any.
    pub fn robust(&self) -> Option<RobustKernel> {
        self.robust
    }

    /// Error dimension.
    pub fn dim(&self) -> usize {
        self.information.dim()
    }

    /// The variables, in the order the error function takes them.
    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    /// The unwhitened error at `values` and, when `jacobians` is true, one Jacobian block
    /// per variable (`dim x d_k`, with respect to its tangent step); every variable must
    /// have a value.
    pub fn linearize(&self, values: &Values, jacobians: bool) -> Result<(DVector<f64>, Vec<DMatrix<f64>>)> {
        let state = self
            .keys
            .iter()
            .map(|k| values.var(*k).ok_or(GraphError::MissingValue { key: *k }))
            .collect::<Result<Vec<_>>>()?;
        let slots: Vec<usize> = (0..state.len()).collect();
        let dims: Vec<usize> = self.keys.iter().map(Key::dim).collect();
        let m = self.dim();
        let mut e = DVector::zeros(m);
        let mut j = vec![0.0; if jacobians { m * dims.iter().sum::<usize>() } else { 0 }];
        self.measurement.linearize(
            &Vars::new(&state, &slots),
            &mut Linearization::new(e.as_mut_slice(), jacobians.then_some(j.as_mut_slice()), &dims),
        )?;
        let mut blocks = Vec::new();
        if jacobians {
            let mut start = 0;
            for &d in &dims {
                blocks.push(DMatrix::from_column_slice(m, d, &j[start..start + m * d]));
                start += m * d;
            }
        }
        Ok((e, blocks))
    }

    /// The unwhitened error at `values` (every variable must have a value).
    pub fn error(&self, values: &Values) -> Result<DVector<f64>> {
        Ok(self.linearize(values, false)?.0)
    }

    /// `e^T Omega e` at `values` (no robust kernel).
    pub fn chi2(&self, values: &Values) -> Result<f64> {
        Ok(self.information.chi2(self.error(values)?.as_slice()))
    }
}
