//! Check 1b of `cargo xtask verify`: the incremental smoother against the batch
//! least-squares solution on the linear-Gaussian classroom world.

use slam::core::{BoxError, Estimate};
use slam::graph::linear::OmegaXi2d;
use slam::sim::Scenario;

use super::{CheckResult, ekf_means, relative_difference, worst_over_seeds};

/// A linear factor of 2-D points, `e = x_to - x_from - z` (`e = x_to - z` without `from`):
/// the classroom world's odometry, observations and prior as graph factors.
#[derive(Debug)]
struct PointDifference {
    from: Option<slam::graph::PointKey>,
    to: slam::graph::PointKey,
    z: nalgebra::Vector2<f64>,
}

impl slam::graph::FactorModel for PointDifference {
    fn keys(&self) -> Vec<slam::graph::Key> {
        self.from.iter().chain([&self.to]).map(|&k| k.into()).collect()
    }
    fn dim(&self) -> usize {
        2
    }
    fn linearize(
        &self,
        vars: &slam::graph::Vars<'_>,
        out: &mut slam::graph::Linearization<'_>,
    ) -> slam::graph::Result<()> {
        let last = vars.len() - 1;
        let to = vars.get::<slam::core::Point2>(last)?.coords;
        let from = match self.from {
            Some(_) => vars.get::<slam::core::Point2>(0)?.coords,
            None => nalgebra::Vector2::zeros(),
        };
        out.set_error(&(to - from - self.z))?;
        if self.from.is_some() {
            out.set_jacobian(0, &(-nalgebra::Matrix2::<f64>::identity()))?;
        }
        out.set_jacobian(last, &nalgebra::Matrix2::<f64>::identity())
    }
}

/// Check 1b: in the linear-Gaussian classroom world the incremental smoother (iSAM2 at
/// exact settings: relinearize what moved and back-substitute everywhere, every update),
/// fed pose by pose, ends at the batch least-squares solution (Omega/Xi): its final pose
/// and every landmark.
pub fn incremental_equals_batch(seeds: u64) -> CheckResult {
    use slam::core::{Control, EstimatedLandmark, EstimatedPose, LandmarkId, MeasurementModelKind, MotionModelKind};
    use slam::graph::{Factor, IncrementalParams, IncrementalSmoother, Information, PointKey, Values};
    let name = "incremental (iSAM2) = batch Omega/Xi (classroom, linear-Gaussian)";
    let exact = IncrementalParams {
        relinearize_threshold: 0.0,
        relinearize_skip: 1,
        wildfire_threshold: 0.0,
    };
    worst_over_seeds(name, seeds, |seed| {
        let mut log = Scenario::Classroom.generate(seed)?;
        log.initial_covariance = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 0.0));
        let (MotionModelKind::WorldTranslation(motion), MeasurementModelKind::WorldOffset(sensor)) =
            (log.motion, log.measurement)
        else {
            return Err("the classroom world is no longer linear".into());
        };
        let factor = |from, to, z: nalgebra::Vector2<f64>, sx: f64, sy: f64| -> Result<Factor, BoxError> {
            let info =
                nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[sx.powi(-2), sy.powi(-2)]));
            let model = std::sync::Arc::new(PointDifference { from, to, z });
            Ok(Factor::custom(
                model,
                Information::from_upper_matrix(&info, "classroom")?,
            )?)
        };
        let landmark = |id: LandmarkId| PointKey(1_000_000 + id.0 as u64);
        let mut smoother = IncrementalSmoother::new(exact)?;
        let p0 = nalgebra::Vector2::new(log.initial_pose.x, log.initial_pose.y);
        let mut values = Values::new();
        values.insert(PointKey(0), slam::core::Point2::from(p0));
        smoother.update(vec![factor(None, PointKey(0), p0, 1.0, 1.0)?], &values)?;
        let mut pose = 0u64;
        let mut position = p0;
        for step in &log.steps {
            let (mut factors, mut values) = (Vec::new(), Values::new());
            if let Some(Control::Translation { dx, dy }) = step.control {
                let z = nalgebra::Vector2::new(dx, dy);
                position += z;
                values.insert(PointKey(pose + 1), slam::core::Point2::from(position));
                factors.push(factor(
                    Some(PointKey(pose)),
                    PointKey(pose + 1),
                    z,
                    motion.sigma_x,
                    motion.sigma_y,
                )?);
                pose += 1;
            }
            for o in &step.observations {
                let id = o.id.ok_or("a classroom observation without an id")?;
                let key = landmark(id);
                let z = nalgebra::Vector2::new(o.z[0], o.z[1]);
                if smoother.estimate_of(key.into()).is_none() && !values.contains(key.into()) {
                    values.insert(key, slam::core::Point2::from(position + z));
                }
                factors.push(factor(Some(PointKey(pose)), key, z, sensor.sigma_x, sensor.sigma_y)?);
            }
            smoother.update(factors, &values)?;
        }
        // The smoother's final pose and landmarks as an estimate.
        let estimate = smoother.estimate();
        let point = |k: PointKey| {
            estimate
                .get(k)
                .ok_or_else(|| BoxError::from(format!("no value of {k}")))
        };
        let last = point(PointKey(pose))?;
        let landmarks = estimate
            .points()
            .filter(|(k, _)| k.0 >= 1_000_000)
            .map(|(k, p)| EstimatedLandmark {
                id: LandmarkId((k.0 - 1_000_000) as usize),
                position: p,
                covariance: None,
            })
            .collect();
        let incremental = Estimate {
            backend: "incremental".into(),
            poses: vec![EstimatedPose {
                time: 0.0,
                pose: slam::core::Pose2::new(last.x, last.y, log.initial_pose.theta),
                covariance: None,
            }],
            landmarks,
        };
        let batch = OmegaXi2d::from_log(&log)?.estimate(log.initial_pose.theta);
        let (a, b) = (
            ekf_means(&incremental).ok_or("no incremental pose")?,
            ekf_means(&batch).ok_or("no Omega/Xi pose")?,
        );
        if a.len() != b.len() {
            return Err(format!("incremental has {} numbers, Omega/Xi {}", a.len(), b.len()).into());
        }
        Ok(relative_difference(&a, &b))
    })
}
