//! Quality control of magnetic fixes (thesis 4.3.3, 5.4) as pure functions.
//!
//! - Level 1 looks at the measured profile only: match it only when its total intensity has a distinct
//!   feature, i.e. both its range and its standard deviation exceed their thresholds.
//! - Level 2, threshold rule, looks at the distance d between the matched position and the current DR/MM
//!   estimate: d <= th_mm1 gives the fix sigma_mm; th_mm1 < d <= th_mm2 scales it by s_mm = d / sigma_mm;
//!   beyond th_mm2 the fix gets sigma_mmMax, i.e. it is rejected. (The adaptive KF of 4-12..4-18, the other
//!   level-2 strategy, lives in the position filter: it needs only the fix and its innovations.)
//! - The search radius around a DR/WiFi estimate from the filter covariance (5.4, level 3 of structure 2).

use super::profile::Level1Features;
use super::{MagOutcome, MagneticConfig, SearchRadiusMode};
use crate::units::gauss_to_ut;

/// Level 1 (4.3.3): `Some(Level1Flat)` when the profile's B range or standard deviation does not exceed its
/// threshold (config keys in Gauss), `None` when the profile has distinct features.
pub fn level1_check(features: &Level1Features, cfg: &MagneticConfig) -> Option<MagOutcome> {
    let range_ok = features.b_range_ut > gauss_to_ut(cfg.level1_min_range_gauss);
    let std_ok = features.b_std_ut > gauss_to_ut(cfg.level1_min_std_gauss);
    if range_ok && std_ok {
        None
    } else {
        Some(MagOutcome::Level1Flat)
    }
}

/// What the level-2 threshold rule made of one fix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Level2Outcome {
    /// Whether the fix should be offered to the filter.
    pub used: bool,
    /// The standard deviation to give it (per axis), metres; `+inf` (sigma_mmMax) when rejected.
    pub sigma_m: f64,
    /// Stable code: `level2_near`, `level2_scaled`, `level2_far`, or `level2_no_reference` when d is not a
    /// finite non-negative distance (no current estimate).
    pub reason: &'static str,
}

/// The level-2 threshold rule (4.3.3) on the distance `d_m` between the fix and the current estimate.
pub fn level2_threshold_rule(d_m: f64, cfg: &MagneticConfig) -> Level2Outcome {
    let sigma_mm = cfg.level2_sigma_m;
    if !(d_m.is_finite() && d_m >= 0.0) {
        return Level2Outcome { used: false, sigma_m: f64::INFINITY, reason: "level2_no_reference" };
    }
    if d_m <= cfg.level2_threshold1_m {
        Level2Outcome { used: true, sigma_m: sigma_mm, reason: "level2_near" }
    } else if d_m <= cfg.level2_threshold2_m {
        // s_mm = d / sigma_mm (4.4), so the scaled sigma equals d: a fix is trusted as far as it is from us.
        let s_mm = d_m / sigma_mm;
        Level2Outcome { used: true, sigma_m: s_mm * sigma_mm, reason: "level2_scaled" }
    } else {
        Level2Outcome { used: false, sigma_m: f64::INFINITY, reason: "level2_far" }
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
    let (a, b, d) = (cov_xy_m2[0][0], 0.5 * (cov_xy_m2[0][1] + cov_xy_m2[1][0]), cov_xy_m2[1][1]);
    if !(a.is_finite() && b.is_finite() && d.is_finite()) {
        return cfg.max_search_radius_m;
    }
    // Largest eigenvalue of the symmetric 2x2 matrix.
    let half_trace = 0.5 * (a + d);
    let lambda_max = half_trace + (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let r = cfg.dr_search_scale_sigma * lambda_max.max(0.0).sqrt();
    r.clamp(cfg.min_search_radius_m, cfg.max_search_radius_m)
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
        assert_eq!(level1_check(&narrow, &cfg), Some(MagOutcome::Level1Flat));
        let spike = Level1Features { b_range_ut: range * 3.0, b_std_ut: std * 0.5 };
        assert_eq!(level1_check(&spike, &cfg), Some(MagOutcome::Level1Flat));
        // The defaults are the thesis's 5.5 range, 0.1 G = 10 uT.
        assert_eq!(range, 10.0);
    }

    #[test]
    fn level2_rule_follows_the_thesis_bands() {
        let cfg = MagneticConfig::default();
        assert_eq!((cfg.level2_sigma_m, cfg.level2_threshold1_m, cfg.level2_threshold2_m), (5.0, 10.0, 20.0));
        let near = level2_threshold_rule(3.0, &cfg);
        assert!(near.used && near.sigma_m == 5.0 && near.reason == "level2_near");
        let edge = level2_threshold_rule(10.0, &cfg);
        assert!(edge.used && edge.sigma_m == 5.0);
        let mid = level2_threshold_rule(14.0, &cfg);
        assert!(mid.used && (mid.sigma_m - 14.0).abs() < 1e-12 && mid.reason == "level2_scaled");
        let last = level2_threshold_rule(20.0, &cfg);
        assert!(last.used && (last.sigma_m - 20.0).abs() < 1e-12);
        let far = level2_threshold_rule(20.5, &cfg);
        assert!(!far.used && far.sigma_m.is_infinite() && far.reason == "level2_far");
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            assert_eq!(level2_threshold_rule(bad, &cfg).reason, "level2_no_reference");
        }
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
}
