//! A user's own factor: a GPS fix `z` of an antenna at lever arm `a` in the body frame of an
//! SE(2) pose, `e = t + R(theta) a - z`. `cargo run -p slam-graph --example custom_factor`
//!
//! 1. Implement [`FactorModel`]: `keys`, `dim` and `linearize`, which writes the error and one
//!    Jacobian per variable with respect to its tangent step (SE(2): `(dx, dy, dtheta)` added).
//! 2. Wrap it with [`Factor::custom`] and an [`Information`]; robust kernels and optimizers apply.
//! 3. Check its Jacobians against central differences with [`conformance::check_factor`].
use nalgebra::{Matrix2x3, Vector2};
use slam_core::Pose2;
use slam_graph::{Factor, FactorModel, Graph, Information, Key, Linearization, PoseKey, Values, Vars, conformance};
use slam_graph::{LevenbergMarquardt, Optimizer, OptimizerParams};

/// A GPS fix: the pose, the antenna's lever arm `a` in the body frame, the measured antenna position `z`.
#[derive(Debug)]
pub struct GpsFix(pub PoseKey, pub Vector2<f64>, pub Vector2<f64>);

impl FactorModel for GpsFix {
    fn keys(&self) -> Vec<Key> {
        vec![Key::Pose(self.0)]
    }
    fn dim(&self) -> usize {
        2
    }
    fn linearize(&self, vars: &Vars<'_>, out: &mut Linearization<'_>) -> slam_graph::Result<()> {
        let (x, GpsFix(_, a, z)) = (vars.get::<Pose2>(0)?, self);
        let ra = x.rotation() * a;
        out.set_error(&(x.translation() + ra - z))?;
        // d e / d(dx, dy, dtheta) = [I, dR/dtheta a] with dR/dtheta a = (-(R a).y, (R a).x); a no-op
        // unless `out.wants_jacobians()` (check that first when a Jacobian is costly).
        out.set_jacobian(0, &Matrix2x3::new(1.0, 0.0, -ra.y, 0.0, 1.0, ra.x))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (lever, gps) = (Vector2::new(0.5, 0.2), Information::isotropic(2, 0.5, "gps")?);
    let odometry = Information::isotropic(3, 0.05, "odometry")?;
    let arc = |a: f64| Pose2::new(4.0 * a.sin(), 4.0 * (1.0 - a.cos()), a);
    let truth: Vec<Pose2> = (0..8).map(|i| arc(0.5 * f64::from(i))).collect();
    let (mut graph, mut values) = (Graph::new(), Values::new());
    for (i, x) in (0..).zip(&truth) {
        values.insert(PoseKey(i), Pose2::new(x.x + 0.3, x.y - 0.2, x.theta + 0.1)); // a poor initial guess
        if i > 0 {
            let z = truth[i as usize - 1].between(x);
            graph.add_factor(Factor::between(PoseKey(i - 1), PoseKey(i), z, odometry.clone())?);
        }
        if i % 2 == 0 {
            let z = x.translation() + x.rotation() * lever; // exact, for the demonstration
            let factor = Factor::custom(std::sync::Arc::new(GpsFix(PoseKey(i), lever, z)), gps.clone())?;
            conformance::check_factor("GPS fix", &factor, &values, 1e-6)?;
            graph.add_factor(factor);
        }
    }
    let r = LevenbergMarquardt::new(OptimizerParams::default()).optimize(&graph, values)?;
    println!("{} iterations: {}", r.iterations, r.termination);
    for ((k, x), t) in r.values.poses().zip(&truth) {
        let e = (x.translation() - t.translation()).norm();
        println!("{k}: x {:.4} y {:.4} theta {:.4} (error {e:.1e})", x.x, x.y, x.theta);
    }
    Ok(())
}
