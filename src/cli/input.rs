//! Where a command's log comes from: `--scenario NAME [--seed N]`, `--dataset KIND[:PATH]`,
//! `--log FILE` (a log written by `slam simulate`, or any JSON log in that format), or the
//! tables `--odometry FILE --observations FILE --motion SPEC --sensor SPEC`
//! ([`slam::sim::datasets::csv_pair`]).

use std::path::Path;

use slam::core::Log;
use slam::sim::datasets::{ModelSpec, load_csv_pair, read_log_json};
use slam::sim::{Dataset, Scenario};

/// The log to process, simulated or loaded.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Input {
    /// Simulate a scenario: classroom, loop, clutter, city[:LANDMARKS].
    #[arg(
        long,
        value_name = "NAME",
        required_unless_present_any = ["dataset", "log", "odometry"],
        conflicts_with_all = ["dataset", "log", "odometry"],
        value_parser = scenario_name
    )]
    pub scenario: Option<String>,
    /// Load a dataset: KIND[:PATH], KIND one of victoria-park, victoria-park-isam, utias,
    /// freiburg, city-trees; PATH defaults to the kind's folder under $SLAM_DATA_DIR
    /// (for utias: robot 1 of MRCLAM Dataset 1; utias:robot2 ... utias:robot5 pick another).
    #[arg(long, value_name = "KIND[:PATH]", conflicts_with_all = ["log", "odometry"], value_parser = dataset_spec)]
    pub dataset: Option<String>,
    /// Read a log from a JSON file in the format `slam simulate --out` writes (`slam::core::Log`:
    /// the motion and measurement models with their noise, the start, the steps with their
    /// controls and observations, and optionally the ground truth).
    #[arg(long, value_name = "FILE", conflicts_with = "odometry")]
    pub log: Option<std::path::PathBuf>,
    /// Read the log from tables: the odometry, one row per step, comma- or tab-separated with
    /// a header naming the columns: `time` (s) and the control's components, for
    /// `--motion velocity` `v` (m/s), `omega` (rad/s) and optionally `dt` (s, else the time
    /// since the previous row); ackermann `speed`, `steering`[, `dt`]; odometry_increment `dx`,
    /// `dy`, `dtheta` (m, rad, in the previous pose's frame); rot_trans_rot `rot1`, `trans`,
    /// `rot2`; world_translation `dx`, `dy`.
    #[arg(long, value_name = "FILE", requires_all = ["observations", "motion", "sensor"])]
    pub odometry: Option<std::path::PathBuf>,
    /// With --odometry: the observations, columns `time` (an odometry row's time) and the
    /// measurement, for `--sensor range_bearing` `range` (m) and `bearing` (rad), world_offset
    /// `dx`, `dy`, robot_frame_offset `x`, `y` (m); optionally `id` (empty: unknown).
    #[arg(long, value_name = "FILE", requires = "odometry")]
    pub observations: Option<std::path::PathBuf>,
    /// With --odometry: the motion model and its noise, `velocity:SIGMA_V,SIGMA_OMEGA[,TURN_VARIANCE]`,
    /// `ackermann:WHEELBASE,ENCODER_OFFSET,SIGMA_SPEED,SIGMA_STEERING`,
    /// `odometry_increment:SIGMA_DX,SIGMA_DY,SIGMA_DTHETA`, `rot_trans_rot:A1,A2,A3,A4` or
    /// `world_translation:SIGMA_X,SIGMA_Y` (m, rad, s).
    #[arg(long, value_name = "SPEC", requires = "odometry")]
    pub motion: Option<String>,
    /// With --odometry: the measurement model and its noise,
    /// `range_bearing:SIGMA_RANGE,SIGMA_BEARING[,X,Y,THETA]` (the sensor's pose on the robot),
    /// `world_offset:SIGMA_X,SIGMA_Y` or `robot_frame_offset:SIGMA_X,SIGMA_Y`.
    #[arg(long, value_name = "SPEC", requires = "odometry")]
    pub sensor: Option<String>,
    /// With --odometry: a reference trajectory to score against, columns `time`, `x`, `y`
    /// and optionally `theta`.
    #[arg(long, value_name = "FILE", requires = "odometry")]
    pub reference: Option<std::path::PathBuf>,
    /// With --odometry: surveyed landmarks to score the map against, columns `id`, `x`, `y`.
    #[arg(long, value_name = "FILE", requires = "odometry")]
    pub landmarks: Option<std::path::PathBuf>,
    /// With --odometry: the initial pose `X,Y,THETA` (m, rad), the origin of the estimate.
    #[arg(long, value_name = "X,Y,THETA", requires = "odometry", value_parser = initial_pose)]
    pub initial_pose: Option<slam::core::Pose2>,
    /// Seed of the simulation (and of any random back end).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep only the steps up to this time, seconds (e.g. the first minute of a dataset).
    #[arg(long, value_name = "SECONDS")]
    pub until: Option<f64>,
}

/// A scenario name, checked when the arguments are parsed (with a suggestion for a typo).
pub fn scenario_name(text: &str) -> Result<String, String> {
    text.parse::<Scenario>()
        .map(|_| text.to_string())
        .map_err(|e| e.to_string())
}

/// A `KIND[:PATH]` dataset, its kind checked when the arguments are parsed.
fn dataset_spec(text: &str) -> Result<String, String> {
    text.parse::<Dataset>()
        .map(|_| text.to_string())
        .map_err(|e| e.to_string())
}

/// `X,Y,THETA` as a pose.
fn initial_pose(text: &str) -> Result<slam::core::Pose2, String> {
    let p: Vec<f64> = text
        .split(',')
        .map(|f| f.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("`{text}`: expected three finite numbers X,Y,THETA"))?;
    match p.as_slice() {
        &[x, y, theta] => Ok(slam::core::Pose2::new(x, y, theta)),
        _ => Err(format!("`{text}`: expected three numbers X,Y,THETA, found {}", p.len())),
    }
}

/// True when `a` and `b` name the same existing file.
pub(crate) fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Refuse to write `output` over `input`, before any work.
pub(crate) fn refuse_overwrite(output: &Path, input: &Path) -> Result<(), String> {
    if same_file(output, input) {
        return Err(format!(
            "{}: the output would overwrite the input; write it elsewhere",
            output.display()
        ));
    }
    Ok(())
}

impl Input {
    /// Refuse `output` when it names one of the files this input reads.
    pub fn refuse_overwrite(&self, output: &Path) -> Result<(), String> {
        let files = [
            &self.log,
            &self.odometry,
            &self.observations,
            &self.reference,
            &self.landmarks,
        ];
        files
            .into_iter()
            .flatten()
            .try_for_each(|input| refuse_overwrite(output, input))
    }

    /// The log of `--odometry` and its companions.
    fn tables(&self) -> Result<Log, String> {
        let (Some(odometry), Some(observations), Some(motion), Some(sensor)) =
            (&self.odometry, &self.observations, &self.motion, &self.sensor)
        else {
            return Err(
                "give --scenario NAME, --dataset KIND[:PATH], --log FILE or --odometry FILE --observations FILE --motion SPEC --sensor SPEC"
                    .into(),
            );
        };
        let model = |spec: &str| spec.parse::<ModelSpec>().map_err(|e| e.to_string());
        let motion = match model(motion)? {
            ModelSpec::Motion(m) => m,
            ModelSpec::Measurement(_) => return Err(format!("--motion {motion}: that is a sensor model")),
        };
        let sensor = match model(sensor)? {
            ModelSpec::Measurement(m) => m,
            ModelSpec::Motion(_) => return Err(format!("--sensor {sensor}: that is a motion model")),
        };
        load_csv_pair(
            odometry,
            observations,
            self.reference.as_deref(),
            self.landmarks.as_deref(),
            (motion, sensor),
            self.initial_pose.unwrap_or_else(slam::core::Pose2::identity),
        )
        .map_err(|e| e.to_string())
    }

    /// Simulate or load the log, validated.
    pub fn load(&self) -> Result<Log, String> {
        let mut log = match (&self.scenario, &self.dataset, &self.log) {
            (Some(name), _, _) => name
                .parse::<Scenario>()
                .and_then(|s| s.generate(self.seed))
                .map_err(|e| e.to_string())?,
            (None, Some(spec), _) => spec
                .parse::<Dataset>()
                .and_then(|d| d.load())
                .map_err(|e| e.to_string())?,
            (None, None, Some(path)) => read_log_json(path).map_err(|e| e.to_string())?,
            (None, None, None) => self.tables()?,
        };
        for w in &log.metadata.warnings {
            eprintln!("warning: {w}");
        }
        if let Some(until) = self.until {
            log.steps.retain(|s| s.time <= until);
            if let Some(truth) = &mut log.truth {
                truth.poses.retain(|p| p.time <= until);
            }
        }
        log.validate().map_err(|e| format!("{}: {e}", log.metadata.name))?;
        Ok(log)
    }
}
