//! The streaming engine: one walk, one strategy, events in, estimates and diagnostics out.
//!
//! Per event, after the reorder buffer: the gyro, accelerometer and magnetometer go through the front end
//! (attitude filter, PDR, magnetic features); a confirmed step predicts the position-tracking filter (4-10)
//! and may trigger magnetic matching; a WiFi scan goes to the WiFi locator. Fixes then go where the strategy
//! says, through its quality control, and everything offered is recorded with its outcome.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use super::frontend::{Frontend, MagSample};
use super::init::{HeadingFit, StartPose, WifiStart};
use super::prepared::PreparedMap;
use super::reorder::{Event, Payload, Reorder};
use super::{FusionConfig, MmArea, MmUse, Strategy};
use crate::attitude::GyroBiasPrior;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::filter::{FilterInit, FixOutcome, Gate, PositionFilter, PositionFix};
use crate::magnetic::{
    dr_search_radius_m, level2_threshold_rule, ConsistencyCheck, MagMatch, MagMatcher, MagOutcome, MeasuredProfile,
    ProfileBuffer, SearchArea,
};
use crate::pdr::{Step, StepEvent, StepModel};
use crate::trajectory::{Epoch, FixRecord, FixSource, Trajectory};
use crate::units::rad_to_deg;
use crate::wifi::{FixPosition, ProfileLink, WifiFix, WifiLocator, WifiMethod};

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

    /// Every condition with its stable name.
    pub const NAMES: [(u32, &str); 8] = [
        (NOT_ALIGNED, "not_aligned"),
        (NOT_STARTED, "not_started"),
        (NO_WIFI_SCANS, "no_wifi_scans"),
        (WIFI_REJECTED, "wifi_rejected"),
        (MAG_SATURATED, "magnetometer_saturated"),
        (MAG_MISSING, "magnetometer_missing"),
        (MM_REJECTED, "mm_rejected"),
        (OUTSIDE_MAP, "outside_map"),
    ];

    /// The names of the set bits.
    pub fn names(bits: u32) -> Vec<&'static str> {
        NAMES.iter().filter(|(b, _)| bits & b != 0).map(|(_, n)| *n).collect()
    }
}

/// What the estimate is based on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Nothing yet: the attitude is aligning or no fix has come.
    NoEstimate,
    /// Before the start is known: the newest WiFi (or magnetic) fix alone.
    FixesOnly,
    /// The filter with fixes used within `fusion.dr_only_after_s`.
    Tracking,
    /// The filter on dead reckoning alone (no fix used lately, or a strategy without fixes).
    DeadReckoning,
}

impl Mode {
    /// Stable name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::NoEstimate => "no_estimate",
            Mode::FixesOnly => "fixes_only",
            Mode::Tracking => "tracking",
            Mode::DeadReckoning => "dead_reckoning",
        }
    }
}

/// The current estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The estimate itself (time of the state: the last step or fix).
    pub epoch: Epoch,
    /// What it is based on.
    pub mode: Mode,
    /// Bit set of [`condition`]s that hold now.
    pub conditions: u32,
    /// Time of the newest processed event, seconds.
    pub now_s: f64,
    /// Seconds since a fix was last used (infinite when none was).
    pub since_fix_s: f64,
}

/// Counts of the fixes of one source.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceCounts {
    /// Attempts (scans located, profiles matched).
    pub attempts: u64,
    /// Fixes with a position.
    pub positions: u64,
    /// Fixes used (by the filter, or as the output).
    pub used: u64,
    /// Outcomes by reason code (used ones included).
    pub by_reason: BTreeMap<&'static str, u64>,
    /// Time of the newest used fix, seconds.
    pub last_used_s: Option<f64>,
    /// Reason of the newest attempt.
    pub last_reason: &'static str,
}

impl SourceCounts {
    fn count(&mut self, reason: &'static str, has_position: bool, used: bool, t_s: f64) {
        self.attempts += 1;
        self.positions += has_position as u64;
        *self.by_reason.entry(reason).or_default() += 1;
        self.last_reason = reason;
        if used {
            self.used += 1;
            self.last_used_s = Some(t_s);
        }
    }
}

/// What the engine saw and did, for the diagnostics of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Events pushed, per kind: accelerometer, gyroscope, magnetometer, WiFi scans.
    pub accel_events: u64,
    /// See `accel_events`.
    pub gyro_events: u64,
    /// See `accel_events`.
    pub mag_events: u64,
    /// See `accel_events`.
    pub wifi_events: u64,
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
    /// When the filter started, seconds.
    pub started_at_s: Option<f64>,
    /// How it started: `known_pose` or `wifi`.
    pub start: &'static str,
    /// The WiFi start's fit.
    pub heading_fit: Option<HeadingFit>,
    /// WiFi start fits tried before one was accepted.
    pub start_attempts: u64,
    /// Stretches in which no fix was used for `fusion.dr_only_after_s` (filter strategies with fixes).
    pub dr_only_spans: u64,
    /// Time in those stretches, seconds.
    pub dr_only_s: f64,
    /// Stretches that ended with a used fix.
    pub recoveries: u64,
    /// Times the filter was restarted from a re-fit of the recent WiFi fixes against the PDR track after
    /// `fusion.reset_after_rejections_count` of them in a row failed the level-2 gate.
    pub resets: u64,
    /// Steps at which the estimate was outside the mapped area.
    pub outside_map_steps: u64,
    /// Conditions seen at any step, or-ed.
    pub conditions_seen: u32,
    /// Magnetic search radius of the newest DR/WiFi-circle match, metres.
    pub last_search_radius_m: f64,
}

/// Epochs and fixes produced since the last drain.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    /// Estimates in time order.
    pub epochs: Vec<Epoch>,
    /// Fixes offered, in the order they came.
    pub fixes: Vec<FixRecord>,
}

struct MagPipe {
    matcher: MagMatcher,
    buffer: ProfileBuffer,
    profile: MeasuredProfile,
    distance_m: f64,
    /// Dead reckoning alone (sum of the step vectors, walking heading), for the consistency check.
    dr_xy_m: [f64; 2],
    /// Temporal consistency of the matches along the walk (`magnetic.consistency_*`).
    consistency: ConsistencyCheck,
    steps_since: usize,
    broken: bool,
}

enum Start {
    /// Waiting for the known start time (and the attitude).
    Pose(StartPose),
    /// Fitting the rotation from WiFi fixes.
    Wifi(Box<WifiStart>),
    /// Running (or no start needed).
    Done,
}

/// Share of a step's duration [t - period, t] after `t0`.
fn share_after(e: &StepEvent, t0: f64) -> f64 {
    if e.period_s <= 0.0 {
        return if e.t_s > t0 { 1.0 } else { 0.0 };
    }
    ((e.t_s - (e.t_s - e.period_s).max(t0)) / e.period_s).clamp(0.0, 1.0)
}

/// The fusion level 2 of 5.4 on an innovation `d`: sigma, or rejection (`None`).
fn level2_fusion(d_m: f64, sigma_m: f64, threshold1_m: f64, gate_m: f64) -> Option<(f64, &'static str)> {
    if !d_m.is_finite() {
        return None;
    }
    let gate_m = gate_m.max(threshold1_m);
    if d_m <= threshold1_m {
        Some((sigma_m, "used"))
    } else if d_m <= gate_m {
        // 4.3.3: s = d / sigma scales the sigma, so a fix is trusted about as far as it is from us; written
        // relative to threshold1 so the sigma is continuous when threshold1 differs from sigma.
        Some((sigma_m * d_m / threshold1_m.max(1e-9), "used_scaled"))
    } else {
        None
    }
}

const MAX_PENDING_EVENTS: usize = 1 << 16;

/// The gate in metres, widened to `widen` standard deviations of the predicted innovation (largest axis of
/// the filter's position covariance plus the fix's variance) when that is larger.
fn widened_gate(gate_m: f64, widen: f64, cov: [[f64; 2]; 2], fix_sigma_m: f64) -> f64 {
    if widen <= 0.0 {
        return gate_m;
    }
    let (a, b, d) = (cov[0][0], 0.5 * (cov[0][1] + cov[1][0]), cov[1][1]);
    let lmax = 0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let s = (lmax.max(0.0) + fix_sigma_m * fix_sigma_m).sqrt();
    if s.is_finite() {
        gate_m.max(widen * s)
    } else {
        gate_m
    }
}

/// The streaming engine. See the module documentation.
pub struct Engine {
    map: Arc<PreparedMap>,
    strategy: Strategy,
    cfg: Config,
    fc: FusionConfig,
    reorder: Reorder,
    front: Frontend,
    model: StepModel,
    start: Start,
    start_t_s: f64,
    needs_start: bool,
    wifi: Option<WifiLocator>,
    wifi_method: WifiMethod,
    mag: Option<MagPipe>,
    filter: Option<PositionFilter>,
    prev_heading_rad: f64,
    floor: i32,
    floor_votes: VecDeque<i32>,
    odo: VecDeque<(f64, f64, f64)>,
    odo_xy: [f64; 2],
    wifi_scan_times: VecDeque<f64>,
    links: Vec<ProfileLink>,
    last_wifi_fix: Option<(f64, [f64; 2])>,
    last_wifi_scan_s: f64,
    last_good_mag_s: f64,
    last_saturated_s: f64,
    last_fix_used_s: f64,
    in_dr_only: bool,
    gate_rejections: usize,
    /// The PDR track and the WiFi fixes that passed level 1, for the re-fit after a divergence.
    recent: WifiStart,
    last_step_s: f64,
    outside: bool,
    latest: Option<Epoch>,
    last_out_t_s: f64,
    now_s: f64,
    out: Output,
    diag: Diagnostics,
    scratch: Vec<u32>,
}

impl Engine {
    /// An engine for one walk. `init` is a known start pose, or `None` to start from WiFi alone. `model` is
    /// the step-length model (the default Weinberg model when `None`).
    ///
    /// Errors: a configuration out of range, a prepared map made with another `[wifi]` or `[magnetic]`
    /// section, a start pose that is not finite, a WiFi start or a WiFi strategy on a map without WiFi RPs.
    pub fn new(
        map: Arc<PreparedMap>,
        strategy: Strategy,
        cfg: &Config,
        init: Option<StartPose>,
        model: Option<StepModel>,
    ) -> Result<Engine> {
        cfg.validate()?;
        map.check_config(cfg)?;
        let fc = cfg.fusion.clone();
        let model = model.unwrap_or_else(|| StepModel::default_weinberg(&cfg.pdr));
        let front = Frontend::new(cfg, model.clone(), None)?;
        let wifi_method = strategy.wifi_method(&fc)?;
        // Which strategies need a start: every one that outputs the filter, and those that use it inside
        // (profile links of wifi-profile, the DR/WiFi circle of mm@dr+wifi).
        let needs_start =
            strategy.outputs_filter() || strategy == Strategy::Wifi(WifiMethod::Profile) || strategy.wifi_into_filter();
        if let Some(p) = &init {
            if !p.is_finite() {
                return Err(Error::invalid("start pose", format!("not finite: {p:?}")));
            }
        }
        let wifi_start = init.is_none() && needs_start;
        if (strategy.uses_wifi() || wifi_start) && map.radio().rp_count() < 2 {
            let why = if wifi_start { "the WiFi start" } else { "this strategy" };
            return Err(Error::insufficient(
                "site map",
                format!("{why} needs WiFi reference points; the map has {}", map.radio().rp_count()),
            ));
        }
        let wifi =
            if strategy.uses_wifi() || wifi_start { Some(WifiLocator::new(&cfg.wifi, wifi_method)?) } else { None };
        let mag = match strategy.mm_area() {
            Some(_) => Some(MagPipe {
                matcher: MagMatcher::new(&cfg.magnetic)?,
                buffer: ProfileBuffer::new(&cfg.magnetic)?,
                profile: MeasuredProfile::default(),
                distance_m: 0.0,
                dr_xy_m: [0.0, 0.0],
                consistency: ConsistencyCheck::new(&cfg.magnetic),
                steps_since: 0,
                broken: false,
            }),
            None => None,
        };
        let (start, floor, start_t_s) = match init {
            Some(p) => (Start::Pose(p), p.floor, p.t_s),
            None if needs_start => {
                (Start::Wifi(Box::default()), map.floors().first().copied().unwrap_or(0), f64::NEG_INFINITY)
            }
            None => (Start::Done, map.floors().first().copied().unwrap_or(0), f64::NEG_INFINITY),
        };
        Ok(Engine {
            reorder: Reorder::new(fc.reorder_window_s),
            map,
            strategy,
            cfg: cfg.clone(),
            fc,
            front,
            model,
            start,
            start_t_s,
            needs_start,
            wifi,
            wifi_method,
            mag,
            filter: None,
            prev_heading_rad: 0.0,
            floor,
            floor_votes: VecDeque::new(),
            odo: VecDeque::new(),
            odo_xy: [0.0, 0.0],
            wifi_scan_times: VecDeque::new(),
            links: Vec::new(),
            last_wifi_fix: None,
            last_wifi_scan_s: f64::NEG_INFINITY,
            last_good_mag_s: f64::NEG_INFINITY,
            last_saturated_s: f64::NEG_INFINITY,
            last_fix_used_s: f64::NEG_INFINITY,
            in_dr_only: false,
            gate_rejections: 0,
            recent: WifiStart::default(),
            last_step_s: f64::NEG_INFINITY,
            outside: false,
            latest: None,
            last_out_t_s: f64::NEG_INFINITY,
            now_s: f64::NEG_INFINITY,
            out: Output::default(),
            diag: Diagnostics::default(),
            scratch: Vec::new(),
        })
    }

    /// Tells the engine where its gyro samples come from (an Android `TYPE_GYROSCOPE` stream is already
    /// calibrated by the OS: `GyroBiasPrior::OsCalibrated`), overriding `attitude.gyro_bias_prior_mode`.
    /// Only before the first event. Errors: events were pushed already.
    pub fn set_gyro_bias_prior(&mut self, prior: GyroBiasPrior) -> Result<()> {
        let d = &self.diag;
        if d.accel_events + d.gyro_events + d.mag_events + d.wifi_events + d.invalid_time_events > 0 {
            return Err(Error::invalid("gyro bias prior", "set it before the first event"));
        }
        self.front = Frontend::new(&self.cfg, self.model.clone(), Some(prior))?;
        Ok(())
    }

    /// The strategy.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    /// The prepared map.
    pub fn map(&self) -> &Arc<PreparedMap> {
        &self.map
    }

    /// One accelerometer sample (m/s^2, device frame).
    pub fn push_accel(&mut self, t_s: f64, f_mps2: [f64; 3]) {
        self.diag.accel_events += 1;
        self.push(t_s, Payload::Accel(f_mps2));
    }

    /// One gyroscope sample (rad/s, device frame).
    pub fn push_gyro(&mut self, t_s: f64, w_rps: [f64; 3]) {
        self.diag.gyro_events += 1;
        self.push(t_s, Payload::Gyro(w_rps));
    }

    /// One magnetometer sample (uT, device frame).
    pub fn push_mag(&mut self, t_s: f64, m_ut: [f64; 3]) {
        self.diag.mag_events += 1;
        self.push(t_s, Payload::Mag(m_ut));
    }

    /// One WiFi scan: (AP index in the prepared map, see [`PreparedMap::ap_index`], RSS dBm).
    pub fn push_wifi(&mut self, t_s: f64, scan: &[(u32, f64)]) {
        self.diag.wifi_events += 1;
        self.push(t_s, Payload::Wifi(scan.to_vec()));
    }

    fn push(&mut self, t_s: f64, payload: Payload) {
        if !t_s.is_finite() {
            self.diag.invalid_time_events += 1;
            return;
        }
        self.reorder.push(t_s, payload);
        while let Some(ev) = self.reorder.pop_ready() {
            self.process(ev);
        }
        while self.reorder.len() > MAX_PENDING_EVENTS {
            // A stream stuck at one time would grow the buffer without bound: release the oldest.
            self.diag.overflow_events += 1;
            if let Some(ev) = self.reorder.pop() {
                self.process(ev);
            }
        }
        let st = self.reorder.stats();
        self.diag.reordered_events = st.reordered;
        self.diag.late_events = st.dropped_late;
    }

    /// Processes every buffered event (the end of a stream, or before reading an estimate that must not lag
    /// by the reorder window).
    pub fn flush(&mut self) {
        while let Some(ev) = self.reorder.pop() {
            self.process(ev);
        }
    }

    /// Takes the epochs and fixes produced since the last call.
    pub fn drain(&mut self) -> Output {
        std::mem::take(&mut self.out)
    }

    /// Diagnostics so far.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The current estimate (`None` before the first one).
    pub fn estimate(&self) -> Option<Estimate> {
        let now = self.now_s;
        let since_fix = if self.last_fix_used_s.is_finite() { now - self.last_fix_used_s } else { f64::INFINITY };
        let conditions = self.conditions();
        let (epoch, mode) = match &self.filter {
            Some(f) => {
                let mut e = f.epoch();
                e.floor = self.floor;
                let has_fixes = self.strategy.wifi_into_filter() || self.strategy.mm_area().is_some();
                let mode = if has_fixes && since_fix <= self.fc.dr_only_after_s {
                    Mode::Tracking
                } else {
                    Mode::DeadReckoning
                };
                if self.strategy.outputs_filter() {
                    (e, mode)
                } else {
                    match self.latest {
                        Some(l) => (l, Mode::FixesOnly),
                        None => (e, Mode::DeadReckoning),
                    }
                }
            }
            None => match self.latest {
                Some(l) => (l, Mode::FixesOnly),
                None => return None,
            },
        };
        Some(Estimate { epoch, mode, conditions, now_s: now, since_fix_s: since_fix })
    }

    fn conditions(&self) -> u32 {
        use condition::*;
        let now = self.now_s;
        let window = self.fc.dr_only_after_s;
        let mut c = 0;
        if !self.front.attitude().is_aligned() {
            c |= NOT_ALIGNED;
        }
        if self.needs_start && self.filter.is_none() {
            c |= NOT_STARTED;
        }
        if self.wifi.is_some() && self.strategy.uses_wifi() {
            if now - self.last_wifi_scan_s > window {
                c |= NO_WIFI_SCANS;
            } else if self.diag.wifi.last_used_s.map_or(true, |t| now - t > window) {
                c |= WIFI_REJECTED;
            }
        }
        if self.mag.is_some() {
            if now - self.last_saturated_s <= window {
                c |= MAG_SATURATED;
            }
            if now - self.last_good_mag_s > window {
                c |= MAG_MISSING;
            }
            if self.diag.mm.last_used_s.map_or(true, |t| now - t > window) {
                c |= MM_REJECTED;
            }
        }
        if self.outside {
            c |= OUTSIDE_MAP;
        }
        c
    }

    /// Ends the stream: flushes the buffer, takes the steps still waiting, and returns the whole output
    /// with notes (for a batch run; a streaming app drains as it goes).
    pub fn finish(mut self) -> (Trajectory, Diagnostics) {
        self.flush();
        for step in self.front.finish() {
            self.on_step(step);
        }
        let notes = self.notes();
        let out = std::mem::take(&mut self.out);
        let traj =
            Trajectory { strategy: self.strategy.name().to_string(), epochs: out.epochs, fixes: out.fixes, notes };
        (traj, self.diag)
    }

    fn notes(&self) -> Vec<String> {
        let d = &self.diag;
        let mut n = Vec::new();
        n.extend(self.map.notes().iter().cloned());
        let ad = self.front.attitude().diagnostics();
        match ad.aligned_at_s {
            None => n.push("attitude: never aligned (no gap-free stretch of attitude.alignment_window_s)".into()),
            Some(t) => n.push(format!(
                "attitude: aligned at {t:.1} s ({})",
                if ad.alignment_used_mag { "heading from the magnetometer" } else { "no magnetometer" }
            )),
        }
        match (d.start, &d.heading_fit) {
            ("wifi", Some(f)) => n.push(format!(
                "start from WiFi at {:.1} s: heading offset {:.1} deg (sigma {:.1}), {} of {} fixes inliers, \
                 residual {:.1} m, track baseline {:.0} m",
                f.t_s,
                rad_to_deg(f.offset_rad),
                rad_to_deg(f.offset_sigma_rad),
                f.inliers,
                f.fixes,
                f.residual_rms_m,
                f.baseline_m
            )),
            ("known_pose", _) => {
                n.push(format!("start: the known pose at {:.1} s", d.started_at_s.unwrap_or(self.start_t_s)))
            }
            _ if self.needs_start => n.push(format!(
                "no start: the WiFi fixes never fixed the heading ({} fits tried): output is WiFi alone",
                d.start_attempts
            )),
            _ => {}
        }
        n.push(format!(
            "{} steps; events: {} accelerometer, {} gyroscope, {} magnetometer, {} WiFi",
            d.steps, d.accel_events, d.gyro_events, d.mag_events, d.wifi_events
        ));
        if d.reordered_events + d.late_events + d.invalid_time_events + d.overflow_events > 0 {
            n.push(format!(
                "events out of order: {} put back in order, {} too late (dropped), {} without a finite time, {} \
                 released early",
                d.reordered_events, d.late_events, d.invalid_time_events, d.overflow_events
            ));
        }
        let counts =
            |c: &SourceCounts| c.by_reason.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ");
        if d.wifi.attempts > 0 {
            n.push(format!(
                "WiFi ({}): {} scans located, {} with a position, {} used ({})",
                self.wifi_method.name(),
                d.wifi.attempts,
                d.wifi.positions,
                d.wifi.used,
                counts(&d.wifi)
            ));
        }
        if d.mm.attempts > 0 {
            n.push(format!(
                "magnetic matching: {} attempts, {} matched, {} used ({})",
                d.mm.attempts,
                d.mm.positions,
                d.mm.used,
                counts(&d.mm)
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
        if d.outside_map_steps > 0 {
            n.push(format!(
                "{} steps outside the mapped area (farther than fusion.outside_map_m = {} m from any RP)",
                d.outside_map_steps, self.fc.outside_map_m
            ));
        }
        n
    }

    // --- processing ----------------------------------------------------------------------------------------

    fn process(&mut self, ev: Event) {
        self.now_s = self.now_s.max(ev.t_s);
        let t = ev.t_s;
        match ev.payload {
            Payload::Gyro(w) => {
                self.front.gyro(t, w);
                if self.diag.aligned_at_s.is_none() {
                    self.diag.aligned_at_s = self.front.aligned_at_s();
                }
                self.try_start_pose(t);
            }
            Payload::Accel(a) => {
                if let Some(step) = self.front.accel(t, a) {
                    self.on_step(step);
                }
            }
            Payload::Mag(m) => self.on_mag(t, m),
            Payload::Wifi(scan) => self.on_wifi(t, &scan),
        }
    }

    fn try_start_pose(&mut self, t_s: f64) {
        let Start::Pose(p) = self.start else { return };
        if !self.front.attitude().is_aligned() || t_s < p.t_s || self.front.aligned_at_s().is_none() {
            return;
        }
        // Walking heading = attitude track + offset; the pose gives it at its time.
        let raw = self.front.raw_heading_rad();
        self.front.set_heading_offset(p.heading_rad - raw);
        match PositionFilter::new(&p, &self.cfg.filter) {
            Ok(f) => {
                self.prev_heading_rad = p.heading_rad;
                self.filter = Some(f);
                self.diag.started_at_s = Some(p.t_s);
                self.diag.start = "known_pose";
                self.start = Start::Done;
                self.start_t_s = p.t_s;
                self.floor = p.floor;
                if let Some(f) = &self.filter {
                    let mut e = f.epoch();
                    e.floor = self.floor;
                    self.emit(e);
                }
            }
            Err(_) => {
                // Checked finite in `new`; a filter that cannot start leaves the engine without a start.
                self.start = Start::Done;
            }
        }
    }

    fn on_mag(&mut self, t_s: f64, m_ut: [f64; 3]) {
        let sample = self.front.mag(t_s, m_ut);
        self.diag.mag_saturated = self.front.mag_saturated;
        self.diag.mag_missing = self.front.mag_missing;
        let features = match sample {
            MagSample::Good(f) => {
                self.last_good_mag_s = t_s;
                f
            }
            MagSample::Saturated(f) => {
                self.last_saturated_s = t_s;
                f
            }
            MagSample::Missing => None,
        };
        if let (Some(pipe), Some(f)) = (self.mag.as_mut(), features) {
            if pipe.buffer.push_timed(t_s, f).is_err() {
                pipe.broken = true;
            }
        }
    }

    fn on_step(&mut self, step: Step) {
        self.diag.steps += 1;
        let t = step.event.t_s;
        let prev_step_s = self.last_step_s;
        self.last_step_s = self.last_step_s.max(t);
        let mut scale = 1.0;
        if let Some(f) = self.filter.as_mut() {
            scale = 1.0 + f.step_scale();
            let share = share_after(&step.event, self.start_t_s);
            let dpsi = step.heading_rad - self.prev_heading_rad;
            self.prev_heading_rad = step.heading_rad;
            if t > f.t_s() && share > 0.0 && f.predict_step(t, share * step.length_m, dpsi).is_ok() {
                if self.fc.reset_after_rejections_count > 0 {
                    self.recent.step(t, share * step.length_m, step.heading_rad);
                }
                let s = share * step.length_m * (1.0 + f.step_scale());
                let (sn, cs) = f.heading_rad().sin_cos();
                self.odo_xy[0] += s * sn;
                self.odo_xy[1] += s * cs;
                self.odo.push_back((t, self.odo_xy[0], self.odo_xy[1]));
                while self.odo.len() > self.fc.profile_links_steps + 1 {
                    self.odo.pop_front();
                }
                if self.strategy.outputs_filter() {
                    let mut e = f.epoch();
                    e.floor = self.floor;
                    self.emit(e);
                }
                self.after_step(t, prev_step_s);
            }
        } else if let Start::Wifi(ws) = &mut self.start {
            ws.step(t, step.length_m, step.heading_rad);
        }
        if self.mag.is_some() {
            self.mag_step(t, step.length_m * scale, step.heading_rad);
        }
    }

    /// Bookkeeping after a filter step: the dead-reckoning-only stretches and the mapped-area check.
    fn after_step(&mut self, t_s: f64, prev_step_s: f64) {
        let Some(f) = &self.filter else { return };
        let [x, y] = f.position_m();
        self.outside =
            self.map.has_rps() && !self.map.is_mapped_near(x, y, self.floor, self.fc.outside_map_m, &mut self.scratch);
        if self.outside {
            self.diag.outside_map_steps += 1;
        }
        let has_fixes = self.strategy.wifi_into_filter() || self.strategy.mm_area().is_some();
        if !has_fixes || !self.strategy.outputs_filter() {
            return;
        }
        let since = t_s - self.last_fix_used_s.max(self.start_t_s);
        if since > self.fc.dr_only_after_s {
            if !self.in_dr_only {
                self.in_dr_only = true;
                self.diag.dr_only_spans += 1;
            }
            self.diag.conditions_seen |= self.conditions();
        }
        if self.in_dr_only {
            self.diag.dr_only_s += if prev_step_s.is_finite() { (t_s - prev_step_s).max(0.0) } else { 0.0 };
        }
    }

    fn fix_used(&mut self, t_s: f64) {
        self.last_fix_used_s = self.last_fix_used_s.max(t_s);
        if self.in_dr_only {
            self.in_dr_only = false;
            self.diag.recoveries += 1;
        }
    }

    fn emit(&mut self, mut e: Epoch) {
        if e.t_s < self.last_out_t_s {
            e.t_s = self.last_out_t_s;
        }
        self.last_out_t_s = e.t_s;
        self.latest = Some(e);
        self.out.epochs.push(e);
    }

    fn record(&mut self, r: FixRecord) {
        self.out.fixes.push(r);
    }

    // --- magnetic matching -------------------------------------------------------------------------------

    fn mag_step(&mut self, t_s: f64, length_m: f64, heading_rad: f64) {
        let every = self.fc.mm_every_steps;
        let Some(pipe) = self.mag.as_mut() else { return };
        let length_m = length_m.max(0.0);
        pipe.distance_m += length_m;
        pipe.dr_xy_m[0] += length_m * heading_rad.sin();
        pipe.dr_xy_m[1] += length_m * heading_rad.cos();
        // With the step's walking heading the matcher can check the profile's shape (its turns) against the
        // candidate's.
        if pipe.buffer.step_timed_heading(t_s, pipe.distance_m, heading_rad).is_err() {
            pipe.broken = true;
        }
        pipe.steps_since += 1;
        if pipe.steps_since < every {
            return;
        }
        pipe.buffer.profile(&mut pipe.profile);
        if pipe.profile.fault == Some(MagOutcome::NotEnoughSteps) {
            return;
        }
        pipe.steps_since = 0;
        let area = match self.search_area(t_s) {
            Ok(a) => a,
            Err(why) => {
                self.diag.mm.count(why, false, false, t_s);
                self.record(FixRecord::without_position(t_s, FixSource::Mm, why, f64::NAN));
                return;
            }
        };
        let Some(pipe) = self.mag.as_mut() else { return };
        let result = pipe.matcher.match_profile(self.map.mag(), &pipe.profile, &area);
        match result {
            Ok(m) => self.use_match(t_s, &m),
            Err(_) => {
                self.diag.mm.count("invalid_search_area", false, false, t_s);
            }
        }
    }

    fn search_area(&mut self, t_s: f64) -> std::result::Result<SearchArea, &'static str> {
        let area = match self.strategy.mm_area() {
            Some(MmArea::Whole) | None => SearchArea::whole(),
            Some(MmArea::WifiCircle) => match self.last_wifi_fix {
                Some((tf, [x, y])) if t_s - tf <= self.fc.max_wifi_fix_age_s => {
                    SearchArea::circle(x, y, self.cfg.magnetic.wifi_search_radius_m)
                }
                _ => return Err("no_wifi_fix_for_search"),
            },
            Some(MmArea::FilterCircle) => match &self.filter {
                Some(f) => {
                    let [x, y] = f.position_m();
                    let r = dr_search_radius_m(f.cov_xy_m2(), &self.cfg.magnetic);
                    self.diag.last_search_radius_m = r;
                    SearchArea::circle(x, y, r)
                }
                None => return Err("no_estimate_for_search"),
            },
        };
        Ok(if self.map.floors().len() > 1 { area.on_floor(self.floor) } else { area })
    }

    /// Distance from (x, y) to the filter's current position, metres (NaN before the filter starts).
    fn distance_to_estimate_m(&self, x_m: f64, y_m: f64) -> f64 {
        self.filter.as_ref().map_or(f64::NAN, |f| {
            let [fx, fy] = f.position_m();
            (x_m - fx).hypot(y_m - fy)
        })
    }

    fn use_match(&mut self, t_s: f64, m: &MagMatch) {
        let Some([x, y]) = m.position_m else {
            self.diag.mm.count(m.reason(), false, false, t_s);
            self.record(FixRecord::without_position(t_s, FixSource::Mm, m.reason(), m.best_cost_ut2));
            return;
        };
        let floor = m.floor.unwrap_or(self.floor);
        let cost = m.best_cost_ut2;
        let qc = if self.fc.mm_max_rms_ut > 0.0 && m.best_rms_ut > self.fc.mm_max_rms_ut {
            Some("mm_cost_above_threshold")
        } else if self.fc.mm_max_spread_m > 0.0 && m.spread_m > self.fc.mm_max_spread_m {
            Some("mm_candidates_spread")
        } else {
            // Level 1 along the walk (magnetic module): an earlier match carried forward by the dead
            // reckoning must land near this one.
            match self.mag.as_mut() {
                Some(pipe) => {
                    let c = pipe.consistency.check(pipe.distance_m, pipe.dr_xy_m, [x, y]);
                    match (c.confirmed, c.reason) {
                        (true, _) => None,
                        (false, "no_earlier_fix") => Some("mm_no_earlier_fix"),
                        (false, _) => Some("mm_inconsistent"),
                    }
                }
                None => None,
            }
        };
        if let Some(why) = qc {
            let innovation = self.distance_to_estimate_m(x, y);
            self.record_mm_match(t_s, [x, y], f64::NAN, false, why, innovation, cost);
            return;
        }
        let mm_use = self.strategy.mm_use().unwrap_or(MmUse::Output);
        if mm_use == MmUse::Output {
            let sigma = self.fc.mm_sigma_m;
            let innovation = self.distance_to_estimate_m(x, y);
            self.record_mm_match(t_s, [x, y], sigma, true, "matched", innovation, cost);
            if t_s >= self.start_t_s {
                let v = sigma * sigma;
                self.emit(Epoch { t_s, x_m: x, y_m: y, floor, heading_rad: f64::NAN, cov_xy_m2: [[v, 0.0], [0.0, v]] });
            }
            return;
        }
        let Some(f) = self.filter.as_mut() else {
            self.record_mm_match(t_s, [x, y], f64::NAN, false, "before_start", f64::NAN, cost);
            return;
        };
        let mag = &self.cfg.magnetic;
        let probe = PositionFix::isotropic(FixSource::Mm, t_s, x, y, mag.level2_sigma_m);
        let d = f.preview(&probe).innovation_m;
        let (outcome, fix): (FixOutcome, PositionFix) = match mm_use {
            MmUse::PlainKf => (f.update_position(&probe, Gate::None), probe),
            MmUse::Adaptive => (f.update_position_adaptive(&probe, Gate::None), probe),
            MmUse::ThresholdRule => {
                let l2 = level2_threshold_rule(d, mag);
                if l2.used {
                    let fix = PositionFix::isotropic(FixSource::Mm, t_s, x, y, l2.sigma_m);
                    let mut o = f.update_position(&fix, Gate::None);
                    if o.used {
                        o.reason = l2.reason;
                    }
                    (o, fix)
                } else {
                    let mut o = f.preview(&probe);
                    o.reason = l2.reason;
                    (o, probe)
                }
            }
            MmUse::Fusion | MmUse::Output => {
                let gate = widened_gate(self.fc.mm_gate_m, self.fc.gate_widen_sigma, f.cov_xy_m2(), self.fc.mm_sigma_m);
                match level2_fusion(d, self.fc.mm_sigma_m, self.fc.mm_threshold1_m, gate) {
                    Some((sigma, why)) => {
                        let fix = PositionFix::isotropic(FixSource::Mm, t_s, x, y, sigma);
                        let mut o = f.update_position(&fix, Gate::None);
                        if o.used {
                            o.reason = why;
                        }
                        (o, fix)
                    }
                    None => {
                        let fix = PositionFix::isotropic(FixSource::Mm, t_s, x, y, self.fc.mm_sigma_m);
                        let mut o = f.preview(&fix);
                        o.reason = "innovation_above_gate";
                        (o, fix)
                    }
                }
            }
        };
        self.diag.mm.count(outcome.reason, true, outcome.used, t_s);
        self.record(outcome.record(&fix, cost));
        if outcome.used {
            self.fix_used(t_s);
            if let Some(f) = &self.filter {
                let mut e = f.epoch();
                e.floor = self.floor;
                self.emit(e);
            }
        }
    }

    /// Counts and records a magnetic match that got a position but did not go through the filter's update
    /// (refused by quality control, output as it is, or before the start).
    #[allow(clippy::too_many_arguments)]
    fn record_mm_match(
        &mut self,
        t_s: f64,
        xy_m: [f64; 2],
        sigma_m: f64,
        used: bool,
        reason: &'static str,
        innovation_m: f64,
        cost: f64,
    ) {
        self.diag.mm.count(reason, true, used, t_s);
        self.record(FixRecord {
            t_s,
            source: FixSource::Mm,
            x_m: xy_m[0],
            y_m: xy_m[1],
            sigma_m,
            used,
            reason,
            innovation_m,
            cost,
        });
    }

    // --- WiFi ----------------------------------------------------------------------------------------------

    fn profile_links(&mut self, t_s: f64) {
        self.links.clear();
        // Links for the profile method (5.2.3) and for the locator's DR-aligned averaging of every method.
        let wanted = self.wifi_method == WifiMethod::Profile || self.cfg.wifi.use_dr_alignment;
        if !wanted || self.filter.is_none() || self.odo.len() < 2 {
            return;
        }
        let first_t = self.odo.front().map_or(f64::INFINITY, |o| o.0);
        let now = self.odo_xy;
        for &ts in &self.wifi_scan_times {
            if ts < first_t || ts >= t_s {
                continue;
            }
            // Odometry at the scan time, interpolated between the steps around it.
            let k = self.odo.partition_point(|o| o.0 <= ts);
            let (x, y) = if k == 0 {
                (self.odo[0].1, self.odo[0].2)
            } else if k >= self.odo.len() {
                let o = self.odo[self.odo.len() - 1];
                (o.1, o.2)
            } else {
                let (a, b) = (self.odo[k - 1], self.odo[k]);
                let w = if b.0 > a.0 { (ts - a.0) / (b.0 - a.0) } else { 1.0 };
                (a.1 + w * (b.1 - a.1), a.2 + w * (b.2 - a.2))
            };
            self.links.push(ProfileLink { t_s: ts, dx_m: now[0] - x, dy_m: now[1] - y });
        }
    }

    fn on_wifi(&mut self, t_s: f64, scan: &[(u32, f64)]) {
        self.last_wifi_scan_s = t_s;
        let starting = matches!(self.start, Start::Wifi(_));
        if self.wifi.is_none() || (!self.strategy.uses_wifi() && !starting) {
            return;
        }
        self.profile_links(t_s);
        let Some(loc) = self.wifi.as_mut() else { return };
        let fix = loc.locate(self.map.radio(), t_s, scan, &self.links);
        self.wifi_scan_times.push_back(t_s);
        while self.wifi_scan_times.len() > self.cfg.wifi.profile_max_scans_count + 1 {
            self.wifi_scan_times.pop_front();
        }
        if fix.accepted {
            if let Some(p) = fix.position {
                self.last_wifi_fix = Some((t_s, [p.x_m, p.y_m]));
                self.vote_floor(p.floor);
            }
        }
        if starting {
            self.wifi_before_start(t_s, &fix);
            return;
        }
        self.wifi_fix(t_s, &fix);
    }

    fn vote_floor(&mut self, floor: i32) {
        self.floor_votes.push_back(floor);
        while self.floor_votes.len() > 3 {
            self.floor_votes.pop_front();
        }
        if self.floor_votes.len() == 3 && self.floor_votes.iter().all(|f| *f == floor) {
            self.floor = floor;
        }
    }

    fn wifi_record(&self, fix: &WifiFix, used: bool, reason: &'static str) -> FixRecord {
        let p = fix.position;
        FixRecord {
            t_s: fix.t_s,
            source: fix.method.source(),
            x_m: p.map_or(f64::NAN, |p| p.x_m),
            y_m: p.map_or(f64::NAN, |p| p.y_m),
            sigma_m: p.map_or(f64::NAN, |p| p.sigma_m),
            used,
            reason,
            innovation_m: f64::NAN,
            cost: fix.cost,
        }
    }

    fn wifi_before_start(&mut self, t_s: f64, fix: &WifiFix) {
        let cfg_fc = self.fc.clone();
        let min_sigma = self.cfg.wifi.min_sigma_m;
        let (accepted, p) = (fix.accepted, fix.position);
        let reason = if accepted { "before_start" } else { fix.reason };
        // Strategies that output the filter output the WiFi fixes alone until the start; WiFi strategies
        // output theirs anyway.
        let output = accepted && (self.strategy.outputs_filter() || matches!(self.strategy, Strategy::Wifi(_)));
        self.diag.wifi.count(reason, p.is_some(), output, t_s);
        let rec = self.wifi_record(fix, output, reason);
        self.record(rec);
        if let (true, Some(p)) = (output, p) {
            self.emit(wifi_epoch(t_s, &p));
        }
        let Start::Wifi(ws) = &mut self.start else { return };
        let Some(p) = p.filter(|_| accepted) else { return };
        ws.fix(p.x_m, p.y_m, &cfg_fc);
        let Some(fit) = ws.try_fit(&cfg_fc, min_sigma) else { return };
        let Some((t_last, raw_last)) = ws.last_step() else { return };
        let attempts = ws.attempts;
        self.front.set_heading_offset(fit.offset_rad);
        let heading = raw_last + fit.offset_rad;
        let init = FilterInit {
            t_s: t_last,
            x_m: fit.x_m,
            y_m: fit.y_m,
            heading_rad: heading,
            floor: p.floor,
            position_sigma_m: Some(fit.position_sigma_m.max(min_sigma)),
            heading_sigma_rad: Some(
                fit.offset_sigma_rad.max(crate::units::deg_to_rad(self.cfg.filter.init_heading_sigma_deg)),
            ),
        };
        if let Ok(f) = PositionFilter::new(&init, &self.cfg.filter) {
            self.prev_heading_rad = heading;
            self.filter = Some(f);
            self.start = Start::Done;
            self.start_t_s = t_last;
            self.floor = p.floor;
            self.diag.started_at_s = Some(t_last);
            self.diag.start = "wifi";
            self.diag.heading_fit = Some(fit);
            self.diag.start_attempts = attempts;
            self.fix_used(t_s);
            if self.strategy.outputs_filter() {
                if let Some(f) = &self.filter {
                    let mut e = f.epoch();
                    e.floor = self.floor;
                    self.emit(e);
                }
            }
        }
    }

    fn wifi_fix(&mut self, t_s: f64, fix: &WifiFix) {
        let into_filter = self.strategy.wifi_into_filter() && self.filter.is_some();
        if !fix.accepted || fix.position.is_none() || !into_filter {
            // B and E use the locator's verdict as it is; a rejected fix is rejected everywhere.
            let ok = fix.accepted && fix.position.is_some();
            let (used, reason) = if self.strategy.wifi_into_filter() {
                (false, if ok { "before_start" } else { fix.reason })
            } else {
                (ok, fix.reason)
            };
            self.diag.wifi.count(reason, fix.position.is_some(), used, t_s);
            let rec = self.wifi_record(fix, used, reason);
            self.record(rec);
            if used && matches!(self.strategy, Strategy::Wifi(_)) && t_s >= self.start_t_s {
                if let Some(p) = fix.position {
                    self.emit(wifi_epoch(t_s, &p));
                }
            }
            return;
        }
        let Some(p) = fix.position else { return };
        let Some(f) = self.filter.as_mut() else { return };
        let source = fix.method.source();
        let probe = PositionFix::isotropic(source, t_s, p.x_m, p.y_m, self.fc.wifi_sigma_m);
        let d = f.preview(&probe).innovation_m;
        let gate = widened_gate(self.fc.wifi_gate_m, self.fc.gate_widen_sigma, f.cov_xy_m2(), self.fc.wifi_sigma_m);
        let (outcome, used_fix) = match level2_fusion(d, self.fc.wifi_sigma_m, self.fc.wifi_threshold1_m, gate) {
            Some((sigma, why)) => {
                let fx = PositionFix::isotropic(source, t_s, p.x_m, p.y_m, sigma);
                let mut o = f.update_position(&fx, Gate::None);
                if o.used {
                    o.reason = why;
                }
                (o, fx)
            }
            None => {
                let mut o = f.preview(&probe);
                o.reason = "innovation_above_gate";
                (o, probe)
            }
        };
        let mut rec = outcome.record(&used_fix, fix.cost);
        rec.t_s = t_s;
        let mut outcome = outcome;
        let n = self.fc.reset_after_rejections_count;
        let mut refitted = false;
        if n > 0 {
            self.recent.fix(p.x_m, p.y_m, &self.fc);
        }
        if outcome.used {
            self.gate_rejections = 0;
        } else if outcome.reason == "innovation_above_gate" {
            self.gate_rejections += 1;
            if n > 0 && self.gate_rejections >= n {
                // Fixes that agree with each other (level 1) keep disagreeing with the filter: it diverged
                // (most often its heading). Re-fit position and heading from the recent fixes against the PDR
                // track, as the WiFi start does, and restart the filter there when the fit is good.
                // The fit must explain the rejection: the newest fix lies on the fitted track. A burst of wrong
                // fixes among good ones gives a fit that follows the good ones, and no restart.
                let refit_cfg =
                    FusionConfig { init_min_inlier_ratio: self.fc.refit_min_inlier_ratio, ..self.fc.clone() };
                let fit = self
                    .recent
                    .try_fit(&refit_cfg, self.cfg.wifi.min_sigma_m)
                    .filter(|fit| (fit.x_m - p.x_m).hypot(fit.y_m - p.y_m) <= self.fc.wifi_gate_m);
                if let Some(fit) = fit {
                    if let Some((_, last_heading)) = self.recent.last_step() {
                        let min_heading_sigma = crate::units::deg_to_rad(self.cfg.filter.init_heading_sigma_deg);
                        let init = FilterInit {
                            t_s: f.t_s(),
                            x_m: fit.x_m,
                            y_m: fit.y_m,
                            heading_rad: last_heading + fit.offset_rad,
                            floor: self.floor,
                            position_sigma_m: Some(fit.position_sigma_m.max(self.cfg.wifi.min_sigma_m)),
                            heading_sigma_rad: Some(fit.offset_sigma_rad.max(min_heading_sigma)),
                        };
                        if let Ok(nf) = PositionFilter::new(&init, &self.cfg.filter) {
                            *f = nf;
                            self.gate_rejections = 0;
                            self.diag.resets += 1;
                            // The fix itself failed the gate (kept as not used); the filter now follows the
                            // fit of the recent ones.
                            outcome.reason = "gate_refit_from_wifi";
                            rec.reason = "gate_refit_from_wifi";
                            refitted = true;
                        }
                    }
                }
            }
        }
        self.diag.wifi.count(outcome.reason, true, outcome.used, t_s);
        self.record(rec);
        if outcome.used || refitted {
            self.fix_used(t_s);
            if self.strategy.outputs_filter() {
                if let Some(f) = &self.filter {
                    let mut e = f.epoch();
                    e.floor = self.floor;
                    self.emit(e);
                }
            }
        }
    }
}

/// A WiFi fix output as it is (no filter): its position, floor and covariance, no heading.
fn wifi_epoch(t_s: f64, p: &FixPosition) -> Epoch {
    Epoch { t_s, x_m: p.x_m, y_m: p.y_m, floor: p.floor, heading_rad: f64::NAN, cov_xy_m2: p.cov_xy_m2 }
}
