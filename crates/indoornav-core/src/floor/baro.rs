//! Floor changes from the barometer: relative altitude, level stretches, and the fast altitude steps between
//! them (`docs/algorithms/barometer.md`).
//!
//! The pressure of one walk gives an altitude relative to the walk's first sample (absolute pressure moves by
//! many hPa from day to day, so only differences inside a walk mean anything). The altitude is smoothed by a
//! short moving median, and each smoothed sample is classed *moving* or *level* by the vertical speed over a
//! short window. A floor change is a run of moving samples between two level stretches whose levels (medians)
//! differ by at least a share of the floor height, fast enough: weather and air conditioning drift the
//! altitude by about 1 m in 10-20 min, two orders of magnitude slower than stairs or a lift.
//!
//! [`BaroFloorDetector`] is the streaming form (one sample at a time, changes confirmed
//! [`BaroConfig::level_min_s`] after the altitude is level again); [`detect_floor_changes`] runs the same
//! detector over whole series.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::recording::TruthPoint;
use crate::stats::median_in_place;
use crate::validate::check_range;

/// Hypsometric constants of the standard atmosphere: h = 44330.8 m * (1 - (p / p0)^0.190263).
const HYPSO_SCALE_M: f64 = 44_330.8;
const HYPSO_EXPONENT: f64 = 0.190_263;

/// Pressures outside this range are not from a phone barometer on Earth (Android's sensor range is 300-1100
/// hPa); such a sample is refused rather than turned into an altitude kilometres off.
const MIN_PRESSURE_HPA: f64 = 300.0;
const MAX_PRESSURE_HPA: f64 = 1100.0;

/// A change starts where the altitude has left the old level by this share of the step and ends where it is
/// this share short of the new one: the edges are then measured on the step itself, not on the noise.
const EDGE_FRACTION: f64 = 0.1;

/// The detector never keeps more history than this, whatever happens (a bound on memory, not a threshold).
const MAX_HISTORY_S: f64 = 900.0;

/// `[floor.baro]`: thresholds of the barometric floor-change detector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaroConfig {
    /// Floor-to-floor height of the building, m. 4.0 is the middle of the usual range of public and
    /// commercial buildings (3.5-4.5 m; homes 2.7-3.2 m, halls and museums up to 6 m); a height learned from
    /// survey walks ([`learn_storey_height_m`]) should replace it.
    pub storey_height_m: f64,
    /// Window of the moving median on the altitude, s. The phone barometer has about 0.1 m of noise per
    /// sample at 10 Hz; 1 s of median takes it to a few centimetres and adds 0.5 s of lag.
    pub smoothing_s: f64,
    /// Window over which the vertical speed (least-squares slope of the smoothed altitude) is measured, s.
    pub rate_window_s: f64,
    /// Faster than this the altitude is *moving*, m/s. Stairs climb 0.15-0.4 m/s, lifts 0.5-2.5 m/s,
    /// escalators about 0.25 m/s; weather and air conditioning drift about 0.002 m/s.
    pub level_max_rate_mps: f64,
    /// How long the altitude must stay level before a stretch counts as a level (and a pending change is
    /// confirmed), s. Shorter pauses (a stair landing) belong to the change.
    pub level_min_s: f64,
    /// The level before a change is the median of at most this much of the level stretch's end, s.
    pub level_median_s: f64,
    /// A change is a floor change when the levels on either side differ by at least this share of
    /// `storey_height_m`.
    pub min_change_floor_ratio: f64,
    /// Longest time one floor of altitude may take, s (a change of n floors may take n times this). Slower
    /// altitude changes are drift, not floor changes.
    pub change_max_per_floor_s: f64,
    /// A change with at least this many PDR steps per second during it is `Stairs`, else `Lift`, Hz. People
    /// on stairs make 1-2 steps/s; in a lift only a step or two at the doors.
    pub stairs_min_step_rate_hz: f64,
}

impl Default for BaroConfig {
    /// The compiled-in defaults (`[floor.baro]` of `configs/default.toml`).
    fn default() -> Self {
        crate::config::Config::default().floor.baro
    }
}

impl BaroConfig {
    /// Checks every value; the error names the dotted key (`floor.baro.smoothing_s`).
    pub fn validate(&self) -> Result<()> {
        check_range("floor.baro.storey_height_m", self.storey_height_m, 1.5, 15.0)?;
        check_range("floor.baro.smoothing_s", self.smoothing_s, 0.05, 10.0)?;
        check_range("floor.baro.rate_window_s", self.rate_window_s, 0.3, 30.0)?;
        check_range("floor.baro.level_max_rate_mps", self.level_max_rate_mps, 0.005, 1.0)?;
        check_range("floor.baro.level_min_s", self.level_min_s, 0.2, 60.0)?;
        check_range("floor.baro.level_median_s", self.level_median_s, 0.2, 120.0)?;
        check_range("floor.baro.min_change_floor_ratio", self.min_change_floor_ratio, 0.1, 1.0)?;
        check_range("floor.baro.change_max_per_floor_s", self.change_max_per_floor_s, 2.0, 600.0)?;
        check_range("floor.baro.stairs_min_step_rate_hz", self.stairs_min_step_rate_hz, 0.01, 5.0)?;
        Ok(())
    }
}

/// How the walker changed floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FloorChangeKind {
    /// Walking: PDR steps at a walking rate during the change.
    Stairs,
    /// (Almost) no steps during the change: a lift, or standing on an escalator (the barometer and the step
    /// count cannot tell those apart).
    Lift,
}

/// One confirmed floor change.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FloorChange {
    /// When the altitude had left the old level (by a tenth of the step), seconds from the recording start.
    pub start_t_s: f64,
    /// When the altitude had reached the new level (to a tenth of the step), seconds.
    pub end_t_s: f64,
    /// New level minus old level (medians of the level stretches on either side), m; negative = down.
    pub altitude_change_m: f64,
    /// Floors changed, signed (negative = down): the step in floor heights, rounded, at least 1 in size.
    pub floors_changed: i32,
    /// Stairs or lift, from the step rate during the change.
    pub kind: FloorChangeKind,
    /// PDR steps between `start_t_s` and `end_t_s`.
    pub steps_count: usize,
    /// When the streaming detector confirmed it (the new level had lasted `level_min_s`), seconds: what a
    /// real-time user waits for.
    pub confirmed_t_s: f64,
}

/// The barometer of a recording: its pressure series and the steps the engine's front end detects in it
/// ([`crate::fusion::replay_steps`], default step model) through [`detect_floor_changes`] with
/// `cfg.floor.baro`. Errors: no pressure samples, a recording without accelerometer or gyroscope, a bad
/// sample.
pub fn recording_floor_changes(rec: &crate::recording::Recording, cfg: &crate::config::Config) -> Result<BaroTrack> {
    let steps = crate::fusion::replay_steps(rec, cfg, None)?;
    let step_t_s: Vec<f64> = steps.iter().map(|s| s.event.t_s).collect();
    detect_floor_changes(&rec.pressure_hpa.t_s, &rec.pressure_hpa.value, &step_t_s, &cfg.floor.baro)
}

/// What [`detect_floor_changes`] gives: the smoothed relative altitude at every pressure sample and the
/// floor changes.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BaroTrack {
    /// Pressure sample times, seconds from the recording start.
    pub t_s: Vec<f64>,
    /// Smoothed altitude relative to the first pressure sample, m (causal: lags by half
    /// `smoothing_s`).
    pub altitude_m: Vec<f64>,
    /// The floor changes in time order.
    pub changes: Vec<FloorChange>,
}

/// One survey walk for [`learn_storey_height_m`]: its barometric track and its truth points (with floors).
#[derive(Clone, Copy, Debug)]
pub struct SurveyWalk<'a> {
    /// The walk's track from [`detect_floor_changes`].
    pub track: &'a BaroTrack,
    /// The walk's truth points, in time order.
    pub truth: &'a [TruthPoint],
}

/// Relative altitude of `pressure_hpa` above the reference pressure `p0_hpa`, m (hypsometric relation of
/// the standard atmosphere; its temperature error is a few per cent of the difference, well below a floor).
pub fn altitude_from_pressure_m(pressure_hpa: f64, p0_hpa: f64) -> f64 {
    HYPSO_SCALE_M * (1.0 - (pressure_hpa / p0_hpa).powf(HYPSO_EXPONENT))
}

/// One smoothed altitude sample with its class.
#[derive(Clone, Copy, Debug)]
struct Smoothed {
    t_s: f64,
    alt_m: f64,
    moving: bool,
}

/// The level a change is measured from.
#[derive(Clone, Copy, Debug)]
struct Anchor {
    alt_m: f64,
    /// When the level stretch ended (its last level sample), s.
    end_t_s: f64,
    /// True while the stretch is still going on (its median is refreshed when it ends).
    open: bool,
}

/// Streaming barometric floor-change detector. Push pressure samples (and PDR step times) in time order;
/// take the changes as they are confirmed. Latency: a change is confirmed `level_min_s` after the
/// smoothed altitude is level again, which with the speed window and the median is about
/// `level_min_s + rate_window_s / 2 + smoothing_s / 2` (5 s with the defaults) after the
/// walker arrives.
#[derive(Clone, Debug)]
pub struct BaroFloorDetector {
    cfg: BaroConfig,
    p0_hpa: Option<f64>,
    last_t_s: Option<f64>,
    /// Raw altitudes inside the median window.
    raw: VecDeque<(f64, f64)>,
    /// Smoothed samples: the recent past, and back to the anchor while a change may be pending.
    hist: VecDeque<Smoothed>,
    anchor: Option<Anchor>,
    /// First sample of the current level stretch.
    level_start_t_s: f64,
    /// A moving run has started and is not yet resolved.
    pending: bool,
    prev_moving: bool,
    steps_t_s: VecDeque<f64>,
    last_step_t_s: Option<f64>,
    ready: Vec<FloorChange>,
    rejected_count: usize,
}

impl BaroFloorDetector {
    /// A detector with a checked configuration.
    pub fn new(cfg: BaroConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(BaroFloorDetector {
            cfg,
            p0_hpa: None,
            last_t_s: None,
            raw: VecDeque::new(),
            hist: VecDeque::new(),
            anchor: None,
            level_start_t_s: 0.0,
            pending: false,
            prev_moving: false,
            steps_t_s: VecDeque::new(),
            last_step_t_s: None,
            ready: Vec::new(),
            rejected_count: 0,
        })
    }

    /// One pressure sample. A non-finite time or pressure, a pressure outside 300-1100 hPa or a time not
    /// after the previous sample is refused with [`Error::InvalidInput`], counted
    /// ([`rejected_count`](Self::rejected_count)) and leaves the detector as it was, so a real-time caller
    /// may log it and go on.
    pub fn push_pressure(&mut self, t_s: f64, pressure_hpa: f64) -> Result<()> {
        if let Err(e) = self.check_sample(t_s, pressure_hpa) {
            self.rejected_count += 1;
            return Err(e);
        }
        self.last_t_s = Some(t_s);
        let p0 = *self.p0_hpa.get_or_insert(pressure_hpa);
        self.raw.push_back((t_s, altitude_from_pressure_m(pressure_hpa, p0)));
        while self.raw.front().is_some_and(|&(t, _)| t <= t_s - self.cfg.smoothing_s) {
            self.raw.pop_front();
        }
        let mut window: Vec<f64> = self.raw.iter().map(|&(_, h)| h).collect();
        let alt_m = median_in_place(&mut window).unwrap_or(0.0);
        let moving = self.vertical_speed_mps(t_s, alt_m).abs() > self.cfg.level_max_rate_mps;
        self.hist.push_back(Smoothed { t_s, alt_m, moving });
        self.advance(t_s, alt_m, moving);
        self.prune(t_s);
        Ok(())
    }

    /// One PDR step time, seconds. Steps must come in time order (equal times are allowed); others are
    /// refused with [`Error::InvalidInput`]. A step counts for a change if it arrives before the change is
    /// confirmed.
    pub fn push_step(&mut self, t_s: f64) -> Result<()> {
        if !t_s.is_finite() {
            return Err(Error::invalid("steps", format!("step time {t_s} is not finite")));
        }
        if let Some(last) = self.last_step_t_s {
            if t_s < last {
                return Err(Error::invalid("steps", format!("step at {t_s} s comes after one at {last} s")));
            }
        }
        self.last_step_t_s = Some(t_s);
        self.steps_t_s.push_back(t_s);
        Ok(())
    }

    /// The end of the data: a change whose new level has begun but is shorter than `level_min_s` is
    /// confirmed on what there is (a walk may end on arrival). A walk ending while the altitude still moves
    /// gives no change.
    pub fn finish(&mut self) {
        if self.pending && !self.prev_moving {
            if let Some(t) = self.last_t_s {
                self.resolve(self.level_start_t_s, t);
            }
        }
        self.pending = false;
    }

    /// The changes confirmed since the last call, in time order.
    pub fn take_changes(&mut self) -> Vec<FloorChange> {
        std::mem::take(&mut self.ready)
    }

    /// The current smoothed altitude relative to the first pressure sample, m; `None` before any sample.
    pub fn altitude_m(&self) -> Option<f64> {
        self.hist.back().map(|s| s.alt_m)
    }

    /// While the altitude is moving away from the last level (a change may be under way, not yet
    /// confirmed): the smoothed altitude now minus that level's, m. `None` while level.
    pub fn pending_change_m(&self) -> Option<f64> {
        let a = self.anchor?;
        if !self.pending || a.open {
            return None;
        }
        Some(self.altitude_m()? - a.alt_m)
    }

    /// Pressure samples refused so far.
    pub fn rejected_count(&self) -> usize {
        self.rejected_count
    }

    /// The configuration in use.
    pub fn config(&self) -> &BaroConfig {
        &self.cfg
    }

    fn check_sample(&self, t_s: f64, pressure_hpa: f64) -> Result<()> {
        if !t_s.is_finite() {
            return Err(Error::invalid("pressure", format!("sample time {t_s} is not finite")));
        }
        if !pressure_hpa.is_finite() || !(MIN_PRESSURE_HPA..=MAX_PRESSURE_HPA).contains(&pressure_hpa) {
            return Err(Error::invalid(
                "pressure",
                format!("sample at {t_s} s: {pressure_hpa} hPa is not a pressure in [{MIN_PRESSURE_HPA}, {MAX_PRESSURE_HPA}] hPa"),
            ));
        }
        if let Some(last) = self.last_t_s {
            if t_s <= last {
                return Err(Error::invalid("pressure", format!("sample at {t_s} s does not come after {last} s")));
            }
        }
        Ok(())
    }

    /// Least-squares slope of the smoothed altitude over the speed window ending with the new sample, m/s;
    /// zero until the window is half full (the first samples count as level).
    fn vertical_speed_mps(&self, t_s: f64, alt_m: f64) -> f64 {
        let from = t_s - self.cfg.rate_window_s;
        let pts = self.hist.iter().rev().take_while(|s| s.t_s >= from).map(|s| (s.t_s, s.alt_m));
        let pts: Vec<(f64, f64)> = std::iter::once((t_s, alt_m)).chain(pts).collect();
        let span = t_s - pts.last().map_or(t_s, |p| p.0);
        if pts.len() < 3 || span < 0.5 * self.cfg.rate_window_s {
            return 0.0;
        }
        let n = pts.len() as f64;
        let (mt, mh) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + (p.0 - t_s), b + p.1));
        let (mt, mh) = (mt / n, mh / n);
        let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), p| {
            let dt = p.0 - t_s - mt;
            (a + dt * (p.1 - mh), b + dt * dt)
        });
        if sxx > 0.0 {
            sxy / sxx
        } else {
            0.0
        }
    }

    /// The state machine: level stretches, moving runs, and their resolution.
    fn advance(&mut self, t_s: f64, alt_m: f64, moving: bool) {
        if self.anchor.is_none() {
            self.anchor = Some(Anchor { alt_m, end_t_s: t_s, open: true });
            self.level_start_t_s = t_s;
        }
        if moving {
            if !self.pending {
                // The level stretch ended with the previous sample.
                let end = self.hist.iter().rev().nth(1).map_or(t_s, |s| s.t_s);
                self.close_level(end);
                self.pending = true;
            }
        } else {
            if self.prev_moving {
                self.level_start_t_s = t_s;
            }
            if self.pending && t_s - self.level_start_t_s >= self.cfg.level_min_s {
                self.resolve(self.level_start_t_s, t_s);
                self.pending = false;
            }
        }
        self.prev_moving = moving;
    }

    /// Median of the level samples with times in `[from, to]`.
    fn level_median_m(&self, from: f64, to: f64) -> Option<f64> {
        let mut v: Vec<f64> =
            self.hist.iter().filter(|s| !s.moving && s.t_s >= from && s.t_s <= to).map(|s| s.alt_m).collect();
        median_in_place(&mut v)
    }

    /// The current level stretch ended at `end_t_s`. It becomes the anchor unless an older anchor is still
    /// fresh (a sub-threshold move since it may be the first half of a floor change with a pause).
    fn close_level(&mut self, end_t_s: f64) {
        let Some(a) = self.anchor else { return };
        let stale = end_t_s - a.end_t_s > self.cfg.change_max_per_floor_s;
        if a.open || stale {
            let from = self.level_start_t_s.max(end_t_s - self.cfg.level_median_s);
            let alt_m = self.level_median_m(from, end_t_s).unwrap_or(a.alt_m);
            self.anchor = Some(Anchor { alt_m, end_t_s, open: false });
        }
    }

    /// A new level stretch `[level_start_t_s, now_t_s]` after a moving run: a floor change if it is far
    /// enough from the anchor, fast enough.
    fn resolve(&mut self, level_start_t_s: f64, now_t_s: f64) {
        let Some(a) = self.anchor else { return };
        let Some(new_alt_m) = self.level_median_m(level_start_t_s, now_t_s) else { return };
        let open_here = Anchor { alt_m: new_alt_m, end_t_s: now_t_s, open: true };
        let h = self.cfg.storey_height_m;
        let step_m = new_alt_m - a.alt_m;
        if step_m.abs() < self.cfg.min_change_floor_ratio * h {
            if level_start_t_s - a.end_t_s > self.cfg.change_max_per_floor_s {
                self.anchor = Some(open_here);
            }
            return;
        }
        self.anchor = Some(open_here);
        let (start_t_s, end_t_s) = self.edges(a, step_m, level_start_t_s, now_t_s);
        let floors_f = step_m.abs() / h;
        if end_t_s - start_t_s > self.cfg.change_max_per_floor_s * floors_f.max(1.0) {
            // Too slow for a floor change: drift; the new level is the reference from now on.
            return;
        }
        let steps_count = self.steps_t_s.iter().filter(|&&t| t >= start_t_s && t <= end_t_s).count();
        let rate_hz = steps_count as f64 / (end_t_s - start_t_s).max(self.cfg.smoothing_s);
        let kind =
            if rate_hz >= self.cfg.stairs_min_step_rate_hz { FloorChangeKind::Stairs } else { FloorChangeKind::Lift };
        let floors = (floors_f.round() as i32).max(1);
        self.ready.push(FloorChange {
            start_t_s,
            end_t_s,
            altitude_change_m: step_m,
            floors_changed: if step_m < 0.0 { -floors } else { floors },
            kind,
            steps_count,
            confirmed_t_s: now_t_s,
        });
    }

    /// Start and end of the step from the anchor to the new level: the last time within a tenth of the step
    /// of the old level before the first time within a tenth of the new one; corrected for the median's lag.
    fn edges(&self, a: Anchor, step_m: f64, level_start_t_s: f64, now_t_s: f64) -> (f64, f64) {
        let from = a.end_t_s - self.cfg.rate_window_s;
        let span: Vec<Smoothed> = self.hist.iter().filter(|s| s.t_s >= from && s.t_s <= now_t_s).copied().collect();
        let frac = |s: &Smoothed| (s.alt_m - a.alt_m) / step_m;
        let end_i = span
            .iter()
            .position(|s| frac(s) >= 1.0 - EDGE_FRACTION)
            .or_else(|| span.iter().position(|s| s.t_s >= level_start_t_s))
            .unwrap_or(span.len().saturating_sub(1));
        let start_i = span[..end_i].iter().rposition(|s| frac(s) <= EDGE_FRACTION).unwrap_or(0);
        let lag_s = 0.5 * self.cfg.smoothing_s;
        let t = |i: usize| span.get(i).map_or(now_t_s, |s| s.t_s) - lag_s;
        (t(start_i), t(end_i))
    }

    /// Drops history no pending decision can need.
    fn prune(&mut self, t_s: f64) {
        let c = &self.cfg;
        let recent = t_s - (c.level_median_s + c.rate_window_s + c.smoothing_s);
        let mut cutoff = recent;
        if let Some(a) = self.anchor {
            let fresh = t_s - a.end_t_s <= c.change_max_per_floor_s;
            if !a.open && (self.pending || fresh) {
                cutoff = cutoff.min(a.end_t_s - c.rate_window_s - c.smoothing_s);
            }
        }
        let cutoff = cutoff.max(t_s - MAX_HISTORY_S);
        while self.hist.front().is_some_and(|s| s.t_s < cutoff) {
            self.hist.pop_front();
        }
        while self.steps_t_s.front().is_some_and(|&s| s < cutoff - c.smoothing_s) {
            self.steps_t_s.pop_front();
        }
    }
}

/// Runs [`BaroFloorDetector`] over whole series: pressure samples `t_s` / `pressure_hpa` (equal lengths,
/// times increasing, every value a pressure) and PDR step times `step_t_s` (non-decreasing), each step given
/// to the detector before the first pressure sample at or after it. Errors: a bad configuration, series of
/// different lengths, an empty series ([`Error::InsufficientData`]), or the first bad sample or step
/// ([`Error::InvalidInput`]).
pub fn detect_floor_changes(
    t_s: &[f64],
    pressure_hpa: &[f64],
    step_t_s: &[f64],
    cfg: &BaroConfig,
) -> Result<BaroTrack> {
    let mut det = BaroFloorDetector::new(cfg.clone())?;
    if t_s.len() != pressure_hpa.len() {
        return Err(Error::invalid("pressure", format!("{} times but {} pressures", t_s.len(), pressure_hpa.len())));
    }
    if t_s.is_empty() {
        return Err(Error::insufficient("pressure", "no pressure samples"));
    }
    let mut track = BaroTrack {
        t_s: Vec::with_capacity(t_s.len()),
        altitude_m: Vec::with_capacity(t_s.len()),
        changes: Vec::new(),
    };
    let mut next_step = 0;
    for (&t, &p) in t_s.iter().zip(pressure_hpa) {
        while next_step < step_t_s.len() && step_t_s[next_step] <= t {
            det.push_step(step_t_s[next_step])?;
            next_step += 1;
        }
        det.push_pressure(t, p)?;
        track.t_s.push(t);
        track.altitude_m.push(det.altitude_m().unwrap_or(0.0));
        track.changes.extend(det.take_changes());
    }
    for &s in &step_t_s[next_step..] {
        det.push_step(s)?;
    }
    det.finish();
    track.changes.extend(det.take_changes());
    Ok(track)
}

/// Floor height learned from survey walks that change floor, m: for every detected change with a truth
/// point before its start and one after its end on different floors, the altitude step over the floor
/// difference (only when both have the same sign); the median over all such changes. `None` when no survey
/// walk changes floor.
pub fn learn_storey_height_m(walks: &[SurveyWalk<'_>]) -> Option<f64> {
    let mut samples = Vec::new();
    for w in walks {
        for c in &w.track.changes {
            let before = w.truth.iter().rev().find(|p| p.t_s <= c.start_t_s);
            let after = w.truth.iter().find(|p| p.t_s >= c.end_t_s);
            let (Some(b), Some(a)) = (before, after) else { continue };
            let dfloor = f64::from(a.floor - b.floor);
            if dfloor != 0.0 && dfloor.signum() == c.altitude_change_m.signum() {
                samples.push(c.altitude_change_m / dfloor);
            }
        }
    }
    median_in_place(&mut samples)
}
