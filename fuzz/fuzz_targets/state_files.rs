//! State files on arbitrary bytes: every back end's `resume_bytes` refuses what it cannot
//! use with an error, never a panic, and a state it accepts can take the next step of the
//! classroom scenario (seed 0) when it fits it. The corpus holds saves of each back end:
//! ekf and FastSLAM on the classroom scenario, the graph on the first second of `loop`.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use slam_core::{Checkpoint, Log};

fn log() -> &'static Log {
    static LOG: OnceLock<Log> = OnceLock::new();
    LOG.get_or_init(|| slam_sim::Scenario::Classroom.generate(0).expect("the classroom scenario"))
}

/// The next step of the log after the resumed back end's steps, if any: it may fail with an
/// error (the state may describe an impossible filter), but must not panic.
fn step_on<S: Checkpoint>(mut slam: S) {
    let next = usize::try_from(slam.steps_done()).ok().and_then(|k| log().steps.get(k));
    if let Some(step) = next {
        let _ = slam.step(step);
    }
    let _ = slam.estimate();
}

fuzz_target!(|data: &[u8]| {
    let _ = slam_core::persist::StateHeader::parse(data, "fuzz.json");
    let known = || slam_assoc::by_name("known", 0).expect("known ids");
    if let Ok(ekf) = slam_ekf::EkfSlam::resume_bytes(data, "fuzz.json", known()) {
        step_on(ekf);
    }
    if let Ok(graph) = slam_graph::online::GraphSlam::resume_bytes(data, "fuzz.json", known()) {
        step_on(graph);
    }
    let factory: slam_fastslam::AssociatorFactory =
        std::sync::Arc::new(|_| slam_assoc::by_name("known", 0).expect("known ids"));
    if let Ok(fastslam) = slam_fastslam::FastSlam::resume_bytes(data, "fuzz.json", factory) {
        step_on(fastslam);
    }
});
