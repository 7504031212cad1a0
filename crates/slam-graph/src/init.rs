//! Initial values: composing odometry along a spanning tree of the between factors.

use std::collections::{BTreeMap, BTreeSet};

use slam_core::{Point2, Pose2};

use crate::error::Result;
use crate::factor::Measurement;
use crate::graph::Graph;
use crate::key::{PointKey, PoseKey};
use crate::values::Values;

/// Adjacency of the between factors: for each pose, `(neighbour, relative pose from this
/// pose to the neighbour, is_odometry)`; odometry means consecutive ids.
pub(crate) fn pose_adjacency(graph: &Graph) -> BTreeMap<PoseKey, Vec<(PoseKey, Pose2, bool)>> {
    let mut adj: BTreeMap<PoseKey, Vec<(PoseKey, Pose2, bool)>> = BTreeMap::new();
    for f in graph.factors() {
        if let Measurement::Between { from, to, measured } = *f.measurement() {
            let odo = from.0.abs_diff(to.0) == 1;
            adj.entry(from).or_default().push((to, measured, odo));
            adj.entry(to).or_default().push((from, measured.inverse(), odo));
        }
    }
    adj
}

/// Depth-first composition from `roots` (poses with known values) along the between
/// factors, odometry edges first, so a chain `0 -> 1 -> 2 ...` is composed in order.
/// Only poses without a value in `values` are set; returns how many were set.
fn compose_from(adj: &BTreeMap<PoseKey, Vec<(PoseKey, Pose2, bool)>>, roots: &[PoseKey], values: &mut Values) -> usize {
    let mut set = 0;
    let mut visited: BTreeSet<PoseKey> = BTreeSet::new();
    for &root in roots {
        if !visited.insert(root) {
            continue;
        }
        let mut stack = vec![root];
        while let Some(p) = stack.pop() {
            let Some(xp) = values.get(p) else { continue };
            let Some(neighbours) = adj.get(&p) else { continue };
            // Push loop closures first so odometry neighbours are popped first.
            let mut ordered: Vec<&(PoseKey, Pose2, bool)> = neighbours.iter().collect();
            ordered.sort_by_key(|(_, _, odo)| *odo);
            for &(q, z, _) in ordered {
                if visited.insert(q) {
                    if values.get(q).is_none() {
                        values.insert(q, xp.compose(&z));
                        set += 1;
                    }
                    stack.push(q);
                }
            }
        }
    }
    set
}

/// Give every variable the graph uses but `values` lacks a value: poses by composing
/// between factors from the poses that have one (from the lowest pose at the origin when
/// none has), landmarks from their first landmark measurement. Returns how many were set.
pub fn fill_missing_values(graph: &Graph, values: &mut Values) -> Result<usize> {
    let adj = pose_adjacency(graph);
    let mut roots: Vec<PoseKey> = values.poses().map(|(k, _)| k).collect();
    if roots.is_empty()
        && let Some((&first, _)) = adj.iter().next()
    {
        values.insert(first, Pose2::identity());
        roots.push(first);
    }
    let mut set = compose_from(&adj, &roots, values);
    set += fill_missing_points(graph, values);
    Ok(set)
}

fn fill_missing_points(graph: &Graph, values: &mut Values) -> usize {
    let mut set = 0;
    for f in graph.factors() {
        let (pose, point, local): (PoseKey, PointKey, Point2) = match *f.measurement() {
            Measurement::PosePoint { pose, point, measured } => (pose, point, measured),
            Measurement::RangeBearing {
                pose,
                point,
                range,
                bearing,
            } => (pose, point, Point2::new(range * bearing.cos(), range * bearing.sin())),
            _ => continue,
        };
        if values.get(point).is_none()
            && let Some(x) = values.get(pose)
        {
            values.insert(point, x.transform_from(&local));
            set += 1;
        }
    }
    set
}

/// Initial values by composing odometry: the lowest pose keeps its value in `values` (or
/// the origin), every other pose is composed along the between factors (odometry edges
/// first) and landmarks are placed from their first measurement.
pub fn odometry_initialization(graph: &Graph, values: &Values) -> Result<Values> {
    let adj = pose_adjacency(graph);
    let mut out = Values::new();
    let Some((&first, _)) = adj.iter().next() else {
        return Ok(values.clone());
    };
    out.insert(first, values.get(first).unwrap_or_else(Pose2::identity));
    compose_from(&adj, &[first], &mut out);
    fill_missing_points(graph, &mut out);
    Ok(out)
}
