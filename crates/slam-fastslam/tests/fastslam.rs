//! FastSLAM against closed forms, sharing rules, determinism and bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::sync::Arc;

use nalgebra::{Matrix3, Vector2};
use slam_assoc::{Associator, KnownIds, MaximumLikelihood};
use slam_core::*;
use slam_fastslam::*;

/// The simulator's `loop` scenario cut to `steps` steps, with or without landmark ids,
/// and its true poses.
fn loop_log(steps: usize, seed: u64, with_ids: bool) -> (Log, Vec<Pose2>) {
    let log = slam_sim::test_support::loop_log(seed, Some(steps), with_ids).unwrap();
    let truth: Vec<Pose2> = log.truth.as_ref().unwrap().poses[..=steps]
        .iter()
        .map(|p| Pose2::new(p.position.x, p.position.y, p.heading.unwrap()))
        .collect();
    (log, truth)
}

fn known() -> AssociatorFactory {
    Arc::new(|_| Box::new(KnownIds))
}

fn rmse(est: &Estimate, truth: &[Pose2]) -> f64 {
    let se: f64 = est
        .poses
        .iter()
        .zip(truth)
        .map(|(e, t)| (e.pose.position() - t.position()).norm_squared())
        .sum();
    (se / truth.len() as f64).sqrt()
}

/// A linear-Gaussian log without steps: noise-free world translations, world-offset
/// measurements with standard deviations `sigma`, starting exactly at `start`.
fn linear_log(sigma: (f64, f64), start: Pose2) -> Log {
    Log {
        metadata: Metadata::default(),
        motion: MotionModelKind::WorldTranslation(WorldTranslation::new(0.0, 0.0).unwrap()),
        measurement: MeasurementModelKind::WorldOffset(WorldOffset::new(sigma.0, sigma.1).unwrap()),
        start_time: 0.0,
        initial_pose: start,
        initial_covariance: Matrix3::zeros(),
        steps: vec![],
        truth: None,
    }
}

/// A step at `time` that does not move, with observations `zs` without ids.
fn standing_step(time: f64, zs: &[(f64, f64)]) -> Step {
    Step {
        time,
        control: Some(Control::Translation { dx: 0.0, dy: 0.0 }),
        observations: zs
            .iter()
            .map(|&(x, y)| Observation {
                z: Vector2::new(x, y),
                id: None,
            })
            .collect(),
    }
}

#[test]
fn one_particle_without_pose_noise_is_the_closed_form_kalman_filter() {
    // Linear-Gaussian: world translation with zero noise, world-offset measurements with
    // covariance diag(4, 1). A landmark seen n times from exactly known poses has the posterior
    // N(mean of (x_k + z_k), Q / n).
    let q = (2.0f64, 1.0f64);
    let log = linear_log(q, Pose2::new(1.0, 2.0, 0.0));
    let zs = [(4.0, 3.0), (2.5, 2.0), (1.0, 0.5), (-0.5, 1.5)];
    let moves = [(0.0, 0.0), (1.0, 0.5), (1.5, 1.0), (1.0, -0.5)];
    let mut filter = FastSlam::for_log(&log, known(), FastSlamConfig::new(Variant::V1, 1, 1)).unwrap();
    let mut pose = (1.0, 2.0);
    let mut sum = Vector2::zeros();
    for (k, (z, m)) in zs.iter().zip(moves).enumerate() {
        pose = (pose.0 + m.0, pose.1 + m.1);
        sum += Vector2::new(pose.0 + z.0, pose.1 + z.1);
        let step = Step {
            time: k as f64,
            control: Some(Control::Translation { dx: m.0, dy: m.1 }),
            observations: vec![Observation {
                z: Vector2::new(z.0, z.1),
                id: Some(LandmarkId(7)),
            }],
        };
        filter.step(&step).unwrap();
    }
    let est = filter.estimate();
    let l = est.landmark(LandmarkId(7)).unwrap();
    let n = zs.len() as f64;
    let mean = sum / n;
    assert!((l.position.coords - mean).norm() < 1e-12, "{:?} vs {mean}", l.position);
    let cov = l.covariance.unwrap();
    assert!((cov[(0, 0)] - q.0 * q.0 / n).abs() < 1e-12 && (cov[(1, 1)] - q.1 * q.1 / n).abs() < 1e-12);
    assert!(cov[(0, 1)].abs() < 1e-15);
}

#[test]
fn fastslam_beats_dead_reckoning_on_the_loop_world() {
    let (log, _) = loop_log(500, 3, true);
    let mut dr = slam_sim::DeadReckoning::for_log(&log);
    let dead = slam_sim::evaluate(&log, &run_log(&mut dr, &log).unwrap());
    for variant in [Variant::V1, Variant::V2] {
        let mut f = FastSlam::for_log(&log, known(), FastSlamConfig::new(variant, 50, 9)).unwrap();
        let est = run_log(&mut f, &log).unwrap();
        let eval = slam_sim::evaluate(&log, &est);
        let (ate, dr_ate) = (eval.ate_rmse.unwrap(), dead.ate_rmse.unwrap());
        assert_eq!(est.landmarks.len(), 8);
        // Aligned errors: the map within 0.3 m RMS, the path far better than dead reckoning.
        assert!(
            eval.landmark_rmse.unwrap() < 0.3,
            "{variant:?}: {:?}",
            eval.landmark_rmse
        );
        assert!(
            ate < 0.5 * dr_ate && ate < 0.3,
            "{variant:?}: ATE {ate} vs dead reckoning {dr_ate}"
        );
    }
}

#[test]
fn unknown_association_with_maximum_likelihood_finds_the_eight_landmarks() {
    let (log, truth) = loop_log(300, 4, false);
    let mut cfg = FastSlamConfig::new(Variant::V2, 30, 2);
    cfg.candidates = CandidateSearch::SPATIAL;
    cfg.new_landmark_likelihood = 1e-4;
    let ml: AssociatorFactory = Arc::new(|_| Box::new(MaximumLikelihood::new(1e-4).unwrap()));
    let mut f = FastSlam::for_log(&log, ml, cfg).unwrap();
    let est = run_log(&mut f, &log).unwrap();
    assert_eq!(est.landmarks.len(), 8, "{:?}", est.landmarks);
    assert!(rmse(&est, &truth) < 1.0);
}

#[test]
fn resampled_particles_share_only_untouched_landmark_filters() {
    let (log, _) = loop_log(60, 5, true);
    let mut cfg = FastSlamConfig::new(Variant::V1, 16, 8);
    cfg.resample_threshold = 1.0; // resample every step
    let mut f = FastSlam::for_log(&log, known(), cfg).unwrap();
    for s in &log.steps[..59] {
        f.step(s).unwrap();
    }
    assert!(f.resample_count() > 0);
    // The last step observes only landmark 0: every particle updates it at its own sampled
    // pose, so two particles may share landmark 0's filter only when they are copies of the
    // same updated particle (the resampling after the step), i.e. have the very same pose.
    // The landmarks nobody touched stay shared by the descendants of one parent.
    let mut last = log.steps[59].clone();
    last.observations.retain(|o| o.id == Some(LandmarkId(0)));
    assert_eq!(last.observations.len(), 1);
    let before: Vec<Option<LandmarkFilter>> = f.particles().iter().map(|p| p.landmarks().get(0).copied()).collect();
    f.step(&last).unwrap();
    let ps = f.particles();
    let (mut distinct_pairs, mut shared_untouched) = (0, 0);
    for i in 0..ps.len() {
        for j in i + 1..ps.len() {
            if ps[i].pose() == ps[j].pose() {
                continue;
            }
            distinct_pairs += 1;
            assert!(
                !ps[i].landmarks().shares_value(ps[j].landmarks(), 0),
                "particles {i} and {j} alias landmark 0"
            );
            for key in 1..8 {
                if ps[i].landmarks().shares_value(ps[j].landmarks(), key) {
                    shared_untouched += 1;
                    assert_eq!(ps[i].landmarks().get(key), ps[j].landmarks().get(key));
                }
            }
        }
    }
    assert!(distinct_pairs > 0);
    assert!(
        shared_untouched > 0,
        "descendants of one parent should share untouched filters"
    );
    // Writing through one particle never changed another: the pre-step copies are intact.
    let after: Vec<Option<LandmarkFilter>> = ps.iter().map(|p| p.landmarks().get(0).copied()).collect();
    assert!(
        after.iter().all(|a| !before.contains(a)),
        "every landmark 0 was re-estimated"
    );
    let (used, full) = f.map_memory();
    assert!(used < full, "sharing must save memory: {used} vs {full}");
}

#[test]
fn identical_results_whatever_the_thread_count() {
    let (log, _) = loop_log(80, 6, true);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut f = FastSlam::for_log(&log, known(), FastSlamConfig::new(Variant::V2, 24, 77)).unwrap();
            run_log(&mut f, &log).unwrap()
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a, b);
    let c = {
        let mut f = FastSlam::for_log(&log, known(), FastSlamConfig::new(Variant::V2, 24, 78)).unwrap();
        run_log(&mut f, &log).unwrap()
    };
    assert_ne!(a, c, "another seed gives another run");
}

/// [`KnownIds`] that asks for its candidates linearized, as a gating strategy does.
struct LinearizedKnownIds;

impl slam_assoc::Associator for LinearizedKnownIds {
    fn name(&self) -> &'static str {
        "known-linearized"
    }

    fn associate(
        &mut self,
        problem: &slam_assoc::AssociationProblem<'_>,
    ) -> slam_assoc::Result<Vec<slam_assoc::Association>> {
        KnownIds.associate(problem)
    }
}

#[test]
fn skipping_the_association_linearization_of_known_ids_changes_nothing() {
    // KnownIds does not read the candidates' predictions, so 2.0 skips linearizing them
    // (`Associator::uses_predictions`); the run must be the one with them computed.
    let (log, _) = loop_log(120, 9, true);
    for variant in [Variant::V1, Variant::V2] {
        let run = |factory: AssociatorFactory| {
            let mut f = FastSlam::for_log(&log, factory, FastSlamConfig::new(variant, 30, 5)).unwrap();
            run_log(&mut f, &log).unwrap()
        };
        let linearized = run(Arc::new(|_| Box::new(LinearizedKnownIds)));
        assert_eq!(run(known()), linearized, "{variant:?}");
        assert!(
            linearized.landmarks.len() >= 5,
            "{variant:?}: {} landmarks",
            linearized.landmarks.len()
        );
    }
    assert!(!KnownIds.uses_predictions() && slam_assoc::GatedKnownIds::default().uses_predictions());
}

#[test]
fn a_rejected_step_leaves_the_filter_unchanged() {
    let (log, _) = loop_log(20, 7, true);
    let mut f = FastSlam::for_log(&log, known(), FastSlamConfig::new(Variant::V1, 10, 1)).unwrap();
    for s in &log.steps[..10] {
        f.step(s).unwrap();
    }
    let before = f.estimate();
    let poses: Vec<Pose2> = f.particles().iter().map(|p| p.pose()).collect();
    let mut bad = log.steps[10].clone();
    bad.control = Some(Control::Velocity {
        v: f64::NAN,
        omega: 0.1,
        dt: 0.1,
    });
    assert!(f.step(&bad).is_err());
    let mut bad = log.steps[10].clone();
    bad.observations[0].z[0] = f64::INFINITY;
    assert!(f.step(&bad).is_err());
    let mut bad = log.steps[10].clone();
    bad.observations[0].id = None; // known-id association needs an id
    assert!(matches!(f.step(&bad), Err(FastSlamError::Association(_))));
    assert_eq!(f.estimate(), before);
    assert_eq!(f.particles().iter().map(|p| p.pose()).collect::<Vec<_>>(), poses);
    // The same filter continues normally afterwards.
    f.step(&log.steps[10]).unwrap();
}

#[test]
fn invalid_configurations_are_rejected() {
    let (log, _) = loop_log(1, 1, true);
    let mut cfg = FastSlamConfig::new(Variant::V1, 0, 1);
    assert!(matches!(
        FastSlam::for_log(&log, known(), cfg),
        Err(FastSlamError::InvalidConfig { name: "particles", .. })
    ));
    cfg.particles = 5;
    cfg.new_landmark_likelihood = 0.0;
    assert!(FastSlam::for_log(&log, known(), cfg).is_err());
    cfg.new_landmark_likelihood = 1e-3;
    for gate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        cfg.merge_gate = Some(gate);
        assert!(matches!(
            FastSlam::for_log(&log, known(), cfg),
            Err(FastSlamError::InvalidConfig { name: "merge_gate", .. })
        ));
    }
}

#[test]
fn fastslam2_samples_only_at_observations_with_the_motion_noise_since_the_last_one() {
    // World translation with noise (0.3, 0.2) per step, world-offset observations of one
    // landmark every fourth step: in between a 2.0 particle keeps the mean of the motion
    // and accumulates its covariance (k steps: k R); an observation step samples and resets it.
    let (sx, sy) = (0.3f64, 0.2f64);
    let log = Log {
        metadata: Metadata::default(),
        motion: MotionModelKind::WorldTranslation(WorldTranslation::new(sx, sy).unwrap()),
        measurement: MeasurementModelKind::WorldOffset(WorldOffset::new(0.5, 0.5).unwrap()),
        start_time: 0.0,
        initial_pose: Pose2::identity(),
        initial_covariance: Matrix3::zeros(),
        steps: vec![],
        truth: None,
    };
    let mut filter = FastSlam::for_log(&log, known(), FastSlamConfig::new(Variant::V2, 5, 3)).unwrap();
    let mut last_sample: Vec<Pose2> = filter.particles().iter().map(|p| p.pose()).collect();
    for k in 1..=12usize {
        let seen = k % 4 == 0;
        let step = Step {
            time: k as f64,
            control: Some(Control::Translation { dx: 1.0, dy: 0.5 }),
            observations: if seen {
                vec![Observation {
                    z: Vector2::new(3.0 - k as f64, 1.0 - 0.5 * k as f64),
                    id: Some(LandmarkId(1)),
                }]
            } else {
                vec![]
            },
        };
        filter.step(&step).unwrap();
        let since = (k % 4) as f64;
        for (p, s) in filter.particles().iter().zip(&last_sample) {
            let c = p.pose_covariance();
            assert!((c[(0, 0)] - since * sx * sx).abs() < 1e-12, "step {k}: {c}");
            assert!((c[(1, 1)] - since * sy * sy).abs() < 1e-12, "step {k}: {c}");
            if !seen {
                // The mean of the motion from the last sample, no noise drawn.
                assert!((p.pose().x - s.x - since).abs() < 1e-12 && (p.pose().y - s.y - 0.5 * since).abs() < 1e-12);
            }
        }
        if seen {
            last_sample = filter.particles().iter().map(|p| p.pose()).collect();
        }
    }
}

/// Data association sampling weighs an observation by its likelihood with the association
/// summed out, `p_1 + p_2 + p0`, whichever landmark a particle drew (Nieto et al. 2003): two
/// particles at the same exact pose that drew different landmarks keep equal weights, where
/// weighing by the drawn likelihood would give them `p_a / (p_a + p_b)`.
#[test]
fn sampled_association_weighs_by_the_likelihood_summed_over_its_hypotheses() {
    let log = linear_log((0.5, 0.5), Pose2::new(0.0, 0.0, 0.0));
    let mut drew_apart = 0;
    for seed in 0..20 {
        let mut config = FastSlamConfig::new(Variant::V1, 2, seed);
        config.candidates = CandidateSearch::SPATIAL;
        config.resample_threshold = 0.0;
        let sampled: AssociatorFactory = Arc::new(|seed| Box::new(MaximumLikelihood::sampled(1e-3, seed).unwrap()));
        let mut f = FastSlam::for_log(&log, sampled, config).unwrap();
        // Two landmarks 1 m apart, then one observation 0.4 m from the first, 0.6 m from
        // the second: both within reach of a draw.
        f.step(&standing_step(1.0, &[(0.0, 0.0), (1.0, 0.0)])).unwrap();
        f.step(&standing_step(2.0, &[(0.4, 0.0)])).unwrap();
        let [a, b] = f.particles() else { unreachable!() };
        let updated = |p: &Particle| -> Vec<(f64, f64)> {
            p.landmarks()
                .iter()
                .map(|(_, l)| (l.gaussian.mean.x, l.gaussian.mean.y))
                .collect()
        };
        if updated(a) != updated(b) && a.landmarks().len() == 2 && b.landmarks().len() == 2 {
            drew_apart += 1;
            assert!(
                (a.log_weight() - b.log_weight()).abs() < 1e-12,
                "seed {seed}: {} vs {}",
                a.log_weight(),
                b.log_weight()
            );
        }
    }
    assert!(
        drew_apart >= 3,
        "the particles drew different landmarks in only {drew_apart} runs of 20"
    );
}

/// With a detection probability `P_D`, a landmark in view that the particle did not observe
/// costs `1 - P_D` and one it observed gains `P_D`. Two landmarks in view, then one
/// observation between them: a particle that drew either landmark has one observed and one
/// missed, `P_D (1 - P_D)`; one that drew a new landmark missed both, `(1 - P_D)^2`. With
/// the association summed out (the same `Z` for all), their log weights differ by exactly
/// `ln((1 - P_D) / P_D)`.
#[test]
fn detection_probability_weighs_the_landmarks_in_view_seen_and_missed() {
    let p_d = 0.8;
    let p0 = 0.3;
    let log = linear_log((0.5, 0.5), Pose2::new(0.0, 0.0, 0.0));
    let (mut checked_new, mut checked_apart) = (0, 0);
    for seed in 0..40 {
        let mut config = FastSlamConfig::new(Variant::V1, 2, seed);
        config.candidates = CandidateSearch::SPATIAL;
        config.resample_threshold = 0.0;
        config.new_landmark_likelihood = p0;
        config.existence = Some(ExistenceModel {
            view: FieldOfView {
                min_range: 0.0,
                max_range: 20.0,
                half_angle: std::f64::consts::PI,
            },
            initial: 1,
            remove_below: -10,
            detection_probability: Some(p_d),
        });
        let sampled: AssociatorFactory = Arc::new(move |seed| Box::new(MaximumLikelihood::sampled(p0, seed).unwrap()));
        let mut f = FastSlam::for_log(&log, sampled, config).unwrap();
        f.step(&standing_step(1.0, &[(0.0, 0.0), (1.0, 0.0)])).unwrap();
        let [a, b] = f.particles() else { unreachable!() };
        // Both particles start the same two landmarks (nothing to draw against yet).
        if a.landmarks().len() != 2 || b.landmarks().len() != 2 {
            continue;
        }
        f.step(&standing_step(2.0, &[(0.4, 0.0)])).unwrap();
        let [a, b] = f.particles() else { unreachable!() };
        let (na, nb) = (a.landmarks().len(), b.landmarks().len());
        let diff = a.log_weight() - b.log_weight();
        match (na, nb) {
            (3, 2) => {
                assert!((diff - ((1.0 - p_d) / p_d).ln()).abs() < 1e-12, "seed {seed}: {diff}");
                checked_new += 1;
            }
            (2, 3) => {
                assert!((diff - (p_d / (1.0 - p_d)).ln()).abs() < 1e-12, "seed {seed}: {diff}");
                checked_new += 1;
            }
            (2, 2) | (3, 3) => {
                assert!(diff.abs() < 1e-12, "seed {seed}: {diff}");
                checked_apart += 1;
            }
            other => panic!("seed {seed}: maps of {other:?} landmarks"),
        }
    }
    assert!(
        checked_new >= 5 && checked_apart >= 5,
        "only {checked_new} runs with a new landmark against a match, {checked_apart} with two matches"
    );
}
