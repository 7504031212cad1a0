//! The dataset loaders on arbitrary bytes. The first byte picks the loader, the rest is
//! split at NUL bytes into its files (missing files are empty): Freiburg (sensor, world),
//! Victoria Park (inputs, measurements, gps), UTIAS (barcodes, landmarks, odometry,
//! ground truth, measurements). Each returns a log or a `FILE:LINE` error, never panics.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use slam_sim::datasets::{UtiasReaders, freiburg_from_readers, utias_from_readers, victoria_park_from_readers};

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let mut parts = rest.split(|&b| b == 0);
    let mut next = || parts.next().unwrap_or(&[]);
    let dir = Path::new("fuzz");
    let _ = match which % 3 {
        0 => freiburg_from_readers(dir, next(), next()),
        1 => victoria_park_from_readers(dir, next(), next(), next()),
        _ => utias_from_readers(
            dir,
            "Robot1",
            UtiasReaders {
                barcodes: next(),
                landmarks: next(),
                odometry: next(),
                groundtruth: next(),
                measurements: next(),
            },
        ),
    };
});
