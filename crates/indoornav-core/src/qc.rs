//! Quality control of position fixes, in one place for WiFi, magnetic matching and the fusion (thesis 4.3.3,
//! 5.4): the one [`Reason`] type every outcome is told in, and the level-2 rules that decide how a fix that
//! passed its own source's checks enters the position-tracking filter.
//!
//! The three levels of 5.4:
//! - level 1 looks at a measurement alone (a WiFi scan's APs and match distance, a magnetic profile's
//!   features and DTW cost); it lives with the source (`wifi::WifiLocator`, `magnetic::MagMatcher`) and says
//!   why in a [`Reason`];
//! - level 2 looks at the fix against the current estimate ([`Level2`]: the thesis's threshold rule, the
//!   fusion gate, the plain and the adaptive KF);
//! - level 3 limits where magnetic matching searches (`magnetic::dr_search_radius_m`).

use crate::filter::{FixOutcome, PositionFilter, PositionFix};
use crate::trajectory::FixSource;

/// Why a fix was used or refused: one stable snake_case code per outcome (the strings in the JSON output,
/// [`Reason::name`]). Grouped by who gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reason {
    // --- WiFi locator, level 1 (5.4 criteria 1-6 and input checks) ---------------------------------------
    /// The WiFi fix passed every check.
    Accepted,
    /// The radio map has fewer than two RPs: nothing to choose between.
    RadioMapTooSmall,
    /// The scan time is not finite or runs backwards.
    InvalidTime,
    /// The scan holds an RSS that is not finite or outside the physical range.
    RssOutOfRange,
    /// The scan holds the same AP twice.
    DuplicateAp,
    /// No AP of the scan is in the radio map.
    NoKnownAp,
    /// No RP of the map heard any AP of the scan (or, for differential fingerprints, enough of them).
    NoMatchingRp,
    /// Criterion 1: fewer known APs than `wifi.min_aps_count`.
    TooFewAps,
    /// Criterion 2: enough known APs, but too few of them above `wifi.min_rss_dbm`.
    WeakRss,
    /// Criterion 3: even the best RP differs from the scan by more than `wifi.max_best_rms_db`.
    MinDistanceAboveThreshold,
    /// Criterion 4: the selected RPs do not agree on a place.
    RpSpread,
    /// Criterion 5: the fix is far from the recent history.
    HistoryInconsistent,
    /// Criterion 6: the trilateration geometry is too weak.
    DopAboveThreshold,
    /// Trilateration: fewer scan APs with a localised model than `wifi.trilat_min_aps_count`.
    TooFewModelledAps,
    /// Trilateration: the least squares did not converge or ended far outside the map.
    TrilatNotConverged,

    // --- magnetic profile and matcher, level 1 (4.3.3) ----------------------------------------------------
    /// A position was matched.
    Matched,
    /// Fewer step boundaries than the profile length needs (the walk has just started).
    NotEnoughSteps,
    /// No magnetometer samples, or a gap longer than `magnetic.max_sample_gap_m` inside the profile.
    MagnetometerGap,
    /// Samples inside the profile read a field above `magnetic.max_field_ut` (saturated or a magnet).
    SaturatedMagnetometer,
    /// The total intensity does not vary at all along the profile (standard deviation at most
    /// `magnetic.max_stuck_std_ut`): the sensor repeats one reading.
    StuckMagnetometer,
    /// The dead-reckoned distance over the profile is below `magnetic.min_profile_length_m`.
    ProfileTooShort,
    /// Level 1 (4.3.3): the profile's range or standard deviation of B is below its threshold.
    Level1Flat,
    /// The map has no magnetic reference points at all.
    NoMagneticRps,
    /// No magnetic RP lies inside the search area (or on the requested floor).
    NoRpsInSearchArea,
    /// The profile is longer than every survey path in the map.
    ProfileLongerThanPaths,
    /// RPs lie in the search area, but no survey path through them is long enough behind them (in either
    /// walking direction) to hold a candidate of the profile's length.
    NoCandidateFits,
    /// Candidates fit, but none has the dead-reckoned shape of the profile (its turn, or its walking
    /// direction when a heading is known).
    ShapeMismatch,
    /// The best candidate fits worse than `magnetic.max_match_rms_ut` per point: the place is not mapped.
    CostTooHigh,
    /// Another place fits almost as well as the best (`magnetic.max_ambiguity_ratio`).
    Ambiguous,

    // --- magnetic fixes in the engine, before level 2 -----------------------------------------------------
    /// The k candidates of the match lie farther than `fusion.mm_max_spread_m` from their mean.
    MmCandidatesSpread,
    /// The walk's consistency check had no earlier fix to confirm this one against (`magnetic.consistency_*`).
    MmNoEarlierFix,
    /// No earlier fix, carried forward by the dead reckoning, lands near this one.
    MmInconsistent,
    /// `mm@wifi`: no WiFi fix recent enough to centre the search circle on.
    NoWifiFixForSearch,
    /// `mm@dr+wifi`: no DR/WiFi estimate to centre the search circle on (not started).
    NoEstimateForSearch,
    /// The search area could not be used (not finite).
    InvalidSearchArea,

    // --- level 2 and the filter update ----------------------------------------------------------------------
    /// The filter took the fix with its nominal sigma.
    Used,
    /// The filter took the fix with a sigma scaled by its innovation (4.3.3, 5.4).
    UsedScaled,
    /// The innovation exceeds the gate: refused.
    InnovationAboveGate,
    /// The normalised innovation squared exceeds its chi-square gate: refused.
    NisAboveGate,
    /// The innovation covariance could not be inverted: refused.
    SingularInnovation,
    /// The fix itself is not valid (not finite, covariance not positive): refused.
    InvalidFix,
    /// Threshold rule (4.3.3): the fix is within `magnetic.level2_threshold1_m` of the estimate.
    Level2Near,
    /// Threshold rule: between the thresholds, the sigma scaled by d / sigma.
    Level2Scaled,
    /// Threshold rule: farther than `magnetic.level2_threshold2_m`: refused.
    Level2Far,
    /// Threshold rule: no estimate to measure the distance against.
    Level2NoReference,
    /// An innovation computed without an update ([`PositionFilter::preview`]).
    Preview,

    // --- the engine -----------------------------------------------------------------------------------------
    /// Offered before the estimator started (kept for the start, not used in the output).
    BeforeStart,
    /// This fix failed the gate after many in a row; the filter restarted from a re-fit of the recent WiFi
    /// fixes against the dead-reckoned track (the fix itself is not used).
    GateRefitFromWifi,
}

impl Reason {
    /// Every reason, in declaration order (for documentation, bindings and tests).
    pub const ALL: [Reason; 48] = [
        Reason::Accepted,
        Reason::RadioMapTooSmall,
        Reason::InvalidTime,
        Reason::RssOutOfRange,
        Reason::DuplicateAp,
        Reason::NoKnownAp,
        Reason::NoMatchingRp,
        Reason::TooFewAps,
        Reason::WeakRss,
        Reason::MinDistanceAboveThreshold,
        Reason::RpSpread,
        Reason::HistoryInconsistent,
        Reason::DopAboveThreshold,
        Reason::TooFewModelledAps,
        Reason::TrilatNotConverged,
        Reason::Matched,
        Reason::NotEnoughSteps,
        Reason::MagnetometerGap,
        Reason::SaturatedMagnetometer,
        Reason::StuckMagnetometer,
        Reason::ProfileTooShort,
        Reason::Level1Flat,
        Reason::NoMagneticRps,
        Reason::NoRpsInSearchArea,
        Reason::ProfileLongerThanPaths,
        Reason::NoCandidateFits,
        Reason::ShapeMismatch,
        Reason::CostTooHigh,
        Reason::Ambiguous,
        Reason::MmCandidatesSpread,
        Reason::MmNoEarlierFix,
        Reason::MmInconsistent,
        Reason::NoWifiFixForSearch,
        Reason::NoEstimateForSearch,
        Reason::InvalidSearchArea,
        Reason::Used,
        Reason::UsedScaled,
        Reason::InnovationAboveGate,
        Reason::NisAboveGate,
        Reason::SingularInnovation,
        Reason::InvalidFix,
        Reason::Level2Near,
        Reason::Level2Scaled,
        Reason::Level2Far,
        Reason::Level2NoReference,
        Reason::Preview,
        Reason::BeforeStart,
        Reason::GateRefitFromWifi,
    ];

    /// The WiFi locator's codes.
    pub const WIFI: [Reason; 15] = [
        Reason::Accepted,
        Reason::RadioMapTooSmall,
        Reason::InvalidTime,
        Reason::RssOutOfRange,
        Reason::DuplicateAp,
        Reason::NoKnownAp,
        Reason::NoMatchingRp,
        Reason::TooFewAps,
        Reason::WeakRss,
        Reason::MinDistanceAboveThreshold,
        Reason::RpSpread,
        Reason::HistoryInconsistent,
        Reason::DopAboveThreshold,
        Reason::TooFewModelledAps,
        Reason::TrilatNotConverged,
    ];

    /// The magnetic profile's and matcher's codes.
    pub const MAGNETIC: [Reason; 14] = [
        Reason::Matched,
        Reason::NotEnoughSteps,
        Reason::MagnetometerGap,
        Reason::SaturatedMagnetometer,
        Reason::StuckMagnetometer,
        Reason::ProfileTooShort,
        Reason::Level1Flat,
        Reason::NoMagneticRps,
        Reason::NoRpsInSearchArea,
        Reason::ProfileLongerThanPaths,
        Reason::NoCandidateFits,
        Reason::ShapeMismatch,
        Reason::CostTooHigh,
        Reason::Ambiguous,
    ];

    /// The stable snake_case code.
    pub fn name(self) -> &'static str {
        match self {
            Reason::Accepted => "accepted",
            Reason::RadioMapTooSmall => "radio_map_too_small",
            Reason::InvalidTime => "invalid_time",
            Reason::RssOutOfRange => "rss_out_of_range",
            Reason::DuplicateAp => "duplicate_ap",
            Reason::NoKnownAp => "no_known_ap",
            Reason::NoMatchingRp => "no_matching_rp",
            Reason::TooFewAps => "too_few_aps",
            Reason::WeakRss => "weak_rss",
            Reason::MinDistanceAboveThreshold => "min_distance_above_threshold",
            Reason::RpSpread => "rp_spread",
            Reason::HistoryInconsistent => "history_inconsistent",
            Reason::DopAboveThreshold => "dop_above_threshold",
            Reason::TooFewModelledAps => "too_few_modelled_aps",
            Reason::TrilatNotConverged => "trilat_not_converged",
            Reason::Matched => "matched",
            Reason::NotEnoughSteps => "not_enough_steps",
            Reason::MagnetometerGap => "magnetometer_gap",
            Reason::SaturatedMagnetometer => "saturated_magnetometer",
            Reason::StuckMagnetometer => "stuck_magnetometer",
            Reason::ProfileTooShort => "profile_too_short",
            Reason::Level1Flat => "level1_flat_profile",
            Reason::NoMagneticRps => "no_magnetic_rps",
            Reason::NoRpsInSearchArea => "no_rps_in_search_area",
            Reason::ProfileLongerThanPaths => "profile_longer_than_paths",
            Reason::NoCandidateFits => "no_candidate_fits",
            Reason::ShapeMismatch => "shape_mismatch",
            Reason::CostTooHigh => "match_cost_too_high",
            Reason::Ambiguous => "ambiguous_match",
            Reason::MmCandidatesSpread => "mm_candidates_spread",
            Reason::MmNoEarlierFix => "mm_no_earlier_fix",
            Reason::MmInconsistent => "mm_inconsistent",
            Reason::NoWifiFixForSearch => "no_wifi_fix_for_search",
            Reason::NoEstimateForSearch => "no_estimate_for_search",
            Reason::InvalidSearchArea => "invalid_search_area",
            Reason::Used => "used",
            Reason::UsedScaled => "used_scaled",
            Reason::InnovationAboveGate => "innovation_above_gate",
            Reason::NisAboveGate => "nis_above_gate",
            Reason::SingularInnovation => "singular_innovation",
            Reason::InvalidFix => "invalid_fix",
            Reason::Level2Near => "level2_near",
            Reason::Level2Scaled => "level2_scaled",
            Reason::Level2Far => "level2_far",
            Reason::Level2NoReference => "level2_no_reference",
            Reason::Preview => "preview",
            Reason::BeforeStart => "before_start",
            Reason::GateRefitFromWifi => "gate_refit_from_wifi",
        }
    }

    /// The reason of a code, `None` for a code no outcome has.
    pub fn from_name(name: &str) -> Option<Reason> {
        Reason::ALL.into_iter().find(|r| r.name() == name)
    }
}

impl serde::Serialize for Reason {
    /// As its stable code.
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Level 2: how a fix that passed level 1 enters the position-tracking filter, given its innovation against
/// the current estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Level2 {
    /// The plain KF with the fix as it is, refused only above the gates (infinite: no gate; DR/MM1 of 4.4
    /// has none). `adaptive` uses the AKF of 4-12..4-18 (DR/MM3): the gain from the moving-window
    /// innovation covariance.
    Gated {
        /// Largest accepted innovation, metres (`f64::INFINITY`: none).
        max_innovation_m: f64,
        /// Largest accepted normalised innovation squared (chi-square, 2 degrees of freedom; `INFINITY`:
        /// none).
        max_nis: f64,
        /// The adaptive update in place of the plain one.
        adaptive: bool,
    },
    /// The threshold rule of 4.3.3 (DR/MM2) on the distance d to the estimate: d <= threshold1 keeps sigma;
    /// up to threshold2 the sigma is scaled by s = d / sigma (so it equals d); beyond, refused.
    ThresholdRule {
        /// sigma_mm, metres (`magnetic.level2_sigma_m`).
        sigma_m: f64,
        /// th_mm1, metres.
        threshold1_m: f64,
        /// th_mm2, metres.
        threshold2_m: f64,
    },
    /// The fusion level 2 of 5.4 (structures 1 and 2): sigma up to threshold1, then the sigma scaled by
    /// the innovation over threshold1 up to the gate, refused beyond. The gate widens to `widen_sigma`
    /// standard deviations of the predicted innovation when that is larger (0: the fixed gate of 5.5).
    Fusion {
        /// Standard deviation of the fix per axis, metres.
        sigma_m: f64,
        /// Innovations up to this keep the sigma, metres.
        threshold1_m: f64,
        /// Innovations above this are refused, metres.
        gate_m: f64,
        /// Widening of the gate in standard deviations of the predicted innovation (0: fixed).
        widen_sigma: f64,
    },
}

/// What a level-2 rule made of a fix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Update with the fix as offered; the reason it keeps when the update succeeds.
    Keep(Reason),
    /// Update with this isotropic sigma instead (metres).
    Scale(f64, Reason),
    /// Refuse it.
    Refuse(Reason),
}

impl Level2 {
    /// The plain KF without any gate.
    pub const PLAIN: Level2 =
        Level2::Gated { max_innovation_m: f64::INFINITY, max_nis: f64::INFINITY, adaptive: false };
    /// The adaptive KF without any gate.
    pub const ADAPTIVE: Level2 =
        Level2::Gated { max_innovation_m: f64::INFINITY, max_nis: f64::INFINITY, adaptive: true };

    /// The rule on a fix with innovation norm `d_m` and normalised innovation squared `nis` (from
    /// [`PositionFilter::preview`]) against a filter with position covariance `cov_xy_m2`.
    pub fn judge(&self, d_m: f64, nis: f64, cov_xy_m2: [[f64; 2]; 2]) -> Verdict {
        match *self {
            Level2::Gated { max_innovation_m, max_nis, .. } => {
                if d_m > max_innovation_m {
                    Verdict::Refuse(Reason::InnovationAboveGate)
                } else if nis > max_nis {
                    Verdict::Refuse(Reason::NisAboveGate)
                } else {
                    Verdict::Keep(Reason::Used)
                }
            }
            Level2::ThresholdRule { sigma_m, threshold1_m, threshold2_m } => {
                if !(d_m.is_finite() && d_m >= 0.0) {
                    Verdict::Refuse(Reason::Level2NoReference)
                } else if d_m <= threshold1_m {
                    Verdict::Scale(sigma_m, Reason::Level2Near)
                } else if d_m <= threshold2_m {
                    // s_mm = d / sigma_mm (4.4), so the scaled sigma equals d: a fix is trusted as far as it
                    // is from us.
                    Verdict::Scale(d_m / sigma_m * sigma_m, Reason::Level2Scaled)
                } else {
                    Verdict::Refuse(Reason::Level2Far)
                }
            }
            Level2::Fusion { sigma_m, threshold1_m, gate_m, widen_sigma } => {
                let gate_m = widened_gate(gate_m, widen_sigma, cov_xy_m2, sigma_m).max(threshold1_m);
                if !d_m.is_finite() || d_m > gate_m {
                    Verdict::Refuse(Reason::InnovationAboveGate)
                } else if d_m <= threshold1_m {
                    Verdict::Keep(Reason::Used)
                } else {
                    // 4.3.3: the sigma grows with the innovation, so a fix is trusted about as far as it is
                    // from us; relative to threshold1 so the sigma is continuous when threshold1 != sigma.
                    Verdict::Scale(sigma_m * d_m / threshold1_m.max(1e-9), Reason::UsedScaled)
                }
            }
        }
    }

    /// The fix the rule previews at (x, y): isotropic with the rule's nominal sigma, or `sigma_m` for a gated
    /// rule (which has none of its own).
    pub fn probe(&self, source: FixSource, t_s: f64, xy_m: [f64; 2], sigma_m: f64) -> PositionFix {
        let nominal = match *self {
            Level2::Gated { .. } => sigma_m,
            Level2::ThresholdRule { sigma_m, .. } | Level2::Fusion { sigma_m, .. } => sigma_m,
        };
        PositionFix::isotropic(source, t_s, xy_m[0], xy_m[1], nominal)
    }

    /// Offers `fix` to `filter` under this rule: previews its innovation, judges it, updates (with the fix,
    /// or with the scaled sigma), and returns what happened with the fix as it was applied (or, when refused
    /// or invalid, as it was offered).
    pub fn offer(&self, filter: &mut PositionFilter, fix: &PositionFix) -> (FixOutcome, PositionFix) {
        let preview = filter.preview(fix);
        if preview.reason == Reason::InvalidFix {
            return (preview, *fix);
        }
        let (applied, reason) = match self.judge(preview.innovation_m, preview.nis, filter.cov_xy_m2()) {
            Verdict::Refuse(why) => return (FixOutcome { reason: why, ..preview }, *fix),
            Verdict::Keep(why) => (*fix, why),
            Verdict::Scale(sigma_m, why) => {
                (PositionFix::isotropic(fix.source, fix.t_s, fix.x_m, fix.y_m, sigma_m), why)
            }
        };
        let adaptive = matches!(self, Level2::Gated { adaptive: true, .. });
        let mut o = if adaptive { filter.update_position_adaptive(&applied) } else { filter.update_position(&applied) };
        if o.used {
            o.reason = reason;
        }
        (o, applied)
    }
}

/// The gate in metres, widened to `widen` standard deviations of the predicted innovation (largest axis of
/// the filter's position covariance plus the fix's variance) when that is larger.
pub fn widened_gate(gate_m: f64, widen: f64, cov_xy_m2: [[f64; 2]; 2], fix_sigma_m: f64) -> f64 {
    if widen <= 0.0 {
        return gate_m;
    }
    let s = (largest_variance_m2(cov_xy_m2).max(0.0) + fix_sigma_m * fix_sigma_m).sqrt();
    if s.is_finite() {
        gate_m.max(widen * s)
    } else {
        gate_m
    }
}

/// Largest eigenvalue of a symmetric 2x2 covariance (its variance along the major axis), m^2; NaN when not
/// finite.
pub fn largest_variance_m2(cov_xy_m2: [[f64; 2]; 2]) -> f64 {
    let (a, b, d) = (cov_xy_m2[0][0], 0.5 * (cov_xy_m2[0][1] + cov_xy_m2[1][0]), cov_xy_m2[1][1]);
    0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::FilterInit;
    use crate::Config;

    #[test]
    fn every_reason_has_its_own_code_and_reads_back() {
        let mut names: Vec<&str> = Reason::ALL.iter().map(|r| r.name()).collect();
        for r in Reason::ALL {
            assert_eq!(Reason::from_name(r.name()), Some(r));
        }
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Reason::ALL.len());
        assert!(Reason::WIFI.iter().chain(&Reason::MAGNETIC).all(|r| Reason::ALL.contains(r)));
        assert_eq!(Reason::from_name("no such code"), None);
    }

    #[test]
    fn the_threshold_rule_follows_the_thesis_bands() {
        let m = Config::default().magnetic;
        assert_eq!((m.level2_sigma_m, m.level2_threshold1_m, m.level2_threshold2_m), (5.0, 10.0, 20.0));
        let rule = Level2::ThresholdRule { sigma_m: 5.0, threshold1_m: 10.0, threshold2_m: 20.0 };
        let cov = [[1.0, 0.0], [0.0, 1.0]];
        let judge = |d: f64| rule.judge(d, 1.0, cov);
        assert_eq!(judge(3.0), Verdict::Scale(5.0, Reason::Level2Near));
        assert_eq!(judge(10.0), Verdict::Scale(5.0, Reason::Level2Near));
        let Verdict::Scale(sigma, Reason::Level2Scaled) = judge(14.0) else { panic!("{:?}", judge(14.0)) };
        assert!((sigma - 14.0).abs() < 1e-12);
        assert!(matches!(judge(20.0), Verdict::Scale(_, Reason::Level2Scaled)));
        assert_eq!(judge(20.5), Verdict::Refuse(Reason::Level2Far));
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            assert_eq!(judge(bad), Verdict::Refuse(Reason::Level2NoReference));
        }
    }

    #[test]
    fn the_fusion_rule_scales_then_refuses_and_widens_with_the_covariance() {
        let rule = Level2::Fusion { sigma_m: 5.0, threshold1_m: 5.0, gate_m: 15.0, widen_sigma: 3.0 };
        let tight = [[1.0, 0.0], [0.0, 1.0]];
        let judge = |d: f64, cov| rule.judge(d, 1.0, cov);
        assert_eq!(judge(4.0, tight), Verdict::Keep(Reason::Used));
        let Verdict::Scale(sigma, Reason::UsedScaled) = judge(10.0, tight) else { panic!() };
        assert!((sigma - 10.0).abs() < 1e-12);
        // 3 sigma of sqrt(1 + 25) = 15.3 m: the gate is barely wider than 15 m.
        assert_eq!(judge(16.0, tight), Verdict::Refuse(Reason::InnovationAboveGate));
        // A filter unsure by 10 m: the gate opens to 3 sqrt(100 + 25) = 33.5 m.
        let loose = [[100.0, 0.0], [0.0, 4.0]];
        assert!(matches!(judge(30.0, loose), Verdict::Scale(_, Reason::UsedScaled)));
        assert_eq!(judge(34.0, loose), Verdict::Refuse(Reason::InnovationAboveGate));
        assert_eq!(judge(f64::NAN, loose), Verdict::Refuse(Reason::InnovationAboveGate));
        let fixed = Level2::Fusion { sigma_m: 5.0, threshold1_m: 5.0, gate_m: 15.0, widen_sigma: 0.0 };
        assert_eq!(fixed.judge(16.0, 1.0, loose), Verdict::Refuse(Reason::InnovationAboveGate));
    }

    #[test]
    fn gates_refuse_on_the_innovation_or_the_nis() {
        let gate = Level2::Gated { max_innovation_m: 15.0, max_nis: 13.8, adaptive: false };
        let cov = [[1.0, 0.0], [0.0, 1.0]];
        assert_eq!(gate.judge(10.0, 5.0, cov), Verdict::Keep(Reason::Used));
        assert_eq!(gate.judge(16.0, 5.0, cov), Verdict::Refuse(Reason::InnovationAboveGate));
        assert_eq!(gate.judge(10.0, 20.0, cov), Verdict::Refuse(Reason::NisAboveGate));
        assert_eq!(Level2::PLAIN.judge(1e6, 1e9, cov), Verdict::Keep(Reason::Used));
    }

    #[test]
    fn offering_a_fix_updates_or_previews_with_the_rule_s_reason() {
        let cfg = Config::default().filter;
        let mut f = PositionFilter::new(&FilterInit::pose(0.0, 0.0, 0.0, 0.0, 0), &cfg).unwrap();
        let rule = Level2::ThresholdRule { sigma_m: 5.0, threshold1_m: 10.0, threshold2_m: 20.0 };
        let before = f.position_m();
        let (far, fix) = rule.offer(&mut f, &rule.probe(FixSource::Mm, 0.0, [30.0, 0.0], 1.0));
        assert!(!far.used && far.reason == Reason::Level2Far && fix.sigma_m() == 5.0);
        assert_eq!(f.position_m(), before, "a refused fix leaves the state alone");
        let (near, _) = rule.offer(&mut f, &rule.probe(FixSource::Mm, 0.0, [3.0, 0.0], 1.0));
        assert!(near.used && near.reason == Reason::Level2Near);
        assert!(f.position_m()[0] > 0.0);
        let bad = PositionFix::isotropic(FixSource::Mm, 0.0, f64::NAN, 0.0, 1.0);
        assert_eq!(Level2::PLAIN.offer(&mut f, &bad).0.reason, Reason::InvalidFix);
    }
}
