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

/// A Gaussian factor `delta^T H delta + 2 g^T delta` over some variables (dense; only the
/// block upper triangle of `H`, its diagonal blocks whole, is read, and for a marginal only
/// that part is valid).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct HessianFactor {
    /// Variable indices of the smoother.
    pub(crate) vars: Vec<usize>,
    /// Scalar offset of each variable's block in `h` and `g` (one more entry: its end).
    /// The blocks need not start at 0: a marginal keeps the matrix it was computed in.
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

/// The conditional density of a clique's frontal variables given its separator,
/// `R delta_a + S delta_b = d`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Conditional {
    /// Upper triangular, `dim_a x dim_a`.
    pub(crate) r: DMatrix<f64>,
    /// `dim_a x sum(dim_b)`, the separator's blocks in separator order.
    pub(crate) s: DMatrix<f64>,
    pub(crate) d: DVector<f64>,
}

impl Conditional {
    /// `delta_a = R^-1 (d - S delta_b)` into `out` (`dim_a` entries), with `delta_b` the
    /// separator's steps concatenated.
    pub(crate) fn solve_into(&self, separator_delta: &[f64], out: &mut [f64]) {
        let dim = self.d.len();
        out.copy_from_slice(self.d.as_slice());
        let s = self.s.as_slice();
        for (j, x) in separator_delta.iter().enumerate() {
            for (o, v) in out.iter_mut().zip(&s[j * dim..(j + 1) * dim]) {
                *o -= v * x;
            }
        }
        for k in (0..dim).rev() {
            let above: f64 = (k + 1..dim).zip(&out[k + 1..]).map(|(m, x)| self.r[(k, m)] * x).sum();
            out[k] = (out[k] - above) / self.r[(k, k)];
        }
    }
}

/// Frontal dimension above which a clique is factored by faer's blocked dense kernels.
const DENSE_MIN_FRONTAL: usize = 12;

/// Why elimination stopped: the frontal block was not positive definite at this scalar
/// column (counted from the first frontal's first).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SingularPivot(pub(crate) usize);

/// The lower Cholesky factor of the symmetric matrix whose upper triangle is the leading
/// `dim x dim` block of `h` (column-major, `n` rows), or the first column whose pivot is not
/// positive (Golub & Van Loan, *Matrix Computations*, Algorithm 4.2.1, by columns).
fn cholesky_lower(h: &[f64], n: usize, dim: usize) -> Result<DMatrix<f64>, SingularPivot> {
    let mut l = DMatrix::<f64>::zeros(dim, dim);
    let ls = l.as_mut_slice();
    for j in 0..dim {
        let (done, rest) = ls.split_at_mut(j * dim);
        // Column j from row j down: H[i, j] from the upper triangle (H[j, i]), minus the
        // contributions of the columns before it (left-looking, contiguous columns).
        let column = &mut rest[j..dim];
        for (c, i) in column.iter_mut().zip(j..dim) {
            *c = h[i * n + j];
        }
        for k in 0..j {
            let earlier = &done[k * dim + j..(k + 1) * dim];
            let ljk = earlier[0];
            if ljk != 0.0 {
                for (c, x) in column.iter_mut().zip(earlier) {
                    *c -= ljk * x;
                }
            }
        }
        let pivot = column[0];
        if !pivot.is_finite() || pivot <= 0.0 {
            return Err(SingularPivot(j));
        }
        let root = pivot.sqrt();
        column[0] = root;
        for c in &mut column[1..] {
            *c /= root;
        }
    }
    Ok(l)
}

/// The partial Cholesky factorization of a big clique with faer's dense kernels (blocked
/// Cholesky, triangular solve, matrix product) on the joint matrix `h` (upper triangle
/// valid) in place: `R` (upper), `S`, `d`, and the Schur complement left in the trailing
/// block of `h` and `g`.
#[allow(clippy::type_complexity)]
fn partial_cholesky_dense(
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
    dim: usize,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DVector<f64>), SingularPivot> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor::{
        LltError, LltRegularization, cholesky_in_place, cholesky_in_place_scratch,
    };
    use faer::linalg::matmul::matmul;
    use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
    use faer::reborrow::{Reborrow, ReborrowMut};
    use faer::{Accum, MatMut, Par};

    let n = h.nrows();
    let nb = n - dim;
    let full = MatMut::from_column_major_slice_mut(h.as_mut_slice(), n, n);
    let (left, right) = full.split_at_col_mut(dim);
    // The leading block's upper triangle is the lower triangle of its transpose; factored
    // there, it holds L, so the block's upper triangle holds R = L^T.
    let mut l = left.subrows_mut(0, dim).transpose_mut();
    let mut memory = MemBuffer::new(cholesky_in_place_scratch::<f64>(dim, Par::Seq, Default::default()));
    cholesky_in_place(
        l.rb_mut(),
        LltRegularization::default(),
        Par::Seq,
        MemStack::new(&mut memory),
        Default::default(),
    )
    .map_err(|LltError::NonPositivePivot { index }| SingularPivot(index.min(dim - 1)))?;
    let (mut s, mut trailing) = right.split_at_row_mut(dim);
    solve_lower_triangular_in_place(l.rb(), s.rb_mut(), Par::Seq);
    matmul(
        trailing.rb_mut(),
        Accum::Add,
        s.rb().transpose(),
        s.rb(),
        -1.0,
        Par::Seq,
    );
    let mut d = DVector::from_fn(dim, |i, _| -g[i]);
    {
        let dv = MatMut::from_column_major_slice_mut(d.as_mut_slice(), dim, 1);
        solve_lower_triangular_in_place(l.rb(), dv, Par::Seq);
    }
    for j in 0..nb {
        let column = s.rb().col(j);
        g[dim + j] += (0..dim).map(|k| column[k] * d[k]).sum::<f64>();
    }
    let s_out = DMatrix::from_fn(dim, nb, |i, j| s[(i, j)]);
    let r = DMatrix::from_fn(dim, dim, |i, j| if i <= j { l[(j, i)] } else { 0.0 });
    Ok((r, s_out, d))
}

/// Eliminate the `frontals` (variable, dimension; one clique, eliminated together) from
/// the sum of `factors` (each involving one of them). `separator` lists the other
/// variables involved, in the order the marginal and the conditional use, with their
/// dimensions. Returns the conditional of the frontals and the marginal on the separator.
pub(crate) fn eliminate(
    frontals: &[(usize, usize)],
    separator: &[(usize, usize)],
    factors: &[&HessianFactor],
) -> Result<(Conditional, HessianFactor), SingularPivot> {
    // Scalar offset of every involved variable in the joint system: frontals first.
    let dims: Vec<usize> = frontals.iter().chain(separator).map(|&(_, d)| d).collect();
    let offsets = offsets_of(&dims);
    let n = offsets[dims.len()];
    let dim = offsets[frontals.len()];
    let slot: std::collections::HashMap<usize, usize> = frontals
        .iter()
        .chain(separator)
        .enumerate()
        .map(|(i, &(v, _))| (v, offsets[i]))
        .collect();
    let place = |v: usize| -> usize { slot.get(&v).copied().unwrap_or(0) };
    let mut h = DMatrix::<f64>::zeros(n, n);
    let mut g = DVector::<f64>::zeros(n);
    for f in factors {
        let at: Vec<usize> = f.vars.iter().map(|&v| place(v)).collect();
        let (f_rows, fs) = (f.h.nrows(), f.h.as_slice());
        let dst = h.as_mut_slice();
        for (i, &ri) in at.iter().enumerate() {
            let (fi, di) = (f.offsets[i], f.offsets[i + 1] - f.offsets[i]);
            for k in 0..di {
                g[ri + k] += f.g[fi + k];
            }
            // Block (i, j) of the factor's upper triangle, into the joint upper triangle
            // (transposed when the joint order of the two variables is the other way).
            for (j, &cj) in at.iter().enumerate().skip(i) {
                let (fj, dj) = (f.offsets[j], f.offsets[j + 1] - f.offsets[j]);
                for c in 0..dj {
                    let from = (fj + c) * f_rows + fi;
                    let column = &fs[from..from + di];
                    if ri <= cj {
                        let to = (cj + c) * n + ri;
                        for (a, b) in dst[to..to + di].iter_mut().zip(column) {
                            *a += *b;
                        }
                    } else {
                        for (r, b) in column.iter().enumerate() {
                            dst[(ri + r) * n + cj + c] += *b;
                        }
                    }
                }
            }
        }
    }
    let nb = n - dim;
    let first = frontals.len();
    let (r, s, d) = if dim > DENSE_MIN_FRONTAL {
        partial_cholesky_dense(&mut h, &mut g, dim)?
    } else {
        let l = cholesky_lower(h.as_slice(), n, dim)?;
        // S = L^-1 H_ab, d = -L^-1 g_a.
        let mut s = DMatrix::from_fn(dim, nb, |i, j| h[(i, dim + j)]);
        let mut d = DVector::from_fn(dim, |i, _| -g[i]);
        if !l.solve_lower_triangular_mut(&mut s) || !l.solve_lower_triangular_mut(&mut d) {
            return Err(SingularPivot(0));
        }
        // The marginal keeps the joint matrix: its blocks are the trailing ones, updated in
        // place (no copy): H_bb -= S^T S, g_b += S^T d. A rank-`dim` update, `dim` far
        // smaller than the separator: on the block upper triangle only (each column down to
        // the end of its variable's diagonal block), as `dim` axpys per column.
        let st = s.transpose();
        g.rows_mut(dim, nb).gemv(1.0, &st, &d, 1.0);
        let (sts, hs) = (st.as_slice(), h.as_mut_slice());
        for b in first..first + separator.len() {
            let end = offsets[b + 1] - dim;
            for j in offsets[b] - dim..end {
                let column = (dim + j) * n + dim;
                let out = &mut hs[column..column + end];
                for k in 0..dim {
                    let c = sts[k * nb + j];
                    for (o, x) in out.iter_mut().zip(&sts[k * nb..k * nb + end]) {
                        *o -= c * x;
                    }
                }
            }
        }
        (l.transpose(), s, d)
    };
    let marginal = HessianFactor {
        vars: separator.iter().map(|&(v, _)| v).collect(),
        offsets: offsets[first..].to_vec(),
        h,
        g,
    };
    Ok((Conditional { r, s, d }, marginal))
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
        let (conditional, marginal) = eliminate(&[(0, 3)], &[(1, 2), (2, 3)], &[&factor]).unwrap();
        // The full solution of H x = -g, with x ordered (x1, x0, x2).
        let x = h.clone().cholesky().unwrap().solve(&(-&g));
        let (x1, x0, x2) = (x.rows(0, 2), x.rows(2, 3), x.rows(5, 3));
        // The marginal on (x1, x2) has the same minimiser.
        // Only the upper triangle of the marginal is kept.
        let hm = DMatrix::from_fn(5, 5, |i, j| marginal.h[(3 + i.min(j), 3 + i.max(j))]);
        let xm = hm.cholesky().unwrap().solve(&(-marginal.g.rows(3, 5)));
        assert!((xm.rows(0, 2) - x1).norm() < 1e-10);
        assert!((xm.rows(2, 3) - x2).norm() < 1e-10);
        // Back-substitution recovers x0.
        let sep: Vec<f64> = x1.iter().chain(x2.iter()).copied().collect();
        let mut step = [0.0; 3];
        conditional.solve_into(&sep, &mut step);
        assert!((DVector::from_row_slice(&step) - x0).norm() < 1e-10);
        assert_eq!(conditional.r.clone(), conditional.r.upper_triangle());
    }

    /// Eliminating frontals of total dimension `frontal` from a random system over
    /// variables of dimension 3 leaves the same solution as the joint solve.
    fn check_clique(frontal_vars: usize, separator_vars: usize, seed: u64) {
        let n = 3 * (frontal_vars + separator_vars);
        let h = random_spd(n, seed);
        let g = DVector::from_fn(n, |i, _| (i as f64 * 0.37 + seed as f64).sin());
        let vars: Vec<usize> = (0..frontal_vars + separator_vars).collect();
        let factor = HessianFactor {
            offsets: (0..=vars.len()).map(|i| 3 * i).collect(),
            vars: vars.clone(),
            h: h.clone(),
            g: g.clone(),
        };
        let frontals: Vec<(usize, usize)> = vars[..frontal_vars].iter().map(|&v| (v, 3)).collect();
        let separator: Vec<(usize, usize)> = vars[frontal_vars..].iter().map(|&v| (v, 3)).collect();
        let (conditional, marginal) = eliminate(&frontals, &separator, &[&factor]).unwrap();
        let x = h.clone().cholesky().unwrap().solve(&(-&g));
        let (nf, nb) = (3 * frontal_vars, 3 * separator_vars);
        let hm = DMatrix::from_fn(nb, nb, |i, j| marginal.h[(nf + i.min(j), nf + i.max(j))]);
        let xm = hm.cholesky().unwrap().solve(&(-marginal.g.rows(nf, nb)));
        assert!((&xm - x.rows(nf, nb)).norm() < 1e-9, "marginal");
        let mut step = vec![0.0; nf];
        conditional.solve_into(xm.as_slice(), &mut step);
        assert!(
            (DVector::from_row_slice(&step) - x.rows(0, nf)).norm() < 1e-9,
            "conditional"
        );
        assert_eq!(conditional.r.clone(), conditional.r.upper_triangle());
    }

    #[test]
    fn small_and_big_cliques_give_the_joint_solution() {
        // 2 x 3 frontal dimensions: the scalar kernels; 6 x 3: faer's dense ones.
        check_clique(2, 3, 1);
        check_clique(6, 4, 2);
        check_clique(6, 0, 3);
    }

    #[test]
    fn a_singular_pivot_is_reported() {
        let factor = HessianFactor {
            vars: vec![0],
            offsets: vec![0, 2],
            h: DMatrix::zeros(2, 2),
            g: DVector::zeros(2),
        };
        assert_eq!(eliminate(&[(0, 2)], &[], &[&factor]), Err(SingularPivot(0)));
    }
}
