//! The measured profile (thesis 4.2.2, 4.4): the magnetic features of the last N steps, resampled along the
//! dead-reckoned distance at the map's RP spacing and made difference-from-first-sample (4-5).
//!
//! [`ProfileBuffer`] is streaming: push magnetometer features with the dead-reckoned distance at which they
//! were measured (or with their time, and the buffer interpolates the distance between steps at constant
//! speed, the same assumption the walk survey makes, 4.2.1), mark step boundaries, and ask for the current
//! profile at any time. It keeps only the samples of the last N steps.

use std::collections::VecDeque;

use super::features::MagFeatures;
use super::MagneticConfig;
use crate::error::{Error, Result};
use crate::qc::Reason;

/// Whether profiles are compared as differences from their first sample (4-5) or as raw intensities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProfileMode {
    /// Every feature minus its value at the profile's first point (4-5): a constant offset cancels.
    Difference,
    /// The intensities as measured.
    Raw,
    /// Every feature minus its mean over the profile: a constant offset cancels as with 4-5, but the
    /// reference is the average of all points instead of one noisy first sample.
    Mean,
}

impl ProfileMode {
    /// Stable name (`difference`, `raw`), as in the config.
    pub fn name(self) -> &'static str {
        match self {
            ProfileMode::Difference => "difference",
            ProfileMode::Raw => "raw",
            ProfileMode::Mean => "mean",
        }
    }
}

/// Level-1 features of a profile (4.3.3), over the total intensity B of its resampled points.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Level1Features {
    /// max(B) - min(B), microtesla.
    pub b_range_ut: f64,
    /// Standard deviation of B, microtesla.
    pub b_std_ut: f64,
}

impl Level1Features {
    /// Range and (population) standard deviation of a sequence of B values; zeros for an empty one.
    pub fn of_b(b_ut: impl Iterator<Item = f64> + Clone) -> Self {
        let (mut lo, mut hi, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for b in b_ut.clone() {
            lo = lo.min(b);
            hi = hi.max(b);
            sum += b;
            n += 1;
        }
        if n == 0 {
            return Level1Features::default();
        }
        let mean = sum / n as f64;
        let var = b_ut.map(|b| (b - mean) * (b - mean)).sum::<f64>() / n as f64;
        Level1Features { b_range_ut: hi - lo, b_std_ut: var.sqrt() }
    }
}

/// A measured profile, ready to match.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredProfile {
    /// `points * 3` values `[B, B_D, B_H]` per point in walking order, microtesla, `spacing_m` apart along
    /// the dead-reckoned distance, the last point at the current position. Differenced (4-5) or raw per
    /// `mode`. Empty when `fault` is a data fault that prevented resampling.
    pub values: Vec<f64>,
    /// How `values` were made.
    pub mode: ProfileMode,
    /// Spacing of the points, metres.
    pub spacing_m: f64,
    /// Steps the profile spans.
    pub steps: usize,
    /// Dead-reckoned distance at the last point, metres.
    pub end_distance_m: f64,
    /// Level-1 features of the raw B (zeros when the profile could not be resampled).
    pub level1: Level1Features,
    /// Longest stretch without a magnetometer sample inside the profile, metres (infinite when none).
    pub max_gap_m: f64,
    /// Samples inside the profile's span that read above `magnetic.max_field_ut`.
    pub saturated_count: usize,
    /// Why this profile must not be matched, when it must not: a data fault (not enough steps, gap,
    /// saturation, stuck sensor, too short). Level 1 is judged separately by [`super::level1_check`].
    pub fault: Option<Reason>,
    /// Dead-reckoned shape of the profile, when every step in it came with a walking heading: the turn
    /// from the chord of its first half to the chord of its second half (clockwise positive, radians).
    /// Rotation-invariant, so only the gyro's short-term heading changes enter, not the absolute heading.
    pub turn_rad: Option<f64>,
    /// Walking direction at the end of the profile (the chord of its last third, clockwise from north,
    /// radians), when every step came with a heading. Only as good as the absolute heading it came from.
    pub end_heading_rad: Option<f64>,
}

impl Default for MeasuredProfile {
    fn default() -> Self {
        MeasuredProfile {
            values: Vec::new(),
            mode: ProfileMode::Difference,
            spacing_m: 0.1,
            steps: 0,
            end_distance_m: 0.0,
            level1: Level1Features::default(),
            max_gap_m: f64::INFINITY,
            saturated_count: 0,
            fault: Some(Reason::NotEnoughSteps),
            turn_rad: None,
            end_heading_rad: None,
        }
    }
}

impl MeasuredProfile {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.values.len() / 3
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Profile length, metres: (points - 1) * spacing.
    pub fn length_m(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.spacing_m
    }

    /// A profile from features already resampled at `spacing_m` (raw intensities in walking order, e.g. from
    /// a survey path or a test). Computes level 1 and the stuck-sensor test, and differences per `mode`.
    pub fn from_resampled(
        raw: &[MagFeatures],
        spacing_m: f64,
        mode: ProfileMode,
        cfg: &MagneticConfig,
    ) -> Result<Self> {
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(Error::invalid("profile spacing", format!("must be a positive distance, got {spacing_m}")));
        }
        if let Some(i) = raw.iter().position(|f| !f.is_finite()) {
            return Err(Error::invalid("profile", format!("point {i} is not finite: {:?}", raw[i])));
        }
        let mut p = MeasuredProfile {
            values: raw.iter().flat_map(|f| f.to_array()).collect(),
            mode,
            spacing_m,
            steps: 0,
            end_distance_m: raw.len().saturating_sub(1) as f64 * spacing_m,
            level1: Level1Features::default(),
            max_gap_m: spacing_m,
            saturated_count: raw.iter().filter(|f| f.b_ut > cfg.max_field_ut).count(),
            fault: None,
            turn_rad: None,
            end_heading_rad: None,
        };
        if p.saturated_count > 0 {
            p.fault = Some(Reason::SaturatedMagnetometer);
        } else if p.len() < 2 || p.length_m() < cfg.min_profile_length_m {
            p.fault = Some(Reason::ProfileTooShort);
        }
        finish(&mut p, cfg.max_stuck_std_ut);
        Ok(p)
    }
}

#[derive(Clone, Copy, Debug)]
struct Sample {
    distance_m: f64,
    features: [f64; 3],
    saturated: bool,
}

/// Streaming builder of the measured profile. See the module documentation.
#[derive(Clone, Debug)]
pub struct ProfileBuffer {
    steps_wanted: usize,
    spacing_m: f64,
    mode: ProfileMode,
    min_length_m: f64,
    max_gap_m: f64,
    min_field_ut: f64,
    max_field_ut: f64,
    stuck_std_ut: f64,
    samples: VecDeque<Sample>,
    /// Distances of the last `steps_wanted + 1` step boundaries.
    steps: VecDeque<f64>,
    /// Walking heading of the step ending at each of those boundaries, when it was given.
    headings: VecDeque<Option<f64>>,
    step_total: usize,
    dropped_missing: usize,
    /// Timed front end: samples waiting for the step that gives them a distance, and the last step.
    pending: VecDeque<(f64, MagFeatures)>,
    last_step: Option<(f64, f64)>,
    last_sample_t_s: f64,
}

impl ProfileBuffer {
    /// An empty buffer configured by `[magnetic]`.
    pub fn new(cfg: &MagneticConfig) -> Result<Self> {
        Ok(ProfileBuffer {
            steps_wanted: cfg.profile_length_steps,
            spacing_m: cfg.profile_spacing_m,
            mode: cfg.profile_mode()?,
            min_length_m: cfg.min_profile_length_m,
            max_gap_m: cfg.max_sample_gap_m,
            min_field_ut: cfg.min_field_ut,
            max_field_ut: cfg.max_field_ut,
            stuck_std_ut: cfg.max_stuck_std_ut,
            samples: VecDeque::new(),
            steps: VecDeque::new(),
            headings: VecDeque::new(),
            step_total: 0,
            dropped_missing: 0,
            pending: VecDeque::new(),
            last_step: None,
            last_sample_t_s: f64::NEG_INFINITY,
        })
    }

    /// Forgets everything (a new walk, or after a long stop).
    pub fn reset(&mut self) {
        self.samples.clear();
        self.steps.clear();
        self.headings.clear();
        self.step_total = 0;
        self.dropped_missing = 0;
        self.pending.clear();
        self.last_step = None;
        self.last_sample_t_s = f64::NEG_INFINITY;
    }

    /// Step boundaries marked so far.
    pub fn step_count(&self) -> usize {
        self.step_total
    }

    /// Samples dropped as missing (|B| below `magnetic.min_field_ut`).
    pub fn dropped_missing_count(&self) -> usize {
        self.dropped_missing
    }

    /// Adds features measured at the dead-reckoned distance `distance_m` (non-decreasing).
    pub fn push(&mut self, distance_m: f64, features: MagFeatures) -> Result<()> {
        if !distance_m.is_finite() {
            return Err(Error::invalid("magnetic profile sample", format!("distance is not finite: {distance_m}")));
        }
        if !features.is_finite() {
            return Err(Error::invalid("magnetic profile sample", format!("features are not finite: {features:?}")));
        }
        if let Some(last) = self.samples.back() {
            if distance_m < last.distance_m {
                return Err(Error::invalid(
                    "magnetic profile sample",
                    format!("distance {distance_m} m goes back from {} m", last.distance_m),
                ));
            }
        }
        if features.b_ut < self.min_field_ut {
            self.dropped_missing += 1;
            return Ok(());
        }
        self.samples.push_back(Sample {
            distance_m,
            features: features.to_array(),
            saturated: features.b_ut > self.max_field_ut,
        });
        Ok(())
    }

    /// Marks a step boundary at the dead-reckoned distance `distance_m` (non-decreasing).
    pub fn mark_step(&mut self, distance_m: f64) -> Result<()> {
        self.mark_step_inner(distance_m, None)
    }

    /// [`ProfileBuffer::mark_step`] with the walking heading of the step that ends here (clockwise from
    /// north, radians), which gives the profile its dead-reckoned shape ([`MeasuredProfile::turn_rad`]).
    pub fn mark_step_heading(&mut self, distance_m: f64, heading_rad: f64) -> Result<()> {
        if !heading_rad.is_finite() {
            return Err(Error::invalid("step boundary", format!("heading is not finite: {heading_rad}")));
        }
        self.mark_step_inner(distance_m, Some(heading_rad))
    }

    fn mark_step_inner(&mut self, distance_m: f64, heading_rad: Option<f64>) -> Result<()> {
        if !distance_m.is_finite() {
            return Err(Error::invalid("step boundary", format!("distance is not finite: {distance_m}")));
        }
        if let Some(&last) = self.steps.back() {
            if distance_m < last {
                return Err(Error::invalid(
                    "step boundary",
                    format!("distance {distance_m} m goes back from {last} m"),
                ));
            }
        }
        self.steps.push_back(distance_m);
        self.headings.push_back(heading_rad);
        self.step_total += 1;
        while self.steps.len() > self.steps_wanted + 1 {
            self.steps.pop_front();
            self.headings.pop_front();
        }
        // Keep one sample at or before the window start so the first point can be interpolated.
        let start = self.steps[0];
        while self.samples.len() >= 2 && self.samples[1].distance_m <= start {
            self.samples.pop_front();
        }
        Ok(())
    }

    /// Adds features measured at time `t_s` (non-decreasing). Their distance is interpolated in time between
    /// the steps around them when the next step arrives ([`ProfileBuffer::step_timed`]); samples before the
    /// first step are dropped (no profile starts before it).
    pub fn push_timed(&mut self, t_s: f64, features: MagFeatures) -> Result<()> {
        if !t_s.is_finite() || t_s < self.last_sample_t_s {
            return Err(Error::invalid(
                "magnetic profile sample",
                format!("time {t_s} s is not finite or goes back from {} s", self.last_sample_t_s),
            ));
        }
        if !features.is_finite() {
            return Err(Error::invalid("magnetic profile sample", format!("features are not finite: {features:?}")));
        }
        self.last_sample_t_s = t_s;
        if self.last_step.is_some() {
            self.pending.push_back((t_s, features));
        }
        Ok(())
    }

    /// Marks a step at time `t_s` with cumulative dead-reckoned distance `distance_m`, and places the samples
    /// measured since the previous step along the distance at constant speed.
    pub fn step_timed(&mut self, t_s: f64, distance_m: f64) -> Result<()> {
        self.step_timed_inner(t_s, distance_m, None)
    }

    /// [`ProfileBuffer::step_timed`] with the walking heading of the step (clockwise from north, radians),
    /// for the profile's dead-reckoned shape.
    pub fn step_timed_heading(&mut self, t_s: f64, distance_m: f64, heading_rad: f64) -> Result<()> {
        if !heading_rad.is_finite() {
            return Err(Error::invalid("step", format!("heading is not finite: {heading_rad}")));
        }
        self.step_timed_inner(t_s, distance_m, Some(heading_rad))
    }

    fn step_timed_inner(&mut self, t_s: f64, distance_m: f64, heading_rad: Option<f64>) -> Result<()> {
        if !t_s.is_finite() || !distance_m.is_finite() {
            return Err(Error::invalid("step", format!("time {t_s} s or distance {distance_m} m is not finite")));
        }
        if let Some((t0, d0)) = self.last_step {
            if t_s < t0 || distance_m < d0 {
                return Err(Error::invalid("step", format!("time {t_s} s or distance {distance_m} m goes back")));
            }
            while let Some(&(t, f)) = self.pending.front() {
                if t > t_s {
                    break;
                }
                self.pending.pop_front();
                let frac = if t_s > t0 { ((t - t0) / (t_s - t0)).clamp(0.0, 1.0) } else { 1.0 };
                self.push(d0 + frac * (distance_m - d0), f)?;
            }
        }
        self.last_step = Some((t_s, distance_m));
        self.mark_step_inner(distance_m, heading_rad)
    }

    /// The profile of a walk given as features at dead-reckoned distances and the step boundaries (their
    /// distances), both in walking order: every sample and step boundary pushed in distance order, then the
    /// profile of the last `profile_length_steps` steps. Errors: the buffer's (distances going back, values
    /// not finite).
    pub fn profile_of_samples(
        cfg: &MagneticConfig,
        distance_m: &[f64],
        features: &[MagFeatures],
        step_distance_m: &[f64],
    ) -> Result<MeasuredProfile> {
        if distance_m.len() != features.len() {
            return Err(Error::invalid(
                "profile samples",
                format!("{} distances for {} features", distance_m.len(), features.len()),
            ));
        }
        let mut buf = ProfileBuffer::new(cfg)?;
        let mut k = 0;
        for (&d, &f) in distance_m.iter().zip(features) {
            while k < step_distance_m.len() && step_distance_m[k] <= d {
                buf.mark_step(step_distance_m[k])?;
                k += 1;
            }
            buf.push(d, f)?;
        }
        for &s in &step_distance_m[k..] {
            buf.mark_step(s)?;
        }
        let mut out = MeasuredProfile::default();
        buf.profile(&mut out);
        Ok(out)
    }

    /// Replays a walk through the buffer the way the engine does (every magnetometer sample by time, a step
    /// boundary at every step with its dead-reckoned distance and, when given, its walking heading) and
    /// returns the profile after each step, faults included. Errors: lengths that disagree; the buffer's.
    pub fn walk_profiles(
        cfg: &MagneticConfig,
        mag_t_s: &[f64],
        features: &[MagFeatures],
        step_t_s: &[f64],
        step_distance_m: &[f64],
        step_heading_rad: Option<&[f64]>,
    ) -> Result<Vec<MeasuredProfile>> {
        let headings_ok = step_heading_rad.is_none_or(|h| h.len() == step_t_s.len());
        if mag_t_s.len() != features.len() || step_t_s.len() != step_distance_m.len() || !headings_ok {
            return Err(Error::invalid(
                "walk profiles",
                format!(
                    "{} sample times for {} features; {} step times, {} distances, {} headings",
                    mag_t_s.len(),
                    features.len(),
                    step_t_s.len(),
                    step_distance_m.len(),
                    step_heading_rad.map_or(step_t_s.len(), |h| h.len())
                ),
            ));
        }
        let mut buf = ProfileBuffer::new(cfg)?;
        let mut out = Vec::with_capacity(step_t_s.len());
        let mut i = 0;
        for (k, (&ts, &d)) in step_t_s.iter().zip(step_distance_m).enumerate() {
            while i < mag_t_s.len() && mag_t_s[i] <= ts {
                buf.push_timed(mag_t_s[i], features[i])?;
                i += 1;
            }
            match step_heading_rad {
                Some(h) => buf.step_timed_heading(ts, d, h[k])?,
                None => buf.step_timed(ts, d)?,
            }
            let mut p = MeasuredProfile::default();
            buf.profile(&mut p);
            out.push(p);
        }
        Ok(out)
    }

    /// The profile of the last `profile_length_steps` steps, written into `out` (its buffers are reused).
    /// `out.fault` says when it must not be matched.
    pub fn profile(&self, out: &mut MeasuredProfile) {
        out.values.clear();
        out.mode = self.mode;
        out.spacing_m = self.spacing_m;
        out.steps = self.steps.len().saturating_sub(1);
        out.end_distance_m = self.steps.back().copied().unwrap_or(0.0);
        out.level1 = Level1Features::default();
        out.max_gap_m = f64::INFINITY;
        out.saturated_count = 0;
        out.fault = None;
        out.turn_rad = None;
        out.end_heading_rad = None;
        if self.steps.len() < self.steps_wanted + 1 {
            out.fault = Some(Reason::NotEnoughSteps);
            return;
        }
        let (s0, s1) = (self.steps[0], self.steps[self.steps.len() - 1]);
        if s1 - s0 < self.min_length_m.max(self.spacing_m) {
            out.fault = Some(Reason::ProfileTooShort);
            return;
        }
        // Saturated samples inside the span refuse the profile; the longest stretch between good samples
        // (and at the ends) must stay within the gap limit.
        let mut first_good = None;
        let mut last_good = None;
        let mut max_gap: f64 = 0.0;
        let mut prev_d = None;
        for s in &self.samples {
            if s.distance_m >= s0 && s.distance_m <= s1 && s.saturated {
                out.saturated_count += 1;
            }
            if s.saturated {
                continue;
            }
            if let Some(p) = prev_d {
                // Gap between consecutive good samples, counted only where it overlaps the profile.
                let lo = f64::max(p, s0);
                let hi = f64::min(s.distance_m, s1);
                if hi > lo {
                    max_gap = max_gap.max(s.distance_m - p);
                }
            }
            prev_d = Some(s.distance_m);
            first_good = first_good.or(Some(s.distance_m));
            last_good = Some(s.distance_m);
        }
        if out.saturated_count > 0 {
            out.fault = Some(Reason::SaturatedMagnetometer);
            return;
        }
        let (Some(first), Some(last)) = (first_good, last_good) else {
            out.fault = Some(Reason::MagnetometerGap);
            return;
        };
        // Uncovered stretches at the ends count as gaps too.
        max_gap = max_gap.max(first - s0).max(s1 - last);
        out.max_gap_m = max_gap;
        if max_gap > self.max_gap_m {
            out.fault = Some(Reason::MagnetometerGap);
            return;
        }
        // Points anchored at the end (the current position), `spacing` apart backwards; linear interpolation
        // between the good samples around each point, holding the nearest one beyond the first or last.
        let n = ((s1 - s0) / self.spacing_m + 1e-9).floor() as usize + 1;
        let mut good = self.samples.iter().filter(|s| !s.saturated);
        let Some(mut a) = good.next() else {
            out.fault = Some(Reason::MagnetometerGap);
            return;
        };
        let mut b = good.next();
        for p in 0..n {
            let s = s1 - (n - 1 - p) as f64 * self.spacing_m;
            while let Some(next) = b {
                if next.distance_m > s {
                    break;
                }
                a = next;
                b = good.next();
            }
            let f = match b {
                Some(next) if a.distance_m <= s => {
                    let w = (s - a.distance_m) / (next.distance_m - a.distance_m);
                    [0, 1, 2].map(|c| a.features[c] + w * (next.features[c] - a.features[c]))
                }
                _ => a.features,
            };
            out.values.extend_from_slice(&f);
        }
        if let Some(shape) = self.dr_shape() {
            out.turn_rad = Some(shape.turn_rad);
            out.end_heading_rad = Some(shape.end_heading_rad);
        }
        finish(out, self.stuck_std_ut);
    }

    /// The dead-reckoned shape of the window: the steps chained with their headings and lengths, cut at the
    /// same fractions of the length as a candidate is ([`PathShape::of_points`]). `None` unless every step
    /// of the window has a heading.
    fn dr_shape(&self) -> Option<PathShape> {
        let n = self.steps.len();
        if n < 2 || self.headings.iter().skip(1).any(|h| h.is_none()) {
            return None;
        }
        let s0 = self.steps[0];
        let total = self.steps[n - 1] - s0;
        if total <= 0.0 {
            return None;
        }
        // Position along the chained steps at distance `s` from the window start.
        let at = |s: f64| -> [f64; 2] {
            let mut p = [0.0, 0.0];
            for k in 1..n {
                let (a, b) = (self.steps[k - 1] - s0, self.steps[k] - s0);
                let h = self.headings[k].unwrap_or(0.0);
                let len = (s.min(b) - a).max(0.0);
                p[0] += len * h.sin();
                p[1] += len * h.cos();
                if s <= b {
                    break;
                }
            }
            p
        };
        PathShape::of_points(at(0.0), at(total * PathShape::END_FRACTION), at(total * 0.5), at(total))
    }
}

/// The shape of a walked stretch, compared between the dead-reckoned profile and a candidate path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathShape {
    /// Turn from the chord of the first half to the chord of the second half, clockwise, (-pi, pi].
    pub turn_rad: f64,
    /// Direction of the chord of the last third, clockwise from north.
    pub end_heading_rad: f64,
}

impl PathShape {
    /// Where the end chord starts, as a share of the length from the start.
    pub const END_FRACTION: f64 = 2.0 / 3.0;

    /// The shape from the points at the start, at [`PathShape::END_FRACTION`], at half and at the end of
    /// the stretch. `None` when a chord has no length (the direction is undefined).
    pub fn of_points(start: [f64; 2], two_thirds: [f64; 2], mid: [f64; 2], end: [f64; 2]) -> Option<PathShape> {
        let dir = |a: [f64; 2], b: [f64; 2]| {
            let (de, dn) = (b[0] - a[0], b[1] - a[1]);
            (de * de + dn * dn > 1e-12).then(|| de.atan2(dn))
        };
        let first = dir(start, mid)?;
        let second = dir(mid, end)?;
        let last = dir(two_thirds, end)?;
        Some(PathShape { turn_rad: crate::units::wrap_pi(second - first), end_heading_rad: last })
    }
}

/// Level 1, the stuck-sensor test, then the differencing of 4-5. `p.values` holds raw intensities on entry.
fn finish(p: &mut MeasuredProfile, stuck_std_ut: f64) {
    p.level1 = Level1Features::of_b(p.values.chunks_exact(3).map(|v| v[0]));
    if p.fault.is_none() && p.level1.b_std_ut <= stuck_std_ut {
        p.fault = Some(Reason::StuckMagnetometer);
    }
    if p.values.len() < 3 {
        return;
    }
    let reference = match p.mode {
        ProfileMode::Raw => return,
        ProfileMode::Difference => [p.values[0], p.values[1], p.values[2]],
        ProfileMode::Mean => {
            let mut sum = [0.0; 3];
            for v in p.values.chunks_exact(3) {
                for (s, x) in sum.iter_mut().zip(v) {
                    *s += x;
                }
            }
            sum.map(|s| s / p.len() as f64)
        }
    };
    for v in p.values.chunks_exact_mut(3) {
        for (x, r) in v.iter_mut().zip(reference) {
            *x -= r;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> MagneticConfig {
        MagneticConfig::default()
    }

    /// Features that vary linearly with the distance, so resampling must reproduce them exactly.
    fn linear(d: f64) -> MagFeatures {
        MagFeatures { b_ut: 40.0 + 2.0 * d, b_d_ut: 30.0 - d, b_h_ut: 25.0 + 0.5 * d }
    }

    /// Steps every `step_m` from 0 to `steps * step_m`, samples every `sample_m` until just past the end.
    fn fill(buf: &mut ProfileBuffer, steps: usize, step_m: f64, sample_m: f64) {
        let total = steps as f64 * step_m;
        let mut k = 0;
        let mut i = 0;
        loop {
            let d = i as f64 * sample_m;
            while k <= steps && k as f64 * step_m <= d {
                buf.mark_step(k as f64 * step_m).unwrap();
                k += 1;
            }
            if d > total + sample_m {
                break;
            }
            buf.push(d, linear(d)).unwrap();
            i += 1;
        }
    }

    #[test]
    fn resamples_the_last_steps_and_differences_from_the_first_point() {
        let mut buf = ProfileBuffer::new(&cfg()).unwrap();
        fill(&mut buf, 25, 0.7, 0.03);
        let mut p = MeasuredProfile::default();
        buf.profile(&mut p);
        assert_eq!(p.fault, None);
        assert_eq!(p.steps, 10);
        // The last 10 steps: distance 10.5 .. 17.5 m, 71 points at 0.1 m, ending at the last step.
        assert_eq!(p.len(), 71);
        assert!((p.end_distance_m - 17.5).abs() < 1e-9);
        assert!((p.length_m() - 7.0).abs() < 1e-9);
        let start = 17.5 - 7.0;
        for (i, v) in p.values.chunks_exact(3).enumerate() {
            let d = start + i as f64 * 0.1;
            let (f, f0) = (linear(d), linear(start));
            assert!((v[0] - (f.b_ut - f0.b_ut)).abs() < 1e-9, "point {i}: {v:?}");
            assert!((v[1] - (f.b_d_ut - f0.b_d_ut)).abs() < 1e-9);
            assert!((v[2] - (f.b_h_ut - f0.b_h_ut)).abs() < 1e-9);
        }
        // Level 1 on the raw B: range 2 * 7 m = 14 uT, and the standard deviation of a uniform ramp.
        assert!((p.level1.b_range_ut - 14.0).abs() < 1e-9);
        assert!((p.level1.b_std_ut - 14.0 * (72.0f64 / 70.0 / 12.0).sqrt()).abs() < 1e-6, "{}", p.level1.b_std_ut);
        // Old samples are dropped: memory stays bounded by the window.
        assert!(buf.samples.len() < (7.0 / 0.03) as usize + 5, "{}", buf.samples.len());
    }

    #[test]
    fn raw_mode_keeps_intensities() {
        let mut c = cfg();
        c.profile_mode = "raw".into();
        let mut buf = ProfileBuffer::new(&c).unwrap();
        fill(&mut buf, 12, 0.7, 0.03);
        let mut p = MeasuredProfile::default();
        buf.profile(&mut p);
        assert_eq!(p.mode, ProfileMode::Raw);
        assert!((p.values[0] - linear(8.4 - 7.0).b_ut).abs() < 1e-9);
    }

    #[test]
    fn timed_samples_are_placed_at_constant_speed_between_steps() {
        let mut by_time = ProfileBuffer::new(&cfg()).unwrap();
        let mut by_distance = ProfileBuffer::new(&cfg()).unwrap();
        // Steps every 0.5 s of 0.7 m; a sample every 0.02 s; speed 1.4 m/s.
        let speed = 1.4;
        let mut t: f64 = 0.0;
        let mut k = 0;
        while k <= 14 {
            let step_t = k as f64 * 0.5;
            while t < step_t - 1e-12 {
                by_time.push_timed(t, linear(t * speed)).unwrap();
                if t >= 0.0 && k >= 1 {
                    by_distance.push(t * speed, linear(t * speed)).unwrap();
                }
                t += 0.02;
            }
            by_time.step_timed(step_t, step_t * speed).unwrap();
            by_distance.mark_step(step_t * speed).unwrap();
            k += 1;
        }
        let (mut a, mut b) = (MeasuredProfile::default(), MeasuredProfile::default());
        by_time.profile(&mut a);
        by_distance.profile(&mut b);
        assert_eq!(a.fault, None);
        assert_eq!(a.len(), b.len());
        for (x, y) in a.values.iter().zip(&b.values) {
            assert!((x - y).abs() < 1e-6);
        }
        assert!(by_time.push_timed(1.0, linear(0.0)).is_err(), "time going back");
        assert!(by_time.step_timed(100.0, 0.0).is_err(), "distance going back");
    }

    #[test]
    fn faults_are_reported_not_hidden() {
        let c = cfg();
        let mut p = MeasuredProfile::default();
        // Not enough steps yet.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        fill(&mut buf, 5, 0.7, 0.03);
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::NotEnoughSteps));
        // Steps but no magnetometer at all.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        for k in 0..=10 {
            buf.mark_step(k as f64 * 0.7).unwrap();
        }
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::MagnetometerGap));
        // A 2 m hole in the samples.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        for k in 0..=10 {
            buf.mark_step(k as f64 * 0.7).unwrap();
        }
        for i in 0..=233 {
            let d = i as f64 * 0.03;
            if !(2.0..4.0).contains(&d) {
                buf.push(d, linear(d)).unwrap();
            }
        }
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::MagnetometerGap));
        assert!(p.max_gap_m > 1.9);
        // Saturated readings.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        fill(&mut buf, 10, 0.7, 0.03);
        buf.push(7.05, MagFeatures { b_ut: 4900.0, b_d_ut: 10.0, b_h_ut: 4899.0 }).unwrap();
        buf.mark_step(7.7).unwrap();
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::SaturatedMagnetometer));
        // Stuck: every reading identical.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        for k in 0..=10 {
            buf.mark_step(k as f64 * 0.7).unwrap();
        }
        for i in 0..=240 {
            buf.push(i as f64 * 0.03, linear(1.0)).unwrap();
        }
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::StuckMagnetometer));
        assert_eq!(p.level1.b_std_ut, 0.0);
        // Standing still: ten "steps" over 0.5 m.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        fill(&mut buf, 10, 0.05, 0.01);
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::ProfileTooShort));
        // Dead sensor reporting zeros: dropped and counted, which leaves a gap.
        let mut buf = ProfileBuffer::new(&c).unwrap();
        for k in 0..=10 {
            buf.mark_step(k as f64 * 0.7).unwrap();
            buf.push(k as f64 * 0.7, MagFeatures::default()).unwrap();
        }
        assert_eq!(buf.dropped_missing_count(), 11);
        buf.profile(&mut p);
        assert_eq!(p.fault, Some(Reason::MagnetometerGap));
        // Bad values are typed errors.
        assert!(buf.push(f64::NAN, linear(0.0)).is_err());
        assert!(buf.push(10.0, MagFeatures { b_ut: f64::NAN, ..linear(0.0) }).is_err());
        assert!(buf.mark_step(0.0).is_err(), "step distance going back");
        let mut buf = ProfileBuffer::new(&c).unwrap();
        buf.push(5.0, linear(5.0)).unwrap();
        assert!(buf.push(1.0, linear(1.0)).is_err(), "sample distance going back");
    }

    #[test]
    fn from_resampled_checks_and_differences() {
        let c = cfg();
        let raw: Vec<MagFeatures> = (0..50).map(|i| linear(i as f64 * 0.1)).collect();
        let p = MeasuredProfile::from_resampled(&raw, 0.1, ProfileMode::Difference, &c).unwrap();
        assert_eq!(p.fault, None);
        assert_eq!(&p.values[..3], &[0.0, 0.0, 0.0]);
        assert!((p.level1.b_range_ut - 2.0 * 4.9).abs() < 1e-9);
        let short = MeasuredProfile::from_resampled(&raw[..5], 0.1, ProfileMode::Difference, &c).unwrap();
        assert_eq!(short.fault, Some(Reason::ProfileTooShort));
        let mut bad = raw.clone();
        bad[7].b_h_ut = f64::INFINITY;
        assert!(MeasuredProfile::from_resampled(&bad, 0.1, ProfileMode::Raw, &c).is_err());
        assert!(MeasuredProfile::from_resampled(&raw, 0.0, ProfileMode::Raw, &c).is_err());
    }
}
