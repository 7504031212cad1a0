//! The `slam` binary on malformed files: each run exits with status 1 (an error, not a
//! panic's 101) and prints `error: FILE:LINE: reason` naming the file and the line.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slam-malformed-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run `slam args`, require exit status 1 and return stderr.
fn fails(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_slam")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "slam {args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "slam {args:?}: {stderr}");
    stderr
}

fn write(dir: &Path, name: &str, text: &[u8]) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

#[test]
fn optimize_reports_the_file_and_line_of_each_malformed_graph() {
    let dir = scratch("optimize");
    let odo = "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n";
    let mut long = odo.as_bytes().to_vec();
    long.extend(std::iter::repeat_n(b'1', slam::graph::io::MAX_LINE_BYTES + 1));
    let cases: Vec<(&str, Vec<u8>, usize, &str)> = vec![
        (
            "nan.g2o",
            format!("{odo}VERTEX_SE2 1 NaN 0 0\n").into_bytes(),
            3,
            "is not finite",
        ),
        (
            "truncated.g2o",
            format!("{odo}EDGE_SE2 1 2 1 0 0 1 0 0 1\n").into_bytes(),
            3,
            "EDGE_SE2 needs 11 values, found 9",
        ),
        (
            "duplicate.g2o",
            format!("{odo}VERTEX_SE2 0 0 0 0\n").into_bytes(),
            3,
            "duplicate vertex 0",
        ),
        (
            "missing.g2o",
            format!("{odo}EDGE_SE2_XY 9 3 1 1 1 0 1\n").into_bytes(),
            3,
            "vertex 9 is not defined",
        ),
        (
            "negative.g2o",
            "EDGE_SE2 0 1 1 0 0 -1 0 0 -1 0 -1\n".into(),
            1,
            "not positive definite",
        ),
        ("empty.g2o", Vec::new(), 1, "no vertex or edge records"),
        ("long.g2o", long, 3, "line is longer than"),
    ];
    for (name, text, line, reason) in cases {
        let path = write(&dir, name, &text);
        let stderr = fails(&["optimize", &path]);
        assert!(
            stderr.contains(&format!("{path}:{line}: ")) && stderr.contains(reason),
            "{name}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn run_reports_the_file_and_line_of_a_malformed_dataset() {
    let dir = scratch("run");
    write(&dir, "sensor_data.dat", b"ODOMETRY 0 1 0\nSENSOR 1 inf 0\n");
    write(&dir, "world.dat", b"1 2 0\n");
    let spec = format!("freiburg:{}", dir.display());
    let stderr = fails(&["run", "--dataset", &spec]);
    let expected = format!(
        "{}:2: `inf` is not a finite number",
        dir.join("sensor_data.dat").display()
    );
    assert!(stderr.contains(&expected), "{stderr}");

    let isam = write(
        &dir,
        "victoriaPark.txt",
        b"ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\nLANDMARK 7 0 1 1 1 0 1\n",
    );
    let spec = format!("victoria-park-isam:{}", dir.display());
    let stderr = fails(&["run", "--backend", "ekf", "--dataset", &spec]);
    assert!(
        stderr.contains(&format!("{isam}:2: landmark seen from pose 7")),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_reports_the_file_and_line_of_malformed_json() {
    let dir = scratch("eval");
    let estimate = write(
        &dir,
        "estimate.json",
        b"{\"backend\": \"x\", \"poses\": [], \"landmarks\": []}",
    );
    let truth = write(&dir, "truth.json", b"{\n  \"metadata\": {\n    \"name\": 7,\n");
    let stderr = fails(&["eval", "--estimate", &estimate, "--truth", &truth]);
    assert!(
        stderr.contains(&format!("{truth}:3: invalid JSON at column")),
        "{stderr}"
    );
    let bad_estimate = write(&dir, "bad_estimate.json", b"{\"backend\": \"x\",\n\"poses\": [1e999]}");
    let stderr = fails(&["eval", "--estimate", &bad_estimate, "--truth", &truth]);
    assert!(stderr.contains(&format!("{bad_estimate}:2: invalid JSON")), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One odometry row with v = 1e200 (finite, but its motion noise overflows): every back
/// end refuses the log, naming the step, and writes nothing.
#[test]
fn an_overflowing_control_is_refused_by_every_back_end_and_nothing_is_written() {
    let dir = scratch("overflow");
    let odometry = write(
        &dir,
        "odo.csv",
        b"time,v,omega\n0.1,1,0\n0.2,1,0\n0.3,1e200,0\n0.4,1,0\n",
    );
    let observations = write(&dir, "obs.csv", b"time,range,bearing,id\n0.1,5,0.1,1\n0.4,4.7,0.1,1\n");
    for backend in ["odometry", "ekf", "fastslam1", "fastslam2", "graph", "ekf-graph"] {
        let out = dir.join(backend);
        let stderr = fails(&[
            "run",
            "--backend",
            backend,
            "--odometry",
            &odometry,
            "--observations",
            &observations,
            "--motion",
            "velocity:0.1,0.1",
            "--sensor",
            "range_bearing:0.1,0.1",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            stderr.contains("step 2: motion noise of the control"),
            "{backend}: {stderr}"
        );
        assert!(!out.exists(), "{backend} wrote {}", out.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
