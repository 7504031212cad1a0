//! A log as plain tables, for people whose odometry and landmark observations are in a
//! spreadsheet: an odometry file and an observation file (comma- or tab-separated, with a
//! header row naming the columns), optionally a reference trajectory and surveyed landmarks.
//! The files hold numbers only; the motion and measurement models with their noise are
//! given as [`ModelSpec`]s (`slam run --motion ... --sensor ...`).
//!
//! **Columns** (any order; the separator is a tab when the header has one, else a comma;
//! blank lines and lines starting with `#` are skipped; units metres, radians, seconds):
//!
//! | file | columns |
//! |---|---|
//! | odometry, model `velocity` | `time, v, omega[, dt]` (m/s, rad/s) |
//! | odometry, model `ackermann` | `time, speed, steering[, dt]` (m/s, rad) |
//! | odometry, model `odometry_increment` | `time, dx, dy, dtheta` (robot frame of the previous pose) |
//! | odometry, model `rot_trans_rot` | `time, rot1, trans, rot2` |
//! | odometry, model `world_translation` | `time, dx, dy` (world frame) |
//! | observations, sensor `range_bearing` | `time, range, bearing[, id]` |
//! | observations, sensor `world_offset` | `time, dx, dy[, id]` (landmark minus robot, world frame) |
//! | observations, sensor `robot_frame_offset` | `time, x, y[, id]` (landmark in the robot frame) |
//! | reference (optional) | `time, x, y[, theta]` |
//! | landmarks (optional) | `id, x, y` |
//!
//! **Time.** An odometry row is a step of the log ([`slam_core::Step`]: move, then sense):
//! its control takes the robot from the previous row's pose to the pose at its `time`. For
//! velocity and Ackermann controls the duration is the `dt` column, or, without one, the time
//! since the previous row (the first row then starts the log and does not move the robot).
//! The log starts at the first row's `time - dt` (or at an earlier observation). An
//! observation is made from the pose at its `time`, which must be an odometry row's time or
//! before the first motion; any other time is an error naming the line (resample the
//! observations onto the odometry times first). An `id` left empty (or `-`) is unknown.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::Path;
use std::str::FromStr;

use nalgebra::{Matrix3, Vector2};
use slam_core::{
    AckermannMotion, Control, GroundTruth, LandmarkId, LandmarkPosition, Log, MeasurementModelKind, Metadata,
    MotionModelKind, Observation, OdometryIncrement, Point2, Pose2, RangeBearing, ReferencePose, RobotFrameOffset,
    RotTransRotOdometry, Step, VelocityMotion, WorldOffset, WorldTranslation,
};

use crate::datasets::coverage::{Stream, coverage_warnings};
use crate::datasets::parse::{Line, Lines, empty, open};
use crate::error::{ParseErrorKind, Result, SimError};
use crate::export::write_text;

/// A motion or measurement model with its parameters, as `NAME:P1,P2,...` on the command
/// line (the names of the log's JSON format):
///
/// - `velocity:SIGMA_V,SIGMA_OMEGA[,TURN_VARIANCE]` (the last in rad^2 of heading per radian turned)
/// - `ackermann:WHEELBASE,ENCODER_OFFSET,SIGMA_SPEED,SIGMA_STEERING`
/// - `odometry_increment:SIGMA_DX,SIGMA_DY,SIGMA_DTHETA` (a diagonal covariance)
/// - `rot_trans_rot:ALPHA1,ALPHA2,ALPHA3,ALPHA4`
/// - `world_translation:SIGMA_X,SIGMA_Y`
/// - `range_bearing:SIGMA_RANGE,SIGMA_BEARING[,X,Y,THETA]` (the sensor's pose on the robot)
/// - `world_offset:SIGMA_X,SIGMA_Y`, `robot_frame_offset:SIGMA_X,SIGMA_Y`
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelSpec {
    /// A motion model.
    Motion(MotionModelKind),
    /// A measurement model.
    Measurement(MeasurementModelKind),
}

impl FromStr for ModelSpec {
    type Err = SimError;

    fn from_str(spec: &str) -> Result<Self> {
        let (name, params) = spec.split_once(':').unwrap_or((spec, ""));
        let p: Vec<f64> = params
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| SimError::invalid(format!("model `{spec}`"), "parameters must be finite numbers"))?;
        let wrong =
            |expected: &str| SimError::invalid(format!("model `{spec}`"), format!("expected {name}:{expected}"));
        Ok(match (name, p.as_slice()) {
            ("velocity", &[v, w]) => ModelSpec::Motion(MotionModelKind::Velocity(VelocityMotion::new(v, w)?)),
            ("velocity", &[v, w, k]) => {
                ModelSpec::Motion(MotionModelKind::Velocity(VelocityMotion::with_turn_variance(v, w, k)?))
            }
            ("velocity", _) => return Err(wrong("SIGMA_V,SIGMA_OMEGA[,TURN_VARIANCE]")),
            ("ackermann", &[l, h, s, g]) => {
                ModelSpec::Motion(MotionModelKind::Ackermann(AckermannMotion::new(l, h, s, g)?))
            }
            ("ackermann", _) => return Err(wrong("WHEELBASE,ENCODER_OFFSET,SIGMA_SPEED,SIGMA_STEERING")),
            ("odometry_increment", &[x, y, t]) => {
                ModelSpec::Motion(MotionModelKind::OdometryIncrement(OdometryIncrement::new(x, y, t)?))
            }
            ("odometry_increment", _) => return Err(wrong("SIGMA_DX,SIGMA_DY,SIGMA_DTHETA")),
            ("rot_trans_rot", &[a, b, c, d]) => {
                ModelSpec::Motion(MotionModelKind::RotTransRot(RotTransRotOdometry::new([a, b, c, d])?))
            }
            ("rot_trans_rot", _) => return Err(wrong("ALPHA1,ALPHA2,ALPHA3,ALPHA4")),
            ("world_translation", &[x, y]) => {
                ModelSpec::Motion(MotionModelKind::WorldTranslation(WorldTranslation::new(x, y)?))
            }
            ("world_translation", _) => return Err(wrong("SIGMA_X,SIGMA_Y")),
            ("range_bearing", &[r, b, ref offset @ ..]) if matches!(offset.len(), 0 | 3) => {
                let mut model = RangeBearing::new(r, b)?;
                if let &[x, y, theta] = offset {
                    model.sensor_offset = Pose2::new(x, y, theta);
                }
                ModelSpec::Measurement(MeasurementModelKind::RangeBearing(model))
            }
            ("range_bearing", _) => return Err(wrong("SIGMA_RANGE,SIGMA_BEARING[,X,Y,THETA]")),
            ("world_offset", &[x, y]) => {
                ModelSpec::Measurement(MeasurementModelKind::WorldOffset(WorldOffset::new(x, y)?))
            }
            ("world_offset", _) => return Err(wrong("SIGMA_X,SIGMA_Y")),
            ("robot_frame_offset", &[x, y]) => {
                ModelSpec::Measurement(MeasurementModelKind::RobotFrameOffset(RobotFrameOffset::new(x, y)?))
            }
            ("robot_frame_offset", _) => return Err(wrong("SIGMA_X,SIGMA_Y")),
            _ => {
                return Err(SimError::invalid(
                    format!("model `{spec}`"),
                    "unknown model; motion: velocity, ackermann, odometry_increment, rot_trans_rot, \
                     world_translation; sensor: range_bearing, world_offset, robot_frame_offset",
                ));
            }
        })
    }
}

impl std::fmt::Display for ModelSpec {
    /// The spec that parses back to this model (numbers in shortest round-trip form). An
    /// odometry covariance that is not diagonal, which no spec expresses, is written as its
    /// diagonal.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (name, p): (&str, Vec<f64>) = match self {
            ModelSpec::Motion(MotionModelKind::Velocity(m)) => {
                let turn = (m.turn_variance != 0.0).then_some(m.turn_variance);
                ("velocity", [m.sigma_v, m.sigma_omega].into_iter().chain(turn).collect())
            }
            ModelSpec::Motion(MotionModelKind::Ackermann(m)) => (
                "ackermann",
                vec![m.wheelbase, m.encoder_offset, m.sigma_speed, m.sigma_steering],
            ),
            ModelSpec::Motion(MotionModelKind::OdometryIncrement(m)) => (
                "odometry_increment",
                m.covariance.diagonal().map(f64::sqrt).iter().copied().collect(),
            ),
            ModelSpec::Motion(MotionModelKind::RotTransRot(m)) => ("rot_trans_rot", m.alpha.to_vec()),
            ModelSpec::Motion(MotionModelKind::WorldTranslation(m)) => {
                ("world_translation", vec![m.sigma_x, m.sigma_y])
            }
            ModelSpec::Measurement(MeasurementModelKind::RangeBearing(m)) => {
                let mut p = vec![m.sigma_range, m.sigma_bearing];
                if m.sensor_offset != Pose2::identity() {
                    p.extend([m.sensor_offset.x, m.sensor_offset.y, m.sensor_offset.theta]);
                }
                ("range_bearing", p)
            }
            ModelSpec::Measurement(MeasurementModelKind::WorldOffset(m)) => {
                ("world_offset", vec![m.sigma_x, m.sigma_y])
            }
            ModelSpec::Measurement(MeasurementModelKind::RobotFrameOffset(m)) => {
                ("robot_frame_offset", vec![m.sigma_x, m.sigma_y])
            }
        };
        let p: Vec<String> = p.iter().map(f64::to_string).collect();
        write!(f, "{name}:{}", p.join(","))
    }
}

/// Column names of a motion model's control components, in [`Control::values`] order, and
/// whether its controls have a duration.
fn control_columns(motion: &MotionModelKind) -> (&'static [&'static str], bool) {
    match motion {
        MotionModelKind::Velocity(_) => (&["v", "omega"], true),
        MotionModelKind::Ackermann(_) => (&["speed", "steering"], true),
        MotionModelKind::OdometryIncrement(_) => (&["dx", "dy", "dtheta"], false),
        MotionModelKind::RotTransRot(_) => (&["rot1", "trans", "rot2"], false),
        MotionModelKind::WorldTranslation(_) => (&["dx", "dy"], false),
    }
}

/// Column names of a measurement model's two components.
fn measurement_columns(measurement: &MeasurementModelKind) -> [&'static str; 2] {
    match measurement {
        MeasurementModelKind::RangeBearing(_) => ["range", "bearing"],
        MeasurementModelKind::WorldOffset(_) => ["dx", "dy"],
        MeasurementModelKind::RobotFrameOffset(_) => ["x", "y"],
    }
}

/// A control of `motion`'s kind from its components and duration.
fn control(motion: &MotionModelKind, values: &[f64], dt: f64) -> Option<Control> {
    Some(match (motion, values) {
        (MotionModelKind::Velocity(_), &[v, omega]) => Control::Velocity { v, omega, dt },
        (MotionModelKind::Ackermann(_), &[speed, steering]) => Control::Ackermann { speed, steering, dt },
        (MotionModelKind::OdometryIncrement(_), &[dx, dy, dtheta]) => Control::Odometry { dx, dy, dtheta },
        (MotionModelKind::RotTransRot(_), &[rot1, trans, rot2]) => Control::RotTransRot { rot1, trans, rot2 },
        (MotionModelKind::WorldTranslation(_), &[dx, dy]) => Control::Translation { dx, dy },
        _ => return None,
    })
}

/// A table read against the columns it must and may have.
struct Table<'a> {
    lines: Vec<Line<'a>>,
    separator: char,
    /// Position of each wanted column in a row (`None`: an optional column that is absent).
    positions: Vec<Option<usize>>,
    /// How many of the wanted columns are required (the first ones).
    required: usize,
}

impl<'a> Table<'a> {
    /// Read `reader`: the header names `required` columns (all of them) and `optional` ones;
    /// any other column is an error naming it.
    fn read(reader: impl BufRead, path: &'a Path, required: &[&str], optional: &[&str]) -> Result<Self> {
        let mut lines = Lines::new(reader, path);
        let header = lines.next().ok_or_else(|| empty(path, 0))??;
        let separator = if header.text.contains('\t') { '\t' } else { ',' };
        let names: Vec<&str> = header.text.split(separator).map(str::trim).collect();
        let all: Vec<&str> = required.iter().chain(optional).copied().collect();
        let unusable = |reason: String| header.error(ParseErrorKind::Unusable(reason));
        if let Some(extra) = names.iter().find(|n| !all.contains(n)) {
            return Err(unusable(format!(
                "unknown column `{extra}` (this table has columns {})",
                all.join(", ")
            )));
        }
        let positions: Vec<Option<usize>> = all.iter().map(|c| names.iter().position(|n| n == c)).collect();
        if let Some(missing) = required.iter().zip(&positions).find(|(_, p)| p.is_none()) {
            return Err(unusable(format!(
                "missing column `{}` (this table needs {})",
                missing.0,
                required.join(", ")
            )));
        }
        let lines = lines.collect::<Result<Vec<_>>>()?;
        Ok(Self {
            lines,
            separator,
            positions,
            required: required.len(),
        })
    }

    /// The fields of every data row with its line: `Some(text)` per wanted column (`None`
    /// for an absent optional column or an empty field).
    fn rows(&self) -> impl Iterator<Item = Result<(&Line<'a>, Fields<'_>)>> {
        self.lines.iter().map(|line| {
            let fields: Vec<&str> = line.text.split(self.separator).map(str::trim).collect();
            // Rows may end before optional columns (their fields are then absent).
            let required = self.positions.get(..self.required).unwrap_or_default();
            let width = required.iter().flatten().max().map_or(0, |m| m + 1);
            if fields.len() < width {
                return Err(line.error(ParseErrorKind::FieldCount {
                    expected: width,
                    found: fields.len(),
                }));
            }
            let wanted = self
                .positions
                .iter()
                .map(|p| {
                    p.and_then(|p| fields.get(p).copied())
                        .filter(|f| !f.is_empty() && *f != "-")
                })
                .collect();
            Ok((line, Fields(wanted)))
        })
    }
}

/// The wanted fields of a row, by column position in the table's list.
struct Fields<'a>(Vec<Option<&'a str>>);

impl<'a> Fields<'a> {
    /// The `k`-th wanted column's text, `None` when absent or empty.
    fn at(&self, k: usize) -> Option<&'a str> {
        self.0.get(k).copied().flatten()
    }
}

/// A required number of a row.
fn number(line: &Line<'_>, field: Option<&str>, column: &str) -> Result<f64> {
    let text = field.ok_or_else(|| line.error(ParseErrorKind::Unusable(format!("column `{column}` is empty"))))?;
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| line.error(ParseErrorKind::NotFinite { text: text.into() }))
}

/// An optional landmark id of a row.
fn landmark_id(line: &Line<'_>, field: Option<&str>) -> Result<Option<LandmarkId>> {
    field
        .map(|text| {
            text.parse::<usize>()
                .map(LandmarkId)
                .map_err(|_| line.error(ParseErrorKind::NotAnId { text: text.into() }))
        })
        .transpose()
}

/// The files of a log as tables (the readers and the paths that name them in errors).
pub struct CsvPair<'a, R> {
    /// The odometry table.
    pub odometry: (R, &'a Path),
    /// The observation table.
    pub observations: (R, &'a Path),
    /// The reference trajectory, if any.
    pub reference: Option<(R, &'a Path)>,
    /// The surveyed landmarks, if any.
    pub landmarks: Option<(R, &'a Path)>,
}

/// Load a log from its tables (the module documentation gives the columns and the time
/// convention), with the given models and initial pose.
pub fn load_csv_pair(
    odometry: &Path,
    observations: &Path,
    reference: Option<&Path>,
    landmarks: Option<&Path>,
    models: (MotionModelKind, MeasurementModelKind),
    initial_pose: Pose2,
) -> Result<Log> {
    let pair = CsvPair {
        odometry: (open(odometry)?, odometry),
        observations: (open(observations)?, observations),
        reference: reference.map(|p| open(p).map(|r| (r, p))).transpose()?,
        landmarks: landmarks.map(|p| open(p).map(|r| (r, p))).transpose()?,
    };
    csv_pair_from_readers(pair, models, initial_pose)
}

/// [`load_csv_pair`] on readers.
pub fn csv_pair_from_readers<R: BufRead>(
    pair: CsvPair<'_, R>,
    (motion, measurement): (MotionModelKind, MeasurementModelKind),
    initial_pose: Pose2,
) -> Result<Log> {
    let (odometry_path, observations_path) = (pair.odometry.1, pair.observations.1);
    let (components, timed) = control_columns(&motion);
    let required: Vec<&str> = std::iter::once("time").chain(components.iter().copied()).collect();
    let optional: &[&str] = if timed { &["dt"] } else { &[] };
    let table = Table::read(pair.odometry.0, odometry_path, &required, optional)?;
    let mut steps: Vec<Step> = Vec::with_capacity(table.lines.len());
    let mut start_time = None;
    for row in table.rows() {
        let (line, fields) = row?;
        let time = number(line, fields.at(0), "time")?;
        let values = (components.iter().enumerate())
            .map(|(k, column)| number(line, fields.at(k + 1), column))
            .collect::<Result<Vec<f64>>>()?;
        let previous = steps.last().map(|s| s.time).or(start_time);
        if let Some(previous) = previous.filter(|&p| time < p) {
            return Err(line.error(ParseErrorKind::TimeOrder { time, previous }));
        }
        let dt = match fields.at(components.len() + 1) {
            Some(text) if timed => number(line, Some(text), "dt")?,
            _ => previous.map_or(0.0, |p| time - p),
        };
        start_time.get_or_insert(time - dt);
        let control = control(&motion, &values, dt)
            .ok_or_else(|| line.error(ParseErrorKind::Unusable("control does not fit the motion model".into())))?;
        steps.push(Step {
            time,
            control: Some(control),
            observations: Vec::new(),
        });
    }
    let first_motion = start_time.ok_or_else(|| empty(odometry_path, table.lines.len() + 1))?;
    let [z0, z1] = measurement_columns(&measurement);
    let table = Table::read(pair.observations.0, observations_path, &["time", z0, z1], &["id"])?;
    let mut before: BTreeMap<u64, Step> = BTreeMap::new();
    for row in table.rows() {
        let (line, fields) = row?;
        let time = number(line, fields.at(0), "time")?;
        let z = Vector2::new(number(line, fields.at(1), z0)?, number(line, fields.at(2), z1)?);
        let observation = Observation {
            z,
            id: landmark_id(line, fields.at(3))?,
        };
        let k = steps.partition_point(|s| s.time < time);
        let step = match steps.get_mut(k).filter(|s| s.time == time) {
            Some(step) => step,
            None if time <= first_motion => before.entry(time.to_bits()).or_insert_with(|| Step {
                time,
                control: None,
                observations: Vec::new(),
            }),
            None => {
                return Err(line.error(ParseErrorKind::Unusable(format!(
                    "time {time} is not the time of an odometry row in {} (observations are made \
                     from the pose at an odometry row's time; resample them onto those times)",
                    odometry_path.display()
                ))));
            }
        };
        step.observations.push(observation);
    }
    let mut early: Vec<Step> = before.into_values().collect();
    early.sort_by(|a, b| a.time.total_cmp(&b.time));
    let start_time = early.first().map_or(first_motion, |s| s.time.min(first_motion));
    early.append(&mut steps);
    let reference_path = pair.reference.as_ref().map(|(_, p)| *p);
    let truth = truth(pair.reference, pair.landmarks)?;
    let with_observations = early.iter().filter(|s| !s.observations.is_empty());
    let streams = [
        Stream::spanning(
            odometry_path,
            "odometry rows",
            early.iter().filter(|s| s.control.is_some()).map(|s| s.time),
        ),
        Stream::spanning(
            observations_path,
            "observation times",
            with_observations.map(|s| s.time),
        ),
        reference_path
            .zip(truth.as_ref())
            .and_then(|(path, t)| Stream::spanning(path, "reference poses", t.poses.iter().map(|p| p.time))),
    ];
    let warnings = coverage_warnings(&streams.into_iter().flatten().collect::<Vec<_>>());
    let mut extra = BTreeMap::new();
    extra.insert("motion".into(), ModelSpec::Motion(motion).to_string());
    extra.insert("sensor".into(), ModelSpec::Measurement(measurement).to_string());
    let log = Log {
        metadata: Metadata {
            name: odometry_path
                .file_stem()
                .map_or_else(|| "csv".into(), |s| s.to_string_lossy().into_owned()),
            source: format!("tables {} and {}", odometry_path.display(), observations_path.display()),
            extra,
            warnings,
        },
        motion,
        measurement,
        start_time,
        initial_pose,
        initial_covariance: Matrix3::zeros(),
        steps: early,
        truth,
    };
    log.validate().map_err(|source| SimError::InvalidLog {
        path: odometry_path.to_path_buf(),
        source,
    })?;
    Ok(log)
}

/// The ground truth of the optional reference and landmark tables.
fn truth<R: BufRead>(reference: Option<(R, &Path)>, landmarks: Option<(R, &Path)>) -> Result<Option<GroundTruth>> {
    if reference.is_none() && landmarks.is_none() {
        return Ok(None);
    }
    let mut truth = GroundTruth::default();
    if let Some((reader, path)) = reference {
        let table = Table::read(reader, path, &["time", "x", "y"], &["theta"])?;
        for row in table.rows() {
            let (line, f) = row?;
            let heading = f.at(3).map(|t| number(line, Some(t), "theta")).transpose()?;
            truth.poses.push(ReferencePose {
                time: number(line, f.at(0), "time")?,
                position: Point2::new(number(line, f.at(1), "x")?, number(line, f.at(2), "y")?),
                heading,
            });
        }
    }
    if let Some((reader, path)) = landmarks {
        let table = Table::read(reader, path, &["id", "x", "y"], &[])?;
        for row in table.rows() {
            let (line, f) = row?;
            let id = landmark_id(line, f.at(0))?
                .ok_or_else(|| line.error(ParseErrorKind::Unusable("column `id` is empty".into())))?;
            truth.landmarks.push(LandmarkPosition {
                id,
                position: Point2::new(number(line, f.at(1), "x")?, number(line, f.at(2), "y")?),
            });
        }
    }
    Ok(Some(truth))
}

/// Write `log` as tables into `dir`: `odometry.csv`, `observations.csv`, and, when the log
/// has ground truth, `reference.csv` and `landmarks.csv` (numbers in shortest round-trip
/// form, so reading them back gives the same log). Returns the `--motion` and `--sensor`
/// specs to read them with. A step without a control after the first motion, which the
/// tables cannot express, is an error naming it.
pub fn write_csv_pair(log: &Log, dir: &Path) -> Result<(String, String)> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let (components, timed) = control_columns(&log.motion);
    let mut odometry = format!("time,{}{}\n", components.join(","), if timed { ",dt" } else { "" });
    let [z0, z1] = measurement_columns(&log.measurement);
    let mut observations = format!("time,{z0},{z1},id\n");
    let mut moved = false;
    for (i, step) in log.steps.iter().enumerate() {
        match &step.control {
            Some(c) => {
                moved = true;
                let values: Vec<String> = c.values().iter().map(f64::to_string).collect();
                let dt = match c {
                    Control::Velocity { dt, .. } | Control::Ackermann { dt, .. } => format!(",{dt}"),
                    _ => String::new(),
                };
                odometry.push_str(&format!("{},{}{dt}\n", step.time, values.join(",")));
            }
            None if moved => {
                return Err(SimError::invalid(
                    format!("step {i}"),
                    "a step without a control after the first motion has no row in the odometry table",
                ));
            }
            None => {}
        }
        for o in &step.observations {
            let id = o.id.map_or_else(String::new, |id| id.0.to_string());
            observations.push_str(&format!("{},{},{},{id}\n", step.time, o.z.x, o.z.y));
        }
    }
    write_text(&dir.join("odometry.csv"), &odometry)?;
    write_text(&dir.join("observations.csv"), &observations)?;
    if let Some(truth) = &log.truth {
        let mut reference = String::from("time,x,y,theta\n");
        for p in &truth.poses {
            let theta = p.heading.map_or_else(String::new, |h| h.to_string());
            reference.push_str(&format!("{},{},{},{theta}\n", p.time, p.position.x, p.position.y));
        }
        let mut landmarks = String::from("id,x,y\n");
        for l in &truth.landmarks {
            landmarks.push_str(&format!("{},{},{}\n", l.id.0, l.position.x, l.position.y));
        }
        write_text(&dir.join("reference.csv"), &reference)?;
        write_text(&dir.join("landmarks.csv"), &landmarks)?;
    }
    Ok((
        ModelSpec::Motion(log.motion).to_string(),
        ModelSpec::Measurement(log.measurement).to_string(),
    ))
}
