//! Where a walk starts, and the one rule for the known start.
//!
//! - A known start pose ([`StartPose`], `--init truth`): position, floor and walking heading at a time. The
//!   competitions' known start is the first truth point with the heading of the chord to the first truth
//!   point at least `pdr.init_baseline_m` away ([`known_start_truth_points`] says which points that uses;
//!   `replay::truth_start_pose` turns them into a pose).
//! - A start from WiFi alone (`--init wifi`): the attitude filter references its heading to the local
//!   magnetic field at alignment (chapter 3), so the dead-reckoned track has the right shape but an unknown
//!   rotation against the site frame (the local field is not north indoors, and the phone need not point
//!   where the walker goes). [`WifiStart`] collects the accepted WiFi fixes next to the dead-reckoned track
//!   at the same moments and fits the rotation and the translation that carry the track onto the fixes
//!   (a robust 2-D Procrustes fit). Once the rotation is known well enough the filter starts there; until
//!   then the strategies that output the filter output the WiFi fixes alone.

use std::collections::VecDeque;

use super::FusionConfig;
use crate::config::Config;
use crate::filter::FilterInit;
use crate::recording::TruthPoint;
use crate::stats::median_in_place;
use crate::units::{deg_to_rad, wrap_pi};

/// A known start: where the walker is at `t_s` and where it walks, with its uncertainty. It is exactly the
/// position filter's initial state ([`FilterInit`]), so the engine starts the filter from it as it is.
pub type StartPose = FilterInit;

/// How the engine gets its start.
pub(crate) enum Start {
    /// Waiting for the known start time (and the attitude).
    Pose(StartPose),
    /// Fitting the rotation from WiFi fixes (the Kalman filter's start from nothing).
    Wifi(Box<WifiStart>),
    /// Waiting for the first scan with candidate RPs (the particle filter's start from nothing).
    FirstScan,
    /// Running (or no start needed).
    Done,
}

/// The known start of `--init truth` uses the truth points `0..n` of this count: the first (the position)
/// and every one up to and including the first at least `baseline_m` from it (the chord that gives the
/// heading). Without such a point the heading comes from the attitude alone and only the first is used.
/// 0 when there is no truth. Scoring leaves these points out.
pub fn known_start_truth_points(truth: &[TruthPoint], baseline_m: f64) -> usize {
    let Some(p0) = truth.first() else { return 0 };
    match truth.iter().skip(1).position(|p| (p.x_m - p0.x_m).hypot(p.y_m - p0.y_m) >= baseline_m) {
        Some(k) => k + 2,
        None => 1,
    }
}

/// The estimator's initial state from a WiFi heading fit (the WiFi start, and the re-fit after a
/// divergence): the fitted position at `t_s`, the walking heading `raw_heading_rad + fit.offset_rad`, and
/// sigmas no smaller than the configured floors.
pub(crate) fn init_from_fit(fit: &HeadingFit, t_s: f64, raw_heading_rad: f64, floor: i32, cfg: &Config) -> FilterInit {
    FilterInit {
        t_s,
        x_m: fit.x_m,
        y_m: fit.y_m,
        heading_rad: raw_heading_rad + fit.offset_rad,
        floor,
        position_sigma_m: Some(fit.position_sigma_m.max(cfg.wifi.min_sigma_m)),
        heading_sigma_rad: Some(fit.offset_sigma_rad.max(deg_to_rad(cfg.filter.init_heading_sigma_deg))),
    }
}

/// The result of the WiFi start's fit.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HeadingFit {
    /// Rotation from the attitude track's heading to the site-frame walking heading, radians (walking
    /// heading = attitude heading + this).
    pub offset_rad: f64,
    /// Its standard deviation, radians.
    pub offset_sigma_rad: f64,
    /// Time of the fitted position (the last step before the newest fix), seconds.
    pub t_s: f64,
    /// Fitted position at that time, east, metres.
    pub x_m: f64,
    /// Fitted position, north, metres.
    pub y_m: f64,
    /// Its standard deviation per axis, metres.
    pub position_sigma_m: f64,
    /// Fixes in the fit, and how many of them are inliers.
    pub fixes: usize,
    /// Inliers.
    pub inliers: usize,
    /// RMS distance of the inliers from the fitted track, metres.
    pub residual_rms_m: f64,
    /// Span of the dead-reckoned track between the fixes, metres.
    pub baseline_m: f64,
}

#[derive(Clone, Copy, Debug)]
struct FitPoint {
    w: [f64; 2],
    d: [f64; 2],
}

/// Collects fixes against the dead-reckoned track and fits the rotation (see the module documentation).
#[derive(Clone, Debug, Default)]
pub struct WifiStart {
    dr: [f64; 2],
    last_step_t_s: Option<f64>,
    last_heading_rad: f64,
    points: VecDeque<FitPoint>,
    /// Fits tried.
    pub attempts: u64,
}

/// Rotation of a track by `theta` (a heading offset: heading h becomes h + theta, clockwise).
fn rotate(theta: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}

impl WifiStart {
    /// One step of the raw dead-reckoned track (attitude heading, no offset).
    pub fn step(&mut self, t_s: f64, length_m: f64, heading_rad: f64) {
        let (s, c) = heading_rad.sin_cos();
        self.dr[0] += length_m * s;
        self.dr[1] += length_m * c;
        self.last_step_t_s = Some(t_s);
        self.last_heading_rad = heading_rad;
    }

    /// Time and raw heading of the last step.
    pub fn last_step(&self) -> Option<(f64, f64)> {
        self.last_step_t_s.map(|t| (t, self.last_heading_rad))
    }

    /// An accepted WiFi fix: paired with the track at the last step (a fix applies to the state at the last
    /// step). Keeps the newest `init_max_fixes_count`.
    pub fn fix(&mut self, x_m: f64, y_m: f64, cfg: &FusionConfig) {
        if self.last_step_t_s.is_none() || !(x_m.is_finite() && y_m.is_finite()) {
            return;
        }
        self.points.push_back(FitPoint { w: [x_m, y_m], d: self.dr });
        while self.points.len() > cfg.init_max_fixes_count {
            self.points.pop_front();
        }
    }

    /// The fit, when the fixes determine the rotation well enough. `min_sigma_m` floors the fixes' scatter.
    pub fn try_fit(&mut self, cfg: &FusionConfig, min_sigma_m: f64) -> Option<HeadingFit> {
        let n = self.points.len();
        let (t_last, _) = self.last_step()?;
        if n < cfg.init_min_fixes_count {
            return None;
        }
        let pts: Vec<FitPoint> = self.points.iter().copied().collect();
        let mut baseline: f64 = 0.0;
        for (i, a) in pts.iter().enumerate() {
            for b in &pts[i + 1..] {
                baseline = baseline.max((a.d[0] - b.d[0]).hypot(a.d[1] - b.d[1]));
            }
        }
        if baseline < cfg.init_min_baseline_m {
            return None;
        }
        self.attempts += 1;
        let gate2 = cfg.init_inlier_m * cfg.init_inlier_m;
        // Coarse search: for each rotation the translation is the per-axis median of the residuals, and
        // the cost is truncated at the inlier radius so a few wild fixes cannot pull the rotation.
        let step = deg_to_rad(cfg.init_heading_grid_deg);
        let count = (std::f64::consts::TAU / step).ceil() as usize;
        let (mut rx, mut ry) = (vec![0.0; n], vec![0.0; n]);
        // The median reorders its input; the residuals are needed in order for the cost.
        let mut scratch = vec![0.0; n];
        let mut median_of = |v: &[f64]| {
            scratch.copy_from_slice(v);
            median_in_place(&mut scratch).unwrap_or(0.0)
        };
        let mut best = (f64::INFINITY, 0.0, [0.0, 0.0]);
        for k in 0..count {
            let theta = -std::f64::consts::PI + k as f64 * step;
            for (i, p) in pts.iter().enumerate() {
                let r = rotate(theta, p.d);
                rx[i] = p.w[0] - r[0];
                ry[i] = p.w[1] - r[1];
            }
            let c = [median_of(&rx), median_of(&ry)];
            let cost: f64 = rx.iter().zip(&ry).map(|(x, y)| ((x - c[0]).powi(2) + (y - c[1]).powi(2)).min(gate2)).sum();
            if cost < best.0 {
                best = (cost, theta, c);
            }
        }
        let (_, mut theta, mut c) = best;
        // Refinement: least squares (closed form) on the inliers, a few rounds.
        let mut inliers: Vec<usize> = Vec::new();
        for _ in 0..4 {
            inliers = (0..n)
                .filter(|&i| {
                    let r = rotate(theta, pts[i].d);
                    (pts[i].w[0] - r[0] - c[0]).powi(2) + (pts[i].w[1] - r[1] - c[1]).powi(2) <= gate2
                })
                .collect();
            if inliers.len() < 2 {
                return None;
            }
            let m = inliers.len() as f64;
            let mut wm = [0.0, 0.0];
            let mut dm = [0.0, 0.0];
            for &i in &inliers {
                wm[0] += pts[i].w[0] / m;
                wm[1] += pts[i].w[1] / m;
                dm[0] += pts[i].d[0] / m;
                dm[1] += pts[i].d[1] / m;
            }
            // theta maximising sum w' . R(theta) d' over the centred pairs.
            let (mut sc, mut ss) = (0.0, 0.0);
            for &i in &inliers {
                let (we, wn) = (pts[i].w[0] - wm[0], pts[i].w[1] - wm[1]);
                let (de, dn) = (pts[i].d[0] - dm[0], pts[i].d[1] - dm[1]);
                sc += we * de + wn * dn;
                ss += we * dn - wn * de;
            }
            theta = ss.atan2(sc);
            let r = rotate(theta, dm);
            c = [wm[0] - r[0], wm[1] - r[1]];
        }
        let m = inliers.len();
        if m < cfg.init_min_fixes_count || (m as f64) < cfg.init_min_inlier_ratio * n as f64 {
            return None;
        }
        let mut dm = [0.0, 0.0];
        for &i in &inliers {
            dm[0] += pts[i].d[0] / m as f64;
            dm[1] += pts[i].d[1] / m as f64;
        }
        let (mut ss_res, mut spread2) = (0.0, 0.0);
        for &i in &inliers {
            let r = rotate(theta, pts[i].d);
            ss_res += (pts[i].w[0] - r[0] - c[0]).powi(2) + (pts[i].w[1] - r[1] - c[1]).powi(2);
            spread2 += (pts[i].d[0] - dm[0]).powi(2) + (pts[i].d[1] - dm[1]).powi(2);
        }
        // Per-axis scatter of the fixes about the fitted track (3 parameters fitted from 2m numbers).
        let dof = (2 * m).saturating_sub(3).max(1) as f64;
        let sigma_w = (ss_res / dof).sqrt().max(min_sigma_m);
        if spread2 <= 0.0 {
            return None;
        }
        // Small-angle: a rotation error dtheta moves a point at distance r from the centroid by r dtheta.
        let sigma_theta = sigma_w / spread2.sqrt();
        if sigma_theta > deg_to_rad(cfg.init_max_heading_sigma_deg) {
            return None;
        }
        let r_now = rotate(theta, self.dr);
        let lever = (self.dr[0] - dm[0]).hypot(self.dr[1] - dm[1]);
        let pos_sigma = (sigma_w * sigma_w / m as f64 + (sigma_theta * lever).powi(2)).sqrt();
        Some(HeadingFit {
            offset_rad: wrap_pi(theta),
            offset_sigma_rad: sigma_theta,
            t_s: t_last,
            x_m: c[0] + r_now[0],
            y_m: c[1] + r_now[1],
            position_sigma_m: pos_sigma,
            fixes: n,
            inliers: m,
            residual_rms_m: (ss_res / m as f64).sqrt(),
            baseline_m: baseline,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::magnetic::synthetic::Rng;
    use crate::Config;

    /// A walk with turns seen by a dead reckoning rotated by `offset` (raw heading = true heading -
    /// offset); fixes every 4 steps with noise and some wild ones.
    fn run(offset: f64, seed: u64, wild_every: usize) -> (Option<HeadingFit>, [f64; 2]) {
        let cfg = Config::default().fusion;
        let mut rng = Rng::new(seed);
        let mut s = WifiStart::default();
        let (mut x, mut y) = (20.0, 30.0);
        let legs = [(30, 0.3), (25, 1.9), (40, -1.0)];
        let mut k = 0;
        let mut fit = None;
        'walk: for (n, h) in legs {
            for _ in 0..n {
                x += 0.7 * f64::sin(h);
                y += 0.7 * f64::cos(h);
                s.step(k as f64 * 0.5, 0.7, h - offset);
                k += 1;
                if k % 4 == 0 {
                    let wild = wild_every > 0 && (k / 4) % wild_every == 0;
                    let e = if wild { 30.0 } else { 3.0 };
                    s.fix(x + e * rng.normal(), y + e * rng.normal(), &cfg);
                    fit = s.try_fit(&cfg, 2.0);
                    if fit.is_some() {
                        break 'walk;
                    }
                }
            }
        }
        (fit, [x, y])
    }

    #[test]
    fn the_rotation_is_found_from_noisy_fixes_with_outliers() {
        for (offset, seed) in [(0.0, 1), (2.5, 2), (-1.2, 3), (3.1, 4)] {
            let (fit, truth) = run(offset, seed, 4);
            let fit = fit.unwrap_or_else(|| panic!("no fit for offset {offset}"));
            let err = wrap_pi(fit.offset_rad - offset).abs();
            assert!(err < 4.0 * fit.offset_sigma_rad.max(deg_to_rad(2.0)), "offset {offset}: {fit:?}");
            assert!(err < deg_to_rad(15.0), "offset {offset}: {fit:?}");
            let pos_err = (fit.x_m - truth[0]).hypot(fit.y_m - truth[1]);
            assert!(pos_err < 3.0 * fit.position_sigma_m + 2.0, "position error {pos_err}: {fit:?}");
            assert!(fit.inliers < fit.fixes || fit.fixes < 8, "{fit:?}");
        }
    }

    #[test]
    fn the_known_start_uses_the_first_point_and_the_chord_to_the_first_far_one() {
        let pt = |t: f64, x: f64| TruthPoint { t_s: t, x_m: x, y_m: 0.0, floor: 0 };
        assert_eq!(known_start_truth_points(&[], 8.0), 0);
        assert_eq!(known_start_truth_points(&[pt(0.0, 0.0)], 8.0), 1);
        let walk = [pt(0.0, 0.0), pt(5.0, 3.0), pt(9.0, 7.9), pt(12.0, 8.0), pt(20.0, 20.0)];
        assert_eq!(known_start_truth_points(&walk, 8.0), 4);
        assert_eq!(known_start_truth_points(&walk, 2.0), 2);
        assert_eq!(known_start_truth_points(&walk, 100.0), 1);
    }

    #[test]
    fn no_fit_without_a_baseline_or_enough_fixes() {
        let cfg = Config::default().fusion;
        let mut s = WifiStart::default();
        assert!(s.try_fit(&cfg, 2.0).is_none());
        // Standing still: fixes scatter, the track does not move.
        s.step(0.0, 0.0, 0.0);
        let mut rng = Rng::new(9);
        for _ in 0..20 {
            s.fix(5.0 + 3.0 * rng.normal(), 5.0 + 3.0 * rng.normal(), &cfg);
        }
        assert!(s.try_fit(&cfg, 2.0).is_none());
        assert_eq!(s.points.len(), 20.min(cfg.init_max_fixes_count));
    }
}
