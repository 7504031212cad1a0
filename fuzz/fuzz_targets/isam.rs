//! iSAM readers on arbitrary bytes: slam-graph's factor-graph reader and slam-sim's
//! log loader both return a value or a `FILE:LINE` error, never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use slam_core::Metadata;
use slam_graph::io::isam;
use slam_sim::datasets::{IsamGraph, isam_from_reader};

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = isam::from_reader(data, "fuzz.txt")
        && let Ok(text) = isam::to_string(&f.graph)
    {
        let back = isam::parse(&text, "again.txt");
        assert!(back.is_ok(), "written graph does not read back: {back:?}");
    }
    if let Ok(g) = isam_from_reader(data, Path::new("fuzz.txt")) {
        let truth = IsamGraph::ground_truth(&g);
        let _ = g.to_log(Metadata::default(), Some(truth));
    }
});
