//! indoornav-io: everything that touches files. Log readers turn phone logs into
//! [`indoornav_core::Recording`]s; the site-map module reads and writes the SQLite site-map file.
//!
//! Readers never panic on bad input: every failure is a [`ReadError`] naming the file, and for malformed
//! content the line number and field.
//!
//! Formats (documented in `docs/formats/`): Microsoft Indoor Location Competition 2.0 path files
//! ([`ilc`]), IPIN / GetSensorData logfiles ([`ipin`]) and indoornav's canonical CSV directory
//! ([`canonical`]). Any of the two text formats may be gzip-compressed; the content, never the file name,
//! decides the format.

pub mod canonical;
mod checks;
pub mod detect;
pub mod error;
pub mod geo;
pub mod ilc;
pub mod ipin;
pub mod plan;
pub mod sitemap_file;
mod source;
pub mod uji;

use std::path::{Path, PathBuf};

pub use canonical::write_canonical;
pub use detect::{detect_format, list_logs};
pub use error::ReadError;
pub use indoornav_core::config::ReaderConfig;
pub use indoornav_core::recording::SourceFormat;
use indoornav_core::Recording;
pub use plan::{plan_polygons_for, read_ilc_plan_polygons};
pub use sitemap_file::{read_site_map, read_site_map_bytes, write_site_map, SiteMapError};

/// How to read a log.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadOptions {
    /// Strict: the first malformed line is an error. Lenient: malformed lines are skipped and counted by
    /// reason in `ReadStats::skipped`.
    pub strict: bool,
    /// The format to read as; `None` detects it from the content.
    pub format: Option<SourceFormat>,
    /// The `[reader]` configuration.
    pub reader: ReaderConfig,
}

impl Default for ReadOptions {
    /// Strict, format detected, the default `[reader]` configuration.
    fn default() -> Self {
        ReadOptions { strict: true, format: None, reader: indoornav_core::Config::default().reader }
    }
}

/// Reads one recording: a log file (plain or gzip) or a canonical directory.
pub fn read_recording(path: &Path, opts: &ReadOptions) -> Result<Recording, ReadError> {
    let detected = detect_format(path);
    let format = match (opts.format, detected) {
        (Some(SourceFormat::Memory), _) => {
            return Err(ReadError::UnknownFormat {
                path: path.to_path_buf(),
                reason: "`memory` is not a file format".into(),
            })
        }
        (Some(asked), Ok(found)) if asked != found => {
            return Err(ReadError::UnknownFormat {
                path: path.to_path_buf(),
                reason: format!("asked to read it as {}, but its content is {}", asked.name(), found.name()),
            })
        }
        (Some(asked), Ok(_)) => asked,
        (Some(asked), Err(ReadError::UnknownFormat { reason, .. })) => {
            return Err(ReadError::UnknownFormat {
                path: path.to_path_buf(),
                reason: format!("asked to read it as {}, but {reason}", asked.name()),
            })
        }
        (_, Err(e)) => return Err(e),
        (None, Ok(found)) => found,
    };
    match format {
        SourceFormat::Canonical => canonical::read(path, opts),
        SourceFormat::Ilc2020 | SourceFormat::Ipin => {
            let bytes = source::load(path)?;
            if source::strip_bom(&bytes).iter().all(|b| b.is_ascii_whitespace()) {
                return Err(ReadError::Empty { path: path.to_path_buf() });
            }
            if format == SourceFormat::Ilc2020 {
                ilc::read(path, &bytes, opts)
            } else {
                ipin::read(path, &bytes, opts)
            }
        }
        SourceFormat::Memory => unreachable_memory(path),
    }
}

/// Reads a log held in memory (plain text or gzip). `path` only names it in errors and metadata (and is where
/// the ILC floor plan or the IPIN `.cal` would be looked for). The canonical format is a directory and cannot
/// be read this way.
pub fn read_bytes(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Recording, ReadError> {
    let owned;
    let bytes = if source::is_gzip(bytes) {
        owned = source::gunzip(path, bytes)?;
        &owned[..]
    } else {
        bytes
    };
    if source::strip_bom(bytes).iter().all(|b| b.is_ascii_whitespace()) {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    }
    let found = detect::sniff_text(&bytes[..bytes.len().min(16 * 1024)]);
    let format = match (opts.format, found) {
        (Some(asked), Some(found)) if asked != found => {
            return Err(ReadError::UnknownFormat {
                path: path.to_path_buf(),
                reason: format!("asked to read it as {}, but its content is {}", asked.name(), found.name()),
            })
        }
        (_, Some(found)) => found,
        (_, None) => {
            return Err(ReadError::UnknownFormat {
                path: path.to_path_buf(),
                reason: "neither a Microsoft ILC 2.0 path file nor an IPIN / GetSensorData logfile".into(),
            })
        }
    };
    match format {
        SourceFormat::Ilc2020 => ilc::read(path, bytes, opts),
        SourceFormat::Ipin => ipin::read(path, bytes, opts),
        _ => unreachable_memory(path),
    }
}

#[cold]
fn unreachable_memory(path: &Path) -> Result<Recording, ReadError> {
    Err(ReadError::UnknownFormat { path: path.to_path_buf(), reason: "`memory` is not a file format".into() })
}

/// Reads every log at each path (a directory means every log in it, sorted), stopping at the first error.
pub fn read_many(paths: &[PathBuf], opts: &ReadOptions) -> Result<Vec<Recording>, ReadError> {
    let mut out = Vec::new();
    for p in paths {
        for log in list_logs(p)? {
            out.push(read_recording(&log, opts)?);
        }
    }
    Ok(out)
}
