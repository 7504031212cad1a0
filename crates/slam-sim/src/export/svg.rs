//! A small SVG plot writer: paths, point markers and 95% covariance ellipses in world
//! coordinates (metres, y up, equal aspect), with axes, ticks and a legend. The error of a
//! run over time is [`super::error_plot::error_plot`].

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Matrix2;
use slam_core::{Estimate, GroundTruth, Point2};

use crate::error::Result;
use crate::export::write_text;

/// `chi2inv(0.95, 2)`: the squared Mahalanobis radius of the 95% ellipse of a 2-D Gaussian.
pub const CHI2_2DOF_95: f64 = 5.991_464_547_107_979;

/// Largest number of vertices drawn per path (longer paths are subsampled evenly).
pub const MAX_PATH_POINTS: usize = 20_000;

/// How points are marked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// A small filled circle.
    Dot,
    /// An x-shaped cross.
    Cross,
}

#[derive(Debug, Clone, PartialEq)]
enum Layer {
    Path { points: Vec<Point2>, dashed: bool },
    Points { points: Vec<Point2>, marker: Marker },
    Ellipses { ellipses: Vec<(Point2, f64, f64, f64)> },
    Segments { segments: Vec<(Point2, Point2)> },
    Labels { labels: Vec<(Point2, String)> },
}

#[derive(Debug, Clone, PartialEq)]
struct Series {
    label: Option<String>,
    color: String,
    layer: Layer,
}

/// An axis-aligned rectangle on the canvas, pixels, y down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Left edge.
    pub x: f64,
    /// Top edge.
    pub y: f64,
    /// Width.
    pub width: f64,
    /// Height.
    pub height: f64,
}

impl Rect {
    /// True when the two rectangles share no interior point.
    pub fn is_disjoint(&self, other: &Rect) -> bool {
        self.x + self.width <= other.x
            || other.x + other.width <= self.x
            || self.y + self.height <= other.y
            || other.y + other.height <= self.y
    }
}

/// Where a [`Plot`] draws on its canvas ([`Plot::layout`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotLayout {
    /// Canvas width, pixels.
    pub width: f64,
    /// Canvas height, pixels.
    pub height: f64,
    /// The data area (clipped; its frame is drawn with the axes).
    pub data: Rect,
    /// The legend box.
    pub legend: Rect,
    /// World coordinates of the data area's lower-left corner, metres.
    pub min: Point2,
    /// World coordinates of the data area's upper-right corner, metres.
    pub max: Point2,
    /// Pixels per metre.
    pub scale: f64,
}

impl PlotLayout {
    /// The canvas pixel of the world point `p` (x right, y down; equal scale on both axes).
    pub fn pixel(&self, p: &Point2) -> (f64, f64) {
        (
            self.data.x + (p.x - self.min.x) * self.scale,
            self.height - self.data.y - (p.y - self.min.y) * self.scale,
        )
    }
}

/// A plot under construction.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plot {
    title: String,
    series: Vec<Series>,
}

/// The semi-axes `(a, b)` and the angle of the major axis of the ellipse
/// `x^T C^-1 x = CHI2_2DOF_95`: the eigen-decomposition of the symmetric 2x2 `C`,
/// `lambda = (c11 + c22)/2 +- sqrt(((c11 - c22)/2)^2 + c12^2)`,
/// angle `atan2(2 c12, c11 - c22) / 2`. `None` unless `C` is finite and positive definite.
pub fn ellipse_95(covariance: &Matrix2<f64>) -> Option<(f64, f64, f64)> {
    let (a, b, c) = (
        covariance[(0, 0)],
        0.5 * (covariance[(0, 1)] + covariance[(1, 0)]),
        covariance[(1, 1)],
    );
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = (mean + radius, mean - radius);
    if !(l2 > 0.0 && l1.is_finite()) {
        return None;
    }
    Some((
        (CHI2_2DOF_95 * l1).sqrt(),
        (CHI2_2DOF_95 * l2).sqrt(),
        0.5 * (2.0 * b).atan2(a - c),
    ))
}

impl Plot {
    /// An empty plot with a title.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            series: Vec::new(),
        }
    }

    /// A polyline through `points`.
    pub fn path(&mut self, label: &str, color: &str, points: Vec<Point2>, dashed: bool) -> &mut Self {
        self.push(Some(label), color, Layer::Path { points, dashed })
    }

    /// Markers at `points`.
    pub fn points(&mut self, label: &str, color: &str, marker: Marker, points: Vec<Point2>) -> &mut Self {
        self.push(Some(label), color, Layer::Points { points, marker })
    }

    /// 95% ellipses of the given (centre, covariance) pairs; non-positive-definite
    /// covariances are skipped.
    pub fn ellipses(&mut self, label: &str, color: &str, items: &[(Point2, Matrix2<f64>)]) -> &mut Self {
        let ellipses = items
            .iter()
            .filter_map(|(c, cov)| ellipse_95(cov).map(|(a, b, angle)| (*c, a, b, angle)))
            .collect();
        self.push(Some(label), color, Layer::Ellipses { ellipses })
    }

    /// Straight segments, e.g. from each estimated landmark to its true one.
    pub fn segments(&mut self, label: &str, color: &str, segments: Vec<(Point2, Point2)>) -> &mut Self {
        self.push(Some(label), color, Layer::Segments { segments })
    }

    /// Text beside points (no legend entry), e.g. landmark ids.
    pub fn labels(&mut self, color: &str, labels: Vec<(Point2, String)>) -> &mut Self {
        self.push(None, color, Layer::Labels { labels })
    }

    fn push(&mut self, label: Option<&str>, color: &str, layer: Layer) -> &mut Self {
        self.series.push(Series {
            label: label.map(str::to_string),
            color: color.to_string(),
            layer,
        });
        self
    }

    /// Bounds of paths and points (ellipses are clipped, not fitted), padded by 5%.
    fn bounds(&self) -> (Point2, Point2) {
        let mut min = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut max = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            let pts: &[Point2] = match &s.layer {
                Layer::Path { points, .. } | Layer::Points { points, .. } => points,
                Layer::Ellipses { .. } | Layer::Segments { .. } | Layer::Labels { .. } => &[],
            };
            for p in pts.iter().filter(|p| p.x.is_finite() && p.y.is_finite()) {
                min = Point2::new(min.x.min(p.x), min.y.min(p.y));
                max = Point2::new(max.x.max(p.x), max.y.max(p.y));
            }
        }
        if !min.x.is_finite() {
            return (Point2::new(-1.0, -1.0), Point2::new(1.0, 1.0));
        }
        let pad = 0.05 * (max.x - min.x).max(max.y - min.y).max(1.0);
        (
            Point2::new(min.x - pad, min.y - pad),
            Point2::new(max.x + pad, max.y + pad),
        )
    }

    /// Where [`Plot::to_svg`] puts things on a canvas `width` pixels wide: the data area
    /// (its height follows the data's aspect, equal scale on both axes) and, right of it,
    /// the legend box, which so never covers the data.
    pub fn layout(&self, width: f64) -> PlotLayout {
        const MARGIN: f64 = 60.0;
        let (min, max) = self.bounds();
        let scale = (width - 2.0 * MARGIN - LEGEND_WIDTH) / (max.x - min.x);
        let legend_height = 2.0 * MARGIN + 8.0 + 18.0 * self.series.len() as f64;
        let height = ((max.y - min.y) * scale + 2.0 * MARGIN).max(legend_height);
        let labelled = self.series.iter().filter(|s| s.label.is_some()).count();
        PlotLayout {
            width,
            height,
            data: Rect {
                x: MARGIN,
                y: MARGIN,
                width: width - 2.0 * MARGIN - LEGEND_WIDTH,
                height: height - 2.0 * MARGIN,
            },
            legend: Rect {
                x: width - LEGEND_WIDTH - MARGIN / 2.0,
                y: MARGIN,
                width: 230.0,
                height: 8.0 + 18.0 * labelled as f64,
            },
            min,
            max,
            scale,
        }
    }

    /// The SVG document, `width` pixels wide, laid out as [`Plot::layout`] says.
    pub fn to_svg(&self, width: f64) -> String {
        let layout = self.layout(width);
        let PlotLayout {
            height,
            data,
            legend,
            min,
            scale,
            ..
        } = layout;
        let px = |p: &Point2| layout.pixel(p);
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            out,
            r#"<clipPath id="area"><rect x="{}" y="{}" width="{:.2}" height="{:.2}"/></clipPath>"#,
            data.x, data.y, data.width, data.height
        );
        let max = layout.max;
        self.write_axes(&mut out, min, max, &px);
        let _ = writeln!(out, r#"<g clip-path="url(#area)">"#);
        for s in &self.series {
            write_series(&mut out, s, &px, scale);
        }
        let _ = writeln!(out, "</g>");
        self.write_legend(&mut out, &legend);
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="24" text-anchor="middle" font-size="16">{}</text>"#,
            (width - LEGEND_WIDTH) / 2.0,
            escape(&self.title)
        );
        out.push_str("</svg>\n");
        out
    }

    fn write_axes(&self, out: &mut String, min: Point2, max: Point2, px: &dyn Fn(&Point2) -> (f64, f64)) {
        let (x0, y0) = px(&min);
        let (x1, y1) = px(&max);
        let _ = writeln!(
            out,
            r##"<rect x="{x0:.2}" y="{y1:.2}" width="{:.2}" height="{:.2}" fill="none" stroke="#444"/>"##,
            x1 - x0,
            y0 - y1
        );
        let step = nice_step((max.x - min.x).max(max.y - min.y) / 8.0);
        let mut v = (min.x / step).ceil() * step;
        while v <= max.x {
            let (x, _) = px(&Point2::new(v, min.y));
            let _ = writeln!(
                out,
                r##"<line x1="{x:.2}" y1="{y0:.2}" x2="{x:.2}" y2="{y1:.2}" stroke="#ddd"/><text x="{x:.2}" y="{:.2}" text-anchor="middle">{}</text>"##,
                y0 + 16.0,
                tick_label(v)
            );
            v += step;
        }
        let mut v = (min.y / step).ceil() * step;
        while v <= max.y {
            let (_, y) = px(&Point2::new(min.x, v));
            let _ = writeln!(
                out,
                r##"<line x1="{x0:.2}" y1="{y:.2}" x2="{x1:.2}" y2="{y:.2}" stroke="#ddd"/><text x="{:.2}" y="{:.2}" text-anchor="end">{}</text>"##,
                x0 - 6.0,
                y + 4.0,
                tick_label(v)
            );
            v += step;
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle">x [m]</text>"#,
            0.5 * (x0 + x1),
            y0 + 34.0
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" transform="rotate(-90 {:.2} {:.2})">y [m]</text>"#,
            x0 - 42.0,
            0.5 * (y0 + y1),
            x0 - 42.0,
            0.5 * (y0 + y1)
        );
    }

    /// The legend, in the box `rect`.
    fn write_legend(&self, out: &mut String, rect: &Rect) {
        let labelled: Vec<&Series> = self.series.iter().filter(|s| s.label.is_some()).collect();
        let (x, y) = (rect.x, rect.y);
        let _ = writeln!(
            out,
            r##"<rect x="{x}" y="{y}" width="{}" height="{}" fill="white" fill-opacity="0.85" stroke="#888"/>"##,
            rect.width, rect.height
        );
        for (i, s) in labelled.iter().enumerate() {
            let cy = y + 14.0 + 18.0 * i as f64;
            let key = Series {
                label: None,
                color: s.color.clone(),
                layer: match &s.layer {
                    Layer::Points { marker, .. } => Layer::Points {
                        points: vec![Point2::new(x + 19.0, cy)],
                        marker: *marker,
                    },
                    Layer::Path { dashed, .. } => Layer::Path {
                        points: vec![Point2::new(x + 8.0, cy), Point2::new(x + 30.0, cy)],
                        dashed: *dashed,
                    },
                    Layer::Ellipses { .. } => Layer::Ellipses {
                        ellipses: vec![(Point2::new(x + 19.0, cy), 11.0, 5.0, 0.0)],
                    },
                    Layer::Segments { .. } | Layer::Labels { .. } => Layer::Segments {
                        segments: vec![(Point2::new(x + 8.0, cy), Point2::new(x + 30.0, cy))],
                    },
                },
            };
            write_series(out, &key, &|p: &Point2| (p.x, p.y), 1.0);
            let _ = writeln!(
                out,
                r#"<text x="{}" y="{}">{}</text>"#,
                x + 38.0,
                cy + 4.0,
                escape(s.label.as_deref().unwrap_or(""))
            );
        }
    }

    /// Write the SVG to `path`.
    pub fn write(&self, path: &Path, width: f64) -> Result<()> {
        write_text(path, &self.to_svg(width))
    }
}

fn write_series(out: &mut String, s: &Series, px: &dyn Fn(&Point2) -> (f64, f64), scale: f64) {
    match &s.layer {
        Layer::Path { points, dashed } => {
            let stride = points.len().div_ceil(MAX_PATH_POINTS).max(1);
            let mut d = String::new();
            for (i, p) in points
                .iter()
                .enumerate()
                .filter(|(i, _)| i % stride == 0 || *i + 1 == points.len())
            {
                let (x, y) = px(p);
                let _ = write!(d, "{}{x:.2},{y:.2} ", if i == 0 { "M" } else { "L" });
            }
            let dash = if *dashed { r#" stroke-dasharray="6,4""# } else { "" };
            let _ = writeln!(
                out,
                r#"<path d="{}" fill="none" stroke="{}" stroke-width="1.5"{dash}/>"#,
                d.trim_end(),
                s.color
            );
        }
        Layer::Points { points, marker } => {
            for p in points {
                let (x, y) = px(p);
                let _ = match marker {
                    Marker::Dot => writeln!(out, r#"<circle cx="{x:.2}" cy="{y:.2}" r="3" fill="{}"/>"#, s.color),
                    Marker::Cross => writeln!(
                        out,
                        r#"<path d="M{:.2},{:.2} L{:.2},{:.2} M{:.2},{:.2} L{:.2},{:.2}" stroke="{}" stroke-width="2"/>"#,
                        x - 4.0,
                        y - 4.0,
                        x + 4.0,
                        y + 4.0,
                        x - 4.0,
                        y + 4.0,
                        x + 4.0,
                        y - 4.0,
                        s.color
                    ),
                };
            }
        }
        Layer::Ellipses { ellipses } => {
            for (c, a, b, angle) in ellipses {
                let (x, y) = px(c);
                // SVG's y axis points down, so a counter-clockwise world angle is negative.
                let _ = writeln!(
                    out,
                    r#"<ellipse cx="{x:.2}" cy="{y:.2}" rx="{:.2}" ry="{:.2}" transform="rotate({:.3} {x:.2} {y:.2})" fill="none" stroke="{}" stroke-width="1"/>"#,
                    (a * scale).max(MIN_ELLIPSE_PIXELS),
                    (b * scale).max(MIN_ELLIPSE_PIXELS),
                    -angle.to_degrees(),
                    s.color
                );
            }
        }
        Layer::Segments { segments } => {
            for (a, b) in segments {
                let ((x1, y1), (x2, y2)) = (px(a), px(b));
                let _ = writeln!(
                    out,
                    r#"<line x1="{x1:.2}" y1="{y1:.2}" x2="{x2:.2}" y2="{y2:.2}" stroke="{}" stroke-width="1"/>"#,
                    s.color
                );
            }
        }
        Layer::Labels { labels } => {
            for (p, text) in labels {
                let (x, y) = px(p);
                let _ = writeln!(
                    out,
                    r#"<text x="{:.2}" y="{:.2}" font-size="10" fill="{}">{}</text>"#,
                    x + 5.0,
                    y - 5.0,
                    s.color,
                    escape(text)
                );
            }
        }
    }
}

/// The 1, 2 or 5 times a power of ten nearest above `raw`.
pub(crate) fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

pub(crate) fn tick_label(v: f64) -> String {
    let r = (v * 1000.0).round() / 1000.0;
    if r == 0.0 { "0".into() } else { format!("{r}") }
}

pub(crate) fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Smallest semi-axis an ellipse is drawn with, pixels: a 95% ellipse smaller than this at
/// the plot's scale (centimetres on a kilometre-wide map) is drawn at this size, so it stays
/// visible (and reads as "tighter than this").
pub const MIN_ELLIPSE_PIXELS: f64 = 2.0;

/// Number of pose ellipses drawn along an estimated path.
pub const POSE_ELLIPSES: usize = 25;

/// Width of the legend column right of the data area, pixels.
pub const LEGEND_WIDTH: f64 = 240.0;

/// Most landmarks whose ids an [`estimate_plot`] writes beside them (beyond, the labels
/// would cover the map).
pub const MAX_LANDMARK_LABELS: usize = 200;

/// A plot holding the reference path (black; dashed when it is GPS, i.e. has no heading) and
/// the true landmarks (black crosses), for the estimates to be drawn over.
fn reference_plot(title: &str, truth: Option<&GroundTruth>) -> Plot {
    let mut plot = Plot::new(title);
    if let Some(t) = truth {
        let gps = t.poses.iter().any(|p| p.heading.is_none());
        let label = if gps { "reference (GPS)" } else { "true path" };
        plot.path(label, "black", t.poses.iter().map(|p| p.position).collect(), gps);
        if !t.landmarks.is_empty() {
            let points = t.landmarks.iter().map(|l| l.position).collect();
            plot.points("true landmarks", "black", Marker::Cross, points);
        }
    }
    plot
}

/// The standard plot of a run: the reference path (black; dashed when it is GPS, i.e. has no
/// heading) and true landmarks (black crosses), the estimated path (blue) with 95% ellipses
/// at [`POSE_ELLIPSES`] evenly spaced poses, and the estimated landmarks (red dots) with
/// their 95% ellipses.
pub fn estimate_plot(title: &str, truth: Option<&GroundTruth>, estimate: &Estimate) -> Plot {
    let mut plot = reference_plot(title, truth);
    let label = format!("{} path", estimate.backend);
    plot.path(
        &label,
        "#1f5fd0",
        estimate.poses.iter().map(|p| p.pose.position()).collect(),
        false,
    );
    let stride = estimate.poses.len().div_ceil(POSE_ELLIPSES).max(1);
    let pose_ellipses: Vec<(Point2, Matrix2<f64>)> = estimate
        .poses
        .iter()
        .step_by(stride)
        .filter_map(|p| {
            p.covariance
                .map(|c| (p.pose.position(), c.fixed_view::<2, 2>(0, 0).into_owned()))
        })
        .collect();
    if !pose_ellipses.is_empty() {
        plot.ellipses("pose 95% ellipses", "#7fa7ef", &pose_ellipses);
    }
    if !estimate.landmarks.is_empty() {
        plot.points(
            "estimated landmarks",
            "#d02020",
            Marker::Dot,
            estimate.landmarks.iter().map(|l| l.position).collect(),
        );
        let items: Vec<(Point2, Matrix2<f64>)> = estimate
            .landmarks
            .iter()
            .filter_map(|l| l.covariance.map(|c| (l.position, c)))
            .collect();
        if !items.is_empty() {
            plot.ellipses("landmark 95% ellipses", "#f08080", &items);
        }
        // Each estimated landmark joined to the true landmark of its id, so a swapped pair
        // shows as two crossing segments.
        if let Some(t) = truth {
            let segments: Vec<(Point2, Point2)> = estimate
                .landmarks
                .iter()
                .filter_map(|l| {
                    t.landmarks
                        .iter()
                        .find(|m| m.id == l.id)
                        .map(|m| (l.position, m.position))
                })
                .collect();
            if !segments.is_empty() {
                plot.segments("estimate to true landmark", "#909090", segments);
            }
        }
        if estimate.landmarks.len() <= MAX_LANDMARK_LABELS {
            plot.labels(
                "#a01010",
                estimate
                    .landmarks
                    .iter()
                    .map(|l| (l.position, l.id.0.to_string()))
                    .collect(),
            );
        }
    }
    plot
}

/// Colours of the estimates in an [`overlay_plot`], in order.
const OVERLAY_COLORS: [&str; 6] = ["#1f5fd0", "#d02020", "#20a040", "#d08010", "#8030c0", "#10a0a0"];

/// Every estimate's path and landmarks over the reference, one colour per back end: the
/// picture that compares back ends on one log.
pub fn overlay_plot(title: &str, truth: Option<&GroundTruth>, estimates: &[Estimate]) -> Plot {
    let mut plot = reference_plot(title, truth);
    for (estimate, color) in estimates.iter().zip(OVERLAY_COLORS.iter().cycle()) {
        let path = estimate.poses.iter().map(|p| p.pose.position()).collect();
        plot.path(&estimate.backend, color, path, false);
        if !estimate.landmarks.is_empty() {
            let points = estimate.landmarks.iter().map(|l| l.position).collect();
            plot.points(&format!("{} landmarks", estimate.backend), color, Marker::Dot, points);
        }
    }
    plot
}

#[cfg(test)]
mod tests;
