//! `slam run --backend B --dataset D` with no other flag succeeds for every back end B and
//! every shipped dataset D: the association defaults to known ids where the data has them and
//! to the back end's best strategy otherwise. Data-gated: each dataset missing from the data
//! folder prints `skipping` and passes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use slam::sim::datasets::DatasetKind;

const BACKENDS: [&str; 6] = ["odometry", "ekf", "fastslam1", "fastslam2", "graph", "ekf-graph"];

/// Run every back end in `backends` on the dataset `name`, with no other flag, and check
/// what it printed.
fn every_back_end_on(name: &str, backends: &[&str]) {
    let kind = DatasetKind::ALL.iter().find(|(n, _)| *n == name).unwrap().1;
    if let Err(reason) = slam::datasets::dataset_path(kind.default_folder()) {
        println!("skipping {name}: {reason}");
        return;
    }
    for backend in backends {
        let out = Command::new(env!("CARGO_BIN_EXE_slam"))
            .args(["run", "--backend", backend, "--dataset", name, "--json"])
            .output()
            .unwrap();
        let stdout = String::from_utf8(out.stdout).unwrap();
        assert!(
            out.status.success(),
            "{backend} on {name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let run: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
        println!(
            "{backend} on {name}: ATE {} m, {} landmarks, {:.2} s",
            run["ate_rmse"], run["landmarks"], run["seconds"]
        );
        assert!(run["steps"].as_u64().unwrap() > 300, "{backend} on {name}: {run}");
        if *backend != "odometry" {
            assert!(
                run["landmarks"].as_u64().unwrap() > 0,
                "{backend} on {name} maps nothing"
            );
        }
        // Where the data has a reference path, the ATE is a finite number.
        if !run["ate_rmse"].is_null() {
            assert!(run["ate_rmse"].as_f64().unwrap().is_finite());
        }
    }
}

#[test]
fn every_back_end_runs_on_victoria_park_isam() {
    every_back_end_on("victoria-park-isam", &BACKENDS);
}

#[test]
fn every_back_end_runs_on_utias() {
    every_back_end_on("utias", &BACKENDS);
}

#[test]
fn every_back_end_runs_on_freiburg() {
    every_back_end_on("freiburg", &BACKENDS);
}

#[test]
fn every_back_end_runs_on_city_trees() {
    every_back_end_on("city-trees", &BACKENDS);
}

/// Victoria Park raw (68,890 steps, no ids): about 70 s in release for these five. The graph
/// back end's own front end is not in this list: on this dataset it is too slow (issue 16);
/// `tests/victoria_park.rs` holds its expected-failure test.
#[test]
#[ignore = "about 70 s in release: cargo test --release --test every_dataset -- --ignored"]
fn every_back_end_but_graph_runs_on_victoria_park_raw() {
    every_back_end_on(
        "victoria-park",
        &["odometry", "ekf", "fastslam1", "fastslam2", "ekf-graph"],
    );
}
