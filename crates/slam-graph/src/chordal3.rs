//! Chordal initialization of SE(3) pose graphs: rotations from a linear least-squares
//! problem in the rotation matrices' entries, projected to SO(3), then translations from a
//! second linear problem with the rotations fixed.
//!
//! References:
//!
//! - Carlone, Tron, Daniilidis & Dellaert, *Initialization techniques for 3D SLAM: a survey
//!   on rotation estimation and its use in pose graph optimization*, ICRA 2015, sec. IV
//!   (the chordal relaxation `min sum_k w_k ||R_j - R_i R_ij||_F^2`, solved without the
//!   orthogonality constraints and projected back to SO(3)) and sec. V (translations with
//!   the rotations fixed);
//! - Rosen, Carlone, Bandeira & Leonard, *SE-Sync: a certifiably correct algorithm for
//!   synchronization over the special Euclidean group*, IJRR 38(2-3), 2019, sec. 3 and
//!   appendix (the concentration `kappa = 3 / (2 tr(Omega_RR^-1))` of a rotation
//!   measurement from its information block);
//! - Kümmerle et al., *g2o: a general framework for graph optimization*, ICRA 2011 (the
//!   `EDGE_SE3:QUAT` error whose translation part is linear once the rotations are fixed).

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use nalgebra::{DMatrix, Matrix3, Rotation3, UnitQuaternion, Vector3};
use slam_core::Pose3;

use crate::error::{GraphError, Result};
use crate::factor::Measurement;
use crate::graph::Graph;
use crate::init::{LinearSolver, LinearTerm};
use crate::key::{Key, Pose3Key};
use crate::values::Values;

/// One `Between3` factor as the initialization uses it: `(i, j, Z, kappa, Omega_tt)`.
struct Edge {
    from: Pose3Key,
    to: Pose3Key,
    measured: Pose3,
    kappa: f64,
    omega_tt: Matrix3<f64>,
}

/// The scalar weight of a rotation measurement from the rotation block `Omega_RR` of its
/// information: `kappa = 3 / (2 tr(Omega_RR^-1))` (Rosen et al. 2019). Only the ratios of
/// the weights matter (the rotation problem is solved on its own), so the factor of 4
/// between g2o's half-angle quaternion error and the rotation angle is left out. Falls
/// back to `tr(Omega_RR) / 6` (the same value for an isotropic block) when the block
/// cannot be inverted.
fn rotation_weight(omega_rr: &Matrix3<f64>) -> f64 {
    match omega_rr.try_inverse() {
        Some(cov) if cov.trace() > 0.0 => 3.0 / (2.0 * cov.trace()),
        _ => omega_rr.trace() / 6.0,
    }
}

/// The rotation nearest to `m` in the Frobenius norm, `U diag(1, 1, det(U V^T)) V^T` for
/// `m = U S V^T` (the sign flip on the smallest singular value keeps `det = +1`; Carlone
/// et al. 2015, sec. IV).
fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = m.svd(true, true);
    let mut u = svd.u?;
    let v_t = svd.v_t?;
    if (u * v_t).determinant() < 0.0 {
        let smallest = svd.singular_values.imin();
        u.column_mut(smallest).neg_mut();
    }
    let r = u * v_t;
    r.iter().all(|v| v.is_finite()).then_some(r)
}

/// Chordal initialization of the SE(3) poses of the `Between3` factors (Carlone et al.
/// 2015, with SE-Sync's rotation weights, Rosen et al. 2019):
///
/// 1. rotations: `sum_k kappa_k ||R_j - R_i R_ij||_F^2` is minimized over the 9 entries of
///    every free rotation matrix (a linear least-squares problem that splits into one per
///    matrix row, all with the same normal matrix: one sparse Cholesky factorization,
///    three solves), and each 3x3 result is projected to SO(3) by SVD;
/// 2. translations: with the rotations fixed, g2o's translation error
///    `e_t = R_z^T (R_i^T (t_j - t_i) - t_z)` is linear in the translations, and
///    `sum_k e_t^T Omega_tt e_t` is minimized (`Omega_tt` the translation block of the
///    information).
///
/// The anchor, the lowest `Pose3Key` of a `Between3` factor, keeps its value in `values`
/// (the identity if absent); so does every fixed ([`Graph::fix`]) pose of a `Between3`
/// factor that has a value. A `Pose3Key` of any factor that the `Between3` factors do not
/// connect to an anchor is [`GraphError::Indeterminate`]. Every other variable of
/// `values` (SE(2) poses, 2-D and 3-D points, poses of no factor) is copied through
/// unchanged; nothing else is added.
pub(crate) fn chordal_initialization_3d(graph: &Graph, values: &Values) -> Result<Values> {
    let edges: Vec<Edge> = graph
        .factors()
        .iter()
        .filter_map(|f| match *f.measurement() {
            Measurement::Between3 { from, to, measured } => {
                let omega = f.information().matrix_fixed::<6>()?;
                Some(Edge {
                    from,
                    to,
                    measured,
                    kappa: rotation_weight(&omega.fixed_view::<3, 3>(3, 3).into_owned()),
                    omega_tt: omega.fixed_view::<3, 3>(0, 0).into_owned(),
                })
            }
            _ => None,
        })
        .collect();
    let mut adjacency: BTreeMap<Pose3Key, Vec<Pose3Key>> = BTreeMap::new();
    for e in &edges {
        adjacency.entry(e.from).or_default().push(e.to);
        adjacency.entry(e.to).or_default().push(e.from);
    }
    let Some((&anchor, _)) = adjacency.iter().next() else {
        return Ok(values.clone());
    };

    // The poses held at their values: the anchor and the fixed poses that have one.
    let mut known: BTreeMap<Pose3Key, Pose3> = BTreeMap::new();
    known.insert(anchor, values.get(anchor).unwrap_or_else(Pose3::identity));
    for key in graph.fixed() {
        if let Key::Pose3(k) = *key
            && adjacency.contains_key(&k)
            && let Some(x) = values.get(k)
        {
            known.insert(k, x);
        }
    }

    // Every pose of the graph must be reached from a known pose by between factors.
    let mut reached: BTreeSet<Pose3Key> = known.keys().copied().collect();
    let mut queue: VecDeque<Pose3Key> = reached.iter().copied().collect();
    while let Some(p) = queue.pop_front() {
        for &q in adjacency.get(&p).into_iter().flatten() {
            if reached.insert(q) {
                queue.push_back(q);
            }
        }
    }
    for key in graph.keys() {
        if let Key::Pose3(k) = key
            && !reached.contains(&k)
        {
            return Err(GraphError::Indeterminate {
                key,
                reason: format!("not connected to the anchor {anchor} by SE(3) between factors"),
            });
        }
    }

    // Free variables: the poses of the between factors that are not known, in key order.
    let names: Vec<Pose3Key> = adjacency.keys().copied().filter(|k| !known.contains_key(k)).collect();
    let free = |k: Pose3Key| names.binary_search(&k).ok();
    let name = |v: usize| Key::Pose3(names[v]);
    let n = names.len();

    // 1. Rotations. Row `a` of `R_j - R_i R_ij` is `r_j^a - r_i^a R_ij` for the rows
    // `r^a` of the matrices, so the 9-dimensional problem splits into three 3-dimensional
    // ones with the same Jacobians (`J_i = -R_ij^T`, `J_j = I_3` on the rows as columns)
    // and weights: one factorization, three right-hand sides, one per row.
    let known_rotation = |k: Pose3Key| known.get(&k).map(Pose3::rotation_matrix);
    let identity3 = DMatrix::<f64>::identity(3, 3);
    let mut terms = Vec::with_capacity(edges.len());
    for e in &edges {
        let vars = [free(e.from), free(e.to)];
        if vars == [None, None] {
            continue;
        }
        let rz_t = e.measured.rotation_matrix().transpose();
        let j_i = -DMatrix::from_fn(3, 3, |r, c| rz_t[(r, c)]);
        // Column `a` of e0 is the known part of row `a`, transposed.
        let mut e0 = DMatrix::zeros(3, 3);
        if let Some(ri) = known_rotation(e.from) {
            e0 += DMatrix::from_fn(3, 3, |r, c| (rz_t * ri.transpose())[(r, c)]) * -1.0;
        }
        if let Some(rj) = known_rotation(e.to) {
            e0 += DMatrix::from_fn(3, 3, |r, c| rj.transpose()[(r, c)]);
        }
        terms.push(LinearTerm {
            vars,
            jacobians: [j_i, identity3.clone()],
            e0,
            omega: &identity3 * e.kappa,
        });
    }
    // The translation problem below pairs the same variables: one layout for both.
    let mut solver = LinearSolver::new(n, 3, &terms)?;
    let rows = solver.solve(&terms, name)?;
    let mut rotations: Vec<Matrix3<f64>> = Vec::with_capacity(n);
    for v in 0..n {
        let entry = |a: usize, c: usize| rows.get(a).and_then(|x| x.get(3 * v + c)).copied().unwrap_or(f64::NAN);
        let m = Matrix3::from_fn(entry);
        let r = nearest_rotation(&m).ok_or_else(|| GraphError::Indeterminate {
            key: name(v),
            reason: "the chordal rotation estimate has no nearest rotation (not finite)".into(),
        })?;
        rotations.push(r);
    }
    let rotation = |k: Pose3Key| match free(k) {
        Some(v) => rotations[v],
        None => known_rotation(k).unwrap_or_else(Matrix3::identity),
    };

    // 2. Translations: e_t = A (t_j - t_i) - R_z^T t_z with A = R_z^T R_i^T.
    terms.clear();
    let known_translation = |k: Pose3Key| known.get(&k).map(|x| x.translation);
    for e in &edges {
        let vars = [free(e.from), free(e.to)];
        if vars == [None, None] {
            continue;
        }
        let rz_t = e.measured.rotation_matrix().transpose();
        let a = rz_t * rotation(e.from).transpose();
        let ja = DMatrix::from_fn(3, 3, |r, c| a[(r, c)]);
        let offset = known_translation(e.to).unwrap_or_else(Vector3::zeros)
            - known_translation(e.from).unwrap_or_else(Vector3::zeros);
        let e0 = a * offset - rz_t * e.measured.translation;
        terms.push(LinearTerm {
            vars,
            jacobians: [-&ja, ja],
            e0: DMatrix::from_column_slice(3, 1, e0.as_slice()),
            omega: DMatrix::from_fn(3, 3, |r, c| e.omega_tt[(r, c)]),
        });
    }
    let t_free = solver.solve(&terms, name)?.into_iter().next().unwrap_or_default();

    let mut out = values.clone();
    for (&k, &x) in &known {
        out.insert(k, x);
    }
    for (v, &k) in names.iter().enumerate() {
        let r = Rotation3::from_matrix_unchecked(rotations[v]);
        out.insert(
            k,
            Pose3::new(
                Vector3::new(t_free[3 * v], t_free[3 * v + 1], t_free[3 * v + 2]),
                UnitQuaternion::from_rotation_matrix(&r),
            ),
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use slam_core::pose3::so3_exp;

    #[test]
    fn each_row_of_the_rotation_residual_is_the_row_times_the_measurement() {
        // Row a of R_i R_ij is (row a of R_i) R_ij, i.e. R_ij^T (row a of R_i)^T as a column.
        let ri = so3_exp(&Vector3::new(0.3, -1.2, 2.0)).to_rotation_matrix().into_inner();
        let rij = so3_exp(&Vector3::new(-2.5, 0.4, 0.9)).to_rotation_matrix().into_inner();
        let product = ri * rij;
        for a in 0..3 {
            let row = rij.transpose() * ri.row(a).transpose();
            assert!((row - product.row(a).transpose()).norm() < 1e-14);
        }
    }

    #[test]
    fn nearest_rotation_is_proper_and_fixes_rotations() {
        let r = so3_exp(&Vector3::new(1.0, 2.0, -0.5)).to_rotation_matrix().into_inner();
        assert!((nearest_rotation(&r).unwrap() - r).norm() < 1e-12);
        assert!((nearest_rotation(&(r * 3.0)).unwrap() - r).norm() < 1e-12);
        // A reflection is mapped to a proper rotation.
        let reflected = r * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let p = nearest_rotation(&reflected).unwrap();
        assert!((p.determinant() - 1.0).abs() < 1e-12);
        assert!((p.transpose() * p - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn isotropic_rotation_weight() {
        // Omega_RR = w I: tr(Omega^-1) = 3 / w, kappa = w / 2.
        assert!((rotation_weight(&(Matrix3::identity() * 8.0)) - 4.0).abs() < 1e-12);
    }
}
