//! Block-sparse normal equations `H dx = -g` and their sparse Cholesky factorization.
//!
//! The sparsity of `H = J^T J` is known from the graph: one dense block per variable on the
//! diagonal and one per pair of variables sharing a factor. The upper triangle is laid out
//! once in compressed-column form, with the position of every block recorded, so each
//! iteration only overwrites numbers. A fill-reducing approximate-minimum-degree ordering
//! (Amestoy, Davis & Duff, SIAM J. Matrix Anal. Appl. 17(4), 1996) is computed on the
//! variable graph and expanded to scalars, and the symbolic Cholesky analysis is done once;
//! every iteration (and every Levenberg-Marquardt damping retry) runs only the numeric
//! factorization. Pose graphs factor in fixed blocks ([`crate::block_cholesky`]): in 6x6
//! blocks when every variable is an SE(3) pose, and in 3x3 blocks when every variable has
//! dimension 3 (SE(2) poses, the chordal initialization's rotation rows) and the factor is
//! sparse (AMD predicts fewer than [`SECOND_AMD_FLOPS_PER_NONZERO`] flops per nonzero of
//! `H`). Everything else (landmarks, user variables, mixed dimensions, dense 3x3 factors such
//! as torus3D's chordal systems, 20% faster in faer's supernodal kernels) goes to faer's
//! sparse Cholesky (`factorize_symbolic_cholesky`). A supernodal factorization gets `H`'s
//! lower triangle, which its kernels read, so that it does not transpose the upper one at
//! every factorization (8% of a sphere2500 solve when faer factored it).
//!
//! The 6x6 blocks against faer's supernodal factorization on sphere2500 (2500 poses, LM at
//! GTSAM's 1e-5 rule, 6 factorizations; one process, same host, 2026-12-24): factorization
//! 194 ms against 205-240 ms, solves 16 ms against 21 ms, set-up 8 ms against 17 ms (no
//! scalar pattern or symbolic analysis), the whole solve 0.250 s against 0.293 s.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use crate::block_cholesky::{BlockCholesky, BlockSource};
use crate::error::{GraphError, Result};

/// Position in the value array of one `dim_r x dim_c` block of the upper triangle: entry
/// `(i, j)` of the block is at `col_ptr[col0 + j] + row_offset + i` (a block's rows are
/// contiguous in each of its columns, at the same offset from the column's start).
#[derive(Debug, Clone, Copy)]
pub(crate) struct BlockPosition {
    col0: usize,
    row_offset: usize,
}

/// The upper-triangular block structure of `H`, its values, and the reusable symbolic
/// Cholesky factorization.
pub(crate) struct NormalEquations {
    /// Scalar offset of each free variable's block.
    offsets: Vec<usize>,
    /// Elimination position of each variable.
    position: Vec<usize>,
    /// The variable at each position.
    order: Vec<usize>,
    /// Scalar offset of each position (increasing).
    position_offsets: Vec<usize>,
    n: usize,
    /// Start of each scalar column in `values`.
    col_ptr: Vec<usize>,
    /// Values of the upper triangle of `H` (assembled).
    pub(crate) values: Vec<f64>,
    diagonal: Vec<usize>,
    /// Gradient `g = J^T r`.
    pub(crate) gradient: Vec<f64>,
    /// The blocks of position column `pc` are `block_rows[block_start[pc]..block_start[pc + 1]]`
    /// (row positions, increasing, the diagonal last) with their positions in `block_at`.
    block_start: Vec<usize>,
    block_rows: Vec<usize>,
    block_at: Vec<BlockPosition>,
    factorization: Factorization,
    par: Par,
}

/// The factorization of `H` that [`NormalEquations`] reuses.
// One per `NormalEquations`, never in a collection: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum Factorization {
    /// faer's sparse Cholesky (simplicial or supernodal): any variable dimensions.
    Faer {
        /// The pattern handed to faer: `H`'s upper triangle (the layout's), or its lower
        /// triangle when the factorization is supernodal (faer's supernodal kernels read the
        /// lower one and would transpose an upper one at every factorization).
        structure: SymbolicSparseColMat<usize>,
        /// Which triangle `structure` is, and for the lower one where each entry of
        /// `values` goes in `damped`.
        side: Side,
        to_lower: Vec<usize>,
        symbolic: SymbolicCholesky<usize>,
        factor_values: Vec<f64>,
        scratch: MemBuffer,
        /// Values handed to the factorization (assembled plus damping).
        damped: Vec<f64>,
    },
    /// 3x3 blocks ([`BlockCholesky`]): every variable an SE(2) pose, where this is 3-5x
    /// faster than faer's.
    Blocks3(BlockCholesky<3>),
    /// 6x6 blocks: every variable an SE(3) pose (faster than faer's supernodal kernels at
    /// these sizes once its solves and symbolic analysis are counted, module docs).
    Blocks6(BlockCholesky<6>),
}

/// `H`'s upper blocks in the [`NormalEquations`] layout, numbered as in `block_at`.
struct UpperBlocks<'a> {
    values: &'a [f64],
    col_ptr: &'a [usize],
    block_at: &'a [BlockPosition],
}

impl BlockSource for UpperBlocks<'_> {
    #[inline]
    fn entry(&self, index: usize, r: usize, c: usize) -> f64 {
        let p = self.block_at[index];
        self.values[self.col_ptr[p.col0 + c] + p.row_offset + r]
    }
}

/// faer's switch between its simplicial and supernodal Cholesky (on the ratio of the
/// factorization's flops to the factor's nonzeros; faer's default is 1). Chosen when faer
/// still factored the 2-D pose graphs: at 0.3 the loop-closure-rich ones (M3500,
/// manhattanOlson3500) went supernodal, 8% faster, and the sparser ones (intel, ais2klinik,
/// MIT) stayed simplicial. The 3-D graphs are supernodal either way; pose-only 2-D graphs
/// now use [`BlockCholesky`].
const SUPERNODAL_THRESHOLD: SupernodalThreshold = SupernodalThreshold(0.3);

/// A failed numeric factorization: the free variable whose pivot was not positive.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NotPositiveDefinite {
    pub(crate) variable: usize,
}

impl NormalEquations {
    /// Lay out `H` for free variables of the given dimensions and the given pairs of
    /// variables (each pair once or more, any order) that share a factor.
    pub(crate) fn new(dims: Vec<usize>, pairs: &[(usize, usize)], par: Par) -> Result<Self> {
        let nv = dims.len();
        // Row blocks of each block column (upper triangle: row < column), variable order.
        let mut rows_of: Vec<Vec<usize>> = vec![Vec::new(); nv];
        for &(a, b) in pairs {
            if a != b {
                let (r, c) = if a < b { (a, b) } else { (b, a) };
                rows_of[c].push(r);
            }
        }
        for r in &mut rows_of {
            r.sort_unstable();
            r.dedup();
        }
        // Variables are laid out in elimination order, so the factorization needs no
        // permutation: `order[p]` is the variable at position `p`, `position[v]` its inverse.
        let (order, position, dense) = elimination_order(&rows_of)?;
        let mut offsets = vec![0; nv];
        let mut position_offsets = Vec::with_capacity(nv);
        let mut n = 0;
        for &v in &order {
            offsets[v] = n;
            position_offsets.push(n);
            n += dims[v];
        }
        let rows_at = relabelled(&rows_of, &position);

        // The scalar row indices are faer's input only; the block factorization reads
        // blocks through `block_at`.
        let all = |b: usize| dims.iter().all(|&d| d == b);
        // The block size of a block factorization, if one is used (module docs).
        let block = if all(6) {
            Some(6)
        } else if all(3) && !dense {
            Some(3)
        } else {
            None
        };
        let blocks_only = block.is_some();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut nnz = 0;
        let mut diagonal = Vec::with_capacity(n);
        let mut block_start = Vec::with_capacity(nv + 1);
        let mut block_rows = Vec::new();
        let mut block_at = Vec::new();
        col_ptr.push(0);
        for (pc, rows) in rows_at.iter().enumerate() {
            let c = order[pc];
            let mut row_offset = 0;
            block_start.push(block_rows.len());
            for &pr in rows.iter().chain(std::iter::once(&pc)) {
                block_rows.push(pr);
                block_at.push(BlockPosition {
                    col0: offsets[c],
                    row_offset,
                });
                row_offset += dims[order[pr]];
            }
            for kc in 0..dims[c] {
                if blocks_only {
                    nnz += row_offset - dims[c] + kc + 1;
                } else {
                    for &pr in rows {
                        let r = order[pr];
                        row_idx.extend(offsets[r]..offsets[r] + dims[r]);
                    }
                    row_idx.extend(offsets[c]..=offsets[c] + kc);
                    nnz = row_idx.len();
                }
                diagonal.push(nnz - 1);
                col_ptr.push(nnz);
            }
        }
        block_start.push(block_rows.len());
        let factorization = if blocks_only {
            // The blocks in position order: the diagonal of column pc is its last.
            let mut diagonal_blocks = Vec::with_capacity(nv);
            let mut upper = Vec::with_capacity(block_rows.len().saturating_sub(nv));
            for pc in 0..nv {
                let blocks = block_start[pc]..block_start[pc + 1];
                for (k, &pr) in blocks.clone().zip(&block_rows[blocks]) {
                    if pr == pc {
                        diagonal_blocks.push(k);
                    } else {
                        upper.push((pr, pc, k));
                    }
                }
            }
            if block == Some(6) {
                Factorization::Blocks6(BlockCholesky::new(nv, diagonal_blocks, &upper))
            } else {
                Factorization::Blocks3(BlockCholesky::new(nv, diagonal_blocks, &upper))
            }
        } else {
            let structure = SymbolicSparseColMat::new_checked(n, n, col_ptr.clone(), None, row_idx);
            let symbolic = factorize_symbolic_cholesky(
                structure.as_ref(),
                Side::Upper,
                SymmetricOrdering::Identity,
                CholeskySymbolicParams {
                    supernodal_flop_ratio_threshold: SUPERNODAL_THRESHOLD,
                    ..Default::default()
                },
            )
            .map_err(|e| GraphError::Sparse(format!("symbolic Cholesky: {e:?}")))?;
            let (structure, side, to_lower) = match symbolic.raw() {
                SymbolicCholeskyRaw::Supernodal(_) => {
                    let (lower, to_lower) = transposed_pattern(structure.as_ref());
                    (lower, Side::Lower, to_lower)
                }
                SymbolicCholeskyRaw::Simplicial(_) => (structure, Side::Upper, Vec::new()),
            };
            let scratch = MemBuffer::new(StackReq::any_of(&[
                symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
                symbolic.solve_in_place_scratch::<f64>(crate::sparse::SOLVE_BATCH, par),
            ]));
            Factorization::Faer {
                factor_values: vec![0.0; symbolic.len_val()],
                structure,
                side,
                to_lower,
                symbolic,
                scratch,
                damped: vec![0.0; nnz],
            }
        };
        Ok(Self {
            offsets,
            position,
            order,
            position_offsets,
            n,
            col_ptr,
            values: vec![0.0; nnz],
            diagonal,
            gradient: vec![0.0; n],
            block_start,
            block_rows,
            block_at,
            factorization,
            par,
        })
    }

    /// Number of scalar unknowns.
    pub(crate) fn dim(&self) -> usize {
        self.n
    }

    /// Scalar offset of a free variable.
    pub(crate) fn offset(&self, var: usize) -> usize {
        self.offsets[var]
    }

    /// Number of nonzeros in the Cholesky factor.
    pub(crate) fn factor_nnz(&self) -> usize {
        match &self.factorization {
            Factorization::Faer { symbolic, .. } => symbolic.len_val(),
            Factorization::Blocks3(cholesky) => cholesky.nnz(),
            Factorization::Blocks6(cholesky) => cholesky.nnz(),
        }
    }

    /// Where the product of variables `a` and `b` goes: the block's position and whether
    /// it is stored as `(b, a)` (then it receives `J_b^T J_a`, and `b` is the block row in
    /// [`NormalEquations::add_jtj`]).
    pub(crate) fn block(&self, a: usize, b: usize) -> Option<(BlockPosition, bool)> {
        let (pa, pb) = (*self.position.get(a)?, *self.position.get(b)?);
        let (row, col) = (pa.min(pb), pa.max(pb));
        let range = *self.block_start.get(col)?..*self.block_start.get(col + 1)?;
        let rows = self.block_rows.get(range.clone())?;
        let k = rows.binary_search(&row).ok()?;
        self.block_at.get(range.start + k).map(|p| (*p, pb < pa))
    }

    /// Zero `H` and `g` before an assembly.
    pub(crate) fn clear(&mut self) {
        self.values.fill(0.0);
        self.gradient.fill(0.0);
    }

    /// `g_v += J^T r` for free variable `v`: `j` is `m x dim_v` column-major, `r` has `m`
    /// entries. The block sizes are read from the slices' lengths, so that where those are
    /// constants (the built-in factors, see `Problem::assemble`) the loops are unrolled.
    #[inline(always)]
    pub(crate) fn add_gradient(&mut self, v: usize, j: &[f64], r: &[f64], m: usize) {
        let o = self.offsets[v];
        for (g, col) in self.gradient[o..o + j.len() / m].iter_mut().zip(j.chunks_exact(m)) {
            *g += dot_n(col, r, m);
        }
    }

    /// `H_rc += J_r^T J_c` for the block at `pos` (`r` the block row, see
    /// [`NormalEquations::block`]), or its upper triangle when `r == c`: `jr`, `jc` are
    /// `m x dim` column-major, `m` rows.
    #[inline(always)]
    pub(crate) fn add_jtj(&mut self, pos: BlockPosition, r: usize, c: usize, jr: &[f64], jc: &[f64], m: usize) {
        let dr = jr.len() / m;
        for (j, cj) in jc.chunks_exact(m).enumerate() {
            let rows = if r == c { j + 1 } else { dr };
            let s = self.col_ptr[pos.col0 + j] + pos.row_offset;
            for (v, ri) in self.values[s..s + rows].iter_mut().zip(jr.chunks_exact(m)) {
                *v += dot_n(ri, cj, m);
            }
        }
    }

    /// The largest diagonal entry of `H`.
    pub(crate) fn max_diagonal(&self) -> f64 {
        self.diagonal.iter().map(|&p| self.values[p]).fold(0.0, f64::max)
    }

    /// The damping matrix `D` (diagonal) for `H + lambda D`: the identity, or Marquardt's
    /// `diag(H)` clamped to `[min, max]`.
    pub(crate) fn damping_diagonal(&self, marquardt: Option<(f64, f64)>, out: &mut [f64]) {
        match marquardt {
            None => out.fill(1.0),
            Some((lo, hi)) => {
                for (o, &p) in out.iter_mut().zip(&self.diagonal) {
                    *o = self.values[p].clamp(lo, hi);
                }
            }
        }
    }

    /// Factor `H + lambda diag(d)` numerically (symbolic analysis reused).
    pub(crate) fn factorize(&mut self, lambda: f64, d: &[f64]) -> std::result::Result<(), NotPositiveDefinite> {
        // On failure, the scalar column whose pivot was not positive.
        let h = UpperBlocks {
            values: &self.values,
            col_ptr: &self.col_ptr,
            block_at: &self.block_at,
        };
        let failed = match &mut self.factorization {
            Factorization::Blocks3(cholesky) => cholesky.factorize(&h, lambda, d).map_err(|column| 3 * column),
            Factorization::Blocks6(cholesky) => cholesky.factorize(&h, lambda, d).map_err(|column| 6 * column),
            Factorization::Faer {
                structure,
                side,
                to_lower,
                symbolic,
                factor_values,
                scratch,
                damped,
            } => {
                // `at(p)`: where entry `p` of the upper layout is in `damped`.
                let lower = *side == Side::Lower;
                let at = |p: usize| if lower { to_lower[p] } else { p };
                if lower {
                    for (&q, &v) in to_lower.iter().zip(&self.values) {
                        damped[q] = v;
                    }
                } else {
                    damped.copy_from_slice(&self.values);
                }
                if lambda != 0.0 {
                    for (&p, &dk) in self.diagonal.iter().zip(d) {
                        damped[at(p)] += lambda * dk;
                    }
                }
                let a = SparseColMatRef::new(structure.as_ref(), damped);
                symbolic
                    .factorize_numeric_llt(
                        factor_values,
                        a,
                        *side,
                        LltRegularization::default(),
                        self.par,
                        MemStack::new(scratch),
                        Default::default(),
                    )
                    .map(|_| ())
                    .map_err(
                        |faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }| {
                            symbolic.perm().map_or(index, |p| p.arrays().0[index])
                        },
                    )
            }
        };
        failed.map_err(|column| NotPositiveDefinite {
            variable: self.variable_of_column(column),
        })
    }

    /// The free variable that scalar column `col` belongs to.
    pub(crate) fn variable_of_column(&self, col: usize) -> usize {
        let p = self.position_offsets.partition_point(|&o| o <= col).saturating_sub(1);
        self.order.get(p).copied().unwrap_or(0)
    }

    /// Solve `(H + lambda I) X = B` in place with the last factorization; `rhs` holds
    /// `B` column-major with `n` rows.
    pub(crate) fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let k = rhs.len() / self.n.max(1);
        match &mut self.factorization {
            Factorization::Blocks3(cholesky) => cholesky.solve_in_place(rhs),
            Factorization::Blocks6(cholesky) => cholesky.solve_in_place(rhs),
            Factorization::Faer {
                symbolic,
                factor_values,
                scratch,
                ..
            } => {
                let llt = LltRef::new(symbolic, factor_values);
                llt.solve_in_place_with_conj(
                    Conj::No,
                    MatMut::from_column_major_slice_mut(rhs, self.n, k),
                    self.par,
                    MemStack::new(scratch),
                );
            }
        }
    }
}

/// The lower triangle of a matrix whose upper triangle has the pattern `upper` (sorted
/// columns), with the position in it of every entry of `upper`: column `i` of the result
/// holds row `i` of `upper`, its rows increasing.
fn transposed_pattern(upper: SymbolicSparseColMatRef<'_, usize>) -> (SymbolicSparseColMat<usize>, Vec<usize>) {
    let n = upper.ncols();
    let mut col_ptr = vec![0usize; n + 1];
    for &i in upper.row_idx() {
        col_ptr[i + 1] += 1;
    }
    for i in 0..n {
        col_ptr[i + 1] += col_ptr[i];
    }
    let mut next = col_ptr.clone();
    let mut row_idx = vec![0usize; upper.row_idx().len()];
    let mut to_lower = vec![0usize; row_idx.len()];
    let (cp, ri) = (upper.col_ptr(), upper.row_idx());
    for j in 0..n {
        let column = cp[j]..cp[j + 1];
        for (slot, &i) in to_lower[column.clone()].iter_mut().zip(&ri[column]) {
            row_idx[next[i]] = j;
            *slot = next[i];
            next[i] += 1;
        }
    }
    (
        SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx),
        to_lower,
    )
}

/// `a[..n] . b[..n]`; inlined where `n` is a constant, so that the loop is unrolled.
#[inline(always)]
pub(crate) fn dot_n(a: &[f64], b: &[f64], n: usize) -> f64 {
    a[..n].iter().zip(&b[..n]).map(|(x, y)| x * y).sum()
}

/// Right-hand sides solved per call when many columns are needed (marginals).
pub(crate) const SOLVE_BATCH: usize = 48;

/// More AMD passes are run when the first ordering predicts at least this many block flops
/// per block nonzero, i.e. when the factorization costs far more than an ordering pass
/// (O(nonzeros)). The 3-D pose graphs predict 120-220, the 2-D ones 1.5-13. Such a dense
/// factor also goes to faer's supernodal kernels even when its blocks are 3x3 (torus3D's
/// chordal rotation system), not to [`BlockCholesky`].
const SECOND_AMD_FLOPS_PER_NONZERO: f64 = 32.0;

/// At most this many AMD passes.
const AMD_PASSES: usize = 4;

/// The elimination order of the variables, `(order, position)`: approximate minimum degree
/// on the variable (block) graph and, where the factorization dominates
/// ([`SECOND_AMD_FLOPS_PER_NONZERO`]), AMD again on the graph relabelled by the last order
/// while that lowers the predicted flops ([`AMD_PASSES`] at most). AMD's result depends on
/// how ties are broken, hence on the input's labelling: on sphere2500 the second pass cuts
/// the factor's exact fill from 1.53M to 1.37M nonzeros (the fill of scalar AMD) and the
/// solve by 11%; on torus3D four passes cut the predicted flops by 15% and the solve by 8%.
fn elimination_order(rows_of: &[Vec<usize>]) -> Result<(Vec<usize>, Vec<usize>, bool)> {
    let (first, first_position, first_flops) = block_amd_ordering(rows_of)?;
    let nv = rows_of.len();
    let nnz: usize = rows_of.iter().map(Vec::len).sum::<usize>() + nv;
    if first_flops < SECOND_AMD_FLOPS_PER_NONZERO * nnz as f64 {
        return Ok((first, first_position, false));
    }
    let (mut order, mut position, mut flops) = (first, first_position, first_flops);
    for _ in 1..AMD_PASSES {
        let (next, _, next_flops) = block_amd_ordering(&relabelled(rows_of, &position))?;
        if next_flops >= flops {
            break;
        }
        order = next.iter().map(|&p| order[p]).collect();
        for (p, &v) in order.iter().enumerate() {
            position[v] = p;
        }
        flops = next_flops;
    }
    Ok((order, position, true))
}

/// The upper-triangle block pattern `rows_of` (rows above the diagonal of each variable's
/// column) relabelled by `position`: row positions of each position's column, increasing.
fn relabelled(rows_of: &[Vec<usize>], position: &[usize]) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); rows_of.len()];
    for (c, rows) in rows_of.iter().enumerate() {
        for &r in rows {
            let (pr, pc) = (position[r], position[c]);
            out[pr.max(pc)].push(pr.min(pc));
        }
    }
    for r in &mut out {
        r.sort_unstable();
    }
    out
}

/// AMD ordering of the variable (block) graph, `(order, position, flops)` with the flop
/// count AMD predicts for it (multiply-subtracts of an `LDL^T` of the block graph):
/// ordering blocks keeps each variable's entries together, and the block graph is 3-6x
/// smaller than the scalar one.
pub(crate) fn block_amd_ordering(rows_of: &[Vec<usize>]) -> Result<(Vec<usize>, Vec<usize>, f64)> {
    let nv = rows_of.len();
    let mut col_ptr = Vec::with_capacity(nv + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for (c, rows) in rows_of.iter().enumerate() {
        row_idx.extend_from_slice(rows);
        row_idx.push(c);
        col_ptr.push(row_idx.len());
    }
    let nnz = row_idx.len();
    let pattern = SymbolicSparseColMatRef::new_checked(nv, nv, &col_ptr, None, &row_idx);
    let mut fwd = vec![0usize; nv];
    let mut inv = vec![0usize; nv];
    let mut mem = MemBuffer::new(amd::order_scratch::<usize>(nv, nnz));
    let flops = amd::order(
        &mut fwd,
        &mut inv,
        pattern,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .map_err(|e| GraphError::Sparse(format!("AMD ordering: {e:?}")))?;
    Ok((fwd, inv, flops.n_mult_subs_ldl))
}
