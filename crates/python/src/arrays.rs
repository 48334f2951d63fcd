//! numpy arrays in and out: named float64 columns with scalar broadcasting.
use crate::err;
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn};
use pyo3::exceptions::PyTypeError;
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
        check_real(name, a)?;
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

/// Refuses what is not a real number or an array of them, with `TypeError` naming the
/// parameter: `None`, strings (numeric or not), booleans, complex numbers, and arrays
/// (or sequences) whose numpy dtype is not integer or floating point (complex, object,
/// string, bool). Numbers are never guessed from text, an imaginary part is never
/// dropped and `None` never becomes NaN.
pub(crate) fn check_real(name: &str, a: &Bound<'_, PyAny>) -> PyResult<()> {
    let refuse = |what: String| {
        PyTypeError::new_err(format!(
            "parameter `{name}`: expected a real number or an array of real numbers, got {what}"
        ))
    };
    if a.is_none() {
        return Err(refuse("None".into()));
    }
    let np = a.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (a,))
        .map_err(|_| refuse("a value numpy cannot read as an array".into()))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    match kind.as_str() {
        "i" | "u" | "f" => Ok(()),
        _ => {
            let dtype = arr.getattr("dtype")?.str()?.to_string();
            Err(refuse(format!("{} (dtype {dtype})", a.get_type().name()?)))
        }
    }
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
