//! `slam` with no arguments (what `cargo run --release` runs): the default job prints one
//! table row per back end and writes every back end's files and the overlay plot.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::process::Command;

#[test]
fn default_job_runs_every_back_end_and_writes_the_outputs() {
    let dir = std::env::temp_dir().join(format!("slam-default-job-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_slam"))
        .current_dir(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for backend in ["odometry", "ekf", "fastslam1", "fastslam2", "graph"] {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {backend} ")))
            .unwrap_or_else(|| panic!("no row for {backend} in\n{stdout}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let ate: f64 = cells[2].parse().unwrap();
        // Every SLAM back end maps the 8 landmarks and beats dead reckoning by far.
        if backend != "odometry" {
            assert_eq!(cells[4], "8", "{row}");
            assert!(ate < 0.2, "{row}");
        }
        for file in ["estimate.json", "estimate.tum", "reference.tum", "plot.svg"] {
            assert!(dir.join("out").join(backend).join(file).is_file(), "{backend}/{file}");
        }
    }
    let overlay = std::fs::read_to_string(dir.join("out/overlay.svg")).unwrap();
    assert!(overlay.starts_with("<svg") || overlay.starts_with("<?xml"));
    assert!(overlay.contains("fastslam2") && overlay.contains("graph"));
    std::fs::remove_dir_all(&dir).unwrap();
}
