//! A simulated landmark sensor: visibility, noise, misses, clutter and association.

use std::f64::consts::{PI, SQRT_2};

use rand::{Rng, RngExt};
use slam_core::{LandmarkId, MeasurementModel, MeasurementModelKind, Observation, Point2, Pose2, wrap_angle};

use crate::error::{Result, SimError};
use crate::noise::Noise;
use crate::world::{GridIndex, World};

/// Which landmarks the sensor can see.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Visibility {
    /// Within `max_range` of the robot and within `field_of_view / 2` of its heading
    /// (`field_of_view = 2 pi` sees all around), judged on the true landmark position.
    Disc {
        /// Maximum range, metres.
        max_range: f64,
        /// Full opening angle, radians, in (0, 2 pi].
        field_of_view: f64,
    },
    /// Both components of the *noisy* measurement within `half_width` (the classroom
    /// exercise's `|dx| <= 50 and |dy| <= 50` test on the measured offsets).
    Square {
        /// Half side of the square, metres.
        half_width: f64,
    },
}

/// A simulated sensor: a measurement model, its noise, what it sees, how often it misses a
/// landmark and how often it reports a false one, and whether it reports true ids.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    /// The measurement function (the log's measurement model).
    pub model: MeasurementModelKind,
    /// Noise added to each true measurement (angular components are re-wrapped).
    pub noise: Noise,
    /// Which landmarks are in view.
    pub visibility: Visibility,
    /// Probability that a landmark in view is not reported.
    pub miss_probability: f64,
    /// Probability, per landmark in view, of one extra false detection drawn uniformly over
    /// the visible region (so 0.1 gives about 10% false detections when misses are rare).
    pub clutter_probability: f64,
    /// Whether observations carry the true landmark id (`false`: `None`, unknown association).
    /// False detections never carry an id.
    pub known_association: bool,
}

/// One scan: the observations, in random order, and which landmarks were truly detected.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// The reported observations (true detections and clutter).
    pub observations: Vec<Observation>,
    /// Ids of the landmarks behind the true detections.
    pub detected: Vec<LandmarkId>,
}

impl Sensor {
    /// Check the probabilities, the visibility and the noise dimension.
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.noise.validate("measurement noise", 2)?;
        for (what, p) in [
            ("miss probability", self.miss_probability),
            ("clutter probability", self.clutter_probability),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(SimError::invalid(what, format!("{p} is not in [0, 1]")));
            }
        }
        let ok = match self.visibility {
            Visibility::Disc {
                max_range,
                field_of_view,
            } => max_range.is_finite() && max_range > 0.0 && field_of_view > 0.0 && field_of_view <= 2.0 * PI,
            Visibility::Square { half_width } => half_width.is_finite() && half_width > 0.0,
        };
        if !ok {
            return Err(SimError::invalid("sensor visibility", format!("{:?}", self.visibility)));
        }
        Ok(())
    }

    /// The radius around the robot that holds every landmark this sensor can report.
    pub fn reach(&self) -> f64 {
        match self.visibility {
            Visibility::Disc { max_range, .. } => max_range,
            Visibility::Square { half_width } => {
                let noise = self.noise.standard_deviations().into_iter().fold(0.0, f64::max);
                (half_width + 8.0 * noise) * SQRT_2
            }
        }
    }

    /// Sense the world from `pose`. `index` must index `world` (see [`World::index`]).
    pub fn scan<R: Rng + ?Sized>(&self, pose: &Pose2, world: &World, index: &GridIndex, rng: &mut R) -> Result<Scan> {
        let mut observations = Vec::new();
        let mut detected = Vec::new();
        let mut in_view = 0usize;
        for i in index.near(&pose.position(), self.reach()) {
            let landmark = &world.landmarks[i];
            if !self.in_disc(pose, &landmark.position) {
                continue;
            }
            let z = self.noisy(self.model.predict(pose, &landmark.position)?, rng);
            if !self.measured_in_view(&z) {
                continue;
            }
            in_view += 1;
            if rng.random::<f64>() < self.miss_probability {
                continue;
            }
            // A real sensor reports no negative range, which additive noise can give next to
            // a landmark: such a draw is a miss (after the same random draws as any other, so
            // the rest of the run is unchanged).
            if self.model.check_measurement(&z).is_err() {
                continue;
            }
            detected.push(landmark.id);
            observations.push(Observation {
                z,
                id: self.known_association.then_some(landmark.id),
            });
        }
        for _ in 0..in_view {
            if rng.random::<f64>() < self.clutter_probability {
                let false_point = self.random_visible_point(pose, rng);
                let z = self.model.predict(pose, &false_point)?;
                let at = rng.random_range(0..=observations.len());
                observations.insert(at, Observation { z, id: None });
            }
        }
        Ok(Scan { observations, detected })
    }

    fn in_disc(&self, pose: &Pose2, landmark: &Point2) -> bool {
        match self.visibility {
            Visibility::Disc {
                max_range,
                field_of_view,
            } => {
                let q = pose.transform_to(landmark);
                q.coords.norm() <= max_range && q.y.atan2(q.x).abs() <= 0.5 * field_of_view
            }
            Visibility::Square { .. } => true,
        }
    }

    fn measured_in_view(&self, z: &nalgebra::Vector2<f64>) -> bool {
        match self.visibility {
            Visibility::Square { half_width } => z[0].abs() <= half_width && z[1].abs() <= half_width,
            Visibility::Disc { .. } => true,
        }
    }

    fn noisy<R: Rng + ?Sized>(&self, z: nalgebra::Vector2<f64>, rng: &mut R) -> nalgebra::Vector2<f64> {
        let e = self.noise.sample(rng);
        let mut out = nalgebra::Vector2::new(z[0] + e[0], z[1] + e[1]);
        for &k in self.model.angular_components() {
            out[k] = wrap_angle(out[k]);
        }
        out
    }

    /// A point drawn uniformly (by area) from the visible region around `pose`.
    fn random_visible_point<R: Rng + ?Sized>(&self, pose: &Pose2, rng: &mut R) -> Point2 {
        match self.visibility {
            Visibility::Disc {
                max_range,
                field_of_view,
            } => {
                let r = max_range * rng.random::<f64>().sqrt();
                let b = field_of_view * (rng.random::<f64>() - 0.5);
                pose.transform_from(&Point2::new(r * b.cos(), r * b.sin()))
            }
            Visibility::Square { half_width } => Point2::new(
                pose.x + half_width * (2.0 * rng.random::<f64>() - 1.0),
                pose.y + half_width * (2.0 * rng.random::<f64>() - 1.0),
            ),
        }
    }
}
