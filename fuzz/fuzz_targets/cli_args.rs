//! The `slam` command line on arbitrary arguments (the input split at NUL bytes): clap and
//! the tool's own value parsers (ranges, scenario and dataset names with their suggestions,
//! model specs, poses) accept it or give a usage error, whose rendering must not panic
//! either. Parsing only: no command runs.
#![no_main]

use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let args = std::iter::once(OsStr::new("slam")).chain(data.split(|&b| b == 0).map(OsStr::from_bytes));
    match slam::cli::parse_args(args) {
        Ok(cli) => {
            let _ = format!("{cli:?}");
        }
        Err(e) => {
            let _ = e.render().to_string();
        }
    }
});
