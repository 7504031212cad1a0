//! Every numeric flag of every subcommand, fed extreme values (0, -1, NaN, inf, 1e308,
//! 2^64 - 1, huge counts): the tool exits with status 1 or 2 (0 where the value is valid,
//! 3 where a valid cap stops the optimizer before convergence) and never panics or aborts. Runs on small built-in inputs (a simulated scenario
//! and a g2o file written here), so no dataset is needed.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::process::Command;

/// The values fed to each flag.
const EXTREMES: [&str; 9] = [
    "0",
    "-1",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "18446744073709551615",
    "100000000000",
    "1e-320",
];

/// A tiny 2-D pose graph: a square of four poses with a loop closure.
const SQUARE: &str = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 1.5708\nVERTEX_SE2 2 1 1 3.1416\nVERTEX_SE2 3 0 1 -1.5708\n\
EDGE_SE2 0 1 1 0 1.5708 100 0 0 100 0 1000\nEDGE_SE2 1 2 1 0 1.5708 100 0 0 100 0 1000\n\
EDGE_SE2 2 3 1 0 1.5708 100 0 0 100 0 1000\nEDGE_SE2 3 0 1 0 1.5708 100 0 0 100 0 1000\n";

#[test]
fn no_numeric_argument_panics() {
    let dir = std::env::temp_dir().join(format!("slam-extremes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let graph = dir.join("square.g2o");
    std::fs::write(&graph, SQUARE).unwrap();
    let graph = graph.to_str().unwrap().to_string();
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    // `slam run --backend B --scenario classroom`.
    let run = |backend: &str| -> Vec<String> {
        ["run", "--backend", backend, "--scenario", "classroom"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    // `slam outliers GRAPH --out OUT` with `extra` before the flag under test.
    let outliers = |extra: &[&str]| {
        let mut args: Vec<String> = vec!["outliers".into(), graph.clone(), "--out".into(), out("o.g2o")];
        args.extend(extra.iter().map(|s| s.to_string()));
        args
    };
    // (subcommand and its other arguments, the numeric flag)
    let cases: Vec<(Vec<String>, &str)> = vec![
        (run("fastslam2"), "--particles"),
        (run("fastslam2"), "--resample-threshold"),
        ([run("ekf"), vec!["--assoc".into(), "ml".into()]].concat(), "--p0"),
        (run("fastslam1"), "--p0"),
        (
            [run("fastslam2"), vec!["--assoc".into(), "ml-sampled".into()]].concat(),
            "--merge",
        ),
        (
            [run("ekf"), vec!["--assoc".into(), "jcbb".into()]].concat(),
            "--hypotheses",
        ),
        (run("graph"), "--solve-every"),
        (run("ekf"), "--seed"),
        (run("ekf"), "--until"),
        (
            [run("ekf"), vec!["--save-state".into(), out("state.json")]].concat(),
            "--save-every",
        ),
        (
            vec![
                "simulate".into(),
                "--scenario".into(),
                "classroom".into(),
                "--out".into(),
                out("sim.json"),
            ],
            "--seed",
        ),
        (vec!["optimize".into(), graph.clone()], "--max-iterations"),
        (vec!["optimize".into(), graph.clone()], "--relative-tolerance"),
        (vec!["optimize".into(), graph.clone()], "--threads"),
        (vec!["replay".into(), graph.clone()], "--relinearize-threshold"),
        (vec!["replay".into(), graph.clone()], "--relinearize-skip"),
        (vec!["replay".into(), graph.clone()], "--wildfire-threshold"),
        (outliers(&["--count", "1"]), "--seed"),
        (outliers(&[]), "--fraction"),
        (outliers(&[]), "--count"),
        (outliers(&["--count", "1"]), "--max-translation"),
    ];
    let mut failures = Vec::new();
    for (base, flag) in &cases {
        for value in EXTREMES {
            let mut args = base.clone();
            args.push(flag.to_string());
            args.push(value.to_string());
            let output = Command::new(env!("CARGO_BIN_EXE_slam")).args(&args).output().unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr);
            let code = output.status.code();
            if stderr.contains("panicked at") || !matches!(code, Some(0..=3)) {
                failures.push(format!(
                    "slam {} -> {code:?}: {}",
                    args.join(" "),
                    stderr.lines().next().unwrap_or("")
                ));
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(failures.is_empty(), "{failures:#?}");
}
