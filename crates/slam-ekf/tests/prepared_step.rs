#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The two halves of a step (`prepare_step`, `apply_step`): the planned outcomes name the
//! landmark keys the update uses and creates, and a step prepared for another state is
//! refused without changing anything.

use slam_assoc::{Association, by_name};
use slam_core::{Checkpoint, LandmarkKey, OnlineSlam};
use slam_ekf::{EkfConfig, EkfError, EkfSlam};
use slam_sim::test_support::loop_log;

#[test]
fn prepared_outcomes_name_the_keys_the_update_uses_and_creates() {
    let log = loop_log(2, None, false).unwrap();
    let mut ekf = EkfSlam::for_log(&log, by_name("mahalanobis", 0).unwrap(), EkfConfig::default()).unwrap();
    let mut reference = EkfSlam::for_log(&log, by_name("mahalanobis", 0).unwrap(), EkfConfig::default()).unwrap();
    let (mut created, mut updated) = (0, 0);
    for step in &log.steps {
        let before: Vec<LandmarkKey> = ekf.state().landmarks().iter().map(|l| l.key).collect();
        let prepared = ekf.prepare_step(step).unwrap();
        let outcomes = prepared.outcomes().to_vec();
        ekf.apply_step(prepared).unwrap();
        reference.step(step).unwrap();
        let after: Vec<LandmarkKey> = ekf.state().landmarks().iter().map(|l| l.key).collect();
        let new_keys: Vec<LandmarkKey> = after[before.len()..].to_vec();
        let mut planned_new = Vec::new();
        for o in &outcomes {
            match o.association {
                Association::Landmark(key) => {
                    assert_eq!(o.landmark, Some(key));
                    assert!(before.contains(&key));
                    updated += 1;
                }
                Association::New => planned_new.push(o.landmark.unwrap()),
                Association::Rejected => assert_eq!(o.landmark, None),
            }
        }
        assert_eq!(planned_new, new_keys, "step at t = {}", step.time);
        created += new_keys.len();
        // The applied outcomes are the planned ones (NIS included: batched update).
        assert_eq!(ekf.last_report().outcomes, outcomes);
    }
    // Both halves together are `step`.
    assert_eq!(ekf.state_bytes().unwrap(), reference.state_bytes().unwrap());
    assert!(created >= 8 && updated > 100, "{created} created, {updated} updated");
}

#[test]
fn a_step_prepared_for_another_state_is_refused() {
    let log = loop_log(3, Some(40), true).unwrap();
    let mut ekf = EkfSlam::for_log(&log, by_name("known", 0).unwrap(), EkfConfig::default()).unwrap();
    for step in &log.steps[..20] {
        ekf.step(step).unwrap();
    }
    let stale = ekf.prepare_step(&log.steps[20]).unwrap();
    ekf.step(&log.steps[20]).unwrap();
    let before = ekf.state_bytes().unwrap();
    assert!(matches!(
        ekf.apply_step(stale),
        Err(EkfError::StalePreparedStep {
            prepared_at: 20,
            now: 21
        })
    ));
    assert_eq!(ekf.state_bytes().unwrap(), before);
}
