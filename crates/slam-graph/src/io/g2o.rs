//! The g2o text format for 2-D graphs (Kümmerle et al., ICRA 2011; the tags of g2o's
//! `types_slam2d`): `VERTEX_SE2 id x y theta`, `VERTEX_XY id x y`,
//! `EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33`, `EDGE_SE2_XY i j x y I11 I12 I22`
//! and `FIX id...`. Information matrices are given by their upper triangle, row-major.
//! Pose and landmark ids share one number space in the file.

use std::collections::BTreeSet;
use std::io::BufRead;
use std::path::Path;

use super::builder::{GraphBuilder, upper2, upper3};
use super::lines::for_each_line;
use super::{GraphFile, write_record, write_text, write_upper_factors};
use crate::error::{GraphError, ParseErrorKind, Result};
use crate::graph::Graph;
use crate::key::{Key, PointKey, PoseKey};
use crate::noise::Information;
use crate::values::Values;

read_and_parse!("a g2o", "g2o");

/// Read g2o records from `reader` line by line; `file` names it in errors. Unknown tags
/// are collected as warnings (one per tag, with its count and first line). Variables
/// without a vertex line are initialised by composing the between factors
/// ([`crate::init::fill_missing_values`]); one that cannot be reached that way, a
/// duplicate vertex id, a `FIX` of an undefined vertex, a malformed number and an
/// information matrix that is not positive definite are errors at their line.
pub fn from_reader(reader: impl BufRead, file: &str) -> Result<GraphFile> {
    let mut b = GraphBuilder::new(file);
    let mut fixed_ids = Vec::new();
    let lines = for_each_line(reader, file, |line| match line.tag() {
        "VERTEX_SE2" => b.pose(line),
        "VERTEX_XY" => b.point(line),
        "EDGE_SE2" => b.between(line, |upper, what| Information::pose(&upper3(upper), what)),
        "EDGE_SE2_XY" => b.pose_point(line, |upper, what| Information::point(&upper2(upper), what)),
        "FIX" => {
            if line.fields.len() < 2 {
                return Err(line.error(ParseErrorKind::FieldCount {
                    tag: "FIX".into(),
                    expected: 1,
                    found: 0,
                }));
            }
            for i in 1..line.fields.len() {
                fixed_ids.push((line.id(i)?, line.number));
            }
            Ok(())
        }
        _ => b.unknown(line),
    })?;
    for (id, line) in fixed_ids {
        if b.values.contains(Key::Point(PointKey(id))) {
            b.graph.fix(PointKey(id));
        } else if b.values.contains(Key::Pose(PoseKey(id))) || b.line_of(Key::Pose(PoseKey(id))).is_some() {
            b.graph.fix(PoseKey(id));
        } else {
            return Err(GraphError::Parse {
                file: file.to_string(),
                line,
                kind: ParseErrorKind::MissingVertex { id },
            });
        }
    }
    b.finish(
        lines,
        Some("had no VERTEX line and were initialised by composing odometry"),
    )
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
    for (k, p) in values.poses() {
        write_record(&mut out, "VERTEX_SE2", &[k.0], &[p.x, p.y, p.theta]);
    }
    for (k, p) in values.points() {
        write_record(&mut out, "VERTEX_XY", &[k.0], &[p.x, p.y]);
    }
    for k in graph.fixed() {
        let id = match *k {
            Key::Pose(p) => p.0,
            Key::Point(p) => p.0,
        };
        write_record(&mut out, "FIX", &[id], &[]);
    }
    write_upper_factors(&mut out, graph, ["EDGE_SE2", "EDGE_SE2_XY"], Information::matrix, "g2o")?;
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
