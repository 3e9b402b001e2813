//! Errors of the readers and the site-map file.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// Why a file could not be read.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReadError {
    /// The operating system refused (missing file, permissions, ...).
    #[error("{}: {reason}", path.display())]
    Io { path: PathBuf, reason: String },

    /// A line or field that does not parse. `line` is 1-based.
    #[error("{}:{line}: {field}: {reason}", path.display())]
    Malformed { path: PathBuf, line: u64, field: String, reason: String },

    /// The file is empty or holds no records.
    #[error("{}: empty file (no records)", path.display())]
    Empty { path: PathBuf },

    /// The file ends in the middle of a record (e.g. a cut-off last line or gzip stream). `line` is the
    /// 1-based line that is cut off, when the cut is inside a line.
    #[error("{}{}: truncated: {reason}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Truncated { path: PathBuf, line: Option<u64>, reason: String },

    /// The content is not any format indoornav reads, or not the format that was asked for.
    #[error("{}: not a recognised log format: {reason}", path.display())]
    UnknownFormat { path: PathBuf, reason: String },

    /// A directory was given but holds no log files.
    #[error("{}: no log files found", path.display())]
    NoLogs { path: PathBuf },

    /// The recording read fine line by line but breaks an invariant as a whole.
    #[error("{}: {source}", path.display())]
    Invalid { path: PathBuf, source: indoornav_core::Error },
}

impl ReadError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            ReadError::Io { path, .. }
            | ReadError::Malformed { path, .. }
            | ReadError::Empty { path }
            | ReadError::Truncated { path, .. }
            | ReadError::UnknownFormat { path, .. }
            | ReadError::NoLogs { path }
            | ReadError::Invalid { path, .. } => path,
        }
    }

    /// The 1-based line number, for errors about one line.
    pub fn line(&self) -> Option<u64> {
        match self {
            ReadError::Malformed { line, .. } => Some(*line),
            ReadError::Truncated { line, .. } => *line,
            _ => None,
        }
    }

    /// The field a malformed line failed on.
    pub fn field(&self) -> Option<&str> {
        match self {
            ReadError::Malformed { field, .. } => Some(field),
            _ => None,
        }
    }

    /// The reason alone, without the path, line and field.
    pub fn reason(&self) -> String {
        match self {
            ReadError::Io { reason, .. }
            | ReadError::Malformed { reason, .. }
            | ReadError::UnknownFormat { reason, .. } => reason.clone(),
            ReadError::Truncated { reason, .. } => format!("truncated: {reason}"),
            ReadError::Empty { .. } => "empty file (no records)".to_string(),
            ReadError::NoLogs { .. } => "no log files found".to_string(),
            ReadError::Invalid { source, .. } => source.to_string(),
        }
    }

    /// Builds an I/O error from a `std::io::Error`.
    pub fn io(path: &Path, err: &std::io::Error) -> Self {
        ReadError::Io { path: path.to_path_buf(), reason: err.to_string() }
    }
}
