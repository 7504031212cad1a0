//! Every loader on the real files, counts checked against `shared/data/README.md`. Each test
//! prints `skipping: ...` and passes when the data folder is absent.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use slam_core::{Control, Log, datasets::dataset_path};
use slam_sim::Dataset;
use slam_sim::datasets::{
    DatasetKind, UTIAS_ROBOTS, load_freiburg, load_isam, load_utias, load_victoria_park, utias_robot_folder,
};
use slam_sim::metrics::{ate, match_by_time};
use slam_sim::{DeadReckoning, evaluate};

fn folder(relative: &str) -> Option<std::path::PathBuf> {
    match dataset_path(relative) {
        Ok(p) => Some(p),
        Err(reason) => {
            println!("skipping: {reason}");
            None
        }
    }
}

fn observations(log: &Log) -> usize {
    log.steps.iter().map(|s| s.observations.len()).sum()
}

fn controls(log: &Log) -> usize {
    log.steps.iter().filter(|s| s.control.is_some()).count()
}

fn dead_reckon(log: &Log) -> slam_core::Estimate {
    let mut dr = DeadReckoning::for_log(log);
    slam_core::run_log(&mut dr, log).unwrap()
}

#[test]
fn freiburg_counts_match_the_readme() {
    let Some(dir) = folder("landmark_2d/freiburg_course") else {
        return;
    };
    let log = load_freiburg(&dir).unwrap();
    assert_eq!(controls(&log), 331);
    // 1212 SENSOR lines, one of them (line 1541) with range -0.035 m, skipped and reported.
    assert_eq!(observations(&log), 1211);
    assert_eq!(log.metadata.extra["skipped_nonpositive_ranges"], "1");
    assert_eq!(log.metadata.warnings.len(), 1);
    assert!(
        log.metadata.warnings[0]
            .ends_with("sensor_data.dat: skipped 1 measurement with a range <= 0 (first at line 1541)"),
        "{:?}",
        log.metadata.warnings
    );
    let truth = log.truth.as_ref().unwrap();
    assert_eq!(truth.landmarks.len(), 9);
    assert!(
        log.steps
            .iter()
            .flat_map(|s| &s.observations)
            .all(|o| o.id.is_some_and(|id| (1..=9).contains(&id.0)))
    );
    let first = &log.steps[0];
    assert!(matches!(first.control, Some(Control::RotTransRot { rot1, .. }) if (rot1 - 0.100692392654).abs() < 1e-12));
    assert_eq!(first.observations.len(), 2);
}

#[test]
fn utias_counts_match_the_readme() {
    let Some(dir) = folder("landmark_2d/utias_mrclam/MRCLAM_Dataset1_Robot1") else {
        return;
    };
    let log = load_utias(&dir).unwrap();
    // 75000 rows on the 50 Hz grid: the first is the start, each later one a control.
    assert_eq!(log.steps.len(), 75_000);
    assert_eq!(controls(&log), 74_999);
    // 5723 measurements, 952 of them of robots 2-5.
    assert_eq!(observations(&log), 5723 - 952);
    assert_eq!(log.metadata.extra["dropped_robot_observations"], "952");
    assert_eq!(log.metadata.extra["skipped_unknown_barcodes"], "0");
    assert!(log.metadata.warnings.is_empty());
    let truth = log.truth.as_ref().unwrap();
    assert_eq!(truth.poses.len(), 75_000);
    assert_eq!(truth.landmarks.len(), 15);
    assert!(truth.landmarks.iter().all(|l| (6..=20).contains(&l.id.0)));
    // Row index times, not the 5-digit column: row 50000 is at 1000.00 s exactly.
    assert!((truth.poses[50_001].time - 1000.02).abs() < 1e-9);
    assert_eq!(log.initial_pose.x, 3.5732);
    let estimate = dead_reckon(&log);
    let m = evaluate(&log, &estimate);
    println!("UTIAS dead reckoning: {m}");
    assert_eq!(m.matched_poses, 75_000);
}

/// Per robot of MRCLAM Dataset 1: measurement rows, those of other robots (dropped), and
/// those of barcode 43, which `Barcodes.dat` does not list (skipped). Counted with awk on
/// the files: `awk '{print $2}' RobotN_Measurement.dat | sort | uniq -c`, barcodes mapped
/// through `Barcodes.dat` (robots are subjects 1-5, barcodes 5, 14, 41, 32, 23).
const MRCLAM1: [(usize, usize, usize, usize); UTIAS_ROBOTS] = [
    (1, 5723, 952, 0),
    (2, 6699, 1156, 0),
    (3, 8742, 1969, 2),
    (4, 3991, 722, 0),
    (5, 8792, 1654, 1),
];

#[test]
fn utias_all_five_robots_load_with_their_skip_counts() {
    for (robot, rows, of_robots, skipped) in MRCLAM1 {
        let Some(dir) = folder(&utias_robot_folder(robot)) else {
            return;
        };
        // `utias:robotN` names the same folder.
        let spec: Dataset = format!("utias:robot{robot}").parse().unwrap();
        assert_eq!(spec.folder().unwrap(), dir);
        let log = load_utias(&dir).unwrap();
        let extra = &log.metadata.extra;
        println!(
            "robot {robot}: {} observations, dropped {}, skipped {}; warnings {:?}",
            observations(&log),
            extra["dropped_robot_observations"],
            extra["skipped_unknown_barcodes"],
            log.metadata.warnings
        );
        assert!(log.metadata.source.contains(&format!("Robot{robot}")));
        assert_eq!(log.steps.len(), 75_000, "robot {robot}");
        assert_eq!(log.truth.as_ref().unwrap().poses.len(), 75_000, "robot {robot}");
        assert_eq!(log.truth.as_ref().unwrap().landmarks.len(), 15, "robot {robot}");
        assert_eq!(observations(&log), rows - of_robots - skipped, "robot {robot}");
        assert_eq!(
            extra["dropped_robot_observations"],
            of_robots.to_string(),
            "robot {robot}"
        );
        assert_eq!(extra["skipped_unknown_barcodes"], skipped.to_string(), "robot {robot}");
        let per_barcode: Vec<_> = extra
            .keys()
            .filter(|k| k.starts_with("skipped_unknown_barcode_"))
            .collect();
        if skipped == 0 {
            assert!(
                per_barcode.is_empty() && log.metadata.warnings.is_empty(),
                "robot {robot}"
            );
        } else {
            assert_eq!(per_barcode, ["skipped_unknown_barcode_43"], "robot {robot}");
            assert_eq!(extra["skipped_unknown_barcode_43"], skipped.to_string());
            let noun = if skipped == 1 { "measurement" } else { "measurements" };
            let first_line = if robot == 3 { 4938 } else { 1853 };
            assert_eq!(
                log.metadata.warnings,
                [format!(
                    "{}: skipped {skipped} {noun} with unknown barcode 43 (not in Barcodes.dat; first at line {first_line})",
                    dir.join(format!("Robot{robot}_Measurement.dat")).display()
                )]
            );
        }
    }
}

#[test]
fn utias_robot_selectors_name_the_shared_folders() {
    assert_eq!(DatasetKind::Utias.default_folder(), utias_robot_folder(1));
    let default: Dataset = "utias".parse().unwrap();
    assert_eq!((default.path.clone(), default.robot), (None, None));
    for spec in ["utias:robot3", "utias:Robot3", "utias:ROBOT3"] {
        let d: Dataset = spec.parse().unwrap();
        assert_eq!((d.kind, d.path, d.robot), (DatasetKind::Utias, None, Some(3)), "{spec}");
    }
    // A folder path is a folder path, also one that ends in a robot's name.
    let d: Dataset = "utias:./robot3".parse().unwrap();
    assert_eq!((d.path, d.robot), (Some("./robot3".into()), None));
    for bad in ["utias:robot0", "utias:robot6", "utias:robot99999999999999999999999"] {
        let err = bad.parse::<Dataset>().map(|_| ()).unwrap_err().to_string();
        assert!(err.contains("robots 1 to 5"), "{bad}: {err}");
    }
    // `robot` not followed by digits only is a folder name.
    for path in ["robot", "robot3x", "robots"] {
        let d: Dataset = format!("utias:{path}").parse().unwrap();
        assert_eq!((d.path, d.robot), (Some(path.into()), None), "{path}");
    }
    // Only utias has robots.
    let d: Dataset = "freiburg:robot3".parse().unwrap();
    assert_eq!((d.path, d.robot), (Some("robot3".into()), None));
}

#[test]
fn victoria_park_raw_counts_match_the_readme() {
    let Some(dir) = folder("landmark_2d/victoria_park") else {
        return;
    };
    let log = load_victoria_park(&dir).unwrap();
    let truth = log.truth.as_ref().unwrap();
    // 4466 fixes read; one isolated jump (t = 1223.284 s, 141 m off its neighbours, which are
    // 18 m apart over 6.6 s) is dropped.
    assert_eq!(log.metadata.extra["gps_fixes_read"], "4466");
    assert_eq!(log.metadata.extra["gps_jumps_dropped"], "1");
    assert_eq!(truth.poses.len(), 4465);
    assert!(!truth.poses.iter().any(|p| (p.time - 1223.284).abs() < 1e-6));
    assert!(truth.poses.iter().all(|p| p.heading.is_none()));
    // The fixes locate the GPS antenna, at the laser mount (3.78 m ahead, 0.50 m left).
    assert_eq!((truth.reference_point.x, truth.reference_point.y), (3.78, 0.50));
    assert_eq!(observations(&log), 52974);
    assert!(log.steps.iter().flat_map(|s| &s.observations).all(|o| o.id.is_none()));
    // Every encoder row but the last opens a control interval; the first steps (laser scans
    // before the first encoder row at 0.973 s) have none.
    let ackermann = log
        .steps
        .iter()
        .filter(|s| matches!(s.control, Some(Control::Ackermann { .. })))
        .count();
    assert!(log.steps[0].control.is_none() && log.steps[0].time == 0.852);
    let after_first_input = log.steps.iter().filter(|s| s.time > 0.973).count();
    assert_eq!(ackermann, after_first_input);
    assert!(log.steps.len() >= 61945);
}

#[test]
fn victoria_park_dead_reckoning_follows_gps_for_the_first_minute() {
    let Some(dir) = folder("landmark_2d/victoria_park") else {
        return;
    };
    let mut log = load_victoria_park(&dir).unwrap();
    log.steps.retain(|s| s.time <= 60.0);
    let truth = log.truth.clone().unwrap();
    let estimate = dead_reckon(&log);
    let gps: Vec<_> = truth.poses.iter().filter(|p| p.time <= 60.0).copied().collect();
    let pairs = match_by_time(&estimate.poses, &gps, 0.05);
    assert!(pairs.len() > 150, "{} GPS fixes matched", pairs.len());
    // The estimate starts at the SLAM frame's origin, the first GPS fix is 2.8 m from it
    // (GPS error and antenna placement), so the comparison is after the best SE(2) alignment;
    // the GPS unit itself is only good to a few metres.
    let aligned = ate(&pairs, true).unwrap();
    let unaligned = ate(&pairs, false).unwrap();
    println!(
        "Victoria Park first 60 s: ATE aligned {:.3} m (max {:.3} m), unaligned {:.3} m (max {:.3} m)",
        aligned.rmse, aligned.max, unaligned.rmse, unaligned.max
    );
    assert!(aligned.rmse < 3.0 && aligned.max < 5.0, "{aligned:?}");
    assert!(
        aligned.alignment.theta.abs() < 0.05,
        "the frames agree in heading: {aligned:?}"
    );
}

#[test]
fn victoria_park_isam_counts_match_the_readme() {
    let Some(dir) = folder("landmark_2d/victoria_park") else {
        return;
    };
    let log = load_isam(&dir.join("victoriaPark.txt"), None, "victoria-park-isam").unwrap();
    assert_eq!(log.steps.len(), 6969);
    assert_eq!(controls(&log), 6968);
    assert_eq!(observations(&log), 3640);
    let ids: std::collections::BTreeSet<_> = log.steps.iter().flat_map(|s| &s.observations).map(|o| o.id).collect();
    assert_eq!(ids.len(), 151);
    // Square-root information 100, 500, 500 and 1.581139: covariance diag(1e-4, 4e-6, 4e-6), 0.4 I.
    match log.motion {
        slam_core::MotionModelKind::OdometryIncrement(m) => {
            assert!((m.covariance[(0, 0)] - 1e-4).abs() < 1e-12 && (m.covariance[(2, 2)] - 4e-6).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    match log.measurement {
        slam_core::MeasurementModelKind::RobotFrameOffset(m) => assert!((m.sigma_x.powi(2) - 0.4).abs() < 1e-6),
        other => panic!("{other:?}"),
    }
}

#[test]
fn city_trees_counts_match_the_readme_and_truth_is_exact() {
    let Some(dir) = folder("landmark_2d/city_trees") else {
        return;
    };
    let log = DatasetKind::CityTrees.load(&dir).unwrap();
    assert_eq!(log.steps.len(), 10_000);
    assert_eq!(controls(&log), 9999);
    assert_eq!(observations(&log), 4443);
    let truth = log.truth.as_ref().unwrap();
    assert_eq!(truth.poses.len(), 10_000);
    assert_eq!(truth.landmarks.len(), 100);
    // The noise-free measurements are consistent: every sighting in the ground-truth file
    // projects onto the same landmark position (checked here through the noisy file's
    // estimate being a few metres off while truth agrees with itself).
    let gt = slam_sim::datasets::parse_isam(&dir.join("cityTrees10000_groundtruth.txt")).unwrap();
    let chain = gt.chain();
    let positions = gt.ground_truth().landmarks;
    let worst = gt
        .sightings
        .iter()
        .map(|(k, j, z)| {
            let p = chain[*k].transform_from(&slam_core::Point2::from(*z));
            let l = positions.iter().find(|l| l.id.0 == *j).unwrap();
            (p - l.position).norm()
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "ground-truth sightings disagree by {worst} m");
    let m = evaluate(&log, &dead_reckon(&log));
    println!("City Trees dead reckoning: {m}");
}

/// A scratch folder with the given files.
fn scratch(name: &str, files: &[(&str, &str)]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("slam-sim-bad-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (file, text) in files {
        std::fs::write(dir.join(file), text).unwrap();
    }
    dir
}

#[test]
fn malformed_files_are_reported_as_file_and_line() {
    let dir = scratch(
        "freiburg",
        &[
            ("sensor_data.dat", "ODOMETRY 0.1 0.1 0\nSENSOR 1 2.0 abc\n"),
            ("world.dat", "1 2 1\n"),
        ],
    );
    let err = load_freiburg(&dir).unwrap_err().to_string();
    assert!(
        err.ends_with("sensor_data.dat:2: `abc` is not a finite number"),
        "{err}"
    );
    std::fs::write(dir.join("sensor_data.dat"), "SENSOR 1 2.0 0.1\n").unwrap();
    let err = load_freiburg(&dir).unwrap_err().to_string();
    assert!(
        err.ends_with("sensor_data.dat:1: SENSOR line before the first ODOMETRY line"),
        "{err}"
    );

    let dir = scratch(
        "isam",
        &[(
            "g.txt",
            "ODOMETRY 0 1 1 0 0 100 0 0 500 0 500\nODOMETRY 1 2 1 0 0 100 0 0 500 0 500\nEDGE2 0 2 2 0 0 100 0 0 500 0 500\n",
        )],
    );
    let err = load_isam(&dir.join("g.txt"), None, "g").unwrap_err().to_string();
    assert!(
        err.contains("g.txt:3: pose edge 0 -> 2 does not continue the odometry chain"),
        "{err}"
    );
    std::fs::write(
        dir.join("g.txt"),
        "ODOMETRY 0 1 1 0 0 100 0 0 500 0 500\nLANDMARK 7 9 1 2 1 0 1\n",
    )
    .unwrap();
    let err = load_isam(&dir.join("g.txt"), None, "g").unwrap_err().to_string();
    assert!(err.contains("g.txt:2: landmark seen from pose 7"), "{err}");

    let dir = scratch(
        "utias",
        &[
            ("Barcodes.dat", "# header\n1 5\n6 72\n"),
            ("Landmark_Groundtruth.dat", "6 1.0 2.0 0.1 0.1\n"),
            ("Robot1_Odometry.dat", "0 0 0\n0.02 0.1 0\n"),
            ("Robot1_Groundtruth.dat", "0 0 0 0\n0.02 0.002 0 0\n"),
            (
                "Robot1_Measurement.dat",
                "0.02 72 1.5 0.1\n0.02 99 1.5 0.1\n0.02 98 1.5 0.1\n",
            ),
        ],
    );
    // Two of three measurements of unknown barcodes: the wrong file.
    let err = load_utias(&dir).unwrap_err().to_string();
    assert!(
        err.contains("Robot1_Measurement.dat:2: barcode 99 is not in Barcodes.dat, and 2 of the file's 3 measurements have barcodes it does not list"),
        "{err}"
    );
    // One of three: skipped and counted.
    std::fs::write(
        dir.join("Robot1_Measurement.dat"),
        "0.02 72 1.5 0.1\n0.02 99 1.5 0.1\n0.02 72 1.5 0.1\n",
    )
    .unwrap();
    let log = load_utias(&dir).unwrap();
    assert_eq!(observations(&log), 2);
    assert_eq!(log.metadata.extra["skipped_unknown_barcode_99"], "1");
    assert!(
        log.metadata.warnings[0].ends_with(
            "Robot1_Measurement.dat: skipped 1 measurement with unknown barcode 99 (not in Barcodes.dat; first at line 2)"
        ),
        "{:?}",
        log.metadata.warnings
    );
    std::fs::write(dir.join("Robot1_Measurement.dat"), "0.02 72 1.5 0.1\n0.02 5 1.5 0.1\n").unwrap();
    let log = load_utias(&dir).unwrap();
    assert_eq!(
        observations(&log),
        1,
        "the observation of robot 1 (barcode 5) is dropped"
    );

    let dir = scratch(
        "vp",
        &[("inputs.dat", "1.0 2.0\n"), ("measurements.dat", ""), ("gps.dat", "")],
    );
    let err = load_victoria_park(&dir).unwrap_err().to_string();
    assert!(
        err.ends_with("inputs.dat:1: expected 3 numbers, found 2 fields"),
        "{err}"
    );
}

/// The first `share` of the lines of `file`, as a file cut at a line boundary would be.
fn first_lines(file: &std::path::Path, share: f64) -> String {
    let text = std::fs::read_to_string(file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let keep = (lines.len() as f64 * share) as usize;
    lines[..keep].iter().map(|l| format!("{l}\n")).collect()
}

#[test]
fn a_dataset_file_cut_at_a_line_boundary_is_warned_about() {
    let (Some(vp), Some(utias)) = (folder("landmark_2d/victoria_park"), folder(&utias_robot_folder(1))) else {
        return;
    };
    // The published files cover their runs: no warning.
    assert!(load_victoria_park(&vp).unwrap().metadata.warnings.is_empty());
    assert!(load_utias(&utias).unwrap().metadata.warnings.is_empty());
    // Victoria Park with gps.dat cut to its first 60% of lines.
    let raw = vp.join("raw");
    let read = |name: &str| std::fs::read_to_string(raw.join(name)).unwrap();
    let dir = scratch(
        "vp-cut",
        &[
            ("inputs.dat", &read("inputs.dat")),
            ("measurements.dat", &read("measurements.dat")),
            ("gps.dat", &first_lines(&raw.join("gps.dat"), 0.6)),
        ],
    );
    let warnings = load_victoria_park(&dir).unwrap().metadata.warnings;
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("gps.dat: its 2679 GPS fixes end at") && warnings[0].contains("the file may be cut short"),
        "{}",
        warnings[0]
    );
    std::fs::remove_dir_all(&dir).unwrap();
    // UTIAS robot 1 with its odometry cut to the first half: 37,500 rows for 750 s, while
    // the measurements and the ground truth go on to 1500 s. The measurements after the
    // odometry are skipped and counted.
    let names = [
        "Barcodes.dat",
        "Landmark_Groundtruth.dat",
        "Robot1_Groundtruth.dat",
        "Robot1_Measurement.dat",
    ];
    let mut files: Vec<(&str, String)> = names
        .iter()
        .map(|n| (*n, std::fs::read_to_string(utias.join(n)).unwrap()))
        .collect();
    files.push((
        "Robot1_Odometry.dat",
        first_lines(&utias.join("Robot1_Odometry.dat"), 0.5),
    ));
    let refs: Vec<(&str, &str)> = files.iter().map(|(n, t)| (*n, t.as_str())).collect();
    let dir = scratch("utias-cut", &refs);
    let log = load_utias(&dir).unwrap();
    let warnings = &log.metadata.warnings;
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("Robot1_Odometry.dat: its") && w.contains("odometry rows end at")),
        "{warnings:?}"
    );
    let skipped: usize = log.metadata.extra["skipped_after_odometry"].parse().unwrap();
    assert!(skipped > 1000, "{skipped} measurements skipped");
    assert!(
        warnings
            .iter()
            .any(|w| w.contains(&format!("{skipped} landmark measurements after the last odometry row"))),
        "{warnings:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
