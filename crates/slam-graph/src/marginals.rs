//! Marginal covariances of the variables at a linearization point.
//!
//! With the Gauss-Newton information `H = J^T J` (whitened, robust-weighted, gauge
//! variables removed), the marginal covariance of a variable is its diagonal block of
//! `H^-1` (Kaess & Dellaert, *Covariance recovery from a square root information matrix
//! for data association*, RAS 57(12), 2009). It is recovered here without forming
//! `H^-1`: the sparse Cholesky factor of `H` is computed once and solved against the unit
//! columns of each variable, in batches, keeping only each variable's own block. Memory
//! stays `O(n * batch)`; time is `O(n * nnz(L))`.

use std::collections::BTreeMap;

use faer::Par;
use nalgebra::{DMatrix, Matrix2, Matrix3};

use crate::error::{GraphError, Result};
use crate::graph::Graph;
use crate::key::{Key, PointKey, PoseKey};
use crate::problem::Problem;
use crate::sparse::SOLVE_BATCH;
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

/// The marginal covariance of every free variable of `graph` linearized at `values`
/// (normally an optimizer's result). A singular information matrix is an
/// [`GraphError::Indeterminate`] error naming the variable.
pub fn marginals(graph: &Graph, values: &Values) -> Result<Marginals> {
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
    // Free variables in scalar-offset order with their keys.
    let mut free: Vec<(usize, usize, Key)> = problem
        .keys
        .iter()
        .zip(&problem.free)
        .filter_map(|(k, f)| f.map(|v| (problem.eq.offset(v), k.dim(), *k)))
        .collect();
    free.sort_unstable_by_key(|(o, _, _)| *o);

    let mut out = Marginals {
        tangent: BTreeMap::new(),
        poses: BTreeMap::new(),
    };
    let mut rhs = vec![0.0; n * SOLVE_BATCH];
    let mut start = 0;
    while start < free.len() {
        // Take whole variables until the batch is full.
        let mut end = start;
        let mut cols = 0;
        while end < free.len() && cols + free[end].1 <= SOLVE_BATCH {
            cols += free[end].1;
            end += 1;
        }
        let block = &mut rhs[..n * cols];
        block.fill(0.0);
        let mut c = 0;
        for &(o, d, _) in &free[start..end] {
            for k in 0..d {
                block[(c + k) * n + o + k] = 1.0;
            }
            c += d;
        }
        problem.eq.solve_in_place(block);
        let mut c = 0;
        for &(o, d, key) in &free[start..end] {
            let entry = |i: usize, j: usize| block[(c + j) * n + o + i];
            let m = DMatrix::from_fn(d, d, |i, j| 0.5 * (entry(i, j) + entry(j, i)));
            if let Key::Pose(k) = key {
                out.poses.insert(k, Matrix3::from_fn(|i, j| m[(i, j)]));
            }
            out.tangent.insert(key, m);
            c += d;
        }
        start = end;
    }
    Ok(out)
}
