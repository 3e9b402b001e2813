//! The plausibility checks of [`indoornav_core::plausibility`] applied to streams as the readers collect
//! them: time in file order (where a concatenated or restarted log shows as time going back, and where line
//! numbers are known for strict errors), values in time order after sorting.

use indoornav_core::config::ReaderConfig;
use indoornav_core::plausibility::{Reason, TimeCheck, TimeLimits, TimeVerdict, ValueCheck, ValueLimits, Verdict};
use indoornav_core::recording::ReadStats;

use crate::error::ReadError;

/// A time that breaks the stream's order: the line, the field and why, for a strict error.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TimeFault {
    pub line: u64,
    pub field: String,
    pub reason: String,
}

impl TimeFault {
    pub fn into_error(self, path: &std::path::Path) -> ReadError {
        ReadError::Malformed { path: path.to_path_buf(), line: self.line, field: self.field, reason: self.reason }
    }
}

/// Keeps the fault with the smallest line.
pub(crate) fn earliest(a: Option<TimeFault>, b: Option<TimeFault>) -> Option<TimeFault> {
    match (a, b) {
        (Some(a), Some(b)) => Some(if b.line < a.line { b } else { a }),
        (a, b) => a.or(b),
    }
}

/// Time limits of a sensor stream from the `[reader]` configuration.
pub(crate) fn sensor_limits(cfg: &ReaderConfig) -> TimeLimits {
    TimeLimits::sensor(cfg.max_time_back_s, cfg.max_sensor_step_s, cfg.sensor_gap_s)
}

/// Time limits of an event stream (WiFi, BLE, truth) from the `[reader]` configuration.
pub(crate) fn event_limits(cfg: &ReaderConfig) -> TimeLimits {
    TimeLimits::events(cfg.max_time_back_s, cfg.max_event_step_s)
}

/// Judges the times of one stream in file order. `times[i]` (seconds, any origin) was read from line
/// `lines[i]`; `what` names the stream's records in messages (`TYPE_ACCELEROMETER`) and `field(i)` the time
/// field of record `i` (`TYPE_ACCELEROMETER.time_ms`). Returns a verdict per record (`Keep`, or `Drop` with
/// `time_backwards` / `time_jump`) and the first fault by line. Gaps are not judged here: in file order a few
/// reordered lines would look like one; [`count_gaps`] counts them on the sorted stream.
pub(crate) fn judge_times(
    what: &str,
    field: &dyn Fn(usize) -> String,
    times: &[f64],
    lines: &[u64],
    limits: TimeLimits,
) -> (Vec<Verdict>, Option<TimeFault>) {
    let mut check = TimeCheck::new(limits);
    let mut out = vec![Verdict::Keep; times.len()];
    let mut fault: Option<TimeFault> = None;
    // The record held as a possible jump, with the stream's latest time before it.
    let mut held: Option<(usize, f64)> = None;
    let mut accepted_any = false;
    let jump = |out: &mut [Verdict], fault: &mut Option<TimeFault>, (h, before): (usize, f64), ends: bool| {
        out[h] = Verdict::Drop(Reason::TimeJump);
        let then = if ends { "no later record follows" } else { "the next one comes back" };
        let f = TimeFault {
            line: lines[h],
            field: field(h),
            reason: format!(
                "time jumps {:.2} s ahead of the latest {what} record and {then} (a wrong timestamp; more than \
                 the {} s a stream may step)",
                times[h] - before,
                limits.max_step_s
            ),
        };
        *fault = earliest(fault.take(), Some(f));
    };
    // A stream without a known start takes its time origin from its first record, so a first record with a
    // wrong timestamp far ahead would make every later one look as if it went back. When the next two agree
    // with each other and go back from it, the first is the wrong one: it is dropped and named, and the check
    // starts from the second.
    let first_wrong = limits.start_s.is_none() && first_time_disagrees(times, limits);
    if first_wrong {
        out[0] = Verdict::Drop(Reason::TimeJump);
        let reason = format!(
            "the stream's first time is {:.2} s ahead of the next two {what} records, which agree with each other \
             (a wrong timestamp; more than the {} s lines may be out of order)",
            times[0] - times[1],
            limits.max_back_s
        );
        fault = Some(TimeFault { line: lines[0], field: field(0), reason });
    }
    for (i, &t) in times.iter().enumerate().skip(usize::from(first_wrong)) {
        let latest = check.latest_s();
        match check.check(t) {
            TimeVerdict::Keep | TimeVerdict::Gap => {
                if let Some(h) = held.take() {
                    jump(&mut out, &mut fault, h, false);
                }
                accepted_any = true;
            }
            TimeVerdict::Resumed => {
                // The held record opened a real gap: keep it (it was marked as kept) and this one.
                held = None;
            }
            TimeVerdict::Jump => {
                if let Some(h) = held.take() {
                    jump(&mut out, &mut fault, h, false);
                }
                held = Some((i, latest.unwrap_or(t)));
            }
            TimeVerdict::Backwards => {
                out[i] = Verdict::Drop(Reason::TimeBackwards);
                let latest = latest.unwrap_or(t);
                let reason = if accepted_any {
                    format!(
                        "time goes back {:.2} s behind the latest {what} record (more than the {} s lines may be \
                         out of order: a concatenated or restarted log?)",
                        latest - t,
                        limits.max_back_s
                    )
                } else {
                    format!("time is {:.2} s before the start of the recording", latest - t)
                };
                fault = earliest(fault, Some(TimeFault { line: lines[i], field: field(i), reason }));
            }
            TimeVerdict::NotFinite => {
                out[i] = Verdict::Drop(Reason::NotFinite);
                let reason = "the time is not finite".to_string();
                fault = earliest(fault, Some(TimeFault { line: lines[i], field: field(i), reason }));
            }
        }
    }
    if let Some(h) = held {
        jump(&mut out, &mut fault, h, true);
    }
    (out, fault)
}

/// The first of a stream's times is off: the second goes back from it by more than lines may be out of order,
/// while the second and third are within a step of each other. (A first time far *behind* the rest cannot be
/// told from a gap after the first sample, and is left to the check.)
fn first_time_disagrees(times: &[f64], limits: TimeLimits) -> bool {
    let [t0, t1, t2] = match times {
        [a, b, c, ..] => [*a, *b, *c],
        _ => return false,
    };
    let within = |from: f64, to: f64| to - from <= limits.max_step_s && from - to <= limits.max_back_s;
    [t0, t1, t2].iter().all(|t| t.is_finite()) && t1 < t0 - limits.max_back_s && within(t1, t2)
}

/// Counts the holes longer than `gap_s` in a time-sorted sensor stream (`gap`; nothing is dropped).
pub(crate) fn count_gaps(stream: &str, t_s: &[f64], gap_s: f64, stats: &mut ReadStats) {
    let n = t_s.windows(2).filter(|w| w[1] - w[0] > gap_s).count() as u64;
    stats.add_plausibility(stream, Reason::Gap, n);
}

/// Merges two verdicts on one record: the first drop wins, then the first flag.
pub(crate) fn both(a: Verdict, b: Verdict) -> Verdict {
    match (a, b) {
        (Verdict::Drop(_), _) => a,
        (_, Verdict::Drop(_)) => b,
        (Verdict::Flag(_), _) => a,
        _ => b,
    }
}

/// Counts the verdicts of a stream into `stats` and returns the keep mask.
pub(crate) fn tally(stream: &str, verdicts: &[Verdict], stats: &mut ReadStats) -> Vec<bool> {
    let mut counts = indoornav_core::plausibility::ReasonCounts::default();
    for v in verdicts {
        counts.add(*v);
    }
    for (r, n) in counts.iter() {
        stats.add_plausibility(stream, r, n);
    }
    verdicts.iter().map(|v| v.keeps()).collect()
}

/// Keeps the elements whose mask is true.
pub(crate) fn retain_mask<T>(v: &mut Vec<T>, keep: &[bool]) {
    if keep.iter().all(|k| *k) {
        return;
    }
    let mut i = 0;
    v.retain(|_| {
        let k = keep.get(i).copied().unwrap_or(true);
        i += 1;
        k
    });
}

/// Judges the values of a time-sorted stream: `sample(i)` gives the time and value of element `i`.
pub(crate) fn judge_values(n: usize, limits: ValueLimits, sample: impl Fn(usize) -> (f64, [f64; 3])) -> Vec<Verdict> {
    let mut check = ValueCheck::new(limits);
    (0..n)
        .map(|i| {
            let (t, v) = sample(i);
            check.check(t, v)
        })
        .collect()
}
