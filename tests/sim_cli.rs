//! The `slam` binary end to end: simulate, run the dead-reckoning baseline, evaluate the
//! saved estimate, and read back what `run --out` wrote.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::Command;

fn slam(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slam-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `slam simulate --scenario loop --seed 4 --out PATH`, which must succeed.
fn simulate_loop(path: &std::path::Path) {
    let (ok, _, err) = slam(&[
        "simulate",
        "--scenario",
        "loop",
        "--seed",
        "4",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
}

#[test]
fn simulate_run_and_eval_agree() {
    let dir = scratch("loop");
    let log_path = dir.join("loop.json");
    simulate_loop(&log_path);
    let out = dir.join("run");
    // `slam run --backend odometry --scenario loop --seed 4 [--until T] --out DIR --json`.
    let dead_reckon = |until: Option<&str>, out: &std::path::Path| {
        let mut args = vec!["run", "--backend", "odometry", "--scenario", "loop", "--seed", "4"];
        args.extend(until.map(|t| ["--until", t]).into_iter().flatten());
        args.extend(["--out", out.to_str().unwrap(), "--json"]);
        slam(&args)
    };
    let (ok, stdout, err) = dead_reckon(None, &out);
    assert!(ok, "{err}");
    let run = last_json(&stdout);
    for key in [
        "backend",
        "steps",
        "seconds",
        "ate_rmse",
        "landmark_rmse",
        "nees_mean",
        "landmarks",
    ] {
        assert!(run.get(key).is_some(), "missing {key} in {run}");
    }
    assert_eq!(run["backend"], "odometry");
    assert_eq!(run["steps"], 500);
    assert!(run["landmark_rmse"].is_null(), "dead reckoning has no map");
    assert!(run["ate_rmse"].as_f64().unwrap() > 0.0);
    for file in [
        "estimate.json",
        "estimate.csv",
        "landmarks.csv",
        "estimate.tum",
        "reference.tum",
        "plot.svg",
    ] {
        assert!(out.join(file).is_file(), "{file} not written");
    }
    // `slam eval --estimate DIR/estimate.json --truth LOG --json`.
    let eval = |dir: &std::path::Path, truth: &std::path::Path| {
        let estimate = dir.join("estimate.json");
        slam(&[
            "eval",
            "--estimate",
            estimate.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
            "--json",
        ])
    };
    // `eval` of the saved estimate against the simulated log gives the same metrics: the
    // simulated log is the one `run` used (same scenario and seed).
    let (ok, stdout, err) = eval(&out, &log_path);
    assert!(ok, "{err}");
    let scored = last_json(&stdout);
    assert_eq!(scored["ate_rmse"], run["ate_rmse"]);
    assert_eq!(scored["nees_mean"], run["nees_mean"]);
    // Against another seed's log, or the same log cut short, `eval` refuses: the estimate
    // records the fingerprint of its input.
    let other = dir.join("loop-seed5.json");
    let (ok, _, err) = slam(&[
        "simulate",
        "--scenario",
        "loop",
        "--seed",
        "5",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = eval(&out, &other);
    assert!(!ok && err.contains("not the same input"), "{err}");
    let short = dir.join("short");
    let (ok, _, err) = dead_reckon(Some("10"), &short);
    assert!(ok, "{err}");
    let (ok, _, err) = eval(&short, &log_path);
    assert!(
        !ok && err.contains("(100 steps,") && err.contains("(500 steps,"),
        "{err}"
    );
    // The reference TUM file holds the simulated truth.
    let reference = slam::sim::export::tum::read_tum(&out.join("reference.tum")).unwrap();
    let log: slam::core::Log = slam::sim::export::json::read_json(&log_path).unwrap();
    let truth = &log.truth.unwrap().poses;
    assert_eq!(reference.len(), truth.len());
    assert!(
        reference
            .iter()
            .zip(truth)
            .all(|((t, p), r)| *t == r.time && p.position() == r.position)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_arguments_are_clear_errors() {
    let (ok, _, err) = slam(&["run", "--scenario", "nowhere"]);
    assert!(!ok && err.contains("invalid value 'nowhere' for '--scenario"), "{err}");
    assert!(
        err.contains("`nowhere` is none of classroom, loop") && !err.contains("did you mean"),
        "{err}"
    );
    // Scenario and dataset names are checked when the arguments are parsed, with a suggestion.
    let (ok, _, err) = slam(&["simulate", "--scenario", "lop", "--out", "/tmp/never.json"]);
    assert!(!ok && err.contains("did you mean `loop`?"), "{err}");
    let (ok, _, err) = slam(&["run", "--backend", "ekf", "--dataset", "victoria-prk"]);
    assert!(!ok && err.contains("did you mean `victoria-park`?"), "{err}");
    let (ok, _, err) = slam(&["run", "--backend", "magic", "--scenario", "loop"]);
    assert!(
        !ok && err.contains("invalid value 'magic' for '--backend") && err.contains("possible values: odometry, ekf"),
        "{err}"
    );
    // A near miss is answered with the closest name.
    let (ok, _, err) = slam(&["run", "--backend", "ekf", "--assoc", "jcb", "--scenario", "loop"]);
    assert!(!ok && err.contains("a similar value exists: 'jcbb'"), "{err}");
    let (ok, _, err) = slam(&["run", "--dataset", "utias:/no/such/folder"]);
    assert!(!ok && err.contains("/no/such/folder"), "{err}");
    let (ok, _, err) = slam(&["run", "--scenario", "loop", "--dataset", "utias"]);
    assert!(!ok && err.contains("cannot be used with"), "{err}");
    let dir = scratch("bad");
    let broken = dir.join("broken.json");
    std::fs::write(&broken, "{\"backend\": 3}").unwrap();
    let (ok, _, err) = slam(&[
        "eval",
        "--estimate",
        broken.to_str().unwrap(),
        "--truth",
        broken.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("broken.json:1: invalid JSON"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_dataset_runs_from_its_default_folder() {
    if let Err(reason) = slam::datasets::dataset_path("landmark_2d/freiburg_course") {
        println!("skipping: {reason}");
        return;
    }
    let (ok, stdout, err) = slam(&["run", "--dataset", "freiburg", "--json"]);
    assert!(ok, "{err}");
    let run = last_json(&stdout);
    assert_eq!(run["steps"], 331);
    assert!(run["ate_rmse"].is_null(), "the course data has no true path");
}

#[test]
fn completions_and_the_man_page_cover_every_command() {
    let commands = [
        "info",
        "simulate",
        "eval",
        "run",
        "optimize",
        "outliers",
        "completions",
        "man",
    ];
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let (ok, script, err) = slam(&["completions", shell]);
        assert!(ok && err.is_empty(), "{shell}: {err}");
        for command in commands {
            assert!(script.contains(command), "{shell} completions lack `{command}`");
        }
        // The options of `run`, with their possible values.
        assert!(
            script.contains("resample-threshold") && script.contains("fastslam2"),
            "{shell}"
        );
    }
    let (ok, _, err) = slam(&["completions", "tcsh"]);
    assert!(!ok && err.contains("possible values"), "{err}");
    let (ok, page, err) = slam(&["man"]);
    assert!(ok && err.is_empty(), "{err}");
    assert!(page.contains(".TH slam 1") && page.contains(".SH NAME"), "{page}");
    for command in commands {
        assert!(page.contains(command), "the man page lacks `{command}`");
    }
}

#[test]
fn info_lists_the_back_ends() {
    let (ok, stdout, _) = slam(&["info"]);
    assert!(
        ok && stdout.contains("back ends:") && stdout.contains("odometry") && stdout.contains("fastslam2"),
        "{stdout}"
    );
}

/// `run --backend graph --solve-every K` re-solves the graph every K steps: its ATE is the
/// library's with that setting (and the CLI's settings for an unknown association), and a
/// different K gives a different result.
#[test]
fn graph_solve_every_reaches_the_library_result() {
    use slam::assoc::{Mahalanobis, Strategy};
    use slam::core::run_log;
    use slam::graph::online::{GraphSlam, GraphSlamConfig};
    use slam::sim::{Scenario, evaluate};

    let log = Scenario::Loop.generate(4).unwrap();
    let library = |config: GraphSlamConfig| {
        let mut graph = GraphSlam::for_log(&log, Box::new(Mahalanobis::default()), config).unwrap();
        evaluate(&log, &run_log(&mut graph, &log).unwrap()).ate_rmse.unwrap()
    };
    let batch = |solve_every| GraphSlamConfig {
        solve_every: Some(solve_every),
        ..GraphSlamConfig::batch_for_strategy(Strategy::Mahalanobis)
    };
    let cli = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--backend",
            "graph",
            "--assoc",
            "mahalanobis",
            "--scenario",
            "loop",
            "--seed",
            "4",
            "--json",
        ];
        args.extend_from_slice(extra);
        let (ok, stdout, err) = slam(&args);
        assert!(ok, "{err}");
        last_json(&stdout)["ate_rmse"].as_f64().unwrap()
    };
    let (every_50, every_10) = (library(batch(50)), library(batch(10)));
    let incremental = library(GraphSlamConfig::for_strategy(Strategy::Mahalanobis));
    println!("graph on loop seed 4: solve every 50 steps {every_50}, every 10 {every_10}, incremental {incremental}");
    assert_ne!(every_50, every_10);
    assert_eq!(cli(&["--solve-every", "50"]), every_50);
    assert_eq!(cli(&["--solve-every", "10"]), every_10);
    // The default with an unknown association is incremental smoothing.
    assert_eq!(cli(&[]), incremental);
    assert_eq!(cli(&["--incremental"]), incremental);
}

#[test]
fn a_users_log_runs_with_the_default_association_and_out_writes_metrics_and_errors() {
    let dir = scratch("own-log");
    let log = dir.join("log.json");
    simulate_loop(&log);
    // The same log without its ids, as a user's own data would come.
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&log).unwrap()).unwrap();
    for step in value["steps"].as_array_mut().unwrap() {
        for o in step["observations"].as_array_mut().unwrap() {
            o["id"] = serde_json::Value::Null;
        }
    }
    let anonymous = dir.join("anonymous.json");
    std::fs::write(&anonymous, serde_json::to_string(&value).unwrap()).unwrap();
    for (file, backend, expected) in [
        (&log, "ekf", "known"),
        (&anonymous, "ekf", "jcbb"),
        (&anonymous, "fastslam2", "ml"),
    ] {
        let out = dir.join(format!("out-{backend}-{expected}"));
        let (ok, stdout, err) = slam(&[
            "run",
            "--backend",
            backend,
            "--log",
            file.to_str().unwrap(),
            "--particles",
            "20",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert!(ok, "{backend} on {}: {err}", file.display());
        let summary = last_json(&stdout);
        let metrics: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
        assert_eq!(metrics["run"]["assoc"], expected, "{backend}");
        assert_eq!(metrics["run"]["backend"], backend);
        assert_eq!(metrics["run"]["log"]["path"], file.to_str().unwrap());
        assert_eq!(metrics["ate_rmse"], summary["ate_rmse"]);
        assert!(
            summary["ate_rmse"].as_f64().unwrap() < 0.2,
            "{backend}/{expected}: {summary}"
        );
        // The plot shows the estimate as the headline (aligned) ATE scores it, and says so.
        let plot = std::fs::read_to_string(out.join("plot.svg")).unwrap();
        assert!(plot.contains("(aligned to the reference as for the ATE)"), "{backend}");
        let over_time = std::fs::read_to_string(out.join("errors.svg")).unwrap();
        assert!(
            over_time.contains("aligned position error") && over_time.ends_with("</svg>\n"),
            "{backend}"
        );
        // errors.csv: the RMS of its columns is the ATE, aligned and not.
        let errors = std::fs::read_to_string(out.join("errors.csv")).unwrap();
        let rows: Vec<Vec<f64>> = errors
            .lines()
            .skip(1)
            .map(|l| l.split(',').take(3).map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), summary["matched_poses"].as_u64().unwrap() as usize);
        let rms = |c: usize| (rows.iter().map(|r| r[c] * r[c]).sum::<f64>() / rows.len() as f64).sqrt();
        assert!((rms(1) - summary["ate_rmse"].as_f64().unwrap()).abs() < 1e-12);
        assert!((rms(2) - summary["ate_rmse_unaligned"].as_f64().unwrap()).abs() < 1e-12);
    }
    let (ok, _, err) = slam(&["run", "--backend", "ekf", "--log", "/nonexistent/log.json"]);
    assert!(!ok && err.contains("/nonexistent/log.json"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn quiet_keeps_only_results_and_errors() {
    let dir = scratch("quiet");
    let log = dir.join("log.json");
    let (ok, stdout, stderr) = slam(&[
        "--quiet",
        "simulate",
        "--scenario",
        "loop",
        "--out",
        log.to_str().unwrap(),
    ]);
    assert!(ok && stdout.is_empty() && stderr.is_empty(), "{stdout}{stderr}");
    let out = dir.join("out");
    let (ok, stdout, stderr) = slam(&[
        "run",
        "-q",
        "--backend",
        "ekf",
        "--log",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok && stderr.is_empty(), "{stderr}");
    // The metrics are the result; the list of written files is not.
    assert!(
        stdout.contains("ATE RMSE aligned") && !stdout.contains("wrote"),
        "{stdout}"
    );
    assert!(out.join("plot.png").is_file());
    let (ok, _, stderr) = slam(&["-q", "run", "--backend", "ekf", "--log", "/nonexistent.json"]);
    assert!(
        !ok && stderr.contains("/nonexistent.json"),
        "errors still print: {stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
