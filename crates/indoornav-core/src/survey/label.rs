//! Walk-survey labelling (thesis 4.2.1): a position for every moment of a survey walk between its first and
//! last truth point.
//!
//! The thesis eases the classic constant-speed assumption of the walk survey to a constant step length per
//! link (the stretch between two consecutive truth points), and uses the short-term heading change from the
//! gyros so the walker need not walk straight. Here that becomes:
//!
//! 1. Dead-reckon the whole walk from the detected steps: each step moves the walker one unit (for the
//!    labelled shape) or its PDR length (for the residual) along its walking heading, spread linearly over
//!    the time the step took (since the previous step, at most the walk's median step period). This gives a
//!    continuous dead-reckoned track `DR(t)`.
//! 2. Per link from truth point `P_i` (time `T_i`) to `P_{i+1}`, take the dead-reckoned displacement
//!    `D = DR(T_{i+1}) - DR(T_i)` and the true one `Delta = P_{i+1} - P_i`. When the link is reasonably
//!    straight, the one rotation and scale that maps `D` onto `Delta` is applied to the whole dead-reckoned
//!    link, so every step has the same length and the path bends exactly as the heading did. A strongly
//!    curved link (a loop back near its start) keeps the PDR step length and the walk's heading offset and
//!    spreads its closing error along the link in proportion to step count. A link without steps falls back
//!    to the original constant-speed time interpolation.
//! 3. The labelling residual of a link is how far the dead-reckoned link (PDR step lengths, walking heading
//!    rotated by one offset for the whole walk) misses the next truth point before any correction.
//!
//! Truth points on different floors split the walk into per-floor segments; the link across a floor change
//! is not labelled (its samples get no position) and is listed in [`Labelling::floor_changes`].
//!
//! The labelled path is piecewise linear in time; its corners ("knots") are the truth points and the start
//! and end of every step, so [`Labelling::position_at`] is a cheap interpolation.

use crate::error::{Error, Result};
use crate::recording::TruthPoint;
use crate::survey::SurveyConfig;
use crate::units::wrap_pi;

/// One detected step as the labelling needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurveyStep {
    /// When the step was detected, seconds from the recording start.
    pub t_s: f64,
    /// Walking heading during the step, clockwise from north, radians. Only changes matter: a constant
    /// offset (magnetic declination, an unaligned start) is removed by the labelling.
    pub heading_rad: f64,
    /// Step length from the PDR model, metres; a non-positive or non-finite value means "unknown" and
    /// `survey.default_step_length_m` is used for the residual.
    pub length_m: f64,
}

/// How a link was placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkMode {
    /// The dead-reckoned link, rotated and scaled onto both truth points (constant step length).
    Similarity,
    /// PDR step lengths and the walk's heading offset, closing error spread by step count (curved links).
    Traverse,
    /// Too few steps: constant speed between the truth points.
    Time,
}

impl LinkMode {
    /// Stable name for reports and JSON.
    pub fn name(self) -> &'static str {
        match self {
            LinkMode::Similarity => "similarity",
            LinkMode::Traverse => "traverse",
            LinkMode::Time => "time",
        }
    }
}

/// What happened on one link between two consecutive truth points on the same floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkReport {
    /// Time of the truth point the link starts at, seconds.
    pub t_start_s: f64,
    /// Time of the truth point the link ends at, seconds.
    pub t_end_s: f64,
    /// Floor of both truth points.
    pub floor: i32,
    /// Straight-line distance between the truth points, metres.
    pub truth_distance_m: f64,
    /// Steps detected on the link.
    pub steps: usize,
    /// Path length walked according to PDR (sum of step lengths, partial steps at the ends prorated), metres.
    pub pdr_path_length_m: f64,
    /// How the link was placed.
    pub mode: LinkMode,
    /// Distance by which the dead-reckoned link (PDR lengths, walk heading offset) misses the next truth
    /// point before correction, metres.
    pub residual_m: f64,
    /// Step length the labelled path implies on this link (metres per step; NaN without steps).
    pub labelled_step_length_m: f64,
    /// Heading correction applied on top of the walk's heading offset to fit the link (clockwise), radians (NaN unless
    /// [`LinkMode::Similarity`]); large values say the heading drifted or the truth point is off.
    pub extra_rotation_rad: f64,
}

/// A floor change between two consecutive truth points; the link between them is not labelled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorChange {
    /// Time of the last truth point on the old floor, seconds.
    pub t_from_s: f64,
    /// Time of the first truth point on the new floor, seconds.
    pub t_to_s: f64,
    /// The old floor.
    pub floor_from: i32,
    /// The new floor.
    pub floor_to: i32,
}

/// The labelled path on one floor: piecewise linear in time through its knots.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LabelledSegment {
    /// Floor of the segment.
    pub floor: i32,
    /// Knot times, seconds, non-decreasing; the first and last are truth-point times.
    pub t_s: Vec<f64>,
    /// Knot positions (east, north), metres.
    pub xy_m: Vec<[f64; 2]>,
    /// Times of the detected steps that fall inside the segment, seconds.
    pub step_t_s: Vec<f64>,
}

impl LabelledSegment {
    /// First labelled time, seconds.
    pub fn t_start_s(&self) -> f64 {
        self.t_s.first().copied().unwrap_or(f64::NAN)
    }

    /// Last labelled time, seconds.
    pub fn t_end_s(&self) -> f64 {
        self.t_s.last().copied().unwrap_or(f64::NAN)
    }

    /// Position at `t_s` (which must lie inside the segment), by linear interpolation between knots.
    pub fn position_at(&self, t_s: f64) -> [f64; 2] {
        let k = self.t_s.partition_point(|t| *t <= t_s);
        if k == 0 {
            return self.xy_m[0];
        }
        if k >= self.t_s.len() {
            return self.xy_m[self.xy_m.len() - 1];
        }
        let (t0, t1) = (self.t_s[k - 1], self.t_s[k]);
        let (a, b) = (self.xy_m[k - 1], self.xy_m[k]);
        if t1 <= t0 {
            return b;
        }
        let w = (t_s - t0) / (t1 - t0);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// Distance along the path from the segment start at every knot, metres.
    pub fn knot_distance_m(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.xy_m.len());
        let mut acc = 0.0;
        for (i, p) in self.xy_m.iter().enumerate() {
            if i > 0 {
                let q = self.xy_m[i - 1];
                acc += (p[0] - q[0]).hypot(p[1] - q[1]);
            }
            s.push(acc);
        }
        s
    }
}

/// A labelled position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelledPosition {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
}

/// The result of labelling one walk.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Labelling {
    /// Labelled per-floor segments in time order (they never overlap).
    pub segments: Vec<LabelledSegment>,
    /// One report per labelled link, in time order.
    pub links: Vec<LinkReport>,
    /// Floor changes whose links were left unlabelled.
    pub floor_changes: Vec<FloorChange>,
    /// Offset from the walking heading to the site-frame heading (site = walking + offset, clockwise),
    /// the one value that best fits all straight links in least squares, radians.
    pub heading_offset_rad: f64,
    /// RMS of the link residuals, metres (NaN when there are no links).
    pub residual_rms_m: f64,
    /// Notes in plain words (skipped duplicate truth points, no usable link for the heading offset, ...).
    pub notes: Vec<String>,
}

impl Labelling {
    /// Position at `t_s`, or `None` outside every labelled segment (before the first or after the last
    /// truth point, or across a floor change).
    pub fn position_at(&self, t_s: f64) -> Option<LabelledPosition> {
        if !t_s.is_finite() {
            return None;
        }
        // Segments are in time order; find the last one starting at or before t.
        let k = self.segments.partition_point(|s| s.t_start_s() <= t_s);
        if k == 0 {
            return None;
        }
        let seg = &self.segments[k - 1];
        if t_s > seg.t_end_s() {
            return None;
        }
        let [x_m, y_m] = seg.position_at(t_s);
        Some(LabelledPosition { x_m, y_m, floor: seg.floor })
    }

    /// Positions at many times (any order).
    pub fn positions_at(&self, t_s: &[f64]) -> Vec<Option<LabelledPosition>> {
        t_s.iter().map(|t| self.position_at(*t)).collect()
    }
}

/// The continuous dead-reckoned track of a walk: knots with unit-step position, PDR-length position, step
/// count and PDR path length, linear between knots and constant outside them.
struct DeadReckoning {
    t_s: Vec<f64>,
    unit: Vec<[f64; 2]>,
    len: Vec<[f64; 2]>,
    count: Vec<f64>,
    path_m: Vec<f64>,
}

#[derive(Clone, Copy)]
struct DrState {
    unit: [f64; 2],
    len: [f64; 2],
    count: f64,
    path_m: f64,
}

impl DeadReckoning {
    fn new(steps: &[SurveyStep], cfg: &SurveyConfig) -> Self {
        let mut dr = DeadReckoning { t_s: vec![], unit: vec![], len: vec![], count: vec![], path_m: vec![] };
        if steps.is_empty() {
            return dr;
        }
        // A step lasts from the previous step, but never longer than the walk's typical (median) step period
        // (itself capped): after a stop the walker starts moving one ordinary step before the next detection.
        let mut periods: Vec<f64> = steps.windows(2).map(|w| w[1].t_s - w[0].t_s).filter(|d| *d > 0.0).collect();
        periods.sort_by(f64::total_cmp);
        let typical = periods.get(periods.len() / 2).copied().unwrap_or(cfg.max_step_duration_s);
        let cap = typical.min(cfg.max_step_duration_s);
        let mut state = DrState { unit: [0.0; 2], len: [0.0; 2], count: 0.0, path_m: 0.0 };
        let mut prev_t = f64::NEG_INFINITY;
        for (j, st) in steps.iter().enumerate() {
            let period = if j == 0 { cap } else { st.t_s - prev_t };
            let start = st.t_s - period.min(cap).max(0.0);
            if j == 0 || start > prev_t {
                dr.push(start, state);
            }
            let l = if st.length_m.is_finite() && st.length_m > 0.0 { st.length_m } else { cfg.default_step_length_m };
            let (s, c) = st.heading_rad.sin_cos();
            // Heading is clockwise from north: a step moves (east, north) by (sin, cos).
            state.unit = [state.unit[0] + s, state.unit[1] + c];
            state.len = [state.len[0] + l * s, state.len[1] + l * c];
            state.count += 1.0;
            state.path_m += l;
            dr.push(st.t_s, state);
            prev_t = st.t_s;
        }
        dr
    }

    fn push(&mut self, t: f64, s: DrState) {
        // Two steps at the same instant: keep the later state at that time.
        if let Some(last) = self.t_s.last() {
            if *last == t {
                let n = self.t_s.len() - 1;
                self.unit[n] = s.unit;
                self.len[n] = s.len;
                self.count[n] = s.count;
                self.path_m[n] = s.path_m;
                return;
            }
        }
        self.t_s.push(t);
        self.unit.push(s.unit);
        self.len.push(s.len);
        self.count.push(s.count);
        self.path_m.push(s.path_m);
    }

    fn at(&self, t: f64) -> DrState {
        let n = self.t_s.len();
        if n == 0 {
            return DrState { unit: [0.0; 2], len: [0.0; 2], count: 0.0, path_m: 0.0 };
        }
        let k = self.t_s.partition_point(|x| *x <= t);
        let get =
            |i: usize| DrState { unit: self.unit[i], len: self.len[i], count: self.count[i], path_m: self.path_m[i] };
        if k == 0 {
            return get(0);
        }
        if k >= n {
            return get(n - 1);
        }
        let (t0, t1) = (self.t_s[k - 1], self.t_s[k]);
        let (a, b) = (get(k - 1), get(k));
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        let lerp2 = |p: [f64; 2], q: [f64; 2]| [p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])];
        DrState {
            unit: lerp2(a.unit, b.unit),
            len: lerp2(a.len, b.len),
            count: a.count + w * (b.count - a.count),
            path_m: a.path_m + w * (b.path_m - a.path_m),
        }
    }

    /// Knot times strictly inside (t0, t1).
    fn knots_between(&self, t0: f64, t1: f64) -> &[f64] {
        let a = self.t_s.partition_point(|x| *x <= t0);
        let b = self.t_s.partition_point(|x| *x < t1);
        if a < b {
            &self.t_s[a..b]
        } else {
            &[]
        }
    }
}

// Plane vectors as complex numbers (east = real, north = imaginary) make "rotate and scale" one product.
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}
fn cmul(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]]
}
fn cdiv(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let d = b[0] * b[0] + b[1] * b[1];
    [(a[0] * b[0] + a[1] * b[1]) / d, (a[1] * b[0] - a[0] * b[1]) / d]
}
fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}
fn arg(a: [f64; 2]) -> f64 {
    a[1].atan2(a[0])
}
fn unit_rot(angle_rad: f64) -> [f64; 2] {
    let (s, c) = angle_rad.sin_cos();
    [c, s]
}

struct LinkGeom {
    i: usize,
    steps: usize,
    n_steps: f64,
    d_unit: [f64; 2],
    d_len: [f64; 2],
    delta: [f64; 2],
    path_m: f64,
}

fn check_inputs(walk: &str, truth: &[TruthPoint], steps: &[SurveyStep]) -> Result<()> {
    let what = format!("walk `{walk}`");
    if truth.len() < 2 {
        return Err(Error::insufficient(
            what,
            format!("has {} truth point(s); walk-survey labelling needs at least two", truth.len()),
        ));
    }
    for (i, p) in truth.iter().enumerate() {
        if !(p.t_s.is_finite() && p.x_m.is_finite() && p.y_m.is_finite()) {
            return Err(Error::invalid(what, format!("truth point {i} is not finite")));
        }
        if i > 0 && p.t_s < truth[i - 1].t_s {
            return Err(Error::invalid(what, format!("truth point {i} at {} s is before the previous one", p.t_s)));
        }
    }
    for (j, s) in steps.iter().enumerate() {
        if !(s.t_s.is_finite() && s.heading_rad.is_finite()) {
            return Err(Error::invalid(what, format!("step {j} has a non-finite time or heading")));
        }
        if j > 0 && s.t_s < steps[j - 1].t_s {
            return Err(Error::invalid(what, format!("step {j} at {} s is before the previous step", s.t_s)));
        }
    }
    Ok(())
}

/// Labels one walk. `walk` names it in errors. Errors: fewer than two truth points, no two consecutive
/// truth points on the same floor, non-finite or unordered inputs.
pub fn label_walk(walk: &str, truth: &[TruthPoint], steps: &[SurveyStep], cfg: &SurveyConfig) -> Result<Labelling> {
    check_inputs(walk, truth, steps)?;
    let dr = DeadReckoning::new(steps, cfg);
    let mut out = Labelling::default();

    // Links between consecutive truth points on one floor; floor changes and repeated times break them.
    let mut links: Vec<LinkGeom> = Vec::new();
    for i in 0..truth.len() - 1 {
        let (a, b) = (truth[i], truth[i + 1]);
        if a.floor != b.floor {
            out.floor_changes.push(FloorChange {
                t_from_s: a.t_s,
                t_to_s: b.t_s,
                floor_from: a.floor,
                floor_to: b.floor,
            });
            continue;
        }
        if b.t_s <= a.t_s {
            out.notes.push(format!("truth points {i} and {} share the time {} s; the first is skipped", i + 1, a.t_s));
            continue;
        }
        let (sa, sb) = (dr.at(a.t_s), dr.at(b.t_s));
        let steps_in = steps.partition_point(|s| s.t_s <= b.t_s) - steps.partition_point(|s| s.t_s <= a.t_s);
        links.push(LinkGeom {
            i,
            steps: steps_in,
            n_steps: sb.count - sa.count,
            d_unit: sub(sb.unit, sa.unit),
            d_len: sub(sb.len, sa.len),
            delta: [b.x_m - a.x_m, b.y_m - a.y_m],
            path_m: sb.path_m - sa.path_m,
        });
    }
    if links.is_empty() {
        return Err(Error::insufficient(
            format!("walk `{walk}`"),
            "no two consecutive truth points lie on the same floor at different times; nothing can be labelled",
        ));
    }

    let straight = |l: &LinkGeom| {
        l.steps >= cfg.min_link_steps_count
            && l.n_steps > 0.0
            && norm(l.d_unit) >= cfg.min_link_straightness_ratio * l.n_steps
            && norm(l.delta) > 0.0
    };
    // Least-squares rotation of the PDR displacements onto the true ones over all straight links: the
    // argument of sum(Delta * conj(D)) (the Procrustes rotation).
    let mut acc = [0.0, 0.0];
    for l in links.iter().filter(|l| straight(l)) {
        acc = add(acc, cmul(l.delta, [l.d_len[0], -l.d_len[1]]));
    }
    // `rot_angle` is counter-clockwise (complex argument); headings are clockwise, hence the sign flips.
    let rot_angle = if norm(acc) > 0.0 {
        arg(acc)
    } else {
        out.notes.push("no straight link with steps: heading offset set to zero".into());
        0.0
    };
    out.heading_offset_rad = wrap_pi(-rot_angle);
    let rot = unit_rot(rot_angle);

    let mut sq = 0.0;
    let mut seg: Option<LabelledSegment> = None;
    for l in &links {
        let (a, b) = (truth[l.i], truth[l.i + 1]);
        let pa = [a.x_m, a.y_m];
        // A link continues the current segment only when it starts where the last one ended.
        let continues = seg.as_ref().is_some_and(|s| s.t_end_s() == a.t_s && s.floor == a.floor);
        if !continues {
            if let Some(s) = seg.take() {
                out.segments.push(s);
            }
            seg = Some(LabelledSegment { floor: a.floor, t_s: vec![a.t_s], xy_m: vec![pa], step_t_s: vec![] });
        }
        let s = seg.as_mut().expect("segment was just ensured");

        let residual = norm(sub(cmul(rot, l.d_len), l.delta));
        sq += residual * residual;
        let mode = if l.steps < cfg.min_link_steps_count || l.n_steps <= 0.0 {
            LinkMode::Time
        } else if straight(l) {
            LinkMode::Similarity
        } else {
            LinkMode::Traverse
        };
        let sa = dr.at(a.t_s);
        let mut extra_rotation_rad = f64::NAN;
        match mode {
            LinkMode::Time => {}
            LinkMode::Similarity => {
                let c = cdiv(l.delta, l.d_unit);
                extra_rotation_rad = wrap_pi(rot_angle - arg(c));
                for &t in dr.knots_between(a.t_s, b.t_s) {
                    s.t_s.push(t);
                    s.xy_m.push(add(pa, cmul(c, sub(dr.at(t).unit, sa.unit))));
                }
            }
            LinkMode::Traverse => {
                let closure = sub(cmul(rot, l.d_len), l.delta);
                for &t in dr.knots_between(a.t_s, b.t_s) {
                    let st = dr.at(t);
                    let frac = (st.count - sa.count) / l.n_steps;
                    let p = add(pa, cmul(rot, sub(st.len, sa.len)));
                    s.t_s.push(t);
                    s.xy_m.push(sub(p, [frac * closure[0], frac * closure[1]]));
                }
            }
        }
        s.t_s.push(b.t_s);
        s.xy_m.push([b.x_m, b.y_m]);
        let lo = steps.partition_point(|x| x.t_s < a.t_s);
        let hi = steps.partition_point(|x| x.t_s <= b.t_s);
        for st in &steps[lo..hi] {
            if s.step_t_s.last() != Some(&st.t_s) {
                s.step_t_s.push(st.t_s);
            }
        }
        out.links.push(LinkReport {
            t_start_s: a.t_s,
            t_end_s: b.t_s,
            floor: a.floor,
            truth_distance_m: norm(l.delta),
            steps: l.steps,
            pdr_path_length_m: l.path_m,
            mode,
            residual_m: residual,
            labelled_step_length_m: if l.n_steps > 0.0 && mode != LinkMode::Time {
                match mode {
                    LinkMode::Similarity => norm(l.delta) / norm(l.d_unit),
                    _ => l.path_m / l.n_steps,
                }
            } else {
                f64::NAN
            },
            extra_rotation_rad,
        });
    }
    if let Some(s) = seg.take() {
        out.segments.push(s);
    }
    out.residual_rms_m = (sq / out.links.len() as f64).sqrt();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn cfg() -> SurveyConfig {
        SurveyConfig::default()
    }

    fn tp(t_s: f64, x_m: f64, y_m: f64, floor: i32) -> TruthPoint {
        TruthPoint { t_s, x_m, y_m, floor }
    }

    /// A synthetic walker: steps every 0.5 s of `step_m`, following `heading(t)` (true, site frame).
    fn walk(n: usize, step_m: f64, heading: impl Fn(usize) -> f64) -> (Vec<f64>, Vec<[f64; 2]>, Vec<f64>) {
        let mut t = vec![0.0];
        let mut p = vec![[0.0, 0.0]];
        let mut h = vec![];
        for j in 0..n {
            let psi = heading(j);
            let q = p[j];
            p.push([q[0] + step_m * psi.sin(), q[1] + step_m * psi.cos()]);
            t.push(0.5 * (j + 1) as f64);
            h.push(psi);
        }
        (t, p, h)
    }

    #[test]
    fn an_l_shaped_walk_is_reproduced_with_a_heading_offset_and_wrong_step_length() {
        // 20 steps north, then 20 steps east, 0.75 m each. The phone's heading is off by 0.4 rad and its PDR
        // step length is 20 % long; truth points only at the start, the corner and the end.
        let (t, p, h) = walk(40, 0.75, |j| if j < 20 { 0.0 } else { FRAC_PI_2 });
        let steps: Vec<SurveyStep> =
            (0..40).map(|j| SurveyStep { t_s: t[j + 1], heading_rad: h[j] + 0.4, length_m: 0.9 }).collect();
        let truth = [tp(t[0], 0.0, 0.0, 1), tp(t[20], p[20][0], p[20][1], 1), tp(t[40], p[40][0], p[40][1], 1)];
        let lab = label_walk("L", &truth, &steps, &cfg()).unwrap();
        assert_eq!(lab.segments.len(), 1);
        assert_eq!(lab.links.len(), 2);
        assert!(lab.links.iter().all(|l| l.mode == LinkMode::Similarity && l.steps == 20));
        assert!((wrap_pi(lab.heading_offset_rad + 0.4)).abs() < 1e-9, "{}", lab.heading_offset_rad);
        for l in &lab.links {
            // PDR overshoots each 15 m leg by 3 m.
            assert!((l.residual_m - 3.0).abs() < 1e-9, "{}", l.residual_m);
            assert!((l.labelled_step_length_m - 0.75).abs() < 1e-9);
        }
        // Every step lands where the walker was.
        for j in 0..=40 {
            let q = lab.position_at(t[j]).unwrap();
            assert!((q.x_m - p[j][0]).hypot(q.y_m - p[j][1]) < 1e-9, "step {j}: {q:?} vs {:?}", p[j]);
            assert_eq!(q.floor, 1);
        }
        // Half-way through a step the walker is half-way between its ends.
        let q = lab.position_at(0.5 * (t[5] + t[6])).unwrap();
        let mid = [(p[5][0] + p[6][0]) / 2.0, (p[5][1] + p[6][1]) / 2.0];
        assert!((q.x_m - mid[0]).hypot(q.y_m - mid[1]) < 1e-9);
        // Outside the truth span there is no label.
        assert!(lab.position_at(-0.1).is_none() && lab.position_at(t[40] + 0.1).is_none());
    }

    #[test]
    fn a_curved_link_follows_the_heading_change() {
        // A quarter circle of 30 steps between two truth points: the labelled path bends like the walker.
        let n = 30;
        let (t, p, h) = walk(n, 0.7, |j| (j as f64 + 0.5) * FRAC_PI_2 / n as f64);
        let steps: Vec<SurveyStep> =
            (0..n).map(|j| SurveyStep { t_s: t[j + 1], heading_rad: h[j] - 1.0, length_m: 0.7 }).collect();
        let truth = [tp(0.0, 0.0, 0.0, 0), tp(t[n], p[n][0], p[n][1], 0)];
        let lab = label_walk("arc", &truth, &steps, &cfg()).unwrap();
        assert_eq!(lab.links[0].mode, LinkMode::Similarity);
        let worst = (0..=n)
            .map(|j| {
                let q = lab.position_at(t[j]).unwrap();
                (q.x_m - p[j][0]).hypot(q.y_m - p[j][1])
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
        // A straight-line interpolation would be far off in the middle of the arc.
        let chord_mid = [p[n][0] / 2.0, p[n][1] / 2.0];
        assert!((p[n / 2][0] - chord_mid[0]).hypot(p[n / 2][1] - chord_mid[1]) > 2.0);
    }

    #[test]
    fn a_loop_back_to_the_start_uses_the_traverse_and_closes() {
        // Out 10 steps east, back 10 steps west, truth at start and end (same place), plus a straight link
        // before it to fix the heading offset.
        let mut headings = vec![0.0; 10];
        headings.extend(vec![FRAC_PI_2; 10]);
        headings.extend(vec![-FRAC_PI_2; 10]);
        let (t, p, h) = walk(30, 0.7, |j| headings[j]);
        let steps: Vec<SurveyStep> =
            (0..30).map(|j| SurveyStep { t_s: t[j + 1], heading_rad: h[j] + 0.2, length_m: 0.7 }).collect();
        let truth = [tp(t[0], 0.0, 0.0, 0), tp(t[10], p[10][0], p[10][1], 0), tp(t[30], p[30][0], p[30][1], 0)];
        let lab = label_walk("loop", &truth, &steps, &cfg()).unwrap();
        assert_eq!(lab.links[1].mode, LinkMode::Traverse);
        assert!(lab.links[1].residual_m < 1e-9);
        for j in 10..=30 {
            let q = lab.position_at(t[j]).unwrap();
            assert!((q.x_m - p[j][0]).hypot(q.y_m - p[j][1]) < 1e-9, "step {j}");
        }
    }

    #[test]
    fn a_link_without_steps_is_interpolated_in_time() {
        let truth = [tp(0.0, 0.0, 0.0, 0), tp(10.0, 10.0, -20.0, 0)];
        let lab = label_walk("nosteps", &truth, &[], &cfg()).unwrap();
        assert_eq!(lab.links[0].mode, LinkMode::Time);
        let q = lab.position_at(2.5).unwrap();
        assert!((q.x_m - 2.5).abs() < 1e-12 && (q.y_m + 5.0).abs() < 1e-12);
        // The dead reckoning says the walker did not move: it misses by the whole link.
        assert!((lab.links[0].residual_m - 500f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn truth_on_two_floors_splits_into_segments() {
        let truth = [
            tp(0.0, 0.0, 0.0, 0),
            tp(10.0, 10.0, 0.0, 0),
            tp(20.0, 10.0, 5.0, 1),
            tp(30.0, 0.0, 5.0, 1),
            tp(40.0, 0.0, 9.0, 1),
        ];
        let lab = label_walk("stairs", &truth, &[], &cfg()).unwrap();
        assert_eq!(lab.segments.len(), 2);
        assert_eq!(lab.floor_changes.len(), 1);
        assert_eq!(lab.floor_changes[0].floor_from, 0);
        assert_eq!(lab.position_at(5.0).unwrap().floor, 0);
        assert!(lab.position_at(15.0).is_none(), "no label across the floor change");
        assert_eq!(lab.position_at(35.0).unwrap().floor, 1);
        assert_eq!(lab.links.len(), 3);
    }

    #[test]
    fn bad_walks_are_clear_errors() {
        let e = label_walk("w7", &[tp(0.0, 0.0, 0.0, 0)], &[], &cfg()).unwrap_err();
        assert!(matches!(e, Error::InsufficientData { .. }));
        assert!(e.to_string().contains("w7") && e.to_string().contains("at least two"), "{e}");
        let e =
            label_walk("alternating", &[tp(0.0, 0.0, 0.0, 0), tp(5.0, 1.0, 0.0, 1), tp(9.0, 0.0, 0.0, 0)], &[], &cfg())
                .unwrap_err();
        assert!(e.to_string().contains("same floor"), "{e}");
        let bad = [SurveyStep { t_s: f64::NAN, heading_rad: 0.0, length_m: 0.7 }];
        let e = label_walk("nan", &[tp(0.0, 0.0, 0.0, 0), tp(1.0, 1.0, 0.0, 0)], &bad, &cfg()).unwrap_err();
        assert!(matches!(e, Error::InvalidInput { .. }));
    }

    #[test]
    fn labels_are_finite_and_continuous_on_a_noisy_walk() {
        // Deterministic pseudo-noise on heading and timing; the labelled path must stay finite, hit every
        // truth point and never jump more than a few steps' length between samples 0.1 s apart.
        let mut x = 12345u64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 10_000) as f64 / 10_000.0 - 0.5
        };
        let n = 200;
        let (t, p, h) = walk(n, 0.7, |j| ((j / 25) as f64 * 1.3).rem_euclid(2.0 * PI));
        let steps: Vec<SurveyStep> = (0..n)
            .map(|j| SurveyStep { t_s: t[j + 1] + 0.05 * rnd(), heading_rad: h[j] + 0.3 * rnd(), length_m: 0.7 })
            .collect();
        let truth: Vec<TruthPoint> = (0..=n).step_by(13).map(|j| tp(t[j], p[j][0], p[j][1], 0)).collect();
        let lab = label_walk("noisy", &truth, &steps, &cfg()).unwrap();
        for tpnt in &truth {
            let q = lab.position_at(tpnt.t_s).unwrap();
            assert!((q.x_m - tpnt.x_m).hypot(q.y_m - tpnt.y_m) < 1e-9);
        }
        let t_end = truth.last().unwrap().t_s;
        let mut prev: Option<LabelledPosition> = None;
        let mut tt = 0.0;
        while tt <= t_end {
            let q = lab.position_at(tt).unwrap();
            assert!(q.x_m.is_finite() && q.y_m.is_finite());
            if let Some(pq) = prev {
                assert!((q.x_m - pq.x_m).hypot(q.y_m - pq.y_m) < 3.0);
            }
            prev = Some(q);
            tt += 0.1;
        }
        assert!(lab.residual_rms_m.is_finite());
    }
}
