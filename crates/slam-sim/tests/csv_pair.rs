//! The table form of a log: every simulated log written as tables reads back to the same
//! log, bit for bit; each malformed table is refused naming its file and line.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use slam_core::Pose2;
use slam_sim::Scenario;
use slam_sim::datasets::{CsvPair, ModelSpec, csv_pair_from_readers, load_csv_pair, write_csv_pair};

fn models(motion: &str, sensor: &str) -> (slam_core::MotionModelKind, slam_core::MeasurementModelKind) {
    match (
        motion.parse::<ModelSpec>().unwrap(),
        sensor.parse::<ModelSpec>().unwrap(),
    ) {
        (ModelSpec::Motion(m), ModelSpec::Measurement(s)) => (m, s),
        other => panic!("{other:?}"),
    }
}

#[test]
fn every_simulated_log_survives_the_tables_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("slam-csv-pair-{}", std::process::id()));
    for name in ["classroom", "loop", "clutter", "city:200"] {
        for seed in [0, 3] {
            let log = name.parse::<Scenario>().unwrap().generate(seed).unwrap();
            let (motion, sensor) = write_csv_pair(&log, &dir).unwrap();
            let back = load_csv_pair(
                &dir.join("odometry.csv"),
                &dir.join("observations.csv"),
                Some(&dir.join("reference.csv")),
                Some(&dir.join("landmarks.csv")),
                models(&motion, &sensor),
                log.initial_pose,
            )
            .unwrap();
            assert_eq!(back.motion, log.motion, "{name}");
            assert_eq!(back.measurement, log.measurement, "{name}");
            assert_eq!(back.start_time, log.start_time, "{name}");
            assert_eq!(back.steps, log.steps, "{name} seed {seed}");
            assert!(
                back.metadata.warnings.is_empty(),
                "{name}: {:?}",
                back.metadata.warnings
            );
            let (t, u) = (back.truth.unwrap(), log.truth.clone().unwrap());
            assert_eq!((t.poses, t.landmarks), (u.poses, u.landmarks), "{name}");
        }
    }
    // A reference table cut at a line boundary, to its first half: warned about.
    let log = "city:200".parse::<Scenario>().unwrap().generate(3).unwrap();
    let (motion, sensor) = write_csv_pair(&log, &dir).unwrap();
    let text = std::fs::read_to_string(dir.join("reference.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let cut: String = lines[..lines.len() / 2].iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(dir.join("reference.csv"), cut).unwrap();
    let back = load_csv_pair(
        &dir.join("odometry.csv"),
        &dir.join("observations.csv"),
        Some(&dir.join("reference.csv")),
        None,
        models(&motion, &sensor),
        log.initial_pose,
    )
    .unwrap();
    let warnings = &back.metadata.warnings;
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("reference.csv: its") && warnings[0].contains("reference poses end at"),
        "{warnings:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn model_specs_parse_print_and_refuse() {
    for spec in [
        "velocity:0.5,0.17453292519943295",
        "ackermann:2.83,0.76,0.05,0.01",
        "odometry_increment:0.1,0.05,0.02",
        "rot_trans_rot:0.1,0.01,0.05,0.1",
        "world_translation:1,1",
        "range_bearing:0.3,0.03",
        "range_bearing:0.3,0.03,0.5,0,0.1",
        "world_offset:1,2",
        "robot_frame_offset:1,2",
    ] {
        assert_eq!(spec.parse::<ModelSpec>().unwrap().to_string(), spec);
    }
    for (spec, says) in [
        ("velocity:0.5", "expected velocity:SIGMA_V,SIGMA_OMEGA"),
        ("velocity:0.5,abc", "parameters must be finite numbers"),
        ("velocity:-1,0.1", "sigma_v"),
        (
            "range_bearing:0.3,0.03,1",
            "expected range_bearing:SIGMA_RANGE,SIGMA_BEARING[,X,Y,THETA]",
        ),
        ("unicycle:1", "unknown model"),
    ] {
        let err = spec.parse::<ModelSpec>().unwrap_err().to_string();
        assert!(err.contains(says), "{spec}: {err}");
    }
}

fn read(odometry: &str, observations: &str) -> Result<slam_core::Log, String> {
    let pair = CsvPair {
        odometry: (odometry.as_bytes(), Path::new("odo.csv")),
        observations: (observations.as_bytes(), Path::new("obs.tsv")),
        reference: None,
        landmarks: None,
    };
    csv_pair_from_readers(
        pair,
        models("velocity:0.1,0.1", "range_bearing:0.1,0.01"),
        Pose2::identity(),
    )
    .map_err(|e| e.to_string())
}

#[test]
fn tables_without_dt_take_the_time_between_rows_and_tabs_work() {
    let log = read(
        "# wheel odometry\ntime,omega,v\n10,0,1\n10.5,0.2,1\n11.5,0,2\n",
        "time\trange\tbearing\tid\n10\t5\t0.1\t\n11.5\t4\t-0.2\t3\n",
    )
    .unwrap();
    assert_eq!(log.start_time, 10.0);
    let dts: Vec<f64> = log
        .steps
        .iter()
        .map(|s| match s.control {
            Some(slam_core::Control::Velocity { dt, .. }) => dt,
            _ => f64::NAN,
        })
        .collect();
    assert_eq!(dts, vec![0.0, 0.5, 1.0]);
    assert_eq!(log.steps[0].observations[0].id, None);
    assert_eq!(log.steps[2].observations[0].id, Some(slam_core::LandmarkId(3)));
}

#[test]
fn malformed_tables_are_refused_by_file_and_line() {
    let odometry = "time,v,omega,dt\n0.1,1,0,0.1\n0.2,1,0,0.1\n";
    let observations = "time,range,bearing,id\n0.1,5,0.1,1\n";
    assert!(read(odometry, observations).is_ok());
    for (odo, obs, says) in [
        (
            "time,v,omega,speed\n",
            observations,
            "odo.csv:1: unknown column `speed` (this table has columns time, v, omega, dt)",
        ),
        (
            "time,v\n0.1,1\n",
            observations,
            "odo.csv:1: missing column `omega` (this table needs time, v, omega)",
        ),
        (
            "time,v,omega,dt\n0.1,1,x,0.1\n",
            observations,
            "odo.csv:2: `x` is not a finite number",
        ),
        (
            "time,v,omega,dt\n0.3,1,0,0.1\n0.2,1,0,0.1\n",
            observations,
            "odo.csv:3: time 0.2 is before the previous row's 0.3",
        ),
        ("time,v,omega,dt\n", observations, "odo.csv:2: no data rows"),
        (
            odometry,
            "time,range,bearing,id\n0.15,5,0.1,1\n",
            "obs.tsv:2: time 0.15 is not the time of an odometry row in odo.csv",
        ),
        (
            odometry,
            "time,range,bearing,id\n0.1,5,0.1,one\n",
            "obs.tsv:2: `one` is not a non-negative integer id",
        ),
        (
            odometry,
            "time,range,bearing,id\n0.1,5\n",
            "obs.tsv:2: expected 3 numbers, found 2 fields",
        ),
        (
            odometry,
            "time,range,bearing,id\n0.1,-5,0.1,1\n",
            "odo.csv: invalid log: step 0",
        ),
    ] {
        let err = read(odo, obs).unwrap_err();
        assert!(err.starts_with(says), "got `{err}`, expected `{says}`");
    }
}
