//! The configuration as seen from Python: a resolved, validated `Config`, printable as TOML.

use pyo3::prelude::*;

use crate::errors::{core_err, ConfigError};

/// A resolved and validated configuration (defaults overlaid by a user file).
#[pyclass(name = "Config", module = "indoornav._core", frozen)]
#[derive(Clone)]
pub struct PyConfig {
    pub inner: indoornav_core::Config,
}

#[pymethods]
impl PyConfig {
    /// The compiled-in defaults.
    #[staticmethod]
    fn default() -> Self {
        PyConfig { inner: indoornav_core::Config::default() }
    }

    /// Defaults overlaid by TOML text; `source` names the text in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml(text: &str, source: &str) -> PyResult<Self> {
        indoornav_core::Config::from_toml_str(text, source).map(|inner| PyConfig { inner }).map_err(core_err)
    }

    /// Defaults overlaid by a TOML file.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        let text =
            std::fs::read_to_string(&path).map_err(|e| ConfigError::new_err(format!("{}: {e}", path.display())))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The resolved configuration as TOML.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    fn __repr__(&self) -> String {
        "<indoornav Config>".to_string()
    }
}

/// The compiled-in default configuration file, with its comments.
#[pyfunction]
fn default_config_toml() -> &'static str {
    indoornav_core::config::DEFAULT_TOML
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfig>()?;
    m.add_function(wrap_pyfunction!(default_config_toml, m)?)?;
    Ok(())
}
