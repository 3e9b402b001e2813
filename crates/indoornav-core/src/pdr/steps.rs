//! Streaming step detection from the accelerometer (thesis 2.3.2).
//!
//! The signal is the norm of the specific force, so it does not depend on how the phone is held: in front,
//! swinging in the hand or in a pocket it still shows one impact per step. The norm goes through two
//! cascaded first-order low-pass filters (time-stamp aware, so irregular sampling is fine), and a slow mean
//! (the local gravity level) is removed. A step is a peak of that signal found by hysteresis: a peak counts
//! once the signal has fallen a set height below it, and its swing (peak minus the valley before it) must
//! exceed both a fixed floor and a share of the recent typical swing (the adaptive threshold). Peaks closer
//! than the shortest human step period are merged, keeping the stronger one; a gap longer than the longest
//! step period starts a new walking bout.
//!
//! Each step carries its time, the step frequency f_k = 1 / (t_k - t_{k-1}) and the variance v_k of the
//! filtered magnitude over [t_{k-1}, t_k] (2-8), and the swing a_max - a_min over the same window (Weinberg).
//! Because a peak is only known after the signal falls and a merge partner may still come, a step is
//! emitted with a delay of about `min_step_period_s`; [`StepDetector::finish`] flushes the last one.
//!
//! Robustness (issue 18): a sample no phone produces (a spike far from its neighbours, a value beyond any
//! full-scale range) is dropped before it reaches the filters, by the same checks the readers use
//! ([`crate::plausibility`]); one peak far above the typical swing (a shock, a knock) counts towards it as at
//! most ten typical swings; and should the typical swing still be driven so high that the hysteresis no longer
//! turns on walking steps, it recovers on its own: after two step periods without a turn, while the signal
//! moves like walking but by less than half the hysteresis height, the typical swing is reset to what the
//! signal does now. None of the three acts on the real walks in the shared data.
//!
//! A bout counts only once it reaches `min_bout_steps` steps: until then its steps are held, and a bout that
//! ends shorter is dropped. Someone standing, shuffling or turning on the spot makes a few isolated peaks
//! above the swing floor; walking makes a regular run of them. The held steps come out in order once the
//! bout is confirmed, one per pushed sample.

use std::collections::VecDeque;

use super::PdrConfig;
use crate::plausibility::{ValueCheck, ValueLimits, Verdict};
use crate::recording::Vec3Series;

/// One detected step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepEvent {
    /// Time of the step (the peak of the filtered magnitude), seconds from the recording start.
    pub t_s: f64,
    /// Step period t_k - t_{k-1}, seconds (`first_step_period_s` for the first step of a bout).
    pub period_s: f64,
    /// Step frequency f_k = 1 / period (2-8), Hz.
    pub f_hz: f64,
    /// Variance v_k of the filtered acceleration magnitude over the step (2-8), (m/s^2)^2.
    pub accel_var_m2s4: f64,
    /// Swing a_max - a_min of the filtered magnitude over the step (Weinberg), m/s^2.
    pub swing_mps2: f64,
    /// True for the first step after standing or after a gap (its period is assumed, not measured).
    pub first_of_bout: bool,
}

/// Counters of what the detector saw, for diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepStats {
    /// Samples used.
    pub samples: u64,
    /// Samples skipped: non-finite values or a time before the previous sample.
    pub skipped_samples: u64,
    /// Samples dropped as implausible before the filters: beyond any phone's range or a one-sample spike
    /// ([`crate::plausibility`]).
    pub implausible_samples: u64,
    /// Times the typical swing was reset because the hysteresis had not turned for two step periods while the
    /// signal moved like walking (after shocks drove the threshold above walking steps).
    pub swing_resets: u64,
    /// Peaks whose swing was capped before it updated the typical swing (far above the typical swing: a
    /// shock, not a step).
    pub capped_peaks: u64,
    /// Gaps in the stream longer than `max_step_period_s` (the filters restart after each).
    pub gaps: u64,
    /// Peaks that passed the swing threshold.
    pub peaks: u64,
    /// Peaks whose swing was below the threshold (standing, fidgeting, phone noise).
    pub rejected_small: u64,
    /// Peaks merged into a neighbour because they came faster than `min_step_period_s` (a human walking
    /// does not step faster; many of these mean vibration or shaking, not walking).
    pub merged_too_fast: u64,
    /// Steps confirmed for output (in walking bouts of at least `min_bout_steps`); the last few may still be
    /// queued until the next samples return them.
    pub steps: u64,
    /// Walking bouts (runs of at least `min_bout_steps` steps without a gap longer than `max_step_period_s`).
    pub bouts: u64,
    /// Bouts dropped for having fewer than `min_bout_steps` steps (standing, shuffling, turning on the spot).
    pub short_bouts: u64,
    /// Steps of those bouts (not emitted).
    pub short_bout_steps: u64,
}

/// A peak's swing counts towards the typical swing as at most this many typical swings, ...
const SWING_CAP_RATIO: f64 = 10.0;
/// ... and never less than this many swing floors times the ratio (32 m/s^2 with the defaults): on the real
/// walks a first hard step after standing swings up to 15 m/s^2 above a typical swing of 1 m/s^2 left by
/// fidgeting, and no peak comes near the cap.
const SWING_CAP_FLOORS: f64 = 4.0;
/// Step periods (`max_step_period_s`) without a hysteresis turn before the typical swing may be reset.
/// Two: on the real walks, standing with a typical swing of 5-9 m/s^2 left from walking or handling stalls the
/// hysteresis for longer than one period while the phone moves by 0.8-1.5 m/s^2.
const STALL_STEP_PERIODS: f64 = 2.0;
/// The reset needs a signal moving by at least this many swing floors (`min_swing_mps2`) in the last step
/// period: walking does (2-6 m/s^2 on the real walks); most stalls of the real walks move by at most 1.5 m/s^2.
const STALL_SWING_FLOORS: f64 = 2.0;
/// ... and a hysteresis height at least this many times what the signal moved: such a signal can never turn
/// it. The stalls of the real walks move by 0.6-1.0 times the height (standing after hard steps).
const STALL_HEIGHT_RATIO: f64 = 2.0;

#[derive(Clone, Copy, Debug)]
struct Peak {
    t_s: f64,
    value: f64,
    swing: f64,
}

/// The streaming detector: push accelerometer samples in time order, collect steps as they are confirmed.
#[derive(Clone, Debug)]
pub struct StepDetector {
    cfg: PdrConfig,
    tau_lp_s: f64,
    last_t_s: Option<f64>,
    lp1: f64,
    lp2: f64,
    gravity: f64,
    // Hysteresis state: true while looking for a peak (signal rising), false while looking for a valley.
    rising: bool,
    cand_peak: f64,
    cand_peak_t_s: f64,
    cand_valley: f64,
    last_valley: f64,
    typical_swing: f64,
    typical_t_s: Option<f64>,
    // When the hysteresis last turned (a peak or a valley confirmed), or the filters restarted.
    last_turn_t_s: f64,
    // Plausibility of the raw samples: drops what no phone produces before it reaches the filters.
    guard: ValueCheck,
    pending: Option<Peak>,
    last_step_t_s: Option<f64>,
    // Steps of the current bout while it is shorter than `min_bout_steps` (empty once it has reached it).
    bout_held: Vec<StepEvent>,
    // Confirmed steps not yet returned (a confirmed bout releases its held steps together).
    ready: VecDeque<StepEvent>,
    // (t_s, filtered magnitude) for the variance and swing of each step window.
    buffer: VecDeque<(f64, f64)>,
    stats: StepStats,
}

impl StepDetector {
    /// A detector with the `[pdr]` thresholds (the config is assumed validated).
    pub fn new(cfg: &PdrConfig) -> Self {
        StepDetector {
            cfg: cfg.clone(),
            tau_lp_s: 1.0 / (std::f64::consts::TAU * cfg.lowpass_cutoff_hz),
            last_t_s: None,
            lp1: 0.0,
            lp2: 0.0,
            gravity: 0.0,
            rising: true,
            cand_peak: f64::NEG_INFINITY,
            cand_peak_t_s: 0.0,
            cand_valley: f64::INFINITY,
            last_valley: 0.0,
            typical_swing: 0.0,
            typical_t_s: None,
            last_turn_t_s: 0.0,
            // Range and spike only: a frozen or repeated sample cannot make a step, so it passes as before.
            guard: ValueCheck::new(ValueLimits {
                frozen_s: f64::INFINITY,
                drop_repeats: false,
                ..ValueLimits::accel()
            }),
            pending: None,
            last_step_t_s: None,
            bout_held: Vec::new(),
            ready: VecDeque::new(),
            buffer: VecDeque::with_capacity(512),
            stats: StepStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> StepStats {
        self.stats
    }

    fn swing_threshold(&self) -> f64 {
        self.cfg.min_swing_mps2.max(self.cfg.min_swing_ratio * self.typical_swing)
    }

    fn restart(&mut self, t_s: f64, mag: f64) {
        self.lp1 = mag;
        self.lp2 = mag;
        self.gravity = mag;
        self.rising = true;
        self.cand_peak = 0.0;
        self.cand_peak_t_s = t_s;
        self.cand_valley = f64::INFINITY;
        self.last_valley = 0.0;
        self.last_turn_t_s = t_s;
    }

    /// Pushes one accelerometer sample (specific force, m/s^2, any frame). Returns a step when one is
    /// confirmed (at most one per sample; steps of a bout confirmed at once come out on the next samples).
    /// Non-finite samples and samples going back in time are skipped and counted.
    pub fn push(&mut self, t_s: f64, accel_mps2: [f64; 3]) -> Option<StepEvent> {
        if let Some(ev) = self.push_peaks(t_s, accel_mps2) {
            self.admit(ev);
        }
        // A held bout that can no longer grow is dropped now rather than at the next step, so the counters are
        // current. It can still grow while a peak within a step period of its last step may be confirmed: the
        // candidate peak of a rising signal carries its own (earlier) time.
        if !self.bout_held.is_empty() && self.pending.is_none() {
            let earliest_next_s = if self.rising { self.cand_peak_t_s } else { t_s };
            if self.last_step_t_s.is_some_and(|s| earliest_next_s - s > self.cfg.max_step_period_s) {
                self.drop_held_bout();
            }
        }
        self.ready.pop_front()
    }

    /// Bout bookkeeping for a step the peak logic emitted: hold it while its bout is short, release the bout
    /// once it reaches `min_bout_steps`, drop a short bout when the next one starts.
    fn admit(&mut self, ev: StepEvent) {
        // A step that continues a bout with nothing held continues a confirmed bout: a held bout is only
        // dropped once no step within a step period can follow it, so the next step then starts a new one.
        if !ev.first_of_bout && self.bout_held.is_empty() {
            self.stats.steps += 1;
            self.ready.push_back(ev);
            return;
        }
        if ev.first_of_bout {
            self.drop_held_bout();
        }
        self.bout_held.push(ev);
        if self.bout_held.len() >= self.cfg.min_bout_steps.max(1) {
            self.stats.bouts += 1;
            self.stats.steps += self.bout_held.len() as u64;
            self.ready.extend(self.bout_held.drain(..));
        }
    }

    fn drop_held_bout(&mut self) {
        if !self.bout_held.is_empty() {
            self.stats.short_bouts += 1;
            self.stats.short_bout_steps += self.bout_held.len() as u64;
            self.bout_held.clear();
        }
    }

    fn push_peaks(&mut self, t_s: f64, accel_mps2: [f64; 3]) -> Option<StepEvent> {
        let mag =
            (accel_mps2[0] * accel_mps2[0] + accel_mps2[1] * accel_mps2[1] + accel_mps2[2] * accel_mps2[2]).sqrt();
        if !t_s.is_finite() || !mag.is_finite() {
            self.stats.skipped_samples += 1;
            return None;
        }
        if self.last_t_s.is_some_and(|last| t_s < last) {
            self.stats.skipped_samples += 1;
            return None;
        }
        // A single sample of 1e5 m/s^2 would otherwise set the swing estimate for minutes.
        if let Verdict::Drop(_) = self.guard.check(t_s, accel_mps2) {
            self.stats.implausible_samples += 1;
            return None;
        }
        let mut out = None;
        match self.last_t_s {
            None => self.restart(t_s, mag),
            Some(last) => {
                let dt = t_s - last;
                if dt > self.cfg.max_step_period_s {
                    // A hole in the stream: whatever was pending is complete, the filters start afresh.
                    self.stats.gaps += 1;
                    out = self.emit_pending();
                    self.restart(t_s, mag);
                } else {
                    let a = 1.0 - (-dt / self.tau_lp_s).exp();
                    self.lp1 += a * (mag - self.lp1);
                    self.lp2 += a * (self.lp1 - self.lp2);
                    let b = 1.0 - (-dt / self.cfg.gravity_window_s).exp();
                    self.gravity += b * (self.lp2 - self.gravity);
                }
            }
        }
        self.last_t_s = Some(t_s);
        self.stats.samples += 1;
        self.buffer.push_back((t_s, self.lp2));
        let keep_from = t_s - 2.0 * self.cfg.max_step_period_s - 1.0;
        while self.buffer.front().is_some_and(|(t, _)| *t < keep_from) {
            self.buffer.pop_front();
        }

        let s = self.lp2 - self.gravity;
        let h = 0.5 * self.swing_threshold();
        if self.rising {
            if s > self.cand_peak {
                self.cand_peak = s;
                self.cand_peak_t_s = t_s;
            } else if s < self.cand_peak - h {
                let peak =
                    Peak { t_s: self.cand_peak_t_s, value: self.cand_peak, swing: self.cand_peak - self.last_valley };
                self.rising = false;
                self.cand_valley = s;
                self.last_turn_t_s = t_s;
                if let Some(e) = self.offer_peak(peak) {
                    out = Some(e);
                }
            }
        } else if s < self.cand_valley {
            self.cand_valley = s;
        } else if s > self.cand_valley + h {
            self.last_valley = self.cand_valley;
            self.rising = true;
            self.cand_peak = s;
            self.cand_peak_t_s = t_s;
            self.last_turn_t_s = t_s;
        }
        if t_s - self.last_turn_t_s > STALL_STEP_PERIODS * self.cfg.max_step_period_s {
            self.recover_swing(t_s, h);
        }

        // The pending step is final once no peak that could still be confirmed can fall within
        // `min_step_period_s` of it (or it has waited a whole step period).
        if out.is_none() {
            if let Some(p) = self.pending {
                let earliest_next = if self.rising { self.cand_peak_t_s } else { t_s };
                if earliest_next - p.t_s >= self.cfg.min_step_period_s || t_s - p.t_s > self.cfg.max_step_period_s {
                    out = self.emit_pending();
                }
            }
        }
        out
    }

    /// The hysteresis has not turned for `STALL_STEP_PERIODS` step periods. If the filtered magnitude still
    /// moved like walking in the last step period (by `STALL_SWING_FLOORS` swing floors or more) but by less
    /// than the hysteresis height `h`, the height (from the typical swing) is what stops it: walking steps
    /// cannot pass it. Reset the typical swing to the swing the signal has now. Standing still, fidgeting and
    /// turning on the spot move less and change nothing.
    fn recover_swing(&mut self, t_s: f64, h: f64) {
        let from = t_s - self.cfg.max_step_period_s;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(_, m) in self.buffer.iter().rev().take_while(|(t, _)| *t >= from) {
            lo = lo.min(m);
            hi = hi.max(m);
        }
        let range = hi - lo;
        if range >= STALL_SWING_FLOORS * self.cfg.min_swing_mps2 && STALL_HEIGHT_RATIO * range < h {
            self.typical_swing = range;
            self.typical_t_s = Some(t_s);
            self.stats.swing_resets += 1;
        }
        // Look again after another step period.
        self.last_turn_t_s = t_s;
    }

    fn offer_peak(&mut self, peak: Peak) -> Option<StepEvent> {
        let threshold = self.swing_threshold();
        // Every peak above the fixed floor updates the typical swing, weighted by the time since the last
        // update, so the threshold follows the current motion: after vigorous handling (IPIN logs start with
        // it) gentle walking steps pull it back down within a few seconds instead of being locked out.
        if peak.swing >= self.cfg.min_swing_mps2 {
            let w = match self.typical_t_s {
                None => 1.0,
                Some(t) => 1.0 - (-(peak.t_s - t).max(0.0) / self.cfg.swing_window_s).exp(),
            };
            // One peak far above the typical swing (a shock, a knock) may not set the threshold for what
            // follows: it counts as at most SWING_CAP_RATIO typical swings. The first peak has nothing to
            // compare with and sets the typical swing alone.
            let cap = match self.typical_t_s {
                None => f64::INFINITY,
                Some(_) => SWING_CAP_RATIO * self.typical_swing.max(SWING_CAP_FLOORS * self.cfg.min_swing_mps2),
            };
            if peak.swing > cap {
                self.stats.capped_peaks += 1;
            }
            self.typical_swing += w * (peak.swing.min(cap) - self.typical_swing);
            self.typical_t_s = Some(peak.t_s);
        }
        if peak.swing < threshold {
            self.stats.rejected_small += 1;
            return None;
        }
        self.stats.peaks += 1;
        if let Some(p) = self.pending {
            if peak.t_s - p.t_s < self.cfg.min_step_period_s {
                // Two peaks faster than a human step: one step, the stronger peak marks it.
                self.stats.merged_too_fast += 1;
                if peak.value > p.value {
                    self.pending = Some(Peak { swing: peak.swing.max(p.swing), ..peak });
                }
                return None;
            }
            let out = self.emit_pending();
            self.pending = Some(peak);
            return out;
        }
        if self.last_step_t_s.is_some_and(|t| peak.t_s - t < self.cfg.min_step_period_s) {
            self.stats.merged_too_fast += 1;
            return None;
        }
        self.pending = Some(peak);
        None
    }

    fn emit_pending(&mut self) -> Option<StepEvent> {
        let p = self.pending.take()?;
        let (period_s, first_of_bout) = match self.last_step_t_s {
            Some(t) if p.t_s - t <= self.cfg.max_step_period_s => (p.t_s - t, false),
            _ => (self.cfg.first_step_period_s, true),
        };
        let from = p.t_s - period_s;
        let (mut n, mut sum, mut sum2) = (0.0_f64, 0.0_f64, 0.0_f64);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(t, m) in self.buffer.iter().filter(|(t, _)| *t > from && *t <= p.t_s) {
            let _ = t;
            n += 1.0;
            sum += m;
            sum2 += m * m;
            lo = lo.min(m);
            hi = hi.max(m);
        }
        let (var, swing) = if n >= 2.0 {
            let mean = sum / n;
            ((sum2 / n - mean * mean).max(0.0), hi - lo)
        } else {
            (0.0, p.swing)
        };
        self.last_step_t_s = Some(p.t_s);
        Some(StepEvent {
            t_s: p.t_s,
            period_s,
            f_hz: 1.0 / period_s,
            accel_var_m2s4: var,
            swing_mps2: swing,
            first_of_bout,
        })
    }

    /// Ends the stream: returns every confirmed step not yet returned, in order, including the step still
    /// waiting for its peak to be confirmed; a bout still shorter than `min_bout_steps` is dropped.
    pub fn finish(&mut self) -> Vec<StepEvent> {
        if let Some(ev) = self.emit_pending() {
            self.admit(ev);
        }
        self.drop_held_bout();
        self.ready.drain(..).collect()
    }
}

/// Detects every step of an accelerometer stream (the streaming detector run to the end).
pub fn detect_steps(accel: &Vec3Series, cfg: &PdrConfig) -> (Vec<StepEvent>, StepStats) {
    let mut det = StepDetector::new(cfg);
    let mut steps = Vec::with_capacity(accel.len() / 20);
    for (t, a) in accel.t_s.iter().zip(&accel.xyz) {
        if let Some(s) = det.push(*t, *a) {
            steps.push(s);
        }
    }
    steps.extend(det.finish());
    (steps, det.stats())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::Config;

    /// A tiny deterministic generator (xorshift64*) for seeded noise in tests.
    pub struct Rng(pub u64);
    impl Rng {
        pub fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64) / ((1u64 << 53) as f64)
        }
        pub fn normal(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    /// How the phone is carried in a synthetic walk.
    #[derive(Clone, Copy)]
    pub enum Carry {
        /// Held flat in front: gravity on z, one impact per step.
        InFront,
        /// Swinging in the hand: a pendulum at the stride frequency adds a centripetal pull at the bottom of
        /// each swing (twice per stride) and tilts gravity across the axes.
        Swinging,
        /// In a trouser pocket: the impacts of the pocket leg are much stronger than those of the other leg.
        Pocket,
    }

    /// Accelerometer samples of a walk with steps at the given times (gravity plus a per-step impact
    /// pulse), at `rate_hz`, with seeded white noise. Returns the series.
    pub fn synth_accel(step_times: &[f64], t_end_s: f64, rate_hz: f64, carry: Carry, seed: u64) -> Vec3Series {
        let g = crate::units::STANDARD_GRAVITY_MPS2;
        let mut rng = Rng(seed | 1);
        let mut out = Vec3Series::default();
        let n = (t_end_s * rate_hz) as usize;
        for i in 0..n {
            let t = i as f64 / rate_hz;
            // Each step is a smooth impact pulse followed by an unloading dip (about 0.3 s wide).
            let mut vert = 0.0;
            for (k, ts) in step_times.iter().enumerate() {
                let d = t - ts;
                if d.abs() < 0.6 {
                    let gain = match carry {
                        Carry::Pocket if k % 2 == 1 => 0.5,
                        _ => 1.0,
                    };
                    vert += gain * (3.0 * (-(d / 0.07).powi(2)).exp() - 1.4 * (-((d - 0.18) / 0.1).powi(2)).exp());
                }
            }
            let noise = [0.15 * rng.normal(), 0.15 * rng.normal(), 0.15 * rng.normal()];
            let xyz = match carry {
                Carry::InFront | Carry::Pocket => [noise[0], noise[1], g + vert + noise[2]],
                Carry::Swinging => {
                    // Arm angle swings +-35 deg at half the step rate; centripetal acceleration peaks at the
                    // bottom of the swing, i.e. twice per stride.
                    let f_stride = 0.5 / 0.55;
                    // The arm swings only while walking.
                    let walking =
                        step_times.first().zip(step_times.last()).is_some_and(|(a, b)| t > a - 0.3 && t < b + 0.3);
                    let amp = if walking { 0.6 } else { 0.0 };
                    let theta = amp * (std::f64::consts::TAU * f_stride * t).sin();
                    let omega = amp * std::f64::consts::TAU * f_stride * (std::f64::consts::TAU * f_stride * t).cos();
                    let radial = 0.6 * omega * omega;
                    let f_up = g + vert;
                    [noise[0], -(f_up * theta.cos() + radial) + noise[1], f_up * theta.sin() + noise[2]]
                }
            };
            out.push(t, xyz);
        }
        out
    }

    pub fn regular_steps(t0: f64, period: f64, count: usize) -> Vec<f64> {
        (0..count).map(|k| t0 + k as f64 * period).collect()
    }

    fn cfg() -> PdrConfig {
        Config::default().pdr
    }

    fn count_matches(detected: &[StepEvent], truth: &[f64], tol_s: f64) -> usize {
        truth.iter().filter(|t| detected.iter().any(|d| (d.t_s - *t).abs() < tol_s)).count()
    }

    #[test]
    fn counts_every_step_of_a_handheld_walk() {
        let truth = regular_steps(2.0, 0.55, 60);
        let acc = synth_accel(&truth, 40.0, 50.0, Carry::InFront, 7);
        let (steps, stats) = detect_steps(&acc, &cfg());
        assert_eq!(steps.len(), 60, "{stats:?}");
        assert_eq!(count_matches(&steps, &truth, 0.15), 60);
        assert_eq!(stats.bouts, 1);
        assert!(steps[0].first_of_bout && !steps[1].first_of_bout);
        // Frequency of (2-8): 1 / 0.55 s within timing jitter.
        for s in &steps[1..] {
            assert!((s.f_hz - 1.0 / 0.55).abs() < 0.15, "{s:?}");
            assert!(s.accel_var_m2s4 > 0.1 && s.swing_mps2 > 1.0, "{s:?}");
        }
    }

    #[test]
    fn counts_steps_of_a_swinging_and_a_pocketed_phone() {
        let truth = regular_steps(1.0, 0.55, 50);
        for (carry, seed) in [(Carry::Swinging, 3), (Carry::Pocket, 5)] {
            let acc = synth_accel(&truth, 30.0, 100.0, carry, seed);
            let (steps, stats) = detect_steps(&acc, &cfg());
            let hit = count_matches(&steps, &truth, 0.2);
            assert!(hit >= 48 && steps.len() <= 52, "hit {hit} of 50, detected {}: {stats:?}", steps.len());
        }
    }

    #[test]
    fn standing_still_gives_no_steps() {
        let acc = synth_accel(&[], 30.0, 50.0, Carry::InFront, 11);
        let (steps, stats) = detect_steps(&acc, &cfg());
        assert!(steps.is_empty(), "{stats:?}");
        assert_eq!(stats.samples, 1500);
    }

    #[test]
    fn shaking_faster_than_walking_is_merged_and_reported() {
        // A phone vibrating at 6 Hz with a large amplitude: peaks come faster than any human step.
        let g = crate::units::STANDARD_GRAVITY_MPS2;
        let mut acc = Vec3Series::default();
        for i in 0..1000 {
            let t = i as f64 / 100.0;
            acc.push(t, [0.0, 0.0, g + 6.0 * (std::f64::consts::TAU * 6.0 * t).sin()]);
        }
        let (steps, stats) = detect_steps(&acc, &cfg());
        let max_steps = (10.0 / cfg().min_step_period_s) as usize + 1;
        assert!(steps.len() <= max_steps, "{} steps", steps.len());
        assert!(steps.windows(2).all(|w| w[1].t_s - w[0].t_s >= cfg().min_step_period_s - 1e-9));
        assert!(stats.merged_too_fast > 0, "{stats:?}");
    }

    #[test]
    fn two_bouts_separated_by_standing() {
        let mut truth = regular_steps(1.0, 0.5, 20);
        truth.extend(regular_steps(20.0, 0.6, 20));
        let acc = synth_accel(&truth, 35.0, 50.0, Carry::InFront, 13);
        let (steps, stats) = detect_steps(&acc, &cfg());
        assert_eq!(steps.len(), 40, "{stats:?}");
        assert_eq!(stats.bouts, 2);
        assert!(steps[20].first_of_bout);
        assert!((steps[21].f_hz - 1.0 / 0.6).abs() < 0.2);
    }

    #[test]
    fn isolated_steps_while_standing_are_dropped_and_counted() {
        // A walk, then 30 s at a turning point with four isolated shuffles 5 s apart, then the walk back.
        let mut truth = regular_steps(1.0, 0.55, 20);
        let shuffles = [16.0, 21.0, 26.0, 31.0];
        truth.extend(shuffles);
        truth.extend(regular_steps(40.0, 0.55, 20));
        let acc = synth_accel(&truth, 55.0, 50.0, Carry::InFront, 19);
        let (steps, stats) = detect_steps(&acc, &cfg());
        assert_eq!(steps.len(), 40, "{stats:?}");
        assert!(steps.iter().all(|s| shuffles.iter().all(|t| (s.t_s - t).abs() > 0.5)));
        assert_eq!((stats.bouts, stats.short_bouts, stats.short_bout_steps, stats.steps), (2, 4, 4, 40));
        assert!(steps[20].first_of_bout && !steps[21].first_of_bout);

        // With min_bout_steps = 1 every peak is a step again; with 3, a bout of two is dropped too.
        let every = PdrConfig { min_bout_steps: 1, ..cfg() };
        assert_eq!(detect_steps(&acc, &every).0.len(), 44);
        let mut pairs = regular_steps(1.0, 0.55, 10);
        pairs.extend([10.0, 10.55]);
        pairs.extend(regular_steps(15.0, 0.55, 10));
        let acc = synth_accel(&pairs, 25.0, 50.0, Carry::InFront, 23);
        let three = PdrConfig { min_bout_steps: 3, ..cfg() };
        let (steps, stats) = detect_steps(&acc, &three);
        assert_eq!((steps.len(), stats.short_bouts, stats.short_bout_steps), (20, 1, 2), "{stats:?}");
        assert_eq!(detect_steps(&acc, &cfg()).0.len(), 22, "a bout of two counts with the default of 2");
    }

    #[test]
    fn a_second_step_just_inside_the_longest_period_still_makes_a_bout() {
        // The second step comes 1.40-1.49 s after the first (max_step_period_s = 1.5): the peak is confirmed
        // only a little after its own time, and the held first step must still be there to join it.
        for gap in [1.40, 1.45, 1.47, 1.48, 1.49] {
            let mut truth = vec![1.0];
            truth.extend(regular_steps(1.0 + gap, 0.6, 10));
            let acc = synth_accel(&truth, 10.0, 50.0, Carry::InFront, 31);
            let (steps, stats) = detect_steps(&acc, &cfg());
            assert_eq!(steps.len(), 11, "gap {gap}: {stats:?}");
            assert_eq!((stats.bouts, stats.short_bouts), (1, 0), "gap {gap}");
            assert!(steps[0].first_of_bout && steps[1..].iter().all(|s| !s.first_of_bout), "gap {gap}");
        }
    }

    #[test]
    fn a_confirmed_bout_releases_its_held_steps_in_order_one_per_sample() {
        let truth = regular_steps(1.0, 0.55, 12);
        let acc = synth_accel(&truth, 10.0, 50.0, Carry::InFront, 29);
        let cfg = PdrConfig { min_bout_steps: 4, ..cfg() };
        let mut det = StepDetector::new(&cfg);
        let mut out = Vec::new();
        for (t, a) in acc.t_s.iter().zip(&acc.xyz) {
            if let Some(s) = det.push(*t, *a) {
                out.push((*t, s));
            }
        }
        out.extend(det.finish().into_iter().map(|s| (f64::INFINITY, s)));
        assert_eq!(out.len(), 12);
        assert!(out.windows(2).all(|w| w[1].1.t_s > w[0].1.t_s && w[1].0 > w[0].0));
        // The first step waits for the fourth: it comes out after the fourth peak.
        assert!(out[0].0 > truth[3], "released at {} s", out[0].0);
    }

    #[test]
    fn one_huge_sample_does_not_stop_step_detection() {
        // Issue 18, defect 1: one accelerometer sample of 1e5 m/s^2 used to set the swing estimate so high that
        // no later step passed the hysteresis. The detector must drop it and count every later step.
        let truth = regular_steps(1.0, 0.55, 100);
        let clean = synth_accel(&truth, 60.0, 50.0, Carry::InFront, 41);
        let (clean_steps, _) = detect_steps(&clean, &cfg());
        assert_eq!(clean_steps.len(), 100);
        for (spike, k) in [(1e5, 500), (-1e5, 500), (150.0, 500), (1e5, 2000)] {
            let mut acc = clean.clone();
            acc.xyz[k][2] = spike;
            let (steps, stats) = detect_steps(&acc, &cfg());
            assert_eq!(steps.len(), 100, "spike {spike} at sample {k}: {stats:?}");
            assert_eq!(stats.implausible_samples, 1, "spike {spike}");
            // The same steps, at most one sample (20 ms) apart where the dropped sample was.
            assert!(steps.iter().zip(&clean_steps).all(|(a, b)| (a.t_s - b.t_s).abs() < 0.021), "spike {spike}");
        }
    }

    #[test]
    fn the_swing_estimate_recovers_after_a_violent_shock() {
        // A real shock (the phone knocked against a door frame): 0.2 s at 15 g, ten samples, so not one
        // implausible sample. It may cost the steps around it, not the rest of the walk.
        let truth = regular_steps(1.0, 0.55, 100);
        let mut acc = synth_accel(&truth, 60.0, 50.0, Carry::InFront, 43);
        for x in acc.xyz.iter_mut().skip(600).take(10) {
            x[2] += 150.0;
        }
        let (steps, stats) = detect_steps(&acc, &cfg());
        let after = steps.iter().filter(|s| s.t_s > 16.0).count();
        let truth_after = truth.iter().filter(|t| **t > 16.0).count();
        assert!(
            after + 2 >= truth_after && after <= truth_after,
            "{after} of {truth_after} after the shock: {stats:?}"
        );
        assert_eq!(stats.capped_peaks, 1, "{stats:?}");
    }

    #[test]
    fn the_swing_estimate_recovers_after_seconds_of_violent_shaking() {
        // 3 s of shaking at +-12 g and 3 Hz (the phone tumbling in a bag), then walking: each shaking peak
        // is capped, but together they lift the typical swing far above walking steps. With no turn of the
        // hysteresis for two step periods while the walk moves, the typical swing is reset and steps count.
        let truth = regular_steps(16.0, 0.55, 60);
        let mut acc = synth_accel(&truth, 50.0, 50.0, Carry::InFront, 47);
        for (t, x) in acc.t_s.iter().zip(acc.xyz.iter_mut()) {
            if (10.0..13.0).contains(t) {
                x[2] += 120.0 * (std::f64::consts::TAU * 3.0 * t).sin();
            }
        }
        let (steps, stats) = detect_steps(&acc, &cfg());
        let walked = steps.iter().filter(|s| s.t_s > 15.0).count();
        assert!(walked + 4 >= 60 && walked <= 60, "{walked} of 60 steps after the shaking: {stats:?}");
        assert!(stats.swing_resets >= 1, "{stats:?}");
    }

    #[test]
    fn bad_samples_and_gaps_are_counted_not_fatal() {
        let truth = regular_steps(1.0, 0.55, 20);
        let mut acc = synth_accel(&truth, 15.0, 50.0, Carry::InFront, 17);
        acc.xyz[100][2] = f64::NAN;
        acc.t_s[200] = acc.t_s[199] - 1.0;
        // A 3 s hole.
        for t in acc.t_s.iter_mut().skip(400) {
            *t += 3.0;
        }
        let (steps, stats) = detect_steps(&acc, &cfg());
        assert_eq!(stats.skipped_samples, 2);
        assert_eq!(stats.gaps, 1);
        assert!(steps.iter().all(|s| s.t_s.is_finite() && s.f_hz.is_finite() && s.accel_var_m2s4.is_finite()));
        assert!(steps.len() >= 17, "{}", steps.len());
    }
}
