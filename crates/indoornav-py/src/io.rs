//! Reading logs and writing the canonical format, from Python. Reading releases the GIL.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::config::PyConfig;
use crate::errors::read_err;
use crate::recording::PyRecording;
use indoornav_io::{ReadOptions, SourceFormat};

fn options(format: Option<&str>, strict: bool, config: Option<&Bound<'_, PyConfig>>) -> PyResult<ReadOptions> {
    let format = match format {
        None => None,
        Some(name) => Some(SourceFormat::from_name(name).filter(|f| *f != SourceFormat::Memory).ok_or_else(|| {
            PyValueError::new_err(format!("unknown format {name:?}; known: ilc2020, ipin, canonical"))
        })?),
    };
    let reader = match config {
        Some(c) => c.get().inner.reader.clone(),
        None => indoornav_core::Config::default().reader,
    };
    Ok(ReadOptions { strict, format, reader })
}

/// Reads one recording (a log file, plain or gzip, or a canonical directory).
#[pyfunction]
#[pyo3(signature = (path, format = None, strict = true, config = None))]
fn read_recording(
    py: Python<'_>,
    path: PathBuf,
    format: Option<&str>,
    strict: bool,
    config: Option<&Bound<'_, PyConfig>>,
) -> PyResult<PyRecording> {
    let opts = options(format, strict, config)?;
    let rec = py.detach(|| indoornav_io::read_recording(&path, &opts)).map_err(read_err)?;
    Ok(PyRecording::new(rec))
}

/// The logs at a path: the file itself, or every log found under a directory, sorted.
#[pyfunction]
fn list_logs(py: Python<'_>, path: PathBuf) -> PyResult<Vec<String>> {
    let logs = py.detach(|| indoornav_io::list_logs(&path)).map_err(read_err)?;
    Ok(logs.into_iter().map(|p| p.display().to_string()).collect())
}

/// Writes a recording as a canonical directory.
#[pyfunction]
fn write_canonical(py: Python<'_>, rec: &Bound<'_, PyRecording>, dir: PathBuf) -> PyResult<()> {
    let inner = rec.get().inner.clone();
    py.detach(|| indoornav_io::write_canonical(&inner, &dir)).map_err(read_err)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(list_logs, m)?)?;
    m.add_function(wrap_pyfunction!(write_canonical, m)?)?;
    Ok(())
}
