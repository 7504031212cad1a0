//! `slam replay` driven as a user would: public pose graphs fed pose by pose through the
//! incremental smoother, the final chi2 checked against the data README's reference optima
//! (section 3.2); a landmark graph is refused naming the variable. Timing is reported by
//! the command and in the README, never asserted.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use slam::datasets::dataset_path;

fn replay(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam"))
        .arg("replay")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// Replay `file` and check its steps and its chi2 against the batch optimum `reference`:
/// never below it (beyond round-off) and within 0.5% above it.
fn check(file: &str, steps: u64, reference: f64) {
    let path = match dataset_path(file) {
        Ok(p) => p.to_str().unwrap().to_string(),
        Err(reason) => {
            println!("skipping: {reason}");
            return;
        }
    };
    let (ok, stdout, stderr) = replay(&[&path, "--json"]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let chi2 = json["chi2"].as_f64().unwrap();
    println!("{file}: chi2 {chi2} (optimum {reference}), {} s", json["total_s"]);
    assert_eq!(json["steps"].as_u64(), Some(steps));
    assert!(
        chi2 >= reference * (1.0 - 1e-9) && chi2 <= reference * 1.005,
        "{file}: chi2 {chi2} vs {reference}"
    );
    for key in ["total_s", "max_step_s", "p99_step_s", "growth_last_first_tenth"] {
        assert!(json[key].as_f64().is_some_and(f64::is_finite), "{key}");
    }
}

#[test]
fn intel_ends_within_half_a_percent_of_the_batch_optimum() {
    check("pose_graph_2d/intel.g2o", 1728, 45.0046958);
}

#[test]
fn m3500_ends_within_half_a_percent_of_the_batch_optimum() {
    check("pose_graph_2d/M3500.g2o", 3500, 137.912951);
}

#[test]
#[ignore = "about a minute in release; run with --include-ignored"]
fn ais2klinik_and_sphere2500_end_within_half_a_percent_of_the_batch_optimum() {
    check("pose_graph_2d/ais2klinik.g2o", 15115, 172.815579);
    check("pose_graph_3d/sphere2500.g2o", 2500, 727.149667);
}

#[test]
fn a_landmark_graph_is_refused_naming_the_variable() {
    let path = std::env::temp_dir().join(format!("slam-replay-landmarks-{}.g2o", std::process::id()));
    std::fs::write(
        &path,
        "VERTEX_SE2 0 0 0 0\nVERTEX_XY 1 1 0\nEDGE_SE2_XY 0 1 1 0 1 0 1\n",
    )
    .unwrap();
    let (ok, _, stderr) = replay(&[path.to_str().unwrap()]);
    std::fs::remove_file(&path).unwrap();
    assert!(!ok);
    assert!(
        stderr.contains("replay takes pose graphs") && stderr.contains("landmark 1"),
        "{stderr}"
    );
}
