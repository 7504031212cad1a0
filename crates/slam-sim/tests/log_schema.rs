//! The log interchange format against its JSON Schema (`docs/log.schema.json`): every log
//! the simulator writes validates, every shipped dataset's log validates (data-gated), and
//! logs broken in the ways a user's converter breaks them do not, so the schema says
//! something.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use serde_json::Value;
use slam_core::datasets::dataset_path;
use slam_sim::Scenario;
use slam_sim::datasets::{DatasetKind, LOG_FORMAT_VERSION, log_from_json_reader, log_to_json};

fn validator() -> jsonschema::Validator {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/log.schema.json");
    let schema: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    jsonschema::draft202012::new(&schema).unwrap()
}

fn errors(validator: &jsonschema::Validator, value: &Value) -> Vec<String> {
    validator
        .iter_errors(value)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect()
}

fn written(log: &slam_core::Log) -> Value {
    serde_json::from_str(&log_to_json(log, Path::new("log.json")).unwrap()).unwrap()
}

#[test]
fn every_simulated_log_follows_the_schema() {
    let validator = validator();
    for name in ["classroom", "loop", "clutter", "city:100", "city"] {
        for seed in [0, 1, 7] {
            let log = name.parse::<Scenario>().unwrap().generate(seed).unwrap();
            let value = written(&log);
            assert_eq!(value["format_version"], LOG_FORMAT_VERSION);
            let found = errors(&validator, &value);
            assert!(found.is_empty(), "{name} seed {seed}: {found:?}");
        }
    }
}

#[test]
fn every_shipped_dataset_follows_the_schema() {
    let validator = validator();
    for (name, kind) in DatasetKind::ALL {
        let dir = match dataset_path(kind.default_folder()) {
            Ok(dir) => dir,
            Err(reason) => {
                println!("skipping {name}: {reason}");
                continue;
            }
        };
        let log = kind.load(&dir).unwrap();
        let found = errors(&validator, &written(&log));
        assert!(found.is_empty(), "{name}: {:?}", &found[..found.len().min(5)]);
    }
}

/// A change to a written log.
type Edit = fn(&mut Value);

/// Each edit breaks one rule of the format; the schema must name it, and the reader must
/// refuse it too (the schema documents the reader, it does not replace it).
#[test]
fn logs_broken_as_converters_break_them_fail_the_schema() {
    let validator = validator();
    let log = Scenario::Loop.generate(0).unwrap();
    let edits: [(&str, Edit); 7] = [
        ("no motion model", |v| {
            v.as_object_mut().unwrap().remove("motion");
        }),
        ("unknown motion model", |v| v["motion"]["model"] = "unicycle".into()),
        ("control without dt", |v| {
            v["steps"][1]["control"].as_object_mut().unwrap().remove("dt");
        }),
        ("z with three numbers", |v| {
            v["steps"][1]["observations"][0]["z"] = serde_json::json!([1.0, 2.0, 3.0])
        }),
        ("negative id", |v| v["steps"][1]["observations"][0]["id"] = (-1).into()),
        ("covariance of 4 numbers", |v| {
            v["initial_covariance"] = serde_json::json!([0.0, 0.0, 0.0, 0.0])
        }),
        ("a newer version", |v| v["format_version"] = 2.into()),
    ];
    for (what, edit) in edits {
        let mut value = written(&log);
        edit(&mut value);
        assert!(!errors(&validator, &value).is_empty(), "{what}: the schema accepts it");
        let text = serde_json::to_string(&value).unwrap();
        assert!(
            log_from_json_reader(text.as_bytes(), Path::new("broken.json")).is_err(),
            "{what}: the reader accepts it"
        );
    }
}

#[test]
fn a_log_without_a_version_reads_as_version_one_and_a_newer_one_is_refused() {
    let log = Scenario::Loop.generate(2).unwrap();
    let mut value = written(&log);
    value.as_object_mut().unwrap().remove("format_version");
    let text = serde_json::to_string(&value).unwrap();
    assert_eq!(
        log_from_json_reader(text.as_bytes(), Path::new("old.json")).unwrap(),
        log
    );
    value["format_version"] = 9.into();
    let text = serde_json::to_string(&value).unwrap();
    let err = log_from_json_reader(text.as_bytes(), Path::new("new.json"))
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "new.json: log format_version 9 is newer than this build reads (up to 1)"
    );
}
