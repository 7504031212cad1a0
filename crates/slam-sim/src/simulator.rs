//! The simulator: drive a robot through a [`World`] and record a [`Log`].

use std::collections::BTreeSet;

use nalgebra::Matrix3;
use rand_chacha::ChaCha8Rng;
use slam_core::{
    Control, GroundTruth, LandmarkId, Log, MeasurementModelKind, Metadata, MotionModel, MotionModelKind, Pose2,
    ReferencePose, Step,
};

use crate::error::{Result, SimError};
use crate::noise::Noise;
use crate::sensor::Sensor;
use crate::world::World;

/// Which control the noise is added to. Both give "recorded = true + noise" in law when the
/// noise is symmetric; they differ in which of the two follows the commanded value exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlNoiseOn {
    /// The robot executes the command exactly and the odometry reading is noisy (the
    /// PythonRobotics EKF/FastSLAM demos).
    Recorded,
    /// The robot executes a noisy version of the command and the log records the command
    /// (the classroom Omega/Xi exercise).
    Truth,
}

/// When the sensor is read relative to the moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensing {
    /// Move, then sense: one scan after every move, none at the start.
    AfterEachMove,
    /// Sense, then move: one scan at the start and before every move, none after the last
    /// move (the classroom exercise's `N - 1` sense-move cycles for `N` poses).
    BeforeEachMove,
}

/// The robot: its motion model (with the noise a back end should assume) and the noise the
/// simulator actually applies to its controls.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Motion model written into the log.
    pub motion: MotionModelKind,
    /// Noise applied to the control components ([`Control::values`]).
    pub control_noise: Noise,
    /// Which control carries the noise.
    pub noise_on: ControlNoiseOn,
}

/// What commands the robot: one control per move, chosen from the true pose.
pub trait Driver {
    /// The `k`-th commanded control (from 0) at the true pose `pose`, or `None` when the run
    /// is over. May draw random numbers (a random heading).
    fn command(&mut self, k: usize, pose: &Pose2, rng: &mut ChaCha8Rng) -> Option<Control>;

    /// Whether the robot may end a move at `next` (a true pose, noise included). A rejected
    /// move is redrawn: `command` is called again for the same `k`.
    fn accepts(&self, _next: &Pose2) -> bool {
        true
    }
}

/// A driver that replays a fixed list of controls.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay(pub Vec<Control>);

impl Driver for Replay {
    fn command(&mut self, k: usize, _pose: &Pose2, _rng: &mut ChaCha8Rng) -> Option<Control> {
        self.0.get(k).copied()
    }
}

/// A complete simulation set-up.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The landmarks.
    pub world: World,
    /// The robot.
    pub robot: Robot,
    /// The sensor.
    pub sensor: Sensor,
    /// True start pose (also the log's initial pose, with zero covariance).
    pub initial_pose: Pose2,
    /// Scan order.
    pub sensing: Sensing,
}

/// A simulated log and the set of landmarks that were detected at least once.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedRun {
    /// The log, with ground truth (every true pose with heading, every landmark).
    pub log: Log,
    /// Landmarks with at least one true detection.
    pub detected: BTreeSet<LandmarkId>,
}

/// Moves rejected by [`Driver::accepts`] in a row before the simulation gives up.
pub const MAX_REDRAWS: usize = 10_000;

impl Simulation {
    /// Run the driver to its end. Deterministic: the same `rng` state gives the same run.
    /// Step times advance by the control's `dt` for velocity and Ackermann controls, by 1 s
    /// for the others.
    pub fn run(&self, driver: &mut dyn Driver, rng: &mut ChaCha8Rng) -> Result<SimulatedRun> {
        self.sensor.validate()?;
        self.robot.motion.validate()?;
        let index = self.world.index(self.sensor.reach().max(1.0))?;
        let mut detected = BTreeSet::new();
        let mut scan = |pose: &Pose2, rng: &mut ChaCha8Rng| -> Result<Vec<slam_core::Observation>> {
            let s = self.sensor.scan(pose, &self.world, &index, rng)?;
            detected.extend(s.detected);
            Ok(s.observations)
        };
        let mut pose = self.initial_pose;
        let mut time = 0.0;
        let mut truth = vec![reference(time, &pose)];
        let mut steps = Vec::new();
        if self.sensing == Sensing::BeforeEachMove {
            steps.push(Step {
                time,
                control: None,
                observations: Vec::new(),
            });
        }
        let mut k = 0;
        while let Some((recorded, next)) = self.next_move(driver, k, &pose, rng)? {
            if let (Sensing::BeforeEachMove, Some(last)) = (self.sensing, steps.last_mut()) {
                last.observations = scan(&pose, rng)?;
            }
            pose = next;
            time += step_duration(&recorded);
            truth.push(reference(time, &pose));
            let observations = match self.sensing {
                Sensing::AfterEachMove => scan(&pose, rng)?,
                Sensing::BeforeEachMove => Vec::new(),
            };
            steps.push(Step {
                time,
                control: Some(recorded),
                observations,
            });
            k += 1;
        }
        Ok(SimulatedRun {
            log: Log {
                metadata: Metadata::default(),
                motion: self.robot.motion,
                measurement: self.sensor.model,
                start_time: 0.0,
                initial_pose: self.initial_pose,
                initial_covariance: Matrix3::zeros(),
                steps,
                truth: Some(GroundTruth::new(truth, self.world.landmarks.clone())),
            },
            detected,
        })
    }

    /// The recorded control and the true pose after move `k`, or `None` at the end.
    fn next_move(
        &self,
        driver: &mut dyn Driver,
        k: usize,
        pose: &Pose2,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<(Control, Pose2)>> {
        for _ in 0..MAX_REDRAWS {
            let Some(command) = driver.command(k, pose, rng) else {
                return Ok(None);
            };
            let noisy = perturb(&command, &self.robot.control_noise, rng)?;
            let (executed, recorded) = match self.robot.noise_on {
                ControlNoiseOn::Recorded => (command, noisy),
                ControlNoiseOn::Truth => (noisy, command),
            };
            let next = self.robot.motion.predict(pose, &executed)?;
            if driver.accepts(&next) {
                return Ok(Some((recorded, next)));
            }
        }
        Err(SimError::invalid(
            "driver",
            format!("move {k} was rejected {MAX_REDRAWS} times in a row"),
        ))
    }
}

fn reference(time: f64, pose: &Pose2) -> ReferencePose {
    ReferencePose {
        time,
        position: pose.position(),
        heading: Some(pose.theta),
    }
}

fn step_duration(control: &Control) -> f64 {
    match *control {
        Control::Velocity { dt, .. } | Control::Ackermann { dt, .. } => dt,
        _ => 1.0,
    }
}

/// `control` with one draw of `noise` added to its noisy components.
pub fn perturb(control: &Control, noise: &Noise, rng: &mut ChaCha8Rng) -> Result<Control> {
    let values = control.values();
    noise.validate("control noise", values.len())?;
    let e = noise.sample(rng);
    let noisy: Vec<f64> = values.iter().zip(&e).map(|(v, e)| v + e).collect();
    control
        .with_values(&noisy)
        .ok_or_else(|| SimError::invalid("control noise", "dimension does not match the control"))
}

/// The log's measurement model for a sensor whose noise is `noise`: the same model with its
/// standard deviations replaced (so a back end assumes the noise the simulator applies).
pub fn measurement_model_for(model: MeasurementModelKind, noise: &Noise) -> Result<MeasurementModelKind> {
    let s = noise.standard_deviations();
    if s.len() != 2 {
        return Err(SimError::invalid("measurement noise", "needs 2 components"));
    }
    Ok(match model {
        MeasurementModelKind::RangeBearing(m) => {
            MeasurementModelKind::RangeBearing(slam_core::RangeBearing::with_offset(s[0], s[1], m.sensor_offset)?)
        }
        MeasurementModelKind::WorldOffset(_) => {
            MeasurementModelKind::WorldOffset(slam_core::WorldOffset::new(s[0], s[1])?)
        }
        MeasurementModelKind::RobotFrameOffset(_) => {
            MeasurementModelKind::RobotFrameOffset(slam_core::RobotFrameOffset::new(s[0], s[1])?)
        }
    })
}
