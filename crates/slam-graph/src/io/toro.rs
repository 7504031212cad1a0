//! The TORO 2-D text format (Grisetti, Stachniss, Grzonka & Burgard, *A tree
//! parameterization for efficiently computing maximum likelihood maps using gradient
//! descent*, RSS 2007; the format of the TORO distribution on OpenSLAM):
//! `VERTEX2 id x y theta` and `EDGE2 i j dx dy dtheta I_xx I_xy I_yy I_tt I_xt I_yt`,
//! information entries in that (TORO) order. The measurement convention is g2o's
//! `EDGE_SE2` (pose j in the frame of pose i).

use std::path::Path;

use nalgebra::Matrix3;

use super::{GraphFile, exact_pose, lines, read_text, write_text};
use crate::error::{GraphError, Result};
use crate::factor::{Factor, Measurement};
use crate::graph::Graph;
use crate::init::fill_missing_values;
use crate::key::PoseKey;
use crate::noise::Information;
use crate::values::Values;

/// Read a TORO file.
pub fn read(path: impl AsRef<Path>) -> Result<GraphFile> {
    let path = path.as_ref();
    parse(&read_text(path)?, &path.display().to_string())
}

/// Parse TORO text; `file` names it in errors. Unknown tags become warnings; poses
/// without a vertex are composed from the edges.
pub fn parse(text: &str, file: &str) -> Result<GraphFile> {
    let mut graph = Graph::new();
    let mut values = Values::new();
    let mut warnings = Vec::new();
    for line in lines(file, text) {
        match line.fields[0] {
            "VERTEX2" | "VERTEX" => {
                line.expect_len(4)?;
                let key = PoseKey(line.id(1)?);
                if values
                    .insert(key, exact_pose(line.number(2)?, line.number(3)?, line.number(4)?))
                    .is_some()
                {
                    return Err(line.error(format!("duplicate vertex {}", key.0)));
                }
            }
            "EDGE2" | "EDGE" => {
                line.expect_len(11)?;
                let n = |i| line.number(i);
                // TORO order: xx xy yy tt xt yt.
                let upper = Matrix3::new(n(6)?, n(7)?, n(10)?, 0.0, n(8)?, n(11)?, 0.0, 0.0, n(9)?);
                let what = format!("EDGE2 {} -> {}", line.fields[1], line.fields[2]);
                let info = Information::pose(&upper, &what).map_err(|e| line.error(e.to_string()))?;
                let factor = Factor::between(
                    PoseKey(line.id(1)?),
                    PoseKey(line.id(2)?),
                    exact_pose(n(3)?, n(4)?, n(5)?),
                    info,
                )
                .map_err(|e| line.error(e.to_string()))?;
                graph.add_factor(factor);
            }
            other => warnings.push(format!("{file}:{}: unknown tag `{other}` ignored", line.number)),
        }
    }
    let filled = fill_missing_values(&graph, &mut values)?;
    if filled > 0 {
        warnings.push(format!(
            "{file}: {filled} pose(s) had no VERTEX2 line and were composed from the edges"
        ));
    }
    Ok(GraphFile {
        graph,
        values,
        warnings,
    })
}

/// The graph as TORO text; only between factors and poses can be written.
pub fn to_string(graph: &Graph, values: &Values) -> Result<String> {
    use std::fmt::Write;
    if let Some((k, _)) = values.points().next() {
        return Err(GraphError::Unrepresentable {
            what: format!("{k}"),
            format: "TORO",
        });
    }
    let mut out = String::new();
    for (k, p) in values.poses() {
        let _ = writeln!(out, "VERTEX2 {} {:?} {:?} {:?}", k.0, p.x, p.y, p.theta);
    }
    for f in graph.factors() {
        let Measurement::Between { from, to, measured } = *f.measurement() else {
            return Err(GraphError::Unrepresentable {
                what: format!("{:?}", f.measurement()),
                format: "TORO",
            });
        };
        let m = f.information().matrix();
        let _ = writeln!(
            out,
            "EDGE2 {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            from.0,
            to.0,
            measured.x,
            measured.y,
            measured.theta,
            m[(0, 0)],
            m[(0, 1)],
            m[(1, 1)],
            m[(2, 2)],
            m[(0, 2)],
            m[(1, 2)]
        );
    }
    Ok(out)
}

/// Write a TORO file (see [`to_string`]).
pub fn write(path: impl AsRef<Path>, graph: &Graph, values: &Values) -> Result<()> {
    write_text(path.as_ref(), &to_string(graph, values)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_toro_information_order_and_round_trips() {
        let text = "VERTEX2 0 0 0 0\nVERTEX2 1 1 0 0.1\nEDGE2 0 1 1 0 0.1 10 1 20 50 2 3\n";
        let f = parse(text, "t.graph").unwrap();
        let m = *f.graph.factors()[0].information().matrix();
        assert_eq!(m, Matrix3::new(10.0, 1.0, 2.0, 1.0, 20.0, 3.0, 2.0, 3.0, 50.0));
        let back = parse(&to_string(&f.graph, &f.values).unwrap(), "again").unwrap();
        assert_eq!(back.graph, f.graph);
        assert_eq!(back.values, f.values);
        let err = parse("EDGE2 0 1 1 0 0.1 10 1 20 50 2\n", "short.graph").unwrap_err();
        assert!(
            err.to_string().starts_with("short.graph:1: EDGE2 needs 11 values"),
            "{err}"
        );
    }
}
