//! indoornav-core: the estimation engine.
//!
//! Pure Rust: no I/O, no globals, no Python types, deterministic. Everything here takes data in and gives
//! data (with diagnostics) out; readers and the site-map file live in `indoornav-io`, the Python bindings in
//! `indoornav-py`.
//!
//! Conventions (see `docs/conventions.md`): positions in a site-local east-north-up frame in metres; heading
//! clockwise from north in radians; Hamilton quaternions, w first, rotating device to navigation frame; the
//! device frame is Android's (x right, y to the top of the phone, z out of the screen); SI units inside, the
//! unit in every name.

pub mod attitude;
pub mod config;
pub mod dtw;
pub mod error;
pub mod filter;
pub mod floor;
pub mod frames;
pub mod fusion;
pub mod grid;
pub mod magnetic;
pub mod pdr;
pub mod plausibility;
pub mod qc;
pub mod random;
pub mod recording;
pub mod sitecheck;
pub mod sitemap;
pub mod stats;
pub mod survey;
pub mod trajectory;
pub mod units;
pub mod validate;
pub mod walkable;
pub mod wifi;

pub use config::Config;
pub use error::{Error, Result};
pub use recording::Recording;

/// Version of the engine, written into site maps and reports.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
