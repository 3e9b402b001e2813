//! The plain structs and constants of the C ABI, and the versioned copy in and out of them.
//!
//! Every struct that crosses the boundary by pointer starts with `struct_size`: the caller sets it to
//! `sizeof` the struct of its header; the library reads or fills only that many bytes (never more than its
//! own struct) and, for output, writes back how many it filled. Fields are only ever appended, so a program
//! built against an older header keeps working with a newer library and the reverse.

use std::ffi::{c_char, CString};
use std::sync::LazyLock;

use indoornav_core::qc::Reason;
use indoornav_core::trajectory::{EpochKind, FixSource};

use crate::status::{Failure, Res};

// --- modes, kinds, bits ---------------------------------------------------------------------------------

/// No estimate yet: the attitude is aligning, the start time has not come, or no fix has come.
pub const INDOORNAV_MODE_NO_ESTIMATE: i32 = 0;
/// Before the start is known: the newest WiFi (or magnetic) fix alone.
pub const INDOORNAV_MODE_FIXES_ONLY: i32 = 1;
/// The position filter, with a fix used within `fusion.dr_only_after_s` (10 s).
pub const INDOORNAV_MODE_TRACKING: i32 = 2;
/// The position filter on dead reckoning alone (no fix used lately, or a strategy without fixes).
pub const INDOORNAV_MODE_DEAD_RECKONING: i32 = 3;
/// The inertial sensors stopped: no steps; WiFi fixes alone move the estimate, its covariance growing with the
/// time since they stopped.
pub const INDOORNAV_MODE_WIFI_ONLY: i32 = 4;
/// The inertial sensors stopped and the strategy has no fix to go on with: the position is held, its
/// covariance growing.
pub const INDOORNAV_MODE_HOLDING: i32 = 5;

/// Epoch made by the start of the filter (a known pose, or the WiFi start's fit).
pub const INDOORNAV_EPOCH_START: i32 = 0;
/// Epoch made by a step.
pub const INDOORNAV_EPOCH_STEP: i32 = 1;
/// Epoch made by a WiFi fix.
pub const INDOORNAV_EPOCH_WIFI: i32 = 2;
/// Epoch made by a magnetic fix.
pub const INDOORNAV_EPOCH_MM: i32 = 3;

/// Condition: the attitude filter has not finished its alignment.
pub const INDOORNAV_CONDITION_NOT_ALIGNED: u32 = 1;
/// Condition: the start is not known yet (the start from no known pose still waiting for its scans, or before
/// the known start's time).
pub const INDOORNAV_CONDITION_NOT_STARTED: u32 = 2;
/// Condition: no WiFi scan for `fusion.dr_only_after_s`.
pub const INDOORNAV_CONDITION_NO_WIFI_SCANS: u32 = 4;
/// Condition: scans arrive but no WiFi fix was used for `fusion.dr_only_after_s`.
pub const INDOORNAV_CONDITION_WIFI_REJECTED: u32 = 8;
/// Condition: the magnetometer read above `magnetic.max_field_ut` lately.
pub const INDOORNAV_CONDITION_MAG_SATURATED: u32 = 16;
/// Condition: no plausible magnetometer sample for `fusion.dr_only_after_s`.
pub const INDOORNAV_CONDITION_MAG_MISSING: u32 = 32;
/// Condition: no magnetic fix was used for `fusion.dr_only_after_s`.
pub const INDOORNAV_CONDITION_MM_REJECTED: u32 = 64;
/// Condition: the estimate is farther than `fusion.outside_map_m` from every reference point.
pub const INDOORNAV_CONDITION_OUTSIDE_MAP: u32 = 128;
/// Condition: the inertial sensors (accelerometer or gyroscope) have gone silent while other events arrive.
pub const INDOORNAV_CONDITION_INERTIAL_STALE: u32 = 256;
/// Condition: every sensor was silent for a long gap lately (the covariance was grown for it).
pub const INDOORNAV_CONDITION_SENSOR_GAP: u32 = 512;

/// Source bit: a WiFi fix was used within `fusion.dr_only_after_s` of the newest event.
pub const INDOORNAV_SOURCE_WIFI: u32 = 1;
/// Source bit: a magnetic-matching fix was used within `fusion.dr_only_after_s` of the newest event.
pub const INDOORNAV_SOURCE_MM: u32 = 2;

/// Fix source: single-scan WiFi fingerprinting.
pub const INDOORNAV_FIX_WIFI: i32 = 0;
/// Fix source: differential WiFi fingerprinting.
pub const INDOORNAV_FIX_WIFI_DIFF: i32 = 1;
/// Fix source: profile-based WiFi fingerprinting.
pub const INDOORNAV_FIX_WIFI_PROFILE: i32 = 2;
/// Fix source: WiFi trilateration from the map's AP models.
pub const INDOORNAV_FIX_WIFI_TRILAT: i32 = 3;
/// Fix source: magnetic matching.
pub const INDOORNAV_FIX_MM: i32 = 4;
/// Fix source: a known position.
pub const INDOORNAV_FIX_KNOWN: i32 = 5;

/// The engine has not started (or the strategy has no filter).
pub const INDOORNAV_START_NONE: i32 = 0;
/// Started from the given start pose.
pub const INDOORNAV_START_KNOWN_POSE: i32 = 1;
/// Started with no known pose: from WiFi (the Kalman strategies fit the start from several WiFi fixes; `pf`
/// draws its particles at the first usable scan, headings from the site's compass when it has one).
pub const INDOORNAV_START_WIFI: i32 = 2;

/// Gyro samples as a raw gyroscope gives them (Android `TYPE_GYROSCOPE_UNCALIBRATED`): the full bias prior.
pub const INDOORNAV_GYRO_RAW: i32 = 0;
/// Gyro samples the OS has calibrated already (Android `TYPE_GYROSCOPE`): a small residual bias prior.
pub const INDOORNAV_GYRO_OS_CALIBRATED: i32 = 1;

/// Log event: gyroscope, rad/s, device frame (`values`).
pub const INDOORNAV_EVENT_GYRO: i32 = 1;
/// Log event: accelerometer, m/s^2, device frame (`values`).
pub const INDOORNAV_EVENT_ACCEL: i32 = 2;
/// Log event: magnetometer, uT, device frame (`values`).
pub const INDOORNAV_EVENT_MAG: i32 = 3;
/// Log event: one WiFi scan (`wifi`, `wifi_count`).
pub const INDOORNAV_EVENT_WIFI: i32 = 4;
/// Log event: barometer, hPa (`values[0]`).
pub const INDOORNAV_EVENT_PRESSURE: i32 = 5;
/// Log event: one BLE advertisement (`ble_id`, RSS dBm in `values[0]`).
pub const INDOORNAV_EVENT_BLE: i32 = 6;

// --- structs -----------------------------------------------------------------------------------------------

/// A known start: where the walker is at `t_s` and where it walks. Input.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct indoornav_start_pose {
    /// `sizeof(indoornav_start_pose)`.
    pub struct_size: u32,
    /// Floor (0 ground, negative below).
    pub floor: i32,
    /// Time of the pose, seconds on the clock of the pushed events.
    pub t_s: f64,
    /// East, metres (site frame).
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Walking heading, clockwise from north, radians.
    pub heading_rad: f64,
    /// Position standard deviation per axis, metres; NaN for `filter.init_position_sigma_m`.
    pub position_sigma_m: f64,
    /// Heading standard deviation, radians; NaN for `filter.init_heading_sigma_deg`.
    pub heading_sigma_rad: f64,
}

/// One entry of a WiFi scan. Input (push) and output (log events).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct indoornav_wifi_entry {
    /// BSSID as text, `aa:bb:cc:dd:ee:ff` (compared without case).
    pub bssid: *const c_char,
    /// Received signal strength, dBm.
    pub rss_dbm: f64,
    /// Channel centre frequency, MHz (0 when unknown). Not used by the engine yet.
    pub frequency_mhz: f64,
    /// When the phone last heard this AP, seconds on the events' clock (NaN when unknown). Not used by the
    /// engine yet.
    pub t_s: f64,
}

/// The current estimate. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct indoornav_estimate {
    /// In: `sizeof(indoornav_estimate)`; out: bytes filled.
    pub struct_size: u32,
    /// `INDOORNAV_MODE_*`.
    pub mode: i32,
    /// Time of the state (the last step or fix), seconds.
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Walking heading, clockwise from north, radians (NaN when the strategy has none).
    pub heading_rad: f64,
    /// Position covariance east-east, m^2.
    pub cov_ee_m2: f64,
    /// Position covariance east-north, m^2.
    pub cov_en_m2: f64,
    /// Position covariance north-north, m^2.
    pub cov_nn_m2: f64,
    /// Floor.
    pub floor: i32,
    /// What made the state: `INDOORNAV_EPOCH_*`.
    pub kind: i32,
    /// Bit set of `INDOORNAV_CONDITION_*` that hold now: why the estimate runs on dead reckoning.
    pub conditions: u32,
    /// Bit set of `INDOORNAV_SOURCE_*` used within `fusion.dr_only_after_s`.
    pub sources_used: u32,
    /// Time of the newest processed event, seconds.
    pub now_s: f64,
    /// Seconds since a fix was last used (infinity when none was).
    pub since_fix_s: f64,
    /// Time of the newest used WiFi fix, seconds (NaN when none).
    pub wifi_last_used_s: f64,
    /// Time of the newest used magnetic fix, seconds (NaN when none).
    pub mm_last_used_s: f64,
}

/// One output epoch: a row of the trajectory. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct indoornav_epoch {
    /// In: `sizeof(indoornav_epoch)`; out: bytes filled.
    pub struct_size: u32,
    /// What made it: `INDOORNAV_EPOCH_*`.
    pub kind: i32,
    /// Seconds.
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Walking heading, radians (NaN when the strategy has none).
    pub heading_rad: f64,
    /// Position covariance east-east, m^2.
    pub cov_ee_m2: f64,
    /// Position covariance east-north, m^2.
    pub cov_en_m2: f64,
    /// Position covariance north-north, m^2.
    pub cov_nn_m2: f64,
    /// Floor.
    pub floor: i32,
}

/// A position fix offered to the strategy, and what happened to it. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct indoornav_fix {
    /// In: `sizeof(indoornav_fix)`; out: bytes filled.
    pub struct_size: u32,
    /// `INDOORNAV_FIX_*`.
    pub source: i32,
    /// 1 when it changed the estimate, 0 when it was refused.
    pub used: i32,
    /// Seconds.
    pub t_s: f64,
    /// East, metres (NaN when the attempt never got a position).
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Standard deviation it was given, metres.
    pub sigma_m: f64,
    /// Distance from the predicted position, metres (NaN without a prediction).
    pub innovation_m: f64,
    /// Match cost (KNN distance in dB, DTW cost), NaN when not applicable.
    pub cost: f64,
    /// Why it was used or refused: a stable code (`accepted`, `used`, `innovation_above_gate`,
    /// `too_few_aps`, ...). Static storage: valid for the life of the process.
    pub reason: *const c_char,
}

/// Diagnostics: counts since the previous call of `indoornav_engine_diagnostics` on the engine, and the
/// state now. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct indoornav_diagnostics {
    /// In: `sizeof(indoornav_diagnostics)`; out: bytes filled.
    pub struct_size: u32,
    /// How the engine started: `INDOORNAV_START_*`.
    pub start_kind: i32,
    /// Accelerometer events taken.
    pub accel_events: u64,
    /// Gyroscope events taken.
    pub gyro_events: u64,
    /// Magnetometer events taken.
    pub mag_events: u64,
    /// WiFi scans taken.
    pub wifi_events: u64,
    /// Barometer events taken.
    pub pressure_events: u64,
    /// BLE advertisements taken.
    pub ble_events: u64,
    /// Events the library refused before the engine saw them (time or value not finite, bad entries).
    pub refused_events: u64,
    /// Events more than `fusion.reorder_window_s` late (dropped).
    pub late_events: u64,
    /// Events out of order within the window (put back in order).
    pub reordered_events: u64,
    /// Events released early because the reorder buffer was full.
    pub overflow_events: u64,
    /// Steps detected.
    pub steps: u64,
    /// WiFi scans located.
    pub wifi_attempts: u64,
    /// WiFi fixes used.
    pub wifi_used: u64,
    /// Magnetic matches attempted.
    pub mm_attempts: u64,
    /// Magnetic fixes used.
    pub mm_used: u64,
    /// Stretches without a used fix for `fusion.dr_only_after_s` that began.
    pub dr_only_spans: u64,
    /// Such stretches ended by a used fix.
    pub recoveries: u64,
    /// Restarts of the filter from a re-fit of the recent WiFi fixes.
    pub resets: u64,
    /// Steps outside the mapped area.
    pub outside_map_steps: u64,
    /// Magnetometer samples above `magnetic.max_field_ut`.
    pub mag_saturated: u64,
    /// Magnetometer samples missing (zero).
    pub mag_missing: u64,
    /// Epochs and fixes dropped because nobody read them (`indoornav_engine_next_epoch`, `_next_fix`).
    pub output_dropped: u64,
    /// Conditions seen at any step so far (or-ed; not reset by the call).
    pub conditions_seen: u32,
    /// Always 0 (alignment of what follows).
    pub reserved: u32,
    /// When the attitude alignment finished, seconds (NaN before).
    pub aligned_at_s: f64,
    /// When the filter started, seconds (NaN before).
    pub started_at_s: f64,
    /// The newest barometer reading, hPa (NaN when none).
    pub last_pressure_hpa: f64,
    /// Magnetic search radius of the newest DR/WiFi-circle match, metres.
    pub last_search_radius_m: f64,
    /// Reason code of the newest WiFi attempt (NULL before the first). Static storage.
    pub wifi_last_reason: *const c_char,
    /// Reason code of the newest magnetic attempt (NULL before the first). Static storage.
    pub mm_last_reason: *const c_char,
}

/// One event of a recorded log, as an app would push it. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct indoornav_event {
    /// In: `sizeof(indoornav_event)`; out: bytes filled.
    pub struct_size: u32,
    /// `INDOORNAV_EVENT_*`.
    pub kind: i32,
    /// Seconds from the recording's start.
    pub t_s: f64,
    /// x, y, z of a vector sample; the pressure (hPa) or the BLE RSS (dBm) in `values[0]`.
    pub values: [f64; 3],
    /// The entries of a WiFi scan (NULL otherwise). Valid while the log lives.
    pub wifi: *const indoornav_wifi_entry,
    /// Number of entries in `wifi`.
    pub wifi_count: usize,
    /// The beacon of a BLE event (NULL otherwise). Valid while the log lives.
    pub ble_id: *const c_char,
}

/// What a recorded log holds. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct indoornav_log_info {
    /// In: `sizeof(indoornav_log_info)`; out: bytes filled.
    pub struct_size: u32,
    /// The gyro kind to tell the engine (`indoornav_engine_set_gyro_prior`): `INDOORNAV_GYRO_*`, as the
    /// batch replay decides it for this log.
    pub gyro_prior: i32,
    /// The recording's absolute start, Unix nanoseconds (0 when unknown).
    pub start_unix_ns: i64,
    /// Time span of the streams, seconds.
    pub duration_s: f64,
    /// Events the log hands out.
    pub event_count: u64,
    /// Ground-truth points.
    pub truth_points: u64,
    /// Device name. Valid while the log lives.
    pub device: *const c_char,
    /// Format name (`ipin`, `ilc2020`, `canonical`). Valid while the log lives.
    pub format: *const c_char,
}

/// What a site map holds. Output.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct indoornav_site_map_info {
    /// In: `sizeof(indoornav_site_map_info)`; out: bytes filled.
    pub struct_size: u32,
    /// Floors.
    pub floor_count: u32,
    /// Access points.
    pub ap_count: u64,
    /// WiFi reference points.
    pub wifi_rp_count: u64,
    /// Magnetic reference points.
    pub mag_rp_count: u64,
    /// Site name. Valid while the map lives.
    pub name: *const c_char,
}

// --- versioned copies ----------------------------------------------------------------------------------------

/// A struct with a leading `struct_size`. `MIN_SIZE` is the size of its first published version: a caller's
/// `struct_size` below it is an error; every later version only appends.
pub(crate) trait Versioned: Copy {
    const MIN_SIZE: usize;
}

macro_rules! first_version {
    ($($t:ty),*) => { $(impl Versioned for $t { const MIN_SIZE: usize = std::mem::size_of::<$t>(); })* };
}
first_version!(
    indoornav_start_pose,
    indoornav_estimate,
    indoornav_epoch,
    indoornav_fix,
    indoornav_diagnostics,
    indoornav_event,
    indoornav_log_info,
    indoornav_site_map_info
);

fn checked_size<T: Versioned>(what: &str, size: u32) -> Res<usize> {
    let size = size as usize;
    if size < T::MIN_SIZE {
        return Err(Failure::invalid(format!(
            "{what}->struct_size is {size}; set it to sizeof the struct (at least {})",
            T::MIN_SIZE
        )));
    }
    Ok(size.min(std::mem::size_of::<T>()))
}

/// Copies `value` into the caller's `*out`: as many bytes as its `struct_size` says (at most ours), and
/// writes that count back into `struct_size`.
///
/// # Safety
/// `out` is NULL or points to a writable, aligned struct of the caller's version whose first field is
/// `struct_size`, set by the caller.
pub(crate) unsafe fn write_out<T: Versioned>(what: &str, out: *mut T, value: &T) -> Res<()> {
    if out.is_null() {
        return Err(Failure::invalid(format!("{what} is NULL")));
    }
    // SAFETY: `out` is aligned and valid for at least the struct_size field (the caller's contract).
    let size = unsafe { out.cast::<u32>().read() };
    let n = checked_size::<T>(what, size)?;
    if n == std::mem::size_of::<T>() {
        // SAFETY: the caller's struct is this version (the common case): a typed write of the whole value.
        unsafe { out.write(*value) };
    } else {
        // SAFETY: the caller's struct is at least `size >= n` bytes long, ours is at least `n` bytes; they
        // cannot overlap (ours is a local). The copy is untyped, so padding bytes copy as they are.
        unsafe { std::ptr::copy_nonoverlapping((value as *const T).cast::<u8>(), out.cast::<u8>(), n) };
    }
    // SAFETY: as above; `struct_size` is the first field.
    unsafe { out.cast::<u32>().write(n as u32) };
    Ok(())
}

/// Checks the caller's output struct before anything is consumed for it.
///
/// # Safety
/// As [`write_out`].
pub(crate) unsafe fn check_out<T: Versioned>(what: &str, out: *mut T) -> Res<()> {
    if out.is_null() {
        return Err(Failure::invalid(format!("{what} is NULL")));
    }
    // SAFETY: valid and aligned for at least the struct_size field (the caller's contract).
    checked_size::<T>(what, unsafe { out.cast::<u32>().read() }).map(|_| ())
}

/// Reads the caller's input struct: as many bytes as its `struct_size` says, the rest from `defaults`.
///
/// # Safety
/// `input` points to a readable, aligned struct of the caller's version whose first field is
/// `struct_size`.
pub(crate) unsafe fn read_in<T: Versioned>(what: &str, input: *const T, defaults: T) -> Res<T> {
    // SAFETY: valid and aligned for at least the struct_size field (the caller's contract).
    let size = unsafe { input.cast::<u32>().read() };
    let n = checked_size::<T>(what, size)?;
    let mut v = defaults;
    // SAFETY: `n` bytes are readable at `input` and writable in `v`; a prefix of a valid `T` made of plain
    // numbers overwrites the same fields of another valid `T`.
    unsafe { std::ptr::copy_nonoverlapping(input.cast::<u8>(), (&mut v as *mut T).cast::<u8>(), n) };
    Ok(v)
}

// --- codes of the engine's enums ----------------------------------------------------------------------------

pub(crate) fn epoch_kind_code(k: EpochKind) -> i32 {
    match k {
        EpochKind::Start => INDOORNAV_EPOCH_START,
        EpochKind::Step => INDOORNAV_EPOCH_STEP,
        EpochKind::Wifi => INDOORNAV_EPOCH_WIFI,
        EpochKind::Mm => INDOORNAV_EPOCH_MM,
    }
}

pub(crate) fn fix_source_code(s: FixSource) -> i32 {
    match s {
        FixSource::Wifi => INDOORNAV_FIX_WIFI,
        FixSource::WifiDiff => INDOORNAV_FIX_WIFI_DIFF,
        FixSource::WifiProfile => INDOORNAV_FIX_WIFI_PROFILE,
        FixSource::WifiTrilat => INDOORNAV_FIX_WIFI_TRILAT,
        FixSource::Mm => INDOORNAV_FIX_MM,
        FixSource::Known => INDOORNAV_FIX_KNOWN,
    }
}

static REASONS: LazyLock<Vec<(Reason, CString)>> =
    LazyLock::new(|| Reason::ALL.iter().map(|r| (*r, CString::new(r.name()).unwrap_or_default())).collect());

/// The reason's code as a C string of static storage.
pub(crate) fn reason_ptr(r: Reason) -> *const c_char {
    REASONS.iter().find(|(k, _)| *k == r).map_or(c"unknown".as_ptr(), |(_, c)| c.as_ptr())
}

/// Text that is unlikely to hold a NUL, as a C string (a NUL is written `\0`).
pub(crate) fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}
