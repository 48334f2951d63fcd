//! numpy arrays in and out: named float64 columns with scalar broadcasting.
use crate::err;
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Reads equally long columns from array-likes (anything `numpy.asarray(x, float)`
/// accepts, 0-D or 1-D). A scalar or a length-1 array is repeated to the common
/// length. Errors name the parameter.
pub(crate) fn columns<const N: usize>(
    names: [&str; N],
    args: [&Bound<'_, PyAny>; N],
) -> PyResult<[Vec<f64>; N]> {
    let mut raw: Vec<Vec<f64>> = Vec::with_capacity(N);
    for (name, a) in names.iter().zip(args) {
        let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = a.extract().map_err(|e| {
            err(format!(
                "parameter `{name}`: expected a float array or a number: {e}"
            ))
        })?;
        let view = arr.as_array();
        if view.ndim() > 1 {
            return Err(err(format!(
                "parameter `{name}`: expected a number or a 1-D array, got shape {:?}",
                view.shape()
            )));
        }
        raw.push(view.iter().copied().collect());
    }
    // the common length is that of the first argument that is not a single value
    let n = raw.iter().map(Vec::len).find(|&l| l != 1).unwrap_or(1);
    for (name, v) in names.iter().zip(&raw) {
        if v.len() != 1 && v.len() != n {
            return Err(err(format!(
                "parameter `{name}` has {} elements, expected {n} (or a single value)",
                v.len()
            )));
        }
    }
    let mut out = raw.into_iter().map(|v| {
        if v.len() == 1 && n != 1 {
            vec![v[0]; n]
        } else {
            v
        }
    });
    Ok(std::array::from_fn(|_| out.next().expect("N columns")))
}

/// Reads an optional column; `None` is zeros (broadcast).
pub(crate) fn or_zero<'py>(py: Python<'py>, a: Option<&Bound<'py, PyAny>>) -> Bound<'py, PyAny> {
    match a {
        Some(a) => a.clone(),
        None => 0.0f64.into_pyobject(py).expect("a float").into_any(),
    }
}

/// A dict of named float64 arrays.
pub(crate) fn dict_of<'py>(
    py: Python<'py>,
    cols: Vec<(&str, Vec<f64>)>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in cols {
        d.set_item(k, v.into_pyarray(py))?;
    }
    Ok(d)
}
