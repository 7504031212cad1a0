//! The plots `slam run --out` writes, rendered to PNG (resvg) and checked on the image: the
//! canvas is the plot's layout, the picture is not one colour, the data colours are drawn
//! inside the data area (and in the legend keys) and nowhere else, the legend box lies
//! outside the data area, and it holds its text.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "common/rendering.rs"]
mod rendering;

use rendering::{decode, run_ekf_on_the_loop};
use slam::sim::export::png::tiny_skia::Pixmap;
use slam::sim::export::svg::{Rect, estimate_plot};

/// The pixel at `(x, y)` as RGB (the canvas is opaque: a white background).
fn rgb(image: &Pixmap, x: u32, y: u32) -> [u8; 3] {
    let p = image.pixel(x, y).unwrap();
    [p.red(), p.green(), p.blue()]
}

/// A coloured pixel: the data's colours (blue path and ellipses, red landmarks), also where
/// anti-aliasing blends them toward white; the axes, grid and text are grey or black.
fn saturated(c: [u8; 3]) -> bool {
    c.iter().max().unwrap() - c.iter().min().unwrap() > 60
}

/// A pixel of the estimated path's blue, or of its blend toward white.
fn blue(c: [u8; 3]) -> bool {
    i32::from(c[2]) - i32::from(c[0]) > 60 && c[2] > 150
}

fn inside(r: &Rect, x: u32, y: u32) -> bool {
    let (x, y) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
    x >= r.x - 2.0 && x <= r.x + r.width + 2.0 && y >= r.y - 2.0 && y <= r.y + r.height + 2.0
}

#[test]
fn the_run_plot_renders_with_the_data_in_its_area_and_the_legend_beside_it() {
    let out = std::env::temp_dir().join(format!("slam-plot-png-{}", std::process::id()));
    run_ekf_on_the_loop("--out", &out);
    // The same plot through the library, for its layout.
    let log = slam::sim::Scenario::Loop.generate(3).unwrap();
    let mut ekf =
        slam::ekf::EkfSlam::for_log(&log, Box::new(slam::assoc::KnownIds), slam::ekf::EkfConfig::default()).unwrap();
    let estimate = slam::core::run_log(&mut ekf, &log).unwrap();
    let aligned = slam::sim::transformed(&estimate, &slam::sim::ate_alignment(&log, &estimate).unwrap());
    let layout = estimate_plot("t", log.truth.as_ref(), &aligned).layout(900.0);
    assert!(layout.legend.is_disjoint(&layout.data), "{layout:?}");

    let image = decode(&out.join("plot.png"));
    assert_eq!(
        (f64::from(image.width()), f64::from(image.height())),
        (layout.width, layout.height.round())
    );
    let mut colours = std::collections::HashSet::new();
    let (mut data_colour_outside, mut legend_dark, mut path_in_data, mut path_in_legend) = (0, 0, 0, 0);
    for y in 0..image.height() {
        for x in 0..image.width() {
            let c = rgb(&image, x, y);
            colours.insert(c);
            let (in_data, in_legend) = (inside(&layout.data, x, y), inside(&layout.legend, x, y));
            if saturated(c) && !in_data && !in_legend {
                data_colour_outside += 1;
            }
            if blue(c) {
                if in_data {
                    path_in_data += 1;
                }
                if in_legend {
                    path_in_legend += 1;
                }
            }
            if in_legend && c.iter().all(|&v| v < 90) {
                legend_dark += 1;
            }
        }
    }
    assert!(colours.len() > 50, "{} colours", colours.len());
    assert_eq!(
        data_colour_outside, 0,
        "data colours outside the data area and the legend"
    );
    assert!(path_in_data > 500, "the estimated path: {path_in_data} pixels");
    // The legend's keys for the path and the pose ellipses are small; the legend's text is dark.
    assert!(
        (10..400).contains(&path_in_legend),
        "path keys: {path_in_legend} pixels"
    );
    assert!(legend_dark > 300, "legend text: {legend_dark} dark pixels");

    let errors = decode(&out.join("errors.png"));
    let distinct: std::collections::HashSet<[u8; 3]> = (0..errors.height())
        .flat_map(|y| (0..errors.width()).map(move |x| (x, y)))
        .map(|(x, y)| rgb(&errors, x, y))
        .collect();
    assert_eq!(errors.width(), 900);
    assert!(distinct.len() > 20, "errors.png: {} colours", distinct.len());
    std::fs::remove_dir_all(&out).unwrap();
}
