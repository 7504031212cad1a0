//! `slam optimize --plot FILE`: the graph before and after optimization, seen from above
//! (x-y; a 3-D graph is projected, and the title says so): the initial poses (grey, dashed),
//! the optimized poses (blue), the loop closures of the result (orange segments: pose
//! factors between non-consecutive ids, as the g2o and TORO files use consecutive ids for
//! odometry), the factors GNC rejected (red segments), and landmarks (dots).

use std::path::Path;

use slam::core::Point2;
use slam::graph::{Graph, Key, Values, Var};
use slam::sim::export::svg::{Marker, Plot};

/// Where a variable is seen from above: its x-y position (the translation of a pose).
fn position(values: &Values, key: Key) -> Option<Point2> {
    match values.var(key)? {
        Var::Pose(p) => Some(Point2::new(p.x, p.y)),
        Var::Point(p) => Some(p),
        Var::Pose3(p) => Some(Point2::new(p.translation.x, p.translation.y)),
        Var::Point3(p) => Some(Point2::new(p.x, p.y)),
    }
}

/// Pose keys in id order with their positions.
fn path(values: &Values) -> Vec<Point2> {
    let mut poses: Vec<(u64, Point2)> = values
        .iter()
        .filter_map(|(key, _)| match key {
            Key::Pose(k) => Some((k.0, key)),
            Key::Pose3(k) => Some((k.0, key)),
            _ => None,
        })
        .filter_map(|(id, key)| position(values, key).map(|p| (id, p)))
        .collect();
    poses.sort_by_key(|(id, _)| *id);
    poses.into_iter().map(|(_, p)| p).collect()
}

/// The id of a pose key.
fn pose_id(key: &Key) -> Option<u64> {
    match key {
        Key::Pose(k) => Some(k.0),
        Key::Pose3(k) => Some(k.0),
        _ => None,
    }
}

/// A factor between two poses whose ids are not consecutive.
fn is_loop_closure(keys: &[Key]) -> bool {
    matches!(keys, [a, b] if matches!((pose_id(a), pose_id(b)), (Some(i), Some(j)) if i.abs_diff(j) != 1))
}

/// The factor's two variables as a segment in `values`.
fn segment(values: &Values, keys: &[Key]) -> Option<(Point2, Point2)> {
    match keys {
        [a, b] => Some((position(values, *a)?, position(values, *b)?)),
        _ => None,
    }
}

/// The plot of an optimization: `initial` and `result` values of `graph`, `rejected` the
/// indices of the factors GNC rejected.
pub fn optimization_plot(title: &str, graph: &Graph, initial: &Values, result: &Values, rejected: &[usize]) -> Plot {
    let three_d = result.num_poses3() > 0;
    let title = if three_d {
        format!("{title} (x-y projection)")
    } else {
        title.to_string()
    };
    let mut plot = Plot::new(title);
    plot.path("initial", "#a0a0a0", path(initial), true);
    let closures: Vec<(Point2, Point2)> = graph
        .factors()
        .iter()
        .enumerate()
        .filter(|(i, f)| is_loop_closure(f.keys()) && !rejected.contains(i))
        .filter_map(|(_, f)| segment(result, f.keys()))
        .collect();
    if !closures.is_empty() {
        plot.segments(&format!("loop closures ({})", closures.len()), "#f0a030", closures);
    }
    plot.path("optimized", "#1f5fd0", path(result), false);
    let landmarks: Vec<Point2> = result
        .iter()
        .filter(|(key, _)| pose_id(key).is_none())
        .filter_map(|(key, _)| position(result, key))
        .collect();
    if !landmarks.is_empty() {
        plot.points(
            &format!("landmarks ({})", landmarks.len()),
            "#208020",
            Marker::Dot,
            landmarks,
        );
    }
    let outliers: Vec<(Point2, Point2)> = rejected
        .iter()
        .filter_map(|&i| graph.factors().get(i))
        .filter_map(|f| segment(result, f.keys()))
        .collect();
    if !outliers.is_empty() {
        plot.segments(&format!("rejected by GNC ({})", outliers.len()), "#e02020", outliers);
    }
    plot
}

/// Write the plot to `path`: SVG, or a PNG rendering of it when the name ends in `.png`.
pub fn write(path: &Path, plot: &Plot) -> Result<(), String> {
    let svg = plot.to_svg(900.0);
    let png = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if png {
        slam::sim::export::png::write_png(path, &svg).map_err(|e| e.to_string())
    } else {
        slam::core::persist::write_file(path, svg.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use slam::core::Pose2;
    use slam::graph::{Factor, Information, PoseKey};

    /// A square of four poses: three odometry factors, one loop closure 3 -> 0 and one
    /// wrong closure 1 -> 3, which the plot is told GNC rejected.
    #[test]
    fn loop_closures_and_rejected_factors_are_drawn_apart() {
        let info = Information::isotropic(3, 1.0, "square").unwrap();
        let mut graph = Graph::new();
        let mut values = Values::new();
        for k in 0..4u64 {
            values.insert(PoseKey(k), Pose2::new((k % 2) as f64, (k / 2) as f64, 0.0));
        }
        let step = Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
        for (i, j) in [(0, 1), (1, 2), (2, 3), (3, 0), (1, 3)] {
            graph.add_factor(Factor::between(PoseKey(i), PoseKey(j), step, info.clone()).unwrap());
        }
        let svg = optimization_plot("square", &graph, &values, &values, &[4]).to_svg(600.0);
        assert!(svg.contains(">loop closures (1)<"), "{svg}");
        assert!(svg.contains(">rejected by GNC (1)<"), "{svg}");
        assert_eq!(
            svg.matches(r##"stroke="#e02020""##).count(),
            1 + 1,
            "the segment and its key"
        );
        assert_eq!(svg.matches(r##"stroke="#f0a030""##).count(), 1 + 1);
        assert!(!svg.contains("x-y projection"));
    }
}
