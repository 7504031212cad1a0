//! TORO reader on arbitrary bytes: a graph or a `FILE:LINE` error, never a panic; a graph
//! that reads writes back to text that reads again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use slam_graph::io::toro;

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = toro::from_reader(data, "fuzz.graph")
        && let Ok(text) = toro::to_string(&f.graph, &f.values)
    {
        let back = toro::parse(&text, "again.graph");
        assert!(back.is_ok(), "written graph does not read back: {back:?}");
    }
});
