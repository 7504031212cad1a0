//! `Log` JSON reading on arbitrary bytes: a validated log or a `FILE:LINE` error, never
//! a panic; a log that reads writes back to JSON that reads to the same log.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use slam_sim::datasets::log_from_json_reader;

fuzz_target!(|data: &[u8]| {
    if let Ok(log) = log_from_json_reader(data, Path::new("fuzz.json")) {
        let text = serde_json::to_vec(&log).expect("a log serializes");
        let back = log_from_json_reader(&text[..], Path::new("again.json")).expect("written log reads back");
        assert_eq!(back, log);
    }
});
