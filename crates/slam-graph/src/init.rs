//! Initial values: composing odometry along a spanning tree of the between factors, and
//! the chordal initialization (LAGO-style for SE(2), rotation relaxation for SE(3)).

use std::collections::{BTreeMap, BTreeSet};

use faer::Par;
use nalgebra::{DMatrix, Matrix3};
use slam_core::{Point2, Pose2};

use crate::error::{GraphError, Result};
use crate::factor::Measurement;
use crate::graph::Graph;
use crate::key::{Key, PointKey, PoseKey};
use crate::sparse::NormalEquations;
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
                sensor,
            } => (
                pose,
                point,
                sensor.transform_from(&Point2::new(range * bearing.cos(), range * bearing.sin())),
            ),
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

/// One linear residual `e = J_a x_a + J_b x_b + e0` weighted by `omega`, over free
/// variables `a`, `b` (`None`: the fixed anchor, already folded into `e0`). `e0` has one
/// column per right-hand side: problems that share `J` and `omega` are solved together.
pub(crate) struct LinearTerm {
    pub(crate) vars: [Option<usize>; 2],
    pub(crate) jacobians: [DMatrix<f64>; 2],
    pub(crate) e0: DMatrix<f64>,
    pub(crate) omega: DMatrix<f64>,
}

/// The normal equations of linear least-squares terms `sum e^T omega e` over `n` free
/// variables of dimension `dim`: laid out, ordered and analysed once for the terms' pairs
/// of variables, then solved for any terms on the same pairs (the chordal initialization's
/// rotation and translation problems share one).
pub(crate) struct LinearSolver {
    eq: NormalEquations,
    n: usize,
    dim: usize,
}

impl LinearSolver {
    /// The layout for the variable pairs of `terms`.
    pub(crate) fn new(n: usize, dim: usize, terms: &[LinearTerm]) -> Result<Self> {
        let pairs: Vec<(usize, usize)> = terms
            .iter()
            .filter_map(|t| match t.vars {
                [Some(a), Some(b)] => Some((a, b)),
                _ => None,
            })
            .collect();
        let eq = NormalEquations::new(vec![dim; n], &pairs, Par::Seq)?;
        Ok(Self { eq, n, dim })
    }

    /// Minimize over the variables, once per column of the terms' `e0`, by one sparse
    /// Cholesky factorization (exact: the terms are linear). Returns one solution per
    /// column, variable `v` at `dim * v`. `terms` must pair only variables that the
    /// layout's terms paired; `name` maps a free variable to its key for errors.
    pub(crate) fn solve(&mut self, terms: &[LinearTerm], name: impl Fn(usize) -> Key) -> Result<Vec<Vec<f64>>> {
        let (eq, n, dim) = (&mut self.eq, self.n, self.dim);
        eq.clear();
        let columns = terms.first().map_or(1, |t| t.e0.ncols());
        let total = eq.dim();
        let mut rhs = vec![0.0; total * columns];
        for t in terms {
            let m = t.e0.nrows();
            let weighted = [&t.omega * &t.jacobians[0], &t.omega * &t.jacobians[1]];
            for (k, var) in t.vars.iter().enumerate() {
                let Some(v) = *var else { continue };
                // rhs -= J^T omega e0, column by column.
                let jt_we0 = weighted[k].transpose() * &t.e0;
                for (c, col) in jt_we0.column_iter().enumerate() {
                    let start = c * total + eq.offset(v);
                    for (r, value) in rhs[start..start + dim].iter_mut().zip(col.iter()) {
                        *r -= value;
                    }
                }
                if let Some((pos, _)) = eq.block(v, v) {
                    eq.add_jtj(pos, v, v, t.jacobians[k].as_slice(), weighted[k].as_slice(), m);
                }
            }
            if let [Some(a), Some(b)] = t.vars
                && a != b
            {
                let Some((pos, swapped)) = eq.block(a, b) else {
                    return Err(GraphError::Sparse(format!(
                        "the linear system has no block for variables {a} and {b}"
                    )));
                };
                let (r, c, kr, kc) = if swapped { (b, a, 1, 0) } else { (a, b, 0, 1) };
                eq.add_jtj(pos, r, c, t.jacobians[kr].as_slice(), weighted[kc].as_slice(), m);
            }
        }
        let ones = vec![1.0; n * dim];
        eq.factorize(0.0, &ones).map_err(|e| GraphError::Indeterminate {
            key: name(e.variable),
            reason: "the chordal initialization's linear system is singular".into(),
        })?;
        eq.solve_in_place(&mut rhs);
        // The solver lays variables out in elimination order; return them in variable order.
        Ok(rhs
            .chunks_exact(total.max(1))
            .map(|x| {
                (0..n)
                    .flat_map(|v| x[eq.offset(v)..eq.offset(v) + dim].to_vec())
                    .collect()
            })
            .collect())
    }
}

/// [`LinearSolver::solve`] of `terms` on their own layout.
pub(crate) fn solve_linear(
    n: usize,
    dim: usize,
    terms: &[LinearTerm],
    name: impl Fn(usize) -> Key,
) -> Result<Vec<Vec<f64>>> {
    LinearSolver::new(n, dim, terms)?.solve(terms, name)
}

/// The first solution of [`solve_linear`] (the terms have one right-hand side).
pub(crate) fn solve_linear_single(
    n: usize,
    dim: usize,
    terms: &[LinearTerm],
    name: impl Fn(usize) -> Key,
) -> Result<Vec<f64>> {
    Ok(solve_linear(n, dim, terms, name)?
        .into_iter()
        .next()
        .unwrap_or_default())
}

/// Chordal initialization of the poses: two linear least-squares problems, orientations
/// first, then positions with the orientations fixed.
///
/// **SE(2)** (the [`Measurement::Between`] factors), LAGO-style, from a spanning tree
/// (Carlone, Aragues, Castellanos & Bona, *A fast and accurate approximation for planar
/// pose graph optimization*, IJRR 33(7), 2014, sec. 4):
///
/// 1. orientations: the spanning tree (odometry first) gives unwrapped headings; each
///    between factor's angle is shifted by the multiple of `2 pi` that agrees with the
///    tree (`z' = z + 2 pi round((theta_j - theta_i - z) / 2 pi)`), and
///    `sum w (theta_j - theta_i - z')^2` with `w = 1 / Sigma_thetatheta` is minimized;
/// 2. positions: with headings fixed, `e_t = R_z^T (R_i^T (t_j - t_i) - t_z)` is linear in
///    the positions; minimizing `sum e_t^T Omega_tt e_t` gives them.
///
/// The lowest pose keeps its value in `values` (the origin if absent); landmarks are placed
/// from their first measurement. A graph with only SE(2) poses gets exactly these poses and
/// landmarks.
///
/// **SE(3)** (the [`Measurement::Between3`] factors), the chordal relaxation (Carlone,
/// Tron, Daniilidis & Dellaert, *Initialization techniques for 3D SLAM: a survey on
/// rotation estimation and its use in pose graph optimization*, ICRA 2015):
///
/// 1. rotations: `sum_k kappa_k ||R_j - R_i R_ij||_F^2` is minimized over the entries of
///    the rotation matrices, with `kappa = 3 / (2 tr(Omega_RR^-1))` from the rotation block
///    of the information (as SE-Sync does; Rosen et al., IJRR 38, 2019), and each result
///    is projected to the nearest rotation by SVD;
/// 2. translations: with rotations fixed, g2o's `e_t = R_z^T (R_i^T (t_j - t_i) - t_z)` is
///    linear; minimizing `sum e_t^T Omega_tt e_t` gives them.
///
/// The lowest SE(3) pose of a between factor keeps its value (the identity if absent), as
/// does every fixed ([`Graph::fix`]) SE(3) pose that has one; the other variables of
/// `values` (3-D points among them) are kept as they are. A graph with both kinds gets
/// both. A pose that the between factors of its kind do not connect to the anchor is
/// [`GraphError::Indeterminate`].
pub fn chordal_initialization(graph: &Graph, values: &Values) -> Result<Values> {
    let has_se3 = graph
        .factors()
        .iter()
        .any(|f| matches!(f.measurement(), Measurement::Between3 { .. }));
    if !has_se3 {
        return chordal_initialization_2d(graph, values);
    }
    let mut out = crate::chordal3::chordal_initialization_3d(graph, values)?;
    if !pose_adjacency(graph).is_empty() {
        for (key, var) in chordal_initialization_2d(graph, values)?.iter() {
            key.insert_into(&mut out, var)?;
        }
    }
    Ok(out)
}

/// The SE(2) part of [`chordal_initialization`].
fn chordal_initialization_2d(graph: &Graph, values: &Values) -> Result<Values> {
    let adj = pose_adjacency(graph);
    let Some((&anchor, _)) = adj.iter().next() else {
        return Ok(values.clone());
    };
    let start = values.get(anchor).unwrap_or_else(Pose2::identity);
    let poses: Vec<PoseKey> = adj.keys().copied().collect();
    let index = |k: PoseKey| poses.binary_search(&k).ok();
    // Free variable index of each pose (the anchor is fixed).
    let free = |k: PoseKey| index(k).and_then(|i| if i == 0 { None } else { Some(i - 1) });
    let names: Vec<PoseKey> = poses[1..].to_vec();
    let n = poses.len() - 1;

    // Unwrapped tree headings by depth-first composition (odometry first).
    let mut tree = vec![f64::NAN; poses.len()];
    tree[0] = start.theta;
    let mut stack = vec![anchor];
    while let Some(p) = stack.pop() {
        let tp = index(p).map_or(f64::NAN, |i| tree[i]);
        let mut ordered: Vec<&(PoseKey, Pose2, bool)> = adj.get(&p).map(|v| v.iter().collect()).unwrap_or_default();
        ordered.sort_by_key(|(_, _, odo)| *odo);
        for &(q, z, _) in ordered {
            if let Some(iq) = index(q)
                && tree[iq].is_nan()
            {
                tree[iq] = tp + z.theta;
                stack.push(q);
            }
        }
    }
    if let Some(i) = tree.iter().position(|t| t.is_nan()) {
        return Err(GraphError::Indeterminate {
            key: Key::Pose(poses[i]),
            reason: "not connected to the first pose by between factors".into(),
        });
    }

    // 1. Orientations.
    let between: Vec<(PoseKey, PoseKey, Pose2, Matrix3<f64>)> = graph
        .factors()
        .iter()
        .filter_map(|f| match *f.measurement() {
            Measurement::Between { from, to, measured } => {
                f.information().matrix_fixed::<3>().map(|m| (from, to, measured, m))
            }
            _ => None,
        })
        .collect();
    let two_pi = 2.0 * std::f64::consts::PI;
    let unit = DMatrix::from_element(1, 1, 1.0);
    let mut terms = Vec::with_capacity(between.len());
    for &(i, j, z, omega) in &between {
        let (Some(ii), Some(ij)) = (index(i), index(j)) else {
            continue;
        };
        let shift = two_pi * ((tree[ij] - tree[ii] - z.theta) / two_pi).round();
        let known = |k: PoseKey, idx: usize| if free(k).is_none() { tree[idx] } else { 0.0 };
        let weight = omega.try_inverse().map_or(omega[(2, 2)], |cov| 1.0 / cov[(2, 2)]);
        terms.push(LinearTerm {
            vars: [free(i), free(j)],
            jacobians: [-&unit, unit.clone()],
            e0: DMatrix::from_element(1, 1, known(j, ij) - known(i, ii) - (z.theta + shift)),
            omega: &unit * weight,
        });
    }
    let name = |v: usize| Key::Pose(names[v]);
    let theta_free = solve_linear_single(n, 1, &terms, name)?;
    let theta = |k: PoseKey| free(k).map_or(start.theta, |v| theta_free[v]);

    // 2. Positions.
    terms.clear();
    for &(i, j, z, omega) in &between {
        let a = z.rotation().transpose() * slam_core::pose::rotation(theta(i)).transpose();
        let ja = DMatrix::from_fn(2, 2, |r, c| a[(r, c)]);
        let known = |k: PoseKey| {
            if free(k).is_none() {
                start.translation()
            } else {
                nalgebra::Vector2::zeros()
            }
        };
        let e0 = a * (known(j) - known(i)) - z.rotation().transpose() * z.translation();
        terms.push(LinearTerm {
            vars: [free(i), free(j)],
            jacobians: [-&ja, ja],
            e0: DMatrix::from_column_slice(2, 1, e0.as_slice()),
            omega: DMatrix::from_fn(2, 2, |r, c| omega[(r, c)]),
        });
    }
    let t_free = solve_linear_single(n, 2, &terms, name)?;
    let mut out = Values::new();
    out.insert(anchor, start);
    for (v, &k) in names.iter().enumerate() {
        out.insert(k, Pose2::new(t_free[2 * v], t_free[2 * v + 1], theta_free[v]));
    }
    fill_missing_points(graph, &mut out);
    Ok(out)
}
