//! Tables in and out: a dict of arrays or a pandas DataFrame where columns are taken,
//! a DataFrame back when one came in. pandas is optional: without it installed (or
//! imported) nothing here imports it, and dicts work alone.
use crate::arrays::columns;
use crate::err;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyMapping};

/// Columns by name from a dict of arrays or a DataFrame.
pub(crate) struct TableArg<'py> {
    /// What names it in messages and in the data field of a model: `<DataFrame>` or
    /// `<dict>`.
    pub name: String,
    obj: Bound<'py, PyAny>,
    /// The DataFrame's index, when a DataFrame came in (results carry it back).
    pub index: Option<Bound<'py, PyAny>>,
}

/// Whether `obj` is a pandas DataFrame (without importing pandas: an object can only
/// be one when pandas is already imported).
pub(crate) fn is_frame(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    let modules = obj.py().import("sys")?.getattr("modules")?;
    // absent, or blocked (None), or a stand-in without DataFrame: not a DataFrame
    let Ok(frame) = modules
        .get_item("pandas")
        .and_then(|pd| pd.getattr("DataFrame"))
    else {
        return Ok(false);
    };
    obj.is_instance(&frame)
}

/// `obj` as a table, when it is a dict (any mapping) or a DataFrame; `None` otherwise.
pub(crate) fn table_of<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Option<TableArg<'py>>> {
    if is_frame(obj)? {
        return Ok(Some(TableArg {
            name: "<DataFrame>".into(),
            obj: obj.clone(),
            index: Some(obj.getattr("index")?),
        }));
    }
    if obj.cast::<PyMapping>().is_ok() || obj.cast::<PyDict>().is_ok() {
        return Ok(Some(TableArg {
            name: "<dict>".into(),
            obj: obj.clone(),
            index: None,
        }));
    }
    Ok(None)
}

impl<'py> TableArg<'py> {
    /// Whether the table has column `name`.
    pub fn has(&self, name: &str) -> PyResult<bool> {
        self.obj.contains(name)
    }

    /// The column `name` (as given, not converted).
    pub fn column(&self, param: &str, name: &str) -> PyResult<Bound<'py, PyAny>> {
        if !self.has(name)? {
            return Err(err(format!(
                "parameter `{param}`: the table ({}) has no column `{name}`",
                self.name
            )));
        }
        let c = self.obj.get_item(name)?;
        // a pandas column as its numpy values (a Series of an extension dtype is
        // refused by the type check like any other non-real array)
        if self.index.is_some() {
            return c.getattr("to_numpy")?.call0();
        }
        Ok(c)
    }

    /// Float columns by name, with the checks (and messages) of array arguments.
    pub fn columns<const N: usize>(
        &self,
        param: &str,
        names: [&str; N],
    ) -> PyResult<[Vec<f64>; N]> {
        let cols: Vec<Bound<'py, PyAny>> = names
            .iter()
            .map(|n| self.column(param, n))
            .collect::<PyResult<_>>()?;
        let args: [&Bound<'py, PyAny>; N] = std::array::from_fn(|k| &cols[k]);
        columns(names, args)
    }

    /// The result `d` (a dict of arrays) as a DataFrame with this table's index when a
    /// DataFrame came in, else as it is.
    pub fn result(&self, d: Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
        match &self.index {
            Some(index) => frame(d, Some(index)),
            None => Ok(d.into_any()),
        }
    }
}

/// A DataFrame of the dict `d` (pandas must be installed: else `ImportError` saying so).
pub(crate) fn frame<'py>(
    d: Bound<'py, PyDict>,
    index: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = d.py();
    let pd = py.import("pandas").map_err(|_| {
        pyo3::exceptions::PyImportError::new_err("a DataFrame needs pandas (pip install pandas)")
    })?;
    let kw = PyDict::new(py);
    if let Some(i) = index {
        kw.set_item("index", i)?;
    }
    pd.getattr("DataFrame")?.call((d,), Some(&kw))
}

/// The argument of the functions that take columns either one by one or as one table
/// in the first parameter: the table when `first` is a table and every other column
/// argument is `None`.
pub(crate) fn table_in_first<'py>(
    first: &Bound<'py, PyAny>,
    others: &[Option<&Bound<'py, PyAny>>],
) -> PyResult<Option<TableArg<'py>>> {
    match table_of(first)? {
        Some(t) if others.iter().all(|o| o.is_none_or(|o| o.is_none())) => Ok(Some(t)),
        Some(_) => Err(err(
            "a table (dict of arrays or DataFrame) in the first parameter takes every column from it: leave the other column parameters out",
        )),
        None => Ok(None),
    }
}

/// A required column parameter that may be left out when a table is given.
pub(crate) fn required<'a, 'py>(
    name: &str,
    a: Option<&'a Bound<'py, PyAny>>,
) -> PyResult<&'a Bound<'py, PyAny>> {
    a.ok_or_else(|| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "missing parameter `{name}` (or give a table of columns, a dict of arrays or a DataFrame, as the first parameter)"
        ))
    })
}
