//! Sensor health: whether each source the engine reads is still delivering (issue 18).
//!
//! Every pushed sample updates its stream's [`StreamHealth`]: the time of its newest sample, the sample rate
//! it has shown so far, and whether it is `missing` (never seen), `healthy` or `stale` (silent for longer
//! than `health.stale_after_s`, or `health.stale_periods_count` of its own sample periods, whichever is
//! longer). A stream that goes stale and later delivers again counts one stop and one resume.
//!
//! The engine uses the state in three ways:
//! - the estimate's [`Mode`](crate::fusion::Mode) and [`condition`](crate::fusion::condition)s: with the
//!   inertial sensors stale the output is WiFi alone (`wifi_only`), and `INERTIAL_STALE` is raised;
//! - the covariance: time in which the inertial sensors were silent is time in which the walker may have
//!   moved unseen, so the position variance grows by `health.gap_position_variance_m2_per_s` for every second
//!   of it (at the next fix while they are still silent, or when they resume);
//! - a gap of `health.long_gap_s` or more in every sensor raises `SENSOR_GAP` and is named in the notes.
//!
//! A streamed WiFi scan that reads one AP twice is cleaned here too: the strongest reading is kept and the
//! others counted ([`dedup_scan`]), so the scan is not lost.

use serde::{Deserialize, Serialize, Serializer};

use super::Engine;
use crate::error::Result;
use crate::filter::PositionFix;
use crate::fusion::condition;
use crate::fusion::plan::WifiUse;
use crate::qc::{widened_gate, Level2};
use crate::trajectory::EpochKind;
use crate::validate::{check_count, check_range};

/// Standard deviations of the predicted innovation a WiFi fix may be off while the inertial sensors are
/// stale: the configured gate assumes dead reckoning holds the position, which it no longer does.
const WIFI_ALONE_GATE_SIGMA: f64 = 3.0;

/// `[health]`: when a sensor stream counts as stopped, and what silence does to the covariance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthConfig {
    /// A stream silent for longer than this counts as stale (and longer than `stale_periods_count` of its own
    /// sample periods; a stream is judged once it has shown its period), s.
    pub stale_after_s: f64,
    /// The same in sample periods of the stream (a slow stream is given more time).
    pub stale_periods_count: usize,
    /// A silence of every sensor (inertial and WiFi) at least this long is a sensor gap (`SENSOR_GAP`), s.
    pub long_gap_s: f64,
    /// Position variance added per axis for each second in which the inertial sensors were silent: the
    /// walker may have moved without a step being seen, m^2/s.
    pub gap_position_variance_m2_per_s: f64,
    /// A site map that knows a smaller share of the APs a log heard gets a warning before positioning
    /// (`crate::sitecheck`).
    pub min_map_ap_overlap_ratio: f64,
}

impl HealthConfig {
    /// Range checks; errors name the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_range("health.stale_after_s", self.stale_after_s, 0.05, 3600.0)?;
        check_count("health.stale_periods_count", self.stale_periods_count, 1, 1000)?;
        check_range("health.long_gap_s", self.long_gap_s, 0.1, 86_400.0)?;
        check_range("health.gap_position_variance_m2_per_s", self.gap_position_variance_m2_per_s, 0.0, 100.0)?;
        check_range("health.min_map_ap_overlap_ratio", self.min_map_ap_overlap_ratio, 0.0, 1.0)?;
        Ok(())
    }
}

/// The state of one source.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StreamState {
    /// No sample yet.
    #[default]
    Missing,
    /// Delivering.
    Healthy,
    /// Silent for longer than it may be.
    Stale,
}

impl StreamState {
    /// Stable name.
    pub fn name(self) -> &'static str {
        match self {
            StreamState::Missing => "missing",
            StreamState::Healthy => "healthy",
            StreamState::Stale => "stale",
        }
    }
}

impl Serialize for StreamState {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// What one stream did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StreamHealth {
    /// The state at the newest processed event.
    pub state: StreamState,
    /// Samples seen.
    pub samples: u64,
    /// Time of the newest sample, seconds.
    pub last_t_s: Option<f64>,
    /// The stream's own sample period so far (running mean of its positive intervals shorter than
    /// `health.long_gap_s`), seconds; 0 before two samples.
    pub period_s: f64,
    /// Times it went stale.
    pub stops: u64,
    /// Times it delivered again after going stale.
    pub resumes: u64,
    /// Since when it is stale (the time of its last sample then), seconds.
    pub stale_since_s: Option<f64>,
    /// The longest interval between two of its samples, seconds.
    pub longest_gap_s: f64,
    #[serde(skip)]
    intervals: u64,
}

impl StreamHealth {
    /// How long this stream may be silent before it counts as stale.
    fn allowance_s(&self, cfg: &HealthConfig) -> f64 {
        cfg.stale_after_s.max(self.period_s * cfg.stale_periods_count as f64)
    }

    /// One sample at `t_s`. Returns the silence it ends when that silence made the stream stale (s).
    fn sample(&mut self, t_s: f64, cfg: &HealthConfig) -> Option<f64> {
        let mut ended = None;
        if let Some(last) = self.last_t_s {
            let dt = t_s - last;
            if dt > self.longest_gap_s {
                self.longest_gap_s = dt;
            }
            if dt > 0.0 && dt < cfg.long_gap_s {
                self.intervals += 1;
                self.period_s += (dt - self.period_s) / self.intervals as f64;
            }
            if self.state == StreamState::Stale || dt > self.allowance_s(cfg) {
                if self.state != StreamState::Stale {
                    // It never showed as stale (nothing else was processed in between): count the stop now.
                    self.stops += 1;
                }
                self.resumes += 1;
                ended = Some(dt);
            }
        }
        self.samples += 1;
        self.last_t_s = Some(self.last_t_s.map_or(t_s, |l| l.max(t_s)));
        self.state = StreamState::Healthy;
        self.stale_since_s = None;
        ended
    }

    /// Re-judges the state at `now_s` (an event of another stream was processed).
    fn age(&mut self, now_s: f64, cfg: &HealthConfig) {
        // Judged once the stream has shown its period (a single sample says nothing of its rate).
        let Some(last) = self.last_t_s.filter(|_| self.intervals > 0) else { return };
        if self.state == StreamState::Healthy && now_s - last > self.allowance_s(cfg) {
            self.state = StreamState::Stale;
            self.stale_since_s = Some(last);
            self.stops += 1;
        }
    }
}

/// A sensor gap: every sensor silent for at least `health.long_gap_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SensorGap {
    /// The last event before it, seconds.
    pub from_s: f64,
    /// Its length, seconds.
    pub length_s: f64,
}

/// The health of every source, in the diagnostics of a run and of each estimate.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SensorHealth {
    /// Accelerometer.
    pub accel: StreamHealth,
    /// Gyroscope.
    pub gyro: StreamHealth,
    /// Magnetometer.
    pub mag: StreamHealth,
    /// WiFi scans.
    pub wifi: StreamHealth,
    /// Gaps in which every sensor was silent for `health.long_gap_s` or more, in time order.
    pub gaps: Vec<SensorGap>,
    /// Time the inertial sensors (accelerometer or gyroscope) spent stale, seconds, up to the newest event.
    pub inertial_stale_s: f64,
    /// Position variance added for that silence, per axis, m^2.
    pub gap_variance_m2: f64,
    /// WiFi readings dropped because their scan read the same AP more strongly (a duplicate BSSID).
    pub duplicate_ap_readings: u64,
    /// Time of the newest event of any kind, seconds.
    #[serde(skip)]
    last_event_s: Option<f64>,
    /// Time up to which the silence of the inertial sensors is in the covariance already, seconds.
    #[serde(skip)]
    noise_until_s: f64,
}

/// Which stream an event belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Source {
    Accel,
    Gyro,
    Mag,
    Wifi,
    Other,
}

impl SensorHealth {
    fn stream(&mut self, s: Source) -> Option<&mut StreamHealth> {
        match s {
            Source::Accel => Some(&mut self.accel),
            Source::Gyro => Some(&mut self.gyro),
            Source::Mag => Some(&mut self.mag),
            Source::Wifi => Some(&mut self.wifi),
            Source::Other => None,
        }
    }

    /// True when an inertial stream that had delivered is stale now.
    pub fn inertial_stale(&self) -> bool {
        self.accel.state == StreamState::Stale || self.gyro.state == StreamState::Stale
    }

    /// One event of `source` at `t_s` (in time order, after the reorder buffer): ages every stream, then
    /// takes the sample; records a sensor gap. Returns the seconds of inertial silence that this event ends
    /// and that the covariance does not hold yet.
    pub(crate) fn on_event(&mut self, source: Source, t_s: f64, cfg: &HealthConfig) -> f64 {
        if let Some(last) = self.last_event_s {
            if t_s - last >= cfg.long_gap_s {
                self.gaps.push(SensorGap { from_s: last, length_s: t_s - last });
            }
        }
        let was_stale = self.inertial_stale();
        let before = self.last_event_s.unwrap_or(t_s);
        for s in [Source::Accel, Source::Gyro, Source::Mag, Source::Wifi] {
            if s != source {
                if let Some(h) = self.stream(s) {
                    h.age(t_s, cfg);
                }
            }
        }
        let ended = self.stream(source).and_then(|h| h.sample(t_s, cfg));
        let is_inertial = matches!(source, Source::Accel | Source::Gyro);
        if was_stale || self.inertial_stale() {
            self.inertial_stale_s += (t_s - before).max(0.0);
        } else if let (true, Some(dt)) = (is_inertial, ended) {
            // A silence seen only now that the stream resumes (nothing came in between).
            self.inertial_stale_s += dt.max(0.0);
        }
        self.last_event_s = Some(self.last_event_s.map_or(t_s, |l| l.max(t_s)));
        if is_inertial {
            if let Some(dt) = ended {
                // The silence this sample ends, less what a fix in the meantime already put in the covariance.
                let from = (t_s - dt).max(self.noise_until_s);
                return self.take_noise(from, t_s);
            }
        }
        0.0
    }

    /// The seconds of inertial silence up to `t_s` that the covariance does not hold yet, while the inertial
    /// sensors are stale (a fix is about to be applied); 0 otherwise.
    pub(crate) fn silence_before_fix(&mut self, t_s: f64) -> f64 {
        if !self.inertial_stale() {
            return 0.0;
        }
        let last = self.accel.stale_since_s.or(self.gyro.stale_since_s).unwrap_or(t_s);
        let from = last.max(self.noise_until_s);
        self.take_noise(from, t_s)
    }

    fn take_noise(&mut self, from_s: f64, to_s: f64) -> f64 {
        let dt = (to_s - from_s).max(0.0);
        self.noise_until_s = self.noise_until_s.max(to_s);
        dt
    }
}

/// Keeps one reading per AP in a scan, the strongest (the first of equal ones), in the order of their first
/// appearance. Only indices below `ap_count` are judged (the unknown-AP marker may repeat). Returns the
/// readings dropped.
pub fn dedup_scan(scan: &mut Vec<(u32, f64)>, ap_count: usize) -> u64 {
    let mut dropped = 0u64;
    let mut i = 0;
    while i < scan.len() {
        let (ap, rss) = scan[i];
        if (ap as usize) >= ap_count {
            i += 1;
            continue;
        }
        match scan[..i].iter().position(|e| e.0 == ap) {
            Some(j) => {
                if rss > scan[j].1 {
                    scan[j].1 = rss;
                }
                scan.remove(i);
                dropped += 1;
            }
            None => i += 1,
        }
    }
    dropped
}

/// The health of a run in plain words: streams that stopped, time without the inertial sensors, sensor gaps,
/// repeated APs in scans.
pub(crate) fn notes(h: &SensorHealth) -> Vec<String> {
    let mut n = Vec::new();
    for (name, s) in [("accelerometer", &h.accel), ("gyroscope", &h.gyro), ("magnetometer", &h.mag), ("WiFi", &h.wifi)]
    {
        if s.stops == 0 {
            continue;
        }
        let mut line = format!("{name}: stopped {} time(s), resumed {} time(s)", s.stops, s.resumes);
        if s.resumes > 0 {
            line += &format!(", longest silence {:.1} s", s.longest_gap_s);
        }
        if let (StreamState::Stale, Some(t)) = (s.state, s.stale_since_s) {
            line += &format!("; no sample since {t:.1} s");
        }
        n.push(line);
    }
    if h.inertial_stale_s > 0.0 {
        n.push(format!(
            "inertial sensors stale for {:.1} s in all: no steps then; WiFi alone where the strategy has it; \
             position variance raised by {:.1} m^2 per axis for the silence",
            h.inertial_stale_s, h.gap_variance_m2
        ));
    }
    for g in &h.gaps {
        n.push(format!("sensor gap: every sensor silent for {:.1} s from {:.1} s", g.length_s, g.from_s));
    }
    if h.duplicate_ap_readings > 0 {
        n.push(format!(
            "WiFi: {} readings of an AP its scan had already dropped (the strongest kept)",
            h.duplicate_ap_readings
        ));
    }
    n
}

impl Engine {
    /// The health conditions that hold now.
    pub(super) fn health_conditions(&self) -> u32 {
        let h = &self.diag.health;
        let mut c = 0;
        if h.inertial_stale() {
            c |= condition::INERTIAL_STALE;
        }
        if h.gaps.last().is_some_and(|g| self.now_s - (g.from_s + g.length_s) <= self.fc.dr_only_after_s) {
            c |= condition::SENSOR_GAP;
        }
        c
    }

    /// Health bookkeeping for one processed event; puts the silence it ends into the estimator.
    pub(super) fn health_event(&mut self, source: Source, t_s: f64) {
        let silent_s = self.diag.health.on_event(source, t_s, &self.cfg.health);
        self.add_gap_noise(silent_s);
        self.diag.conditions_seen |= self.health_conditions();
    }

    /// A WiFi scan while the inertial sensors are stale, for a Kalman estimator that takes fixes: located, and
    /// offered with the locator's own sigma under a gate of three standard deviations of the predicted
    /// innovation (which grows with the silence). False when this is not the case (the usual path takes the
    /// scan).
    pub(super) fn wifi_alone(&mut self, t_s: f64, scan: &[(u32, f64)]) -> bool {
        let takes_fixes = self.plan.wifi == WifiUse::IntoEstimator && self.plan.uses_wifi();
        let kalman = self.estimator.as_ref().is_some_and(|e| e.particle_stats().is_none());
        if !(self.diag.health.inertial_stale() && takes_fixes && kalman) {
            return false;
        }
        let Some(loc) = self.wifi.as_mut() else { return false };
        self.last_wifi_scan_s = t_s;
        self.links.clear();
        let fix = loc.locate(self.map.radio(), t_s, scan, &self.links);
        self.track_floor(&fix);
        let position = fix.accepted.then_some(fix.position).flatten();
        let Some(p) = position else {
            self.record(Self::wifi_record(&fix, false, fix.reason));
            return true;
        };
        self.last_wifi_fix = Some((t_s, [p.x_m, p.y_m]));
        // The fix with its own uncertainty (the locator's, never below `wifi.min_sigma_m`): the thesis's fixed
        // WiFi sigma is a weight against dead reckoning, and there is none now. The gate: three standard
        // deviations of the predicted innovation, at least the configured one.
        let sigma_m = p.sigma_m.max(self.cfg.wifi.min_sigma_m);
        let Some(est) = self.estimator.as_mut() else { return false };
        let gate_m = widened_gate(self.fc.wifi_gate_m, WIFI_ALONE_GATE_SIGMA, est.cov_xy_m2(), sigma_m);
        let rule = Level2::Gated { max_innovation_m: gate_m, max_nis: f64::INFINITY, adaptive: false };
        let offered = PositionFix::isotropic(fix.method.source(), t_s, p.x_m, p.y_m, sigma_m);
        let (outcome, applied) = est.offer_fix(&rule, &offered);
        self.record(outcome.record(&applied, fix.cost));
        if outcome.used {
            self.fix_used(t_s, EpochKind::Wifi);
        }
        true
    }

    /// Before a fix at `t_s` is offered while the inertial sensors are stale: the silence up to it goes into
    /// the covariance first, so the fix is weighed against an honest uncertainty.
    pub(super) fn health_before_fix(&mut self, t_s: f64) {
        let silent_s = self.diag.health.silence_before_fix(t_s);
        self.add_gap_noise(silent_s);
    }

    fn add_gap_noise(&mut self, silent_s: f64) {
        let v = silent_s * self.cfg.health.gap_position_variance_m2_per_s;
        if v > 0.0 {
            if let Some(est) = self.estimator.as_mut() {
                est.add_position_variance(v);
                self.diag.health.gap_variance_m2 += v;
            }
        }
    }

    /// Cleans a streamed scan of repeated APs (see [`dedup_scan`]), counting what it dropped.
    pub(super) fn clean_scan(&mut self, scan: &mut Vec<(u32, f64)>) {
        let ap_count = self.map.radio().ap_count();
        self.diag.health.duplicate_ap_readings += dedup_scan(scan, ap_count);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> HealthConfig {
        crate::config::Config::default().health
    }

    #[test]
    fn a_stream_goes_stale_and_resumes() {
        let c = cfg();
        let mut h = SensorHealth::default();
        for i in 0..100 {
            let t = i as f64 * 0.02;
            h.on_event(Source::Accel, t, &c);
            h.on_event(Source::Gyro, t, &c);
        }
        assert_eq!(h.accel.state, StreamState::Healthy);
        assert!((h.accel.period_s - 0.02).abs() < 1e-9, "{}", h.accel.period_s);
        assert_eq!(h.mag.state, StreamState::Missing);
        // WiFi goes on for 10 s; the inertial streams are silent.
        for k in 1..=5 {
            h.on_event(Source::Wifi, 2.0 + 2.0 * k as f64, &c);
        }
        assert!(h.inertial_stale());
        assert_eq!((h.accel.state, h.accel.stops, h.accel.stale_since_s), (StreamState::Stale, 1, Some(1.98)));
        assert_eq!(h.wifi.state, StreamState::Healthy);
        // A fix at 12 s: the silence since 1.98 s, once.
        assert!((h.silence_before_fix(12.0) - 10.02).abs() < 1e-9);
        assert_eq!(h.silence_before_fix(12.0), 0.0);
        // The accelerometer resumes at 13 s: only the second after the fix is new.
        let dt = h.on_event(Source::Accel, 13.0, &c);
        assert!((dt - 1.0).abs() < 1e-9, "{dt}");
        assert_eq!((h.accel.state, h.accel.resumes), (StreamState::Healthy, 1));
        assert!(h.inertial_stale_s > 10.0 && h.inertial_stale_s < 11.1, "{}", h.inertial_stale_s);
        assert!(h.gaps.is_empty());
    }

    #[test]
    fn a_silence_of_everything_is_a_gap_and_all_of_it_is_noise() {
        let c = cfg();
        let mut h = SensorHealth::default();
        for i in 0..50 {
            h.on_event(Source::Accel, i as f64 * 0.02, &c);
        }
        // Nothing for an hour: the first sample after it ends a silence of an hour.
        let dt = h.on_event(Source::Accel, 0.98 + 3600.0, &c);
        assert!((dt - 3600.0).abs() < 1e-6, "{dt}");
        assert_eq!(h.gaps.len(), 1);
        assert!((h.gaps[0].length_s - 3600.0).abs() < 1e-6);
        assert_eq!((h.accel.stops, h.accel.resumes), (1, 1));
        assert!((h.accel.longest_gap_s - 3600.0).abs() < 1e-6);
        // A normal interval after that is no silence.
        assert_eq!(h.on_event(Source::Accel, 0.98 + 3600.02, &c), 0.0);
    }

    #[test]
    fn a_slow_stream_gets_its_own_allowance() {
        let c = cfg();
        let mut h = SensorHealth::default();
        // WiFi every 4 s: never stale between its scans (its allowance is stale_periods_count periods).
        for i in 0..5 {
            h.on_event(Source::Wifi, 4.0 * i as f64, &c);
            for k in 1..200 {
                h.on_event(Source::Accel, 4.0 * i as f64 + 0.02 * k as f64, &c);
            }
        }
        assert_eq!((h.wifi.state, h.wifi.stops), (StreamState::Healthy, 0));
        assert!((h.wifi.period_s - 4.0).abs() < 1e-9);
        let allowance = c.stale_after_s.max(4.0 * c.stale_periods_count as f64);
        h.on_event(Source::Accel, 16.0 + 0.9 * allowance, &c);
        assert_eq!(h.wifi.state, StreamState::Healthy);
        h.on_event(Source::Accel, 16.0 + allowance + 0.1, &c);
        assert_eq!(h.wifi.state, StreamState::Stale);
        // A stream seen once is not judged: it has no rate yet.
        h.on_event(Source::Mag, 30.0, &c);
        h.on_event(Source::Accel, 100.0, &c);
        assert_eq!(h.mag.state, StreamState::Healthy);
    }

    #[test]
    fn a_duplicate_bssid_keeps_the_strongest_reading() {
        let mut scan = vec![(3, -70.0), (5, -60.0), (3, -55.0), (u32::MAX, -40.0), (u32::MAX, -41.0), (3, -80.0)];
        assert_eq!(dedup_scan(&mut scan, 10), 2);
        assert_eq!(scan, vec![(3, -55.0), (5, -60.0), (u32::MAX, -40.0), (u32::MAX, -41.0)]);
        let mut clean = vec![(1, -50.0), (2, -60.0)];
        assert_eq!(dedup_scan(&mut clean, 10), 0);
        assert_eq!(clean.len(), 2);
    }

    // --- the engine on the seeded synthetic building ------------------------------------------------------

    use crate::fusion::synthetic::{corridor_loop, SyntheticWalk, WalkSpec};
    use crate::fusion::tests::{case, model_for, Case};
    use crate::fusion::{push_event, run_with_output, truth_start_pose, Engine, Init, Mode, RecordingEvents, Strategy};
    use crate::pdr::StepModel;
    use crate::recording::{Recording, Vec3Series};

    fn walk() -> (Case, SyntheticWalk, StepModel) {
        let c = case(18);
        let spec = WalkSpec { seed: 18, ..WalkSpec::default() };
        let w = c.building.walk(&corridor_loop(), &spec);
        let model = model_for(&w, &c.cfg, spec.step_length_m, 0.05);
        (c, w, model)
    }

    fn keep(s: &Vec3Series, f: impl Fn(f64) -> bool) -> Vec3Series {
        let mut out = Vec3Series::default();
        for (t, v) in s.t_s.iter().zip(&s.xyz) {
            if f(*t) {
                out.push(*t, *v);
            }
        }
        out
    }

    /// The inertial and magnetic streams stop at `t_stop_s`; WiFi goes on.
    fn sensors_stop(rec: &Recording, t_stop_s: f64) -> Recording {
        let mut r = rec.clone();
        r.accel_mps2 = keep(&rec.accel_mps2, |t| t < t_stop_s);
        r.gyro_rps = keep(&rec.gyro_rps, |t| t < t_stop_s);
        r.mag_ut = keep(&rec.mag_ut, |t| t < t_stop_s);
        r
    }

    /// Every stream, WiFi and truth included, one hour later from `t_gap_s` on.
    fn hour_gap(rec: &Recording, t_gap_s: f64) -> Recording {
        let mut r = rec.clone();
        for s in [&mut r.accel_mps2, &mut r.gyro_rps, &mut r.mag_ut] {
            for t in s.t_s.iter_mut().filter(|t| **t >= t_gap_s) {
                *t += 3600.0;
            }
        }
        for sc in r.wifi.iter_mut().filter(|s| s.t_s >= t_gap_s) {
            sc.t_s += 3600.0;
        }
        for p in r.truth.iter_mut().filter(|p| p.t_s >= t_gap_s) {
            p.t_s += 3600.0;
        }
        r
    }

    fn trace(cov: [[f64; 2]; 2]) -> f64 {
        cov[0][0] + cov[1][1]
    }

    #[test]
    fn when_the_inertial_sensors_stop_the_output_goes_on_with_wifi_and_says_so() {
        let (c, w, model) = walk();
        let end_s = *w.recording.accel_mps2.t_s.last().unwrap();
        let t_stop = 0.5 * end_s;
        let rec = sensors_stop(&w.recording, t_stop);
        let last_scan_s = rec.wifi.last().unwrap().t_s;
        let out = run_with_output(&c.map, &rec, Strategy::Structure2, &c.cfg, &Init::Truth, Some(&model)).unwrap();
        let (traj, d) = (&out.trajectory, &out.diagnostics);
        let after: Vec<_> = traj.epochs.iter().filter(|e| e.t_s > t_stop + 1.0).collect();
        assert!(after.len() >= 5, "{} epochs after the stop", after.len());
        assert!(after.last().unwrap().t_s >= last_scan_s - 6.0, "output stops at {}", after.last().unwrap().t_s);
        // The covariance is honest: once the stop is seen, it stays above what the last DR epoch held (the fixes
        // pull it down, the silence pushes it up).
        let before = traj.epochs.iter().rev().find(|e| e.t_s < t_stop).unwrap();
        let seen_s = t_stop + c.cfg.health.stale_after_s + 2.0;
        let wifi_alone: Vec<_> = after.iter().filter(|e| e.t_s > seen_s).collect();
        assert!(wifi_alone.len() >= 3);
        assert!(wifi_alone.iter().all(|e| trace(e.cov_xy_m2) > trace(before.cov_xy_m2)), "{before:?}");
        // ... and the WiFi epochs follow the walker.
        let mut err = Vec::new();
        for e in &after {
            let [x, y] = w.position_at(e.t_s);
            err.push((e.x_m - x).hypot(e.y_m - y));
        }
        let mean = err.iter().sum::<f64>() / err.len() as f64;
        // Against WiFi positioning alone over the same time (the fixes as they are, no filter).
        let wifi =
            run_with_output(&c.map, &rec, Strategy::Wifi(crate::wifi::WifiMethod::Knn), &c.cfg, &Init::Truth, None)
                .unwrap();
        let werr: Vec<f64> = wifi
            .trajectory
            .epochs
            .iter()
            .filter(|e| e.t_s > t_stop + 1.0)
            .map(|e| {
                let [x, y] = w.position_at(e.t_s);
                (e.x_m - x).hypot(e.y_m - y)
            })
            .collect();
        let wmean = werr.iter().sum::<f64>() / werr.len() as f64;
        // (3.4 m against 3.4 m here; with the thesis's fixed 10 m sigma and gate it was 9.1 m: the filter lagged.)
        assert!(mean < 1.25 * wmean + 0.5, "WiFi-alone mean error {mean:.2} m, single-scan WiFi {wmean:.2} m");
        assert_eq!(d.health.accel.state, StreamState::Stale);
        assert_eq!(d.health.accel.stops, 1);
        assert_eq!(d.health.wifi.state, StreamState::Healthy);
        assert!(d.health.gap_variance_m2 > 0.0);
        assert!(d.conditions_seen & condition::INERTIAL_STALE != 0);
        assert!(traj.notes.iter().any(|n| n.starts_with("accelerometer: stopped")), "{:?}", traj.notes);
        assert!(traj.notes.iter().any(|n| n.starts_with("inertial sensors stale")), "{:?}", traj.notes);

        // Streaming: the estimate says WiFi alone, not tracking.
        let pose = truth_start_pose(&rec, &c.cfg, Some(&model)).unwrap().pose;
        let mut eng =
            Engine::new(c.map.clone(), Strategy::Structure2, &c.cfg, Some(pose), Some(model.clone())).unwrap();
        let ap_of = c.map.index_names(&rec.bssids);
        let mut scan = Vec::new();
        let mut modes = Vec::new();
        for (t, ev) in RecordingEvents::new(&rec) {
            push_event(&mut eng, t, &ev, &ap_of, &mut scan);
            if let Some(e) = eng.estimate() {
                modes.push((t, e.mode, e.conditions));
            }
        }
        let (t_mid, m_mid, _) = *modes.iter().find(|m| m.0 > 0.3 * end_s).unwrap();
        assert_eq!(m_mid, Mode::Tracking, "at {t_mid}");
        let (_, m_end, c_end) = *modes.last().unwrap();
        assert_eq!(m_end, Mode::WifiOnly);
        assert!(c_end & condition::INERTIAL_STALE != 0);
        // dr has nothing to go on with: it holds.
        let pose = truth_start_pose(&rec, &c.cfg, Some(&model)).unwrap().pose;
        let mut dr = Engine::new(c.map.clone(), Strategy::Dr, &c.cfg, Some(pose), Some(model)).unwrap();
        for (t, ev) in RecordingEvents::new(&rec) {
            push_event(&mut dr, t, &ev, &ap_of, &mut scan);
        }
        assert_eq!(dr.estimate().unwrap().mode, Mode::Holding);
    }

    #[test]
    fn an_hour_without_sensors_is_in_the_covariance_and_raises_a_condition() {
        let (c, w, model) = walk();
        let t_gap = 20.0;
        let rec = hour_gap(&w.recording, t_gap);
        for s in [Strategy::Dr, Strategy::Structure2] {
            let clean = run_with_output(&c.map, &w.recording, s, &c.cfg, &Init::Truth, Some(&model)).unwrap();
            let out = run_with_output(&c.map, &rec, s, &c.cfg, &Init::Truth, Some(&model)).unwrap();
            let first_after = out.trajectory.epochs.iter().find(|e| e.t_s >= t_gap + 3600.0).unwrap();
            let clean_after = clean.trajectory.epochs.iter().find(|e| e.t_s >= t_gap).unwrap();
            // An hour at the configured variance per second: thousands of m^2 per axis, not the 1 m^2 of a step
            // (a WiFi fix right after the gap pulls it down to about the fix's own 100 m^2).
            let d = &out.diagnostics;
            let want = 3600.0 * c.cfg.health.gap_position_variance_m2_per_s;
            assert!(d.health.gap_variance_m2 > 0.99 * want, "{}: {}", s.name(), d.health.gap_variance_m2);
            assert!(trace(first_after.cov_xy_m2) > 100.0, "{}: {first_after:?}", s.name());
            if s == Strategy::Dr {
                assert!(trace(first_after.cov_xy_m2) > want, "{}: {first_after:?}", s.name());
            }
            assert!(trace(clean_after.cov_xy_m2) < 50.0, "{}: {clean_after:?}", s.name());
            assert_eq!(d.health.gaps.len(), 1, "{}", s.name());
            assert!((d.health.gaps[0].length_s - 3600.0).abs() < 1.0);
            assert!(d.conditions_seen & condition::SENSOR_GAP != 0, "{}", s.name());
            assert!(out.trajectory.notes.iter().any(|n| n.starts_with("sensor gap")), "{:?}", out.trajectory.notes);
            // The output goes on after the gap.
            let end = out.trajectory.epochs.last().unwrap().t_s;
            let clean_end = clean.trajectory.epochs.last().unwrap().t_s;
            assert!(end > clean_end + 3600.0 - 3.0, "{}: ends at {end}", s.name());
        }
        // The clean walk has no gap and no stop.
        let clean = run_with_output(&c.map, &w.recording, Strategy::Dr, &c.cfg, &Init::Truth, Some(&model)).unwrap();
        let h = &clean.diagnostics.health;
        assert!(h.gaps.is_empty() && h.accel.stops == 0 && h.gyro.stops == 0 && h.gap_variance_m2 == 0.0);
    }

    #[test]
    fn a_short_log_aligns_in_the_replay_as_in_the_streaming_engine() {
        let (c, w, model) = walk();
        // Where the streaming engine aligns on the whole walk, and a log that ends just after it.
        let pose = truth_start_pose(&w.recording, &c.cfg, Some(&model)).unwrap().pose;
        let mut eng = Engine::new(c.map.clone(), Strategy::Dr, &c.cfg, Some(pose), Some(model.clone())).unwrap();
        let ap_of = c.map.index_names(&w.recording.bssids);
        let mut scan = Vec::new();
        for (t, ev) in RecordingEvents::new(&w.recording) {
            push_event(&mut eng, t, &ev, &ap_of, &mut scan);
        }
        eng.flush();
        let aligned_s = eng.diagnostics().aligned_at_s.unwrap();
        let cut = aligned_s + 0.3; // well inside the 1 s reorder window
        assert!(cut - aligned_s < c.cfg.fusion.reorder_window_s);
        let mut short = w.recording.clone();
        short.accel_mps2 = keep(&w.recording.accel_mps2, |t| t <= cut);
        short.gyro_rps = keep(&w.recording.gyro_rps, |t| t <= cut);
        short.mag_ut = keep(&w.recording.mag_ut, |t| t <= cut);
        short.wifi.retain(|s| s.t_s <= cut);
        short.truth.retain(|p| p.t_s <= cut);
        // The start pose of the whole walk (the short one may keep no truth point).
        let out = run_with_output(&c.map, &short, Strategy::Dr, &c.cfg, &Init::Pose(pose), Some(&model))
            .unwrap_or_else(|e| panic!("the short log fails: {e}"));
        assert_eq!(out.diagnostics.aligned_at_s, Some(aligned_s));
        if pose.t_s <= cut {
            assert!(!out.trajectory.epochs.is_empty());
        }
    }

    #[test]
    fn a_scan_with_a_repeated_ap_is_kept_and_counted() {
        let (c, w, model) = walk();
        let pose = truth_start_pose(&w.recording, &c.cfg, Some(&model)).unwrap().pose;
        let ap_of = c.map.index_names(&w.recording.bssids);
        let run = |dup: bool| {
            let mut eng =
                Engine::new(c.map.clone(), Strategy::Structure2, &c.cfg, Some(pose), Some(model.clone())).unwrap();
            let mut scan = Vec::new();
            for (t, ev) in RecordingEvents::new(&w.recording) {
                match ev {
                    crate::fusion::ReplayEvent::Wifi(s) if dup => {
                        scan.clear();
                        scan.extend(s.obs.iter().map(|o| (ap_of[o.ap as usize], o.rss_dbm)));
                        // The first AP again, weaker: the phone listed it twice.
                        let first = scan[0];
                        scan.push((first.0, first.1 - 7.0));
                        eng.push_wifi(t, &scan);
                    }
                    _ => push_event(&mut eng, t, &ev, &ap_of, &mut scan),
                }
            }
            eng.finish()
        };
        let (clean, _, dc) = run(false);
        let (dup, _, dd) = run(true);
        assert_eq!(dd.health.duplicate_ap_readings, w.recording.wifi.len() as u64);
        assert_eq!(dc.health.duplicate_ap_readings, 0);
        assert!(dd.wifi.used > 0);
        assert_eq!(dd.wifi.by_reason.get(&crate::qc::Reason::DuplicateAp), None);
        assert_eq!(clean.epochs, dup.epochs);
    }

    #[test]
    fn without_wifi_a_start_from_nothing_is_a_clear_error() {
        let (c, w, model) = walk();
        let mut rec = w.recording.clone();
        rec.wifi.clear();
        let e = run_with_output(&c.map, &rec, Strategy::Structure2, &c.cfg, &Init::Nothing, Some(&model)).unwrap_err();
        assert!(matches!(e, crate::Error::InsufficientData { .. }), "{e}");
        assert!(e.to_string().contains("no WiFi scan"), "{e}");
        let e = run_with_output(&c.map, &rec, Strategy::Wifi(crate::wifi::WifiMethod::Knn), &c.cfg, &Init::Truth, None)
            .unwrap_err();
        assert!(e.to_string().contains("outputs WiFi fixes"), "{e}");
        // With a known start the dead reckoning needs no WiFi.
        run_with_output(&c.map, &rec, Strategy::Structure2, &c.cfg, &Init::Truth, Some(&model)).unwrap();
    }

    #[test]
    fn the_section_checks_its_ranges() {
        let mut c = cfg();
        c.validate().unwrap();
        c.stale_after_s = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("health.stale_after_s"));
    }
}
