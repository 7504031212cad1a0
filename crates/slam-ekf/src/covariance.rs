//! Dense symmetric covariance storage with reserved capacity.

/// A dense `dim x dim` matrix stored row-major with a row stride (`capacity`) that may
/// exceed `dim`, so appending a landmark (two rows and columns) writes in place instead of
/// copying the matrix; only when `capacity` is exhausted is it reallocated, with 1.5x
/// growth (amortized O(1) copies per appended row).
#[derive(Debug, Clone, PartialEq)]
pub struct Covariance {
    data: Vec<f64>,
    dim: usize,
    stride: usize,
}

impl Covariance {
    /// A zero matrix of size `dim` with room for `capacity >= dim` rows and columns.
    pub fn zeros(dim: usize, capacity: usize) -> Self {
        let stride = capacity.max(dim);
        Self {
            data: vec![0.0; stride * stride],
            dim,
            stride,
        }
    }

    /// The size of the matrix.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The reserved size.
    pub fn capacity(&self) -> usize {
        self.stride
    }

    /// Entry `(r, c)`.
    #[inline]
    pub fn get(&self, r: usize, c: usize) -> f64 {
        self.data[r * self.stride + c]
    }

    /// Set entry `(r, c)` (only; callers keep the matrix symmetric).
    #[inline]
    pub fn set(&mut self, r: usize, c: usize, v: f64) {
        self.data[r * self.stride + c] = v;
    }

    /// Row `r`, the first `dim` entries.
    #[inline]
    pub fn row(&self, r: usize) -> &[f64] {
        &self.data[r * self.stride..r * self.stride + self.dim]
    }

    /// Row `r`, mutable, the first `dim` entries.
    #[inline]
    pub fn row_mut(&mut self, r: usize) -> &mut [f64] {
        let s = r * self.stride;
        &mut self.data[s..s + self.dim]
    }

    /// Make room for `extra` more rows and columns, reallocating only when the capacity is
    /// exhausted. New entries are zero.
    pub fn grow(&mut self, extra: usize) {
        let dim = self.dim + extra;
        if dim > self.stride {
            let stride = dim.max(self.stride + self.stride / 2).max(8);
            let mut data = vec![0.0; stride * stride];
            for r in 0..self.dim {
                data[r * stride..r * stride + self.dim].copy_from_slice(self.row(r));
            }
            self.data = data;
            self.stride = stride;
        }
        self.dim = dim;
        for r in 0..dim {
            let from = if r < dim - extra { dim - extra } else { 0 };
            self.data[r * self.stride + from..r * self.stride + dim].fill(0.0);
        }
    }

    /// Move rows and columns `from..from + 2` into `to..to + 2` and drop the last two rows and
    /// columns (removing a landmark by swapping the last one into its place). O(dim).
    pub fn swap_remove_pair(&mut self, to: usize, from: usize) {
        if to != from {
            for r in 0..self.dim {
                for k in 0..2 {
                    let v = self.get(r, from + k);
                    self.set(r, to + k, v);
                }
            }
            for k in 0..2 {
                for c in 0..self.dim {
                    let v = self.get(from + k, c);
                    self.set(to + k, c, v);
                }
            }
        }
        self.dim -= 2;
    }

    /// The matrix as a dense row-major `dim x dim` vector (for inspection and tests).
    pub fn to_dense(&self) -> Vec<f64> {
        (0..self.dim).flat_map(|r| self.row(r).iter().copied()).collect()
    }

    /// A `R x C` block starting at `(r, c)`.
    pub fn block<const R: usize, const C: usize>(&self, r: usize, c: usize) -> nalgebra::SMatrix<f64, R, C> {
        nalgebra::SMatrix::from_fn(|i, j| self.get(r + i, c + j))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grows_in_place_until_capacity_and_keeps_entries() {
        let mut p = Covariance::zeros(3, 7);
        for r in 0..3 {
            for c in 0..3 {
                p.set(r, c, (r * 3 + c) as f64);
            }
        }
        p.grow(2);
        assert_eq!(p.capacity(), 7);
        assert_eq!(p.dim(), 5);
        assert_eq!(p.get(2, 1), 7.0);
        assert_eq!(p.get(4, 4), 0.0);
        p.set(4, 4, 9.0);
        p.grow(4);
        assert!(p.capacity() >= 9);
        assert_eq!(p.get(4, 4), 9.0);
        assert_eq!(p.get(1, 2), 5.0);
        assert_eq!(p.get(8, 0), 0.0);
        p.swap_remove_pair(3, 7);
        assert_eq!(p.dim(), 7);
        assert_eq!(p.get(3, 3), 0.0);
    }
}
