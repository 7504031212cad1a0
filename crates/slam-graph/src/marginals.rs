//! Marginal covariances of the variables at a linearization point.
//!
//! With the Gauss-Newton information `H = J^T J` (whitened, robust-weighted, gauge
//! variables removed), the marginal covariance of a variable is its diagonal block of
//! `H^-1` (Kaess & Dellaert, *Covariance recovery from a square root information matrix
//! for data association*, RAS 57(12), 2009). It is recovered here without forming
//! `H^-1`: the sparse Cholesky factor of `H` is computed once and solved against the unit
//! columns of each variable, in batches, keeping only each variable's own block. Memory
//! stays `O(n * batch)`; time is `O(n * nnz(L))` for every variable.
//!
//! [`MarginalSolver`] keeps the factor and solves only the variables it is asked for, as
//! GTSAM's `Marginals::marginalCovariance` does: the covariance of the latest pose of a
//! long trajectory costs one factorization and one solve of its few columns.
//! [`marginals`] asks it for every variable.

use std::collections::BTreeMap;

use faer::Par;
use nalgebra::{DMatrix, Matrix2, Matrix3};

use crate::error::{GraphError, Result};
use crate::graph::Graph;
use crate::key::{Key, PointKey, PoseKey};
use crate::problem::Problem;
use crate::sparse::{NormalEquations, SOLVE_BATCH};
use crate::values::Values;

/// Marginal covariance blocks of every free variable. Fixed variables (including the
/// anchored first pose when the graph has no prior or `FIX`) have none.
#[derive(Debug, Clone, PartialEq)]
pub struct Marginals {
    /// Each variable's covariance in its tangent space ([`crate::Variable::retract`]).
    tangent: BTreeMap<Key, DMatrix<f64>>,
    /// SE(2) pose covariances (fixed-size copies of their tangent blocks).
    poses: BTreeMap<PoseKey, Matrix3<f64>>,
}

impl Marginals {
    /// The covariance of any free variable in its tangent space (for a pose, of the
    /// body-frame step `delta` the optimizer retracts with, translation first; to first
    /// order that of `x * Exp(delta)`, see [`crate::variable`]).
    pub fn covariance(&self, key: Key) -> Option<&DMatrix<f64>> {
        self.tangent.get(&key)
    }

    /// Every free variable's tangent covariance, in key order.
    pub fn iter(&self) -> impl Iterator<Item = (Key, &DMatrix<f64>)> {
        self.tangent.iter().map(|(k, m)| (*k, m))
    }

    /// The 3x3 covariance of an SE(2) pose in `(x, y, theta)` (its tangent coordinates,
    /// see [`crate::variable`]), if it is a free variable.
    pub fn pose_covariance(&self, key: PoseKey) -> Option<Matrix3<f64>> {
        self.poses.get(&key).copied()
    }

    /// The 2x2 covariance of a landmark, if it is a free variable.
    pub fn point_covariance(&self, key: PointKey) -> Option<Matrix2<f64>> {
        self.tangent
            .get(&Key::Point(key))
            .map(|m| Matrix2::from_fn(|i, j| m[(i, j)]))
    }

    /// All SE(2) pose covariances in key order, `(x, y, theta)` coordinates.
    pub fn poses(&self) -> impl Iterator<Item = (PoseKey, &Matrix3<f64>)> {
        self.poses.iter().map(|(k, m)| (*k, m))
    }

    /// All 2-D landmark covariances in key order.
    pub fn points(&self) -> impl Iterator<Item = (PointKey, Matrix2<f64>)> + '_ {
        self.tangent.iter().filter_map(|(k, m)| match k {
            Key::Point(p) => Some((*p, Matrix2::from_fn(|i, j| m[(i, j)]))),
            _ => None,
        })
    }
}

/// The factored Gauss-Newton information of a graph at a linearization point, from which
/// the marginal covariance of any free variable is solved when it is asked for.
pub struct MarginalSolver {
    eq: NormalEquations,
    /// Scalar offset and tangent dimension of every free variable.
    free: BTreeMap<Key, (usize, usize)>,
    /// Right-hand sides of one batch of solves, `n x SOLVE_BATCH` column-major.
    rhs: Vec<f64>,
}

impl std::fmt::Debug for MarginalSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MarginalSolver")
            .field("dim", &self.eq.dim())
            .field("free_variables", &self.free.len())
            .finish()
    }
}

impl MarginalSolver {
    /// Linearize `graph` at `values` (normally an optimizer's result) and factor its
    /// information once. A singular information matrix is an [`GraphError::Indeterminate`]
    /// error naming the variable.
    pub fn new(graph: &Graph, values: &Values) -> Result<Self> {
        let mut problem = Problem::new(graph, values, Par::Seq)?;
        problem.linearize()?;
        let n = problem.eq.dim();
        let ones = vec![1.0; n];
        problem
            .eq
            .factorize(0.0, &ones)
            .map_err(|e| GraphError::Indeterminate {
                key: problem.key_of_free(e.variable),
                reason: "the information matrix is not positive definite in its block".into(),
            })?;
        let free = problem
            .keys
            .iter()
            .zip(&problem.free)
            .filter_map(|(k, f)| f.map(|v| (*k, (problem.eq.offset(v), k.dim()))))
            .collect();
        Ok(Self {
            eq: problem.eq,
            free,
            rhs: Vec::new(),
        })
    }

    /// Whether `key` is a free variable (fixed ones, including the anchored first pose of
    /// a graph without a prior or `FIX`, have no marginal).
    pub fn is_free(&self, key: Key) -> bool {
        self.free.contains_key(&key)
    }

    /// The covariance of free variable `key` in its tangent space (see
    /// [`Marginals::covariance`]); `None` when it is fixed or not in the graph.
    pub fn covariance(&mut self, key: Key) -> Option<DMatrix<f64>> {
        self.covariances(&[key]).pop().flatten()
    }

    /// The covariances of `keys`, in their order (`None` for a key that is not free),
    /// solved in batches of whole variables.
    pub fn covariances(&mut self, keys: &[Key]) -> Vec<Option<DMatrix<f64>>> {
        let wanted: Vec<(usize, usize)> = keys.iter().filter_map(|k| self.free.get(k).copied()).collect();
        let mut solved = self.solve(&wanted).into_iter();
        keys.iter()
            .map(|k| self.free.contains_key(k).then(|| solved.next()).flatten())
            .collect()
    }

    /// Every free variable's covariance, in key order.
    pub fn all(mut self) -> Marginals {
        let mut free: Vec<(Key, (usize, usize))> = self.free.iter().map(|(k, v)| (*k, *v)).collect();
        // Scalar-offset order, so that a batch's columns are neighbours in the factor.
        free.sort_unstable_by_key(|(_, (o, _))| *o);
        let blocks: Vec<(usize, usize)> = free.iter().map(|(_, b)| *b).collect();
        let mut out = Marginals {
            tangent: BTreeMap::new(),
            poses: BTreeMap::new(),
        };
        for ((key, _), m) in free.into_iter().zip(self.solve(&blocks)) {
            if let Key::Pose(k) = key {
                out.poses.insert(k, Matrix3::from_fn(|i, j| m[(i, j)]));
            }
            out.tangent.insert(key, m);
        }
        out
    }

    /// The diagonal blocks of `H^-1` at `(offset, dimension)` `blocks`, in their order:
    /// the factor solved against their unit columns, as many variables at a time as fit in
    /// [`SOLVE_BATCH`] columns, each block symmetrized.
    fn solve(&mut self, blocks: &[(usize, usize)]) -> Vec<DMatrix<f64>> {
        let n = self.eq.dim();
        self.rhs
            .resize(n * SOLVE_BATCH.max(blocks.iter().map(|b| b.1).max().unwrap_or(0)), 0.0);
        let mut out = Vec::with_capacity(blocks.len());
        let mut start = 0;
        while start < blocks.len() {
            // Take whole variables until the batch is full (at least one).
            let mut end = start;
            let mut cols = 0;
            while end < blocks.len() && (end == start || cols + blocks[end].1 <= SOLVE_BATCH) {
                cols += blocks[end].1;
                end += 1;
            }
            let block = &mut self.rhs[..n * cols];
            block.fill(0.0);
            let mut c = 0;
            for &(o, d) in &blocks[start..end] {
                for k in 0..d {
                    block[(c + k) * n + o + k] = 1.0;
                }
                c += d;
            }
            self.eq.solve_in_place(block);
            let mut c = 0;
            for &(o, d) in &blocks[start..end] {
                let entry = |i: usize, j: usize| block[(c + j) * n + o + i];
                out.push(DMatrix::from_fn(d, d, |i, j| 0.5 * (entry(i, j) + entry(j, i))));
                c += d;
            }
            start = end;
        }
        out
    }
}

/// The marginal covariance of every free variable of `graph` linearized at `values`
/// (normally an optimizer's result): [`MarginalSolver::all`]. A singular information matrix
/// is an [`GraphError::Indeterminate`] error naming the variable.
pub fn marginals(graph: &Graph, values: &Values) -> Result<Marginals> {
    Ok(MarginalSolver::new(graph, values)?.all())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factor::Factor;
    use crate::key::{Key, PoseKey};
    use crate::noise::Information;
    use slam_core::Pose2;

    /// A chain of `n` poses with a prior on the first and one loop closure.
    fn chain(n: u64) -> (Graph, Values) {
        let mut g = Graph::new();
        let mut v = Values::new();
        let info = Information::isotropic(3, 0.1, "odo").unwrap();
        g.add_factor(Factor::pose_prior(PoseKey(0), Pose2::new(0.0, 0.0, 0.0), info.clone()).unwrap());
        for i in 0..n {
            v.insert(PoseKey(i), Pose2::new(i as f64, 0.1 * i as f64, 0.05 * i as f64));
            if i > 0 {
                let odometry = Factor::between(PoseKey(i - 1), PoseKey(i), Pose2::new(1.0, 0.0, 0.1), info.clone());
                g.add_factor(odometry.unwrap());
            }
        }
        let closure = Factor::between(PoseKey(0), PoseKey(n - 1), Pose2::new(0.5, 3.0, 1.0), info);
        g.add_factor(closure.unwrap());
        (g, v)
    }

    #[test]
    fn a_variable_asked_for_alone_has_the_covariance_of_the_batch_of_all() {
        // 40 poses of 3 columns: the batch of all spans three solves of 48 columns.
        let (g, v) = chain(40);
        let all = marginals(&g, &v).unwrap();
        let mut solver = MarginalSolver::new(&g, &v).unwrap();
        for (key, m) in all.iter() {
            let alone = solver.covariance(key).unwrap();
            assert!((&alone - m).norm() <= 1e-12 * m.norm(), "{key}: {alone} vs {m}");
        }
        let keys = [Key::Pose(PoseKey(39)), Key::Pose(PoseKey(7)), Key::Pose(PoseKey(99))];
        let some = solver.covariances(&keys);
        assert_eq!(some.len(), 3);
        assert!(some[2].is_none() && !solver.is_free(keys[2]));
        for (k, m) in keys.iter().zip(&some).take(2) {
            let m = m.as_ref().unwrap();
            let reference = all.covariance(*k).unwrap();
            assert!((m - reference).norm() <= 1e-12 * reference.norm(), "{k}");
        }
    }
}
