//! `slam run --report FILE.html`: one self-contained page, rendered by headless Chromium
//! (`chromium --headless --screenshot`) at two slider positions (`#step=K`, which sets the
//! slider and draws through its input handler); the magenta robot marker must move between
//! the screenshots by the pixel distance between the two poses on the plot. Without Chromium
//! on the PATH (or in `$CHROMIUM`) the rendering part prints `skipping` and passes; `.ci/run`
//! installs it (Debian's `chromium`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/rendering.rs"]
mod rendering;

use rendering::{decode, run_ekf_on_the_loop};
use slam::sim::export::png::tiny_skia::Pixmap;

fn chromium() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("CHROMIUM") {
        return Some(PathBuf::from(path));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| ["chromium", "chromium-browser", "google-chrome"].map(|n| dir.join(n)))
        .find(|p| p.is_file())
}

/// A screenshot of `page` at slider position `step`.
fn screenshot(browser: &Path, page: &Path, step: usize, dir: &Path) -> Pixmap {
    let shot = dir.join(format!("shot-{step}.png"));
    let profile = dir.join(format!("profile-{step}"));
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1000,1000",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}#step={step}", page.display()))
        .output()
        .unwrap();
    assert!(
        shot.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    decode(&shot)
}

/// The centre of the marker's filled dot: the median of the magenta pixels (the dot holds
/// most of them; the ellipse ring and heading tick spread on both sides).
fn marker(image: &Pixmap) -> (f64, f64) {
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for (i, p) in image.pixels().iter().enumerate() {
        if p.red() > 200 && p.green() < 90 && p.blue() > 200 {
            xs.push((i % image.width() as usize) as f64);
            ys.push((i / image.width() as usize) as f64);
        }
    }
    assert!(xs.len() > 50, "no marker: {} magenta pixels", xs.len());
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (median(&mut xs), median(&mut ys))
}

#[test]
fn the_report_is_one_file_and_its_slider_moves_the_robot() {
    let dir = std::env::temp_dir().join(format!("slam-report-{}", std::process::id()));
    let page = dir.join("nested").join("report.html");
    run_ekf_on_the_loop("--report", &page);
    let html = std::fs::read_to_string(&page).unwrap();
    // Self-contained: no external script, style, image or font.
    for external in ["<script src", "<link", "<img", "url(http", "@import"] {
        assert!(!html.contains(external), "{external}");
    }
    assert!(html.contains(r#"<input type="range" id="step""#));
    assert!(html.contains("<th>ATE RMSE aligned</th>"));
    assert_eq!(html.matches("<svg").count(), 2, "the estimate plot and the error plot");
    // The poses the slider steps through, in canvas pixels.
    let start = html.find("const poses = ").unwrap() + "const poses = ".len();
    let end = start + html[start..].find(";\n").unwrap();
    let poses: Vec<Vec<f64>> = serde_json::from_str(&html[start..end]).unwrap();
    assert_eq!(poses.len(), 501);

    let Some(browser) = chromium() else {
        println!("skipping the rendering: no chromium on the PATH (apt-get install chromium)");
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    };
    let (a, b) = (0, 450);
    let (pa, pb) = (
        marker(&screenshot(&browser, &page, a, &dir)),
        marker(&screenshot(&browser, &page, b, &dir)),
    );
    let moved = (pb.0 - pa.0, pb.1 - pa.1);
    let expected = (poses[b][1] - poses[a][1], poses[b][2] - poses[a][2]);
    println!("marker moved by {moved:?} pixels; the poses are {expected:?} apart on the plot");
    assert!(expected.0.hypot(expected.1) > 100.0);
    assert!(
        (moved.0 - expected.0).hypot(moved.1 - expected.1) < 6.0,
        "moved {moved:?}, expected {expected:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
