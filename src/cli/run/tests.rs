use super::*;
use crate::cli::input::Input;
use slam::core::LandmarkId;

fn args(backend: &str, assoc: &str) -> Args {
    Args {
        backend: backend.into(),
        assoc: Some(assoc.into()),
        particles: 20,
        resample_threshold: None,
        solve_every: None,
        incremental: false,
        existence: None,
        p0: None,
        merge: None,
        hypotheses: None,
        input: Input {
            scenario: Some("loop".into()),
            dataset: None,
            seed: 3,
            ..Input::default()
        },
        out: None,
        report: None,
        decisions: None,
        save_state: None,
        save_every: DEFAULT_SAVE_EVERY,
        resume: None,
        json: true,
    }
}

/// The same log with every id `i` renamed `(7 i + 3) mod 101` (a permutation of
/// 0..101), in the observations and in the truth.
fn scrambled(log: &Log) -> Log {
    let rename = |id: LandmarkId| LandmarkId((7 * id.0 + 3) % 101);
    let mut out = log.clone();
    for o in out.steps.iter_mut().flat_map(|s| s.observations.iter_mut()) {
        o.id = o.id.map(rename);
    }
    for l in out.truth.iter_mut().flat_map(|t| t.landmarks.iter_mut()) {
        l.id = rename(l.id);
    }
    out
}

#[test]
fn an_unknown_association_does_not_use_the_ids_of_the_log() {
    let log = args("ekf", "known").input.load().unwrap();
    assert!(log.truth.as_ref().unwrap().landmarks.len() < 101);
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    let with_ids = log
        .steps
        .iter()
        .flat_map(|s| &s.observations)
        .filter(|o| o.id.is_some())
        .count();
    assert!(with_ids > observations / 2, "the loop scenario carries ids");
    for (backend, assoc) in [("ekf", "mahalanobis"), ("ekf", "jcbb"), ("fastslam2", "ml")] {
        let a = run(&args(backend, assoc), &log).unwrap();
        let b = run(&args(backend, assoc), &scrambled(&log)).unwrap();
        assert_eq!(
            a.estimate, b.estimate,
            "{backend}/{assoc}: the estimate changed with the ids"
        );
        assert_eq!(a.metrics, b.metrics, "{backend}/{assoc}");
        let (da, db) = (a.decisions.unwrap(), b.decisions.unwrap());
        assert_eq!(da.records.len(), observations);
        // The verdicts depend only on which observations share an id.
        let verdicts = |d: &DecisionLog| d.records.iter().map(|r| r.verdict).collect::<Vec<_>>();
        assert_eq!(verdicts(&da), verdicts(&db), "{backend}/{assoc}");
        let total = da.summary(1).total;
        assert!(
            total.correct > 10 * total.wrong,
            "{backend}/{assoc} on the loop: {total:?}"
        );
    }
    // Known ids do use them: the landmarks carry the scrambled ids.
    let renamed = scrambled(&log);
    let known = run(&args("ekf", "known"), &renamed).unwrap();
    assert!(known.decisions.is_none());
    let truth: Vec<LandmarkId> = renamed.truth.unwrap().landmarks.iter().map(|l| l.id).collect();
    assert!(!known.estimate.landmarks.is_empty());
    assert!(known.estimate.landmarks.iter().all(|l| truth.contains(&l.id)));
    assert_eq!(known.metrics.matched_landmarks, known.estimate.landmarks.len());
}

/// `--p0` reaches the `ml` strategy of every back end and FastSLAM's weight: the default
/// and an explicit 1e-3 run the same, and a `p0` above every likelihood the sensor can
/// give starts a landmark at every observation. A back end whose strategy has no `p0`
/// refuses it.
#[test]
fn p0_sets_the_new_landmark_likelihood() {
    let log = args("ekf", "known").input.load().unwrap();
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    let with_p0 = |backend: &str, p0: f64| Args {
        p0: Some(slam::assoc::NewLandmarkLikelihood::new(p0).unwrap()),
        ..args(backend, "ml")
    };
    for backend in ["ekf", "fastslam2"] {
        let default = run(&args(backend, "ml"), &log).unwrap();
        assert_eq!(
            run(&with_p0(backend, 1e-3), &log).unwrap().estimate,
            default.estimate,
            "{backend}"
        );
        assert!(
            default.estimate.landmarks.len() < 20,
            "{backend}: {}",
            default.estimate.landmarks.len()
        );
        let every = run(&with_p0(backend, 1e9), &log).unwrap();
        assert_eq!(every.estimate.landmarks.len(), observations, "{backend}");
        let total = every.decisions.unwrap().summary(1).total;
        assert_eq!(total.correct + total.wrong, 0, "{backend}: {total:?}");
    }
    let err = run(
        &Args {
            assoc: Some("jcbb".into()),
            ..with_p0("ekf", 1e-4)
        },
        &log,
    )
    .err()
    .unwrap();
    assert!(err.contains("--p0") && err.contains("jcbb"), "{err}");
}

/// `--merge` joins what the sensor cannot tell apart: FastSLAM 2.0 with sampled
/// association on `loop` starts copies of its landmarks (one observation drawn to a new
/// landmark beside its own); with the merge its map matches every landmark of the world
/// with at most one extra, placed as well as with known ids. Back ends without particles, and known ids, refuse it.
#[test]
fn merge_joins_the_copies_of_a_landmark() {
    let log = args("ekf", "known").input.load().unwrap();
    let world = log.truth.as_ref().unwrap().landmarks.len();
    let sampled = |merge: Option<f64>| Args {
        merge,
        ..args("fastslam2", "ml-sampled")
    };
    let copies = run(&sampled(None), &log).unwrap();
    assert!(
        copies.estimate.landmarks.len() > world + 4,
        "{} landmarks for {world}",
        copies.estimate.landmarks.len()
    );
    let merged = run(&sampled(Some(4.0)), &log).unwrap();
    let known = run(&args("fastslam2", "known"), &log).unwrap();
    let found = merged.estimate.landmarks.len();
    assert!((world..=world + 1).contains(&found), "{found} landmarks for {world}");
    assert_eq!(merged.metrics.matched_landmarks, world);
    let (rmse, reference) = (
        merged.metrics.landmark_rmse.unwrap(),
        known.metrics.landmark_rmse.unwrap(),
    );
    assert!(
        rmse < 1.25 * reference,
        "map RMSE {rmse} against {reference} with known ids"
    );
    for (backend, assoc) in [("ekf", "jcbb"), ("graph", "jcbb"), ("fastslam2", "known")] {
        let err = run(
            &Args {
                merge: Some(4.0),
                ..args(backend, assoc)
            },
            &log,
        )
        .err()
        .unwrap();
        assert!(
            err.contains("--merge") && err.contains(&format!("`{backend}`")),
            "{err}"
        );
    }
}

/// `--existence` is FastSLAM's negative evidence: another back end refuses it with the
/// reason instead of ignoring it, and FastSLAM with the same log takes it.
#[test]
fn existence_is_refused_by_a_back_end_without_it() {
    let log = args("ekf", "known").input.load().unwrap();
    let with_existence = |backend: &str, assoc: &str| Args {
        existence: Some(crate::cli::ranges::existence("4,0.45,-1").unwrap()),
        ..args(backend, assoc)
    };
    for backend in ["ekf", "graph", "ekf-graph", "odometry"] {
        let err = run(&with_existence(backend, "jcbb"), &log).err().unwrap();
        assert!(
            err.contains("--existence") && err.contains(&format!("`{backend}`")),
            "{err}"
        );
    }
    let fastslam = run(&with_existence("fastslam2", "ml"), &log).unwrap();
    assert!(!fastslam.estimate.landmarks.is_empty());
}

/// `--hypotheses` is the EKF's: another back end refuses it with the reason; with it the
/// EKF takes `--existence` and `--p0` (which weigh its hypotheses) and refuses
/// `--save-state`; a bank of one with neither is the single filter, bit for bit.
#[test]
fn hypotheses_are_the_ekfs() {
    let log = args("ekf", "known").input.load().unwrap();
    let bank = |backend: &str, k: usize| Args {
        hypotheses: Some(k),
        ..args(backend, "jcbb")
    };
    for backend in ["fastslam2", "graph", "ekf-graph", "odometry"] {
        let err = run(&bank(backend, 4), &log).err().unwrap();
        assert!(
            err.contains("--hypotheses") && err.contains(&format!("`{backend}`")),
            "{err}"
        );
    }
    let single = run(&args("ekf", "jcbb"), &log).unwrap();
    assert_eq!(run(&bank("ekf", 1), &log).unwrap().estimate, single.estimate);
    let weighed = Args {
        existence: Some(crate::cli::ranges::existence("10,3.1,-1,0.9").unwrap()),
        p0: Some(slam::assoc::NewLandmarkLikelihood::new(1e-4).unwrap()),
        ..bank("ekf", 4)
    };
    assert!(!run(&weighed, &log).unwrap().estimate.landmarks.is_empty());
    let dir = std::env::temp_dir().join(format!("slam-hypotheses-{}", std::process::id()));
    let saved = Args {
        save_state: Some(dir.join("state.json")),
        ..bank("ekf", 4)
    };
    let err = run(&saved, &log).err().unwrap();
    assert!(err.contains("--hypotheses") && err.contains("state file"), "{err}");
}
