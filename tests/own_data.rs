//! A user's own data through the CLI: a log written by `slam simulate --out` (JSON) and
//! `--tables`, its ids then removed as a user's data would come, run by every back
//! end with `slam run --log` and with `slam run --odometry ... --observations ...`. Both must
//! give the library's estimate on the same log to 1e-12.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use slam::core::{DynOnlineSlam, Estimate, Log, run_log};

const SEED: u64 = 4;
const PARTICLES: usize = 20;

fn slam(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slam-own-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The loop scenario of seed [`SEED`] with every id removed.
fn anonymous_loop() -> Log {
    let mut log = slam::sim::Scenario::Loop.generate(SEED).unwrap();
    for o in log.steps.iter_mut().flat_map(|s| s.observations.iter_mut()) {
        o.id = None;
    }
    log
}

/// Each back end as the library builds it, with the CLI's defaults for a log without ids
/// (`jcbb`, or `ml` for FastSLAM; [`slam::assoc::Strategy::default_for`]).
fn library(backend: &str, log: &Log) -> Estimate {
    use slam::assoc::Strategy;
    use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
    use slam::graph::online::{GraphSlam, GraphSlamConfig};
    let strategy = Strategy::default_for(log, backend.starts_with("fastslam"));
    let fastslam = |variant| -> Box<dyn DynOnlineSlam> {
        let mut config = FastSlamConfig::new(variant, PARTICLES, SEED);
        config.candidates = CandidateSearch::for_strategy(strategy);
        let factory: AssociatorFactory = std::sync::Arc::new(move |seed| strategy.build(seed));
        Box::new(FastSlam::for_log(log, factory, config).unwrap())
    };
    let mut slam: Box<dyn DynOnlineSlam> = match backend {
        "odometry" => Box::new(slam::sim::DeadReckoning::for_log(log)),
        "ekf" => {
            Box::new(slam::ekf::EkfSlam::for_log(log, strategy.build(SEED), slam::ekf::EkfConfig::default()).unwrap())
        }
        "fastslam1" => fastslam(Variant::V1),
        "fastslam2" => fastslam(Variant::V2),
        "graph" => {
            Box::new(GraphSlam::for_log(log, strategy.build(SEED), GraphSlamConfig::for_strategy(strategy)).unwrap())
        }
        "ekf-graph" => Box::new(
            slam::smoothing::EkfAssociatedGraph::for_log(
                log,
                strategy.build(SEED),
                slam::ekf::EkfConfig::default(),
                GraphSlamConfig::default(),
            )
            .unwrap(),
        ),
        other => panic!("{other}"),
    };
    run_log(slam.as_mut(), log).unwrap()
}

/// The estimate `slam run --backend B INPUT... --out DIR` wrote.
fn cli(backend: &str, input: &[&str], out: &Path) -> Estimate {
    let particles = PARTICLES.to_string();
    let seed = SEED.to_string();
    let mut args = vec!["run", "--backend", backend, "--particles", &particles, "--seed", &seed];
    args.extend_from_slice(input);
    args.extend_from_slice(&["--out", out.to_str().unwrap(), "--json"]);
    let (ok, _, err) = slam(&args);
    assert!(ok, "{backend} {input:?}: {err}");
    slam::sim::export::json::read_json(&out.join("estimate.json")).unwrap()
}

fn assert_close(what: &str, a: &Estimate, b: &Estimate) {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs()));
    assert_eq!(a.poses.len(), b.poses.len(), "{what}: poses");
    assert_eq!(a.landmarks.len(), b.landmarks.len(), "{what}: landmarks");
    for (p, q) in a.poses.iter().zip(&b.poses) {
        assert!(close(p.time, q.time), "{what}: {p:?} {q:?}");
        let (u, v) = (p.pose.to_vector(), q.pose.to_vector());
        assert!(
            u.iter().zip(v.iter()).all(|(x, y)| close(*x, *y)),
            "{what}: {p:?} {q:?}"
        );
    }
    for (l, m) in a.landmarks.iter().zip(&b.landmarks) {
        assert!(
            close(l.position.x, m.position.x) && close(l.position.y, m.position.y),
            "{what}: {l:?} {m:?}"
        );
    }
}

#[test]
fn every_back_end_runs_a_users_log_without_ids_as_json_and_as_tables() {
    let dir = scratch("data");
    let json = dir.join("log.json");
    let tables = dir.join("tables");
    let seed = SEED.to_string();
    let (ok, stdout, err) = slam(&[
        "simulate",
        "--scenario",
        "loop",
        "--seed",
        &seed,
        "--out",
        json.to_str().unwrap(),
        "--tables",
        tables.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    // The ids removed, as a user's own data would come: null in the JSON, an empty `id`
    // column in the observation table.
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for o in value["steps"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .flat_map(|s| s["observations"].as_array_mut().unwrap())
    {
        o["id"] = serde_json::Value::Null;
    }
    std::fs::write(&json, serde_json::to_string(&value).unwrap()).unwrap();
    let observations = tables.join("observations.csv");
    let text = std::fs::read_to_string(&observations).unwrap();
    let anonymous: String = text
        .lines()
        .map(|l| format!("{},\n", l.rsplit_once(',').unwrap().0))
        .collect::<String>()
        .replacen("time,range,bearing,\n", "time,range,bearing,id\n", 1);
    std::fs::write(&observations, anonymous).unwrap();
    let flags = |name: &str| {
        let line = stdout
            .lines()
            .find_map(|l| l.strip_prefix("read them with: slam run "))
            .unwrap();
        let words: Vec<&str> = line.split(' ').collect();
        let at = words.iter().position(|w| *w == name).unwrap();
        words[at + 1].to_string()
    };
    let (motion, sensor) = (flags("--motion"), flags("--sensor"));
    let log = anonymous_loop();
    assert_eq!(
        slam::sim::datasets::read_log_json(&json).unwrap(),
        log,
        "the CLI's log without ids"
    );
    let table = |name: &str| tables.join(name).to_str().unwrap().to_string();
    let (odometry, observations, reference, landmarks) = (
        table("odometry.csv"),
        table("observations.csv"),
        table("reference.csv"),
        table("landmarks.csv"),
    );
    let from_tables = [
        "--odometry",
        &odometry,
        "--observations",
        &observations,
        "--motion",
        &motion,
        "--sensor",
        &sensor,
        "--reference",
        &reference,
        "--landmarks",
        &landmarks,
    ];
    for backend in ["odometry", "ekf", "fastslam1", "fastslam2", "graph", "ekf-graph"] {
        let expected = library(backend, &log);
        assert!(expected.poses.len() > 400, "{backend}");
        let from_json = cli(
            backend,
            &["--log", json.to_str().unwrap()],
            &dir.join(format!("{backend}-json")),
        );
        assert_close(&format!("{backend}, --log"), &from_json, &expected);
        let from_csv = cli(backend, &from_tables, &dir.join(format!("{backend}-csv")));
        assert_close(&format!("{backend}, tables"), &from_csv, &expected);
        if backend != "odometry" {
            assert!(!expected.landmarks.is_empty(), "{backend} maps nothing");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulate_prints_the_flags_that_read_its_tables() {
    let dir = scratch("flags");
    let (ok, stdout, err) = slam(&[
        "simulate",
        "--scenario",
        "loop",
        "--seed",
        "1",
        "--tables",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let command = stdout
        .lines()
        .find_map(|l| l.strip_prefix("read them with: slam "))
        .unwrap();
    let mut args: Vec<&str> = command.split(' ').collect();
    args.extend(["--backend", "ekf", "--json"]);
    let (ok, stdout, err) = slam(&args);
    assert!(ok, "{err}");
    let from_tables: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    let (ok, stdout, err) = slam(&["run", "--backend", "ekf", "--scenario", "loop", "--seed", "1", "--json"]);
    assert!(ok, "{err}");
    let simulated: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    for metric in ["ate_rmse", "landmark_rmse", "nees_mean"] {
        assert!(from_tables[metric].is_number(), "{metric}: {from_tables}");
        assert_eq!(from_tables[metric], simulated[metric], "{metric}");
    }
    // Flags that belong to the tables are refused without them, and a table's bad line is named.
    let (ok, _, err) = slam(&[
        "run",
        "--backend",
        "ekf",
        "--scenario",
        "loop",
        "--motion",
        "velocity:1,1",
    ]);
    assert!(!ok && err.contains("--odometry"), "{err}");
    std::fs::write(dir.join("bad.csv"), "time,v,omega\n0.1,1,zero\n").unwrap();
    let bad = dir.join("bad.csv");
    let (ok, _, err) = slam(&[
        "run",
        "--odometry",
        bad.to_str().unwrap(),
        "--observations",
        dir.join("observations.csv").to_str().unwrap(),
        "--motion",
        "velocity:0.5,0.2",
        "--sensor",
        "range_bearing:0.3,0.03",
    ]);
    assert!(!ok && err.contains("bad.csv:2: `zero` is not a finite number"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
