//! The `slam` Python package's native module, `slam._slam` (PyO3, abi3 for CPython >= 3.9).
//!
//! Every function is a thin layer over the Rust crates: the numbers are the library's, bit
//! for bit. Errors are `slam.SlamError` (a `ValueError`) carrying the library's message
//! (`FILE:LINE: reason` for a bad input line, the variable for an indeterminate system); no
//! Rust panic crosses into Python, since every fallible call returns its error. Long solves
//! release the GIL, so other Python threads keep running.
//!
//! Arrays: a 2-D pose is `[x, y, theta]`; a 3-D pose `[x, y, z, qx, qy, qz, qw]` (the order
//! of g2o's `VERTEX_SE3:QUAT` and TUM files); information and covariance matrices are square
//! `float64` arrays in the variable's tangent order (`[x, y, theta]`; `[x, y, z, rx, ry, rz]`).

mod arrays;
mod graph;
mod metrics;
mod runs;

use pyo3::prelude::*;

pyo3::create_exception!(
    _slam,
    SlamError,
    pyo3::exceptions::PyValueError,
    "An input, model or problem the SLAM library refused; the message says what and where."
);

/// A library error as a Python `SlamError` with its message.
pub(crate) fn error(e: impl std::fmt::Display) -> PyErr {
    SlamError::new_err(e.to_string())
}

/// The module `slam._slam`; `slam/__init__.py` re-exports it.
#[pymodule]
fn _slam(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SlamError", m.py().get_type::<SlamError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    graph::register(m)?;
    runs::register(m)?;
    metrics::register(m)?;
    Ok(())
}
