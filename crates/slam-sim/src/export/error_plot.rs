//! The error of a run over time as an SVG: the aligned position error and the pose NEES
//! with its 95% band, on one time axis.

use std::fmt::Write as _;

use crate::error::Result;
use crate::evaluation::PoseError;
use crate::export::svg::{MAX_PATH_POINTS, escape, nice_step, tick_label};
use crate::metrics::ChiSquareBounds;

/// The error of a run over time, two panels sharing the time axis: the aligned position
/// error (metres), and the pose NEES (3 dof, log scale) with its 95% band for one run
/// (`chi2_3` quantiles 0.216 and 9.35: Bar-Shalom, Li & Kirubarajan 2001, section 5.4.2),
/// where the estimate has covariances. The SVG is `width` pixels wide.
pub fn error_plot(title: &str, errors: &[PoseError], width: f64) -> Result<String> {
    const MARGIN: f64 = 60.0;
    const PANEL: f64 = 220.0;
    let band = ChiSquareBounds::new(3, 1, 0.95)?;
    let nees: Vec<(f64, f64)> = errors
        .iter()
        .filter_map(|e| e.nees.filter(|n| *n > 0.0 && n.is_finite()).map(|n| (e.time, n)))
        .collect();
    let panels = if nees.is_empty() { 1.0 } else { 2.0 };
    let height = MARGIN * (1.0 + panels) + PANEL * panels;
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="24" text-anchor="middle" font-size="16">{}</text>"#,
        width / 2.0,
        escape(title)
    );
    let (t0, t1) = errors.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
        (a.min(e.time), b.max(e.time))
    });
    let (t0, t1) = if t0 < t1 {
        (t0, t1)
    } else {
        (t0.min(0.0), t0.max(0.0) + 1.0)
    };
    let x_of = |t: f64| MARGIN + (t - t0) / (t1 - t0) * (width - 2.0 * MARGIN);
    let positions: Vec<(f64, f64)> = errors.iter().map(|e| (e.time, e.aligned)).collect();
    let top = positions.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-9) * 1.05;
    let panel = |out: &mut String, y0: f64, label: &str, ticks: Vec<(f64, String)>, y_of: &dyn Fn(f64) -> f64| {
        let _ = writeln!(
            out,
            r##"<rect x="{MARGIN}" y="{y0:.2}" width="{:.2}" height="{PANEL}" fill="none" stroke="#444"/>"##,
            width - 2.0 * MARGIN
        );
        for (v, text) in ticks {
            let y = y_of(v);
            let _ = writeln!(
                out,
                r##"<line x1="{MARGIN}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#ddd"/><text x="{:.2}" y="{:.2}" text-anchor="end">{text}</text>"##,
                width - MARGIN,
                MARGIN - 6.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" transform="rotate(-90 {:.2} {:.2})">{label}</text>"#,
            MARGIN - 42.0,
            y0 + PANEL / 2.0,
            MARGIN - 42.0,
            y0 + PANEL / 2.0
        );
    };
    // Position error.
    let y0 = MARGIN;
    let y_error = |v: f64| y0 + PANEL - v / top * PANEL;
    let step = nice_step(top / 5.0);
    let ticks = (0..)
        .map(|k| k as f64 * step)
        .take_while(|v| *v <= top)
        .map(|v| (v, tick_label(v)))
        .collect();
    panel(&mut out, y0, "aligned position error [m]", ticks, &y_error);
    polyline(&mut out, &positions, &x_of, &y_error, "#1f5fd0");
    // NEES on a log scale with its band.
    if !nees.is_empty() {
        let y0 = 2.0 * MARGIN + PANEL;
        let (lo, hi) = nees
            .iter()
            .fold((band.lower, band.upper), |(a, b), (_, n)| (a.min(*n), b.max(*n)));
        let (lo, hi) = (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0));
        let y_nees = |v: f64| y0 + PANEL - (v.log10() - lo) / (hi - lo) * PANEL;
        let ticks = (lo as i32..=hi as i32)
            .map(|e| (10f64.powi(e), format!("1e{e}")))
            .collect();
        panel(&mut out, y0, "pose NEES (3 dof)", ticks, &y_nees);
        let (ya, yb) = (y_nees(band.upper), y_nees(band.lower));
        let _ = writeln!(
            out,
            r##"<rect x="{MARGIN}" y="{ya:.2}" width="{:.2}" height="{:.2}" fill="#20a040" fill-opacity="0.15"/>"##,
            width - 2.0 * MARGIN,
            yb - ya
        );
        polyline(&mut out, &nees, &x_of, &y_nees, "#d02020");
    }
    let _ = writeln!(
        out,
        r#"<text x="{:.2}" y="{:.2}" text-anchor="middle">time [s]; shaded: the NEES 95% band</text>"#,
        width / 2.0,
        height - 20.0
    );
    out.push_str("</svg>\n");
    Ok(out)
}

/// A polyline of `(t, v)` in pixel coordinates, thinned to [`MAX_PATH_POINTS`].
fn polyline(
    out: &mut String,
    points: &[(f64, f64)],
    x_of: &dyn Fn(f64) -> f64,
    y_of: &dyn Fn(f64) -> f64,
    color: &str,
) {
    let stride = points.len().div_ceil(MAX_PATH_POINTS).max(1);
    let mut d = String::new();
    for (i, (t, v)) in points
        .iter()
        .enumerate()
        .filter(|(i, _)| i % stride == 0 || *i + 1 == points.len())
    {
        let _ = write!(d, "{}{:.2},{:.2} ", if i == 0 { "M" } else { "L" }, x_of(*t), y_of(*v));
    }
    let _ = writeln!(
        out,
        r#"<path d="{}" fill="none" stroke="{color}" stroke-width="1.2"/>"#,
        d.trim_end()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two panels (error, and NEES with its band) where the estimate has covariances; one
    /// where it has none.
    #[test]
    fn the_error_plot_has_a_nees_panel_with_its_band_only_with_covariances() {
        let error = |time: f64, nees| PoseError {
            time,
            aligned: 0.1 * time,
            unaligned: 0.2 * time,
            nees,
        };
        let with: Vec<PoseError> = (0..50).map(|k| error(k as f64, Some(1.0 + k as f64))).collect();
        let svg = error_plot("t", &with, 800.0).unwrap();
        assert_eq!(svg.matches(r##"stroke="#444""##).count(), 2);
        assert_eq!(svg.matches("<path d=\"M").count(), 2);
        assert_eq!(svg.matches("fill-opacity=\"0.15\"").count(), 1);
        let without: Vec<PoseError> = (0..50).map(|k| error(k as f64, None)).collect();
        let svg = error_plot("t", &without, 800.0).unwrap();
        assert_eq!(svg.matches(r##"stroke="#444""##).count(), 1);
        assert!(!svg.contains("fill-opacity"));
        assert!(error_plot("t", &[], 800.0).unwrap().ends_with("</svg>\n"));
    }
}
