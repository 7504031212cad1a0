//! The TUM files of `slam run --out` against the `evo` tools (Grupp, *evo: Python package for
//! the evaluation of odometry and SLAM*, 2017): `evo_ape tum reference.tum estimate.tum -a`
//! must report the run's own aligned ATE RMSE. Skipped, with a printed reason, where
//! `evo_ape` is not installed (`pip install evo`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

/// The `rmse` row of `evo_ape`'s statistics table.
fn evo_rmse(stdout: &str) -> Option<f64> {
    stdout.lines().find_map(|l| {
        let mut words = l.split_whitespace();
        (words.next() == Some("rmse")).then(|| words.next()?.parse().ok())?
    })
}

#[test]
fn evo_ape_reports_the_run_s_aligned_ate() {
    let dir = std::env::temp_dir().join(format!("slam-evo-{}", std::process::id()));
    for backend in ["odometry", "ekf"] {
        let out = dir.join(backend);
        let run = Command::new(env!("CARGO_BIN_EXE_slam"))
            .args([
                "run",
                "--backend",
                backend,
                "--scenario",
                "loop",
                "--seed",
                "3",
                "--json",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        let stdout = String::from_utf8_lossy(&run.stdout);
        let json: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
        let ours = json["ate_rmse"].as_f64().unwrap();
        let evo = Command::new("evo_ape")
            .arg("tum")
            .arg(out.join("reference.tum"))
            .arg(out.join("estimate.tum"))
            .arg("-a")
            .output();
        let evo = match evo {
            Ok(evo) => evo,
            Err(e) => {
                println!("skipping: evo_ape is not installed ({e}); pip install evo");
                std::fs::remove_dir_all(&dir).unwrap();
                return;
            }
        };
        let text = String::from_utf8_lossy(&evo.stdout);
        assert!(
            evo.status.success(),
            "evo_ape failed: {text}{}",
            String::from_utf8_lossy(&evo.stderr)
        );
        let theirs = evo_rmse(&text).unwrap_or_else(|| panic!("no rmse row in {text}"));
        println!("{backend}: slam ate_rmse {ours:.6} m, evo_ape rmse {theirs:.6} m");
        assert!((ours - theirs).abs() <= 1e-6 * ours.max(1.0), "{ours} vs {theirs}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
