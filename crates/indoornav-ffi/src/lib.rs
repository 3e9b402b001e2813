//! indoornav-ffi: a C ABI over indoornav's streaming engine, for apps (Android through the Java binding in
//! `bindings/java`, iOS through a Swift module map; docs/embedding.md).
//!
//! The header `include/indoornav.h` is generated from this crate by cbindgen (`scripts/gen_header.sh`) and
//! checked in; CI regenerates it and fails on a difference.
//!
//! Rules of the interface:
//! - every function returns an `int32_t` status (`INDOORNAV_OK`, `INDOORNAV_DONE`, or a negative
//!   `INDOORNAV_ERR_*`), except the version and message getters; a failed call stores a readable message
//!   for the calling thread (`indoornav_last_error_message`);
//! - handles are opaque and checked: NULL, freed, foreign or wrong-kind handles are error codes;
//! - no panic crosses the boundary (every body runs under `catch_unwind`);
//! - structs passed by pointer start with `struct_size` and only ever grow at the end.

#![allow(non_camel_case_types)]
// Every unsafe block says why it is sound.
#![warn(clippy::undocumented_unsafe_blocks)]

mod engine;
mod handles;
mod log;
mod map;
mod status;
mod types;

use std::ffi::{c_char, CStr};
use std::path::Path;
use std::sync::{Arc, Mutex};

use indoornav_core::fusion::{Engine, Strategy};
use indoornav_core::Config;

use crate::engine::{c_start_pose, start_pose, EngineObj};
use crate::handles::Object;
use crate::log::LogObj;
use crate::map::{MapObj, Prepared};
pub use crate::status::*;
use crate::status::{guard, Failure, Res};
pub use crate::types::*;

/// Version of this interface: raised when a function or struct changes in a way that is not an addition
/// at the end. A program checks it against the `INDOORNAV_ABI_VERSION` of its header.
pub const INDOORNAV_ABI_VERSION: u32 = 1;

/// Opaque handle of a site map.
pub struct indoornav_site_map {
    _opaque: [u8; 0],
}

/// Opaque handle of an engine.
pub struct indoornav_engine {
    _opaque: [u8; 0],
}

/// Opaque handle of a recorded log opened as a stream of events.
pub struct indoornav_log {
    _opaque: [u8; 0],
}

// --- helpers ------------------------------------------------------------------------------------------------

fn id<T>(h: *const T) -> usize {
    h.addr()
}

fn handle<T>(id: usize) -> *mut T {
    std::ptr::without_provenance_mut(id)
}

/// A required C string argument.
///
/// # Safety
/// `p` is NULL or a NUL-terminated string that stays valid for the call.
unsafe fn text<'a>(what: &str, p: *const c_char) -> Res<&'a str> {
    if p.is_null() {
        return Err(Failure::invalid(format!("{what} is NULL")));
    }
    // SAFETY: non-NULL and NUL-terminated (the caller's contract).
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|_| Failure::invalid(format!("{what} is not UTF-8 text")))
}

/// An optional C string argument (NULL: none).
///
/// # Safety
/// As [`text`].
unsafe fn opt_text<'a>(what: &str, p: *const c_char) -> Res<Option<&'a str>> {
    if p.is_null() {
        return Ok(None);
    }
    // SAFETY: as the caller's contract.
    unsafe { text(what, p) }.map(Some)
}

fn config_of(toml: Option<&str>) -> Res<Config> {
    // The defaults are parsed from the embedded TOML: once per process, not per engine.
    static DEFAULTS: std::sync::LazyLock<Config> = std::sync::LazyLock::new(Config::default);
    let cfg = match toml {
        Some(t) => Config::from_toml_str(t, "<config>")?,
        None => DEFAULTS.clone(),
    };
    cfg.validate()?;
    Ok(cfg)
}

/// Clears an output handle pointer, refusing NULL.
///
/// # Safety
/// `out` is NULL or valid for a write.
unsafe fn clear_out<T>(what: &str, out: *mut *mut T) -> Res<()> {
    if out.is_null() {
        return Err(Failure::invalid(format!("{what} is NULL")));
    }
    // SAFETY: non-NULL and writable (the caller's contract).
    unsafe { out.write(std::ptr::null_mut()) };
    Ok(())
}

fn with_engine(h: *mut indoornav_engine, f: impl FnOnce(&mut EngineObj) -> Res<i32>) -> Res<i32> {
    handles::with_engine(id(h), f)
}

fn with_log(h: *mut indoornav_log, f: impl FnOnce(&mut LogObj) -> Res<i32>) -> Res<i32> {
    handles::with_log(id(h), f)
}

// --- versions and errors --------------------------------------------------------------------------------------

/// The interface version of the library (`INDOORNAV_ABI_VERSION` of the header it was built with).
#[no_mangle]
pub extern "C" fn indoornav_abi_version() -> u32 {
    INDOORNAV_ABI_VERSION
}

/// The library's version, e.g. `"0.1.0"`. Static storage.
#[no_mangle]
pub extern "C" fn indoornav_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// The message of the newest failed call on the calling thread (`""` before any): what failed and why,
/// with the file, line and field for a reader error. Valid until the next failed call on this thread;
/// successful calls leave it as it is.
#[no_mangle]
pub extern "C" fn indoornav_last_error_message() -> *const c_char {
    status::last_error_ptr()
}

/// The name of a status code (`"INDOORNAV_ERR_NULL_HANDLE"`), `"unknown"` for others. Static storage.
#[no_mangle]
pub extern "C" fn indoornav_status_name(status: i32) -> *const c_char {
    status::status_name(status).as_ptr()
}

/// The name of the engine's strategy number `index` (0, 1, ... in the thesis's order: `"dr"`, ...,
/// `"dr+wifi+mm@dr+wifi"`, ...), NULL past the last. Static storage.
#[no_mangle]
pub extern "C" fn indoornav_strategy_name(index: usize) -> *const c_char {
    static NAMES: std::sync::LazyLock<Vec<std::ffi::CString>> =
        std::sync::LazyLock::new(|| Strategy::ALL.iter().map(|s| c_string(s.name())).collect());
    NAMES.get(index).map_or(std::ptr::null(), |c| c.as_ptr())
}

// --- site maps ------------------------------------------------------------------------------------------------

/// Opens a site map file (`indoornav survey --out SITE.db`). On success `*out` is the handle, else NULL.
/// Errors: `INDOORNAV_ERR_IO` (missing, unreadable), `INDOORNAV_ERR_FORMAT` (not a site map, newer schema,
/// damaged).
///
/// # Safety
/// `path` is a NUL-terminated UTF-8 string; `out` is valid for a write.
#[no_mangle]
pub unsafe extern "C" fn indoornav_site_map_open(path: *const c_char, out: *mut *mut indoornav_site_map) -> i32 {
    guard("indoornav_site_map_open", || {
        // SAFETY: the caller's contract.
        unsafe { clear_out("out", out)? };
        // SAFETY: the caller's contract.
        let path = unsafe { text("path", path)? };
        let m = MapObj::open(Path::new(path))?;
        let h = handles::insert(Object::Map(Arc::new(m)));
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle(h)) };
        Ok(INDOORNAV_OK)
    })
}

/// Opens a site map from the bytes of a site-map file (an app's bundled asset), without a temporary file.
/// The bytes are copied; the caller may free them on return.
///
/// # Safety
/// `bytes` is valid for `len` bytes (or NULL with `len` 0); `out` is valid for a write.
#[no_mangle]
pub unsafe extern "C" fn indoornav_site_map_open_bytes(
    bytes: *const u8,
    len: usize,
    out: *mut *mut indoornav_site_map,
) -> i32 {
    guard("indoornav_site_map_open_bytes", || {
        // SAFETY: the caller's contract.
        unsafe { clear_out("out", out)? };
        if bytes.is_null() && len > 0 {
            return Err(Failure::invalid("bytes is NULL"));
        }
        let data: &[u8] = if len == 0 {
            &[]
        } else {
            // SAFETY: non-NULL and valid for `len` bytes (the caller's contract).
            unsafe { std::slice::from_raw_parts(bytes, len) }
        };
        let m = MapObj::from_bytes(data)?;
        let h = handles::insert(Object::Map(Arc::new(m)));
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle(h)) };
        Ok(INDOORNAV_OK)
    })
}

/// What the site map holds.
///
/// # Safety
/// `out` points to an `indoornav_site_map_info` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_site_map_get_info(
    map: *const indoornav_site_map,
    out: *mut indoornav_site_map_info,
) -> i32 {
    guard("indoornav_site_map_get_info", || {
        let m = handles::map(id(map))?;
        // SAFETY: the caller's contract.
        unsafe { write_out("out", out, &m.info())? };
        Ok(INDOORNAV_OK)
    })
}

/// Frees a site map. Engines made from it keep what they need and go on. NULL is accepted (nothing
/// happens); a handle freed already is `INDOORNAV_ERR_INVALID_HANDLE`.
#[no_mangle]
pub extern "C" fn indoornav_site_map_free(map: *mut indoornav_site_map) -> i32 {
    guard("indoornav_site_map_free", || {
        handles::remove(id(map), handles::Kind::Map)?;
        Ok(INDOORNAV_OK)
    })
}

// --- engines ----------------------------------------------------------------------------------------------------

/// Creates an engine for one walk.
///
/// - `map`: the site map, or NULL for strategies that need none (`dr` from a known start).
/// - `strategy`: a strategy name (`"dr+wifi+mm@dr+wifi"`, `"dr"`, ...; `indoornav_strategy_name`).
/// - `config_toml`: NULL for the defaults, or TOML text overriding some keys of `configs/default.toml`.
/// - `start`: a known start pose, or NULL when none is known: the engine then starts itself from WiFi
///   (the Kalman strategies once a fit of several fixes holds, `pf` at the first usable scan with the
///   site's compass and walkable space), as `indoornav locate --init none`; that needs a map with WiFi
///   reference points, for `dr` too.
///
/// Errors: `INDOORNAV_ERR_UNKNOWN_STRATEGY`, `INDOORNAV_ERR_CONFIG`, `INDOORNAV_ERR_INSUFFICIENT_DATA`
/// (a WiFi strategy or a start with no known pose on a map without WiFi reference points), `INDOORNAV_ERR_INVALID_ARGUMENT`
/// (a start pose that is not finite).
///
/// # Safety
/// `strategy` is a NUL-terminated string; `config_toml` is NULL or one; `start` is NULL or points to an
/// `indoornav_start_pose` whose `struct_size` is set; `out` is valid for a write.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_new(
    map: *const indoornav_site_map,
    strategy: *const c_char,
    config_toml: *const c_char,
    start: *const indoornav_start_pose,
    out: *mut *mut indoornav_engine,
) -> i32 {
    guard("indoornav_engine_new", || {
        // SAFETY: `out` is NULL or writable (the caller's contract).
        unsafe { clear_out("out", out)? };
        // SAFETY: `strategy` is NULL or a NUL-terminated string (the caller's contract).
        let strategy = Strategy::from_name(unsafe { text("strategy", strategy)? })?;
        // SAFETY: `config_toml` is NULL or a NUL-terminated string (the caller's contract).
        let cfg = config_of(unsafe { opt_text("config_toml", config_toml)? })?;
        let pose = if start.is_null() {
            None
        } else {
            let defaults = c_start_pose(&indoornav_core::fusion::StartPose::pose(f64::NAN, 0.0, 0.0, 0.0, 0));
            // SAFETY: non-NULL, and an `indoornav_start_pose` with its `struct_size` set (the caller's contract).
            Some(start_pose(&unsafe { read_in("start", start, defaults)? }))
        };
        let prepared =
            if map.is_null() { Arc::new(Prepared::empty(&cfg)?) } else { handles::map(id(map))?.prepared(&cfg)? };
        let engine = Engine::new(prepared.map.clone(), strategy, &cfg, pose, None)?;
        let obj = EngineObj::new(engine, prepared, cfg.fusion.reorder_window_s, cfg.fusion.dr_only_after_s);
        let h = handles::insert(Object::Engine(Arc::new(Mutex::new(Some(obj)))));
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle(h)) };
        Ok(INDOORNAV_OK)
    })
}

/// Frees an engine (finished or not). NULL is accepted; a handle freed already is
/// `INDOORNAV_ERR_INVALID_HANDLE`.
#[no_mangle]
pub extern "C" fn indoornav_engine_free(engine: *mut indoornav_engine) -> i32 {
    guard("indoornav_engine_free", || {
        handles::remove(id(engine), handles::Kind::Engine)?;
        Ok(INDOORNAV_OK)
    })
}

/// Tells the engine what kind of gyro samples it gets (`INDOORNAV_GYRO_RAW`, `INDOORNAV_GYRO_OS_CALIBRATED`;
/// without this call, `attitude.gyro_bias_prior_mode` decides). Only before the first event.
#[no_mangle]
pub extern "C" fn indoornav_engine_set_gyro_prior(engine: *mut indoornav_engine, prior: i32) -> i32 {
    guard("indoornav_engine_set_gyro_prior", || with_engine(engine, |e| e.set_gyro_prior(prior)))
}

/// One accelerometer sample: specific force, m/s^2, device frame (Android's `TYPE_ACCELEROMETER`; gravity
/// included). `t_s`: seconds on the one clock of all events.
///
/// Events are pushed in time order; up to `fusion.reorder_window_s` (1 s) of disorder is put right. Errors:
/// `INDOORNAV_ERR_OUT_OF_ORDER` (older than that: dropped), `INDOORNAV_ERR_INVALID_ARGUMENT` (a time or value
/// that is not finite: not pushed), `INDOORNAV_ERR_FINISHED`.
#[no_mangle]
pub extern "C" fn indoornav_engine_push_accel(engine: *mut indoornav_engine, t_s: f64, x: f64, y: f64, z: f64) -> i32 {
    guard("indoornav_engine_push_accel", || with_engine(engine, |e| e.push_accel(t_s, [x, y, z])))
}

/// One gyroscope sample: rad/s, device frame. As `indoornav_engine_push_accel`.
#[no_mangle]
pub extern "C" fn indoornav_engine_push_gyro(engine: *mut indoornav_engine, t_s: f64, x: f64, y: f64, z: f64) -> i32 {
    guard("indoornav_engine_push_gyro", || with_engine(engine, |e| e.push_gyro(t_s, [x, y, z])))
}

/// One magnetometer sample: microtesla, device frame (Android's calibrated `TYPE_MAGNETIC_FIELD`). As
/// `indoornav_engine_push_accel`.
#[no_mangle]
pub extern "C" fn indoornav_engine_push_mag(engine: *mut indoornav_engine, t_s: f64, x: f64, y: f64, z: f64) -> i32 {
    guard("indoornav_engine_push_mag", || with_engine(engine, |e| e.push_mag(t_s, [x, y, z])))
}

/// One barometer sample, hPa. As `indoornav_engine_push_accel`.
#[no_mangle]
pub extern "C" fn indoornav_engine_push_pressure(engine: *mut indoornav_engine, t_s: f64, pressure_hpa: f64) -> i32 {
    guard("indoornav_engine_push_pressure", || with_engine(engine, |e| e.push_pressure(t_s, pressure_hpa)))
}

/// One WiFi scan delivered at `t_s`: `count` entries, each `entry_size` bytes apart (pass
/// `sizeof(indoornav_wifi_entry)`; it lets the entry grow). BSSIDs the map does not know are ignored by the
/// positioning; an empty scan (`count` 0, `entries` may be NULL) is a scan that heard nothing. An entry
/// with a NULL BSSID or a non-finite RSS refuses the whole scan (`INDOORNAV_ERR_INVALID_ARGUMENT`).
///
/// # Safety
/// `entries` is valid for `count` entries of `entry_size` bytes each, every `bssid` a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_push_wifi(
    engine: *mut indoornav_engine,
    t_s: f64,
    entries: *const indoornav_wifi_entry,
    count: usize,
    entry_size: usize,
) -> i32 {
    guard("indoornav_engine_push_wifi", || {
        with_engine(engine, |e| {
            if count > 0 && entries.is_null() {
                return e.refuse(Failure::invalid("entries is NULL"));
            }
            let size = std::mem::size_of::<indoornav_wifi_entry>();
            if count > 0 && entry_size < size {
                return e.refuse(Failure::invalid(format!(
                    "entry_size is {entry_size}; pass sizeof(indoornav_wifi_entry) = {size}"
                )));
            }
            let items = (0..count).map(|k| {
                // SAFETY: entry k lies within the caller's array (`count` entries of `entry_size` bytes) and
                // is aligned as the caller's array is.
                let w = unsafe { entries.cast::<u8>().add(k * entry_size).cast::<indoornav_wifi_entry>().read() };
                // SAFETY: the caller's contract for `bssid`.
                unsafe { text("bssid", w.bssid) }.map(|b| (b, w.rss_dbm))
            });
            e.push_wifi(t_s, items)
        })
    })
}

/// One BLE advertisement: the beacon (any stable text: MAC, or UUID/major/minor) and its RSS, dBm. No
/// strategy positions with BLE yet: the engine orders and counts the advertisements.
///
/// # Safety
/// `beacon_id` is a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_push_ble(
    engine: *mut indoornav_engine,
    t_s: f64,
    beacon_id: *const c_char,
    rss_dbm: f64,
) -> i32 {
    guard("indoornav_engine_push_ble", || {
        // SAFETY: the caller's contract.
        let beacon = unsafe { text("beacon_id", beacon_id)? };
        with_engine(engine, |e| e.push_ble(t_s, beacon, rss_dbm))
    })
}

/// Processes every event still held by the reorder buffer (before reading an estimate that must not lag
/// by the window, e.g. when the app goes to the background). Later events older than the flushed ones are
/// then late.
#[no_mangle]
pub extern "C" fn indoornav_engine_flush(engine: *mut indoornav_engine) -> i32 {
    guard("indoornav_engine_flush", || with_engine(engine, |e| e.flush()))
}

/// Ends the walk: processes everything held (the reorder buffer, the steps the detector holds back) and
/// moves the last epochs and fixes to `indoornav_engine_next_epoch` / `_next_fix`. Pushes then fail with
/// `INDOORNAV_ERR_FINISHED`; reading goes on. A second call does nothing.
#[no_mangle]
pub extern "C" fn indoornav_engine_finish(engine: *mut indoornav_engine) -> i32 {
    guard("indoornav_engine_finish", || with_engine(engine, |e| e.finish()))
}

/// The current estimate: `INDOORNAV_OK`, or `INDOORNAV_DONE` when there is none yet (then `mode` is
/// `INDOORNAV_MODE_NO_ESTIMATE` and the numbers NaN).
///
/// # Safety
/// `out` points to an `indoornav_estimate` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_estimate(engine: *mut indoornav_engine, out: *mut indoornav_estimate) -> i32 {
    guard("indoornav_engine_estimate", || {
        with_engine(engine, |e| {
            let (code, est) = e.estimate();
            // SAFETY: the caller's contract.
            unsafe { write_out("out", out, &est)? };
            Ok(code)
        })
    })
}

/// The oldest output epoch not read yet (a row of the trajectory: one per step and per used fix for the
/// filter strategies): `INDOORNAV_OK`, or `INDOORNAV_DONE` when none is waiting.
///
/// # Safety
/// `out` points to an `indoornav_epoch` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_next_epoch(engine: *mut indoornav_engine, out: *mut indoornav_epoch) -> i32 {
    guard("indoornav_engine_next_epoch", || {
        with_engine(engine, |e| {
            // SAFETY: the caller's contract.
            unsafe { check_out("out", out)? };
            match e.next_epoch() {
                // SAFETY: the caller's contract.
                Some(ep) => unsafe { write_out("out", out, &ep).map(|_| INDOORNAV_OK) },
                None => Ok(INDOORNAV_DONE),
            }
        })
    })
}

/// The oldest fix offered and not read yet, with what happened to it: `INDOORNAV_OK`, or `INDOORNAV_DONE`.
///
/// # Safety
/// `out` points to an `indoornav_fix` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_next_fix(engine: *mut indoornav_engine, out: *mut indoornav_fix) -> i32 {
    guard("indoornav_engine_next_fix", || {
        with_engine(engine, |e| {
            // SAFETY: the caller's contract.
            unsafe { check_out("out", out)? };
            match e.next_fix() {
                // SAFETY: the caller's contract.
                Some(f) => unsafe { write_out("out", out, &f).map(|_| INDOORNAV_OK) },
                None => Ok(INDOORNAV_DONE),
            }
        })
    })
}

/// The diagnostics: counts since the previous call of this function on the engine, and the state now.
///
/// # Safety
/// `out` points to an `indoornav_diagnostics` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_diagnostics(
    engine: *mut indoornav_engine,
    out: *mut indoornav_diagnostics,
) -> i32 {
    guard("indoornav_engine_diagnostics", || {
        with_engine(engine, |e| {
            // SAFETY: the caller's contract.
            unsafe { check_out("out", out)? };
            let d = e.diagnostics_since_last();
            // SAFETY: the caller's contract.
            unsafe { write_out("out", out, &d)? };
            Ok(INDOORNAV_OK)
        })
    })
}

/// Every diagnostic so far as one JSON object (the fields of the Python API's `diagnostics`: counts per
/// source and reason, the start, dead-reckoning stretches, ...). Writes the length in bytes (without the
/// NUL) to `*length_out`; copies the text and a NUL into `buffer` when `capacity` is larger than that, else
/// returns `INDOORNAV_ERR_BUFFER_TOO_SMALL` (call with `capacity` 0 and `buffer` NULL to ask the size).
///
/// # Safety
/// `buffer` is NULL or writable for `capacity` bytes; `length_out` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn indoornav_engine_diagnostics_json(
    engine: *mut indoornav_engine,
    buffer: *mut c_char,
    capacity: usize,
    length_out: *mut usize,
) -> i32 {
    guard("indoornav_engine_diagnostics_json", || {
        with_engine(engine, |e| {
            let json = e.diagnostics_json()?;
            if !length_out.is_null() {
                // SAFETY: the caller's contract.
                unsafe { length_out.write(json.len()) };
            }
            if buffer.is_null() || capacity <= json.len() {
                return Err(Failure::new(
                    INDOORNAV_ERR_BUFFER_TOO_SMALL,
                    format!("the JSON needs {} bytes with its NUL; the buffer holds {capacity}", json.len() + 1),
                ));
            }
            // SAFETY: `buffer` holds more than `json.len()` bytes (checked above).
            unsafe {
                std::ptr::copy_nonoverlapping(json.as_ptr(), buffer.cast::<u8>(), json.len());
                buffer.add(json.len()).write(0);
            }
            Ok(INDOORNAV_OK)
        })
    })
}

// --- recorded logs ------------------------------------------------------------------------------------------

/// Opens a recorded log (IPIN / GetSensorData, Microsoft ILC 2.0, plain or gzip, or a canonical directory)
/// as a stream of the events an app would push, in the order the batch replay pushes them.
/// `config_toml` (NULL: defaults) sets the reader and the known start's parameters. Errors:
/// `INDOORNAV_ERR_IO`, `INDOORNAV_ERR_FORMAT` (the message names the file, line and field).
///
/// # Safety
/// `path` is a NUL-terminated string; `config_toml` is NULL or one; `out` is valid for a write.
#[no_mangle]
pub unsafe extern "C" fn indoornav_log_open(
    path: *const c_char,
    config_toml: *const c_char,
    out: *mut *mut indoornav_log,
) -> i32 {
    guard("indoornav_log_open", || {
        // SAFETY: `out` is NULL or writable (the caller's contract).
        unsafe { clear_out("out", out)? };
        // SAFETY: `path` is NULL or a NUL-terminated string (the caller's contract).
        let path = unsafe { text("path", path)? };
        // SAFETY: `config_toml` is NULL or a NUL-terminated string (the caller's contract).
        let cfg = config_of(unsafe { opt_text("config_toml", config_toml)? })?;
        let l = LogObj::open(Path::new(path), cfg)?;
        let h = handles::insert(Object::Log(Arc::new(Mutex::new(Some(l)))));
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle(h)) };
        Ok(INDOORNAV_OK)
    })
}

/// What the log holds (the absolute start, the gyro kind to set on the engine, ...).
///
/// # Safety
/// `out` points to an `indoornav_log_info` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_log_get_info(log: *mut indoornav_log, out: *mut indoornav_log_info) -> i32 {
    guard("indoornav_log_get_info", || {
        with_log(log, |l| {
            // SAFETY: the caller's contract.
            unsafe { write_out("out", out, &l.info())? };
            Ok(INDOORNAV_OK)
        })
    })
}

/// The known start the competitions give (`indoornav locate --init truth`): the first truth point and the
/// walking heading along the chord to the first truth point `pdr.init_baseline_m` away (found by the
/// engine's front end over the start of the log, as the batch replay does: a few ms). Errors:
/// `INDOORNAV_ERR_INSUFFICIENT_DATA` (no truth points, or an attitude that never aligns).
///
/// # Safety
/// `out` points to an `indoornav_start_pose` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_log_start_pose(log: *mut indoornav_log, out: *mut indoornav_start_pose) -> i32 {
    guard("indoornav_log_start_pose", || {
        with_log(log, |l| {
            // SAFETY: the caller's contract.
            unsafe { check_out("out", out)? };
            let p = c_start_pose(&l.start_pose()?);
            // SAFETY: the caller's contract.
            unsafe { write_out("out", out, &p)? };
            Ok(INDOORNAV_OK)
        })
    })
}

/// The next event: `INDOORNAV_OK`, or `INDOORNAV_DONE` at the end. A WiFi event's entries and a BLE
/// event's beacon id stay valid while the log lives.
///
/// # Safety
/// `out` points to an `indoornav_event` whose `struct_size` is set.
#[no_mangle]
pub unsafe extern "C" fn indoornav_log_next(log: *mut indoornav_log, out: *mut indoornav_event) -> i32 {
    guard("indoornav_log_next", || {
        with_log(log, |l| {
            // SAFETY: the caller's contract.
            unsafe { check_out("out", out)? };
            match l.next_event() {
                // SAFETY: the caller's contract.
                Some(ev) => unsafe { write_out("out", out, ev).map(|_| INDOORNAV_OK) },
                None => Ok(INDOORNAV_DONE),
            }
        })
    })
}

/// Starts the stream again from the first event.
#[no_mangle]
pub extern "C" fn indoornav_log_rewind(log: *mut indoornav_log) -> i32 {
    guard("indoornav_log_rewind", || {
        with_log(log, |l| {
            l.rewind();
            Ok(INDOORNAV_OK)
        })
    })
}

/// Frees a log. NULL is accepted; a handle freed already is `INDOORNAV_ERR_INVALID_HANDLE`.
#[no_mangle]
pub extern "C" fn indoornav_log_free(log: *mut indoornav_log) -> i32 {
    guard("indoornav_log_free", || {
        handles::remove(id(log), handles::Kind::Log)?;
        Ok(INDOORNAV_OK)
    })
}
