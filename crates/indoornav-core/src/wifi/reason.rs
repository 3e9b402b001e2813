//! Stable snake_case reason codes of WiFi fixes (`WifiFix::reason`, `trajectory::FixRecord::reason`).
//!
//! The level-1 quality-control criteria of thesis 5.4 each have their own code so evaluation can count
//! what rejected a fix: 1 `too_few_aps`, 2 `weak_rss`, 3 `min_distance_above_threshold`, 4 `rp_spread`,
//! 5 `history_inconsistent`, 6 `dop_above_threshold`.

/// The fix passed every check.
pub const ACCEPTED: &str = "accepted";
/// The radio map has fewer than two RPs: nothing to choose between.
pub const RADIO_MAP_TOO_SMALL: &str = "radio_map_too_small";
/// The scan time is not finite or runs backwards.
pub const INVALID_TIME: &str = "invalid_time";
/// The scan holds an RSS that is not finite or outside the physical range.
pub const RSS_OUT_OF_RANGE: &str = "rss_out_of_range";
/// The scan holds the same AP twice.
pub const DUPLICATE_AP: &str = "duplicate_ap";
/// No AP of the scan is in the radio map.
pub const NO_KNOWN_AP: &str = "no_known_ap";
/// No RP of the map heard any AP of the scan (or, for differential fingerprints, enough of them).
pub const NO_MATCHING_RP: &str = "no_matching_rp";
/// Criterion 1: fewer known APs than `wifi.min_aps_count`.
pub const TOO_FEW_APS: &str = "too_few_aps";
/// Criterion 2: enough known APs, but too few of them above `wifi.min_rss_dbm`.
pub const WEAK_RSS: &str = "weak_rss";
/// Criterion 3: even the best RP differs from the scan by more than `wifi.max_best_rms_db`.
pub const MIN_DISTANCE_ABOVE_THRESHOLD: &str = "min_distance_above_threshold";
/// Criterion 4: the selected RPs do not agree on a place.
pub const RP_SPREAD: &str = "rp_spread";
/// Criterion 5: the fix is far from the recent history.
pub const HISTORY_INCONSISTENT: &str = "history_inconsistent";
/// Criterion 6: the trilateration geometry is too weak.
pub const DOP_ABOVE_THRESHOLD: &str = "dop_above_threshold";
/// Trilateration: fewer scan APs with a localised model than `wifi.trilat_min_aps_count`.
pub const TOO_FEW_MODELLED_APS: &str = "too_few_modelled_aps";
/// Trilateration: the least squares did not converge or ended far outside the map.
pub const TRILAT_NOT_CONVERGED: &str = "trilat_not_converged";

/// Every code, for documentation and tests.
pub const ALL: [&str; 15] = [
    ACCEPTED,
    RADIO_MAP_TOO_SMALL,
    INVALID_TIME,
    RSS_OUT_OF_RANGE,
    DUPLICATE_AP,
    NO_KNOWN_AP,
    NO_MATCHING_RP,
    TOO_FEW_APS,
    WEAK_RSS,
    MIN_DISTANCE_ABOVE_THRESHOLD,
    RP_SPREAD,
    HISTORY_INCONSISTENT,
    DOP_ABOVE_THRESHOLD,
    TOO_FEW_MODELLED_APS,
    TRILAT_NOT_CONVERGED,
];
