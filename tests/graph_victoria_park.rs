//! The online graph front end on Victoria Park (raw, unknown association) against GPS:
//! the aligned position RMSE over the whole run must stay below 5 m. Skips, saying why,
//! when the dataset folder is absent. Run with `cargo test --release --test
//! graph_victoria_park -- --nocapture --include-ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use slam::assoc::by_name;
use slam::core::run_log;
use slam::graph::online::{Gating, GraphSlam, GraphSlamConfig, ONLINE_SOLVE_EVERY};
use slam::sim::datasets::DatasetKind;
use slam::sim::evaluate;

#[test]
#[ignore = "minutes in release; run with --include-ignored"]
fn victoria_park_with_mahalanobis_association_is_below_five_metres() {
    let kind = DatasetKind::VictoriaPark;
    let dir = match slam::core::datasets::dataset_path(kind.default_folder()) {
        Ok(dir) => dir,
        Err(reason) => {
            println!("skipping: {reason}");
            return;
        }
    };
    let log = kind.load(&dir).unwrap();
    let config = GraphSlamConfig {
        solve_every: Some(ONLINE_SOLVE_EVERY),
        solve_on_loop_closure: true,
        gating: Gating::SinceLastSighting,
        ..GraphSlamConfig::default()
    };
    let started = std::time::Instant::now();
    let mut graph = GraphSlam::for_log(&log, by_name("mahalanobis", 0).unwrap(), config).unwrap();
    let estimate = run_log(&mut graph, &log).unwrap();
    let eval = evaluate(&log, &estimate);
    let ate = eval.ate_rmse.unwrap();
    println!(
        "victoria park, graph (mahalanobis, solve every {ONLINE_SOLVE_EVERY} and on loop closures): {} steps in {:.1} s, \
         aligned ATE {ate:.3} m, {} landmarks",
        log.steps.len(),
        started.elapsed().as_secs_f64(),
        estimate.landmarks.len()
    );
    assert!(ate < 5.0, "aligned ATE {ate} m");
}
