//! Central finite differences, the independent reference every analytic Jacobian in the
//! workspace is tested against.
//!
//! `J[:, j] ~ (f(x + h e_j) - f(x - h e_j)) / (2 h)`, truncation error O(h^2)
//! (Nocedal & Wright, *Numerical Optimization*, 2nd ed., eq. 8.7). Output components that
//! are angles have their difference wrapped to (-pi, pi] before dividing, so functions
//! whose angle output crosses +-pi are differentiated correctly.

use nalgebra::{DMatrix, DVector, Dim, Matrix, RawStorage};

use crate::angle::wrap_angle;

/// Default step: about the cube root of machine epsilon, optimal for central differences.
pub const DEFAULT_STEP: f64 = 6e-6;

/// Central-difference Jacobian of `f` at `x`. `angular_outputs` lists the output indices
/// that are angles.
pub fn central_jacobian<F>(mut f: F, x: &DVector<f64>, angular_outputs: &[usize], h: f64) -> DMatrix<f64>
where
    F: FnMut(&DVector<f64>) -> DVector<f64>,
{
    let m = f(x).len();
    let mut j = DMatrix::zeros(m, x.len());
    for col in 0..x.len() {
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[col] += h;
        xm[col] -= h;
        let d = f(&xp) - f(&xm);
        for row in 0..m {
            let diff = if angular_outputs.contains(&row) {
                wrap_angle(d[row])
            } else {
                d[row]
            };
            j[(row, col)] = diff / (2.0 * h);
        }
    }
    j
}

/// Copy any nalgebra matrix (fixed or dynamic) into a `DMatrix`.
pub fn to_dmatrix<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> DMatrix<f64> {
    DMatrix::from_iterator(m.nrows(), m.ncols(), m.iter().copied())
}

/// Compare an analytic Jacobian with a numeric one. The error of an entry is
/// `|a - n| / max(1, |n|)`; returns the largest, or a message naming the worst entry
/// when it exceeds `tol` (or the shapes differ).
pub fn compare_jacobians(name: &str, analytic: &DMatrix<f64>, numeric: &DMatrix<f64>, tol: f64) -> Result<f64, String> {
    if analytic.shape() != numeric.shape() {
        return Err(format!(
            "{name}: analytic Jacobian is {:?}, numeric is {:?}",
            analytic.shape(),
            numeric.shape()
        ));
    }
    let mut worst = (0.0f64, 0, 0);
    for r in 0..analytic.nrows() {
        for c in 0..analytic.ncols() {
            let (a, n) = (analytic[(r, c)], numeric[(r, c)]);
            let err = if a.is_finite() {
                (a - n).abs() / n.abs().max(1.0)
            } else {
                f64::INFINITY
            };
            if err > worst.0 || err.is_nan() {
                worst = (err, r, c);
            }
        }
    }
    if worst.0 <= tol {
        Ok(worst.0)
    } else {
        Err(format!(
            "{name}: entry ({}, {}) analytic {} vs numeric {} (error {:.3e} > {tol:.1e})\nanalytic = {analytic}\nnumeric = {numeric}",
            worst.1,
            worst.2,
            analytic[(worst.1, worst.2)],
            numeric[(worst.1, worst.2)],
            worst.0
        ))
    }
}

/// Differentiate `f` at `x` numerically and compare with `analytic`; see
/// [`central_jacobian`] and [`compare_jacobians`].
pub fn check_jacobian<F, R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
    name: &str,
    f: F,
    x: &DVector<f64>,
    angular_outputs: &[usize],
    analytic: &Matrix<f64, R, C, S>,
    tol: f64,
) -> Result<f64, String>
where
    F: FnMut(&DVector<f64>) -> DVector<f64>,
{
    let numeric = central_jacobian(f, x, angular_outputs, DEFAULT_STEP);
    compare_jacobians(name, &to_dmatrix(analytic), &numeric, tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differentiates_a_known_function() {
        // f(x, y) = (x^2 y, sin(x) + y^3), J = [[2xy, x^2], [cos x, 3y^2]].
        let f = |v: &DVector<f64>| DVector::from_vec(vec![v[0] * v[0] * v[1], v[0].sin() + v[1].powi(3)]);
        let x = DVector::from_vec(vec![0.7, -1.3]);
        let exact = DMatrix::from_row_slice(2, 2, &[2.0 * 0.7 * -1.3, 0.49, 0.7f64.cos(), 3.0 * 1.69]);
        assert!(check_jacobian("poly", f, &x, &[], &exact, 1e-8).is_ok());
        let wrong = exact.map(|v| v * 1.001);
        assert!(check_jacobian("poly", f, &x, &[], &wrong, 1e-6).is_err());
    }

    #[test]
    fn wraps_angular_outputs_across_pi() {
        // f(x) = wrap(x) at x = pi: the wrapped output jumps from pi to -pi, derivative is 1.
        let f = |v: &DVector<f64>| DVector::from_vec(vec![wrap_angle(v[0])]);
        let x = DVector::from_vec(vec![std::f64::consts::PI]);
        let j = central_jacobian(f, &x, &[0], DEFAULT_STEP);
        assert!((j[(0, 0)] - 1.0).abs() < 1e-8, "{j}");
    }
}
