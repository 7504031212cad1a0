//! A run as one self-contained HTML page (`slam run --report FILE`): the estimate plot, a
//! time slider that moves the robot and its 95% covariance ellipse along the estimated path,
//! the metrics table and the error-over-time plot. Everything is inline (SVG, data, a few
//! lines of script), so the page opens offline and can be mailed as one file.
//!
//! The slider's position can be set from the address, `report.html#step=K`, which is how
//! the headless-browser test moves it.

use std::fmt::Write as _;

use slam_core::Estimate;

use crate::evaluation::Evaluation;
use crate::export::svg::{CHI2_2DOF_95, MIN_ELLIPSE_PIXELS, Plot, ellipse_95, escape};

/// Most poses the slider steps through (longer paths are subsampled evenly, keeping the last).
pub const MAX_REPORT_POSES: usize = 5000;

/// Width of the report's plots, pixels.
const PLOT_WIDTH: f64 = 900.0;

/// The colour of the robot marker, distinct from every plot colour.
pub const MARKER_COLOR: &str = "#ff00ff";

/// The page: `title`, `plot` (the estimate plot of `estimate`, in the same frame), the
/// metrics, and `errors_svg` (the error-over-time plot, already rendered).
pub fn html_report(title: &str, plot: &Plot, estimate: &Estimate, metrics: &Evaluation, errors_svg: &str) -> String {
    let layout = plot.layout(PLOT_WIDTH);
    let stride = estimate.poses.len().div_ceil(MAX_REPORT_POSES).max(1);
    let last = estimate.poses.len().saturating_sub(1);
    // Each pose as [t, px, py, heading, rx, ry, angle]: canvas pixels and the ellipse's
    // semi-axes (pixels) and rotation (degrees, SVG's clockwise sense); 0 axes without a covariance.
    let entries: Vec<String> = estimate
        .poses
        .iter()
        .enumerate()
        .filter(|(i, _)| i % stride == 0 || *i == last)
        .map(|(_, p)| {
            let (px, py) = layout.pixel(&p.pose.position());
            let (a, b, angle) = p
                .covariance
                .and_then(|c| ellipse_95(&c.fixed_view::<2, 2>(0, 0).into_owned()))
                .map_or((0.0, 0.0, 0.0), |(a, b, angle)| {
                    (
                        (a * layout.scale).max(MIN_ELLIPSE_PIXELS),
                        (b * layout.scale).max(MIN_ELLIPSE_PIXELS),
                        -angle.to_degrees(),
                    )
                });
            format!(
                "[{:.3},{px:.2},{py:.2},{:.4},{a:.2},{b:.2},{angle:.2}]",
                p.time, p.pose.theta
            )
        })
        .collect();
    let poses = format!("[{}]", entries.join(","));
    let marker = format!(
        r#"<g id="robot"><ellipse id="robot-ellipse" fill="none" stroke="{MARKER_COLOR}" stroke-width="2"/><circle id="robot-dot" r="6" fill="{MARKER_COLOR}"/><line id="robot-heading" stroke="{MARKER_COLOR}" stroke-width="3"/></g></svg>"#
    );
    let svg = plot.to_svg(PLOT_WIDTH);
    let svg = svg
        .trim_end()
        .strip_suffix("</svg>")
        .map_or(svg.clone(), |s| format!("{s}{marker}"));
    let mut rows = String::new();
    for line in metrics.to_string().lines() {
        if let Some((name, value)) = line.split_once(':') {
            let _ = writeln!(
                rows,
                "<tr><th>{}</th><td>{}</td></tr>",
                escape(name.trim()),
                escape(value.trim())
            );
        }
    }
    let title = escape(title);
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 16px; }}
table {{ border-collapse: collapse; margin: 12px 0; }}
th, td {{ text-align: left; padding: 2px 12px; border-bottom: 1px solid #ddd; }}
#controls {{ margin: 8px 0; }}
#step {{ width: 600px; vertical-align: middle; }}
</style></head>
<body>
<h1>{title}</h1>
<div id="plot">{svg}</div>
<div id="controls"><input type="range" id="step" min="0" max="{max}" value="0" aria-label="time">
<span id="readout"></span></div>
<p>The magenta marker is the estimated pose at the slider's time, with its 95% position
ellipse (chi-square {chi2:.3}, 2 dof); the estimate is aligned to the reference as for the ATE.</p>
<h2>Metrics</h2>
<table id="metrics">
{rows}</table>
<h2>Error over time</h2>
<div id="errors">{errors_svg}</div>
<script>
const poses = {poses};
const slider = document.getElementById("step");
function show(k) {{
  const [t, x, y, heading, rx, ry, angle] = poses[k];
  const dot = document.getElementById("robot-dot");
  dot.setAttribute("cx", x); dot.setAttribute("cy", y);
  const e = document.getElementById("robot-ellipse");
  e.setAttribute("cx", x); e.setAttribute("cy", y);
  e.setAttribute("rx", rx); e.setAttribute("ry", ry);
  e.setAttribute("transform", "rotate(" + angle + " " + x + " " + y + ")");
  const h = document.getElementById("robot-heading");
  h.setAttribute("x1", x); h.setAttribute("y1", y);
  h.setAttribute("x2", x + 18 * Math.cos(heading)); h.setAttribute("y2", y - 18 * Math.sin(heading));
  document.getElementById("readout").textContent =
    "t = " + t.toFixed(2) + " s (pose " + (k + 1) + " of " + poses.length + ")";
}}
slider.addEventListener("input", () => show(Number(slider.value)));
const fromHash = /step=(\d+)/.exec(location.hash);
if (fromHash) {{ slider.value = Math.min(Number(fromHash[1]), poses.length - 1); }}
if (poses.length > 0) {{ show(Number(slider.value)); }}
</script>
</body></html>
"#,
        max = entries.len().saturating_sub(1),
        chi2 = CHI2_2DOF_95,
    )
}
