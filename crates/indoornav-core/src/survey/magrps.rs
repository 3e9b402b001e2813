//! Magnetic reference points along a labelled survey path (thesis 4.2.1, 4-1).
//!
//! Every detected step is an RP; between two consecutive steps the walker is taken to move at constant
//! speed, and RPs are added at most `survey.mag_rp_spacing_m` apart along the path (0.1 m in the thesis,
//! 4.4; the gap between two steps is divided into equal parts no longer than that). Each RP
//! gets the features B, B_D, B_H (4-2..4-4) interpolated in time from the magnetometer-rate feature series
//! at the moment the walker passed that point, and its distance `s_m` along the path, so later matching can
//! cut candidate profiles from the sequence in either walking direction.

use crate::sitemap::MagRp;
use crate::survey::label::LabelledSegment;

/// Magnetic features per magnetometer sample: `feat_ut[i] = [B, B_D, B_H]` at `t_s[i]`, microtesla, from the
/// levelled magnetometer (thesis 4-2..4-4; B_D positive down).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MagFeatureSeries {
    /// Sample times, seconds from the recording start, non-decreasing.
    pub t_s: Vec<f64>,
    /// `[B, B_D, B_H]` per sample, microtesla.
    pub feat_ut: Vec<[f64; 3]>,
}

impl MagFeatureSeries {
    /// Features at `t_s` by linear interpolation, `None` outside the series or across a gap longer than
    /// `max_gap_s` (a gap means the magnetometer stopped; interpolating would invent a field).
    pub fn at(&self, t_s: f64, max_gap_s: f64) -> Option<[f64; 3]> {
        let n = self.t_s.len().min(self.feat_ut.len());
        if n == 0 || !t_s.is_finite() {
            return None;
        }
        let k = self.t_s[..n].partition_point(|t| *t <= t_s);
        if k == 0 {
            return None;
        }
        if k == n {
            return (self.t_s[n - 1] == t_s).then_some(self.feat_ut[n - 1]);
        }
        let (t0, t1) = (self.t_s[k - 1], self.t_s[k]);
        if t1 - t0 > max_gap_s {
            return None;
        }
        let (a, b) = (self.feat_ut[k - 1], self.feat_ut[k]);
        if t1 <= t0 {
            return Some(b);
        }
        let w = (t_s - t0) / (t1 - t0);
        Some([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])])
    }
}

/// Distance along the segment at time `t`, from the knot distances.
fn distance_at(seg: &LabelledSegment, s_knots: &[f64], t: f64) -> f64 {
    let k = seg.t_s.partition_point(|x| *x <= t);
    if k == 0 {
        return s_knots[0];
    }
    if k >= seg.t_s.len() {
        return s_knots[s_knots.len() - 1];
    }
    let (t0, t1) = (seg.t_s[k - 1], seg.t_s[k]);
    if t1 <= t0 {
        return s_knots[k];
    }
    s_knots[k - 1] + (t - t0) / (t1 - t0) * (s_knots[k] - s_knots[k - 1])
}

/// The first time in `[t_a, t_b]` at which the walker has covered distance `s` (s within the interval's
/// distances).
fn time_at_distance(seg: &LabelledSegment, s_knots: &[f64], t_a: f64, t_b: f64, s: f64) -> f64 {
    let lo = seg.t_s.partition_point(|x| *x <= t_a);
    let hi = seg.t_s.partition_point(|x| *x < t_b).max(lo);
    // Knots strictly inside (t_a, t_b) plus the two ends form the interval's piecewise-linear path.
    let mut prev_t = t_a;
    let mut prev_s = distance_at(seg, s_knots, t_a);
    for (&tk, &sk) in seg.t_s[lo..hi].iter().zip(&s_knots[lo..hi]) {
        if sk >= s {
            return if sk > prev_s { prev_t + (s - prev_s) / (sk - prev_s) * (tk - prev_t) } else { tk };
        }
        prev_t = tk;
        prev_s = sk;
    }
    let sb = distance_at(seg, s_knots, t_b);
    if sb > prev_s {
        prev_t + ((s - prev_s) / (sb - prev_s)).clamp(0.0, 1.0) * (t_b - prev_t)
    } else {
        t_b
    }
}

/// RPs of one labelled segment in walking order: one at the segment start, one at every step, RPs at most
/// `spacing_m` apart in between (the gap between two anchors divided evenly), and one at the segment end. RPs
/// whose time has no magnetometer coverage are left out; `s_m` still counts the path walked.
pub fn mag_rps_for_segment(
    seg: &LabelledSegment,
    mag: &MagFeatureSeries,
    spacing_m: f64,
    max_gap_s: f64,
) -> Vec<MagRp> {
    let mut out = Vec::new();
    if seg.t_s.len() < 2 || spacing_m.is_nan() || spacing_m <= 0.0 {
        return out;
    }
    let s_knots = seg.knot_distance_m();
    let (t_start, t_end) = (seg.t_start_s(), seg.t_end_s());
    // Anchors in time order; a step at the very start or end replaces the plain anchor there.
    let mut anchors: Vec<(f64, bool)> = Vec::with_capacity(seg.step_t_s.len() + 2);
    anchors.push((t_start, false));
    for &t in &seg.step_t_s {
        if t < t_start || t > t_end {
            continue;
        }
        match anchors.last_mut() {
            Some(last) if last.0 == t => last.1 = true,
            _ => anchors.push((t, true)),
        }
    }
    match anchors.last() {
        Some(last) if last.0 == t_end => {}
        _ => anchors.push((t_end, false)),
    }

    let push = |t: f64, s: f64, at_step: bool, out: &mut Vec<MagRp>| {
        let Some(f) = mag.at(t, max_gap_s) else { return };
        // Standing still adds nothing new to a path indexed by distance, except at a step.
        if !at_step && out.last().is_some_and(|r: &MagRp| r.s_m == s) {
            return;
        }
        let [x_m, y_m] = seg.position_at(t);
        out.push(MagRp { x_m, y_m, s_m: s, b_ut: f[0], b_d_ut: f[1], b_h_ut: f[2], at_step });
    };
    for (k, &(t_a, at_step)) in anchors.iter().enumerate() {
        let s_a = distance_at(seg, &s_knots, t_a);
        push(t_a, s_a, at_step, &mut out);
        let Some(&(t_b, _)) = anchors.get(k + 1) else { break };
        let s_b = distance_at(seg, &s_knots, t_b);
        // The fewest equal intervals no longer than the spacing (the tolerance keeps 0.6 m / 0.1 m at 6).
        let n = ((s_b - s_a) / spacing_m - 1e-9).ceil().max(0.0) as usize;
        for m in 1..n {
            let s = s_a + (s_b - s_a) * m as f64 / n as f64;
            let t = time_at_distance(seg, &s_knots, t_a, t_b, s);
            push(t, s, false, &mut out);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight_segment() -> LabelledSegment {
        // 10 m east in 10 s at constant speed, steps every second.
        LabelledSegment {
            floor: 0,
            t_s: (0..=10).map(|i| i as f64).collect(),
            xy_m: (0..=10).map(|i| [i as f64, 0.0]).collect(),
            step_t_s: (1..=10).map(|i| i as f64).collect(),
        }
    }

    fn field(x: f64) -> [f64; 3] {
        let b = 45.0 + 5.0 * (0.7 * x).sin();
        let bd = 35.0 + 3.0 * (0.3 * x).cos();
        [b, bd, (b * b - bd * bd).sqrt()]
    }

    fn features_along(seg: &LabelledSegment, rate_hz: f64) -> MagFeatureSeries {
        let mut m = MagFeatureSeries::default();
        let n = ((seg.t_end_s() - seg.t_start_s()) * rate_hz).round() as usize;
        for i in 0..=n {
            let t = seg.t_start_s() + i as f64 / rate_hz;
            m.t_s.push(t);
            m.feat_ut.push(field(seg.position_at(t)[0]));
        }
        m
    }

    #[test]
    fn rps_every_spacing_with_steps_marked_and_the_field_recovered() {
        let seg = straight_segment();
        let mag = features_along(&seg, 200.0);
        let rps = mag_rps_for_segment(&seg, &mag, 0.1, 0.5);
        assert_eq!(rps.len(), 101, "0..10 m every 0.1 m");
        assert_eq!(rps.iter().filter(|r| r.at_step).count(), 10);
        for (i, r) in rps.iter().enumerate() {
            assert!((r.s_m - 0.1 * i as f64).abs() < 1e-9);
            assert!((r.x_m - r.s_m).abs() < 1e-9 && r.y_m == 0.0);
            // Linear interpolation of a 200 Hz series of a smooth field: well under 0.01 uT.
            let f = field(r.x_m);
            assert!((r.b_ut - f[0]).abs() < 1e-2 && (r.b_d_ut - f[1]).abs() < 1e-2 && (r.b_h_ut - f[2]).abs() < 1e-2);
        }
        assert!(rps.windows(2).all(|w| w[1].s_m > w[0].s_m));
    }

    #[test]
    fn a_stop_gives_no_duplicate_rps_and_a_gap_drops_rps() {
        // Walk 0..5 m in 5 s, stand 5 s, walk 5..10 m in 5 s.
        let mut seg = LabelledSegment { floor: 0, ..Default::default() };
        for i in 0..=15 {
            let x = if i <= 5 {
                i as f64
            } else if i <= 10 {
                5.0
            } else {
                (i - 5) as f64
            };
            seg.t_s.push(i as f64);
            seg.xy_m.push([x, 0.0]);
        }
        seg.step_t_s = (1..=5).chain(11..=15).map(|i| i as f64).collect();
        let mut mag = features_along(&seg, 50.0);
        let rps = mag_rps_for_segment(&seg, &mag, 0.1, 0.5);
        assert_eq!(rps.len(), 101);
        // A 2-second hole in the magnetometer between 2 s and 4 s removes the RPs walked in it.
        let keep: Vec<bool> = mag.t_s.iter().map(|t| !(*t > 2.0 && *t < 4.0)).collect();
        let mut k = keep.iter();
        mag.feat_ut.retain(|_| *k.next().unwrap());
        mag.t_s.retain(|t| !(*t > 2.0 && *t < 4.0));
        let rps = mag_rps_for_segment(&seg, &mag, 0.1, 0.5);
        assert!(rps.iter().all(|r| !(r.x_m > 2.0 + 1e-9 && r.x_m < 4.0 - 1e-9)));
        assert!(rps.iter().any(|r| r.x_m > 9.0));
    }

    #[test]
    fn features_are_not_invented_outside_the_series() {
        let m = MagFeatureSeries { t_s: vec![1.0, 2.0], feat_ut: vec![[1.0; 3], [3.0; 3]] };
        assert_eq!(m.at(1.5, 5.0), Some([2.0; 3]));
        assert_eq!(m.at(0.5, 5.0), None);
        assert_eq!(m.at(2.5, 5.0), None);
        assert_eq!(m.at(2.0, 5.0), Some([3.0; 3]));
        assert_eq!(m.at(1.5, 0.5), None);
    }
}
