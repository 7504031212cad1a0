//! Marginal covariances from the Bayes tree.
//!
//! A clique's conditional `R delta_a + S delta_b = d` (frontals `a`, separator `b`) gives, with `K = R^-1 S`,
//! `Sigma_aa = R^-1 R^-T + K Sigma_bb K^T` and `Sigma_ax = -K Sigma_bx` for any variables
//! `x` above it (Kaess & Dellaert, *Covariance recovery from a square root information
//! matrix for data association*, RAS 57(12), 2009, applied to the tree: the separator `b`
//! of a clique lies on its path to the root). The marginal of one variable is computed
//! from the root down that path, keeping the joint covariance only of the variables that
//! some separator further down still needs, so the work is bounded by the separators'
//! sizes, not by the depth of the tree.

use std::collections::HashSet;

use nalgebra::DMatrix;

use super::IncrementalSmoother;
use crate::error::{GraphError, Result};

/// The marginal covariance of variable `v` of `smoother`.
pub(super) fn marginal(smoother: &IncrementalSmoother, v: usize) -> Result<DMatrix<f64>> {
    let clique = |c: usize| {
        smoother
            .cliques
            .get(c)
            .and_then(Option::as_ref)
            .ok_or_else(|| GraphError::Indeterminate {
                key: smoother.keys[v],
                reason: "it has not been eliminated".into(),
            })
    };
    // The path from v's clique up to the root.
    let mut path = vec![smoother.clique_of[v]];
    while let Some(p) = clique(*path.last().unwrap_or(&0))?.parent {
        path.push(p);
    }
    // needed[i]: the variables the cliques below path[i] (and v) still use.
    let mut needed: Vec<HashSet<usize>> = Vec::with_capacity(path.len());
    let mut acc: HashSet<usize> = HashSet::from([v]);
    for &c in &path {
        needed.push(acc.clone());
        acc.extend(clique(c)?.separator.iter().copied());
    }
    // The joint covariance of `known` (blocks in that order).
    let mut known: Vec<usize> = Vec::new();
    let mut sigma = DMatrix::<f64>::zeros(0, 0);
    for (i, &c) in path.iter().enumerate().rev() {
        let q = clique(c)?;
        let offsets = block_offsets(smoother, &known);
        let rows: Vec<usize> = q
            .separator
            .iter()
            .flat_map(|u| {
                let k = known.iter().position(|x| x == u).unwrap_or(0);
                offsets[k]..offsets[k + 1]
            })
            .collect();
        let not_positive = || GraphError::NotPositiveDefinite {
            what: format!("conditional of {}", smoother.keys[q.frontals[0]]),
            detail: "its R is singular".into(),
        };
        let r_inv = q.conditional.r.clone().try_inverse().ok_or_else(not_positive)?;
        let k = &r_inv * &q.conditional.s;
        let sigma_bx = sigma.select_rows(rows.iter());
        let sigma_ax = -(&k * &sigma_bx);
        let sigma_ab = sigma_ax.select_columns(rows.iter());
        let sigma_aa = &r_inv * r_inv.transpose() - &sigma_ab * k.transpose();
        let (n, d) = (sigma.nrows(), sigma_aa.nrows());
        let mut grown = DMatrix::zeros(n + d, n + d);
        grown.view_mut((0, 0), (n, n)).copy_from(&sigma);
        grown.view_mut((n, 0), (d, n)).copy_from(&sigma_ax);
        grown.view_mut((0, n), (n, d)).copy_from(&sigma_ax.transpose());
        grown.view_mut((n, n), (d, d)).copy_from(&sigma_aa);
        known.extend_from_slice(&q.frontals);
        // Keep what the cliques below still need.
        let offsets = block_offsets(smoother, &known);
        let keep: Vec<usize> = (0..known.len()).filter(|&j| needed[i].contains(&known[j])).collect();
        let scalars: Vec<usize> = keep.iter().flat_map(|&j| offsets[j]..offsets[j + 1]).collect();
        sigma = grown.select_rows(scalars.iter()).select_columns(scalars.iter());
        known = keep.iter().map(|&j| known[j]).collect();
    }
    Ok((&sigma + sigma.transpose()) * 0.5)
}

fn block_offsets(smoother: &IncrementalSmoother, vars: &[usize]) -> Vec<usize> {
    super::hessian::offsets_of(&vars.iter().map(|&u| smoother.dims[u]).collect::<Vec<_>>())
}
