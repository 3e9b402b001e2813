//! What the engine reports besides positions: the current [`Estimate`] with its [`Mode`] and
//! [`condition`]s, the run's [`Diagnostics`] (counts by source and reason, the start, stretches on dead
//! reckoning alone), the [`Output`] drained as it goes, and the run's notes in plain words.

use std::collections::BTreeMap;

use serde::{Serialize, Serializer};

use super::engine::health::SensorHealth;
use super::start::HeadingFit;
use crate::pdr::{HeadingSource, Step, StepStats};
use crate::qc::Reason;
use crate::trajectory::{Epoch, FixRecord};
use crate::units::rad_to_deg;

/// Conditions that explain why the estimate runs on dead reckoning ([`Estimate::conditions`]).
pub mod condition {
    /// The attitude filter has not finished its alignment yet.
    pub const NOT_ALIGNED: u32 = 1 << 0;
    /// The start is not known yet (WiFi start still fitting, or before the known start time).
    pub const NOT_STARTED: u32 = 1 << 1;
    /// No WiFi scan for `fusion.dr_only_after_s`.
    pub const NO_WIFI_SCANS: u32 = 1 << 2;
    /// Scans arrive, but no WiFi fix was used for `fusion.dr_only_after_s` (see `Diagnostics::wifi`).
    pub const WIFI_REJECTED: u32 = 1 << 3;
    /// The magnetometer read above `magnetic.max_field_ut` within `fusion.dr_only_after_s`.
    pub const MAG_SATURATED: u32 = 1 << 4;
    /// No plausible magnetometer sample for `fusion.dr_only_after_s`.
    pub const MAG_MISSING: u32 = 1 << 5;
    /// No magnetic fix was used for `fusion.dr_only_after_s` (see `Diagnostics::mm`).
    pub const MM_REJECTED: u32 = 1 << 6;
    /// The estimate is farther than `fusion.outside_map_m` from every reference point of the map.
    pub const OUTSIDE_MAP: u32 = 1 << 7;
    /// The accelerometer or the gyroscope stopped delivering (stale for `health.stale_after_s`): no steps,
    /// the output goes on with WiFi alone where the strategy has it.
    pub const INERTIAL_STALE: u32 = 1 << 8;
    /// Every sensor was silent for `health.long_gap_s` or more within `fusion.dr_only_after_s`.
    pub const SENSOR_GAP: u32 = 1 << 9;

    /// Every condition with its stable name.
    pub const NAMES: [(u32, &str); 10] = [
        (NOT_ALIGNED, "not_aligned"),
        (NOT_STARTED, "not_started"),
        (NO_WIFI_SCANS, "no_wifi_scans"),
        (WIFI_REJECTED, "wifi_rejected"),
        (MAG_SATURATED, "magnetometer_saturated"),
        (MAG_MISSING, "magnetometer_missing"),
        (MM_REJECTED, "mm_rejected"),
        (OUTSIDE_MAP, "outside_map"),
        (INERTIAL_STALE, "inertial_stale"),
        (SENSOR_GAP, "sensor_gap"),
    ];

    /// The names of the set bits.
    pub fn names(bits: u32) -> Vec<&'static str> {
        NAMES.iter().filter(|(b, _)| bits & b != 0).map(|(_, n)| *n).collect()
    }
}

/// A bit set of conditions as their names.
fn condition_names<S: Serializer>(bits: &u32, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.collect_seq(condition::names(*bits))
}

/// What the estimate is based on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Nothing yet: the attitude is aligning or no fix has come.
    NoEstimate,
    /// Before the start is known: the newest WiFi (or magnetic) fix alone.
    FixesOnly,
    /// The estimator with fixes used within `fusion.dr_only_after_s`.
    Tracking,
    /// The estimator on dead reckoning alone (no fix used lately, or a strategy without fixes).
    DeadReckoning,
    /// The inertial sensors stopped: no steps; WiFi fixes alone move the estimate (its covariance grows
    /// with the time since they stopped).
    WifiOnly,
    /// The inertial sensors stopped and the strategy has no fix to go on with: the position is held, its
    /// covariance growing.
    Holding,
}

impl Mode {
    /// Stable name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::NoEstimate => "no_estimate",
            Mode::FixesOnly => "fixes_only",
            Mode::Tracking => "tracking",
            Mode::DeadReckoning => "dead_reckoning",
            Mode::WifiOnly => "wifi_only",
            Mode::Holding => "holding",
        }
    }
}

impl Serialize for Mode {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// How the estimator started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StartKind {
    /// Not (yet) started, or a strategy without an estimator.
    #[default]
    NotStarted,
    /// From the given start pose (`--init truth`, or an explicit pose).
    KnownPose,
    /// From WiFi alone (`--init none`): no truth used.
    Wifi,
}

impl StartKind {
    /// Stable name (`""` when not started).
    pub fn name(self) -> &'static str {
        match self {
            StartKind::NotStarted => "",
            StartKind::KnownPose => "known_pose",
            StartKind::Wifi => "wifi",
        }
    }
}

impl Serialize for StartKind {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// The current estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The estimate itself (time of the state: the last step or fix).
    #[serde(flatten)]
    pub epoch: Epoch,
    /// What it is based on.
    pub mode: Mode,
    /// Bit set of [`condition`]s that hold now (serialized as their names).
    #[serde(serialize_with = "condition_names")]
    pub conditions: u32,
    /// Time of the newest processed event, seconds.
    pub now_s: f64,
    /// Seconds since a fix was last used (infinite when none was).
    pub since_fix_s: f64,
}

/// Counts of the fixes of one source.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SourceCounts {
    /// Attempts (scans located, profiles matched).
    pub attempts: u64,
    /// Fixes with a position.
    pub positions: u64,
    /// Fixes used (by the estimator, or as the output).
    pub used: u64,
    /// Outcomes by reason (used ones included).
    pub by_reason: BTreeMap<Reason, u64>,
    /// Time of the newest used fix, seconds.
    pub last_used_s: Option<f64>,
    /// Reason of the newest attempt (`None` before the first).
    pub last_reason: Option<Reason>,
}

impl SourceCounts {
    /// Counts one fix record.
    pub(crate) fn count(&mut self, r: &FixRecord) {
        self.attempts += 1;
        self.positions += r.x_m.is_finite() as u64;
        *self.by_reason.entry(r.reason).or_default() += 1;
        self.last_reason = Some(r.reason);
        if r.used {
            self.used += 1;
            self.last_used_s = Some(r.t_s);
        }
    }

    /// The counts by reason as `code count` pairs in the order of the codes.
    pub fn by_reason_text(&self) -> String {
        let mut v: Vec<(&str, u64)> = self.by_reason.iter().map(|(k, v)| (k.name(), *v)).collect();
        v.sort_unstable();
        v.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
    }
}

/// What the engine saw and did, for the diagnostics of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Diagnostics {
    /// Events pushed, per kind: accelerometer, gyroscope, magnetometer, WiFi scans.
    pub accel_events: u64,
    /// See `accel_events`.
    pub gyro_events: u64,
    /// See `accel_events`.
    pub mag_events: u64,
    /// See `accel_events`.
    pub wifi_events: u64,
    /// Barometer samples pushed.
    pub pressure_events: u64,
    /// BLE advertisements pushed (counted; no strategy uses them yet).
    pub ble_events: u64,
    /// The newest barometer reading, hPa.
    pub last_pressure_hpa: Option<f64>,
    /// Events with a time that is not finite (dropped).
    pub invalid_time_events: u64,
    /// Events that arrived out of time order and were put back in order.
    pub reordered_events: u64,
    /// Events that arrived more than `fusion.reorder_window_s` late (dropped).
    pub late_events: u64,
    /// Events released early because the buffer was full.
    pub overflow_events: u64,
    /// Steps detected.
    pub steps: u64,
    /// Of them, confirmed before the estimator started (their walking heading has no offset yet).
    pub steps_before_start: u64,
    /// Times the floor tracker moved the walker to another floor (maps of several floors).
    pub floor_changes: u64,
    /// Floor changes the barometer detected (maps of several floors).
    pub baro_floor_changes: u64,
    /// What the step detector saw.
    pub step_stats: StepStats,
    /// Magnetometer samples above `magnetic.max_field_ut` (kept out of the attitude filter).
    pub mag_saturated: u64,
    /// Magnetometer samples missing (zero or not finite).
    pub mag_missing: u64,
    /// WiFi fixes.
    pub wifi: SourceCounts,
    /// Magnetic fixes.
    pub mm: SourceCounts,
    /// When the attitude alignment finished, seconds.
    pub aligned_at_s: Option<f64>,
    /// When the estimator started, seconds.
    pub started_at_s: Option<f64>,
    /// How it started.
    pub start: StartKind,
    /// Offset added to the attitude heading track to get the walking heading, radians (0 before the start).
    pub heading_offset_rad: f64,
    /// The WiFi start's fit.
    pub heading_fit: Option<HeadingFit>,
    /// WiFi start fits tried before one was accepted.
    pub start_attempts: u64,
    /// Stretches in which no fix was used for `fusion.dr_only_after_s` (estimator strategies with fixes).
    pub dr_only_spans: u64,
    /// Time in those stretches, seconds.
    pub dr_only_s: f64,
    /// Stretches that ended with a used fix.
    pub recoveries: u64,
    /// Times the estimator was restarted from a re-fit of the recent WiFi fixes against the PDR track after
    /// `fusion.reset_after_rejections_count` of them in a row failed the level-2 gate.
    pub resets: u64,
    /// Steps at which the estimate was outside the mapped area.
    pub outside_map_steps: u64,
    /// Conditions seen at any step, or-ed (serialized as their names).
    #[serde(serialize_with = "condition_names")]
    pub conditions_seen: u32,
    /// Magnetic search radius of the newest DR/WiFi-circle match, metres.
    pub last_search_radius_m: f64,
    /// The state of every source: missing, healthy or stale, stops and resumes, sensor gaps
    /// (`fusion::engine::health`).
    pub health: SensorHealth,
}

/// Epochs, fixes and steps produced since the last drain.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    /// Estimates in time order.
    pub epochs: Vec<Epoch>,
    /// Fixes offered, in the order they came.
    pub fixes: Vec<FixRecord>,
    /// Every confirmed step, with its length and walking heading (the heading offset applied from the
    /// start on).
    pub steps: Vec<Step>,
}

/// What the notes of a run need besides the diagnostics.
pub(crate) struct NoteContext<'a> {
    pub map_notes: &'a [String],
    pub aligned_at_s: Option<f64>,
    pub alignment_used_mag: bool,
    pub needs_start: bool,
    pub start_t_s: f64,
    pub wifi_method: &'static str,
    pub outside_map_m: f64,
    /// The step model, described.
    pub step_model: String,
    /// Where the walking heading comes from (`pdr.heading_source_mode`).
    pub heading_source: HeadingSource,
}

/// What the steps say: how many in how many bouts, the model, the heading offset, and what the detector
/// dropped.
fn step_notes(d: &Diagnostics, c: &NoteContext<'_>) -> Vec<String> {
    let st = &d.step_stats;
    let mut n = vec![format!(
        "{} steps detected ({} after the start, {} walking bouts); step model: {}",
        d.steps,
        d.steps - d.steps_before_start,
        st.bouts,
        c.step_model
    )];
    n.push(match c.heading_source {
        HeadingSource::Gyro => "walking heading: the gyro with the attitude filter's bias estimate, without its \
                                heading corrections (pdr.heading_source_mode = gyro)"
            .into(),
        HeadingSource::Attitude => "walking heading: the attitude filter's rotation about the vertical, its \
                                    corrections included (pdr.heading_source_mode = attitude)"
            .into(),
    });
    if d.start != StartKind::NotStarted {
        n.push(format!("heading offset (walking minus attitude track): {:.1} deg", rad_to_deg(d.heading_offset_rad)));
    }
    if st.short_bouts > 0 {
        n.push(format!(
            "{} steps in {} bouts shorter than pdr.min_bout_steps were dropped (standing, shuffling or turning on \
             the spot)",
            st.short_bout_steps, st.short_bouts
        ));
    }
    if d.start != StartKind::NotStarted && d.steps == d.steps_before_start {
        n.push("no steps after the start: the walker stood still (or the phone was not carried); position held".into());
    }
    if st.peaks > 0 && st.merged_too_fast as f64 > 0.3 * st.peaks as f64 {
        n.push(format!(
            "{} of {} acceleration peaks came faster than pdr.min_step_period_s and were merged: vibration or \
             shaking rather than walking?",
            st.merged_too_fast, st.peaks
        ));
    }
    if st.skipped_samples > 0 || st.gaps > 0 {
        n.push(format!(
            "accelerometer: {} samples skipped (non-finite or backwards), {} gaps longer than pdr.max_step_period_s",
            st.skipped_samples, st.gaps
        ));
    }
    n
}

/// The run's notes in plain words.
pub(crate) fn notes(d: &Diagnostics, c: &NoteContext<'_>) -> Vec<String> {
    let mut n = Vec::new();
    n.extend(c.map_notes.iter().cloned());
    match c.aligned_at_s {
        None => n.push("attitude: never aligned (no gap-free stretch of attitude.alignment_window_s)".into()),
        Some(t) => n.push(format!(
            "attitude: aligned at {t:.1} s ({})",
            if c.alignment_used_mag { "heading from the magnetometer" } else { "no magnetometer" }
        )),
    }
    match (d.start, &d.heading_fit) {
        (StartKind::Wifi, Some(f)) => n.push(format!(
            "start from WiFi at {:.1} s: heading offset {:.1} deg (sigma {:.1}), {} of {} fixes inliers, residual \
             {:.1} m, track baseline {:.0} m",
            f.t_s,
            rad_to_deg(f.offset_rad),
            rad_to_deg(f.offset_sigma_rad),
            f.inliers,
            f.fixes,
            f.residual_rms_m,
            f.baseline_m
        )),
        // The particle filter starts from one scan, with no heading fit.
        (StartKind::Wifi, None) => n.push(format!(
            "start from WiFi at {:.1} s: hypotheses drawn around the scan's best RPs, no heading fit needed",
            d.started_at_s.unwrap_or(c.start_t_s)
        )),
        (StartKind::KnownPose, _) => {
            n.push(format!("start: the known pose at {:.1} s", d.started_at_s.unwrap_or(c.start_t_s)))
        }
        _ if c.needs_start => n.push(format!(
            "no start: the WiFi fixes never fixed the heading ({} fits tried): output is WiFi alone",
            d.start_attempts
        )),
        _ => {}
    }
    n.push(format!(
        "{} steps; events: {} accelerometer, {} gyroscope, {} magnetometer, {} WiFi",
        d.steps, d.accel_events, d.gyro_events, d.mag_events, d.wifi_events
    ));
    n.extend(step_notes(d, c));
    if d.reordered_events + d.late_events + d.invalid_time_events + d.overflow_events > 0 {
        n.push(format!(
            "events out of order: {} put back in order, {} too late (dropped), {} without a finite time, {} \
             released early",
            d.reordered_events, d.late_events, d.invalid_time_events, d.overflow_events
        ));
    }
    if d.wifi.attempts > 0 {
        n.push(format!(
            "WiFi ({}): {} scans located, {} with a position, {} used ({})",
            c.wifi_method,
            d.wifi.attempts,
            d.wifi.positions,
            d.wifi.used,
            d.wifi.by_reason_text()
        ));
    }
    if d.mm.attempts > 0 {
        n.push(format!(
            "magnetic matching: {} attempts, {} matched, {} used ({})",
            d.mm.attempts,
            d.mm.positions,
            d.mm.used,
            d.mm.by_reason_text()
        ));
    }
    if d.mag_saturated + d.mag_missing > 0 {
        n.push(format!(
            "magnetometer: {} samples saturated (kept out of the attitude), {} missing",
            d.mag_saturated, d.mag_missing
        ));
    }
    if d.dr_only_spans > 0 {
        n.push(format!(
            "dead reckoning alone in {} stretch(es), {:.0} s in all ({} ended by a good fix); conditions seen: {}",
            d.dr_only_spans,
            d.dr_only_s,
            d.recoveries,
            condition::names(d.conditions_seen).join(", ")
        ));
    }
    n.extend(super::engine::health::notes(&d.health));
    if d.outside_map_steps > 0 {
        n.push(format!(
            "{} steps outside the mapped area (farther than fusion.outside_map_m = {} m from any RP)",
            d.outside_map_steps, c.outside_map_m
        ));
    }
    n
}
