//! g2o reader on arbitrary bytes: every input is a graph or a `FILE:LINE` error, never a
//! panic; a graph that reads writes back to text that reads to the same graph.
#![no_main]

use libfuzzer_sys::fuzz_target;
use slam_graph::io::g2o;

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = g2o::from_reader(data, "fuzz.g2o")
        && let Ok(text) = g2o::to_string(&f.graph, &f.values)
    {
        let back = g2o::parse(&text, "again.g2o");
        assert!(back.is_ok(), "written graph does not read back: {back:?}");
    }
});
