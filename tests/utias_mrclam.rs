//! The five robots of UTIAS MRCLAM Dataset 1 through the `slam` binary: each loads (`utias:robotN`
//! and `utias:FOLDER`), the measurements of unknown barcodes are reported, and (ignored, for time:
//! `cargo test --release --test utias_mrclam -- --ignored --nocapture`) every back end with
//! known ids halves dead reckoning's ATE on every robot. Each test prints `skipping: ...` and
//! passes without the data folder.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::path::PathBuf;
use std::process::Command;

use slam::sim::datasets::{UTIAS_ROBOTS, utias_robot_folder};

/// Runs `slam` and returns (success, stdout, stderr).
fn slam(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// The folder of every robot, or `None` (with the reason printed) without the data.
fn robot_folders() -> Option<Vec<PathBuf>> {
    (1..=UTIAS_ROBOTS)
        .map(|n| slam::core::datasets::dataset_path(&utias_robot_folder(n)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|reason| println!("skipping: {reason}"))
        .ok()
}

/// `slam run --backend B --dataset SPEC --json`: its JSON summary and stderr.
fn run(backend: &str, spec: &str) -> (serde_json::Value, String) {
    let (ok, stdout, stderr) = slam(&["run", "--backend", backend, "--dataset", spec, "--json"]);
    assert!(ok, "{backend} on {spec}: {stderr}");
    (serde_json::from_str(stdout.lines().last().unwrap()).unwrap(), stderr)
}

/// Measurements skipped per robot (barcode 43; see crates/slam-sim/tests/datasets.rs).
const SKIPPED: [usize; UTIAS_ROBOTS] = [0, 0, 2, 0, 1];

#[test]
fn every_robot_loads_and_reports_its_unknown_barcodes() {
    let Some(folders) = robot_folders() else { return };
    for (n, (dir, skipped)) in (1..).zip(folders.iter().zip(SKIPPED)) {
        // Robots 3 and 5 by folder (as the issue ran them), the others by selector.
        let spec = if skipped > 0 {
            format!("utias:{}", dir.display())
        } else {
            format!("utias:robot{n}")
        };
        let (summary, stderr) = run("odometry", &spec);
        assert_eq!(summary["steps"], 75_000, "{spec}");
        let warnings: Vec<&str> = stderr.lines().filter(|l| l.starts_with("warning: ")).collect();
        let listed = summary["warnings"].as_array().unwrap();
        if skipped == 0 {
            assert!(warnings.is_empty() && listed.is_empty(), "{spec}: {stderr}");
        } else {
            let noun = if skipped == 1 { "measurement" } else { "measurements" };
            let expected = format!("skipped {skipped} {noun} with unknown barcode 43");
            assert_eq!(warnings.len(), 1, "{spec}: {stderr}");
            assert!(
                warnings[0].contains(&format!("Robot{n}_Measurement.dat: {expected}")),
                "{stderr}"
            );
            assert_eq!(listed.len(), 1, "{summary}");
            assert!(listed[0].as_str().unwrap().contains(&expected), "{summary}");
        }
    }
    // `--dataset utias` is robot 1.
    let (default, _) = run("odometry", "utias");
    let (robot1, _) = run("odometry", "utias:robot1");
    assert_eq!(default["ate_rmse"], robot1["ate_rmse"]);
    let (ok, _, err) = slam(&["run", "--dataset", "utias:robot6"]);
    assert!(!ok && err.contains("robots 1 to 5"), "{err}");
}

#[test]
fn the_barcode_erratum_puts_every_known_id_map_on_the_survey() {
    if robot_folders().is_none() {
        return;
    }
    // With Barcodes.dat as published, subjects 11 and 17 alone are 6.0-6.3 m off, so the
    // RMSE over the 15 landmarks is at least sqrt(2 * 36 / 15) = 2.19 m (2.21-2.51 m measured).
    // Robot 5's EKF map is the loosest, 1.30 m with the turn-dependent motion noise (1.03 m
    // without; its graph and FastSLAM maps are 0.11-0.16 m), still well apart from 2.19 m.
    for (n, bound) in (1..=UTIAS_ROBOTS).zip([0.3, 0.3, 0.3, 0.3, 1.4]) {
        let (s, _) = run("ekf", &format!("utias:robot{n}"));
        let rmse = s["landmark_rmse"].as_f64().unwrap();
        assert_eq!(s["matched_landmarks"], 15, "robot {n}");
        assert!(rmse < bound, "robot {n}: landmark RMSE {rmse:.3} m");
    }
}

#[test]
fn decisions_are_judged_against_the_withheld_barcodes() {
    let Some(folders) = robot_folders() else { return };
    let csv = std::env::temp_dir().join(format!("slam-utias-decisions-{}.csv", std::process::id()));
    let csv_arg = csv.to_str().unwrap();
    let (ok, stdout, stderr) = slam(&[
        "run",
        "--backend",
        "ekf",
        "--assoc",
        "mahalanobis",
        "--dataset",
        "utias",
        "--decisions",
        csv_arg,
    ]);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::remove_file(&csv).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "step,time,observation,true_id,decision,landmark,label,verdict");
    // Robot 1's file: 5723 measurements, 952 of them of the other robots.
    let measurements = std::fs::read_to_string(folders[0].join("Robot1_Measurement.dat")).unwrap();
    assert_eq!(measurements.lines().count(), 5723);
    assert_eq!(rows.len() - 1, 5723 - 952);
    // Every observation has its barcode's subject (6-20) as its true id.
    let verdict_counts = |name: &str| rows[1..].iter().filter(|r| r.ends_with(&format!(",{name}"))).count();
    assert!(rows[1..].iter().all(|r| {
        let id: usize = r.split(',').nth(3).unwrap().parse().unwrap();
        (6..=20).contains(&id)
    }));
    assert_eq!(
        verdict_counts("new-first"),
        15,
        "each of the 15 landmarks is first mapped once"
    );
    assert_eq!(verdict_counts("no-truth"), 0);
    let total: usize = ["correct", "wrong", "new-first", "new-repeat", "rejected"]
        .iter()
        .map(|v| verdict_counts(v))
        .sum();
    assert_eq!(total, rows.len() - 1);
    // The printed table agrees with the file.
    let line = format!(
        "| all ({}) | {} | {} | 15 |",
        rows.len() - 1,
        verdict_counts("correct"),
        verdict_counts("wrong")
    );
    assert!(stdout.contains(&line), "{line} not in\n{stdout}");
    // A back end that does not report decisions is told so.
    let (ok, _, err) = slam(&[
        "run",
        "--backend",
        "graph",
        "--assoc",
        "mahalanobis",
        "--dataset",
        "utias",
        "--until",
        "20",
        "--decisions",
        csv_arg,
    ]);
    assert!(!ok && err.contains("does not report its decisions"), "{err}");
}

/// Every back end of `slam run`, dead reckoning first.
const BACKENDS: [&str; 6] = ["odometry", "ekf", "fastslam1", "fastslam2", "graph", "ekf-graph"];

#[test]
#[ignore = "about two minutes in release; run with --ignored"]
fn every_back_end_halves_dead_reckoning_on_every_robot() {
    if robot_folders().is_none() {
        return;
    }
    let mut failures = Vec::new();
    println!("| robot | back end | ATE m | landmark RMSE m | landmarks | run time s |");
    for n in 1..=UTIAS_ROBOTS {
        let spec = format!("utias:robot{n}");
        let mut dead_reckoning = f64::NAN;
        for backend in BACKENDS {
            let (s, _) = run(backend, &spec);
            let ate = s["ate_rmse"].as_f64().unwrap();
            println!(
                "| {n} | {backend} | {ate:.3} | {} | {} | {:.2} |",
                s["landmark_rmse"].as_f64().map_or("-".into(), |v| format!("{v:.3}")),
                s["landmarks"],
                s["seconds"].as_f64().unwrap()
            );
            if backend == "odometry" {
                dead_reckoning = ate;
            } else if ate.is_nan() || ate >= 0.5 * dead_reckoning {
                failures.push(format!(
                    "robot {n}, {backend}: ATE {ate:.3} m, dead reckoning {dead_reckoning:.3} m"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "not below half of dead reckoning: {failures:#?}");
}
