//! Helpers of the tests that render what `slam run` writes (`plot_png.rs`, `report_html.rs`).

use std::path::Path;
use std::process::Command;

use slam::sim::export::png::tiny_skia::Pixmap;

/// `slam run --backend ekf --scenario loop --seed 3 --json OUTPUT_FLAG path`, which must succeed.
pub fn run_ekf_on_the_loop(output_flag: &str, path: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam"))
        .args([
            "run",
            "--backend",
            "ekf",
            "--scenario",
            "loop",
            "--seed",
            "3",
            "--json",
            output_flag,
        ])
        .arg(path)
        .output()
        .expect("slam runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A PNG file's pixels.
pub fn decode(path: &Path) -> Pixmap {
    let bytes = std::fs::read(path).expect("the PNG is readable");
    Pixmap::decode_png(&bytes).expect("the PNG decodes")
}
