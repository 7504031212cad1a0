//! A landmark observation through any [`MeasurementModel`], the crate's or a user's: the
//! factor the graph front end uses for a sensor it has no dedicated factor for.

use std::sync::Arc;

use nalgebra::Vector2;
use slam_core::{MeasurementModel, Point2, Pose2};

use crate::error::{GraphError, Result};
use crate::factor::{FactorModel, Linearization, Vars};
use crate::key::{Key, PointKey, PoseKey};

/// The observation `z` of point `point` from pose `pose` by `model`: error
/// `e = -(z (-) h(x, l))`, the negated innovation (angles wrapped by the model), so
/// `de/dx = H_x` and `de/dl = H_l`, the model's Jacobians. SE(2) poses retract on
/// `R^2 x SO(2)` ([`crate::variable`]), the coordinates slam-core's Jacobians are in, so
/// they are the tangent Jacobians as they are.
#[derive(Debug, Clone)]
pub struct SensorFactor {
    model: Arc<dyn MeasurementModel>,
    pose: PoseKey,
    point: PointKey,
    z: Vector2<f64>,
}

impl SensorFactor {
    /// The factor of measurement `z` of `point` from `pose`.
    pub fn new(model: Arc<dyn MeasurementModel>, pose: PoseKey, point: PointKey, z: Vector2<f64>) -> Self {
        Self { model, pose, point, z }
    }
}

impl FactorModel for SensorFactor {
    fn keys(&self) -> Vec<Key> {
        vec![Key::Pose(self.pose), Key::Point(self.point)]
    }
    fn dim(&self) -> usize {
        2
    }
    fn linearize(&self, vars: &Vars<'_>, out: &mut Linearization<'_>) -> Result<()> {
        let (pose, point) = (vars.get::<Pose2>(0)?, vars.get::<Point2>(1)?);
        let lin = self.model.linearize(pose, point).map_err(|source| GraphError::Core {
            what: "sensor factor",
            source,
        })?;
        out.set_error(&-self.model.innovation(&self.z, &lin.z))?;
        out.set_jacobian(0, &lin.jac_pose)?;
        out.set_jacobian(1, &lin.jac_landmark)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Factor, Information, Values};
    use slam_core::RangeBearing;

    #[test]
    fn the_sensor_factor_of_range_bearing_is_the_range_bearing_factor() {
        let rb = RangeBearing::with_offset(0.2, 0.01, Pose2::new(0.5, 0.1, 0.05)).unwrap();
        let info = Information::point(&rb.noise().try_inverse().unwrap(), "rb").unwrap();
        let (pose, point) = (PoseKey(1), PointKey(2));
        let z = Vector2::new(7.0, 0.4);
        let generic = Factor::custom(Arc::new(SensorFactor::new(Arc::new(rb), pose, point, z)), info.clone()).unwrap();
        let dedicated = Factor::range_bearing_from(pose, point, z[0], z[1], rb.sensor_offset, info).unwrap();
        let mut values = Values::new();
        values.insert(pose, Pose2::new(1.0, 2.0, 0.3));
        values.insert(point, Point2::new(6.0, 6.5));
        let (a, b) = (generic.chi2(&values).unwrap(), dedicated.chi2(&values).unwrap());
        assert!((a - b).abs() <= 1e-12 * b.max(1.0), "{a} vs {b}");
        crate::conformance::check_factor("sensor factor", &generic, &values, 1e-6).unwrap();
    }
}
