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
/// upper triangle of `H` is read, and for a marginal only that part is valid).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct HessianFactor {
    /// Variable indices of the smoother.
    pub(crate) vars: Vec<usize>,
    /// Scalar offset of each variable's block in `h` and `g` (one more entry: its end).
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

/// Frontal dimension above which a clique is factored by faer's blocked dense kernels (below,
/// their set-up costs more than the flops they save: measured on the M3500 and sphere2500
/// replays, where cliques of frontal dimension 13-30 took 8.6 us each through faer).
const DENSE_MIN_FRONTAL: usize = 30;

/// Why elimination stopped: the frontal block was not positive definite at this scalar
/// column (counted from the first frontal's first).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SingularPivot(pub(crate) usize);

/// Reusable buffers of [`eliminate`], kept across the cliques of an update so that a clique
/// allocates only what it keeps.
#[derive(Debug, Default)]
pub(crate) struct EliminationScratch {
    /// The joint matrix, column-major (its upper triangle is what is read and written).
    h: Vec<f64>,
    /// The joint gradient.
    g: Vec<f64>,
    /// One row of the factor being computed, contiguous.
    row: Vec<f64>,
    /// (variable, scalar offset in the joint system), sorted by variable.
    slot: Vec<(usize, usize)>,
    /// Runs of one factor's variables: (offset in the factor, offset in the joint system,
    /// length).
    runs: Vec<(usize, usize, usize)>,
    /// Scalar offset of each variable in the joint system (frontals first), and the end.
    offsets: Vec<usize>,
}

/// The partial Cholesky factorization of the leading `dim` columns of the joint system
/// (`h` column-major with `n` rows, upper triangle valid; `g` its gradient), in place and
/// right-looking by rows (Golub & Van Loan, *Matrix Computations*, Algorithm 4.2.2, on the
/// upper triangle): row `k` becomes row `k` of `[R S]`, `g_k` entry `k` of `R^-T g_a`, and
/// the trailing block is left holding the Schur complement `H_bb - S^T S`,
/// `g_b - S^T R^-T g_a`. For small cliques; the flops are few, so the kernel avoids every
/// copy. Fails at the first pivot that is not positive.
fn partial_cholesky_rows(
    h: &mut [f64],
    g: &mut [f64],
    row: &mut Vec<f64>,
    n: usize,
    dim: usize,
) -> Result<(), SingularPivot> {
    row.clear();
    row.resize(n, 0.0);
    for k in 0..dim {
        let pivot = h[k * n + k];
        if !pivot.is_finite() || pivot <= 0.0 {
            return Err(SingularPivot(k));
        }
        let root = pivot.sqrt();
        h[k * n + k] = root;
        for j in k + 1..n {
            let value = h[j * n + k] / root;
            h[j * n + k] = value;
            row[j] = value;
        }
        let gk = g[k] / root;
        g[k] = gk;
        for j in k + 1..n {
            let c = row[j];
            if c == 0.0 {
                continue;
            }
            let column = &mut h[j * n + k + 1..=j * n + j];
            for (x, r) in column.iter_mut().zip(&row[k + 1..=j]) {
                *x -= c * r;
            }
            g[j] -= c * gk;
        }
    }
    Ok(())
}

/// The same partial factorization as [`partial_cholesky_rows`], for a big clique, with
/// faer's blocked dense kernels (Cholesky, triangular solve, matrix product).
fn partial_cholesky_dense(h: &mut [f64], g: &mut [f64], n: usize, dim: usize) -> Result<(), SingularPivot> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor::{
        LltError, LltRegularization, cholesky_in_place, cholesky_in_place_scratch,
    };
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
    use faer::reborrow::{Reborrow, ReborrowMut};
    use faer::{Accum, MatMut, Par};

    let full = MatMut::from_column_major_slice_mut(h, n, n);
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
    // The Schur complement's upper triangle only, the half the next eliminations read.
    matmul(
        trailing.rb_mut(),
        BlockStructure::TriangularUpper,
        Accum::Add,
        s.rb().transpose(),
        BlockStructure::Rectangular,
        s.rb(),
        BlockStructure::Rectangular,
        -1.0,
        Par::Seq,
    );
    let (ga, gb) = g.split_at_mut(dim);
    solve_lower_triangular_in_place(l.rb(), MatMut::from_column_major_slice_mut(ga, dim, 1), Par::Seq);
    for (j, gj) in gb.iter_mut().enumerate() {
        let column = s.rb().col(j);
        *gj -= (0..dim).map(|k| column[k] * ga[k]).sum::<f64>();
    }
    Ok(())
}

/// Eliminate the `frontals` (variable, dimension; one clique, eliminated together) from
/// the sum of `factors` (each involving one of them). `separator` lists the other
/// variables involved, in the order the marginal and the conditional use, with their
/// dimensions. Returns the conditional of the frontals and the marginal on the separator.
pub(crate) fn eliminate(
    frontals: &[(usize, usize)],
    separator: &[(usize, usize)],
    factors: &[&HessianFactor],
    scratch: &mut EliminationScratch,
) -> Result<(Conditional, HessianFactor), SingularPivot> {
    let EliminationScratch {
        h,
        g,
        row,
        slot,
        runs,
        offsets,
    } = scratch;
    offsets.clear();
    offsets.push(0);
    for &(_, d) in frontals.iter().chain(separator) {
        offsets.push(offsets[offsets.len() - 1] + d);
    }
    let first = frontals.len();
    let (n, dim) = (offsets[offsets.len() - 1], offsets[first]);
    slot.clear();
    slot.extend(
        frontals
            .iter()
            .chain(separator)
            .zip(offsets.iter())
            .map(|(&(v, _), &o)| (v, o)),
    );
    slot.sort_unstable();
    // Only the upper triangle is assembled, factored and read (and the leading block whole,
    // which faer's dense Cholesky gets); the rest of the scratch keeps whatever it held.
    if h.len() < n * n {
        h.resize(n * n, 0.0);
    }
    let h = &mut h[..n * n];
    for j in 0..n {
        h[j * n..j * n + (j + 1).max(dim)].fill(0.0);
    }
    g.clear();
    g.resize(n, 0.0);
    for f in factors {
        // Runs of the factor's variables that are contiguous, in the same order, in both
        // the factor and the joint system (a child's marginal mostly is): one block each.
        runs.clear();
        for (i, &v) in f.vars.iter().enumerate() {
            let to = slot.binary_search_by_key(&v, |&(u, _)| u).map_or(0, |k| slot[k].1);
            let (from, len) = (f.offsets[i], f.offsets[i + 1] - f.offsets[i]);
            match runs.last_mut() {
                Some(run) if run.0 + run.2 == from && run.1 + run.2 == to => run.2 += len,
                _ => runs.push((from, to, len)),
            }
        }
        let (f_rows, fs) = (f.h.nrows(), f.h.as_slice());
        for (i, &(fi, ri, di)) in runs.iter().enumerate() {
            for (a, b) in g[ri..ri + di].iter_mut().zip(&f.g.as_slice()[fi..fi + di]) {
                *a += *b;
            }
            // Block (i, j) of the factor's upper triangle, into the joint upper triangle
            // (transposed when the joint order of the two runs is the other way).
            for &(fj, cj, dj) in &runs[i..] {
                for c in 0..dj {
                    let from = (fj + c) * f_rows + fi;
                    let column = &fs[from..from + di];
                    if ri <= cj {
                        let to = (cj + c) * n + ri;
                        for (a, b) in h[to..to + di].iter_mut().zip(column) {
                            *a += *b;
                        }
                    } else {
                        for (r, b) in column.iter().enumerate() {
                            h[(ri + r) * n + cj + c] += *b;
                        }
                    }
                }
            }
        }
    }
    if dim > DENSE_MIN_FRONTAL {
        partial_cholesky_dense(h, g, n, dim)?;
    } else {
        partial_cholesky_rows(h, g, row, n, dim)?;
    }
    // What the clique keeps: R, S, d = -R^-T g_a, and the marginal (its upper triangle).
    let columns = |rows: std::ops::Range<usize>, cols: std::ops::Range<usize>| -> DMatrix<f64> {
        let (nr, nc) = (rows.len(), cols.len());
        let mut out = Vec::with_capacity(nr * nc);
        for j in cols {
            out.extend_from_slice(&h[j * n + rows.start..j * n + rows.end]);
        }
        DMatrix::from_vec(nr, nc, out)
    };
    let mut r = columns(0..dim, 0..dim);
    r.fill_lower_triangle(0.0, 1);
    let conditional = Conditional {
        r,
        s: columns(0..dim, dim..n),
        d: DVector::from_iterator(dim, g[..dim].iter().map(|x| -x)),
    };
    // The marginal's upper triangle, zeros below (the scratch's lower triangle is stale).
    let m = n - dim;
    let mut upper = Vec::with_capacity(m * m);
    for j in 0..m {
        let start = (dim + j) * n + dim;
        upper.extend_from_slice(&h[start..=start + j]);
        upper.resize((j + 1) * m, 0.0);
    }
    let marginal = HessianFactor {
        vars: separator.iter().map(|&(v, _)| v).collect(),
        offsets: offsets[first..].iter().map(|o| o - dim).collect(),
        h: DMatrix::from_vec(m, m, upper),
        g: DVector::from_column_slice(&g[dim..]),
    };
    Ok((conditional, marginal))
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
        let (conditional, marginal) = eliminate(
            &[(0, 3)],
            &[(1, 2), (2, 3)],
            &[&factor],
            &mut EliminationScratch::default(),
        )
        .unwrap();
        // The full solution of H x = -g, with x ordered (x1, x0, x2).
        let x = h.clone().cholesky().unwrap().solve(&(-&g));
        let (x1, x0, x2) = (x.rows(0, 2), x.rows(2, 3), x.rows(5, 3));
        // The marginal on (x1, x2) has the same minimiser.
        // Only the upper triangle of the marginal is kept.
        let hm = DMatrix::from_fn(5, 5, |i, j| marginal.h[(i.min(j), i.max(j))]);
        let xm = hm.cholesky().unwrap().solve(&(-&marginal.g));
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
        let (conditional, marginal) =
            eliminate(&frontals, &separator, &[&factor], &mut EliminationScratch::default()).unwrap();
        let x = h.clone().cholesky().unwrap().solve(&(-&g));
        let (nf, nb) = (3 * frontal_vars, 3 * separator_vars);
        let hm = DMatrix::from_fn(nb, nb, |i, j| marginal.h[(i.min(j), i.max(j))]);
        let xm = hm.cholesky().unwrap().solve(&(-&marginal.g));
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
        // 2 x 3 and 6 x 3 frontal dimensions: the row kernel; 11 x 3: faer's dense one.
        check_clique(2, 3, 1);
        check_clique(6, 4, 2);
        check_clique(11, 4, 3);
        check_clique(11, 0, 4);
    }

    #[test]
    fn a_singular_pivot_is_reported() {
        let factor = HessianFactor {
            vars: vec![0],
            offsets: vec![0, 2],
            h: DMatrix::zeros(2, 2),
            g: DVector::zeros(2),
        };
        assert_eq!(
            eliminate(&[(0, 2)], &[], &[&factor], &mut EliminationScratch::default()),
            Err(SingularPivot(0))
        );
    }
}
