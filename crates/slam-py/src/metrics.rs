//! Consistency metrics on numpy arrays: the normalized squared error of many errors at once
//! (NEES of estimates, NIS of innovations) and its chi-square acceptance bounds
//! (`slam::sim::metrics`, Bar-Shalom, Li & Kirubarajan 2001, section 5.4.2).

use nalgebra::{DMatrix, DVector};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike2, PyArrayLike3};
use pyo3::prelude::*;

use crate::error;

/// `e_i^T P_i^-1 e_i` for every row `e_i` of `errors` (n, k) and matrix `P_i` of
/// `covariances` (n, k, k): the NEES when `e` is an estimation error and `P` its
/// covariance, the NIS when `e` is an innovation and `P` its covariance `S`. A `P_i` that
/// is not positive definite is an error naming `i`.
#[pyfunction]
fn normalized_squared_error<'py>(
    py: Python<'py>,
    errors: PyArrayLike2<'py, f64, AllowTypeChange>,
    covariances: PyArrayLike3<'py, f64, AllowTypeChange>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (e, p) = (errors.as_array(), covariances.as_array());
    let (n, k) = e.dim();
    if p.shape() != [n, k, k] {
        return Err(error(format!(
            "covariances: needs shape ({n}, {k}, {k}) for errors of shape ({n}, {k}), got {:?}",
            p.shape()
        )));
    }
    let values = (0..n)
        .map(|i| {
            let ei = DVector::from_fn(k, |r, _| e[[i, r]]);
            let pi = DMatrix::from_fn(k, k, |r, c| p[[i, r, c]]);
            slam::sim::metrics::normalized_squared_error(&ei, &pi).map_err(|err| error(format!("row {i}: {err}")))
        })
        .collect::<PyResult<Vec<f64>>>()?;
    Ok(PyArray1::from_vec(py, values))
}

/// The two-sided `confidence` interval `(lower, upper)` of the average of `runs`
/// independent normalized squared errors of dimension `dof` (`runs * average ~
/// chi^2(runs * dof)`).
#[pyfunction]
#[pyo3(signature = (dof, runs, confidence = 0.95))]
fn chi_square_bounds(dof: usize, runs: usize, confidence: f64) -> PyResult<(f64, f64)> {
    let b = slam::sim::metrics::ChiSquareBounds::new(dof, runs, confidence).map_err(error)?;
    Ok((b.lower, b.upper))
}

/// Add this module's functions to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(normalized_squared_error, m)?)?;
    m.add_function(wrap_pyfunction!(chi_square_bounds, m)?)?;
    Ok(())
}
