#![allow(clippy::unwrap_used, clippy::expect_used)]
//! EKF SLAM on public datasets (read with slam-sim's loaders), against their ground truth
//! (Freiburg course, UTIAS MRCLAM Dataset 1 Robot 1) or GPS (Victoria Park), and against
//! dead reckoning on the same log as the baseline it must beat. Skips when the data folder
//! is absent. Run with `cargo test -p slam-ekf --release --test real_data -- --nocapture
//! --include-ignored`.

use slam_assoc::{Associator, Jcbb, KnownIds, Mahalanobis};
use slam_core::{Log, run_log};
use slam_ekf::{EkfConfig, EkfSlam};
use slam_sim::datasets::DatasetKind;
use slam_sim::{DeadReckoning, Evaluation, evaluate};

fn load(kind: DatasetKind) -> Option<Log> {
    match slam_core::datasets::dataset_path(kind.default_folder()) {
        Ok(dir) => Some(kind.load(&dir).unwrap()),
        Err(reason) => {
            println!("skipping: {reason}");
            None
        }
    }
}

fn run(log: &Log, associator: Box<dyn Associator>) -> (Evaluation, Evaluation) {
    let name = associator.name();
    let started = std::time::Instant::now();
    let mut ekf = EkfSlam::for_log(log, associator, EkfConfig::default()).unwrap();
    let est = run_log(&mut ekf, log).unwrap();
    let seconds = started.elapsed().as_secs_f64();
    let eval = evaluate(log, &est);
    let mut dr = DeadReckoning::for_log(log);
    let baseline = evaluate(log, &run_log(&mut dr, log).unwrap());
    println!(
        "{} ({name}): {} steps in {seconds:.2} s; ATE {:?} m (dead reckoning {:?} m), unaligned {:?} m, \
         landmark RMSE {:?} m, {} landmarks ({} matched)",
        log.metadata.name,
        log.steps.len(),
        eval.ate_rmse,
        baseline.ate_rmse,
        eval.ate_rmse_unaligned,
        eval.landmark_rmse,
        eval.landmarks,
        eval.matched_landmarks
    );
    (eval, baseline)
}

#[test]
fn freiburg_course_with_known_ids() {
    let Some(log) = load(DatasetKind::Freiburg) else { return };
    let (eval, baseline) = run(&log, Box::new(KnownIds));
    let truth = log.truth.as_ref().unwrap();
    // The course data has landmark ground truth only (no reference path).
    assert_eq!(eval.matched_landmarks, truth.landmarks.len());
    assert!(eval.landmark_rmse.unwrap() < 1.0, "{eval:?}");
    assert!(baseline.ate_rmse.is_none());
}

#[test]
fn utias_mrclam_dataset1_robot1_with_known_ids() {
    let Some(log) = load(DatasetKind::Utias) else { return };
    let (eval, baseline) = run(&log, Box::new(KnownIds));
    assert!(
        eval.ate_rmse.unwrap() < baseline.ate_rmse.unwrap(),
        "{eval:?} vs {baseline:?}"
    );
}

#[test]
#[ignore = "about a minute in release (over 10 in debug); run with --include-ignored"]
fn victoria_park_raw_with_unknown_association() {
    let Some(log) = load(DatasetKind::VictoriaPark) else {
        return;
    };
    for associator in [
        Box::new(Mahalanobis::default()) as Box<dyn Associator>,
        Box::new(Jcbb::default()),
    ] {
        // GPS is in its own frame: the position RMSE of the antenna (the laser mount) is
        // taken after SE(2) alignment; the target is 5 m (both strategies reach about
        // 2.3 m, see the printed line), and an order of magnitude below dead reckoning.
        let (eval, baseline) = run(&log, associator);
        let (rmse, dr) = (eval.ate_rmse.unwrap(), baseline.ate_rmse.unwrap());
        assert!(
            rmse < 5.0 && rmse < dr / 10.0,
            "position RMSE against GPS {rmse} m vs dead reckoning {dr} m"
        );
    }
}
