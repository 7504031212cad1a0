//! Checks of the noise matrices a step uses.

use nalgebra::{DMatrix, Matrix2};

use crate::error::{EkfError, Result};

/// Relative tolerance of the symmetry and eigenvalue checks.
const TOLERANCE: f64 = 1e-9;

/// Check that `m` is finite, symmetric and positive semi-definite (a control noise may be
/// zero in some components, e.g. a heading that a translation never changes).
pub(crate) fn check_semidefinite(what: impl Fn() -> String, m: &DMatrix<f64>) -> Result<()> {
    let fail = |detail: String| EkfError::NotPositiveDefinite {
        what: what(),
        kind: "semi-",
        detail,
    };
    if let Some(v) = m.iter().find(|v| !v.is_finite()) {
        return Err(fail(format!("entry {v} is not finite")));
    }
    let scale = m.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    for r in 0..m.nrows() {
        for c in 0..r {
            if (m[(r, c)] - m[(c, r)]).abs() > TOLERANCE * scale {
                return Err(fail(format!("not symmetric at ({r}, {c})")));
            }
        }
    }
    let min = m.clone().symmetric_eigenvalues().min();
    if min < -TOLERANCE * scale {
        return Err(fail(format!("eigenvalue {min} < 0")));
    }
    Ok(())
}

/// Check that a measurement noise `R` is finite, symmetric and positive definite.
pub(crate) fn check_definite(what: impl Fn() -> String, r: &Matrix2<f64>) -> Result<()> {
    let ok = r.iter().all(|v| v.is_finite())
        && (r[(0, 1)] - r[(1, 0)]).abs() <= TOLERANCE * r.abs().max().max(1e-300)
        && r[(0, 0)] > 0.0
        && r.determinant() > 0.0;
    if ok {
        Ok(())
    } else {
        Err(EkfError::NotPositiveDefinite {
            what: what(),
            kind: "",
            detail: format!("{r:?}"),
        })
    }
}
