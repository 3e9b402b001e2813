//! Offline smoothing for the particle filter (issue 15, item 5): the particles' past, and a backward pass
//! over their ancestry.
//!
//! Each time the filter's state changes (a step, a scan, a magnetic match, a floor change) the particles'
//! positions, floors and weights are kept as a snapshot, with each particle's index in the snapshot before
//! (resampling copies particles, so several share one ancestor; a particle drawn afresh from a scan has
//! none). At the end, the final weights flow back along the ancestry: a snapshot's particle weighs the sum
//! of the final weights of its descendants. That is the posterior of the position at that time given the
//! whole walk, not only what came before (the genealogy smoother of sequential Monte Carlo). Early in a
//! long walk the ancestry collapses onto one lineage, the one every later scan and step agrees with, which
//! is what someone post-processing a log wants. Where no final particle descends from a snapshot (the
//! cloud was redrawn after it), the snapshot's own filtered weights take over.
//!
//! Memory: 20 bytes per particle and snapshot (about 50 MB for a 30-minute walk with 1000 particles), so
//! it is kept only when `particle.enable_smoothing` asks for it; a phone never does.

use crate::pdr::Step;
use crate::trajectory::{Epoch, EpochKind, Trajectory};

/// The ancestor of a particle drawn afresh.
const NO_PARENT: u32 = u32::MAX;

/// One point of the smoothed track: a snapshot's time and the position given the whole walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothedPoint {
    /// Time of the snapshot, s.
    pub t_s: f64,
    /// East, north, m.
    pub xy_m: [f64; 2],
    /// The floor with the most smoothed weight.
    pub floor: i32,
    /// Spread of the smoothed weights on that floor (plus the covariance floor), m^2.
    pub cov_xy_m2: [[f64; 2]; 2],
}

/// The particles' past (module documentation).
#[derive(Clone, Debug, Default)]
pub struct ParticleHistory {
    n: usize,
    covariance_floor_m: f64,
    t_s: Vec<f64>,
    xy_m: Vec<[f32; 2]>,
    floor: Vec<i32>,
    w: Vec<f32>,
    /// Per snapshot and particle, its ancestor's index in the snapshot before.
    parent: Vec<u32>,
    /// Each live particle's ancestor in the last snapshot.
    lineage: Vec<u32>,
    /// The latest observation time seen.
    now_s: f64,
}

impl ParticleHistory {
    /// An empty history for `n` particles; every particle starts without a past.
    pub fn new(n: usize, covariance_floor_m: f64) -> ParticleHistory {
        ParticleHistory {
            n,
            covariance_floor_m,
            lineage: vec![NO_PARENT; n],
            now_s: f64::NEG_INFINITY,
            ..ParticleHistory::default()
        }
    }

    /// Snapshots kept.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True before the first snapshot.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Resampling made particle `i` a copy of particle `source[i]`.
    pub fn resampled(&mut self, source: &[usize]) {
        let old = self.lineage.clone();
        for (l, &j) in self.lineage.iter_mut().zip(source) {
            *l = old.get(j).copied().unwrap_or(NO_PARENT);
        }
    }

    /// An observation at `t_s` is about to change the particles: the next snapshot is at least that late
    /// (a scan between two steps weighs the particles of the last step).
    pub fn advance_to(&mut self, t_s: f64) {
        if t_s.is_finite() {
            self.now_s = self.now_s.max(t_s);
        }
    }

    /// Particle `i` was drawn afresh: it has no past.
    pub fn fresh(&mut self, i: usize) {
        if let Some(l) = self.lineage.get_mut(i) {
            *l = NO_PARENT;
        }
    }

    /// Every particle was drawn afresh (a restart).
    pub fn all_fresh(&mut self) {
        self.lineage.iter_mut().for_each(|l| *l = NO_PARENT);
    }

    /// Keeps the particles' state at `t_s` (or the latest observation's time, when later) as a snapshot.
    /// Slices of another length than the history's are
    /// ignored (a filter keeps its particle count).
    pub fn record(&mut self, t_s: f64, x: &[f64], y: &[f64], floor: &[i32], w: &[f64]) {
        let n = self.n;
        if x.len() != n || y.len() != n || floor.len() != n || w.len() != n {
            return;
        }
        self.now_s = self.now_s.max(t_s);
        self.t_s.push(self.now_s);
        self.xy_m.extend(x.iter().zip(y).map(|(&a, &b)| [a as f32, b as f32]));
        self.floor.extend_from_slice(floor);
        self.w.extend(w.iter().map(|&v| v as f32));
        self.parent.extend_from_slice(&self.lineage);
        for (i, l) in self.lineage.iter_mut().enumerate() {
            *l = i as u32;
        }
    }

    /// The backward pass from the live particles' weights `w_now`: one point per snapshot, in time order.
    pub fn smooth(&self, w_now: &[f64]) -> Vec<SmoothedPoint> {
        let (n, count) = (self.n, self.t_s.len());
        let mut out = Vec::with_capacity(count);
        if count == 0 || w_now.len() != n {
            return out;
        }
        let mut wk = vec![0.0; n];
        for (l, &w) in self.lineage.iter().zip(w_now) {
            if *l != NO_PARENT {
                wk[*l as usize] += w;
            }
        }
        let mut prev = vec![0.0; n];
        for k in (0..count).rev() {
            let base = k * n;
            let alive: f64 = wk.iter().sum();
            if alive.is_nan() || alive <= 1e-300 {
                // No live particle descends from this snapshot: its own filtered weights.
                for (v, &w) in wk.iter_mut().zip(&self.w[base..base + n]) {
                    *v = w as f64;
                }
            }
            out.push(self.summarise(k, &wk));
            prev.iter_mut().for_each(|v| *v = 0.0);
            for (j, &v) in wk.iter().enumerate() {
                let p = self.parent[base + j];
                if p != NO_PARENT {
                    prev[p as usize] += v;
                }
            }
            std::mem::swap(&mut wk, &mut prev);
        }
        out.reverse();
        out
    }

    /// Weighted mean and spread of snapshot `k` on its heaviest floor.
    fn summarise(&self, k: usize, w: &[f64]) -> SmoothedPoint {
        let base = k * self.n;
        let floors = &self.floor[base..base + self.n];
        let xy = &self.xy_m[base..base + self.n];
        let mut per_floor: Vec<(i32, f64)> = Vec::new();
        for (&f, &v) in floors.iter().zip(w) {
            match per_floor.iter_mut().find(|e| e.0 == f) {
                Some(e) => e.1 += v,
                None => per_floor.push((f, v)),
            }
        }
        let floor = per_floor.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map_or(0, |e| e.0);
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for ((&f, p), &v) in floors.iter().zip(xy).zip(w) {
            if f == floor {
                sx += v * p[0] as f64;
                sy += v * p[1] as f64;
                sw += v;
            }
        }
        let mean = if sw > 0.0 { [sx / sw, sy / sw] } else { [f64::NAN, f64::NAN] };
        let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
        for ((&f, p), &v) in floors.iter().zip(xy).zip(w) {
            if f == floor && sw > 0.0 {
                let (dx, dy) = (p[0] as f64 - mean[0], p[1] as f64 - mean[1]);
                cxx += v * dx * dx / sw;
                cxy += v * dx * dy / sw;
                cyy += v * dy * dy / sw;
            }
        }
        let f2 = self.covariance_floor_m.powi(2);
        SmoothedPoint { t_s: self.t_s[k], xy_m: mean, floor, cov_xy_m2: [[cxx + f2, cxy], [cxy, cyy + f2]] }
    }
}

/// `causal` with every epoch from the smoother's first point on moved to the smoothed position, floor and
/// covariance of the last point no later than it (the heading and the epoch kinds stay).
pub fn smoothed_trajectory(causal: &Trajectory, track: &[SmoothedPoint]) -> Trajectory {
    let mut out = causal.clone();
    out.strategy = format!("{}-smooth", causal.strategy);
    let mut next = 0;
    for e in &mut out.epochs {
        while next < track.len() && track[next].t_s <= e.t_s {
            next += 1;
        }
        let Some(p) = next.checked_sub(1).map(|i| track[i]) else { continue };
        if p.xy_m.iter().all(|v| v.is_finite()) {
            e.x_m = p.xy_m[0];
            e.y_m = p.xy_m[1];
            e.floor = p.floor;
            // The ancestry of an early state collapses onto a few lineages (path degeneracy), so their
            // spread understates what is still unknown there: never below the causal covariance.
            let trace = |c: &[[f64; 2]; 2]| c[0][0] + c[1][1];
            if trace(&p.cov_xy_m2) > trace(&e.cov_xy_m2) {
                e.cov_xy_m2 = p.cov_xy_m2;
            }
        }
    }
    out.notes.push("smoothed offline: every position given the whole walk (not causal)".into());
    out
}

/// Steps after the smoothed start the rotation and scale of the steps before it are fitted on.
const FIT_STEPS: usize = 30;
/// The fit needs this much walking after the start, m.
const FIT_MIN_PATH_M: f64 = 5.0;
/// The fitted step-length scale is kept within this ratio of the step model's.
const FIT_SCALE_RANGE: (f64, f64) = (0.8, 1.25);
/// Dead reckoning drifts by about this share of the distance walked (the heading's error over a minute or
/// two of walking): the standard deviation added per metre walked back, m/m.
const BACKFILL_DRIFT_RATIO: f64 = 0.1;

/// The smoothed trajectory before the filter's first estimate (the scans before it matched nothing well
/// enough to start from): hindsight knows where the walk went next, so the steps before the start are
/// dead-reckoned back from the smoothed start, in the direction and at the scale that fit the smoothed track
/// of the first steps after it (a least-squares rotation and scale of the step vectors onto the smoothed
/// displacements, `w = sum(s conj(r)) / sum(|r|^2)` with east + i north). The epochs get kind `step`, the
/// start's floor, and a covariance that grows by `BACKFILL_DRIFT_RATIO` of the distance walked back; one more
/// at the recording's start holds the place before the first step. Nothing is added without steps after the
/// start to fit on. `steps` are in the site frame the trajectory's headings use.
pub fn backfill_before_start(traj: &mut Trajectory, steps: &[Step]) {
    let Some(first) = traj.epochs.first().copied() else { return };
    // The steps up to the start: the start's position is where the last of them left the walker.
    let pre: Vec<&Step> = steps.iter().filter(|s| s.event.t_s <= first.t_s).collect();
    if !pre.iter().any(|s| s.event.t_s < first.t_s) {
        return;
    }
    let vector = |s: &Step| (s.length_m * s.heading_rad.sin(), s.length_m * s.heading_rad.cos());
    // The smoothed position at a time: the last epoch no later than it.
    let position_at = |t: f64| {
        let i = traj.epochs.partition_point(|e| e.t_s <= t);
        traj.epochs[i.saturating_sub(1)]
    };
    let (mut num_re, mut num_im, mut den, mut path_m) = (0.0, 0.0, 0.0, 0.0);
    let mut prev = first;
    for s in steps.iter().filter(|s| s.event.t_s > first.t_s).take(FIT_STEPS) {
        let here = position_at(s.event.t_s);
        let (de, dn) = (here.x_m - prev.x_m, here.y_m - prev.y_m);
        let (re, rn) = vector(s);
        // (de + i dn) * conj(re + i rn)
        num_re += de * re + dn * rn;
        num_im += dn * re - de * rn;
        den += re * re + rn * rn;
        path_m += s.length_m;
        prev = here;
    }
    if path_m < FIT_MIN_PATH_M || den <= 0.0 {
        return;
    }
    let (w_re, w_im) = (num_re / den, num_im / den);
    let norm = w_re.hypot(w_im);
    if !(norm > 0.0 && norm.is_finite()) {
        return;
    }
    let scale = norm.clamp(FIT_SCALE_RANGE.0, FIT_SCALE_RANGE.1);
    let (u_re, u_im) = (scale * w_re / norm, scale * w_im / norm);
    // Multiplying east + i north by e^(i a) turns the heading (clockwise from north) by -a.
    let dheading_rad = -w_im.atan2(w_re);
    let var0 = 0.5 * (first.cov_xy_m2[0][0] + first.cov_xy_m2[1][1]);
    let mut back = Vec::with_capacity(pre.len() + 1);
    let (mut x, mut y, mut walked_m) = (first.x_m, first.y_m, 0.0);
    let epoch = |t_s: f64, x_m: f64, y_m: f64, heading_rad: f64, walked_m: f64| {
        let var = var0 + (BACKFILL_DRIFT_RATIO * walked_m).powi(2);
        Epoch {
            t_s,
            x_m,
            y_m,
            floor: first.floor,
            heading_rad,
            cov_xy_m2: [[var, 0.0], [0.0, var]],
            kind: EpochKind::Step,
        }
    };
    for s in pre.iter().rev() {
        // The walker is here once this step is done (a step at the start's own time is the start's epoch).
        if s.event.t_s < first.t_s {
            back.push(epoch(s.event.t_s, x, y, s.heading_rad + dheading_rad, walked_m));
        }
        let (re, rn) = vector(s);
        x -= u_re * re - u_im * rn;
        y -= u_re * rn + u_im * re;
        walked_m += scale * s.length_m;
    }
    let t0 = pre[0].event.t_s;
    if t0 > 0.0 {
        back.push(epoch(0.0, x, y, pre[0].heading_rad + dheading_rad, walked_m));
    }
    back.reverse();
    traj.epochs.splice(0..0, back);
    traj.notes.push(format!(
        "smoothed offline: {} steps before the filter's first estimate dead-reckoned back from it (turned {:.1} deg, \
         scale {:.2})",
        pre.iter().filter(|s| s.event.t_s < first.t_s).count(),
        crate::units::rad_to_deg(dheading_rad),
        scale
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(t_s: f64, heading_rad: f64) -> Step {
        let event = crate::pdr::StepEvent {
            t_s,
            period_s: 0.5,
            f_hz: 2.0,
            accel_var_m2s4: 1.0,
            swing_mps2: 4.0,
            first_of_bout: false,
        };
        Step { event, length_m: 0.7, heading_rad, dheading_rad: 0.0 }
    }

    fn epoch_at(t_s: f64, x_m: f64, y_m: f64) -> Epoch {
        Epoch { t_s, x_m, y_m, floor: 2, heading_rad: 0.0, cov_xy_m2: [[1.0, 0.0], [0.0, 1.0]], kind: EpochKind::Step }
    }

    #[test]
    fn the_steps_before_the_start_are_walked_back_in_the_direction_the_smoothed_track_took() {
        // The walker goes north at 0.7 m a step, two steps a second, from (10, 0). The steps say east (the
        // attitude's heading before the site frame was known: 90 deg off); the filter starts at t = 10 s.
        let steps: Vec<Step> = (1..=40).map(|k| step(0.5 * k as f64, std::f64::consts::FRAC_PI_2)).collect();
        let truth_y = |t: f64| 1.4 * t;
        let epochs: Vec<Epoch> = (20..=40).map(|k| epoch_at(0.5 * k as f64, 10.0, truth_y(0.5 * k as f64))).collect();
        let mut traj = Trajectory { strategy: "pf-smooth".into(), epochs, fixes: vec![], notes: vec![] };
        backfill_before_start(&mut traj, &steps);
        assert_eq!(traj.epochs.len(), 21 + 19 + 1);
        assert_eq!(traj.epochs[0].t_s, 0.0);
        assert!(traj.epochs.windows(2).all(|w| w[0].t_s < w[1].t_s));
        for e in &traj.epochs[..20] {
            assert!((e.x_m - 10.0).abs() < 1e-6 && (e.y_m - truth_y(e.t_s)).abs() < 1e-6, "{e:?}");
            assert_eq!(e.floor, 2);
            assert!(e.heading_rad.abs() < 1e-9, "turned onto north: {}", e.heading_rad);
        }
        // Farther back, less certain.
        assert!(traj.epochs[0].cov_xy_m2[0][0] > traj.epochs[19].cov_xy_m2[0][0]);
        assert!(traj.notes[0].contains("19 steps before"), "{:?}", traj.notes);
    }

    #[test]
    fn without_walking_after_the_start_nothing_is_added() {
        let steps: Vec<Step> = (1..=5).map(|k| step(0.5 * k as f64, 0.0)).collect();
        let mut traj = Trajectory {
            strategy: "pf-smooth".into(),
            epochs: vec![epoch_at(2.0, 0.0, 0.0)],
            fixes: vec![],
            notes: vec![],
        };
        backfill_before_start(&mut traj, &steps);
        assert_eq!(traj.epochs.len(), 1);
        assert!(traj.notes.is_empty());
    }

    fn snapshot(h: &mut ParticleHistory, t: f64, x: &[f64], w: &[f64]) {
        let y = vec![0.0; x.len()];
        h.record(t, x, &y, &vec![0; x.len()], w);
    }

    #[test]
    fn the_final_weights_flow_back_along_the_ancestry() {
        // Two hypotheses, at x = 0 and x = 10, equally likely at first; later evidence keeps only the
        // descendants of the first. The filtered estimate at t = 0 is the middle; the smoothed one is x = 0.
        let mut h = ParticleHistory::new(2, 0.0);
        snapshot(&mut h, 0.0, &[0.0, 10.0], &[0.5, 0.5]);
        // Resampling: both particles copy particle 0, then they move one metre.
        h.resampled(&[0, 0]);
        snapshot(&mut h, 1.0, &[1.0, 1.2], &[0.5, 0.5]);
        let s = h.smooth(&[0.5, 0.5]);
        assert_eq!(s.len(), 2);
        assert!((s[0].xy_m[0] - 0.0).abs() < 1e-9, "{:?}", s[0]);
        assert!((s[1].xy_m[0] - 1.1).abs() < 1e-6, "{:?}", s[1]);
        assert!(s[0].cov_xy_m2[0][0].abs() < 1e-12);
    }

    #[test]
    fn without_resampling_the_smoothed_weights_are_the_final_ones() {
        let mut h = ParticleHistory::new(2, 0.5);
        snapshot(&mut h, 0.0, &[0.0, 10.0], &[0.5, 0.5]);
        snapshot(&mut h, 1.0, &[1.0, 11.0], &[0.5, 0.5]);
        let s = h.smooth(&[0.9, 0.1]);
        assert!((s[0].xy_m[0] - 1.0).abs() < 1e-6, "{:?}", s[0]);
        assert!((s[1].xy_m[0] - 2.0).abs() < 1e-6, "{:?}", s[1]);
        // Spread 0.9 * 0.1 * 10^2 = 9 m^2, plus the floor 0.25; symmetric and positive.
        let c = s[0].cov_xy_m2;
        assert!((c[0][0] - 9.25).abs() < 1e-4 && c[0][1] == c[1][0] && c[1][1] > 0.0, "{c:?}");
    }

    #[test]
    fn a_snapshot_no_live_particle_descends_from_keeps_its_filtered_weights() {
        let mut h = ParticleHistory::new(2, 0.0);
        snapshot(&mut h, 0.0, &[0.0, 10.0], &[0.25, 0.75]);
        h.all_fresh();
        snapshot(&mut h, 1.0, &[50.0, 52.0], &[0.5, 0.5]);
        let s = h.smooth(&[0.5, 0.5]);
        assert!((s[0].xy_m[0] - 7.5).abs() < 1e-6, "{:?}", s[0]);
        assert!((s[1].xy_m[0] - 51.0).abs() < 1e-6, "{:?}", s[1]);
        assert!(s.iter().all(|p| p.xy_m[0].is_finite() && p.xy_m[1].is_finite()));
    }

    #[test]
    fn the_heaviest_floor_is_the_smoothed_floor() {
        let mut h = ParticleHistory::new(3, 0.0);
        h.record(0.0, &[0.0, 5.0, 6.0], &[0.0; 3], &[1, 2, 2], &[0.6, 0.2, 0.2]);
        let s = h.smooth(&[0.2, 0.4, 0.4]);
        assert_eq!(s[0].floor, 2);
        assert!((s[0].xy_m[0] - 5.5).abs() < 1e-6);
        assert!(ParticleHistory::new(3, 0.0).smooth(&[1.0; 3]).is_empty());
    }
}
