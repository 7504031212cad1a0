//! `Log` JSON reading on arbitrary bytes: a validated log or a `FILE:LINE` error, never
//! a panic; a log that reads writes back to JSON that reads to the same log.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use slam_sim::datasets::{log_from_json_reader, log_to_json};

fuzz_target!(|data: &[u8]| {
    if let Ok(log) = log_from_json_reader(data, Path::new("fuzz.json")) {
        let text = log_to_json(&log, Path::new("fuzz.json")).expect("a log serializes");
        let back = log_from_json_reader(text.as_bytes(), Path::new("again.json")).expect("written log reads back");
        assert_eq!(back, log);
    }
});
