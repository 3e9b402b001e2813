//! Typed errors of the engine. The Python bindings map each variant to its own exception class.

use thiserror::Error;

/// Result type of the engine.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything the engine can refuse, each with enough context to act on.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A configuration key is unknown, missing, of the wrong type or out of range. `key` is the dotted path
    /// (`attitude.gyro_bias_tau_s`).
    #[error("configuration: {key}: {reason}")]
    Config { key: String, reason: String },

    /// Input data that breaks an invariant the engine relies on (time order, finite values, lengths).
    #[error("invalid input: {what}: {reason}")]
    InvalidInput { what: String, reason: String },

    /// The data is valid but not enough for the requested computation (too short, too few points).
    #[error("insufficient data: {what}: {reason}")]
    InsufficientData { what: String, reason: String },

    /// A site map that does not belong to the log it is asked to position (another site, other floors, none
    /// of the log's access points); `crate::sitecheck`.
    #[error("site map of another site: the map is of `{map_site}`, the log of `{log_site}`: {reason}")]
    ForeignMap { map_site: String, log_site: String, reason: String },

    /// A strategy name that the engine does not know.
    #[error("unknown strategy `{name}`; known strategies: {known}")]
    UnknownStrategy { name: String, known: String },
}

impl Error {
    /// Shorthand for [`Error::Config`].
    pub fn config(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Config { key: key.into(), reason: reason.into() }
    }

    /// Shorthand for [`Error::InvalidInput`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidInput { what: what.into(), reason: reason.into() }
    }

    /// Shorthand for [`Error::InsufficientData`].
    pub fn insufficient(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InsufficientData { what: what.into(), reason: reason.into() }
    }
}
