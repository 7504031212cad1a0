//! Named simulation scenarios. Every parameter is listed in the variant's doc comment and in
//! the crate README; [`Scenario::generate`] with a seed gives the same log on every machine.

use std::f64::consts::PI;
use std::str::FromStr;

use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use slam_core::{
    Control, Log, MeasurementModelKind, MotionModelKind, Point2, Pose2, RangeBearing, VelocityMotion, WorldOffset,
    WorldTranslation, wrap_angle,
};

use crate::error::{Result, SimError};
use crate::noise::Noise;
use crate::sensor::{Sensor, Visibility};
use crate::simulator::{ControlNoiseOn, Driver, Replay, Robot, Sensing, Simulation, measurement_model_for};
use crate::world::World;

/// The landmarks of the `loop` scenario (PythonRobotics `fast_slam1.py`, `RFID`).
pub const LOOP_LANDMARKS: [(f64, f64); 8] = [
    (10.0, -2.0),
    (15.0, 10.0),
    (15.0, 15.0),
    (10.0, 20.0),
    (3.0, 15.0),
    (-5.0, 20.0),
    (-5.0, 5.0),
    (-10.0, 15.0),
];

/// Default number of landmarks of `city` when the name carries none.
pub const CITY_DEFAULT_LANDMARKS: usize = 1000;

/// A named scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// The classroom Omega/Xi graph-SLAM exercise (S. Thrun's "Artificial Intelligence for
    /// Robotics" course, `make_data`): a 100 x 100 world with 5 landmarks at integer
    /// coordinates drawn uniformly from 0..100; the robot starts at (50, 50); 20 poses, i.e.
    /// 19 sense-then-move cycles, of length 20 along a random heading that is redrawn
    /// whenever the (noisy) move would leave [0, 100]^2. The log records the commanded world
    /// translation (dx, dy); the true motion adds uniform noise of half-width 2.0 on x and
    /// y. Measurements are world-frame offsets (landmark minus robot) with the same uniform
    /// noise, kept when both measured |dx| and |dy| are <= 50; known ids. The world is
    /// redrawn until every landmark has been seen. The log's models assume Gaussian noise of
    /// the same variance, sigma = 2 / sqrt(3).
    Classroom,
    /// The classic EKF/FastSLAM demo, with the parameters of PythonRobotics
    /// (`SLAM/FastSLAM1/fast_slam1.py`): velocity controls v = 1.0 m/s, omega = 0.1 rad/s,
    /// dt = 0.1 s, 500 steps, from the origin heading east; the 8 landmarks of
    /// [`LOOP_LANDMARKS`]; a range-bearing sensor all around, max range 20 m (on the true
    /// range), noise sigma 0.3 m and 2 deg; odometry noise sigma 0.5 m/s and 10 deg/s added to
    /// the recorded controls while the robot drives the commanded ones. Move, then sense;
    /// known ids. (The robot drives the exact arc, where PythonRobotics takes an Euler step.)
    Loop,
    /// A Manhattan grid of `landmarks` trees along the streets, scalable from 10^2 to 10^5:
    /// streets every 20 m on a k x k-block grid, k the smallest with 0.5 landmarks per metre
    /// of street; the trees are drawn uniformly along the streets, alternately 3 m left and
    /// right of the centreline. The robot drives a serpentine over every east-west street,
    /// then one over every north-south street (every intersection is revisited: many loop
    /// closures), at 2 m/s with dt = 0.5 s, turning on the spot at pi/4 rad/s. Odometry noise
    /// sigma 0.1 m/s and 1 deg/s on the recorded controls; a forward range-bearing sensor
    /// (180 deg field of view, max range 10 m, noise 0.1 m and 1 deg); known ids. Generation
    /// is O(landmarks): the route length and the grid index grow linearly.
    City {
        /// Number of landmarks.
        landmarks: usize,
    },
    /// `loop` with unknown association (observations carry no id), 10% of the landmarks in
    /// view missed and, per landmark in view, a 10% chance of one false detection drawn
    /// uniformly over the 20 m disc.
    Clutter,
}

impl FromStr for Scenario {
    type Err = SimError;

    /// `classroom`, `loop`, `clutter`, `city` or `city:N` (N landmarks).
    fn from_str(s: &str) -> Result<Self> {
        match s.split_once(':') {
            None => match s {
                "classroom" => Ok(Scenario::Classroom),
                "loop" => Ok(Scenario::Loop),
                "clutter" => Ok(Scenario::Clutter),
                "city" => Ok(Scenario::City {
                    landmarks: CITY_DEFAULT_LANDMARKS,
                }),
                _ => Err(SimError::unknown("scenario", s, Scenario::NAMES)),
            },
            Some(("city", n)) => n
                .parse::<usize>()
                .map(|landmarks| Scenario::City { landmarks })
                .map_err(|e| SimError::invalid("scenario", format!("city:{n}: landmark count {e}"))),
            Some(_) => Err(SimError::invalid(
                "scenario",
                format!("`{s}`: only `city` takes a parameter (city:LANDMARKS)"),
            )),
        }
    }
}

impl std::fmt::Display for Scenario {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Scenario::Classroom => write!(f, "classroom"),
            Scenario::Loop => write!(f, "loop"),
            Scenario::City { landmarks } => write!(f, "city:{landmarks}"),
            Scenario::Clutter => write!(f, "clutter"),
        }
    }
}

impl Scenario {
    /// Every scenario name accepted by [`Scenario::from_str`], for help texts.
    pub const NAMES: &'static [&'static str] = &["classroom", "loop", "clutter", "city[:LANDMARKS]"];

    /// Simulate this scenario with `seed`. The log's metadata names the scenario and seed.
    pub fn generate(&self, seed: u64) -> Result<Log> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut log = match *self {
            Scenario::Classroom => classroom(&mut rng)?,
            Scenario::Loop => loop_simulation(false)?.run(&mut loop_driver(), &mut rng)?.log,
            Scenario::Clutter => loop_simulation(true)?.run(&mut loop_driver(), &mut rng)?.log,
            Scenario::City { landmarks } => city(landmarks, &mut rng)?,
        };
        log.metadata.name = self.to_string();
        log.metadata.source = format!("slam-sim scenario `{self}`, seed {seed}");
        log.metadata.extra.insert("seed".into(), seed.to_string());
        Ok(log)
    }
}

fn gaussian_robot(motion: MotionModelKind, sigma: Vec<f64>) -> Robot {
    Robot {
        motion,
        control_noise: Noise::Gaussian { sigma },
        noise_on: ControlNoiseOn::Recorded,
    }
}

fn range_bearing_sensor(sigma_range: f64, sigma_bearing: f64, visibility: Visibility) -> Result<Sensor> {
    Ok(Sensor {
        model: MeasurementModelKind::RangeBearing(RangeBearing::new(sigma_range, sigma_bearing)?),
        noise: Noise::Gaussian {
            sigma: vec![sigma_range, sigma_bearing],
        },
        visibility,
        miss_probability: 0.0,
        clutter_probability: 0.0,
        known_association: true,
    })
}

fn loop_simulation(clutter: bool) -> Result<Simulation> {
    let (sigma_v, sigma_omega) = (0.5, 10f64.to_radians());
    let points: Vec<Point2> = LOOP_LANDMARKS.iter().map(|&(x, y)| Point2::new(x, y)).collect();
    let mut sensor = range_bearing_sensor(
        0.3,
        2f64.to_radians(),
        Visibility::Disc {
            max_range: 20.0,
            field_of_view: 2.0 * PI,
        },
    )?;
    if clutter {
        sensor.known_association = false;
        sensor.miss_probability = 0.1;
        sensor.clutter_probability = 0.1;
    }
    Ok(Simulation {
        world: World::given(&points)?,
        robot: gaussian_robot(
            MotionModelKind::Velocity(VelocityMotion::new(sigma_v, sigma_omega)?),
            vec![sigma_v, sigma_omega],
        ),
        sensor,
        initial_pose: Pose2::identity(),
        sensing: Sensing::AfterEachMove,
    })
}

fn loop_driver() -> Replay {
    Replay(vec![
        Control::Velocity {
            v: 1.0,
            omega: 0.1,
            dt: 0.1
        };
        500
    ])
}

/// The classroom driver: 19 moves of length 20 along a heading kept until a move would
/// leave the world, then redrawn uniformly in [0, 2 pi).
struct ClassroomDriver {
    heading: Option<f64>,
    last_k: Option<usize>,
}

const CLASSROOM_SIZE: f64 = 100.0;
const CLASSROOM_MOVES: usize = 19;
const CLASSROOM_STEP: f64 = 20.0;

impl Driver for ClassroomDriver {
    fn command(&mut self, k: usize, _pose: &Pose2, rng: &mut ChaCha8Rng) -> Option<Control> {
        if k >= CLASSROOM_MOVES {
            return None;
        }
        if self.heading.is_none() || self.last_k == Some(k) {
            self.heading = Some(2.0 * PI * rng.random::<f64>());
        }
        self.last_k = Some(k);
        let h = self.heading.unwrap_or(0.0);
        Some(Control::Translation {
            dx: CLASSROOM_STEP * h.cos(),
            dy: CLASSROOM_STEP * h.sin(),
        })
    }
    fn accepts(&self, next: &Pose2) -> bool {
        (0.0..=CLASSROOM_SIZE).contains(&next.x) && (0.0..=CLASSROOM_SIZE).contains(&next.y)
    }
}

/// Worlds tried before the classroom scenario gives up on seeing every landmark.
const CLASSROOM_WORLD_TRIES: usize = 1000;

fn classroom(rng: &mut ChaCha8Rng) -> Result<Log> {
    let noise = Noise::Uniform {
        half_width: vec![2.0, 2.0],
    };
    let sigma = noise.standard_deviations();
    let sensor = Sensor {
        model: measurement_model_for(MeasurementModelKind::WorldOffset(WorldOffset::new(1.0, 1.0)?), &noise)?,
        noise: noise.clone(),
        visibility: Visibility::Square { half_width: 50.0 },
        miss_probability: 0.0,
        clutter_probability: 0.0,
        known_association: true,
    };
    let robot = Robot {
        motion: MotionModelKind::WorldTranslation(WorldTranslation::new(sigma[0], sigma[1])?),
        control_noise: noise,
        noise_on: ControlNoiseOn::Truth,
    };
    for _ in 0..CLASSROOM_WORLD_TRIES {
        let simulation = Simulation {
            world: World::uniform_integer(5, 100, rng)?,
            robot: robot.clone(),
            sensor: sensor.clone(),
            initial_pose: Pose2::new(50.0, 50.0, 0.0),
            sensing: Sensing::BeforeEachMove,
        };
        let run = simulation.run(
            &mut ClassroomDriver {
                heading: None,
                last_k: None,
            },
            rng,
        )?;
        if run.detected.len() == simulation.world.landmarks.len() {
            return Ok(run.log);
        }
    }
    Err(SimError::invalid(
        "classroom scenario",
        format!("no world in {CLASSROOM_WORLD_TRIES} tries had every landmark seen"),
    ))
}

/// City street spacing, metres.
const CITY_BLOCK: f64 = 20.0;
/// Landmarks per metre of street.
const CITY_DENSITY: f64 = 0.5;
/// Lateral offset of the trees from the street centreline, metres.
const CITY_TREE_OFFSET: f64 = 3.0;
/// Largest accepted city size.
const CITY_MAX_LANDMARKS: usize = 1_000_000;

/// The number of blocks per side `k` of a city with `landmarks` trees: the smallest with
/// `CITY_DENSITY * street length >= landmarks`, street length `2 (k + 1) k B`.
pub fn city_blocks(landmarks: usize) -> usize {
    let mut k = 1usize;
    while CITY_DENSITY * 2.0 * ((k + 1) * k) as f64 * CITY_BLOCK < landmarks as f64 {
        k += 1;
    }
    k
}

fn city(landmarks: usize, rng: &mut ChaCha8Rng) -> Result<Log> {
    if landmarks == 0 || landmarks > CITY_MAX_LANDMARKS {
        return Err(SimError::invalid(
            "city landmarks",
            format!("{landmarks} is not in 1..={CITY_MAX_LANDMARKS}"),
        ));
    }
    let k = city_blocks(landmarks);
    let side = k as f64 * CITY_BLOCK;
    let streets = k + 1;
    let total = 2.0 * streets as f64 * side;
    let points: Vec<Point2> = (0..landmarks)
        .map(|i| {
            let s = total * rng.random::<f64>();
            let street = ((s / side) as usize).min(2 * streets - 1);
            let along = s - street as f64 * side;
            let lateral = if i % 2 == 0 {
                CITY_TREE_OFFSET
            } else {
                -CITY_TREE_OFFSET
            };
            let line = (street % streets) as f64 * CITY_BLOCK;
            if street < streets {
                Point2::new(along, line + lateral)
            } else {
                Point2::new(line + lateral, along)
            }
        })
        .collect();
    let (sigma_v, sigma_omega) = (0.1, 1f64.to_radians());
    let simulation = Simulation {
        world: World::given(&points)?,
        robot: gaussian_robot(
            MotionModelKind::Velocity(VelocityMotion::new(sigma_v, sigma_omega)?),
            vec![sigma_v, sigma_omega],
        ),
        sensor: range_bearing_sensor(
            0.1,
            1f64.to_radians(),
            Visibility::Disc {
                max_range: 10.0,
                field_of_view: PI,
            },
        )?,
        initial_pose: Pose2::identity(),
        sensing: Sensing::AfterEachMove,
    };
    let mut log = simulation.run(&mut Replay(city_route(k)), rng)?.log;
    log.metadata.extra.insert("blocks_per_side".into(), k.to_string());
    log.metadata.extra.insert("landmarks".into(), landmarks.to_string());
    Ok(log)
}

/// The intersections the city route visits: a serpentine over the east-west streets, then
/// one over the north-south streets back.
fn city_waypoints(k: usize) -> Vec<Point2> {
    let b = CITY_BLOCK;
    let side = k as f64 * b;
    let mut points = Vec::with_capacity(4 * (k + 1));
    for j in 0..=k {
        let y = j as f64 * b;
        let (x0, x1) = if j % 2 == 0 { (0.0, side) } else { (side, 0.0) };
        points.push(Point2::new(x0, y));
        points.push(Point2::new(x1, y));
    }
    let end_x = if k % 2 == 0 { k } else { 0 };
    let columns: Vec<usize> = if end_x == k {
        (0..=k).rev().collect()
    } else {
        (0..=k).collect()
    };
    for (n, i) in columns.into_iter().enumerate() {
        let x = i as f64 * b;
        let (y0, y1) = if n % 2 == 0 { (side, 0.0) } else { (0.0, side) };
        points.push(Point2::new(x, y0));
        points.push(Point2::new(x, y1));
    }
    points.dedup();
    points
}

/// Velocity controls that drive through the city waypoints from the origin heading east:
/// turn on the spot, then drive straight, at the city's speed and dt.
fn city_route(k: usize) -> Vec<Control> {
    const SPEED: f64 = 2.0;
    const DT: f64 = 0.5;
    const TURN_RATE: f64 = PI / 4.0;
    let mut controls = Vec::new();
    let mut heading = 0.0;
    let points = city_waypoints(k);
    for pair in points.windows(2) {
        let d = pair[1] - pair[0];
        let turn = wrap_angle(d.y.atan2(d.x) - heading);
        if turn.abs() > 1e-9 {
            let n = (turn.abs() / (TURN_RATE * DT)).ceil().max(1.0);
            let omega = turn / (n * DT);
            controls.extend(std::iter::repeat_n(
                Control::Velocity { v: 0.0, omega, dt: DT },
                n as usize,
            ));
            heading = wrap_angle(heading + turn);
        }
        let length = d.norm();
        let n = (length / (SPEED * DT)).round().max(1.0);
        let v = length / (n * DT);
        controls.extend(std::iter::repeat_n(
            Control::Velocity { v, omega: 0.0, dt: DT },
            n as usize,
        ));
    }
    controls
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_rejected() {
        for name in ["classroom", "loop", "clutter", "city:250"] {
            assert_eq!(name.parse::<Scenario>().unwrap().to_string(), name);
        }
        assert_eq!("city".parse::<Scenario>().unwrap(), Scenario::City { landmarks: 1000 });
        let err = "lop".parse::<Scenario>().unwrap_err().to_string();
        assert!(err.contains("lop") && err.contains("classroom"), "{err}");
        assert!("city:many".parse::<Scenario>().is_err());
        assert!("loop:3".parse::<Scenario>().is_err());
    }

    #[test]
    fn city_route_stays_on_the_streets_and_returns_to_a_corner() {
        for k in [1, 2, 3, 6] {
            let motion = VelocityMotion::new(0.1, 0.1).unwrap();
            let mut pose = Pose2::identity();
            for c in city_route(k) {
                pose = slam_core::MotionModel::predict(&motion, &pose, &c).unwrap();
                let on_row = (pose.y / CITY_BLOCK - (pose.y / CITY_BLOCK).round()).abs() < 1e-6;
                let on_col = (pose.x / CITY_BLOCK - (pose.x / CITY_BLOCK).round()).abs() < 1e-6;
                assert!(on_row || on_col, "k = {k}: off the streets at {pose:?}");
            }
            assert!(pose.translation().norm() < 1e-6 || (pose.x - k as f64 * CITY_BLOCK).abs() < 1e-6);
        }
    }

    #[test]
    fn city_block_count_gives_the_requested_density() {
        for n in [100, 1000, 10_000, 100_000] {
            let k = city_blocks(n);
            let length = |k: usize| 2.0 * ((k + 1) * k) as f64 * CITY_BLOCK;
            assert!(CITY_DENSITY * length(k) >= n as f64);
            assert!(k == 1 || CITY_DENSITY * length(k - 1) < n as f64);
        }
    }
}
