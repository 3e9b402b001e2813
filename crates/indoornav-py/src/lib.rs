//! PyO3 bindings: the private native module `indoornav._core`. The public, typed API is the Python package
//! `indoornav`, which wraps these functions; see `python/indoornav/_core.pyi` for the signatures.
//!
//! Rules: no panic crosses this boundary (every engine or reader error becomes a Python exception of the
//! matching class), long computations release the GIL, and arrays go out as numpy arrays.

use pyo3::prelude::*;

mod arrays;
mod attitude;
mod config;
mod errors;
mod fusion;
mod io;
mod magnetic;
mod marshal;
mod pdr;
mod recording;
mod sitemap;
mod survey;
mod trajectory;
mod wifi;

/// The native module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", indoornav_core::VERSION)?;
    errors::register(m)?;
    config::register(m)?;
    recording::register(m)?;
    sitemap::register(m)?;
    survey::register(m)?;
    io::register(m)?;
    attitude::register(m)?;
    magnetic::register(m)?;
    wifi::register(m)?;
    pdr::register(m)?;
    fusion::register(m)?;
    Ok(())
}
