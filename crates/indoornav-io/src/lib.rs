//! indoornav-io: everything that touches files. Log readers turn phone logs into
//! [`indoornav_core::Recording`]s; the site-map module reads and writes the SQLite site-map file.
//!
//! Readers never panic on bad input: every failure is a [`ReadError`] naming the file, and for malformed
//! content the line number and field.

pub mod error;
pub mod uji;

pub use error::ReadError;
