//! Exception classes and the mapping from engine and reader errors.
//!
//! Hierarchy: `IndoornavError` is the base; `ConfigError`, `ReadError`, `InputError`, `InsufficientDataError`
//! and `StrategyError` derive from it; `ForeignMapError` (a site map of another site) from `InputError`. `ReadError` carries `path`, `line` and `field` attributes.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(_core, IndoornavError, PyException, "Base class of every indoornav error.");
create_exception!(_core, ConfigError, IndoornavError, "A configuration key is unknown, mistyped or out of range.");
create_exception!(_core, ReadError, IndoornavError, "A log or map file could not be read (has path, line, field).");
create_exception!(_core, InputError, IndoornavError, "Input data breaks an invariant (time order, finite values).");
create_exception!(_core, InsufficientDataError, IndoornavError, "Valid data, but not enough for the computation.");
create_exception!(_core, StrategyError, IndoornavError, "An unknown strategy name or an invalid strategy setup.");
create_exception!(_core, ForeignMapError, InputError, "A site map of another site or floor than the log's.");

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("IndoornavError", py.get_type::<IndoornavError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("ReadError", py.get_type::<ReadError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("InsufficientDataError", py.get_type::<InsufficientDataError>())?;
    m.add("StrategyError", py.get_type::<StrategyError>())?;
    m.add("ForeignMapError", py.get_type::<ForeignMapError>())?;
    Ok(())
}

/// Maps an engine error to its exception class.
pub fn core_err(e: indoornav_core::Error) -> PyErr {
    use indoornav_core::Error as E;
    let msg = e.to_string();
    match e {
        E::Config { .. } => ConfigError::new_err(msg),
        E::InvalidInput { .. } => InputError::new_err(msg),
        E::InsufficientData { .. } => InsufficientDataError::new_err(msg),
        E::UnknownStrategy { .. } => StrategyError::new_err(msg),
        E::ForeignMap { .. } => ForeignMapError::new_err(msg),
    }
}

/// Maps a reader error to `ReadError` with `path`, `line`, `field` and `reason` attributes.
pub fn read_err(e: indoornav_io::ReadError) -> PyErr {
    Python::attach(|py| {
        let err = ReadError::new_err(e.to_string());
        let value = err.value(py);
        // Attribute setting on a fresh exception instance cannot fail in practice; ignore if it does.
        let _ = value.setattr("path", e.path().display().to_string());
        let _ = value.setattr("line", e.line());
        let _ = value.setattr("field", e.field().map(str::to_string));
        let _ = value.setattr("reason", e.reason());
        err
    })
}
