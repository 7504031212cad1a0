//! Logs and back ends from Python: simulate a scenario, load a shipped dataset or a log file,
//! run any back end with any association strategy by name (`slam::backends`, what
//! `slam run` builds), score the estimate against the log's truth (`slam::sim::evaluate`),
//! or step a back end from a Python loop.

use std::collections::BTreeMap;

use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArray3, PyArrayLike2, PyArrayLike3};
use pyo3::prelude::*;
use slam::backends::{self, BackendOptions};
use slam::core::{Control, DynOnlineSlam, Estimate, LandmarkId, Observation, Step};

use crate::arrays::{array2, matrix};
use crate::error;

/// A log: the robot's controls and observations over time, its models, its start, and the
/// ground truth when it has one.
#[pyclass(module = "slam")]
#[derive(Clone)]
pub struct Log {
    inner: slam::core::Log,
}

#[pymethods]
impl Log {
    /// How many steps.
    fn __len__(&self) -> usize {
        self.inner.steps.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Log({} steps, motion {}, sensor {})",
            self.inner.steps.len(),
            slam::core::MotionModel::name(&self.inner.motion),
            slam::core::MeasurementModel::name(&self.inner.measurement)
        )
    }

    /// The true poses, one row `[time, x, y, heading]` each (heading NaN where the data
    /// have none, as GPS fixes); `None` for a log without truth.
    fn truth_poses<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(truth) = &self.inner.truth else {
            return Ok(None);
        };
        let flat: Vec<f64> = truth
            .poses
            .iter()
            .flat_map(|p| [p.time, p.position.x, p.position.y, p.heading.unwrap_or(f64::NAN)])
            .collect();
        array2(py, 4, flat).map(Some)
    }

    /// The true landmarks, one row `[id, x, y]` each; `None` without truth.
    fn truth_landmarks<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(truth) = &self.inner.truth else {
            return Ok(None);
        };
        let flat: Vec<f64> = truth
            .landmarks
            .iter()
            .flat_map(|l| [l.id.0 as f64, l.position.x, l.position.y])
            .collect();
        array2(py, 3, flat).map(Some)
    }

    /// A log of a robot with velocity odometry and a range-bearing sensor, from arrays:
    /// `times` (n,) seconds, increasing; `controls` (n, 2) `[v, omega]` applied over the
    /// interval before each time (a NaN row: no control at that step); `observations` one
    /// (k, 2) `[range, bearing]` or (k, 3) `[range, bearing, id]` array per step (a negative
    /// id: unknown); the models' noise standard deviations (`motion_noise` `(sigma_v,
    /// sigma_omega)` or `(sigma_v, sigma_omega, turn_variance)`, the last the heading variance
    /// per radian turned of `slam::core::VelocityMotion`); the start pose at `start_time`
    /// (default: the first time minus the first interval, or the first time) with its 3x3
    /// covariance (default zero). The log is checked as every loader's is.
    #[staticmethod]
    #[pyo3(signature = (times, controls, observations, motion_noise, sensor_noise, start = [0.0, 0.0, 0.0], start_time = None, start_covariance = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        times: Vec<f64>,
        controls: PyArrayLike2<'_, f64, AllowTypeChange>,
        observations: Vec<PyArrayLike2<'_, f64, AllowTypeChange>>,
        motion_noise: Vec<f64>,
        sensor_noise: [f64; 2],
        start: [f64; 3],
        start_time: Option<f64>,
        start_covariance: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ) -> PyResult<Self> {
        let motion = match motion_noise[..] {
            [v, w] => slam::core::VelocityMotion::new(v, w),
            [v, w, k] => slam::core::VelocityMotion::with_turn_variance(v, w, k),
            _ => {
                return Err(error(format!(
                    "motion_noise: needs (sigma_v, sigma_omega[, turn_variance]), got {} numbers",
                    motion_noise.len()
                )));
            }
        }
        .map_err(error)?;
        let n = times.len();
        let controls = controls.as_array();
        if controls.shape() != [n, 2] {
            return Err(error(format!(
                "controls: needs shape ({n}, 2), got {:?}",
                controls.shape()
            )));
        }
        if observations.len() != n {
            return Err(error(format!(
                "observations: needs one array per time ({n}), got {}",
                observations.len()
            )));
        }
        let start_time = start_time.unwrap_or(match times.as_slice() {
            [t0, t1, ..] => t0 - (t1 - t0),
            [t0] => *t0,
            [] => 0.0,
        });
        let mut steps = Vec::with_capacity(n);
        let mut previous = start_time;
        for (i, (&time, obs)) in times.iter().zip(&observations).enumerate() {
            let (v, omega) = (controls[[i, 0]], controls[[i, 1]]);
            let control = (!(v.is_nan() && omega.is_nan())).then_some(Control::Velocity {
                v,
                omega,
                dt: time - previous,
            });
            previous = time;
            steps.push(Step {
                time,
                control,
                observations: observation_rows(&format!("observations[{i}]"), obs)?,
            });
        }
        let initial_covariance = match start_covariance {
            Some(c) => {
                let m = crate::arrays::square("start_covariance", &c, 3)?;
                nalgebra::Matrix3::from_fn(|r, c| m[(r, c)])
            }
            None => nalgebra::Matrix3::zeros(),
        };
        let inner = slam::core::Log {
            metadata: slam::core::Metadata {
                name: "python".into(),
                ..Default::default()
            },
            motion: slam::core::MotionModelKind::Velocity(motion),
            measurement: slam::core::MeasurementModelKind::RangeBearing(
                slam::core::RangeBearing::new(sensor_noise[0], sensor_noise[1]).map_err(error)?,
            ),
            start_time,
            initial_pose: slam::core::Pose2::new(start[0], start[1], start[2]),
            initial_covariance,
            steps,
            truth: None,
        };
        inner.validate().map_err(error)?;
        Ok(Self { inner })
    }

    /// Write the log as JSON (the `slam simulate --out` format), atomically.
    fn write(&self, path: std::path::PathBuf) -> PyResult<()> {
        slam::sim::datasets::log_json::write_log_json(&path, &self.inner).map_err(error)
    }
}

/// Simulate scenario `name` (`loop`, `clutter`, `classroom`, `city`, ...; `slam --help`
/// lists them) with `seed`.
#[pyfunction]
#[pyo3(signature = (name, seed = 0))]
fn simulate(name: &str, seed: u64) -> PyResult<Log> {
    let scenario = name.parse::<slam::sim::Scenario>().map_err(error)?;
    Ok(Log {
        inner: scenario.generate(seed).map_err(error)?,
    })
}

/// Load a shipped dataset, `KIND[:PATH]` as `slam run --dataset` takes it (e.g.
/// `victoria-park`, `utias:robot2`), from `$SLAM_DATA_DIR` or `../shared/data`.
#[pyfunction]
fn load_dataset(py: Python<'_>, spec: &str) -> PyResult<Log> {
    let dataset = spec.parse::<slam::sim::Dataset>().map_err(error)?;
    let inner = py.detach(|| dataset.load()).map_err(error)?;
    Ok(Log { inner })
}

/// Read a log file in the `slam simulate --out` JSON format.
#[pyfunction]
fn read_log(path: std::path::PathBuf) -> PyResult<Log> {
    Ok(Log {
        inner: slam::sim::datasets::log_json::read_log_json(&path).map_err(error)?,
    })
}

/// The options of `slam run` for these arguments: without `assoc`, the back end's default
/// for the log ([`backends::default_association`]); `existence` in the text of
/// `--existence` (`"RANGE,HALF_ANGLE,REMOVE_BELOW[,DETECTION]"`), `p0` the value of `--p0`,
/// `merge` that of `--merge`, `hypotheses` that of `--hypotheses`, a bad one refused with
/// the reason `slam run` gives.
#[allow(clippy::too_many_arguments)]
fn options(
    backend: &str,
    log: &slam::core::Log,
    assoc: Option<&str>,
    particles: usize,
    seed: u64,
    existence: Option<&str>,
    p0: Option<f64>,
    merge: Option<f64>,
    hypotheses: Option<usize>,
) -> PyResult<BackendOptions> {
    let existence = existence
        .map(|text| slam::cli::ranges::existence(text).map_err(|e| error(format!("existence: {e}"))))
        .transpose()?;
    let p0 = p0
        .map(|p| slam::assoc::NewLandmarkLikelihood::new(p).map_err(|e| error(format!("p0: {e}"))))
        .transpose()?;
    let merge = merge
        .map(|d2| slam::cli::ranges::merge_gate(&d2.to_string()).map_err(|e| error(format!("merge: {e}"))))
        .transpose()?;
    Ok(BackendOptions {
        assoc: Some(assoc.map_or_else(
            || backends::default_association(backend, log).name().to_string(),
            str::to_string,
        )),
        seed,
        particles,
        existence,
        p0,
        merge,
        hypotheses,
        ..BackendOptions::default()
    })
}

/// The poses of an estimate as rows `[time, x, y, theta]`.
fn pose_rows<'py>(py: Python<'py>, estimate: &Estimate) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = estimate
        .poses
        .iter()
        .flat_map(|p| [p.time, p.pose.x, p.pose.y, p.pose.theta])
        .collect();
    array2(py, 4, flat)
}

/// The landmarks of an estimate as rows `[id, x, y]`.
fn landmark_rows<'py>(py: Python<'py>, estimate: &Estimate) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = estimate
        .landmarks
        .iter()
        .flat_map(|l| [l.id.0 as f64, l.position.x, l.position.y])
        .collect();
    array2(py, 3, flat)
}

/// Covariances as an `(n, k, k)` array, NaN where the back end gave none.
fn covariance_stack<'py, const K: usize>(
    py: Python<'py>,
    covariances: impl Iterator<Item = Option<nalgebra::SMatrix<f64, K, K>>>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let flat: Vec<f64> = covariances
        .flat_map(|c| {
            let c = c.unwrap_or_else(|| nalgebra::SMatrix::repeat(f64::NAN));
            (0..K)
                .flat_map(move |r| (0..K).map(move |k| c[(r, k)]))
                .collect::<Vec<_>>()
        })
        .collect();
    let n = flat.len() / (K * K);
    Ok(numpy::ndarray::Array3::from_shape_vec((n, K, K), flat)
        .map_err(error)?
        .into_pyarray(py))
}

/// The metrics of an evaluation by name, as `slam run --json` prints them.
fn metric_map(e: &slam::sim::Evaluation) -> BTreeMap<String, Option<f64>> {
    BTreeMap::from([
        ("ate_rmse".to_string(), e.ate_rmse),
        ("ate_rmse_unaligned".to_string(), e.ate_rmse_unaligned),
        ("ate_max".to_string(), e.ate_max),
        ("rpe_translation".to_string(), e.rpe_translation),
        ("rpe_rotation".to_string(), e.rpe_rotation),
        ("final_position_error".to_string(), e.final_position_error),
        ("landmark_rmse".to_string(), e.landmark_rmse),
        ("nees_mean".to_string(), e.nees_mean),
        ("landmarks".to_string(), Some(e.landmarks as f64)),
        ("matched_landmarks".to_string(), Some(e.matched_landmarks as f64)),
    ])
}

/// What [`run`] returns.
#[pyclass(module = "slam", get_all)]
pub struct RunResult {
    /// The back end's name.
    backend: String,
    /// Its poses, rows `[time, x, y, theta]`.
    poses: Py<PyArray2<f64>>,
    /// Its map, rows `[id, x, y]` (the id of the observation that made a landmark, or the
    /// back end's key when the ids were withheld).
    landmarks: Py<PyArray2<f64>>,
    /// The pose covariances, `(n, 3, 3)` in `[x, y, theta]` (NaN where the back end has
    /// none: dead reckoning, the graph's smoothed path).
    pose_covariances: Py<PyArray3<f64>>,
    /// The landmark covariances, `(m, 2, 2)` (NaN where the back end has none).
    landmark_covariances: Py<PyArray3<f64>>,
    /// The metrics against the log's truth (`ate_rmse`, `landmark_rmse`, `nees_mean`, ...),
    /// as `slam run --json` prints them; a metric the truth cannot give is `None`.
    metrics: BTreeMap<String, Option<f64>>,
}

/// Run back end `backend` (`odometry`, `ekf`, `fastslam1`, `fastslam2`, `graph`,
/// `ekf-graph`) over `log` with association `assoc` (`None`: the log's ids when it has
/// them, else the back end's default; any other strategy withholds the ids, as
/// `slam run --assoc` does), FastSLAM's
/// `particles` and the `seed` of every random draw; `existence` (FastSLAM's negative
/// evidence, the text of `slam run --existence`, e.g. `"4,0.45,-1,0.59"`) and `p0` (the
/// new-landmark likelihood, `slam run --p0`), `merge` (FastSLAM's merge of landmarks the
/// sensor cannot tell apart, `slam run --merge`) and `hypotheses` (the EKF's bank of
/// association hypotheses, `slam run --hypotheses`) as the command takes them, refused with the reason by
/// a back end that has no use for them. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (log, backend = "ekf", assoc = None, particles = 100, seed = 0, existence = None, p0 = None, merge = None, hypotheses = None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    log: &Log,
    backend: &str,
    assoc: Option<&str>,
    particles: usize,
    seed: u64,
    existence: Option<&str>,
    p0: Option<f64>,
    merge: Option<f64>,
    hypotheses: Option<usize>,
) -> PyResult<RunResult> {
    let options = options(
        backend, &log.inner, assoc, particles, seed, existence, p0, merge, hypotheses,
    )?;
    let unknown = !options.strategy().map_err(error)?.uses_ids();
    // The log is copied only when its ids must be withheld.
    let input = if unknown {
        std::borrow::Cow::Owned(slam::sim::withhold_ids(&log.inner).0)
    } else {
        std::borrow::Cow::Borrowed(&log.inner)
    };
    let (estimate, evaluation) = py
        .detach(|| -> Result<_, String> {
            let mut slam = backends::build(backend, &input, &options)?;
            let estimate = slam::core::run_log(slam.as_mut(), &input).map_err(|e| e.to_string())?;
            let matching = slam::sim::LandmarkMatching::for_run(unknown);
            let evaluation = slam::sim::evaluate_with(&log.inner, &estimate, matching);
            Ok((estimate, evaluation))
        })
        .map_err(error)?;
    Ok(RunResult {
        backend: estimate.backend.clone(),
        poses: pose_rows(py, &estimate)?.unbind(),
        landmarks: landmark_rows(py, &estimate)?.unbind(),
        pose_covariances: covariance_stack(py, estimate.poses.iter().map(|p| p.covariance))?.unbind(),
        landmark_covariances: covariance_stack(py, estimate.landmarks.iter().map(|l| l.covariance))?.unbind(),
        metrics: metric_map(&evaluation),
    })
}

/// The metrics of an estimate given as arrays against `log`'s truth, as `slam run`
/// computes them: `poses` rows `[time, x, y, theta]`, optionally `pose_covariances`
/// `(n, 3, 3)` (for the NEES), `landmarks` rows `[id, x, y]`; with `ids_withheld` the map is
/// matched one to one by position instead of by id.
#[pyfunction]
#[pyo3(signature = (log, poses, pose_covariances = None, landmarks = None, ids_withheld = false))]
fn evaluate(
    log: &Log,
    poses: PyArrayLike2<'_, f64, AllowTypeChange>,
    pose_covariances: Option<PyArrayLike3<'_, f64, AllowTypeChange>>,
    landmarks: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ids_withheld: bool,
) -> PyResult<BTreeMap<String, Option<f64>>> {
    let poses = poses.as_array();
    if poses.ncols() != 4 {
        return Err(error(format!(
            "poses: needs 4 columns [time, x, y, theta], got {}",
            poses.ncols()
        )));
    }
    let covariances = pose_covariances.as_ref().map(|c| c.as_array());
    if let Some(c) = &covariances
        && c.shape() != [poses.nrows(), 3, 3]
    {
        return Err(error(format!(
            "pose_covariances: needs shape ({}, 3, 3), got {:?}",
            poses.nrows(),
            c.shape()
        )));
    }
    let mut estimate = Estimate {
        backend: "python".into(),
        poses: Vec::with_capacity(poses.nrows()),
        landmarks: Vec::new(),
    };
    for (i, r) in poses.rows().into_iter().enumerate() {
        estimate.poses.push(slam::core::EstimatedPose {
            time: r[0],
            pose: slam::core::Pose2::new(r[1], r[2], r[3]),
            covariance: covariances
                .as_ref()
                .map(|c| nalgebra::Matrix3::from_fn(|a, b| c[[i, a, b]])),
        });
    }
    if let Some(l) = &landmarks {
        let l = l.as_array();
        if l.nrows() > 0 && l.ncols() != 3 {
            return Err(error(format!(
                "landmarks: needs 3 columns [id, x, y], got {}",
                l.ncols()
            )));
        }
        for r in l.rows() {
            if !(r[0] >= 0.0 && r[0].fract() == 0.0) {
                return Err(error(format!("landmarks: id {} is not a non-negative integer", r[0])));
            }
            estimate.landmarks.push(slam::core::EstimatedLandmark {
                id: LandmarkId(r[0] as usize),
                position: slam::core::Point2::new(r[1], r[2]),
                covariance: None,
            });
        }
    }
    let matching = slam::sim::LandmarkMatching::for_run(ids_withheld);
    Ok(metric_map(&slam::sim::evaluate_with(&log.inner, &estimate, matching)))
}

/// A back end driven step by step from Python: `step(time, control, observations)` then
/// `pose`, `covariance`, `landmarks()`. Built for a log's models and start (a simulated or
/// loaded one), it takes the controls those models take.
#[pyclass(module = "slam", unsendable)]
pub struct Filter {
    slam: Box<dyn DynOnlineSlam>,
    /// A control of the log, whose kind the Python control values fill.
    template: Option<Control>,
}

#[pymethods]
impl Filter {
    /// Back end `backend` for `log`'s models and start, with association `assoc` (`None`:
    /// by the observations' ids) and the settings of [`run`] (`particles`, `seed`,
    /// `existence`, `p0`, `merge`, `hypotheses`).
    #[new]
    #[pyo3(signature = (log, backend = "ekf", assoc = None, particles = 100, seed = 0, existence = None, p0 = None, merge = None, hypotheses = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        log: &Log,
        backend: &str,
        assoc: Option<&str>,
        particles: usize,
        seed: u64,
        existence: Option<&str>,
        p0: Option<f64>,
        merge: Option<f64>,
        hypotheses: Option<usize>,
    ) -> PyResult<Self> {
        let options = options(
            backend, &log.inner, assoc, particles, seed, existence, p0, merge, hypotheses,
        )?;
        let slam = backends::build(backend, &log.inner, &options).map_err(error)?;
        // The kind of control the models take: the log's first, or for a velocity model
        // without steps yet, a velocity control (the Python side gives all of v, omega, dt).
        let template = log
            .inner
            .steps
            .iter()
            .find_map(|s| s.control)
            .or(match log.inner.motion {
                slam::core::MotionModelKind::Velocity(_) => Some(Control::Velocity {
                    v: 0.0,
                    omega: 0.0,
                    dt: 0.0,
                }),
                _ => None,
            });
        Ok(Self { slam, template })
    }

    /// One step at `time`: `control` the values of the log's control kind (`[v, omega, dt]`,
    /// or `[v, omega]` at the log's `dt`, for velocity), or `None`; `observations` an `(n, 2)` array of measurements, or
    /// `(n, 3)` with the landmark id in the last column (a negative id: unknown). A refused
    /// step (non-finite, out of order) raises and leaves the back end as it was.
    #[pyo3(signature = (time, control = None, observations = None))]
    fn step(
        &mut self,
        time: f64,
        control: Option<Vec<f64>>,
        observations: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ) -> PyResult<()> {
        let control = match control {
            None => None,
            Some(values) => {
                let template = self
                    .template
                    .ok_or_else(|| error("this back end's log has no control to take the kind of"))?;
                let given = match (template, values.as_slice()) {
                    (Control::Velocity { .. }, &[v, omega, dt]) => Some(Control::Velocity { v, omega, dt }),
                    _ => template.with_values(&values),
                };
                Some(given.ok_or_else(|| error(format!("control: {values:?} do not fit a {template:?}")))?)
            }
        };
        let observations = match observations {
            None => Vec::new(),
            Some(a) => observation_rows("observations", &a)?,
        };
        let step = Step {
            time,
            control,
            observations,
        };
        self.slam.dyn_step(&step).map_err(error)
    }

    /// The latest pose `[x, y, theta]`.
    #[getter]
    fn pose(&self) -> Option<[f64; 3]> {
        let estimate = self.slam.dyn_estimate();
        estimate.final_pose().map(|p| [p.pose.x, p.pose.y, p.pose.theta])
    }

    /// The latest pose's 3x3 covariance, where the back end has one.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let estimate = self.slam.dyn_estimate();
        match estimate.final_pose().and_then(|p| p.covariance) {
            Some(c) => matrix(py, &nalgebra::DMatrix::from_column_slice(3, 3, c.as_slice())).map(Some),
            None => Ok(None),
        }
    }

    /// The map, rows `[id, x, y]`.
    fn landmarks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        landmark_rows(py, &self.slam.dyn_estimate())
    }

    /// Every pose so far, rows `[time, x, y, theta]`.
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        pose_rows(py, &self.slam.dyn_estimate())
    }
}

/// Observations from a (k, 2) `[range, bearing]` or (k, 3) `[..., id]` array (a negative
/// id: unknown).
fn observation_rows(what: &str, a: &PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<Vec<Observation>> {
    let view = a.as_array();
    let width = view.ncols();
    if view.nrows() > 0 && width != 2 && width != 3 {
        return Err(error(format!("{what}: needs 2 or 3 columns, got {width}")));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| Observation {
            z: nalgebra::Vector2::new(r[0], r[1]),
            id: (width == 3 && r[2] >= 0.0).then(|| LandmarkId(r[2] as usize)),
        })
        .collect())
}

/// Add this module's classes and functions to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Log>()?;
    m.add_class::<RunResult>()?;
    m.add_class::<Filter>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(load_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(read_log, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}
