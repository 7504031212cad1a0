//! Gaussian factors in information (Hessian) form and the elimination of one variable.
//!
//! A linearized factor `|r + J delta|^2` over variables `x_1..x_k` is kept as the quadratic
//! `delta^T H delta + 2 g^T delta + c` with `H = J^T J`, `g = J^T r` (Hessian factors of
//! GTSAM, `HessianFactor`). Eliminating a variable `a` from the sum of the factors that
//! involve it, with the other variables `b` (its separator), is one dense partial Cholesky
//! (Dellaert & Kaess, *Factor graphs for robot perception*, 2017, section 3.4): with
//! `H_aa = L L^T`,
//!
//! - the conditional `R delta_a + S delta_b = d`, `R = L^T`, `S = L^-1 H_ab`, `d = -L^-1 g_a`,
//!   is the minimiser over `delta_a` for given `delta_b`;
//! - the marginal on `b` is `H_bb - S^T S`, `g_b + S^T d` (the Schur complement), the
//!   factor passed up the elimination tree.

use nalgebra::{DMatrix, DVector};

use crate::factor::{Factor, Vars};
use crate::key::Var;
use crate::problem::Problem;

/// A Gaussian factor `delta^T H delta + 2 g^T delta` over some variables (dense, symmetric).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct HessianFactor {
    /// Variable indices of the smoother.
    pub(crate) vars: Vec<usize>,
    /// Scalar offset of each variable's block in `h` and `g` (one more entry: the size).
    pub(crate) offsets: Vec<usize>,
    pub(crate) h: DMatrix<f64>,
    pub(crate) g: DVector<f64>,
}

impl HessianFactor {
    /// The factor `f` linearized at `state` (whitened, robust-weighted by IRLS), over the
    /// smoother's variables `slots` (of tangent dimensions `dims`); `None` when its error
    /// function fails or is not finite there.
    pub(crate) fn linearize(f: &Factor, state: &[Var], slots: &[usize], dims: &[usize]) -> Option<Self> {
        let m = f.dim();
        let total: usize = dims.iter().sum();
        let mut out = vec![0.0; m * (1 + total)];
        let cost = Problem::linearize_one(f, &Vars::new(state, slots), dims, &mut out);
        if !cost.is_finite() || out.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let r = DVector::from_column_slice(&out[..m]);
        let j = DMatrix::from_column_slice(m, total, &out[m..]);
        Some(Self {
            vars: slots.to_vec(),
            offsets: offsets_of(dims),
            h: j.tr_mul(&j),
            g: j.tr_mul(&r),
        })
    }
}

/// `[0, d_0, d_0 + d_1, ...]`.
pub(crate) fn offsets_of(dims: &[usize]) -> Vec<usize> {
    let mut offsets = Vec::with_capacity(dims.len() + 1);
    let mut n = 0;
    offsets.push(0);
    for d in dims {
        n += d;
        offsets.push(n);
    }
    offsets
}

/// The conditional density of one variable given its separator, `R delta_a + S delta_b = d`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Conditional {
    /// Upper triangular, `dim_a x dim_a`.
    pub(crate) r: DMatrix<f64>,
    /// `dim_a x sum(dim_b)`, the separator's blocks in separator order.
    pub(crate) s: DMatrix<f64>,
    pub(crate) d: DVector<f64>,
}

impl Conditional {
    /// `delta_a = R^-1 (d - S delta_b)`, with `delta_b` the separator's steps concatenated.
    pub(crate) fn solve(&self, separator_delta: &DVector<f64>) -> DVector<f64> {
        let rhs = if self.s.ncols() == 0 {
            self.d.clone()
        } else {
            &self.d - &self.s * separator_delta
        };
        self.r.solve_upper_triangular(&rhs).unwrap_or(rhs)
    }
}

/// Why elimination stopped: the variable's block was not positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SingularPivot;

/// Eliminate variable `frontal` (dimension `dim`) from the sum of `factors` (each involving
/// it). `separator` lists the other variables involved, in the order the marginal and the
/// conditional use, with their dimensions. Returns the conditional and the marginal on the
/// separator.
pub(crate) fn eliminate(
    frontal: usize,
    dim: usize,
    separator: &[(usize, usize)],
    factors: &[&HessianFactor],
) -> Result<(Conditional, HessianFactor), SingularPivot> {
    // Scalar offset of every involved variable in the joint system: frontal first.
    let mut dims = Vec::with_capacity(separator.len() + 1);
    dims.push(dim);
    dims.extend(separator.iter().map(|&(_, d)| d));
    let offsets = offsets_of(&dims);
    let n = offsets[dims.len()];
    let place = |v: usize| -> usize {
        if v == frontal {
            0
        } else {
            separator
                .iter()
                .position(|&(s, _)| s == v)
                .map_or(0, |i| offsets[i + 1])
        }
    };
    let mut h = DMatrix::zeros(n, n);
    let mut g = DVector::zeros(n);
    for f in factors {
        let at: Vec<usize> = f.vars.iter().map(|&v| place(v)).collect();
        for (i, &ri) in at.iter().enumerate() {
            let (fi, di) = (f.offsets[i], f.offsets[i + 1] - f.offsets[i]);
            let mut gi = g.rows_mut(ri, di);
            gi += f.g.rows(fi, di);
            for (j, &cj) in at.iter().enumerate() {
                let (fj, dj) = (f.offsets[j], f.offsets[j + 1] - f.offsets[j]);
                let mut block = h.view_mut((ri, cj), (di, dj));
                block += f.h.view((fi, fj), (di, dj));
            }
        }
    }
    let nb = n - dim;
    let l = h
        .view((0, 0), (dim, dim))
        .clone_owned()
        .cholesky()
        .ok_or(SingularPivot)?
        .unpack();
    let h_ab = h.view((0, dim), (dim, nb)).clone_owned();
    let s = l.solve_lower_triangular(&h_ab).ok_or(SingularPivot)?;
    let d = -l
        .solve_lower_triangular(&g.rows(0, dim).clone_owned())
        .ok_or(SingularPivot)?;
    let marginal_h = h.view((dim, dim), (nb, nb)) - s.tr_mul(&s);
    let marginal_g = g.rows(dim, nb) + s.tr_mul(&d);
    let marginal = HessianFactor {
        vars: separator.iter().map(|&(v, _)| v).collect(),
        offsets: offsets[1..].iter().map(|o| o - dim).collect(),
        h: marginal_h,
        g: marginal_g,
    };
    Ok((Conditional { r: l.transpose(), s, d }, marginal))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut x = seed as f64 + 0.5;
        let a = DMatrix::from_fn(n + 2, n, |_, _| {
            x = (x * 7.31 + 0.17).fract();
            x - 0.5
        });
        a.tr_mul(&a) + DMatrix::identity(n, n) * 0.1
    }

    #[test]
    fn eliminating_one_variable_solves_the_joint_system() {
        // Joint system over variables 0 (dim 3), 1 (dim 2), 2 (dim 3) from one factor.
        let h = random_spd(8, 3);
        let g = DVector::from_fn(8, |i, _| (i as f64 * 0.37).sin());
        let factor = HessianFactor {
            vars: vec![1, 0, 2],
            offsets: vec![0, 2, 5, 8],
            h: h.clone(),
            g: g.clone(),
        };
        let (conditional, marginal) = eliminate(0, 3, &[(1, 2), (2, 3)], &[&factor]).unwrap();
        // The full solution of H x = -g, with x ordered (x1, x0, x2).
        let x = h.clone().cholesky().unwrap().solve(&(-&g));
        let (x1, x0, x2) = (x.rows(0, 2), x.rows(2, 3), x.rows(5, 3));
        // The marginal on (x1, x2) has the same minimiser.
        let xm = marginal.h.clone().cholesky().unwrap().solve(&(-&marginal.g));
        assert!((xm.rows(0, 2) - x1).norm() < 1e-10);
        assert!((xm.rows(2, 3) - x2).norm() < 1e-10);
        // Back-substitution recovers x0.
        let sep = DVector::from_iterator(5, x1.iter().chain(x2.iter()).copied());
        assert!((conditional.solve(&sep) - x0).norm() < 1e-10);
        assert_eq!(conditional.r.clone(), conditional.r.upper_triangle());
    }

    #[test]
    fn a_singular_pivot_is_reported() {
        let factor = HessianFactor {
            vars: vec![0],
            offsets: vec![0, 2],
            h: DMatrix::zeros(2, 2),
            g: DVector::zeros(2),
        };
        assert_eq!(eliminate(0, 2, &[], &[&factor]), Err(SingularPivot));
    }
}
