//! `slam run --save-state` and `--resume` through the binary: a run stopped part-way and
//! resumed from its state file writes the same estimate, byte for byte, as the uninterrupted
//! run, for every back end that has a state file; a state file that cannot be resumed is
//! refused with the reason; and a `kill -9` while the state is being rewritten leaves a
//! whole state file, never a partial one.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn slam(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8(out.stderr).unwrap())
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slam-resume-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The arguments of `slam run` of `backend` with `assoc` on the loop scenario (seed 3), with
/// `extra` arguments.
fn loop_args<'a>(backend: &'a str, assoc: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "run",
        "--backend",
        backend,
        "--assoc",
        assoc,
        "--particles",
        "30",
        "--scenario",
        "loop",
        "--seed",
        "3",
        "--json",
    ];
    args.extend_from_slice(extra);
    args
}

/// `slam run` with [`loop_args`]; it must succeed.
fn run(backend: &str, assoc: &str, extra: &[&str]) {
    let (ok, err) = slam(&loop_args(backend, assoc, extra));
    assert!(ok, "{backend}/{assoc} {extra:?}: {err}");
}

#[test]
fn a_resumed_run_writes_the_estimate_of_the_uninterrupted_one() {
    for (backend, assoc) in [
        ("ekf", "known"),
        ("ekf", "jcbb"),
        ("fastslam1", "known"),
        ("fastslam2", "ml"),
        ("graph", "known"),
        ("graph", "jcbb"),
    ] {
        let dir = scratch(&format!("{backend}-{assoc}"));
        let (full, resumed, state) = (dir.join("full"), dir.join("resumed"), dir.join("state.json"));
        run(backend, assoc, &["--out", text(&full)]);
        // Stopped at t = 30 s (300 of the 500 steps), saving every 125 steps and at the end.
        run(
            backend,
            assoc,
            &["--until", "30.05", "--save-state", text(&state), "--save-every", "125"],
        );
        let header: serde_json::Value = serde_json::from_slice(&std::fs::read(&state).unwrap()).unwrap();
        assert_eq!(header["backend"], backend);
        assert_eq!(header["steps"], 300, "{backend}: the last save is after the last step");
        run(backend, assoc, &["--resume", text(&state), "--out", text(&resumed)]);
        let (a, b) = (
            std::fs::read(full.join("estimate.json")).unwrap(),
            std::fs::read(resumed.join("estimate.json")).unwrap(),
        );
        assert!(a == b, "{backend}/{assoc}: the resumed estimate differs");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// FastSLAM saved with negative evidence, a new-landmark likelihood and the merge resumes
/// with them: repeating the flags or leaving out `--existence` and `--merge` gives the
/// uninterrupted run's estimate; another `--merge` or `--existence`, or a `--p0` other than
/// the saved one (left out: the default), is refused with the saved value.
#[test]
fn a_resumed_fastslam_keeps_the_settings_it_was_saved_with() {
    let dir = scratch("fastslam-settings");
    let (full, state) = (dir.join("full"), dir.join("state.json"));
    let settings = ["--existence", "20,3.1,-1,0.9", "--p0", "1e-4", "--merge", "4"];
    run(
        "fastslam2",
        "ml-sampled",
        &[&settings[..], &["--out", text(&full)]].concat(),
    );
    run(
        "fastslam2",
        "ml-sampled",
        &[&settings[..], &["--until", "30.05", "--save-state", text(&state)]].concat(),
    );
    let expected = std::fs::read(full.join("estimate.json")).unwrap();
    for (i, flags) in [&settings[..], &["--p0", "1e-4"]].into_iter().enumerate() {
        let out = dir.join(format!("resumed{i}"));
        run(
            "fastslam2",
            "ml-sampled",
            &[flags, &["--resume", text(&state), "--out", text(&out)]].concat(),
        );
        assert!(
            std::fs::read(out.join("estimate.json")).unwrap() == expected,
            "resumed with {flags:?}"
        );
    }
    for (flags, saved) in [
        (&["--p0", "1e-4", "--merge", "9"][..], "--merge 4"),
        (&["--p0", "1e-4", "--existence", "10,3.1,-1,0.9"][..], "--existence"),
        (&[][..], "--p0 0.0001"),
    ] {
        let args = loop_args(
            "fastslam2",
            "ml-sampled",
            &[&["--resume", text(&state)], flags].concat(),
        );
        let (ok, err) = slam(&args);
        assert!(!ok && err.contains(&format!("saved with {saved}")), "{flags:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_state_file_that_cannot_be_resumed_is_refused_with_the_reason() {
    let dir = scratch("refused");
    let state = dir.join("state.json");
    run("ekf", "known", &["--save-state", text(&state), "--save-every", "100"]);
    let bytes = std::fs::read(&state).unwrap();
    let refused = |backend: &str, file: &Path, until: Option<&str>| {
        let mut args = vec!["run", "--backend", backend, "--scenario", "loop", "--seed", "3"];
        args.extend(until.map(|u| ["--until", u]).into_iter().flatten());
        args.extend(["--resume", text(file)]);
        let (ok, err) = slam(&args);
        assert!(!ok, "{backend} resumed {}", file.display());
        assert!(!err.contains("panicked"), "{err}");
        err
    };
    // Another back end's file.
    let err = refused("graph", &state, None);
    assert!(err.contains("of back end `ekf`, not `graph`"), "{err}");
    // Cut short: a copy truncated at half its length.
    let truncated = dir.join("truncated.json");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let err = refused("ekf", &truncated, None);
    assert!(err.contains("truncated.json") && err.contains("JSON"), "{err}");
    // Not a state file at all: a log.
    let log = dir.join("log.json");
    let (ok, err) = slam(&["simulate", "--scenario", "loop", "--out", text(&log)]);
    assert!(ok, "{err}");
    let err = refused("ekf", &log, None);
    assert!(err.contains("log.json"), "{err}");
    // Saved after all 500 steps, resumed on the first 200.
    let err = refused("ekf", &state, Some("20.05"));
    assert!(
        err.contains("saved after 500 steps") && err.contains("only 200"),
        "{err}"
    );
    // A back end without a state file.
    let err = refused("odometry", &state, None);
    assert!(err.contains("has no state file"), "{err}");
    // The state file may not overwrite an input.
    let (ok, err) = slam(&[
        "run",
        "--backend",
        "ekf",
        "--log",
        text(&log),
        "--save-state",
        text(&log),
    ]);
    assert!(!ok && err.contains("would overwrite the input"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Kill the run with SIGKILL at several moments while it rewrites its state file after every
/// step: each time, the file is absent (killed before the first save) or a whole state file
/// that resumes, never a partial one.
#[test]
fn a_kill_during_a_save_leaves_a_whole_state_file() {
    let dir = scratch("kill");
    let state = dir.join("state.json");
    let mut resumable = 0;
    // The EKF on the city scenario (seed 1), then `extra`.
    let city = |extra: &[&str]| -> Vec<String> {
        let run = ["run", "--backend", "ekf", "--scenario", "city", "--seed", "1"];
        run.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    for delay_ms in [150, 300, 450, 600, 750, 900, 1050, 1200] {
        let _ = std::fs::remove_file(&state);
        let mut child = Command::new(env!("CARGO_BIN_EXE_slam"))
            .args(city(&["--json", "--save-state", text(&state), "--save-every", "1"]))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap();
        child.wait().unwrap();
        if !state.exists() {
            continue;
        }
        let args = city(&["--until", "2", "--resume", text(&state)]);
        let (ok, err) = slam(&args.iter().map(String::as_str).collect::<Vec<_>>());
        // Resuming on the first 2 s of the log: a state from later is refused as past the
        // end, which proves it was read whole; one from earlier runs.
        assert!(
            ok || err.contains("it is not a state of a run on this log"),
            "after a kill at {delay_ms} ms: {err}"
        );
        resumable += 1;
    }
    assert!(
        resumable >= 4,
        "only {resumable} of 8 runs lived long enough to save a state"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != "state.json")
        .collect();
    // Temporary files of a killed save may remain beside the target; they never replace it.
    assert!(
        leftovers.iter().all(|n| n.to_string_lossy().contains("tmp")),
        "{leftovers:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
