//! Conversions between numpy arrays and the library's poses, points and matrices, with an
//! error naming the argument and the shape it needs.

use nalgebra::DMatrix;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use slam::core::{Point2, Point3, Pose2, Pose3};

use crate::error;

/// The entries of a 1-D array, which must hold one of `lengths` finite numbers.
pub(crate) fn vector(what: &str, a: &PyReadonlyArray1<'_, f64>, lengths: &[usize]) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if !lengths.contains(&v.len()) {
        let want: Vec<String> = lengths.iter().map(usize::to_string).collect();
        return Err(error(format!(
            "{what}: needs {} numbers, got {}",
            want.join(" or "),
            v.len()
        )));
    }
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(error(format!("{what}: {bad} is not finite")));
    }
    Ok(v)
}

/// A square matrix of size `n`, finite.
pub(crate) fn square(what: &str, a: &PyReadonlyArray2<'_, f64>, n: usize) -> PyResult<DMatrix<f64>> {
    let shape = a.shape();
    if shape != [n, n] {
        return Err(error(format!("{what}: needs shape ({n}, {n}), got {shape:?}")));
    }
    let view = a.as_array();
    let m = DMatrix::from_fn(n, n, |r, c| view[[r, c]]);
    if let Some(bad) = m.iter().find(|x| !x.is_finite()) {
        return Err(error(format!("{what}: {bad} is not finite")));
    }
    Ok(m)
}

/// `[x, y, theta]`.
pub(crate) fn pose2(v: &[f64]) -> Pose2 {
    Pose2::new(v[0], v[1], v[2])
}

/// `[x, y, z, qx, qy, qz, qw]`; the quaternion is normalized, and a zero one refused.
pub(crate) fn pose3(what: &str, v: &[f64]) -> PyResult<Pose3> {
    Pose3::from_translation_quaternion(v[0], v[1], v[2], v[3], v[4], v[5], v[6])
        .ok_or_else(|| error(format!("{what}: the quaternion is zero")))
}

/// A 2-D pose as `[x, y, theta]`.
pub(crate) fn from_pose2(p: &Pose2) -> [f64; 3] {
    [p.x, p.y, p.theta]
}

/// A 3-D pose as `[x, y, z, qx, qy, qz, qw]`.
pub(crate) fn from_pose3(p: &Pose3) -> [f64; 7] {
    let t = p.translation;
    let q = p.rotation.into_inner();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

/// A 2-D point as `[x, y]`.
pub(crate) fn from_point2(p: &Point2) -> [f64; 2] {
    [p.x, p.y]
}

/// A 3-D point as `[x, y, z]`.
pub(crate) fn from_point3(p: &Point3) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// A 1-D numpy array.
pub(crate) fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// `rows` of equal length `width` as an `(n, width)` numpy array.
pub(crate) fn array2<'py>(py: Python<'py>, width: usize, flat: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows = flat.len() / width.max(1);
    Ok(Array2::from_shape_vec((rows, width), flat)
        .map_err(error)?
        .into_pyarray(py))
}

/// A matrix as a numpy array of its shape.
pub(crate) fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = (0..m.nrows())
        .flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)]))
        .collect();
    array2(py, m.ncols(), flat)
}
