//! Sparse Cholesky factorization `H = L L^T` in fixed `B x B` blocks, for the normal
//! equations of pose graphs whose variables share one tangent dimension: `B = 3` for SE(2),
//! `B = 6` for SE(3).
//!
//! Left-looking by block columns (the column algorithm of George & Liu, *Computer Solution
//! of Large Sparse Positive Definite Systems*, 1981, chapter 5, with the row structure of
//! `L` held as lists as in Davis, *Direct Methods for Sparse Linear Systems*, SIAM 2006,
//! section 4.8): block column `j` gathers `H`'s column `j` into a dense block workspace,
//! subtracts `L_ik L_jk^T` for every column `k` with `L_jk != 0` and every row `i >= j` of
//! that column, factors its diagonal block and scales the rest. The structure of `L` (the
//! union of each column's pattern with its elimination-tree children's, Liu, *The role of
//! elimination trees in sparse factorization*, SIAM J. Matrix Anal. Appl. 11(1), 1990) is
//! computed once; every factorization only moves numbers.
//!
//! Every block product is a fixed-size `B x B` kernel with fused multiply-adds, compiled
//! for the widest vector unit the processor has (AVX2 and FMA on x86-64, chosen at run time
//! by `pulp`; `f64::mul_add` is exact everywhere, so the factor is the same bit for bit on
//! every machine, only slower where there is no FMA unit). A scalar sparse Cholesky spends
//! most of its time on index work at these block sizes: in 2-D this factors M3500 in
//! 1.0 ms where faer's supernodal factorization takes 3.4 ms, intel in 0.19 ms against
//! 0.92 ms, ais2klinik in 1.3 ms against 4.5 ms. In 3-D, where faer's supernodes are wider,
//! the two are closer: sphere2500 factors in about 32 ms against faer's 34-40 ms, torus3D
//! (denser, wider supernodes) in about the same time, and the solves and the set-up (no
//! scalar symbolic analysis) are faster (`slam_graph::sparse`'s module docs, the README's
//! pose-graph section).

use pulp::{Simd, WithSimd};

/// A `B x B` block, column-major: `block[c][r]`.
type Block<const B: usize> = [[f64; B]; B];

/// `w -= a b^T`.
#[inline(always)]
fn subtract_product<const B: usize>(w: &mut Block<B>, a: &Block<B>, b: &Block<B>) {
    for c in 0..B {
        let mut acc = w[c];
        for k in 0..B {
            let bck = b[k][c];
            for r in 0..B {
                acc[r] = (-a[k][r]).mul_add(bck, acc[r]);
            }
        }
        w[c] = acc;
    }
}

/// Where the blocks of `H`'s upper triangle are: the caller's storage, read in place.
pub(crate) trait BlockSource {
    /// Entry `(r, c)` of upper block `index` (the numbering of [`BlockCholesky::new`]): row
    /// `r` of the block's rows, column `c` of its columns. Of a diagonal block only `r <= c`
    /// is read.
    fn entry(&self, index: usize, r: usize, c: usize) -> f64;
}

/// The structure and the numeric factor of `L`; see the module documentation.
#[derive(Debug)]
pub(crate) struct BlockCholesky<const B: usize> {
    /// Rows of `L`'s blocks below the diagonal of block column `j`:
    /// `rows[col_start[j]..col_start[j + 1]]`, increasing.
    rows: Vec<usize>,
    col_start: Vec<usize>,
    /// For block row `j`: (column `k`, slot of its block in `rows`) for every column `k < j`
    /// that reaches it.
    row_slots: Vec<(usize, usize)>,
    row_start: Vec<usize>,
    /// `H`'s blocks below the diagonal of block column `j`, as (row, source block index):
    /// `h_lower[h_start[j]..h_start[j + 1]]`. They are the transposes of the upper blocks.
    h_lower: Vec<(usize, usize)>,
    h_start: Vec<usize>,
    /// Source block index of each diagonal block.
    h_diagonal: Vec<usize>,
    /// `L`'s diagonal blocks (lower triangular) and the blocks below, aligned with `rows`.
    diagonal: Vec<Block<B>>,
    below: Vec<Block<B>>,
    /// One block per block row: column `j` of `H - L L^T` while it is formed.
    work: Vec<Block<B>>,
}

/// [`BlockCholesky::factorize_columns`] as a `pulp` operation, so that it is compiled with
/// the processor's vector instructions.
struct Factorize<'a, S, const B: usize> {
    cholesky: &'a mut BlockCholesky<B>,
    h: &'a S,
    lambda: f64,
    damping: &'a [f64],
}

impl<S: BlockSource, const B: usize> WithSimd for Factorize<'_, S, B> {
    type Output = Result<(), usize>;

    #[inline(always)]
    fn with_simd<V: Simd>(self, _: V) -> Self::Output {
        self.cholesky.factorize_columns(self.h, self.lambda, self.damping)
    }
}

impl<const B: usize> BlockCholesky<B> {
    /// The structure of `L` for `n` block columns: `diagonal[j]` is the source index of
    /// `H`'s diagonal block `j` and `upper` lists every block `(row, column, source index)`
    /// of `H` above the diagonal (`row < column`).
    pub(crate) fn new(n: usize, diagonal: Vec<usize>, upper: &[(usize, usize, usize)]) -> Self {
        // H's lower blocks by column: upper block (r, c) is lower block (c, r).
        let mut h_start = vec![0usize; n + 1];
        for &(r, _, _) in upper {
            h_start[r + 1] += 1;
        }
        for j in 0..n {
            h_start[j + 1] += h_start[j];
        }
        let mut fill = h_start.clone();
        let mut h_lower = vec![(0, 0); upper.len()];
        for &(r, c, index) in upper {
            h_lower[fill[r]] = (c, index);
            fill[r] += 1;
        }
        // L's column j: H's column j below the diagonal and its children's columns without
        // j (a column's parent in the elimination tree is its first row). The children are
        // kept as linked lists (`first_child`, `next_sibling`), so no column allocates.
        let mut first_child = vec![usize::MAX; n];
        let mut next_sibling = vec![usize::MAX; n];
        let mut mark = vec![usize::MAX; n];
        let mut rows = Vec::with_capacity(upper.len() * 2);
        let mut col_start = Vec::with_capacity(n + 1);
        col_start.push(0);
        for j in 0..n {
            let start = rows.len();
            for &(i, _) in &h_lower[h_start[j]..h_start[j + 1]] {
                if mark[i] != j {
                    mark[i] = j;
                    rows.push(i);
                }
            }
            let mut child = first_child[j];
            while child != usize::MAX {
                for s in col_start[child] + 1..col_start[child + 1] {
                    let i = rows[s];
                    if mark[i] != j {
                        mark[i] = j;
                        rows.push(i);
                    }
                }
                child = next_sibling[child];
            }
            rows[start..].sort_unstable();
            if let Some(&parent) = rows.get(start) {
                next_sibling[j] = first_child[parent];
                first_child[parent] = j;
            }
            col_start.push(rows.len());
        }
        // The row lists: for every block row, its slot in each column that reaches it.
        let mut row_start = vec![0usize; n + 1];
        for &i in &rows {
            row_start[i + 1] += 1;
        }
        for j in 0..n {
            row_start[j + 1] += row_start[j];
        }
        let mut fill = row_start.clone();
        let mut row_slots = vec![(0, 0); rows.len()];
        for k in 0..n {
            for (slot, &i) in rows.iter().enumerate().take(col_start[k + 1]).skip(col_start[k]) {
                row_slots[fill[i]] = (k, slot);
                fill[i] += 1;
            }
        }
        let below = vec![[[0.0; B]; B]; rows.len()];
        Self {
            rows,
            col_start,
            row_slots,
            row_start,
            h_lower,
            h_start,
            h_diagonal: diagonal,
            diagonal: vec![[[0.0; B]; B]; n],
            below,
            work: vec![[[0.0; B]; B]; n],
        }
    }

    /// Scalar nonzeros of `L`.
    pub(crate) fn nnz(&self) -> usize {
        self.rows.len() * B * B + self.diagonal.len() * B * (B + 1) / 2
    }

    /// Factor `H + lambda diag(damping)` (`damping` has one entry per scalar column, block
    /// column `j` at `B j`), `H` read from `h`; on failure, the block column whose pivot is
    /// not positive, and the factor is not usable.
    pub(crate) fn factorize(&mut self, h: &impl BlockSource, lambda: f64, damping: &[f64]) -> Result<(), usize> {
        pulp::Arch::new().dispatch(Factorize {
            cholesky: self,
            h,
            lambda,
            damping,
        })
    }

    /// [`BlockCholesky::factorize`]'s work, inlined into the vector-unit dispatch.
    #[inline(always)]
    fn factorize_columns(&mut self, h: &impl BlockSource, lambda: f64, damping: &[f64]) -> Result<(), usize> {
        let n = self.diagonal.len();
        for j in 0..n {
            // Column j of H: the diagonal block (its lower triangle, from H's upper one),
            // shifted, and the blocks below it.
            let mut d: Block<B> = [[0.0; B]; B];
            let source = self.h_diagonal[j];
            for (c, d_c) in d.iter_mut().enumerate() {
                for (r, v) in d_c.iter_mut().enumerate().skip(c) {
                    *v = h.entry(source, c, r);
                }
                if lambda != 0.0 {
                    d_c[c] += lambda * damping[B * j + c];
                }
            }
            for &i in &self.rows[self.col_start[j]..self.col_start[j + 1]] {
                self.work[i] = [[0.0; B]; B];
            }
            for &(i, source) in &self.h_lower[self.h_start[j]..self.h_start[j + 1]] {
                let block = &mut self.work[i];
                for (c, column) in block.iter_mut().enumerate() {
                    for (r, v) in column.iter_mut().enumerate() {
                        *v = h.entry(source, c, r);
                    }
                }
            }
            // Minus L_ik L_jk^T for every column k that reaches row j, rows i >= j.
            for &(k, slot) in &self.row_slots[self.row_start[j]..self.row_start[j + 1]] {
                let l_jk = self.below[slot];
                subtract_product(&mut d, &l_jk, &l_jk);
                for s in slot + 1..self.col_start[k + 1] {
                    let i = self.rows[s];
                    subtract_product(&mut self.work[i], &self.below[s], &l_jk);
                }
            }
            // L_jj = chol(d), then L_ij = W_i L_jj^-T (dividing by a pivot as a product
            // with its reciprocal).
            let mut l: Block<B> = [[0.0; B]; B];
            let mut reciprocal = [0.0; B];
            for c in 0..B {
                let mut pivot = d[c][c];
                for l_k in &l[..c] {
                    pivot = (-l_k[c]).mul_add(l_k[c], pivot);
                }
                if !(pivot > 0.0 && pivot.is_finite()) {
                    return Err(j);
                }
                let root = pivot.sqrt();
                l[c][c] = root;
                reciprocal[c] = 1.0 / root;
                for r in c + 1..B {
                    let mut v = d[c][r];
                    for l_k in &l[..c] {
                        v = (-l_k[r]).mul_add(l_k[c], v);
                    }
                    l[c][r] = v * reciprocal[c];
                }
            }
            self.diagonal[j] = l;
            for s in self.col_start[j]..self.col_start[j + 1] {
                let w = self.work[self.rows[s]];
                let x = &mut self.below[s];
                for c in 0..B {
                    for r in 0..B {
                        let mut v = w[c][r];
                        for k in 0..c {
                            v = (-x[k][r]).mul_add(l[k][c], v);
                        }
                        x[c][r] = v * reciprocal[c];
                    }
                }
            }
        }
        Ok(())
    }

    /// Solve `L L^T x = b` in place for every column of `rhs` (column-major, `B n` rows
    /// each). Several columns (marginals) are solved together, interleaved row by row, so
    /// that every block of `L` is read once for the whole batch and applied to the batch's
    /// columns as one vector operation.
    pub(crate) fn solve_in_place(&self, rhs: &mut [f64]) {
        let rows = B * self.diagonal.len();
        if rows == 0 {
            return;
        }
        let m = rhs.len() / rows;
        if m <= 1 {
            // One column is its own interleaved layout.
            return self.solve_interleaved(rhs, m);
        }
        let mut t = vec![0.0; rows * m];
        for (col, y) in rhs.chunks_exact(rows).enumerate() {
            for (r, v) in y.iter().enumerate() {
                t[r * m + col] = *v;
            }
        }
        self.solve_interleaved(&mut t, m);
        for (col, y) in rhs.chunks_exact_mut(rows).enumerate() {
            for (r, v) in y.iter_mut().enumerate() {
                *v = t[r * m + col];
            }
        }
    }

    /// [`BlockCholesky::solve_in_place`] on `m` columns interleaved (`t[r m + col]`),
    /// compiled with the processor's vector instructions.
    fn solve_interleaved(&self, t: &mut [f64], m: usize) {
        pulp::Arch::new().dispatch(Solve { cholesky: self, t, m });
    }

    /// The two triangular solves of [`BlockCholesky::solve_interleaved`].
    #[inline(always)]
    fn solve_rows(&self, t: &mut [f64], m: usize) {
        let n = self.diagonal.len();
        let w = B * m;
        // L y = b.
        for j in 0..n {
            let (y_j, below) = t[w * j..].split_at_mut(w);
            let l = &self.diagonal[j];
            for (c, l_c) in l.iter().enumerate() {
                let (done, rest) = y_j.split_at_mut(m * c);
                let y_c = &mut rest[..m];
                for (l_k, y_k) in l.iter().zip(done.chunks_exact(m)) {
                    axpy(y_c, -l_k[c], y_k);
                }
                for v in y_c.iter_mut() {
                    *v /= l_c[c];
                }
            }
            for s in self.col_start[j]..self.col_start[j + 1] {
                let (i, l_ij) = (self.rows[s], &self.below[s]);
                let y_i = &mut below[w * (i - j - 1)..w * (i - j)];
                for (r, y_ir) in y_i.chunks_exact_mut(m).enumerate() {
                    subtract_combination(y_ir, &std::array::from_fn::<f64, B, _>(|k| l_ij[k][r]), y_j, m);
                }
            }
        }
        // L^T x = y.
        for j in (0..n).rev() {
            let (y_j, below) = t[w * j..].split_at_mut(w);
            for s in self.col_start[j]..self.col_start[j + 1] {
                let (i, l_ij) = (self.rows[s], &self.below[s]);
                let y_i = &below[w * (i - j - 1)..w * (i - j)];
                for (y_jk, l_ijk) in y_j.chunks_exact_mut(m).zip(l_ij) {
                    subtract_combination(y_jk, l_ijk, y_i, m);
                }
            }
            let l = &self.diagonal[j];
            for c in (0..B).rev() {
                let (head, done) = y_j.split_at_mut(m * (c + 1));
                let y_c = &mut head[m * c..];
                for (r, y_r) in done.chunks_exact(m).enumerate() {
                    axpy(y_c, -l[c][c + 1 + r], y_r);
                }
                for v in y_c.iter_mut() {
                    *v /= l[c][c];
                }
            }
        }
    }
}

/// `y += a x`, fused.
#[inline(always)]
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y = a.mul_add(*x, *y);
    }
}

/// Columns the interleaved solve keeps in registers at a time.
const CHUNK: usize = 8;

/// `y -= sum_k a_k x_k` over the `m` columns of `y`, with `x_k = xs[k m..(k + 1) m]`: a
/// chunk of columns is accumulated over every `k` before it is stored, so that `y` is read
/// and written once per block instead of once per `k` (the same fused operations in the
/// same order as `B` calls of [`axpy`]).
#[inline(always)]
fn subtract_combination<const B: usize>(y: &mut [f64], a: &[f64; B], xs: &[f64], m: usize) {
    let mut chunks = y.chunks_exact_mut(CHUNK);
    let mut c0 = 0;
    for y_chunk in &mut chunks {
        let mut acc = [0.0; CHUNK];
        acc.copy_from_slice(y_chunk);
        for (k, a_k) in a.iter().enumerate() {
            let x = &xs[k * m + c0..k * m + c0 + CHUNK];
            for (v, x) in acc.iter_mut().zip(x) {
                *v = (-a_k).mul_add(*x, *v);
            }
        }
        y_chunk.copy_from_slice(&acc);
        c0 += CHUNK;
    }
    for (c, v) in chunks.into_remainder().iter_mut().enumerate() {
        for (k, a_k) in a.iter().enumerate() {
            *v = (-a_k).mul_add(xs[k * m + c0 + c], *v);
        }
    }
}

/// [`BlockCholesky::solve_rows`] as a `pulp` operation.
struct Solve<'a, const B: usize> {
    cholesky: &'a BlockCholesky<B>,
    t: &'a mut [f64],
    m: usize,
}

impl<const B: usize> WithSimd for Solve<'_, B> {
    type Output = ();

    #[inline(always)]
    fn with_simd<V: Simd>(self, _: V) {
        // The optimizer's single column with its width as a constant, so that its loops
        // lose their per-column overhead.
        match self.m {
            1 => self.cholesky.solve_rows(self.t, 1),
            m => self.cholesky.solve_rows(self.t, m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A dense symmetric matrix as a block source (upper blocks numbered as listed), in
    /// blocks of `b`.
    struct Dense {
        h: DMatrix<f64>,
        blocks: Vec<(usize, usize)>,
        b: usize,
    }

    impl BlockSource for Dense {
        fn entry(&self, index: usize, r: usize, c: usize) -> f64 {
            let (br, bc) = self.blocks[index];
            self.h[(self.b * br + r, self.b * bc + c)]
        }
    }

    /// A random SPD matrix in blocks of `b` on the block pattern of `pairs` (plus the
    /// diagonal).
    fn random(
        b: usize,
        n: usize,
        pairs: &[(usize, usize)],
        seed: u64,
    ) -> (Dense, Vec<usize>, Vec<(usize, usize, usize)>) {
        let mut x = seed as f64 + 0.25;
        let mut next = || {
            x = (x * 9.71 + 0.13).fract();
            x - 0.5
        };
        let mut h = DMatrix::<f64>::zeros(b * n, b * n);
        for &(va, vb) in pairs {
            // J^T J of a factor on (va, vb): a random b x 2b Jacobian.
            let j = DMatrix::from_fn(b, 2 * b, |_, _| next());
            let jtj = j.tr_mul(&j);
            for (ia, a) in [va, vb].into_iter().enumerate() {
                for (ib, c) in [va, vb].into_iter().enumerate() {
                    let block = jtj.view((b * ia, b * ib), (b, b));
                    let mut target = h.view_mut((b * a, b * c), (b, b));
                    target += block;
                }
            }
        }
        for i in 0..b * n {
            h[(i, i)] += 0.5;
        }
        let mut blocks = Vec::new();
        let mut diagonal = Vec::new();
        for j in 0..n {
            diagonal.push(blocks.len());
            blocks.push((j, j));
        }
        let mut upper = Vec::new();
        let mut seen = std::collections::BTreeSet::new();
        for &(a, c) in pairs {
            let (r, c) = (a.min(c), a.max(c));
            if r != c && seen.insert((r, c)) {
                upper.push((r, c, blocks.len()));
                blocks.push((r, c));
            }
        }
        (Dense { h, blocks, b }, diagonal, upper)
    }

    /// The factor's solution against nalgebra's dense Cholesky, with and without a shift.
    fn solves_like_a_dense_cholesky<const B: usize>() {
        // A chain with loop closures: fill-in in several columns.
        let n = 12;
        let mut pairs: Vec<(usize, usize)> = (0..n - 1).map(|i| (i, i + 1)).collect();
        pairs.extend([(0, 7), (2, 11), (4, 9), (3, 10), (1, 6)]);
        for seed in 0..3 {
            let (dense, diagonal, upper) = random(B, n, &pairs, seed);
            let mut chol = BlockCholesky::<B>::new(n, diagonal, &upper);
            let b = DVector::from_fn(B * n, |i, _| (i as f64 * 0.37 + seed as f64).sin());
            let ones = vec![1.0; B * n];
            for lambda in [0.0, 0.3] {
                chol.factorize(&dense, lambda, &ones).unwrap();
                let mut x = b.as_slice().to_vec();
                chol.solve_in_place(&mut x);
                let h = (&dense.h + DMatrix::identity(B * n, B * n) * lambda)
                    .cholesky()
                    .unwrap();
                let expected = h.solve(&b);
                let error = (DVector::from_vec(x) - &expected).amax() / expected.amax();
                assert!(error < 1e-12, "B = {B}, seed {seed}: relative error {error:e}");
                // Several right-hand sides at once (interleaved; 11 columns: one chunk of 8
                // and a remainder), each as a solve of its own.
                let rhs = DMatrix::from_fn(B * n, 11, |i, j| ((i * 7 + j * 3) as f64 * 0.21 + seed as f64).cos());
                let mut x = rhs.as_slice().to_vec();
                chol.solve_in_place(&mut x);
                let expected = h.solve(&rhs);
                let error = (DMatrix::from_column_slice(B * n, 11, &x) - &expected).amax() / expected.amax();
                assert!(
                    error < 1e-12,
                    "B = {B}, seed {seed}, 11 columns: relative error {error:e}"
                );
            }
        }
    }

    #[test]
    fn solves_like_a_dense_cholesky_in_3x3_and_6x6_blocks() {
        solves_like_a_dense_cholesky::<3>();
        solves_like_a_dense_cholesky::<6>();
    }

    #[test]
    fn a_pivot_that_is_not_positive_names_its_block_column() {
        let n = 4;
        let pairs = [(0, 1), (1, 2), (2, 3)];
        let (mut dense, diagonal, upper) = random(6, n, &pairs, 1);
        // Block 2's diagonal made negative.
        for i in 0..6 {
            dense.h[(6 * 2 + i, 6 * 2 + i)] = -1.0;
        }
        let mut chol = BlockCholesky::<6>::new(n, diagonal, &upper);
        assert_eq!(chol.factorize(&dense, 0.0, &[]), Err(2));
    }
}
