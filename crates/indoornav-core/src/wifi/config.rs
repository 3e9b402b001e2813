//! The `[wifi]` and `[aps]` configuration sections (see `configs/default.toml` for the comments and the
//! thesis citations of every default).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::validate::{check_count, check_range};

/// `[wifi]`: WiFi positioning (thesis 2.2, 5.2, fig. 5-1, level-1 quality control of 5.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WifiConfig {
    /// RSS weaker than this is dropped from scans and from the radio map (fig. 5-1).
    pub min_rss_dbm: f64,
    /// Value substituted for an AP heard on one side of a comparison only (the union rule).
    pub missing_rss_dbm: f64,
    /// Scans with an RSS above this are refused as physically impossible.
    pub max_valid_rss_dbm: f64,
    /// Scans with an RSS below this are refused as physically impossible.
    pub min_valid_rss_dbm: f64,
    /// Minimum number of APs left after preprocessing (level-1 criterion 1).
    pub min_aps_count: usize,
    /// Number of latest scans averaged into the smoothed scan (fig. 5-1: two or three).
    pub average_scans_count: usize,
    /// Scans older than this (relative to the newest) are not averaged.
    pub average_max_age_s: f64,
    /// Number of nearest RPs of the KNN (2-3).
    pub k_nearest: usize,
    /// Level-1 criterion 3: the best RP's RMS RSS difference per AP must not exceed this; 0 disables.
    pub max_best_rms_db: f64,
    /// Level-1 criterion 4: switch for dropping selected RPs far from the others.
    pub use_rp_spread_check: bool,
    /// Selected RPs farther than this from the most consistent group are dropped.
    pub max_rp_spread_m: f64,
    /// A fix needs at least this many consistent RPs after the spread check.
    pub min_consistent_rps_count: usize,
    /// Level-1 criterion 5: switch for the history-consistency check.
    pub use_history_check: bool,
    /// Number of earlier fixes the history reference is the median of.
    pub history_fixes_count: usize,
    /// Earlier fixes older than this are forgotten.
    pub history_max_age_s: f64,
    /// A fix farther than this from the history reference is rejected.
    pub max_history_distance_m: f64,
    /// The history gate widens by this speed times the time since the newest history fix.
    pub history_speed_mps: f64,
    /// Floor of the standard deviation given to a fix.
    pub min_sigma_m: f64,
    /// Differential fingerprints (5-13): pairs among the scan's strongest N APs only; 0: all its APs.
    pub diff_max_aps_count: usize,
    /// Differential fingerprints: an RP must have heard this share of the best RP's count of scan APs.
    pub diff_min_coverage_ratio: f64,
    /// Level-1 criterion 3 for differential fingerprints: the best RP's RMS difference per AP pair.
    pub max_best_diff_rms_db: f64,
    /// Profile matching (5.2.3): single-scan candidates whose histories are tested.
    pub profile_candidates_count: usize,
    /// Profile matching: `place` (place consistency with a spatial tolerance) or `dtw` (MD-DTW, 5-16).
    pub profile_match_mode: String,
    /// Profile matching, `place`: the misplacement penalty at one sigma, as an RMS RSS difference per AP.
    pub profile_place_penalty_db: f64,
    /// Profile matching, `place`: the spatial tolerance of the current scan's place (sigma_0).
    pub profile_place_sigma_m: f64,
    /// Profile matching, `place`: the tolerance grows by this share of the dead-reckoned distance.
    pub profile_dr_error_ratio: f64,
    /// Profile matching: number of earlier scans kept for the profile.
    pub profile_max_scans_count: usize,
    /// Profile matching: spacing of the candidate's fingerprint samples along the implied track.
    pub profile_sample_spacing_m: f64,
    /// Profile matching: the nearest RP to an implied place must be within this distance.
    pub profile_max_rp_distance_m: f64,
    /// Profile matching: predict the fingerprint from the AP models where no RP is near.
    pub use_predicted_rss: bool,
    /// Trilateration: minimum number of scan APs with a usable model.
    pub trilat_min_aps_count: usize,
    /// Trilateration: only the scan's strongest N modelled APs; 0: all.
    pub trilat_max_aps_count: usize,
    /// Trilateration: level-1 criterion 6, the HDOP must not exceed this.
    pub max_trilat_hdop: f64,
    /// Trilateration and AP models: distances are clamped to at least this.
    pub trilat_min_range_m: f64,
    /// Trilateration: iteration limit of the weighted least squares.
    pub trilat_max_iterations_count: usize,
    /// Trilateration: a solution farther than this outside the map's bounding box is rejected.
    pub trilat_max_outside_map_m: f64,
    /// Estimate the phone's RSS offset against the map online and subtract it from every scan.
    pub use_device_offset: bool,
    /// Device offset: best RPs (differential distance) whose shared APs give one scan's estimate.
    pub device_offset_rps_count: usize,
    /// Device offset: the applied offset is the median of this many latest per-scan estimates.
    pub device_offset_window_count: usize,
    /// Device offset: shrinkage towards zero, `n / (n + prior)` after `n` per-scan estimates.
    pub device_offset_prior_count: usize,
    /// Device offset: the applied offset is held within plus or minus this.
    pub max_device_offset_db: f64,
    /// With dead-reckoned links, average only linked scans and move the estimate to the current place.
    pub use_dr_alignment: bool,
}

impl WifiConfig {
    /// Checks every key's range; the error names the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_range("wifi.min_rss_dbm", self.min_rss_dbm, -150.0, 0.0)?;
        check_range("wifi.missing_rss_dbm", self.missing_rss_dbm, -200.0, 0.0)?;
        if self.missing_rss_dbm >= self.min_rss_dbm {
            return Err(Error::config(
                "wifi.missing_rss_dbm",
                format!(
                    "must be below wifi.min_rss_dbm ({}): a missing AP must compare as weaker than any kept one",
                    self.min_rss_dbm
                ),
            ));
        }
        check_range("wifi.max_valid_rss_dbm", self.max_valid_rss_dbm, -50.0, 30.0)?;
        check_range("wifi.min_valid_rss_dbm", self.min_valid_rss_dbm, -200.0, -50.0)?;
        check_count("wifi.min_aps_count", self.min_aps_count, 1, 1000)?;
        check_count("wifi.average_scans_count", self.average_scans_count, 1, 10)?;
        check_range("wifi.average_max_age_s", self.average_max_age_s, 0.0, 600.0)?;
        check_count("wifi.k_nearest", self.k_nearest, 1, MAX_K)?;
        check_range("wifi.max_best_rms_db", self.max_best_rms_db, 0.0, 200.0)?;
        check_range("wifi.max_rp_spread_m", self.max_rp_spread_m, 0.0, 1000.0)?;
        check_count("wifi.min_consistent_rps_count", self.min_consistent_rps_count, 1, MAX_K)?;
        check_count("wifi.history_fixes_count", self.history_fixes_count, 1, 50)?;
        check_range("wifi.history_max_age_s", self.history_max_age_s, 0.0, 3600.0)?;
        check_range("wifi.max_history_distance_m", self.max_history_distance_m, 0.0, 10_000.0)?;
        check_range("wifi.history_speed_mps", self.history_speed_mps, 0.0, 20.0)?;
        check_range("wifi.min_sigma_m", self.min_sigma_m, 0.01, 1000.0)?;
        check_count("wifi.diff_max_aps_count", self.diff_max_aps_count, 0, 10_000)?;
        check_range("wifi.diff_min_coverage_ratio", self.diff_min_coverage_ratio, 0.0, 1.0)?;
        check_range("wifi.max_best_diff_rms_db", self.max_best_diff_rms_db, 0.0, 200.0)?;
        if self.diff_max_aps_count == 1 {
            return Err(Error::config("wifi.diff_max_aps_count", "1 gives no AP pair; use 0 (all) or at least 2"));
        }
        check_count("wifi.profile_candidates_count", self.profile_candidates_count, 1, 1000)?;
        if self.profile_match_mode != "place" && self.profile_match_mode != "dtw" {
            return Err(Error::config(
                "wifi.profile_match_mode",
                format!("`{}` is not one of `place`, `dtw`", self.profile_match_mode),
            ));
        }
        check_range("wifi.profile_place_penalty_db", self.profile_place_penalty_db, 0.01, 100.0)?;
        check_range("wifi.profile_place_sigma_m", self.profile_place_sigma_m, 0.01, 100.0)?;
        check_range("wifi.profile_dr_error_ratio", self.profile_dr_error_ratio, 0.0, 10.0)?;
        check_count("wifi.profile_max_scans_count", self.profile_max_scans_count, 1, 100)?;
        check_range("wifi.profile_sample_spacing_m", self.profile_sample_spacing_m, 0.1, 100.0)?;
        check_range("wifi.profile_max_rp_distance_m", self.profile_max_rp_distance_m, 0.1, 100.0)?;
        check_count("wifi.trilat_min_aps_count", self.trilat_min_aps_count, 3, 1000)?;
        check_count("wifi.trilat_max_aps_count", self.trilat_max_aps_count, 0, 10_000)?;
        if self.trilat_max_aps_count > 0 && self.trilat_max_aps_count < self.trilat_min_aps_count {
            return Err(Error::config(
                "wifi.trilat_max_aps_count",
                format!("must be 0 (all) or at least wifi.trilat_min_aps_count ({})", self.trilat_min_aps_count),
            ));
        }
        check_range("wifi.max_trilat_hdop", self.max_trilat_hdop, 0.1, 1000.0)?;
        check_range("wifi.trilat_min_range_m", self.trilat_min_range_m, 0.01, 100.0)?;
        check_count("wifi.trilat_max_iterations_count", self.trilat_max_iterations_count, 1, 1000)?;
        check_range("wifi.trilat_max_outside_map_m", self.trilat_max_outside_map_m, 0.0, 10_000.0)?;
        check_count("wifi.device_offset_rps_count", self.device_offset_rps_count, 1, 1000)?;
        check_count("wifi.device_offset_window_count", self.device_offset_window_count, 1, 10_000)?;
        check_count("wifi.device_offset_prior_count", self.device_offset_prior_count, 0, 10_000)?;
        check_range("wifi.max_device_offset_db", self.max_device_offset_db, 0.0, 60.0)?;
        Ok(())
    }
}

/// Largest `k` the KNN accepts (the selected RPs live in fixed-size arrays).
pub const MAX_K: usize = 32;

/// `[aps]`: AP localization and path-loss parameters by least squares (thesis 5.2.1, 5-1..5-6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApsConfig {
    /// An AP needs at least this many RPs that heard it.
    pub min_observations_count: usize,
    /// Survey RSS weaker than this is not used for AP localization.
    pub min_rss_dbm: f64,
    /// Readings are averaged per square cell of this size into one observation; 0 keeps every reading.
    pub bin_size_m: f64,
    /// A-priori standard deviation of one RSS observation (C_L of 5-2).
    pub rss_sigma_db: f64,
    /// A-priori standard deviation of a labelled survey position, per axis (C_L of 5-2).
    pub position_sigma_m: f64,
    /// Initial path-loss exponent (5-2: x0 = [mean x, mean y, 3, 35]).
    pub n_init: f64,
    /// Initial A (5-2).
    pub init_a_db: f64,
    /// Lowest accepted path-loss exponent.
    pub min_n: f64,
    /// Highest accepted path-loss exponent.
    pub max_n: f64,
    /// Lowest accepted A.
    pub min_a_db: f64,
    /// Highest accepted A.
    pub max_a_db: f64,
    /// Initial position: `mean` (thesis) or `strongest` (RSS-weighted, the default).
    pub init_method: String,
    /// Iteration limit of the adjustment.
    pub max_iterations_count: usize,
    /// The iteration stops when the position update is below this.
    pub convergence_step_m: f64,
    /// Observation points whose smaller spread axis is below this are degenerate (on a line).
    pub min_observation_spread_m: f64,
    /// Distances from the AP are clamped to at least this in the model.
    pub min_range_m: f64,
    /// The model must explain at least this share of the RSS variance, else `degenerate_geometry`.
    pub min_explained_ratio: f64,
    /// Refit on the places predicted this many residual sigmas above `min_rss_dbm` (censoring); 0: off.
    pub censoring_margin_sigma: f64,
    /// The estimate must lie within this distance of the observations' bounding box.
    pub max_outside_observations_m: f64,
}

impl ApsConfig {
    /// Checks every key's range; the error names the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_count("aps.min_observations_count", self.min_observations_count, 4, 1_000_000)?;
        check_range("aps.min_rss_dbm", self.min_rss_dbm, -200.0, 0.0)?;
        check_range("aps.bin_size_m", self.bin_size_m, 0.0, 100.0)?;
        check_range("aps.rss_sigma_db", self.rss_sigma_db, 0.01, 100.0)?;
        check_range("aps.position_sigma_m", self.position_sigma_m, 0.0, 100.0)?;
        check_range("aps.min_n", self.min_n, 0.1, 20.0)?;
        check_range("aps.max_n", self.max_n, self.min_n, 20.0)?;
        check_range("aps.n_init", self.n_init, self.min_n, self.max_n)?;
        check_range("aps.min_a_db", self.min_a_db, -100.0, 200.0)?;
        check_range("aps.max_a_db", self.max_a_db, self.min_a_db, 300.0)?;
        check_range("aps.init_a_db", self.init_a_db, self.min_a_db, self.max_a_db)?;
        if self.init_method != "mean" && self.init_method != "strongest" {
            return Err(Error::config(
                "aps.init_method",
                format!("`{}` is not one of `mean`, `strongest`", self.init_method),
            ));
        }
        check_count("aps.max_iterations_count", self.max_iterations_count, 1, 10_000)?;
        check_range("aps.convergence_step_m", self.convergence_step_m, 1e-9, 10.0)?;
        check_range("aps.min_observation_spread_m", self.min_observation_spread_m, 0.0, 1000.0)?;
        check_range("aps.min_range_m", self.min_range_m, 0.01, 100.0)?;
        check_range("aps.min_explained_ratio", self.min_explained_ratio, -1.0, 1.0)?;
        check_range("aps.censoring_margin_sigma", self.censoring_margin_sigma, 0.0, 10.0)?;
        check_range("aps.max_outside_observations_m", self.max_outside_observations_m, 0.0, 100_000.0)?;
        Ok(())
    }
}
