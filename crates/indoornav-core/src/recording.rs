//! The recording model: one shape for every source format.
//!
//! A [`Recording`] is a set of time-ordered sensor streams plus WiFi scans, BLE sightings, ground-truth
//! points and metadata. Times are seconds (f64) from the recording's start; the absolute start is kept in
//! [`Metadata::start_unix_ns`]. Readers (in `indoornav-io`) fill it; the engine only reads it.
//!
//! Units are SI with the unit in the field name: accelerometer in m/s^2, gyroscope in rad/s, magnetometer in
//! microtesla, pressure in hPa, RSS in dBm, positions in metres of the site frame.

use std::collections::BTreeMap;

use crate::error::{Error, Result};

/// Three-axis samples in the device frame, `t_s[i]` with `xyz[i]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Vec3Series {
    /// Sample times, seconds from the recording start, non-decreasing.
    pub t_s: Vec<f64>,
    /// Sample values (x, y, z) in the device frame; the unit is in the owning field's name.
    pub xyz: Vec<[f64; 3]>,
}

impl Vec3Series {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when the stream has no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Appends one sample.
    pub fn push(&mut self, t_s: f64, xyz: [f64; 3]) {
        self.t_s.push(t_s);
        self.xyz.push(xyz);
    }
}

/// One value per sample, `t_s[i]` with `value[i]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScalarSeries {
    /// Sample times, seconds from the recording start, non-decreasing.
    pub t_s: Vec<f64>,
    /// Sample values; the unit is in the owning field's name.
    pub value: Vec<f64>,
}

impl ScalarSeries {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when the stream has no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Appends one sample.
    pub fn push(&mut self, t_s: f64, value: f64) {
        self.t_s.push(t_s);
        self.value.push(value);
    }
}

/// The phone's own orientation estimate (Android rotation vector, GetSensorData AHRS), kept only as a
/// reference: a Hamilton quaternion, w first, rotating the device frame to the phone's own navigation frame
/// (Android: east-north-up with magnetic north).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuatSeries {
    /// Sample times, seconds from the recording start, non-decreasing.
    pub t_s: Vec<f64>,
    /// `[w, x, y, z]`, unit norm.
    pub q_nav_device: Vec<[f64; 4]>,
}

impl QuatSeries {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when the stream has no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// An uncalibrated sensor stream together with the operating system's own bias estimate per sample
/// (Android `TYPE_GYROSCOPE_UNCALIBRATED`, `TYPE_MAGNETIC_FIELD_UNCALIBRATED`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UncalibratedSeries {
    /// Sample times, seconds from the recording start, non-decreasing.
    pub t_s: Vec<f64>,
    /// Raw (uncalibrated) values in the device frame.
    pub raw: Vec<[f64; 3]>,
    /// The OS bias estimate in the same unit; `raw - bias` is the OS's calibrated value.
    pub bias: Vec<[f64; 3]>,
}

impl UncalibratedSeries {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when the stream has no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// One access point heard in one scan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WifiObs {
    /// Index into [`Recording::bssids`].
    pub ap: u32,
    /// Received signal strength in dBm.
    pub rss_dbm: f64,
    /// Channel centre frequency in MHz (0 when the log does not say).
    pub freq_mhz: f64,
    /// When the phone last heard this AP, seconds from the recording start (the Microsoft logs carry it;
    /// cached, stale entries have it well before the scan time). `None` when the format has no such field.
    pub last_seen_s: Option<f64>,
}

/// One WiFi scan: the set of APs delivered together at one time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WifiScan {
    /// When the scan was delivered, seconds from the recording start.
    pub t_s: f64,
    /// The APs of this scan, at most one entry per AP.
    pub obs: Vec<WifiObs>,
}

/// One BLE advertisement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BleObs {
    /// Seconds from the recording start.
    pub t_s: f64,
    /// Index into [`Recording::ble_ids`].
    pub beacon: u32,
    /// Received signal strength in dBm.
    pub rss_dbm: f64,
}

/// A ground-truth point: the walker was at (x, y) on `floor` at time `t_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthPoint {
    /// Seconds from the recording start.
    pub t_s: f64,
    /// East coordinate in the site frame, metres.
    pub x_m: f64,
    /// North coordinate in the site frame, metres.
    pub y_m: f64,
    /// Floor number (0 = ground or first floor of the site's numbering, negative below).
    pub floor: i32,
}

/// The source format a recording was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SourceFormat {
    /// Microsoft Indoor Location Competition 2.0 path file.
    Ilc2020,
    /// IPIN competition / GetSensorData logfile.
    Ipin,
    /// indoornav's own canonical CSV directory (see `docs/formats/canonical.md`).
    Canonical,
    /// Built in memory (synthetic tests, user code).
    Memory,
}

impl SourceFormat {
    /// Stable lower-case name used in JSON output and the canonical format.
    pub fn name(self) -> &'static str {
        match self {
            SourceFormat::Ilc2020 => "ilc2020",
            SourceFormat::Ipin => "ipin",
            SourceFormat::Canonical => "canonical",
            SourceFormat::Memory => "memory",
        }
    }

    /// Inverse of [`SourceFormat::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "ilc2020" => Some(SourceFormat::Ilc2020),
            "ipin" => Some(SourceFormat::Ipin),
            "canonical" => Some(SourceFormat::Canonical),
            "memory" => Some(SourceFormat::Memory),
            _ => None,
        }
    }
}

/// How the site-local metric frame of the truth points relates to the world.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SiteFrame {
    /// Human-readable description of the frame and its origin (written into reports).
    pub description: String,
    /// WGS84 latitude of the frame origin, when the frame is tied to the globe.
    pub origin_lat_deg: Option<f64>,
    /// WGS84 longitude of the frame origin, when the frame is tied to the globe.
    pub origin_lon_deg: Option<f64>,
}

/// A floor-plan image in the site frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FloorPlan {
    /// Path of the image file as found next to the recording (may be relative to the dataset).
    pub image_path: String,
    /// Site-frame x of the image's left edge, metres.
    pub x_min_m: f64,
    /// Site-frame y of the image's bottom edge, metres.
    pub y_min_m: f64,
    /// Width covered by the image, metres.
    pub width_m: f64,
    /// Height covered by the image, metres.
    pub height_m: f64,
}

/// Where a recording came from and what it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Metadata {
    /// Source format.
    pub source_format: SourceFormat,
    /// Path the recording was read from.
    pub path: String,
    /// Device model (e.g. `OPPO PBCM10`, `samsung SM-A520F`), empty when unknown.
    pub device: String,
    /// Site name or id, empty when unknown.
    pub site: String,
    /// Floor name as the source gives it (e.g. `F2`, `0`), empty when unknown.
    pub floor: String,
    /// Absolute start of the recording as Unix time in nanoseconds (0 when unknown).
    pub start_unix_ns: i64,
    /// The site frame of the truth points.
    pub frame: SiteFrame,
    /// The floor plan, when the dataset has one.
    pub floor_plan: Option<FloorPlan>,
}

impl Default for Metadata {
    fn default() -> Self {
        Metadata {
            source_format: SourceFormat::Memory,
            path: String::new(),
            device: String::new(),
            site: String::new(),
            floor: String::new(),
            start_unix_ns: 0,
            frame: SiteFrame::default(),
            floor_plan: None,
        }
    }
}

/// What a reader saw while reading: counts that `indoornav info` reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadStats {
    /// Lines (or rows) in the source.
    pub lines: u64,
    /// Data records that were out of time order in the source and were sorted.
    pub out_of_order: u64,
    /// WiFi entries dropped as stale (last seen too long before the scan).
    pub stale_wifi: u64,
    /// WiFi entries dropped because their BSSID was already in the same scan (the strongest one is kept).
    pub duplicate_wifi: u64,
    /// Data records in the source by record type as the source names it (`TYPE_WIFI`, `ACCE`, ...), kept,
    /// ignored or unknown alike, counted before any filtering.
    pub records: BTreeMap<String, u64>,
    /// Lines skipped in lenient mode, by reason.
    pub skipped: BTreeMap<String, u64>,
    /// Record types the reader does not use, by type name, with their counts (never fatal).
    pub unknown_types: BTreeMap<String, u64>,
    /// Record types the reader recognised but deliberately does not keep (e.g. `LIGH`), with counts.
    pub ignored_types: BTreeMap<String, u64>,
    /// What the plausibility checks ([`crate::plausibility`]) found, by stream (`accel`, `gyro`, `mag`,
    /// `pressure`, `orientation`, `gyro_uncal`, `mag_uncal`, `wifi`, `ble`, `truth`) and reason code
    /// (`spike`, `time_backwards`, ...). Samples with `saturated` and `gap` are kept; every other reason was
    /// dropped.
    pub plausibility: BTreeMap<String, BTreeMap<String, u64>>,
}

impl ReadStats {
    /// Total number of skipped lines.
    pub fn skipped_total(&self) -> u64 {
        self.skipped.values().sum()
    }

    /// Adds `n` to the count of `reason` in `stream`.
    pub fn add_plausibility(&mut self, stream: &str, reason: crate::plausibility::Reason, n: u64) {
        if n == 0 {
            return;
        }
        let m = self.plausibility.entry(stream.to_string()).or_default();
        *m.entry(reason.code().to_string()).or_insert(0) += n;
    }

    /// Samples dropped by the plausibility checks (every reason except `saturated` and `gap`).
    pub fn plausibility_dropped(&self) -> u64 {
        self.plausibility
            .values()
            .flat_map(|m| m.iter())
            .filter(|(code, _)| crate::plausibility::Reason::from_code(code).is_none_or(|r| r.drops()))
            .map(|(_, n)| *n)
            .sum()
    }
}

/// A phone recording in the common model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    /// Where it came from.
    pub meta: Metadata,
    /// Accelerometer (specific force), m/s^2, device frame.
    pub accel_mps2: Vec3Series,
    /// Calibrated gyroscope, rad/s, device frame (the OS may already have removed its bias estimate).
    pub gyro_rps: Vec3Series,
    /// Calibrated magnetometer, microtesla, device frame.
    pub mag_ut: Vec3Series,
    /// Barometric pressure, hPa.
    pub pressure_hpa: ScalarSeries,
    /// The phone's own orientation estimate (reference only, never used by the engine's estimates).
    pub orientation_ref: QuatSeries,
    /// Uncalibrated gyroscope with the OS bias estimate, rad/s, when the log has it.
    pub gyro_uncal_rps: UncalibratedSeries,
    /// Uncalibrated magnetometer with the OS hard-iron estimate, microtesla, when the log has it.
    pub mag_uncal_ut: UncalibratedSeries,
    /// WiFi scans in time order.
    pub wifi: Vec<WifiScan>,
    /// BSSID (MAC, lower case `aa:bb:cc:dd:ee:ff`) of each AP index used in [`WifiObs::ap`].
    pub bssids: Vec<String>,
    /// SSID of each AP index (empty when hidden or unknown).
    pub ssids: Vec<String>,
    /// BLE advertisements in time order.
    pub ble: Vec<BleObs>,
    /// Identifier of each beacon index used in [`BleObs::beacon`].
    pub ble_ids: Vec<String>,
    /// Ground-truth points in time order.
    pub truth: Vec<TruthPoint>,
    /// What the reader saw.
    pub stats: ReadStats,
}

/// Median spacing of a sorted time vector, `None` with fewer than two distinct times.
pub fn median_interval_s(t_s: &[f64]) -> Option<f64> {
    let mut dt: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).collect();
    if dt.is_empty() {
        return None;
    }
    let mid = dt.len() / 2;
    let (_, m, _) = dt.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some(*m)
}

fn check_times(what: &str, t_s: &[f64]) -> Result<()> {
    for (i, t) in t_s.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::invalid(what, format!("time of sample {i} is not finite")));
        }
        if i > 0 && *t < t_s[i - 1] {
            return Err(Error::invalid(
                what,
                format!("times go backwards at sample {i} ({} s after {} s)", t, t_s[i - 1]),
            ));
        }
    }
    Ok(())
}

fn check_vec3(what: &str, t_s: &[f64], xyz: &[[f64; 3]]) -> Result<()> {
    if t_s.len() != xyz.len() {
        return Err(Error::invalid(what, format!("{} times but {} values", t_s.len(), xyz.len())));
    }
    check_times(what, t_s)?;
    if let Some(i) = xyz.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
        return Err(Error::invalid(what, format!("value of sample {i} is not finite")));
    }
    Ok(())
}

impl Recording {
    /// Time span covered by any stream, seconds (0 for an empty recording).
    pub fn duration_s(&self) -> f64 {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut see = |t: &[f64]| {
            if let (Some(a), Some(b)) = (t.first(), t.last()) {
                lo = lo.min(*a);
                hi = hi.max(*b);
            }
        };
        see(&self.accel_mps2.t_s);
        see(&self.gyro_rps.t_s);
        see(&self.mag_ut.t_s);
        see(&self.pressure_hpa.t_s);
        let wifi_t: Vec<f64> = self.wifi.iter().map(|s| s.t_s).collect();
        see(&wifi_t);
        let truth_t: Vec<f64> = self.truth.iter().map(|p| p.t_s).collect();
        see(&truth_t);
        if hi >= lo {
            hi - lo
        } else {
            0.0
        }
    }

    /// Median period between WiFi scans, seconds.
    pub fn wifi_scan_period_s(&self) -> Option<f64> {
        let t: Vec<f64> = self.wifi.iter().map(|s| s.t_s).collect();
        median_interval_s(&t)
    }

    /// Number of distinct APs heard in the scans.
    pub fn distinct_aps(&self) -> usize {
        let mut seen = vec![false; self.bssids.len()];
        for scan in &self.wifi {
            for o in &scan.obs {
                if let Some(s) = seen.get_mut(o.ap as usize) {
                    *s = true;
                }
            }
        }
        seen.iter().filter(|s| **s).count()
    }

    /// Checks the invariants the engine relies on: every stream time-ordered with finite times and values,
    /// matching lengths, AP and beacon indices in range. Readers call this before handing a recording out.
    pub fn validate(&self) -> Result<()> {
        check_vec3("accelerometer", &self.accel_mps2.t_s, &self.accel_mps2.xyz)?;
        check_vec3("gyroscope", &self.gyro_rps.t_s, &self.gyro_rps.xyz)?;
        check_vec3("magnetometer", &self.mag_ut.t_s, &self.mag_ut.xyz)?;
        check_vec3("uncalibrated gyroscope", &self.gyro_uncal_rps.t_s, &self.gyro_uncal_rps.raw)?;
        check_vec3("uncalibrated gyroscope bias", &self.gyro_uncal_rps.t_s, &self.gyro_uncal_rps.bias)?;
        check_vec3("uncalibrated magnetometer", &self.mag_uncal_ut.t_s, &self.mag_uncal_ut.raw)?;
        check_vec3("uncalibrated magnetometer bias", &self.mag_uncal_ut.t_s, &self.mag_uncal_ut.bias)?;
        if self.pressure_hpa.t_s.len() != self.pressure_hpa.value.len() {
            return Err(Error::invalid("pressure", "times and values differ in length"));
        }
        check_times("pressure", &self.pressure_hpa.t_s)?;
        if self.orientation_ref.t_s.len() != self.orientation_ref.q_nav_device.len() {
            return Err(Error::invalid("orientation reference", "times and values differ in length"));
        }
        check_times("orientation reference", &self.orientation_ref.t_s)?;
        let wifi_t: Vec<f64> = self.wifi.iter().map(|s| s.t_s).collect();
        check_times("wifi scans", &wifi_t)?;
        if self.ssids.len() != self.bssids.len() {
            return Err(Error::invalid("wifi", "ssids and bssids differ in length"));
        }
        for (k, scan) in self.wifi.iter().enumerate() {
            for o in &scan.obs {
                if o.ap as usize >= self.bssids.len() {
                    return Err(Error::invalid("wifi", format!("scan {k} refers to unknown AP index {}", o.ap)));
                }
                if !o.rss_dbm.is_finite() {
                    return Err(Error::invalid("wifi", format!("scan {k} has a non-finite RSS")));
                }
            }
        }
        let ble_t: Vec<f64> = self.ble.iter().map(|b| b.t_s).collect();
        check_times("ble", &ble_t)?;
        if let Some(b) = self.ble.iter().find(|b| b.beacon as usize >= self.ble_ids.len()) {
            return Err(Error::invalid("ble", format!("unknown beacon index {}", b.beacon)));
        }
        let truth_t: Vec<f64> = self.truth.iter().map(|p| p.t_s).collect();
        check_times("truth", &truth_t)?;
        if self.truth.iter().any(|p| !p.x_m.is_finite() || !p.y_m.is_finite()) {
            return Err(Error::invalid("truth", "a truth point has a non-finite coordinate"));
        }
        Ok(())
    }

    /// A copy with a constant bias added to the calibrated and uncalibrated gyroscope (the injection test of
    /// the thesis, section 3.4.1: +3, -3, +3 deg/s).
    pub fn with_gyro_bias(&self, bias_rps: [f64; 3]) -> Recording {
        let mut out = self.clone();
        for v in out.gyro_rps.xyz.iter_mut().chain(out.gyro_uncal_rps.raw.iter_mut()) {
            for (c, b) in v.iter_mut().zip(bias_rps) {
                *c += b;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Recording {
        let mut r = Recording::default();
        for i in 0..10 {
            let t = i as f64 * 0.02;
            r.accel_mps2.push(t, [0.0, 0.0, 9.8]);
            r.gyro_rps.push(t, [0.01, 0.0, 0.0]);
        }
        r.bssids = vec!["aa:bb:cc:dd:ee:ff".into()];
        r.ssids = vec![String::new()];
        r.wifi.push(WifiScan {
            t_s: 0.1,
            obs: vec![WifiObs { ap: 0, rss_dbm: -60.0, freq_mhz: 2412.0, last_seen_s: None }],
        });
        r
    }

    #[test]
    fn a_well_formed_recording_validates() {
        let r = tiny();
        r.validate().unwrap();
        assert!((r.duration_s() - 0.18).abs() < 1e-12);
        assert_eq!(r.distinct_aps(), 1);
    }

    #[test]
    fn backwards_time_and_nan_are_rejected() {
        let mut r = tiny();
        r.gyro_rps.t_s[5] = 0.0;
        assert!(matches!(r.validate(), Err(Error::InvalidInput { .. })));
        let mut r = tiny();
        r.accel_mps2.xyz[3][1] = f64::NAN;
        assert!(r.validate().is_err());
        let mut r = tiny();
        r.wifi[0].obs[0].ap = 7;
        assert!(r.validate().is_err());
    }

    #[test]
    fn injected_gyro_bias_is_added_to_every_sample() {
        let r = tiny().with_gyro_bias([0.1, -0.2, 0.3]);
        assert!(r.gyro_rps.xyz.iter().all(|v| (v[0] - 0.11).abs() < 1e-12 && (v[1] + 0.2).abs() < 1e-12));
    }

    #[test]
    fn median_interval_ignores_repeats() {
        assert_eq!(median_interval_s(&[0.0, 0.0, 1.0, 2.0, 3.0]), Some(1.0));
        assert_eq!(median_interval_s(&[1.0]), None);
    }
}
