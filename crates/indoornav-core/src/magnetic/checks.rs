//! The magnetic source's own checks (thesis 4.3.3, 5.4) as pure functions. Level 2, which judges a fix
//! against the current estimate (the threshold rule of 4.3.3 among them), is `crate::qc::Level2`.
//!
//! - Level 1 looks at the measured profile only: match it only when its total intensity has a distinct
//!   feature, i.e. both its range and its standard deviation exceed their thresholds.
//! - Level 3: the search radius around a DR/WiFi estimate from the filter covariance (5.4, structure 2).
//! - Ours, [`ConsistencyCheck`]: a fix is confirmed only when an earlier fix, carried forward by the
//!   dead-reckoned displacement since, lands near it. Two profiles far enough apart are nearly independent
//!   looks at the field; a mismatch rarely repeats at the place the walk implies.

use std::collections::VecDeque;

use super::profile::Level1Features;
use super::{MagneticConfig, SearchRadiusMode};
use crate::qc::{largest_variance_m2, Reason};
use crate::units::gauss_to_ut;

/// Level 1 (4.3.3): `Some(Level1Flat)` when the profile's B range or standard deviation does not exceed its
/// threshold (config keys in Gauss), `None` when the profile has distinct features.
pub fn level1_check(features: &Level1Features, cfg: &MagneticConfig) -> Option<Reason> {
    let range_ok = features.b_range_ut > gauss_to_ut(cfg.level1_min_range_gauss);
    let std_ok = features.b_std_ut > gauss_to_ut(cfg.level1_min_std_gauss);
    if range_ok && std_ok {
        None
    } else {
        Some(Reason::Level1Flat)
    }
}

/// Search radius around a DR/WiFi estimate (5.4): in `fixed` mode `dr_search_radius_m`; in `covariance`
/// mode `dr_search_scale_sigma` times the standard deviation along the covariance's major axis, clamped to
/// `[min_search_radius_m, max_search_radius_m]`. A covariance that is not finite gives the largest radius.
pub fn dr_search_radius_m(cov_xy_m2: [[f64; 2]; 2], cfg: &MagneticConfig) -> f64 {
    let mode = cfg.dr_search_radius_mode().unwrap_or(SearchRadiusMode::Fixed);
    if mode == SearchRadiusMode::Fixed {
        return cfg.dr_search_radius_m;
    }
    let lambda_max = largest_variance_m2(cov_xy_m2);
    if !lambda_max.is_finite() {
        return cfg.max_search_radius_m;
    }
    let r = cfg.dr_search_scale_sigma * lambda_max.max(0.0).sqrt();
    r.clamp(cfg.min_search_radius_m, cfg.max_search_radius_m)
}

/// The verdict of the consistency check on one fix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Consistency {
    /// An earlier fix, carried forward, lands near this one.
    Consistent,
    /// Earlier fixes were compared and none lands near this one.
    Inconsistent,
    /// No earlier fix in the gap window (or the input was not finite).
    NoEarlierFix,
    /// The check is off (`magnetic.consistency_radius_m` = 0): every fix is confirmed.
    Off,
}

impl Consistency {
    /// Stable snake_case code.
    pub fn name(self) -> &'static str {
        match self {
            Consistency::Consistent => "consistent",
            Consistency::Inconsistent => "inconsistent",
            Consistency::NoEarlierFix => "no_earlier_fix",
            Consistency::Off => "consistency_off",
        }
    }

    /// Why the engine refuses a fix with this verdict (`None`: it may go on to level 2).
    pub fn refusal(self) -> Option<Reason> {
        match self {
            Consistency::Consistent | Consistency::Off => None,
            Consistency::Inconsistent => Some(Reason::MmInconsistent),
            Consistency::NoEarlierFix => Some(Reason::MmNoEarlierFix),
        }
    }
}

/// What [`ConsistencyCheck::check`] made of one fix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConsistencyOutcome {
    /// An earlier fix, moved by the dead-reckoned displacement since, lies within
    /// `magnetic.consistency_radius_m` of this one (always true when the check is off).
    pub confirmed: bool,
    /// Earlier fixes inside the gap window that were compared.
    pub compared: usize,
    /// Distance from this fix to the closest carried-forward earlier fix, metres (`+inf` when none).
    pub closest_m: f64,
    /// The verdict.
    pub verdict: Consistency,
}

/// Temporal consistency of magnetic fixes along one walk (ours; see the module documentation).
///
/// Feed every fix that passed the matcher's own checks, in walking order, with the dead-reckoned distance
/// and position at its time. The position must be dead reckoning alone (the sum of the step vectors in the
/// site frame), not a filter estimate that jumps at updates: only its differences are used, so any start
/// point will do. A fix is compared with the earlier fixes whose profiles ended between
/// `consistency_min_gap_m` and `consistency_max_gap_m` of dead-reckoned distance before it (the minimum
/// keeps the two profiles from being mostly the same samples). Unconfirmed fixes are kept too: a correct
/// fix confirms the next correct one.
#[derive(Clone, Debug)]
pub struct ConsistencyCheck {
    radius_m: f64,
    min_gap_m: f64,
    max_gap_m: f64,
    /// (dead-reckoned distance, fix, dead-reckoned position) of recent fixes.
    history: VecDeque<(f64, [f64; 2], [f64; 2])>,
}

impl ConsistencyCheck {
    /// A check configured by `[magnetic]` (off when `consistency_radius_m` is 0).
    pub fn new(cfg: &MagneticConfig) -> Self {
        ConsistencyCheck {
            radius_m: cfg.consistency_radius_m,
            min_gap_m: cfg.consistency_min_gap_m,
            max_gap_m: cfg.consistency_max_gap_m,
            history: VecDeque::new(),
        }
    }

    /// True when the check runs (a positive radius).
    pub fn enabled(&self) -> bool {
        self.radius_m > 0.0
    }

    /// Forgets every earlier fix (a new walk, or after the dead reckoning was reset).
    pub fn reset(&mut self) {
        self.history.clear();
    }

    /// Judges `fix_m` (the match, site frame) at dead-reckoned distance `dr_distance_m` and dead-reckoned
    /// position `dr_m`, then remembers it. Non-finite input is judged `no_earlier_fix` and not remembered;
    /// a distance going back resets the history first.
    pub fn check(&mut self, dr_distance_m: f64, dr_m: [f64; 2], fix_m: [f64; 2]) -> ConsistencyOutcome {
        let finite = dr_distance_m.is_finite() && dr_m.iter().chain(&fix_m).all(|v| v.is_finite());
        if !self.enabled() {
            return ConsistencyOutcome {
                confirmed: true,
                compared: 0,
                closest_m: f64::INFINITY,
                verdict: Consistency::Off,
            };
        }
        if !finite {
            return ConsistencyOutcome {
                confirmed: false,
                compared: 0,
                closest_m: f64::INFINITY,
                verdict: Consistency::NoEarlierFix,
            };
        }
        if self.history.back().is_some_and(|h| h.0 > dr_distance_m) {
            self.history.clear();
        }
        while self.history.front().is_some_and(|h| dr_distance_m - h.0 > self.max_gap_m) {
            self.history.pop_front();
        }
        let (mut compared, mut closest) = (0, f64::INFINITY);
        for &(d, fix, dr) in &self.history {
            if dr_distance_m - d < self.min_gap_m {
                continue;
            }
            compared += 1;
            let pred = [fix[0] + dr_m[0] - dr[0], fix[1] + dr_m[1] - dr[1]];
            closest = closest.min(((pred[0] - fix_m[0]).powi(2) + (pred[1] - fix_m[1]).powi(2)).sqrt());
        }
        self.history.push_back((dr_distance_m, fix_m, dr_m));
        let confirmed = closest <= self.radius_m;
        let verdict = match (compared, confirmed) {
            (0, _) => Consistency::NoEarlierFix,
            (_, true) => Consistency::Consistent,
            _ => Consistency::Inconsistent,
        };
        ConsistencyOutcome { confirmed, compared, closest_m: closest, verdict }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level1_needs_both_range_and_std() {
        let cfg = MagneticConfig::default();
        let range = gauss_to_ut(cfg.level1_min_range_gauss);
        let std = gauss_to_ut(cfg.level1_min_std_gauss);
        let ok = Level1Features { b_range_ut: range * 1.5, b_std_ut: std * 1.5 };
        assert_eq!(level1_check(&ok, &cfg), None);
        let narrow = Level1Features { b_range_ut: range * 0.9, b_std_ut: std * 1.5 };
        assert_eq!(level1_check(&narrow, &cfg), Some(Reason::Level1Flat));
        let spike = Level1Features { b_range_ut: range * 3.0, b_std_ut: std * 0.5 };
        assert_eq!(level1_check(&spike, &cfg), Some(Reason::Level1Flat));
        // The defaults are the thesis's 5.5 range, 0.1 G = 10 uT.
        assert_eq!(range, 10.0);
    }

    #[test]
    fn search_radius_from_covariance() {
        let mut cfg = MagneticConfig::default();
        assert_eq!(dr_search_radius_m([[1.0, 0.0], [0.0, 1.0]], &cfg), 10.0);
        cfg.dr_search_radius_mode = "covariance".into();
        // sigma 3 m along the major axis -> 9 m at 3 sigma.
        assert!((dr_search_radius_m([[9.0, 0.0], [0.0, 1.0]], &cfg) - 9.0).abs() < 1e-12);
        // A rotated ellipse with eigenvalues 16 and 4: 12 m.
        let (c, s) = (0.6f64, 0.8f64);
        let cov = [[16.0 * c * c + 4.0 * s * s, 12.0 * c * s], [12.0 * c * s, 16.0 * s * s + 4.0 * c * c]];
        assert!((dr_search_radius_m(cov, &cfg) - 12.0).abs() < 1e-9);
        assert_eq!(dr_search_radius_m([[0.01, 0.0], [0.0, 0.01]], &cfg), cfg.min_search_radius_m);
        assert_eq!(dr_search_radius_m([[1e6, 0.0], [0.0, 1.0]], &cfg), cfg.max_search_radius_m);
        assert_eq!(dr_search_radius_m([[f64::NAN, 0.0], [0.0, 1.0]], &cfg), cfg.max_search_radius_m);
    }

    #[test]
    fn consistency_confirms_fixes_that_follow_the_walk_and_refuses_jumps() {
        let cfg = MagneticConfig {
            consistency_radius_m: 3.0,
            consistency_min_gap_m: 4.0,
            consistency_max_gap_m: 20.0,
            ..MagneticConfig::default()
        };
        let mut c = ConsistencyCheck::new(&cfg);
        // Walking east at 0.7 m per step; dead reckoning has its own origin and a small drift; the fixes
        // are the truth plus 1 m of noise, except a mismatch 30 m north at step 20.
        let mut outcomes = Vec::new();
        for k in 0..40 {
            let s = 0.7 * k as f64;
            let truth = [100.0 + s, 50.0];
            let dr = [s * 1.03, 0.02 * s];
            let noise = if k % 2 == 0 { 1.0 } else { -1.0 };
            let fix = if k == 20 { [truth[0], truth[1] + 30.0] } else { [truth[0] + noise, truth[1] - noise] };
            outcomes.push(c.check(s, dr, fix));
        }
        // The first fixes have nothing 4 m back to compare with.
        assert!(outcomes[..6].iter().all(|o| o.verdict == Consistency::NoEarlierFix && !o.confirmed));
        assert!(
            outcomes[7..20].iter().all(|o| o.confirmed && o.verdict == Consistency::Consistent),
            "{:?}",
            &outcomes[7..20]
        );
        assert!(
            !outcomes[20].confirmed
                && outcomes[20].verdict == Consistency::Inconsistent
                && outcomes[20].closest_m > 25.0
        );
        // The mismatch does not spoil what follows: correct fixes still confirm each other.
        assert!(outcomes[21..].iter().all(|o| o.confirmed));
        // Off: everything passes; bad input is never confirmed; going back resets.
        let mut off = ConsistencyCheck::new(&MagneticConfig { consistency_radius_m: 0.0, ..MagneticConfig::default() });
        assert!(!off.enabled() && off.check(0.0, [0.0; 2], [1.0; 2]).confirmed);
        assert!(!c.check(f64::NAN, [0.0; 2], [0.0; 2]).confirmed);
        let back = c.check(1.0, [0.0; 2], [0.0; 2]);
        assert_eq!(back.verdict, Consistency::NoEarlierFix);
    }
}
