//! The g2o text format for 2-D graphs (Kümmerle et al., ICRA 2011; the tags of g2o's
//! `types_slam2d`): `VERTEX_SE2 id x y theta`, `VERTEX_XY id x y`,
//! `EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33`, `EDGE_SE2_XY i j x y I11 I12 I22`
//! and `FIX id...`. Information matrices are given by their upper triangle, row-major.
//! Pose and landmark ids share one number space in the file.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::path::Path;

use nalgebra::{Matrix2, Matrix3};
use slam_core::Point2;

use super::{GraphFile, exact_pose, lines, read_text, write_text};
use crate::error::{GraphError, Result};
use crate::factor::{Factor, Measurement};
use crate::graph::Graph;
use crate::init::fill_missing_values;
use crate::key::{Key, PointKey, PoseKey};
use crate::noise::Information;
use crate::values::Values;

/// Read a g2o file.
pub fn read(path: impl AsRef<Path>) -> Result<GraphFile> {
    let path = path.as_ref();
    parse(&read_text(path)?, &path.display().to_string())
}

/// Parse g2o text; `file` names it in errors. Unknown tags are collected as warnings
/// (one per tag, with its count and first line). Variables without a vertex line are
/// initialised by composing the between factors ([`crate::init::fill_missing_values`]).
pub fn parse(text: &str, file: &str) -> Result<GraphFile> {
    let mut graph = Graph::new();
    let mut values = Values::new();
    let mut fixed_ids = Vec::new();
    let mut unknown: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for line in lines(file, text) {
        let what = || {
            format!(
                "{} {} -> {}",
                line.fields[0],
                line.fields.get(1).unwrap_or(&"?"),
                line.fields.get(2).unwrap_or(&"?")
            )
        };
        match line.fields[0] {
            "VERTEX_SE2" => {
                line.expect_len(4)?;
                let key = PoseKey(line.id(1)?);
                let pose = exact_pose(line.number(2)?, line.number(3)?, line.number(4)?);
                if values.insert(key, pose).is_some() {
                    return Err(line.error(format!("duplicate vertex {}", key.0)));
                }
            }
            "VERTEX_XY" => {
                line.expect_len(3)?;
                let key = PointKey(line.id(1)?);
                if values
                    .insert(key, Point2::new(line.number(2)?, line.number(3)?))
                    .is_some()
                {
                    return Err(line.error(format!("duplicate vertex {}", key.0)));
                }
            }
            "EDGE_SE2" => {
                line.expect_len(11)?;
                let n = |i| line.number(i);
                let upper = Matrix3::new(n(6)?, n(7)?, n(8)?, 0.0, n(9)?, n(10)?, 0.0, 0.0, n(11)?);
                let info = Information::pose(&upper, &what()).map_err(|e| line.error(e.to_string()))?;
                let measured = exact_pose(n(3)?, n(4)?, n(5)?);
                let factor = Factor::between(PoseKey(line.id(1)?), PoseKey(line.id(2)?), measured, info)
                    .map_err(|e| line.error(e.to_string()))?;
                graph.add_factor(factor);
            }
            "EDGE_SE2_XY" => {
                line.expect_len(7)?;
                let n = |i| line.number(i);
                let upper = Matrix2::new(n(5)?, n(6)?, 0.0, n(7)?);
                let info = Information::point(&upper, &what()).map_err(|e| line.error(e.to_string()))?;
                let factor = Factor::pose_point(
                    PoseKey(line.id(1)?),
                    PointKey(line.id(2)?),
                    Point2::new(n(3)?, n(4)?),
                    info,
                )
                .map_err(|e| line.error(e.to_string()))?;
                graph.add_factor(factor);
            }
            "FIX" => {
                if line.fields.len() < 2 {
                    return Err(line.error("FIX needs at least one vertex id"));
                }
                for i in 1..line.fields.len() {
                    fixed_ids.push((line.id(i)?, line.number));
                }
            }
            other => {
                let entry = unknown.entry(other.to_string()).or_insert((0, line.number));
                entry.0 += 1;
            }
        }
    }
    for (id, line_no) in fixed_ids {
        if values.contains(Key::Point(PointKey(id))) {
            graph.fix(PointKey(id));
        } else if values.contains(Key::Pose(PoseKey(id))) || graph.keys().contains(&Key::Pose(PoseKey(id))) {
            graph.fix(PoseKey(id));
        } else {
            return Err(GraphError::Parse {
                file: file.to_string(),
                line: line_no,
                reason: format!("FIX names vertex {id}, which no line defines"),
            });
        }
    }
    let mut warnings: Vec<String> = unknown
        .into_iter()
        .map(|(tag, (count, first))| format!("{file}:{first}: unknown tag `{tag}` ignored ({count} line(s))"))
        .collect();
    let filled = fill_missing_values(&graph, &mut values)?;
    if filled > 0 {
        warnings.push(format!(
            "{file}: {filled} variable(s) had no VERTEX line and were initialised by composing odometry"
        ));
    }
    Ok(GraphFile {
        graph,
        values,
        warnings,
    })
}

/// The graph and values as g2o text: vertices in key order, `FIX` lines, then the
/// factors in graph order. Priors and range-bearing factors have no 2-D g2o tag and are
/// an error, as is a pose and a landmark sharing an id.
pub fn to_string(graph: &Graph, values: &Values) -> Result<String> {
    let pose_ids: BTreeSet<u64> = values.poses().map(|(k, _)| k.0).collect();
    if let Some((k, _)) = values.points().find(|(k, _)| pose_ids.contains(&k.0)) {
        return Err(GraphError::Unrepresentable {
            what: format!("{k} (same id as a pose)"),
            format: "g2o",
        });
    }
    let mut out = String::new();
    // `write!` into a String cannot fail.
    for (k, p) in values.poses() {
        let _ = writeln!(out, "VERTEX_SE2 {} {:?} {:?} {:?}", k.0, p.x, p.y, p.theta);
    }
    for (k, p) in values.points() {
        let _ = writeln!(out, "VERTEX_XY {} {:?} {:?}", k.0, p.x, p.y);
    }
    for k in graph.fixed() {
        let id = match k {
            Key::Pose(p) => p.0,
            Key::Point(p) => p.0,
        };
        let _ = writeln!(out, "FIX {id}");
    }
    for f in graph.factors() {
        let m = f.information().matrix();
        match *f.measurement() {
            Measurement::Between { from, to, measured } => {
                let _ = writeln!(
                    out,
                    "EDGE_SE2 {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
                    from.0,
                    to.0,
                    measured.x,
                    measured.y,
                    measured.theta,
                    m[(0, 0)],
                    m[(0, 1)],
                    m[(0, 2)],
                    m[(1, 1)],
                    m[(1, 2)],
                    m[(2, 2)]
                );
            }
            Measurement::PosePoint { pose, point, measured } => {
                let _ = writeln!(
                    out,
                    "EDGE_SE2_XY {} {} {:?} {:?} {:?} {:?} {:?}",
                    pose.0,
                    point.0,
                    measured.x,
                    measured.y,
                    m[(0, 0)],
                    m[(0, 1)],
                    m[(1, 1)]
                );
            }
            other => {
                return Err(GraphError::Unrepresentable {
                    what: format!("{other:?}"),
                    format: "g2o",
                });
            }
        }
    }
    Ok(out)
}

/// Write a g2o file (see [`to_string`]).
pub fn write(path: impl AsRef<Path>, graph: &Graph, values: &Values) -> Result<()> {
    write_text(path.as_ref(), &to_string(graph, values)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1.0 0.1 0.2\nVERTEX_XY 7 2 3\n\
        EDGE_SE2 0 1 1 0 0.1 10 0 0 10 0 100\nEDGE_SE2_XY 1 7 1 2.5 5 0.1 5\nFIX 0\n";

    #[test]
    fn reads_all_tags() {
        let f = parse(SMALL, "small.g2o").unwrap();
        assert_eq!(f.values.num_poses(), 2);
        assert_eq!(f.values.num_points(), 1);
        assert_eq!(f.graph.len(), 2);
        assert!(f.graph.fixed().contains(&Key::Pose(PoseKey(0))));
        assert!(f.warnings.is_empty());
    }

    #[test]
    fn write_then_read_is_exact() {
        let f = parse(SMALL, "small.g2o").unwrap();
        let text = to_string(&f.graph, &f.values).unwrap();
        let g = parse(&text, "again.g2o").unwrap();
        assert_eq!(f.graph, g.graph);
        assert_eq!(f.values, g.values);
    }

    #[test]
    fn bad_lines_name_file_and_line() {
        let err = parse("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 x 1 0 0 1 0 1\n", "bad.g2o").unwrap_err();
        assert_eq!(err.to_string(), "bad.g2o:2: field 5 `x` is not a number");
        let err = parse("EDGE_SE2 0 1 1 0 0 1 0 0 1 0\n", "short.g2o").unwrap_err();
        assert!(
            err.to_string().starts_with("short.g2o:1: EDGE_SE2 needs 11 values"),
            "{err}"
        );
        let err = parse("EDGE_SE2 0 1 1 0 0 1 2 0 1 0 1\n", "indef.g2o").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.starts_with("indef.g2o:1:") && msg.contains("not positive definite"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_tags_are_reported() {
        let f = parse(
            "VERTEX_SE2 0 0 0 0\nFOO 1 2\nFOO 3\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n",
            "u.g2o",
        )
        .unwrap();
        assert_eq!(f.warnings.len(), 2, "{:?}", f.warnings);
        assert!(f.warnings[0].contains("u.g2o:2: unknown tag `FOO` ignored (2 line(s))"));
        assert!(f.warnings[1].contains("1 variable(s) had no VERTEX line"));
        let p1 = f.values.get(PoseKey(1)).unwrap();
        assert!((p1.x - 1.0).abs() < 1e-15);
    }
}
