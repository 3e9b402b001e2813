//! Plausibility of sensor samples: values no phone produces, single-sample spikes, saturated axes, frozen
//! streams, and time that runs backwards or jumps.
//!
//! A [`SampleCheck`] watches one stream (one per sensor of a recording, or per pushed stream of the real-time
//! engine) and gives a [`Verdict`] for each sample as it comes, with a stable snake_case [`Reason`] code:
//! keep it, keep it but count it (`saturated`, `gap`), or drop it. It holds a few numbers and one small
//! fixed-size window, so a check costs no allocation. The readers run the time part ([`TimeCheck`]) in file
//! order, where a concatenated or restarted log shows as time going back, and the value part
//! ([`ValueCheck`]) on the time-sorted stream; a streaming consumer runs both on each pushed sample.
//!
//! The limits are set from what phone sensors can report (their full-scale ranges: accelerometers +-2 to
//! +-16 g, gyroscopes up to 2000 deg/s = 34.9 rad/s, magnetometers +-1200 to +-4900 uT, barometers
//! 300-1100 hPa, WiFi RSS -120 to 0 dBm) with a wide margin, and checked on every real log in the shared data:
//! none of them trips a check that drops a sample (`docs/formats/plausibility.md` has the figures).

use crate::units::STANDARD_GRAVITY_MPS2;

/// Why a sample was flagged or dropped. The codes are stable: they appear in reader statistics, `indoornav
/// info` and diagnostics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reason {
    /// A time or value that is NaN or infinite. Dropped.
    NotFinite,
    /// A value no phone sensor can report (far beyond any full-scale range). Dropped.
    OutOfRange,
    /// One sample far from the running median of the samples before it. Dropped.
    Spike,
    /// One axis repeats the same large value: the sensor is at its full scale. Kept: the sensor has already
    /// clipped the value, which is the best lower bound of the truth there is; dropping the run would lose
    /// more of the motion than the clipping does.
    Saturated,
    /// The same time and value as the sample before it: a line written twice. Dropped.
    Repeated,
    /// Every component identical to the previous sample for a long time: the sensor (or its driver) repeats
    /// its last value instead of measuring. Dropped, so that consumers see a stream that stopped rather than
    /// a phone held perfectly still.
    Frozen,
    /// A time earlier than the stream's latest by more than the reorder tolerance (a concatenated or
    /// restarted log, a wrong clock). Dropped.
    TimeBackwards,
    /// A time far ahead of the stream's latest, with the next sample back on the old time line (one wrong
    /// timestamp). Dropped.
    TimeJump,
    /// A hole in a sensor stream longer than the gap threshold before this sample. Kept; counted so that a
    /// stream which stopped for a while is visible.
    Gap,
}

impl Reason {
    /// Every reason, in code order.
    pub const ALL: [Reason; 9] = [
        Reason::NotFinite,
        Reason::OutOfRange,
        Reason::Spike,
        Reason::Saturated,
        Reason::Repeated,
        Reason::Frozen,
        Reason::TimeBackwards,
        Reason::TimeJump,
        Reason::Gap,
    ];

    /// The stable snake_case code.
    pub fn code(self) -> &'static str {
        match self {
            Reason::NotFinite => "not_finite",
            Reason::OutOfRange => "out_of_range",
            Reason::Spike => "spike",
            Reason::Saturated => "saturated",
            Reason::Repeated => "repeated",
            Reason::Frozen => "frozen",
            Reason::TimeBackwards => "time_backwards",
            Reason::TimeJump => "time_jump",
            Reason::Gap => "gap",
        }
    }

    /// Inverse of [`Reason::code`].
    pub fn from_code(code: &str) -> Option<Reason> {
        Reason::ALL.into_iter().find(|r| r.code() == code)
    }

    /// True when a sample with this reason is dropped (false for `saturated` and `gap`, which are kept).
    pub fn drops(self) -> bool {
        !matches!(self, Reason::Saturated | Reason::Gap)
    }

    /// True for the reasons about time rather than value.
    pub fn is_time(self) -> bool {
        matches!(self, Reason::TimeBackwards | Reason::TimeJump | Reason::Gap)
    }
}

/// What to do with one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Use it.
    Keep,
    /// Use it, and count the reason.
    Flag(Reason),
    /// Do not use it; count the reason.
    Drop(Reason),
}

impl Verdict {
    /// True when the sample is used (`Keep` or `Flag`).
    pub fn keeps(self) -> bool {
        !matches!(self, Verdict::Drop(_))
    }

    /// The reason of a `Flag` or `Drop`.
    pub fn reason(self) -> Option<Reason> {
        match self {
            Verdict::Keep => None,
            Verdict::Flag(r) | Verdict::Drop(r) => Some(r),
        }
    }

    fn from_reason(r: Reason) -> Verdict {
        if r.drops() {
            Verdict::Drop(r)
        } else {
            Verdict::Flag(r)
        }
    }
}

/// Samples in the spike window (odd, so the median is one sample).
pub const SPIKE_WINDOW: usize = 9;
/// Fewest samples in the window before the spike test runs.
const SPIKE_MIN_SAMPLES: usize = 5;
/// MAD of normally distributed values times this is their standard deviation.
const MAD_TO_SIGMA: f64 = 1.4826;

/// The value limits of one kind of stream. `lo..=hi` applies to every component; the spike test looks at the
/// norm (three components) or the value (one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueLimits {
    /// Components in a sample: 3 (vector sensors) or 1 (pressure, RSS).
    pub dims: usize,
    /// Lowest plausible component value.
    pub lo: f64,
    /// Highest plausible component value.
    pub hi: f64,
    /// A departure of the norm from the running median smaller than this is never a spike (the unit of the
    /// stream); `f64::INFINITY` turns the spike test off.
    pub spike_floor: f64,
    /// A spike must also depart by this many robust standard deviations (MAD-based) of the window.
    pub spike_sigmas: f64,
    /// A component repeated exactly with at least this magnitude counts towards saturation;
    /// `f64::INFINITY` turns the test off.
    pub saturation_min_abs: f64,
    /// Consecutive samples with the same large component that make it saturated.
    pub saturation_run_count: u32,
    /// Drop a sample with the same time and value as the one before (false where equal neighbours are
    /// normal, as the APs of one WiFi scan).
    pub drop_repeats: bool,
    /// Identical samples for at least this long make the stream frozen, s; `f64::INFINITY` turns it off.
    pub frozen_s: f64,
    /// ... and at least this many of them.
    pub frozen_min_count: u32,
}

impl ValueLimits {
    /// Accelerometer (specific force), m/s^2. Phones use +-2 to +-16 g; +-32 g is twice the widest. The
    /// largest one-sample departure from the running median on the real logs is 39 m/s^2 (a 4 g sensor
    /// hitting its range), so a spike must depart by 8 g. Saturation: the smallest full scale, 2 g, held for
    /// four samples.
    pub fn accel() -> Self {
        let g = STANDARD_GRAVITY_MPS2;
        ValueLimits {
            dims: 3,
            lo: -32.0 * g,
            hi: 32.0 * g,
            spike_floor: 8.0 * g,
            spike_sigmas: 8.0,
            saturation_min_abs: 1.95 * g,
            saturation_run_count: 4,
            drop_repeats: true,
            frozen_s: 5.0,
            frozen_min_count: 20,
        }
    }

    /// Gyroscope, rad/s. The widest phone range is 2000 deg/s (34.9 rad/s); twice that is the limit. The
    /// real logs depart at most 12.9 rad/s from the running median (vigorous handling at the start of the
    /// IPIN logs); a spike must depart by 25 rad/s. Saturation: the smallest range, 250 deg/s (4.36 rad/s).
    pub fn gyro() -> Self {
        ValueLimits {
            dims: 3,
            lo: -70.0,
            hi: 70.0,
            spike_floor: 25.0,
            spike_sigmas: 8.0,
            saturation_min_abs: 4.3,
            saturation_run_count: 4,
            drop_repeats: true,
            frozen_s: 5.0,
            frozen_min_count: 20,
        }
    }

    /// Magnetometer, microtesla. Phone magnetometers span +-1200 to +-4900 uT; 10,000 uT is twice the
    /// widest. An IPIN log starts at 1750 uT before the phone's hard-iron calibration sets in and then drops
    /// to the Earth's 50 uT: a change of level, not a spike, so the floor is 2500 uT. The Microsoft site-1
    /// logs repeat identical magnetometer samples for up to 2.5 s while the phone turns (the driver holding
    /// its last value); frozen starts at 5 s.
    pub fn mag() -> Self {
        ValueLimits {
            dims: 3,
            lo: -10_000.0,
            hi: 10_000.0,
            spike_floor: 2500.0,
            spike_sigmas: 8.0,
            saturation_min_abs: 1200.0,
            saturation_run_count: 4,
            drop_repeats: true,
            frozen_s: 5.0,
            frozen_min_count: 20,
        }
    }

    /// Barometric pressure, hPa: 300-1100 hPa is every barometer's range (Everest's summit to below sea
    /// level). A spike departs by 10 hPa (about 80 m of height) in one sample. A quiet barometer may repeat its
    /// reading for a while, so frozen needs a minute.
    pub fn pressure() -> Self {
        ValueLimits {
            dims: 1,
            lo: 300.0,
            hi: 1100.0,
            spike_floor: 10.0,
            spike_sigmas: 8.0,
            saturation_min_abs: f64::INFINITY,
            saturation_run_count: 4,
            drop_repeats: true,
            frozen_s: 60.0,
            frozen_min_count: 20,
        }
    }

    /// WiFi RSS, dBm: -120 to 0 dBm. Only the range: entries of one scan are different APs, so there is no
    /// spike, saturation or frozen test.
    pub fn rss() -> Self {
        ValueLimits {
            dims: 1,
            lo: -120.0,
            hi: 0.0,
            spike_floor: f64::INFINITY,
            spike_sigmas: 8.0,
            saturation_min_abs: f64::INFINITY,
            saturation_run_count: 4,
            drop_repeats: false,
            frozen_s: f64::INFINITY,
            frozen_min_count: 20,
        }
    }
}

impl ValueLimits {
    /// No range and no spike, saturation or frozen test; only a repeated sample is dropped (truth points:
    /// east, north, floor).
    pub fn repeats_only(dims: usize) -> Self {
        ValueLimits {
            dims,
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
            spike_floor: f64::INFINITY,
            spike_sigmas: 8.0,
            saturation_min_abs: f64::INFINITY,
            saturation_run_count: 4,
            drop_repeats: true,
            frozen_s: f64::INFINITY,
            frozen_min_count: 20,
        }
    }
}

/// The time limits of a stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeLimits {
    /// A sample may come this much earlier than the stream's latest (reordering in the source), s.
    pub max_back_s: f64,
    /// A step forward longer than this is held as a possible wrong timestamp until the next sample says
    /// whether the stream goes on from there (a gap: kept) or comes back (a jump: dropped), s.
    pub max_step_s: f64,
    /// A gap longer than this is counted (`gap`), s; `f64::INFINITY` counts none.
    pub gap_s: f64,
    /// The earliest plausible time (a recording's start, in the stream's clock), if there is one: a first
    /// sample more than `max_back_s` before it is going back in time.
    pub start_s: Option<f64>,
}

impl TimeLimits {
    /// Limits for a sensor stream (tens of samples per second): jumps and gaps are short.
    pub fn sensor(max_back_s: f64, max_step_s: f64, gap_s: f64) -> Self {
        TimeLimits { max_back_s, max_step_s, gap_s, start_s: None }
    }

    /// Limits for an event stream (WiFi scans, BLE, truth points): long silences are normal.
    pub fn events(max_back_s: f64, max_step_s: f64) -> Self {
        TimeLimits { max_back_s, max_step_s, gap_s: f64::INFINITY, start_s: None }
    }

    /// The same limits with a start time.
    pub fn starting_at(self, start_s: f64) -> Self {
        TimeLimits { start_s: Some(start_s), ..self }
    }
}

/// What [`TimeCheck::check`] says about one time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeVerdict {
    /// In order (or within the reorder tolerance).
    Keep,
    /// In order, after a gap longer than `gap_s`.
    Gap,
    /// Too far back: drop it.
    Backwards,
    /// Too far ahead: held. Drop it unless the next time resumes from it ([`TimeVerdict::Resumed`]).
    Jump,
    /// Goes on from the time held as a jump: that one was the first sample after a real gap and may be kept
    /// after all (a batch reader keeps it; a streaming consumer has already let it go). Keep this one.
    Resumed,
    /// NaN or infinite.
    NotFinite,
}

/// The time part of a [`SampleCheck`]: order, jumps and gaps of one stream, in arrival (file) order.
#[derive(Clone, Copy, Debug)]
pub struct TimeCheck {
    limits: TimeLimits,
    latest: Option<f64>,
    held: Option<f64>,
    // After going back: the latest time of the earlier time line the stream went back to (a second copy of a
    // concatenated log, a restarted clock). Its samples stay dropped until the stream is back on its own.
    replay: Option<f64>,
}

impl TimeCheck {
    /// A check with the given limits.
    pub fn new(limits: TimeLimits) -> Self {
        TimeCheck { limits, latest: limits.start_s, held: None, replay: None }
    }

    /// The latest accepted time.
    pub fn latest_s(&self) -> Option<f64> {
        self.latest
    }

    /// True while a jump is held (the last time given was a [`TimeVerdict::Jump`]).
    pub fn holding_jump(&self) -> bool {
        self.held.is_some()
    }

    /// Judges the next time of the stream.
    pub fn check(&mut self, t_s: f64) -> TimeVerdict {
        if !t_s.is_finite() {
            return TimeVerdict::NotFinite;
        }
        let lim = self.limits;
        let held = self.held.take();
        let Some(latest) = self.latest else {
            self.latest = Some(t_s);
            return TimeVerdict::Keep;
        };
        if let Some(r) = self.replay {
            // Back on the stream's own time line: past its latest; or, while the replayed time line is still
            // far behind (one bad time, not a second copy catching up), far from it and within the reorder
            // tolerance of the latest. Otherwise the sample continues the replayed time line.
            let own = t_s > latest
                || (latest - r > 2.0 * lim.max_back_s && t_s - r > lim.max_back_s && latest - t_s <= lim.max_back_s);
            if !own {
                self.replay = Some(r.max(t_s));
                self.held = held;
                return TimeVerdict::Backwards;
            }
            self.replay = None;
        }
        if t_s < latest - lim.max_back_s {
            // Still far from the held jump too: keep holding it, one bad time does not decide it.
            self.held = held;
            self.replay = Some(t_s);
            return TimeVerdict::Backwards;
        }
        if let Some(h) = held {
            if t_s >= h - lim.max_back_s && t_s <= h + lim.max_step_s {
                self.latest = Some(t_s.max(h));
                return TimeVerdict::Resumed;
            }
        }
        if t_s > latest + lim.max_step_s {
            self.held = Some(t_s);
            return TimeVerdict::Jump;
        }
        self.latest = Some(latest.max(t_s));
        if t_s - latest > lim.gap_s {
            TimeVerdict::Gap
        } else {
            TimeVerdict::Keep
        }
    }
}

/// The value part of a [`SampleCheck`]: range, spike, saturation and frozen tests of one stream, in time
/// order. Allocation-free: a fixed window of the last [`SPIKE_WINDOW`] accepted norms.
#[derive(Clone, Copy, Debug)]
pub struct ValueCheck {
    limits: ValueLimits,
    window: [f64; SPIKE_WINDOW],
    filled: usize,
    next: usize,
    // The norm of a sample dropped as a spike just before: if the next one agrees with it, the level changed.
    spike_norm: Option<f64>,
    last: Option<[f64; 3]>,
    last_t_s: f64,
    same_since_s: f64,
    same_count: u32,
    repeats: [u32; 3],
}

fn median_of(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    v[v.len() / 2]
}

impl ValueCheck {
    /// A check with the given limits.
    pub fn new(limits: ValueLimits) -> Self {
        ValueCheck {
            limits,
            window: [0.0; SPIKE_WINDOW],
            filled: 0,
            next: 0,
            spike_norm: None,
            last: None,
            last_t_s: f64::NAN,
            same_since_s: 0.0,
            same_count: 0,
            repeats: [0; 3],
        }
    }

    fn remember(&mut self, norm: f64) {
        self.window[self.next] = norm;
        self.next = (self.next + 1) % SPIKE_WINDOW;
        self.filled = (self.filled + 1).min(SPIKE_WINDOW);
    }

    /// True when `x` is within `floor` of every value in the window (then also of their median).
    fn near_window(&self, x: f64, floor: f64) -> bool {
        self.window[..self.filled].iter().all(|w| (x - w).abs() <= floor)
    }

    /// Median and MAD of the window.
    fn centre(&self) -> (f64, f64) {
        let mut w = self.window;
        let v = &mut w[..self.filled];
        let med = median_of(v);
        for x in v.iter_mut() {
            *x = (*x - med).abs();
        }
        (med, median_of(v))
    }

    /// Judges the next sample (`v[..dims]` used) at time `t_s` (only used for the frozen duration).
    pub fn check(&mut self, t_s: f64, v: [f64; 3]) -> Verdict {
        let lim = self.limits;
        let d = lim.dims.clamp(1, 3);
        if v[..d].iter().any(|c| !c.is_finite()) {
            return Verdict::Drop(Reason::NotFinite);
        }
        if v[..d].iter().any(|c| *c < lim.lo || *c > lim.hi) {
            return Verdict::Drop(Reason::OutOfRange);
        }
        let same = self.last.is_some_and(|l| l[..d] == v[..d]);
        if same && lim.drop_repeats && t_s == self.last_t_s {
            return Verdict::Drop(Reason::Repeated);
        }
        if same {
            self.same_count += 1;
            if self.same_count >= lim.frozen_min_count && t_s - self.same_since_s >= lim.frozen_s {
                return Verdict::Drop(Reason::Frozen);
            }
        } else {
            self.same_count = 0;
            self.same_since_s = t_s;
        }
        let norm = if d == 1 { v[0] } else { v[..d].iter().map(|c| c * c).sum::<f64>().sqrt() };
        if lim.spike_floor.is_finite() && self.filled >= SPIKE_MIN_SAMPLES {
            // Within the floor of every sample in the window, it is within the floor of their median: no sort.
            let spike = !self.near_window(norm, lim.spike_floor) && {
                let (med, mad) = self.centre();
                (norm - med).abs() > lim.spike_floor.max(lim.spike_sigmas * MAD_TO_SIGMA * mad)
            };
            if spike {
                match self.spike_norm {
                    // Two outliers in a row that agree: the level changed. Start the window afresh.
                    Some(prev) if (norm - prev).abs() <= 0.5 * lim.spike_floor => {
                        self.filled = 0;
                        self.next = 0;
                        self.remember(prev);
                        self.spike_norm = None;
                    }
                    _ => {
                        self.spike_norm = Some(norm);
                        return Verdict::Drop(Reason::Spike);
                    }
                }
            } else {
                self.spike_norm = None;
            }
        }
        self.remember(norm);
        let mut saturated = false;
        for k in 0..d {
            // One axis held at a large value while another moves: a whole sample repeated is a driver
            // re-delivering its last value (the frozen test's business), not an axis at full scale.
            let repeated = !same && self.last.is_some_and(|l| l[k] == v[k]);
            if repeated && v[k].abs() >= lim.saturation_min_abs {
                self.repeats[k] += 1;
                saturated |= self.repeats[k] + 1 >= lim.saturation_run_count;
            } else {
                self.repeats[k] = 0;
            }
        }
        self.last = Some(v);
        self.last_t_s = t_s;
        if saturated {
            Verdict::Flag(Reason::Saturated)
        } else {
            Verdict::Keep
        }
    }
}

/// Both checks of one stream, for a consumer that gets samples one at a time (the real-time engine).
#[derive(Clone, Copy, Debug)]
pub struct SampleCheck {
    time: TimeCheck,
    value: ValueCheck,
}

impl SampleCheck {
    /// A check with the given limits.
    pub fn new(time: TimeLimits, value: ValueLimits) -> Self {
        SampleCheck { time: TimeCheck::new(time), value: ValueCheck::new(value) }
    }

    /// Judges one sample (`v[..dims]` used): its time first, then its value.
    pub fn check(&mut self, t_s: f64, v: [f64; 3]) -> Verdict {
        let flag = match self.time.check(t_s) {
            TimeVerdict::NotFinite => return Verdict::Drop(Reason::NotFinite),
            TimeVerdict::Backwards => return Verdict::Drop(Reason::TimeBackwards),
            TimeVerdict::Jump => return Verdict::Drop(Reason::TimeJump),
            TimeVerdict::Gap | TimeVerdict::Resumed => Some(Reason::Gap),
            TimeVerdict::Keep => None,
        };
        match (self.value.check(t_s, v), flag) {
            (Verdict::Keep, Some(r)) => Verdict::from_reason(r),
            (verdict, _) => verdict,
        }
    }
}

/// Counts of verdict reasons, per reason (allocation-free; [`Reason::ALL`] order).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReasonCounts(pub [u64; 9]);

impl ReasonCounts {
    /// Counts the reason of a verdict (nothing for `Keep`).
    pub fn add(&mut self, v: Verdict) {
        if let Some(r) = v.reason() {
            self.bump(r);
        }
    }

    /// Adds one for a reason.
    pub fn bump(&mut self, r: Reason) {
        self.0[r as usize] += 1;
    }

    /// The count of one reason.
    pub fn get(&self, r: Reason) -> u64 {
        self.0[r as usize]
    }

    /// `(reason, count)` of the non-zero counts.
    pub fn iter(&self) -> impl Iterator<Item = (Reason, u64)> + '_ {
        Reason::ALL.into_iter().map(|r| (r, self.get(r))).filter(|(_, n)| *n > 0)
    }

    /// True when nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.0.iter().all(|n| *n == 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk_accel(n: usize) -> Vec<(f64, [f64; 3])> {
        // A phone held in front while walking: gravity on z plus a 2 Hz bounce and a little sway.
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.02;
                let b = 3.0 * (std::f64::consts::TAU * 2.0 * t).sin();
                (t, [0.3 * (t * 3.1).sin(), 0.2 * (t * 1.7).cos(), 9.81 + b])
            })
            .collect()
    }

    fn run(check: &mut SampleCheck, s: &[(f64, [f64; 3])]) -> (ReasonCounts, Vec<Verdict>) {
        let mut c = ReasonCounts::default();
        let v: Vec<Verdict> = s
            .iter()
            .map(|(t, x)| {
                let v = check.check(*t, *x);
                c.add(v);
                v
            })
            .collect();
        (c, v)
    }

    fn accel_check() -> SampleCheck {
        SampleCheck::new(TimeLimits::sensor(5.0, 5.0, 1.0), ValueLimits::accel())
    }

    #[test]
    fn reason_codes_are_stable_snake_case_and_round_trip() {
        let codes: Vec<&str> = Reason::ALL.iter().map(|r| r.code()).collect();
        assert_eq!(
            codes,
            [
                "not_finite",
                "out_of_range",
                "spike",
                "saturated",
                "repeated",
                "frozen",
                "time_backwards",
                "time_jump",
                "gap"
            ]
        );
        for r in Reason::ALL {
            assert_eq!(Reason::from_code(r.code()), Some(r));
        }
        assert!(!Reason::Saturated.drops() && !Reason::Gap.drops() && Reason::Spike.drops());
    }

    #[test]
    fn a_clean_walk_passes_untouched() {
        let (c, v) = run(&mut accel_check(), &walk_accel(3000));
        assert!(c.is_empty(), "{c:?}");
        assert!(v.iter().all(|v| *v == Verdict::Keep));
    }

    #[test]
    fn out_of_range_and_non_finite_values_are_dropped() {
        let mut s = walk_accel(200);
        s[50].1[2] = 1e5;
        s[80].1[0] = f64::NAN;
        s[120].1[1] = -400.0;
        let (c, v) = run(&mut accel_check(), &s);
        assert_eq!(c.get(Reason::OutOfRange), 2);
        assert_eq!(c.get(Reason::NotFinite), 1);
        assert_eq!(c.iter().count(), 2);
        assert_eq!(v[50], Verdict::Drop(Reason::OutOfRange));
    }

    #[test]
    fn a_single_spike_is_dropped_and_a_change_of_level_is_kept() {
        let mut s = walk_accel(300);
        s[100].1[2] = 150.0; // in range for a 16 g sensor, far from its neighbours
        let (c, v) = run(&mut accel_check(), &s);
        assert_eq!((c.get(Reason::Spike), c.iter().count()), (1, 1));
        assert_eq!(v[100], Verdict::Drop(Reason::Spike));
        // A level that moves by 10 g and stays there (a range switch, a calibration): only the first sample is
        // lost, the window restarts at the new level.
        let mut s = walk_accel(300);
        for x in s.iter_mut().skip(100) {
            x.1[2] += 100.0;
        }
        let (c, v) = run(&mut accel_check(), &s);
        assert_eq!(c.get(Reason::Spike), 1, "{c:?}");
        assert!(v[101..].iter().all(|v| v.keeps()));
    }

    #[test]
    fn a_spike_inside_vigorous_motion_is_judged_against_its_spread() {
        // Shaking hard (+-100 m/s^2 at 9 Hz, sampled at 100 Hz): one sample 100 m/s^2 above its neighbours
        // is within the spread and kept; the same departure on a phone held still is a spike.
        let shake = |i: usize| 9.81 + 100.0 * (i as f64 * 0.01 * 9.0 * std::f64::consts::TAU).sin();
        let s: Vec<(f64, [f64; 3])> =
            (0..400).map(|i| (i as f64 * 0.01, [0.0, 0.0, shake(i) + if i == 200 { 100.0 } else { 0.0 }])).collect();
        let (c, _) = run(&mut accel_check(), &s);
        assert_eq!(c.get(Reason::Spike), 0, "{c:?}");
        let s: Vec<(f64, [f64; 3])> =
            (0..400).map(|i| (i as f64 * 0.01, [0.0, 0.0, 9.81 + if i == 200 { 100.0 } else { 0.0 }])).collect();
        assert_eq!(run(&mut accel_check(), &s).0.get(Reason::Spike), 1);
    }

    #[test]
    fn a_line_written_twice_is_dropped_once() {
        let mut s = walk_accel(100);
        s.insert(50, s[49]);
        s.insert(20, s[20]);
        let (c, v) = run(&mut accel_check(), &s);
        assert_eq!((c.get(Reason::Repeated), c.iter().count()), (2, 1));
        assert_eq!((v[21], v[51]), (Verdict::Drop(Reason::Repeated), Verdict::Drop(Reason::Repeated)));
    }

    #[test]
    fn a_saturated_axis_is_kept_and_flagged() {
        let mut s = walk_accel(300);
        for x in s.iter_mut().skip(100).take(10) {
            x.1[2] = 2.0 * STANDARD_GRAVITY_MPS2; // a 2 g sensor at full scale
        }
        let (c, v) = run(&mut accel_check(), &s);
        // Ten equal samples: the fourth and later are flagged, all are kept.
        assert_eq!(c.get(Reason::Saturated), 7, "{c:?}");
        assert!(v.iter().all(|v| v.keeps()));
        // A whole sample repeated is not saturation, even at a large value (the Microsoft site-1 logs
        // re-deliver uncalibrated gyro samples of 4.3 rad/s a few times while the phone turns).
        let mut s = walk_accel(300);
        let stale = [25.0, 0.3, 9.0];
        for x in s.iter_mut().skip(100).take(6) {
            x.1 = stale;
        }
        assert!(run(&mut accel_check(), &s).0.is_empty());
        // The same small value repeated (a quantised axis at rest) is not saturation.
        let s: Vec<(f64, [f64; 3])> = (0..100).map(|i| (i as f64 * 0.02, [0.05, i as f64 * 1e-3, 9.8])).collect();
        assert!(run(&mut accel_check(), &s).0.is_empty());
    }

    #[test]
    fn a_frozen_stream_is_dropped_after_five_seconds() {
        let mut s = walk_accel(1000);
        let frozen = s[300].1;
        for x in s.iter_mut().skip(300).take(500) {
            x.1 = frozen; // 10 s of one repeated sample
        }
        let (c, v) = run(&mut accel_check(), &s);
        // Samples 300..800 are equal; those 5 s or more after the first are dropped.
        let late = (300..800).filter(|k| s[*k].0 - s[300].0 >= 5.0).count() as u64;
        assert!((249..=251).contains(&late));
        assert_eq!(c.get(Reason::Frozen), late, "{c:?}");
        assert!(v[300 + 500 - late as usize - 1].keeps() && !v[799].keeps() && v[800].keeps());
    }

    #[test]
    fn time_going_back_beyond_the_tolerance_is_dropped_and_within_it_kept() {
        let mut s = walk_accel(500);
        s[100].0 -= 0.5; // reordered a little: fine
        s[200].0 = -20.0; // a negative timestamp
        s[300].0 -= 0.5; // reordered right after the negative one: still fine
                         // A concatenated copy: times restart at 0, and every sample of the copy is dropped, also those of its
                         // last 5 s that come within the reorder tolerance of the first copy's end.
        let mut again = walk_accel(500);
        s.append(&mut again);
        let (c, v) = run(&mut accel_check(), &s);
        assert!(v[100].keeps() && v[201].keeps() && v[300].keeps());
        assert_eq!(v[200], Verdict::Drop(Reason::TimeBackwards));
        assert_eq!(c.get(Reason::TimeBackwards), 1 + 500, "{c:?}");
        // Past the end of the first copy the stream is on its own time line again.
        let mut tc = TimeCheck::new(TimeLimits::sensor(5.0, 5.0, 1.0));
        for t in [10.0, 0.0, 0.02, 9.0, 10.02] {
            tc.check(t);
        }
        assert_eq!(tc.check(10.04), TimeVerdict::Keep);
    }

    #[test]
    fn a_second_copy_of_a_sparse_stream_is_dropped_to_its_last_record() {
        // Waypoints 5-8 s apart, written twice: every record of the second copy goes, its last one too (it
        // comes more than the tolerance after the one before it, at the first copy's latest time).
        let times = [0.0, 4.8, 12.9, 18.3, 25.2];
        let mut tc = TimeCheck::new(TimeLimits::events(5.0, 3600.0).starting_at(0.0));
        assert!(times.iter().all(|t| tc.check(*t) == TimeVerdict::Keep));
        assert!(times.iter().all(|t| tc.check(*t) == TimeVerdict::Backwards));
        assert_eq!(tc.check(30.0), TimeVerdict::Keep);
    }

    #[test]
    fn one_wrong_time_ahead_is_dropped_but_a_real_gap_is_kept() {
        let mut tc = TimeCheck::new(TimeLimits::sensor(5.0, 5.0, 1.0));
        assert_eq!(tc.check(0.0), TimeVerdict::Keep);
        assert_eq!(tc.check(0.02), TimeVerdict::Keep);
        assert_eq!(tc.check(3.0 * 3600.0), TimeVerdict::Jump);
        assert_eq!(tc.check(0.04), TimeVerdict::Keep, "back on the old time line: the jump was one bad time");
        assert_eq!(tc.latest_s(), Some(0.04));
        assert_eq!(tc.check(0.06), TimeVerdict::Keep);
        // A real one-hour gap: the stream goes on from the new time.
        assert_eq!(tc.check(3600.06), TimeVerdict::Jump);
        assert_eq!(tc.check(3600.08), TimeVerdict::Resumed);
        assert_eq!(tc.check(3600.10), TimeVerdict::Keep);
        // A 2 s hole is a gap, counted and kept.
        assert_eq!(tc.check(3602.2), TimeVerdict::Gap);
        // With a start time, a first sample long before it goes back in time.
        let mut tc = TimeCheck::new(TimeLimits::events(5.0, 3600.0).starting_at(100.0));
        assert_eq!(tc.check(-1.0), TimeVerdict::Backwards);
        assert_eq!(tc.check(101.0), TimeVerdict::Keep);
        assert_eq!(tc.check(f64::NAN), TimeVerdict::NotFinite);
    }

    #[test]
    fn sample_check_reports_a_gap_before_a_kept_sample() {
        let mut c = accel_check();
        assert_eq!(c.check(0.0, [0.0, 0.0, 9.8]), Verdict::Keep);
        assert_eq!(c.check(3.0, [0.0, 0.1, 9.8]), Verdict::Flag(Reason::Gap));
        assert_eq!(c.check(3.0 + 7200.0, [0.0, 0.1, 9.7]), Verdict::Drop(Reason::TimeJump));
        assert_eq!(c.check(3.02 + 7200.0, [0.0, 0.1, 9.6]), Verdict::Flag(Reason::Gap));
    }

    #[test]
    fn pressure_and_rss_have_their_own_ranges() {
        let mut p = ValueCheck::new(ValueLimits::pressure());
        assert_eq!(p.check(0.0, [1013.0, 0.0, 0.0]), Verdict::Keep);
        assert_eq!(p.check(0.1, [0.0, 0.0, 0.0]), Verdict::Drop(Reason::OutOfRange));
        let mut r = ValueCheck::new(ValueLimits::rss());
        assert_eq!(r.check(0.0, [-60.0, 0.0, 0.0]), Verdict::Keep);
        assert_eq!(r.check(0.0, [-60.0, 0.0, 0.0]), Verdict::Keep, "equal RSS of two APs is no fault");
        assert_eq!(r.check(0.0, [5.0, 0.0, 0.0]), Verdict::Drop(Reason::OutOfRange));
        assert_eq!(r.check(0.0, [-150.0, 0.0, 0.0]), Verdict::Drop(Reason::OutOfRange));
    }
}
