//! Property tests of the SE(2) group identities.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use nalgebra::Vector3;
use proptest::prelude::*;
use slam_core::Pose2;
use std::f64::consts::PI;

fn pose() -> impl Strategy<Value = Pose2> {
    (-100.0f64..100.0, -100.0f64..100.0, -PI..=PI).prop_map(|(x, y, t)| Pose2::new(x, y, t))
}

fn close(a: &Pose2, b: &Pose2, tol: f64) -> bool {
    a.vector_difference(b).norm() < tol
}

proptest! {
    #[test]
    fn exp_of_log_is_identity(t in pose()) {
        prop_assert!(close(&Pose2::exp(&t.log()), &t, 1e-9), "{:?} vs {:?}", Pose2::exp(&t.log()), t);
    }

    #[test]
    fn log_of_exp_is_identity(vx in -10.0f64..10.0, vy in -10.0f64..10.0, w in -3.1f64..3.1) {
        let xi = Vector3::new(vx, vy, w);
        prop_assert!((Pose2::exp(&xi).log() - xi).norm() < 1e-9);
    }

    #[test]
    fn compose_with_inverse_is_identity(t in pose()) {
        prop_assert!(close(&(t * t.inverse()), &Pose2::identity(), 1e-9));
        prop_assert!(close(&(t.inverse() * t), &Pose2::identity(), 1e-9));
    }

    #[test]
    fn between_recovers_the_increment(a in pose(), d in pose()) {
        prop_assert!(close(&a.between(&(a * d)), &d, 1e-9));
    }

    #[test]
    fn composition_is_associative(a in pose(), b in pose(), c in pose()) {
        prop_assert!(close(&((a * b) * c), &(a * (b * c)), 1e-8));
    }

    #[test]
    fn transforms_are_inverse(t in pose(), x in -50.0f64..50.0, y in -50.0f64..50.0) {
        let p = slam_core::Point2::new(x, y);
        prop_assert!((t.transform_to(&t.transform_from(&p)) - p).norm() < 1e-9);
        prop_assert!(((t * p) - t.transform_from(&p)).norm() == 0.0);
    }

    #[test]
    fn heading_is_always_wrapped(a in pose(), b in pose()) {
        let c = a * b;
        prop_assert!(c.theta > -PI && c.theta <= PI);
    }
}
