//! The iSAM 2-D text format (Kaess, Ranganathan & Dellaert, *iSAM: incremental smoothing
//! and mapping*, IEEE T-RO 24(6), 2008; the data/README of the iSAM distribution):
//! `ODOMETRY i j dx dy dtheta R11 R12 R13 R22 R23 R33` (also tagged `EDGE2`) and
//! `LANDMARK i j x y R11 R12 R22`, where the R entries are the upper triangle of the
//! **square-root** information, `Omega = R^T R`, and `LANDMARK` places landmark `j` in the
//! frame of pose `i`. Pose and landmark ids are separate keys. The format has no initial
//! values: poses are composed from the odometry, landmarks placed from their first sighting.

use std::path::Path;

use nalgebra::Matrix3;
use slam_core::Point2;

use super::{GraphFile, exact_pose, lines, read_text, write_text};
use crate::error::{GraphError, Result};
use crate::factor::{Factor, Measurement};
use crate::graph::Graph;
use crate::init::fill_missing_values;
use crate::key::{PointKey, PoseKey};
use crate::noise::Information;
use crate::values::Values;

/// Read an iSAM file.
pub fn read(path: impl AsRef<Path>) -> Result<GraphFile> {
    let path = path.as_ref();
    parse(&read_text(path)?, &path.display().to_string())
}

/// Parse iSAM text; `file` names it in errors. Unknown tags become warnings.
pub fn parse(text: &str, file: &str) -> Result<GraphFile> {
    let mut graph = Graph::new();
    let mut values = Values::new();
    let mut warnings = Vec::new();
    for line in lines(file, text) {
        let n = |i| line.number(i);
        match line.fields[0] {
            "ODOMETRY" | "EDGE2" => {
                line.expect_len(11)?;
                let r = Matrix3::new(n(6)?, n(7)?, n(8)?, 0.0, n(9)?, n(10)?, 0.0, 0.0, n(11)?);
                let what = format!("{} {} -> {}", line.fields[0], line.fields[1], line.fields[2]);
                let info = Information::from_sqrt_upper(3, &r, &what).map_err(|e| line.error(e.to_string()))?;
                let factor = Factor::between(
                    PoseKey(line.id(1)?),
                    PoseKey(line.id(2)?),
                    exact_pose(n(3)?, n(4)?, n(5)?),
                    info,
                )
                .map_err(|e| line.error(e.to_string()))?;
                graph.add_factor(factor);
            }
            "LANDMARK" => {
                line.expect_len(7)?;
                let r = Matrix3::new(n(5)?, n(6)?, 0.0, 0.0, n(7)?, 0.0, 0.0, 0.0, 0.0);
                let what = format!("LANDMARK {} -> {}", line.fields[1], line.fields[2]);
                let info = Information::from_sqrt_upper(2, &r, &what).map_err(|e| line.error(e.to_string()))?;
                let factor = Factor::pose_point(
                    PoseKey(line.id(1)?),
                    PointKey(line.id(2)?),
                    Point2::new(n(3)?, n(4)?),
                    info,
                )
                .map_err(|e| line.error(e.to_string()))?;
                graph.add_factor(factor);
            }
            other => warnings.push(format!("{file}:{}: unknown tag `{other}` ignored", line.number)),
        }
    }
    fill_missing_values(&graph, &mut values)?;
    Ok(GraphFile {
        graph,
        values,
        warnings,
    })
}

/// The factors as iSAM text (`EDGE2` for every between factor, `LANDMARK` for
/// robot-frame landmark factors, with the square-root information).
pub fn to_string(graph: &Graph) -> Result<String> {
    use std::fmt::Write;
    let mut out = String::new();
    for f in graph.factors() {
        let s = f.information().sqrt();
        match *f.measurement() {
            Measurement::Between { from, to, measured } => {
                let _ = writeln!(
                    out,
                    "EDGE2 {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
                    from.0,
                    to.0,
                    measured.x,
                    measured.y,
                    measured.theta,
                    s[(0, 0)],
                    s[(0, 1)],
                    s[(0, 2)],
                    s[(1, 1)],
                    s[(1, 2)],
                    s[(2, 2)]
                );
            }
            Measurement::PosePoint { pose, point, measured } => {
                let _ = writeln!(
                    out,
                    "LANDMARK {} {} {:?} {:?} {:?} {:?} {:?}",
                    pose.0,
                    point.0,
                    measured.x,
                    measured.y,
                    s[(0, 0)],
                    s[(0, 1)],
                    s[(1, 1)]
                );
            }
            other => {
                return Err(GraphError::Unrepresentable {
                    what: format!("{other:?}"),
                    format: "iSAM",
                });
            }
        }
    }
    Ok(out)
}

/// Write an iSAM file (see [`to_string`]).
pub fn write(path: impl AsRef<Path>, graph: &Graph) -> Result<()> {
    write_text(path.as_ref(), &to_string(graph)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_root_information_and_round_trip() {
        let text = "ODOMETRY 0 1 1.5 0 0.1 100 0 0 500 0 500\nLANDMARK 1 0 2 1 1.58114 0 1.58114\nFOO 1\n";
        let f = parse(text, "t.txt").unwrap();
        assert_eq!(f.graph.len(), 2);
        assert_eq!(f.warnings.len(), 1);
        let m = f.graph.factors()[0].information().matrix();
        assert!((m[(0, 0)] - 1e4).abs() < 1e-9 && (m[(2, 2)] - 2.5e5).abs() < 1e-6);
        let l = f.values.get(PointKey(0)).unwrap();
        let p1 = f.values.get(PoseKey(1)).unwrap();
        assert!((p1.transform_from(&Point2::new(2.0, 1.0)) - l).norm() < 1e-12);
        let back = parse(&to_string(&f.graph).unwrap(), "again").unwrap();
        assert_eq!(back.graph, f.graph);
        assert_eq!(back.values, f.values);
    }
}
