//! Status codes, the calling thread's last error message, and the guard every exported function runs its
//! body in (so that no panic unwinds into the caller's C, Java or Swift frames).

use std::any::Any;
use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use indoornav_core::Error as CoreError;
use indoornav_io::{ReadError, SiteMapError};

/// Success.
pub const INDOORNAV_OK: i32 = 0;
/// Not an error: nothing (more) to read. No epoch or fix is waiting, no estimate exists yet, or a log has no
/// further event.
pub const INDOORNAV_DONE: i32 = 1;
/// A handle argument is NULL.
pub const INDOORNAV_ERR_NULL_HANDLE: i32 = -1;
/// A handle that this library did not issue, that was freed already, or a handle of another kind (a log
/// where an engine is expected).
pub const INDOORNAV_ERR_INVALID_HANDLE: i32 = -2;
/// An argument is wrong: a NULL pointer where a value is needed, a value that is not finite, text that is
/// not UTF-8, a `struct_size` smaller than the first version of the struct.
pub const INDOORNAV_ERR_INVALID_ARGUMENT: i32 = -3;
/// The event is older than events the engine has processed already (events wait `fusion.reorder_window_s`,
/// 1 s, for late ones; this one came later than that): it was dropped, and counted as late.
pub const INDOORNAV_ERR_OUT_OF_ORDER: i32 = -4;
/// The operating system refused: a missing file, no permission.
pub const INDOORNAV_ERR_IO: i32 = -5;
/// A file's content is wrong: not a site map, a newer site-map schema, a damaged map, a malformed log (the
/// message names the file, and for a log the line and the field).
pub const INDOORNAV_ERR_FORMAT: i32 = -6;
/// The configuration text does not parse, has an unknown key, or a value out of range (the message names
/// the key).
pub const INDOORNAV_ERR_CONFIG: i32 = -7;
/// The strategy name is not one of the engine's (the message lists them).
pub const INDOORNAV_ERR_UNKNOWN_STRATEGY: i32 = -8;
/// The data is valid but not enough: a WiFi strategy on a map without WiFi reference points, a known
/// start asked of a log without truth points.
pub const INDOORNAV_ERR_INSUFFICIENT_DATA: i32 = -9;
/// The engine was finished (`indoornav_engine_finish`): it takes no more events.
pub const INDOORNAV_ERR_FINISHED: i32 = -10;
/// The caller's buffer is too small; the size needed was written where the function says.
pub const INDOORNAV_ERR_BUFFER_TOO_SMALL: i32 = -11;
/// The site map is of another site or floor than the data, or knows none of its APs.
pub const INDOORNAV_ERR_FOREIGN_MAP: i32 = -12;
/// An internal error of the library (a panic, caught at the boundary). The handle involved should be freed.
pub const INDOORNAV_ERR_PANIC: i32 = -99;

/// Why a call failed: its status code and a readable message.
#[derive(Debug)]
pub(crate) struct Failure {
    pub code: i32,
    pub message: String,
}

pub(crate) type Res<T> = Result<T, Failure>;

impl Failure {
    pub fn new(code: i32, message: impl Into<String>) -> Self {
        Failure { code, message: message.into() }
    }

    pub fn invalid(message: impl Into<String>) -> Self {
        Failure::new(INDOORNAV_ERR_INVALID_ARGUMENT, message)
    }
}

impl From<CoreError> for Failure {
    fn from(e: CoreError) -> Self {
        let code = match &e {
            CoreError::Config { .. } => INDOORNAV_ERR_CONFIG,
            CoreError::InvalidInput { .. } => INDOORNAV_ERR_INVALID_ARGUMENT,
            CoreError::InsufficientData { .. } => INDOORNAV_ERR_INSUFFICIENT_DATA,
            CoreError::UnknownStrategy { .. } => INDOORNAV_ERR_UNKNOWN_STRATEGY,
            CoreError::ForeignMap { .. } => INDOORNAV_ERR_FOREIGN_MAP,
        };
        Failure::new(code, e.to_string())
    }
}

impl From<ReadError> for Failure {
    fn from(e: ReadError) -> Self {
        let code = match &e {
            ReadError::Io { .. } | ReadError::NoLogs { .. } => INDOORNAV_ERR_IO,
            _ => INDOORNAV_ERR_FORMAT,
        };
        Failure::new(code, e.to_string())
    }
}

impl From<SiteMapError> for Failure {
    fn from(e: SiteMapError) -> Self {
        let code = match &e {
            SiteMapError::Io { .. } => INDOORNAV_ERR_IO,
            _ => INDOORNAV_ERR_FORMAT,
        };
        Failure::new(code, e.to_string())
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Stores the message of a failed call for this thread.
pub(crate) fn set_last_error(func: &str, message: &str) {
    let text = format!("{func}: {message}").replace('\0', "\\0");
    let c = CString::new(text).unwrap_or_default();
    // A thread being torn down has no storage left: the message is lost, the code still says what failed.
    let _ = LAST_ERROR.try_with(|slot| *slot.borrow_mut() = c);
}

/// The message of the newest failed call on this thread (`""` before any).
pub(crate) fn last_error_ptr() -> *const c_char {
    LAST_ERROR.try_with(|slot| slot.borrow().as_ptr()).unwrap_or(c"".as_ptr())
}

fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}

/// Runs an exported function's body: its status code, or the failure's code with the message stored for
/// the thread; a panic becomes [`INDOORNAV_ERR_PANIC`].
#[inline]
pub(crate) fn guard(func: &'static str, body: impl FnOnce() -> Res<i32>) -> i32 {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(code)) => code,
        Ok(Err(f)) => {
            set_last_error(func, &f.message);
            f.code
        }
        Err(payload) => {
            let what = panic_text(payload.as_ref());
            // Dropping a payload can itself panic (a payload type with a panicking Drop): keep that inside too.
            let _ = catch_unwind(AssertUnwindSafe(move || drop(payload)));
            set_last_error(func, &format!("internal error, caught at the boundary (free the handle): {what}"));
            INDOORNAV_ERR_PANIC
        }
    }
}

/// The stable name of a status code (`"INDOORNAV_ERR_NULL_HANDLE"`), `"unknown"` for others.
pub(crate) fn status_name(code: i32) -> &'static std::ffi::CStr {
    match code {
        INDOORNAV_OK => c"INDOORNAV_OK",
        INDOORNAV_DONE => c"INDOORNAV_DONE",
        INDOORNAV_ERR_NULL_HANDLE => c"INDOORNAV_ERR_NULL_HANDLE",
        INDOORNAV_ERR_INVALID_HANDLE => c"INDOORNAV_ERR_INVALID_HANDLE",
        INDOORNAV_ERR_INVALID_ARGUMENT => c"INDOORNAV_ERR_INVALID_ARGUMENT",
        INDOORNAV_ERR_OUT_OF_ORDER => c"INDOORNAV_ERR_OUT_OF_ORDER",
        INDOORNAV_ERR_IO => c"INDOORNAV_ERR_IO",
        INDOORNAV_ERR_FORMAT => c"INDOORNAV_ERR_FORMAT",
        INDOORNAV_ERR_CONFIG => c"INDOORNAV_ERR_CONFIG",
        INDOORNAV_ERR_UNKNOWN_STRATEGY => c"INDOORNAV_ERR_UNKNOWN_STRATEGY",
        INDOORNAV_ERR_INSUFFICIENT_DATA => c"INDOORNAV_ERR_INSUFFICIENT_DATA",
        INDOORNAV_ERR_FINISHED => c"INDOORNAV_ERR_FINISHED",
        INDOORNAV_ERR_BUFFER_TOO_SMALL => c"INDOORNAV_ERR_BUFFER_TOO_SMALL",
        INDOORNAV_ERR_FOREIGN_MAP => c"INDOORNAV_ERR_FOREIGN_MAP",
        INDOORNAV_ERR_PANIC => c"INDOORNAV_ERR_PANIC",
        _ => c"unknown",
    }
}
