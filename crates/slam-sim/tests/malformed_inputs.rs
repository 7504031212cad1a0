//! Malformed dataset files and `Log` JSON: every case is an error naming the file and the
//! 1-based line with the exact kind; the line-length guard is proven on a generated
//! 1 GiB line that is streamed (the loader stops one byte after the cap).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Read;
use std::path::{Path, PathBuf};

use slam_sim::SimError;
use slam_sim::datasets::{
    MAX_LINE_BYTES, UtiasReaders, freiburg_from_readers, isam_from_reader, log_from_json_reader, utias_from_readers,
    victoria_park_from_readers,
};
use slam_sim::error::ParseErrorKind;

const DIR: &str = "data";

fn freiburg(sensor: &str, world: &str) -> slam_sim::Result<()> {
    freiburg_from_readers(Path::new(DIR), sensor.as_bytes(), world.as_bytes()).map(|_| ())
}

fn victoria_park(inputs: &str, measurements: &str, gps: &str) -> slam_sim::Result<()> {
    victoria_park_from_readers(
        Path::new(DIR),
        inputs.as_bytes(),
        measurements.as_bytes(),
        gps.as_bytes(),
    )
    .map(|_| ())
}

const BARCODES: &str = "1 5\n6 63\n";
const LANDMARKS: &str = "6 1.0 2.0 0.01 0.01\n";
const ODOMETRY: &str = "0 0.1 0\n0.02 0.1 0\n";
const TRUTH: &str = "0 0 0 0\n0.02 0.002 0 0\n";

fn utias(files: [&str; 5]) -> slam_sim::Result<()> {
    let [barcodes, landmarks, odometry, groundtruth, measurements] = files.map(str::as_bytes);
    let readers = UtiasReaders {
        barcodes,
        landmarks,
        odometry,
        groundtruth,
        measurements,
    };
    utias_from_readers(Path::new(DIR), "Robot1", readers).map(|_| ())
}

fn isam(text: &str) -> slam_sim::Result<()> {
    isam_from_reader(text.as_bytes(), &Path::new(DIR).join("g.txt")).map(|_| ())
}

fn text(s: &str) -> ParseErrorKind {
    ParseErrorKind::NotFinite { text: s.into() }
}

const ODO_ISAM: &str = "ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\n";

/// (name, result, expected file under `DIR`, line, kind).
fn cases() -> Vec<(&'static str, slam_sim::Result<()>, &'static str, usize, ParseErrorKind)> {
    let huge = "99999999999999999999999";
    vec![
        // Truncated lines.
        (
            "freiburg truncated odometry",
            freiburg("ODOMETRY 0.1 0.2\n", ""),
            "sensor_data.dat",
            1,
            ParseErrorKind::FieldCount { expected: 3, found: 2 },
        ),
        (
            "victoria park truncated detection",
            victoria_park("0 0 0\n", "0.5 20 1.5 0.3\n0.6 20 1.5\n", "0 0 0\n"),
            "measurements.dat",
            2,
            ParseErrorKind::FieldCount { expected: 4, found: 3 },
        ),
        (
            "utias truncated ground truth",
            utias([BARCODES, LANDMARKS, ODOMETRY, "0 0 0 0\n0.02 0.002 0\n", ""]),
            "Robot1_Groundtruth.dat",
            2,
            ParseErrorKind::FieldCount { expected: 4, found: 3 },
        ),
        (
            "isam truncated landmark",
            isam(&format!("{ODO_ISAM}LANDMARK 1 0 2 1 1 0\n")),
            "g.txt",
            2,
            ParseErrorKind::FieldCount { expected: 5, found: 4 },
        ),
        // NaN and inf.
        (
            "freiburg NaN control",
            freiburg("ODOMETRY 0.1 NaN 0\n", ""),
            "sensor_data.dat",
            1,
            text("NaN"),
        ),
        (
            "freiburg inf range",
            freiburg("ODOMETRY 0 1 0\nSENSOR 1 inf 0\n", ""),
            "sensor_data.dat",
            2,
            text("inf"),
        ),
        (
            "victoria park inf gps",
            victoria_park("0 0 0\n", "0.5 20 1.5 0.3\n", "0 0 0\n1 -inf 0\n"),
            "gps.dat",
            2,
            text("-inf"),
        ),
        (
            "utias nan measurement",
            utias([BARCODES, LANDMARKS, ODOMETRY, TRUTH, "0.01 63 nan 0.1\n"]),
            "Robot1_Measurement.dat",
            1,
            text("nan"),
        ),
        (
            "isam word for a number",
            isam("ODOMETRY 0 1 x 0 0 1 0 0 1 0 1\n"),
            "g.txt",
            1,
            text("x"),
        ),
        // Huge ids: beyond usize is not an id.
        (
            "freiburg huge landmark id",
            freiburg(&format!("ODOMETRY 0 1 0\nSENSOR {huge} 1 0\n"), ""),
            "sensor_data.dat",
            2,
            ParseErrorKind::NotAnId { text: huge.into() },
        ),
        (
            "isam huge pose id",
            isam(&format!("ODOMETRY 0 {huge} 1 0 0 1 0 0 1 0 1\n")),
            "g.txt",
            1,
            ParseErrorKind::NotAnId { text: huge.into() },
        ),
        // Duplicate ids.
        (
            "freiburg duplicate landmark",
            freiburg("ODOMETRY 0 1 0\n", "1 0 0\n2 1 1\n1 3 3\n"),
            "world.dat",
            3,
            ParseErrorKind::DuplicateId { id: 1 },
        ),
        (
            "utias duplicate barcode",
            utias(["1 5\n# c\n6 5\n", LANDMARKS, ODOMETRY, TRUTH, ""]),
            "Barcodes.dat",
            3,
            ParseErrorKind::DuplicateId { id: 5 },
        ),
        (
            "utias duplicate landmark",
            utias([BARCODES, "6 1 2 0 0\n6 1 2 0 0\n", ODOMETRY, TRUTH, ""]),
            "Landmark_Groundtruth.dat",
            2,
            ParseErrorKind::DuplicateId { id: 6 },
        ),
        // References to things no row defines.
        // Most barcodes unknown: the wrong file (a few are skipped, see below).
        (
            "utias mostly unknown barcodes",
            utias([
                BARCODES,
                LANDMARKS,
                ODOMETRY,
                TRUTH,
                "0.01 63 1 0.1\n0.02 64 1 0.1\n# c\n0.02 65 1 0.1\n",
            ]),
            "Robot1_Measurement.dat",
            2,
            ParseErrorKind::UnknownBarcode {
                barcode: 64,
                unknown: 2,
                total: 3,
            },
        ),
        (
            "utias only an unknown barcode",
            utias([BARCODES, LANDMARKS, ODOMETRY, TRUTH, "\n0.01 64 1 0.1\n"]),
            "Robot1_Measurement.dat",
            2,
            ParseErrorKind::UnknownBarcode {
                barcode: 64,
                unknown: 1,
                total: 1,
            },
        ),
        (
            "isam landmark seen from an unreached pose",
            isam(&format!("{ODO_ISAM}LANDMARK 9 0 2 1 1 0 1\n")),
            "g.txt",
            2,
            ParseErrorKind::UnreachedPose { pose: 9 },
        ),
        (
            "freiburg sensor before odometry",
            freiburg("SENSOR 1 2 0\n", ""),
            "sensor_data.dat",
            1,
            ParseErrorKind::Unusable("SENSOR line before the first ODOMETRY line".into()),
        ),
        (
            "freiburg unknown record",
            freiburg("ODOMETRY 0 1 0\nLASER 1 2\n", ""),
            "sensor_data.dat",
            2,
            ParseErrorKind::UnknownRecord {
                tag: "LASER".into(),
                expected: "ODOMETRY or SENSOR",
            },
        ),
        // Singular (not positive definite) square-root information.
        (
            "isam singular odometry information",
            isam("ODOMETRY 0 1 1 0 0 1 0 0 0 0 1\n"),
            "g.txt",
            1,
            ParseErrorKind::SingularInformation,
        ),
        (
            "isam singular landmark information",
            isam(&format!("{ODO_ISAM}LANDMARK 1 0 2 1 0 0 0\n")),
            "g.txt",
            2,
            ParseErrorKind::SingularInformation,
        ),
        // Time order.
        (
            "victoria park time going back",
            victoria_park("0 0 0\n1 0 0\n0.5 0 0\n", "0.5 20 1.5 0.3\n", "0 0 0\n"),
            "inputs.dat",
            3,
            ParseErrorKind::TimeOrder {
                time: 0.5,
                previous: 1.0,
            },
        ),
        (
            "victoria park detection before the start",
            victoria_park("0 0 0\n", "-0.5 20 1.5 0.3\n", "0 0 0\n"),
            "measurements.dat",
            1,
            ParseErrorKind::TimeOrder {
                time: -0.5,
                previous: 0.0,
            },
        ),
        // Empty files.
        (
            "freiburg empty",
            freiburg("", ""),
            "sensor_data.dat",
            1,
            ParseErrorKind::Empty,
        ),
        (
            "victoria park gps only comments",
            victoria_park("0 0 0\n", "0.5 20 1.5 0.3\n", "# t x y\n\n"),
            "gps.dat",
            3,
            ParseErrorKind::Empty,
        ),
        (
            "utias empty odometry",
            utias([BARCODES, LANDMARKS, "", TRUTH, ""]),
            "Robot1_Odometry.dat",
            1,
            ParseErrorKind::Empty,
        ),
        ("isam empty", isam("\n"), "g.txt", 2, ParseErrorKind::Empty),
    ]
}

#[test]
fn every_malformed_dataset_file_is_an_error_at_its_line_with_its_kind() {
    for (name, result, file, line, kind) in cases() {
        let path = Path::new(DIR).join(file);
        match result {
            Err(SimError::Parse {
                path: p,
                line: l,
                kind: k,
            }) => {
                assert_eq!((p.as_path(), l, &k), (path.as_path(), line, &kind), "{name}");
                let err = SimError::Parse {
                    path: p,
                    line: l,
                    kind: k,
                };
                assert!(
                    err.to_string().starts_with(&format!("{}:{line}: ", path.display())),
                    "{name}: {err}"
                );
            }
            other => panic!("{name}: expected a parse error, got {other:?}"),
        }
    }
}

#[test]
fn well_formed_minimal_files_load() {
    freiburg("ODOMETRY 0 1 0\nSENSOR 1 2 0.1\n", "1 2 0\n").unwrap();
    victoria_park("0 1 0\n1 1 0\n", "0.5 20 1.5 0.3\n", "0 0 0\n").unwrap();
    utias([BARCODES, LANDMARKS, ODOMETRY, TRUTH, "0.01 63 1 0.1\n0.02 5 1 0.1\n"]).unwrap();
}

/// The UTIAS log of a measurement file, with the minimal other files.
fn utias_log(measurements: &str) -> slam_core::Log {
    let readers = UtiasReaders {
        barcodes: BARCODES.as_bytes(),
        landmarks: LANDMARKS.as_bytes(),
        odometry: ODOMETRY.as_bytes(),
        groundtruth: TRUTH.as_bytes(),
        measurements: measurements.as_bytes(),
    };
    utias_from_readers(Path::new(DIR), "Robot1", readers).unwrap()
}

#[test]
fn a_few_unknown_utias_barcodes_are_skipped_and_counted() {
    // Half the measurements unknown is still "a few" (the cap is more than half).
    let log = utias_log("0.01 63 1 0.1\n0.02 43 1 0.1\n");
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    assert_eq!(observations, 1);
    assert_eq!(log.metadata.extra["skipped_unknown_barcodes"], "1");
    assert_eq!(log.metadata.extra["skipped_unknown_barcode_43"], "1");
    assert_eq!(
        log.metadata.warnings,
        [
            "data/Robot1_Measurement.dat: skipped 1 measurement with unknown barcode 43 (not in Barcodes.dat; first at line 2)"
        ]
    );
    // Several barcodes: one line, counted per barcode; every known measurement is kept, the
    // robot's (barcode 5) dropped as before.
    let log = utias_log(
        "0.01 63 1 0.1\n0.02 63 1 0.1\n0.02 63 1 0.1\n0.02 5 1 0.1\n0.02 63 1 0.1\n\
         0.02 44 1 0.1\n0.02 43 1 0.1\n0.02 63 1 0.1\n0.02 44 1 0.1\n",
    );
    let observations: usize = log.steps.iter().map(|s| s.observations.len()).sum();
    assert_eq!(observations, 5);
    let extra = &log.metadata.extra;
    assert_eq!(
        [
            &extra["dropped_robot_observations"],
            &extra["skipped_unknown_barcodes"],
            &extra["skipped_unknown_barcode_43"],
            &extra["skipped_unknown_barcode_44"],
        ],
        ["1", "3", "1", "2"]
    );
    assert_eq!(
        log.metadata.warnings,
        [
            "data/Robot1_Measurement.dat: skipped 3 measurements with unknown barcodes 43 (1), 44 (2) (not in Barcodes.dat; first at line 6)"
        ]
    );
    // None unknown: no warning, a zero count.
    let log = utias_log("0.01 63 1 0.1\n");
    assert!(log.metadata.warnings.is_empty());
    assert_eq!(log.metadata.extra["skipped_unknown_barcodes"], "0");
    isam(&format!("{ODO_ISAM}LANDMARK 1 0 2 1 1 0 1\n")).unwrap();
}

/// `prefix` then a 1 GiB line of one repeated byte, generated as it is read.
fn overlong(prefix: &str) -> impl std::io::BufRead {
    std::io::BufReader::new(prefix.as_bytes().chain(std::io::repeat(b'7').take(1 << 30)))
}

#[test]
fn a_line_over_the_cap_is_rejected_while_streaming() {
    let dir = Path::new(DIR);
    let too_long = |r: slam_sim::Result<()>, file: &str, line: usize| match r {
        Err(SimError::Parse { path, line: l, kind }) => {
            assert_eq!(path, dir.join(file));
            assert_eq!(l, line);
            assert_eq!(kind, ParseErrorKind::LineTooLong { limit: MAX_LINE_BYTES });
        }
        other => panic!("{file}: expected a line-length error, got {other:?}"),
    };
    too_long(
        freiburg_from_readers(dir, overlong("ODOMETRY 0 1 0\n"), &b""[..]).map(|_| ()),
        "sensor_data.dat",
        2,
    );
    too_long(
        victoria_park_from_readers(dir, &b"0 0 0\n"[..], overlong("# c\n\n"), &b""[..]).map(|_| ()),
        "measurements.dat",
        3,
    );
    too_long(
        isam_from_reader(overlong(ODO_ISAM), &dir.join("g.txt")).map(|_| ()),
        "g.txt",
        2,
    );
}

fn classroom_json() -> String {
    let log = "classroom".parse::<slam_sim::Scenario>().unwrap().generate(1).unwrap();
    serde_json::to_string_pretty(&log).unwrap()
}

fn json_error(text: &str) -> (usize, String) {
    match log_from_json_reader(text.as_bytes(), &PathBuf::from("log.json")) {
        Err(e @ SimError::Json { .. }) => {
            let SimError::Json { source, .. } = &e else {
                unreachable!()
            };
            (source.line(), e.to_string())
        }
        other => panic!("expected a JSON error, got {other:?}"),
    }
}

#[test]
fn text_is_read_as_people_write_it() {
    // A log JSON saved by a Windows editor: a byte-order mark and CRLF line ends.
    let good = classroom_json();
    let log = log_from_json_reader(good.as_bytes(), Path::new("log.json")).unwrap();
    let windows = format!("\u{feff}{}", good.replace('\n', "\r\n"));
    assert_eq!(
        log_from_json_reader(windows.as_bytes(), Path::new("log.json")).unwrap(),
        log
    );
    // Dataset rows with a byte-order mark, tabs, trailing blanks and CRLF.
    let plain = victoria_park_from_readers(
        Path::new(DIR),
        &b"0 1 0\n1 1 0\n"[..],
        &b"0.5 20 1.5 0.3\n"[..],
        &b"0 0 0\n"[..],
    );
    let written = victoria_park_from_readers(
        Path::new(DIR),
        &b"\xef\xbb\xbf0\t1 0 \r\n1 1\t0\r\n"[..],
        &b"\xef\xbb\xbf0.5 20 1.5 0.3  \r\n"[..],
        &b"\xef\xbb\xbf# GPS\r\n0 0 0\r\n"[..],
    );
    assert_eq!(written.unwrap().steps, plain.unwrap().steps);
}

#[test]
fn log_json_errors_name_the_file_and_line() {
    let good = classroom_json();
    let log = log_from_json_reader(good.as_bytes(), Path::new("log.json")).unwrap();
    assert!(!log.steps.is_empty());

    // Truncated: the error is at the end of the text.
    let cut = &good[..good.len() / 2];
    let (line, msg) = json_error(cut);
    assert_eq!(line, cut.matches('\n').count() + 1);
    assert!(
        msg.starts_with(&format!("log.json:{line}: invalid JSON at column ")),
        "{msg}"
    );
    assert!(msg.contains("EOF while parsing"), "{msg}");

    // A NaN literal (JSON has none) on line 3.
    let (line, msg) = json_error("{\n  \"start_time\":\n NaN\n}");
    assert_eq!(line, 3);
    assert!(msg.starts_with("log.json:3: invalid JSON at column "), "{msg}");

    // A number beyond f64 on line 2.
    let (line, msg) = json_error("{\"start_time\":\n 1e999}");
    assert_eq!(line, 2);
    assert!(msg.contains("number out of range"), "{msg}");

    // Empty file.
    let (line, msg) = json_error("");
    assert_eq!(line, 1);
    assert!(msg.starts_with("log.json:1: invalid JSON"), "{msg}");
}

#[test]
fn a_log_json_that_fails_validation_is_an_invalid_log_error() {
    let mut value: serde_json::Value = serde_json::from_str(&classroom_json()).unwrap();
    value["steps"][2]["time"] = serde_json::json!(-5.0);
    let text = serde_json::to_string(&value).unwrap();
    let err = log_from_json_reader(text.as_bytes(), Path::new("bad.json")).unwrap_err();
    assert!(matches!(err, SimError::InvalidLog { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.starts_with("bad.json: invalid log: step 2: "), "{msg}");
}

#[test]
fn a_log_json_file_on_disk_is_streamed_and_its_errors_name_it() {
    let dir = std::env::temp_dir().join(format!("slam-sim-malformed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("truncated.json");
    std::fs::write(&path, "{\n\"metadata\":\n").unwrap();
    let err = slam_sim::datasets::read_log_json(&path).unwrap_err();
    assert!(
        err.to_string()
            .starts_with(&format!("{}:3: invalid JSON", path.display())),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
