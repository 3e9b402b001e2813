//! The engine's result types out to Python: anything serde can serialize becomes plain Python objects
//! (dicts, lists, floats with NaN kept, strings), so no binding hand-writes a dict per type.

use pyo3::prelude::*;

use crate::errors::InputError;

/// `value` as Python objects.
pub fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, value).map_err(|e| InputError::new_err(format!("marshalling a result: {e}")))
}
