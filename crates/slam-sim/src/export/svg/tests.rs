//! Unit tests of the SVG plot writer.

#![allow(clippy::unwrap_used)]
use super::*;

#[test]
fn ellipse_axes_are_the_scaled_eigenvalues() {
    let (a, b, angle) = ellipse_95(&Matrix2::new(4.0, 0.0, 0.0, 1.0)).unwrap();
    assert!((a - 2.0 * CHI2_2DOF_95.sqrt()).abs() < 1e-12 && (b - CHI2_2DOF_95.sqrt()).abs() < 1e-12);
    assert!(angle.abs() < 1e-12);
    // Rotated by 30 deg: C = R diag(4, 1) R^T.
    let r = slam_core::pose::rotation(30f64.to_radians());
    let (a2, b2, angle2) = ellipse_95(&(r * Matrix2::new(4.0, 0.0, 0.0, 1.0) * r.transpose())).unwrap();
    assert!((a2 - a).abs() < 1e-12 && (b2 - b).abs() < 1e-12);
    assert!((angle2 - 30f64.to_radians()).abs() < 1e-12);
    assert!(ellipse_95(&Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_none());
}

#[test]
fn svg_has_one_element_per_item_and_escapes_text() {
    let mut plot = Plot::new("a < b");
    plot.path("p", "blue", vec![Point2::new(0.0, 0.0), Point2::new(10.0, 5.0)], false);
    plot.points(
        "l",
        "red",
        Marker::Dot,
        vec![Point2::new(1.0, 1.0), Point2::new(2.0, 3.0)],
    );
    plot.ellipses("e", "red", &[(Point2::new(1.0, 1.0), Matrix2::identity())]);
    let svg = plot.to_svg(600.0);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // One element per item, plus one legend key per series.
    assert_eq!(svg.matches("<circle").count(), 2 + 1);
    assert_eq!(svg.matches("<ellipse").count(), 1 + 1);
    assert!(svg.contains("a &lt; b"));
}

/// The legend box starts right of the clipped data area.
#[test]
fn the_legend_is_outside_the_data() {
    let mut plot = Plot::new("t");
    plot.path("p", "blue", vec![Point2::new(0.0, 0.0), Point2::new(10.0, 5.0)], false);
    let svg = plot.to_svg(900.0);
    let number = |text: &str, key: &str| -> f64 {
        let start = text.find(key).unwrap() + key.len();
        text[start..].split('"').next().unwrap().parse().unwrap()
    };
    let clip = &svg[svg.find("<clipPath").unwrap()..];
    let data_right = number(clip, "x=\"") + number(clip, "width=\"");
    let legend = &svg[svg
        .find("fill-opacity")
        .map(|i| svg[..i].rfind("<rect").unwrap())
        .unwrap()..];
    assert!(number(legend, "x=\"") >= data_right, "{svg}");
}

/// Estimated landmarks carry their ids and a segment to the true landmark of that id.
#[test]
fn landmarks_are_labelled_and_joined_to_their_true_ones() {
    use slam_core::{EstimatedLandmark, LandmarkId, LandmarkPosition};
    let truth = GroundTruth {
        landmarks: vec![
            LandmarkPosition {
                id: LandmarkId(7),
                position: Point2::new(1.0, 1.0),
            },
            LandmarkPosition {
                id: LandmarkId(9),
                position: Point2::new(4.0, 1.0),
            },
        ],
        ..GroundTruth::default()
    };
    let landmark = |id, x| EstimatedLandmark {
        id: LandmarkId(id),
        position: Point2::new(x, 1.2),
        covariance: None,
    };
    let estimate = Estimate {
        backend: "b".into(),
        poses: Vec::new(),
        landmarks: vec![landmark(7, 1.1), landmark(9, 3.9), landmark(12, 6.0)],
    };
    let svg = estimate_plot("t", Some(&truth), &estimate).to_svg(900.0);
    // Two matched segments plus the legend key.
    assert_eq!(
        svg.matches("<line x1").count() - svg.matches("stroke=\"#ddd\"").count(),
        2 + 1
    );
    for id in ["7", "9", "12"] {
        assert!(svg.contains(&format!(">{id}</text>")), "label {id}");
    }
}

#[test]
fn ticks_are_round_numbers() {
    assert_eq!(nice_step(0.7), 1.0);
    assert_eq!(nice_step(13.0), 20.0);
    assert_eq!(nice_step(45.0), 50.0);
}
