//! Pose and landmark graphs from Python: read g2o / TORO / iSAM files, build a graph factor
//! by factor, optimize it (Levenberg-Marquardt or Gauss-Newton, with the file's, odometry or
//! chordal start, robust kernels), marginal covariances, and g2o / TUM output. The calls are
//! those of `slam optimize` (`slam::graph`).

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;
use slam::graph::io::{self, Format, g2o};
use slam::graph::{
    Factor, GaussNewton, GncParams, GraduatedNonConvexity, Information, InformationRepair, Key, LevenbergMarquardt,
    Optimizer, OptimizerParams, Point3Key, PointKey, Pose3Key, PoseKey, RobustKernel, Robustify, Surrogate,
};

use crate::arrays::{
    array1, array2, from_point2, from_point3, from_pose2, from_pose3, matrix, pose2, pose3, square, vector,
};
use crate::error;

/// The unknowns of a graph and their values: 2-D and 3-D poses and points, each kind
/// numbered by its own integer ids (g2o's vertex ids).
#[pyclass(module = "slam")]
#[derive(Clone)]
pub struct Values {
    pub(crate) inner: slam::graph::Values,
}

#[pymethods]
impl Values {
    /// No values.
    #[new]
    fn new() -> Self {
        Self {
            inner: slam::graph::Values::new(),
        }
    }

    /// How many variables have a value.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Values({} 2-D poses, {} 2-D points, {} 3-D poses, {} 3-D points)",
            self.inner.num_poses(),
            self.inner.num_points(),
            self.inner.num_poses3(),
            self.inner.points3().count()
        )
    }

    /// Set 2-D pose `id` to `[x, y, theta]`.
    fn insert_pose2(&mut self, id: u64, pose: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let v = vector("pose", &pose, &[3])?;
        self.inner.insert(PoseKey(id), pose2(&v));
        Ok(())
    }

    /// Set 3-D pose `id` to `[x, y, z, qx, qy, qz, qw]`.
    fn insert_pose3(&mut self, id: u64, pose: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let v = vector("pose", &pose, &[7])?;
        self.inner.insert(Pose3Key(id), pose3("pose", &v)?);
        Ok(())
    }

    /// Set 2-D point `id` to `[x, y]`.
    fn insert_point2(&mut self, id: u64, point: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let v = vector("point", &point, &[2])?;
        self.inner.insert(PointKey(id), slam::core::Point2::new(v[0], v[1]));
        Ok(())
    }

    /// Set 3-D point `id` to `[x, y, z]`.
    fn insert_point3(&mut self, id: u64, point: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let v = vector("point", &point, &[3])?;
        self.inner
            .insert(Point3Key(id), slam::core::Point3::new(v[0], v[1], v[2]));
        Ok(())
    }

    /// 2-D pose `id` as `[x, y, theta]`.
    fn pose2<'py>(&self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self.inner.get(PoseKey(id)).ok_or_else(|| missing(PoseKey(id).into()))?;
        Ok(array1(py, &from_pose2(&p)))
    }

    /// 3-D pose `id` as `[x, y, z, qx, qy, qz, qw]`.
    fn pose3<'py>(&self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self
            .inner
            .get(Pose3Key(id))
            .ok_or_else(|| missing(Pose3Key(id).into()))?;
        Ok(array1(py, &from_pose3(&p)))
    }

    /// 2-D point `id` as `[x, y]`.
    fn point2<'py>(&self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self
            .inner
            .get(PointKey(id))
            .ok_or_else(|| missing(PointKey(id).into()))?;
        Ok(array1(py, &from_point2(&p)))
    }

    /// Every 2-D pose, in id order: `(ids, poses)` with `poses` of shape `(n, 3)`.
    fn poses2<'py>(&self, py: Python<'py>) -> PyResult<(Vec<u64>, Bound<'py, PyArray2<f64>>)> {
        id_rows(py, self.inner.poses().map(|(k, p)| (k.0, from_pose2(&p))))
    }

    /// Every 3-D pose, in id order: `(ids, poses)` with `poses` of shape `(n, 7)`.
    fn poses3<'py>(&self, py: Python<'py>) -> PyResult<(Vec<u64>, Bound<'py, PyArray2<f64>>)> {
        id_rows(py, self.inner.poses3().map(|(k, p)| (k.0, from_pose3(&p))))
    }

    /// Every 2-D point, in id order: `(ids, points)` with `points` of shape `(n, 2)`.
    fn points2<'py>(&self, py: Python<'py>) -> PyResult<(Vec<u64>, Bound<'py, PyArray2<f64>>)> {
        id_rows(py, self.inner.points().map(|(k, p)| (k.0, from_point2(&p))))
    }

    /// Every 3-D point, in id order: `(ids, points)` with `points` of shape `(n, 3)`.
    fn points3<'py>(&self, py: Python<'py>) -> PyResult<(Vec<u64>, Bound<'py, PyArray2<f64>>)> {
        id_rows(py, self.inner.points3().map(|(k, p)| (k.0, from_point3(&p))))
    }
}

/// `(ids, rows)`: the ids in order and the rows stacked as an `(n, W)` array.
fn id_rows<'py, const W: usize>(
    py: Python<'py>,
    items: impl Iterator<Item = (u64, [f64; W])>,
) -> PyResult<(Vec<u64>, Bound<'py, PyArray2<f64>>)> {
    let (ids, rows): (Vec<u64>, Vec<[f64; W]>) = items.unzip();
    Ok((ids, array2(py, W, rows.concat())?))
}

fn missing(key: Key) -> PyErr {
    error(format!("variable {key} has no value"))
}

/// A factor graph: the measurements between the unknowns, each with its information matrix
/// (and, optionally, a robust kernel).
#[pyclass(module = "slam")]
#[derive(Clone)]
pub struct Graph {
    pub(crate) inner: slam::graph::Graph,
}

/// The information matrix of a factor, checked symmetric positive definite.
fn information(a: &PyArrayLike2<'_, f64, AllowTypeChange>, n: usize, what: &str) -> PyResult<Information> {
    let m = square("information", a, n)?;
    if (&m - m.transpose()).abs().max() > 1e-9 * m.abs().max().max(1.0) {
        return Err(error(format!("{what}: information matrix is not symmetric")));
    }
    Information::from_upper_matrix(&m, what).map_err(error)
}

#[pymethods]
impl Graph {
    /// No factors.
    #[new]
    fn new() -> Self {
        Self {
            inner: slam::graph::Graph::new(),
        }
    }

    /// How many factors.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!("Graph({} factors)", self.inner.len())
    }

    /// A relative-pose measurement from pose `i` to pose `j`: `[dx, dy, dtheta]` with a 3x3
    /// information (2-D), or `[x, y, z, qx, qy, qz, qw]` with a 6x6 one (3-D); the pose of
    /// `j` in the frame of `i`, as g2o's `EDGE_SE2` / `EDGE_SE3:QUAT`.
    fn add_between(
        &mut self,
        i: u64,
        j: u64,
        measurement: PyArrayLike1<'_, f64, AllowTypeChange>,
        information_matrix: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let v = vector("measurement", &measurement, &[3, 7])?;
        let factor = if v.len() == 3 {
            let info = information(&information_matrix, 3, "between factor")?;
            Factor::between(PoseKey(i), PoseKey(j), pose2(&v), info)
        } else {
            let info = information(&information_matrix, 6, "between factor")?;
            Factor::between3(Pose3Key(i), Pose3Key(j), pose3("measurement", &v)?, info)
        };
        self.inner.add_factor(factor.map_err(error)?);
        Ok(())
    }

    /// A prior on pose `i`: `[x, y, theta]` with a 3x3 information, or
    /// `[x, y, z, qx, qy, qz, qw]` with a 6x6 one.
    fn add_prior(
        &mut self,
        i: u64,
        pose: PyArrayLike1<'_, f64, AllowTypeChange>,
        information_matrix: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let v = vector("pose", &pose, &[3, 7])?;
        let factor = if v.len() == 3 {
            Factor::pose_prior(PoseKey(i), pose2(&v), information(&information_matrix, 3, "prior")?)
        } else {
            Factor::pose3_prior(
                Pose3Key(i),
                pose3("pose", &v)?,
                information(&information_matrix, 6, "prior")?,
            )
        };
        self.inner.add_factor(factor.map_err(error)?);
        Ok(())
    }

    /// A landmark seen from pose `i` at `measured` in the pose's frame: `[x, y]` (2-D point
    /// `j`, 2x2 information, g2o's `EDGE_SE2_XY`) or `[x, y, z]` (3-D point `j`, 3x3).
    fn add_pose_point(
        &mut self,
        i: u64,
        j: u64,
        measured: PyArrayLike1<'_, f64, AllowTypeChange>,
        information_matrix: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let v = vector("measured", &measured, &[2, 3])?;
        let factor = if v.len() == 2 {
            Factor::pose_point(
                PoseKey(i),
                PointKey(j),
                slam::core::Point2::new(v[0], v[1]),
                information(&information_matrix, 2, "pose-point factor")?,
            )
        } else {
            Factor::pose3_point(
                Pose3Key(i),
                Point3Key(j),
                slam::core::Point3::new(v[0], v[1], v[2]),
                slam::core::Pose3::identity(),
                information(&information_matrix, 3, "pose-point factor")?,
            )
        };
        self.inner.add_factor(factor.map_err(error)?);
        Ok(())
    }

    /// A range (m) and bearing (rad) of 2-D point `j` from pose `i`, with a 2x2 information
    /// in `[range, bearing]`.
    fn add_range_bearing(
        &mut self,
        i: u64,
        j: u64,
        range: f64,
        bearing: f64,
        information_matrix: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let info = information(&information_matrix, 2, "range-bearing factor")?;
        let factor = Factor::range_bearing(PoseKey(i), PointKey(j), range, bearing, info).map_err(error)?;
        self.inner.add_factor(factor);
        Ok(())
    }

    /// The weighted squared error `sum e^T Omega e` at `values` (g2o's chi2).
    fn chi2(&self, py: Python<'_>, values: &Values) -> PyResult<f64> {
        let (graph, values) = (&self.inner, &values.inner);
        py.detach(|| graph.chi2(values)).map_err(error)
    }
}

/// Read a graph file: g2o (2-D and 3-D), TORO or iSAM, detected from its records unless
/// `format` names it. `repair="nearest-spd"` replaces information matrices that are not
/// positive definite by the nearest ones (else they are refused with their line). Returns
/// `(graph, values)`, the values being the file's vertices.
#[pyfunction]
#[pyo3(signature = (path, format = None, repair = "refuse"))]
fn read_graph(
    py: Python<'_>,
    path: std::path::PathBuf,
    format: Option<&str>,
    repair: &str,
) -> PyResult<(Graph, Values)> {
    let format = format.map(|f| f.parse::<Format>()).transpose().map_err(error)?;
    let repair = match repair {
        "refuse" => InformationRepair::Refuse,
        "nearest-spd" => InformationRepair::NearestSpd,
        other => return Err(error(format!("repair `{other}`: use `refuse` or `nearest-spd`"))),
    };
    let (_, file) = py
        .detach(|| io::read_any(&path, format, g2o::ReadOptions { repair }))
        .map_err(error)?;
    Ok((Graph { inner: file.graph }, Values { inner: file.values }))
}

/// What [`optimize`] returns.
#[pyclass(module = "slam", get_all)]
pub struct OptimizeResult {
    /// The optimized values.
    values: Values,
    /// chi2 at the start (after `init`).
    initial_chi2: f64,
    /// chi2 at the end.
    chi2: f64,
    /// Iterations (linearizations) taken.
    iterations: usize,
    /// Whether a convergence test stopped it (not the iteration cap or a failure).
    converged: bool,
    /// Why it stopped.
    termination: String,
    /// Solve time, seconds (without reading and initialization).
    seconds: f64,
    /// One row per iteration: `[iteration, cost, lambda, step_norm, rejected, seconds]`.
    log: Py<PyArray2<f64>>,
    /// With GNC: the factors (indices in the graph's order) it classified outliers (final
    /// weight below 0.5); otherwise empty.
    outliers: Vec<usize>,
}

/// What `robust` asks for.
enum Robust {
    Gnc(Surrogate),
    Kernel(RobustKernel),
}

/// Optimize `graph` from `values` (the values are not changed): `solver` `"lm"`
/// (Levenberg-Marquardt) or `"gn"` (Gauss-Newton); `init` `"file"` (the values as given),
/// `"odometry"` or `"chordal"`; `robust` `None`, graduated non-convexity (`"gnc"`, Geman-McClure
/// surrogate, or `"gnc-tls"`, truncated least squares; Yang et al., RA-L 2020, always with
/// Levenberg-Marquardt inside) or an IRLS kernel (`"huber[:K]"`, `"cauchy[:C]"`, `"gm[:C]"`,
/// `"dcs[:PHI]"`), on the factors `robust_factors` names (`"loop-closures"` or `"all"`);
/// `max_iterations` caps every loop. As `slam optimize`; the GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (graph, values, solver = "lm", init = "file", robust = None, robust_factors = "loop-closures", max_iterations = 100, relative_tolerance = 1e-10))]
#[allow(clippy::too_many_arguments)]
fn optimize(
    py: Python<'_>,
    graph: &Graph,
    values: &Values,
    solver: &str,
    init: &str,
    robust: Option<&str>,
    robust_factors: &str,
    max_iterations: usize,
    relative_tolerance: f64,
) -> PyResult<OptimizeResult> {
    if !matches!(solver, "lm" | "gn") {
        return Err(error(format!("solver `{solver}`: use `lm` or `gn`")));
    }
    if !matches!(init, "file" | "odometry" | "chordal") {
        return Err(error(format!("init `{init}`: use `file`, `odometry` or `chordal`")));
    }
    if relative_tolerance.is_nan() || relative_tolerance < 0.0 {
        return Err(error(format!("relative_tolerance {relative_tolerance} must be >= 0")));
    }
    let scope = match robust_factors {
        "loop-closures" => Robustify::LoopClosures,
        "all" => Robustify::All,
        other => return Err(error(format!("robust_factors `{other}`: use `loop-closures` or `all`"))),
    };
    let robust = match robust.map(str::to_ascii_lowercase).as_deref() {
        None => None,
        Some("gnc" | "gnc-gm") => Some(Robust::Gnc(Surrogate::GemanMcClure)),
        Some("gnc-tls") => Some(Robust::Gnc(Surrogate::TruncatedLeastSquares)),
        Some(spec) => Some(Robust::Kernel(RobustKernel::parse(spec).map_err(error)?)),
    };
    let mut graph = graph.inner.clone();
    if let Some(Robust::Kernel(kernel)) = robust {
        for f in graph.factors_mut() {
            if scope.applies_to(f) {
                f.set_robust(Some(kernel));
            }
        }
    }
    let params = OptimizerParams {
        max_iterations,
        relative_tolerance,
        ..OptimizerParams::default()
    };
    let start = values.inner.clone();
    let run = || -> slam::graph::Result<_> {
        let initial = match init {
            "odometry" => slam::graph::init::odometry_initialization(&graph, &start)?,
            "chordal" => slam::graph::init::chordal_initialization(&graph, &start)?,
            _ => start,
        };
        let initial_chi2 = graph.chi2(&initial)?;
        let (result, outliers) = match robust {
            Some(Robust::Gnc(surrogate)) => {
                let gnc = GraduatedNonConvexity::new(GncParams::capped(surrogate, scope, params))
                    .optimize(&graph, initial)?;
                let outliers = gnc.outliers();
                let mut result = gnc.optimization;
                result.converged &= gnc.converged;
                (result, outliers)
            }
            _ if solver == "gn" => (GaussNewton::new(params).optimize(&graph, initial)?, Vec::new()),
            _ => (LevenbergMarquardt::new(params).optimize(&graph, initial)?, Vec::new()),
        };
        let chi2 = graph.chi2(&result.values)?;
        Ok((initial_chi2, chi2, result, outliers))
    };
    let (initial_chi2, chi2, result, outliers) = py.detach(run).map_err(error)?;
    let log: Vec<f64> = result
        .log
        .iter()
        .flat_map(|r| {
            [
                r.iteration as f64,
                r.cost,
                r.lambda,
                r.step_norm,
                r.rejected as f64,
                r.seconds,
            ]
        })
        .collect();
    Ok(OptimizeResult {
        values: Values { inner: result.values },
        initial_chi2,
        chi2,
        iterations: result.iterations,
        converged: result.converged,
        termination: result.termination.to_string(),
        seconds: result.solve_seconds,
        log: array2(py, 6, log)?.unbind(),
        outliers,
    })
}

/// Marginal covariances at `values` (diagonal blocks of the inverse of the Gauss-Newton
/// Hessian), in each variable's tangent order. The Hessian is factored once; each call
/// solves only the asked variable's columns (GTSAM's `Marginals.marginalCovariance`).
#[pyclass(module = "slam")]
pub struct Marginals {
    inner: slam::graph::MarginalSolver,
}

impl Marginals {
    fn of<'py>(&mut self, py: Python<'py>, key: Key) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let solver = &mut self.inner;
        let m = py.detach(|| solver.covariance(key)).ok_or_else(|| {
            error(format!(
                "no marginal for variable {key}: it is fixed or not in the graph"
            ))
        })?;
        matrix(py, &m)
    }
}

#[pymethods]
impl Marginals {
    /// The 3x3 covariance of 2-D pose `id`, in world-frame increments `[x, y, theta]`. A
    /// library that retracts in the body frame (`x * Exp(d)`, GTSAM) has
    /// `Sigma_body = T^T Sigma T` with `T = diag(R(theta), 1)`.
    fn pose2<'py>(&mut self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.of(py, PoseKey(id).into())
    }

    /// The 6x6 covariance of 3-D pose `id` in its tangent space (`[x, y, z, rx, ry, rz]`,
    /// the body-frame step the optimizer retracts with, to first order the right
    /// perturbation `x * Exp(delta)` of GTSAM's Pose3).
    fn pose3<'py>(&mut self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.of(py, Pose3Key(id).into())
    }

    /// The 2x2 covariance of 2-D point `id`.
    fn point2<'py>(&mut self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.of(py, PointKey(id).into())
    }

    /// The 3x3 covariance of 3-D point `id`.
    fn point3<'py>(&mut self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.of(py, Point3Key(id).into())
    }
}

/// The factored information of `graph` at `values`, for marginal covariances (GIL released).
#[pyfunction]
fn marginals(py: Python<'_>, graph: &Graph, values: &Values) -> PyResult<Marginals> {
    let (graph, values) = (&graph.inner, &values.inner);
    let inner = py
        .detach(|| slam::graph::MarginalSolver::new(graph, values))
        .map_err(error)?;
    Ok(Marginals { inner })
}

/// Write `graph` with `values` as a g2o file (atomically).
#[pyfunction]
fn write_g2o(path: std::path::PathBuf, graph: &Graph, values: &Values) -> PyResult<()> {
    g2o::write(&path, &graph.inner, &values.inner).map_err(error)
}

/// Write the poses of `values` as a TUM trajectory (`id x y z qx qy qz qw`), atomically.
#[pyfunction]
fn write_tum(path: std::path::PathBuf, values: &Values) -> PyResult<()> {
    io::tum::write(&path, &values.inner).map_err(error)
}

/// Add this module's classes and functions to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Values>()?;
    m.add_class::<Graph>()?;
    m.add_class::<OptimizeResult>()?;
    m.add_class::<Marginals>()?;
    m.add_function(wrap_pyfunction!(read_graph, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(marginals, m)?)?;
    m.add_function(wrap_pyfunction!(write_g2o, m)?)?;
    m.add_function(wrap_pyfunction!(write_tum, m)?)?;
    Ok(())
}
