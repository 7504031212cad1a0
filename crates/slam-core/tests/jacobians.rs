//! Every analytic Jacobian of slam-core against central finite differences, with the one
//! shared checker (`slam_core::numdiff::check_jacobian`), on random poses that include
//! headings within 1e-3 of +-pi.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use nalgebra::{DVector, Matrix3, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slam_core::numdiff::check_jacobian;
use slam_core::*;
use std::f64::consts::PI;

const TOL: f64 = 1e-6;

fn random_poses(n: usize, seed: u64) -> Vec<Pose2> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut poses = vec![
        Pose2::new(1.0, -2.0, PI - 1e-3),
        Pose2::new(-3.0, 0.5, -PI + 1e-3),
        Pose2::new(0.0, 0.0, 0.0),
    ];
    for _ in 0..n {
        poses.push(Pose2::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(-PI..PI),
        ));
    }
    poses
}

fn pose_of(v: &DVector<f64>, offset: usize) -> Pose2 {
    Pose2::new(v[offset], v[offset + 1], v[offset + 2])
}

fn concat(parts: &[&[f64]]) -> DVector<f64> {
    DVector::from_vec(parts.iter().flat_map(|p| p.iter().copied()).collect())
}

fn dv(p: &Pose2) -> DVector<f64> {
    DVector::from_column_slice(&pv(p))
}

fn pv(p: &Pose2) -> [f64; 3] {
    [p.x, p.y, p.theta]
}

fn hstack(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> nalgebra::DMatrix<f64> {
    let mut m = nalgebra::DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut((0, a.ncols()), b.shape()).copy_from(b);
    m
}

use slam_core::numdiff::to_dmatrix as d;

#[test]
fn pose_group_operation_jacobians() {
    let poses = random_poses(40, 1);
    for pair in poses.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let x = concat(&[&pv(&a), &pv(&b)]);

        let (_, ja, jb) = a.compose_with_jacobians(&b);
        check_jacobian(
            "compose",
            |v| dv(&pose_of(v, 0).compose(&pose_of(v, 3))),
            &x,
            &[2],
            &hstack(&d(&ja), &d(&jb)),
            TOL,
        )
        .unwrap();

        let (_, ja, jb) = a.between_with_jacobians(&b);
        check_jacobian(
            "between",
            |v| dv(&pose_of(v, 0).between(&pose_of(v, 3))),
            &x,
            &[2],
            &hstack(&d(&ja), &d(&jb)),
            TOL,
        )
        .unwrap();

        let (_, ji) = a.inverse_with_jacobian();
        check_jacobian(
            "inverse",
            |v| dv(&pose_of(v, 0).inverse()),
            &DVector::from_column_slice(&pv(&a)),
            &[2],
            &ji,
            TOL,
        )
        .unwrap();

        let p = Point2::new(b.x, b.y);
        let xp = concat(&[&pv(&a), &[p.x, p.y]]);
        let (_, jp, jl) = a.transform_from_with_jacobians(&p);
        check_jacobian(
            "transform_from",
            |v| DVector::from_column_slice(pose_of(v, 0).transform_from(&Point2::new(v[3], v[4])).coords.as_slice()),
            &xp,
            &[],
            &hstack(&d(&jp), &d(&jl)),
            TOL,
        )
        .unwrap();
        let (_, jp, jl) = a.transform_to_with_jacobians(&p);
        check_jacobian(
            "transform_to",
            |v| DVector::from_column_slice(pose_of(v, 0).transform_to(&Point2::new(v[3], v[4])).coords.as_slice()),
            &xp,
            &[],
            &hstack(&d(&jp), &d(&jl)),
            TOL,
        )
        .unwrap();
    }
}

#[test]
fn exp_and_log_jacobians() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut tangents: Vec<Vector3<f64>> = vec![
        Vector3::new(1.0, 2.0, 0.0),
        Vector3::new(1.0, -2.0, 1e-7),
        Vector3::new(-1.0, 0.3, 5e-5),
        Vector3::new(0.4, 2.0, PI - 1e-3),
        Vector3::new(0.4, 2.0, -PI + 1e-3),
    ];
    for _ in 0..40 {
        tangents.push(Vector3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            rng.random_range(-3.1..3.1),
        ));
    }
    for xi in &tangents {
        let (_, j) = Pose2::exp_with_jacobian(xi);
        check_jacobian(
            "exp",
            |v| dv(&Pose2::exp(&Vector3::new(v[0], v[1], v[2]))),
            &DVector::from_column_slice(xi.as_slice()),
            &[2],
            &j,
            TOL,
        )
        .unwrap();
        let pose = Pose2::exp(xi);
        let (_, j) = pose.log_with_jacobian();
        check_jacobian(
            "log",
            |v| DVector::from_column_slice(pose_of(v, 0).log().as_slice()),
            &DVector::from_column_slice(&pv(&pose)),
            &[2],
            &j,
            TOL,
        )
        .unwrap();
    }
}

fn controls_for(model: &MotionModelKind, rng: &mut ChaCha8Rng) -> Vec<Control> {
    let mut out = Vec::new();
    for k in 0..12 {
        let c = match model {
            MotionModelKind::OdometryIncrement(_) => Control::Odometry {
                dx: rng.random_range(-2.0..2.0),
                dy: rng.random_range(-1.0..1.0),
                dtheta: rng.random_range(-3.0..3.0),
            },
            MotionModelKind::RotTransRot(_) => Control::RotTransRot {
                rot1: rng.random_range(-3.0..3.0),
                trans: rng.random_range(0.0..2.0),
                rot2: rng.random_range(-3.0..3.0),
            },
            // Include straight-line motion (omega = 0 and 1e-9): the arc must stay exact.
            MotionModelKind::Velocity(_) => Control::Velocity {
                v: rng.random_range(-2.0..3.0),
                omega: match k {
                    0 => 0.0,
                    1 => 1e-9,
                    _ => rng.random_range(-2.0..2.0),
                },
                dt: rng.random_range(0.01..0.5),
            },
            MotionModelKind::Ackermann(_) => Control::Ackermann {
                speed: rng.random_range(0.0..6.0),
                steering: if k == 0 { 0.0 } else { rng.random_range(-0.5..0.5) },
                dt: rng.random_range(0.01..0.2),
            },
            MotionModelKind::WorldTranslation(_) => Control::Translation {
                dx: rng.random_range(-20.0..20.0),
                dy: rng.random_range(-20.0..20.0),
            },
        };
        out.push(c);
    }
    out
}

fn all_motion_models() -> Vec<MotionModelKind> {
    vec![
        MotionModelKind::OdometryIncrement(OdometryIncrement::new(0.1, 0.05, 0.02).unwrap()),
        MotionModelKind::RotTransRot(RotTransRotOdometry::new([0.1, 0.01, 0.05, 0.01]).unwrap()),
        MotionModelKind::Velocity(VelocityMotion::new(0.5, 10f64.to_radians()).unwrap()),
        MotionModelKind::Ackermann(AckermannMotion::new(2.83, 0.76, 0.1, 2f64.to_radians()).unwrap()),
        MotionModelKind::WorldTranslation(WorldTranslation::new(1.0, 1.0).unwrap()),
    ]
}

/// `f(model, control, pose, linearization)` for every motion model, its random controls
/// (`seed`) and 10 random poses (`pose_seed`).
fn for_each_motion_case(
    seed: u64,
    pose_seed: u64,
    mut f: impl FnMut(&MotionModelKind, &Control, &Pose2, &MotionLinearization),
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let poses = random_poses(10, pose_seed);
    for model in all_motion_models() {
        for control in controls_for(&model, &mut rng) {
            for pose in &poses {
                f(&model, &control, pose, &model.linearize(pose, &control).unwrap());
            }
        }
    }
}

#[test]
fn motion_model_jacobians() {
    for_each_motion_case(3, 4, |model, control, pose, lin| {
        let u = control.values();
        let x = concat(&[&pv(pose), &u]);
        let analytic = hstack(&d(&lin.jac_pose), &d(&lin.jac_control));
        check_jacobian(
            model.name(),
            |v| {
                let c = control.with_values(&v.as_slice()[3..]).unwrap();
                dv(&model.predict(&pose_of(v, 0), &c).unwrap())
            },
            &x,
            &[2],
            &analytic,
            TOL,
        )
        .unwrap_or_else(|e| panic!("{e}\ncontrol {control:?} pose {pose:?}"));
        // State noise is V M V^T, symmetric positive semi-definite.
        let r = model.state_noise(pose, control).unwrap();
        assert!((r - r.transpose()).abs().max() < 1e-15);
        assert!(r.symmetric_eigenvalues().min() > -1e-12);
    });
}

/// A model's `predict` (which may skip the Jacobians) is its `linearize`'s pose, bit for bit,
/// and refuses what `linearize` refuses.
#[test]
fn prediction_is_the_linearization_pose_exactly() {
    for_each_motion_case(5, 6, |model, control, pose, lin| {
        let predicted = model.predict(pose, control).unwrap();
        assert_eq!(
            (predicted.x.to_bits(), predicted.y.to_bits(), predicted.theta.to_bits()),
            (lin.pose.x.to_bits(), lin.pose.y.to_bits(), lin.pose.theta.to_bits()),
            "{}: {control:?} from {pose:?}",
            model.name()
        );
    });
    let velocity = MotionModelKind::Velocity(VelocityMotion::new(0.1, 0.1).unwrap());
    let not_finite = Control::Velocity {
        v: f64::NAN,
        omega: 0.0,
        dt: 0.1,
    };
    assert!(velocity.predict(&Pose2::identity(), &not_finite).is_err());
    let other_kind = Control::Odometry {
        dx: 1.0,
        dy: 0.0,
        dtheta: 0.0,
    };
    assert!(velocity.predict(&Pose2::identity(), &other_kind).is_err());
}

fn all_measurement_models() -> Vec<MeasurementModelKind> {
    vec![
        MeasurementModelKind::RangeBearing(RangeBearing::new(0.3, 2f64.to_radians()).unwrap()),
        MeasurementModelKind::RangeBearing(
            RangeBearing::with_offset(0.3, 0.01, Pose2::new(3.78, 0.5, PI / 2.0)).unwrap(),
        ),
        MeasurementModelKind::WorldOffset(WorldOffset::new(1.0, 1.0).unwrap()),
        MeasurementModelKind::RobotFrameOffset(RobotFrameOffset::new(0.6, 0.6).unwrap()),
    ]
}

#[test]
fn measurement_model_jacobians() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for model in all_measurement_models() {
        let angular = model.angular_components();
        for pose in random_poses(30, 6) {
            let l = Point2::new(
                pose.x + rng.random_range(-15.0..15.0),
                pose.y + rng.random_range(-15.0..15.0),
            );
            let lin = model.linearize(&pose, &l).unwrap();
            check_jacobian(
                model.name(),
                |v| {
                    let z = model.predict(&pose_of(v, 0), &Point2::new(v[3], v[4])).unwrap();
                    DVector::from_column_slice(z.as_slice())
                },
                &concat(&[&pv(&pose), &[l.x, l.y]]),
                angular,
                &hstack(&d(&lin.jac_pose), &d(&lin.jac_landmark)),
                TOL,
            )
            .unwrap();

            let z = lin.z;
            let inv = model.inverse(&pose, &z).unwrap();
            assert!((inv.landmark - l).norm() < 1e-9, "inverse(predict(l)) = l");
            check_jacobian(
                &format!("{} inverse", model.name()),
                |v| {
                    let p = model
                        .inverse(&pose_of(v, 0), &Vector2::new(v[3], v[4]))
                        .unwrap()
                        .landmark;
                    DVector::from_column_slice(p.coords.as_slice())
                },
                &concat(&[&pv(&pose), z.as_slice()]),
                &[],
                &hstack(&d(&inv.jac_pose), &d(&inv.jac_measurement)),
                TOL,
            )
            .unwrap();
        }
    }
}

#[test]
fn velocity_model_is_exact_as_omega_goes_to_zero() {
    let m = VelocityMotion::new(0.1, 0.1).unwrap();
    let start = Pose2::new(1.0, 2.0, 0.3);
    let straight = m
        .predict(
            &start,
            &Control::Velocity {
                v: 2.0,
                omega: 0.0,
                dt: 1.5,
            },
        )
        .unwrap();
    assert!((straight.x - (1.0 + 3.0 * 0.3f64.cos())).abs() < 1e-15);
    assert!((straight.y - (2.0 + 3.0 * 0.3f64.sin())).abs() < 1e-15);
    // Closed form of Probabilistic Robotics eq. 5.9 at a small but exactly representable omega.
    for &w in &[1e-3, 1e-5, 1e-8] {
        let (v, dt, th) = (2.0, 1.5, 0.3f64);
        let p = m.predict(&start, &Control::Velocity { v, omega: w, dt }).unwrap();
        let r = v / w;
        let x = 1.0 - r * th.sin() + r * (th + w * dt).sin();
        let y = 2.0 + r * th.cos() - r * (th + w * dt).cos();
        // The closed form cancels catastrophically for small w: error ~ r * eps.
        let tol = 1e-12 + r * 4e-16 * 10.0;
        assert!(
            (p.x - x).abs() < tol && (p.y - y).abs() < tol,
            "w={w}: {p:?} vs ({x}, {y})"
        );
    }
}

#[test]
fn ackermann_reduces_to_a_bicycle_when_the_encoder_is_centred() {
    let m = AckermannMotion::new(2.83, 0.0, 0.1, 0.01).unwrap();
    let c = Control::Ackermann {
        speed: 3.0,
        steering: 0.2,
        dt: 0.5,
    };
    let p = m.predict(&Pose2::identity(), &c).unwrap();
    assert!((p.theta - 3.0 * 0.2f64.tan() / 2.83 * 0.5).abs() < 1e-14);
    // With an encoder offset H, the centre speed is speed / (1 - tan(a) H / L).
    let m2 = AckermannMotion::new(2.83, 0.76, 0.1, 0.01).unwrap();
    let p2 = m2.predict(&Pose2::identity(), &c).unwrap();
    let vc = 3.0 / (1.0 - 0.2f64.tan() * 0.76 / 2.83);
    assert!((p2.theta - vc * 0.2f64.tan() / 2.83 * 0.5).abs() < 1e-14);
}

#[test]
fn rot_trans_rot_noise_follows_probabilistic_robotics() {
    let m = RotTransRotOdometry::new([0.1, 0.2, 0.3, 0.4]).unwrap();
    let c = Control::RotTransRot {
        rot1: 0.5,
        trans: 2.0,
        rot2: -0.25,
    };
    let cov = m.control_covariance(&c).unwrap();
    assert!((cov[(0, 0)] - (0.1 * 0.25 + 0.2 * 4.0)).abs() < 1e-15);
    assert!((cov[(1, 1)] - (0.3 * 4.0 + 0.4 * (0.25 + 0.0625))).abs() < 1e-15);
    assert!((cov[(2, 2)] - (0.1 * 0.0625 + 0.2 * 4.0)).abs() < 1e-15);
}

#[test]
fn turn_noise_of_a_velocity_model_is_linear_in_the_angle_turned_however_it_is_sampled() {
    // Heading variance of a motion: the (theta, theta) entry of R = V M V^T.
    let heading_variance = |m: &VelocityMotion, c: &Control| {
        let lin = m.linearize(&Pose2::new(0.3, -0.2, 0.4), c).unwrap();
        let cov = m.control_covariance(c).unwrap();
        (&lin.jac_control * cov * lin.jac_control.transpose())[(2, 2)]
    };
    let (sigma_omega, kappa) = (0.085, 0.019);
    let m = VelocityMotion::with_turn_variance(0.05, sigma_omega, kappa).unwrap();
    let one = Control::Velocity {
        v: 0.086,
        omega: -0.4,
        dt: 0.02,
    };
    let expected = sigma_omega.powi(2) * 0.02f64.powi(2) + kappa * 0.4 * 0.02;
    assert!((heading_variance(&m, &one) - expected).abs() < 1e-15);
    // A 0.8 rad turn in 1, 10 or 100 steps: the turn's share of the variance is kappa * 0.8.
    let turn_only = VelocityMotion::with_turn_variance(0.05, 0.0, kappa).unwrap();
    for steps in [1, 10, 100] {
        let dt = 2.0 / steps as f64;
        let c = Control::Velocity {
            v: 0.05,
            omega: 0.4,
            dt,
        };
        let total = steps as f64 * heading_variance(&turn_only, &c);
        assert!((total - kappa * 0.8).abs() < 1e-14, "{steps} steps: {total}");
    }
    // Without turn noise the model is the plain one; a negative density is refused.
    assert_eq!(
        VelocityMotion::with_turn_variance(0.05, 0.2, 0.0).unwrap(),
        VelocityMotion::new(0.05, 0.2).unwrap()
    );
    assert!(VelocityMotion::with_turn_variance(0.05, 0.2, -1e-3).is_err());
}

#[test]
fn bearing_innovation_wraps_across_pi() {
    let m = RangeBearing::new(0.1, 0.01).unwrap();
    let nu = m.innovation(&Vector2::new(5.0, PI - 0.01), &Vector2::new(5.0, -PI + 0.01));
    assert!((nu[1] + 0.02).abs() < 1e-12, "{nu}");
    // A landmark straight behind the robot: the predicted bearing is +-pi, both work.
    let z = m.predict(&Pose2::identity(), &Point2::new(-4.0, 0.0)).unwrap();
    assert!((z[1].abs() - PI).abs() < 1e-15);
}

#[test]
fn models_reject_bad_input_with_named_errors() {
    let vel = VelocityMotion::new(0.1, 0.1).unwrap();
    let err = vel
        .predict(&Pose2::identity(), &Control::Translation { dx: 1.0, dy: 0.0 })
        .unwrap_err();
    assert!(matches!(
        err,
        CoreError::ControlMismatch {
            model: "velocity",
            control: "translation"
        }
    ));
    let err = vel
        .predict(
            &Pose2::identity(),
            &Control::Velocity {
                v: f64::NAN,
                omega: 0.0,
                dt: 0.1,
            },
        )
        .unwrap_err();
    assert!(matches!(err, CoreError::NonFinite { index: 0, .. }), "{err}");
    assert!(VelocityMotion::new(-1.0, 0.1).is_err());
    assert!(RangeBearing::new(0.0, 0.1).is_err());
    let rb = RangeBearing::new(0.1, 0.1).unwrap();
    assert!(matches!(
        rb.linearize(&Pose2::new(1.0, 1.0, 0.0), &Point2::new(1.0, 1.0)),
        Err(CoreError::Degenerate { .. })
    ));
    // A slightly negative range (Gaussian noise near zero range) inverts to the point behind.
    let behind = rb
        .inverse(&Pose2::identity(), &Vector2::new(-0.01, 0.0))
        .unwrap()
        .landmark;
    assert!((behind - Point2::new(-0.01, 0.0)).norm() < 1e-15);
    assert!(rb.inverse(&Pose2::identity(), &Vector2::new(f64::NAN, 0.0)).is_err());
    let bad = OdometryIncrement {
        covariance: Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
    };
    let msg = bad.validate().unwrap_err().to_string();
    assert!(
        msg.contains("odometry increment noise covariance") && msg.contains("positive definite"),
        "{msg}"
    );
}

/// The first-estimates pose Jacobian equals the standard one when the prior is the
/// linearization pose, and, for the robot-frame models, maps the unobservable global
/// rotation direction `N(p) = (-y, x, 1)` at the prior to the one at the prediction
/// (`G N(prior) = N(g(x, u))`), the property the FEJ-EKF is built on (Huang et al. 2008).
#[test]
fn first_estimates_jacobian_keeps_the_rotation_direction_unobservable() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let poses = random_poses(10, 9);
    let n = |p: &Pose2| Vector3::new(-p.y, p.x, 1.0);
    for model in all_motion_models() {
        for control in controls_for(&model, &mut rng) {
            for pose in &poses {
                let lin = model.linearize(pose, &control).unwrap();
                let same = model.first_estimates_pose_jacobian(&lin, pose);
                assert!((same - lin.jac_pose).abs().max() < 1e-12, "{}", model.name());
                if model.name() == "world_translation" {
                    continue;
                }
                let prior = Pose2::new(
                    pose.x + rng.random_range(-1.0..1.0),
                    pose.y + rng.random_range(-1.0..1.0),
                    pose.theta,
                );
                let g = model.first_estimates_pose_jacobian(&lin, &prior);
                assert!((g * n(&prior) - n(&lin.pose)).abs().max() < 1e-12, "{}", model.name());
            }
        }
    }
}
