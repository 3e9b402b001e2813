//! Magnetic matching (thesis 4.2, 4.3.3, 5.3): features of the levelled field, measured and candidate
//! profiles, DTW matching with KNN, and the quality control that keeps mismatches out of the filter.
//!
//! The pieces, in the order data flows through them:
//! - [`calibration`]: the residual device-frame offset of the magnetometer from a walk, which differencing
//!   cannot cancel because it turns with the phone.
//! - [`features`]: B, B_D, B_H from one magnetometer sample and the device attitude (4-2..4-4). The survey
//!   builder uses it to make [`crate::sitemap::MagRp`]s, positioning to make measured profiles.
//! - [`profile`]: the streaming [`ProfileBuffer`] that turns magnetometer samples and step boundaries into the
//!   measured profile of the last N steps, resampled along the dead-reckoned distance and differenced from
//!   its first sample (4-5), with the data faults (gaps, saturation, stuck sensor) it detected.
//! - [`index`]: [`MagIndex`], the site map's magnetic paths resampled at the profile spacing, stored forward
//!   and reversed so a candidate in either walking direction is one contiguous slice, plus a grid over the
//!   points so a circular search area touches only nearby ones.
//! - [`matcher`]: [`MagMatcher`], DTW (4-7, 4-8) against every candidate ending inside the search area, the
//!   k best weighted 1/D (4-9), with band, lower bounds and early abandoning.
//! - [`qc`]: level 1 (range and standard deviation of the profile, 4.3.3), the level-2 threshold rule, and
//!   the search radius from a filter covariance (5.4).
//! - [`synthetic`]: seeded smooth random fields and corridor sites for tests and benchmarks.
//!
//! Every refusal is a [`Reason`] with a stable snake_case reason; nothing here panics on data or
//! returns NaN.

pub mod calibration;
pub mod checks;
pub mod errmodel;
pub mod features;
pub mod heading;
pub mod index;
pub mod matcher;
pub mod profile;
pub mod synthetic;

pub use calibration::{estimate_hard_iron, without_mag_offset, HardIron, HardIronEstimator};
pub use checks::{dr_search_radius_m, level1_check, Consistency, ConsistencyCheck, ConsistencyOutcome};
pub use features::{features_from_attitude, features_from_up, MagFeatures};
pub use index::{MagIndex, SearchArea, SearchRegion, Segment};
pub use matcher::{MagCandidate, MagMatch, MagMatcher, MatchStats};
pub use profile::{Level1Features, MeasuredProfile, PathShape, ProfileBuffer, ProfileMode};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::validate::{check_count, check_range};

/// How the DR/WiFi search radius of `mm@dr+wifi` is chosen (thesis 5.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchRadiusMode {
    /// Always `magnetic.dr_search_radius_m`.
    Fixed,
    /// `magnetic.dr_search_scale_sigma` times the filter's position standard deviation (largest axis),
    /// clamped to `[min_search_radius_m, max_search_radius_m]`.
    Covariance,
}

/// `[magnetic]`: magnetic matching. Keys in Gauss are converted with [`crate::units::gauss_to_ut`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MagneticConfig {
    /// Measured profile length in steps (4.4: the last 10 steps).
    pub profile_length_steps: usize,
    /// Spacing of the measured profile and of the map paths as matched (4.4: RPs interpolated every 0.1 m).
    pub profile_spacing_m: f64,
    /// `difference` (4-5, each feature minus its first sample), `mean` (minus its mean over the profile) or
    /// `raw` intensities.
    pub profile_mode: String,
    /// A profile shorter than this (dead-reckoned) is not matched.
    pub min_profile_length_m: f64,
    /// Largest distance between samples (or map RPs) bridged by interpolation.
    pub max_sample_gap_m: f64,
    /// Readings with |B| above this are saturated or implausible.
    pub max_field_ut: f64,
    /// Readings with |B| below this are missing (a zero vector from a dead sensor).
    pub min_field_ut: f64,
    /// A profile whose B varies by at most this standard deviation comes from a stuck sensor.
    pub max_stuck_std_ut: f64,
    /// Apply level 1 (4.3.3) before matching.
    pub use_level1: bool,
    /// Level 1: smallest range (max - min) of B over the profile.
    pub level1_min_range_gauss: f64,
    /// Level 1: smallest standard deviation of B over the profile.
    pub level1_min_std_gauss: f64,
    /// k of the KNN (4-9).
    pub k_nearest: usize,
    /// Candidates closer than this to a better selected one are not selected too (0 = plain KNN).
    pub knn_min_separation_m: f64,
    /// Sakoe-Chiba band half-width as a share of the profile's point count.
    pub dtw_band_ratio: f64,
    /// Candidate lengths span the measured length times 1 -/+ this.
    pub candidate_length_tolerance_ratio: f64,
    /// Number of candidate lengths over that span (1 = the measured length only).
    pub candidate_length_count: usize,
    /// Prune candidates with LB_Kim and LB_Keogh.
    pub use_lower_bounds: bool,
    /// Abandon a DTW evaluation once it cannot beat the current k-th best.
    pub use_early_abandoning: bool,
    /// Cell size of the grid over the map's points.
    pub index_cell_m: f64,
    /// Search radius around a WiFi fix (`mm@wifi`, 5.5: 15 m).
    pub wifi_search_radius_m: f64,
    /// `fixed` or `covariance`: how the search radius around a DR/WiFi estimate is chosen.
    pub dr_search_radius_mode: String,
    /// Fixed search radius around a DR/WiFi estimate (`mm@dr+wifi`, 5.5: 10 m).
    pub dr_search_radius_m: f64,
    /// Covariance mode: radius = this many standard deviations (5.4: two or three).
    pub dr_search_scale_sigma: f64,
    /// Covariance mode: smallest radius.
    pub min_search_radius_m: f64,
    /// Covariance mode: largest radius.
    pub max_search_radius_m: f64,
    /// Weight of B in the local cost of DTW (4-8 summed over the features, as in 5-16).
    pub feature_weight_b_ratio: f64,
    /// Weight of B_D in the local cost.
    pub feature_weight_b_d_ratio: f64,
    /// Weight of B_H in the local cost.
    pub feature_weight_b_h_ratio: f64,
    /// Shape check: largest difference between the profile's dead-reckoned turn and a candidate's
    /// (180 = no check). Needs step headings ([`ProfileBuffer::step_timed_heading`]).
    pub max_turn_difference_deg: f64,
    /// Direction check: largest difference between the profile's end heading and a candidate's walking
    /// direction (180 = no check). Needs step headings in the frame of the map.
    pub max_heading_difference_deg: f64,
    /// A match whose best cost per point, sqrt(D / n), is above this is refused (`match_cost_too_high`).
    pub max_match_rms_ut: f64,
    /// Candidates ending farther than this from the best count as another place for the ambiguity check
    /// (0 = no check).
    pub ambiguity_separation_m: f64,
    /// A match whose best cost is more than this share of the best other place's cost is refused
    /// (`ambiguous_match`); 1 = no check.
    pub max_ambiguity_ratio: f64,
    /// Consistency check ([`ConsistencyCheck`]): an earlier fix carried forward by the dead-reckoned
    /// displacement must land within this distance of a new one (0 = no check).
    pub consistency_radius_m: f64,
    /// Consistency check: earlier fixes at least this far back (dead-reckoned distance) are compared.
    pub consistency_min_gap_m: f64,
    /// Consistency check: earlier fixes at most this far back are compared.
    pub consistency_max_gap_m: f64,
    /// Level 2 threshold rule: sigma_mm, the fix's standard deviation when it is close (4.4: 5 m).
    pub level2_sigma_m: f64,
    /// Level 2: th_mm1, up to which distance the fix gets sigma_mm (4.4: 10 m).
    pub level2_threshold1_m: f64,
    /// Level 2: th_mm2, beyond which the fix is rejected; in between its sigma is scaled by d / sigma_mm
    /// (4.4: 20 m).
    pub level2_threshold2_m: f64,
}

impl MagneticConfig {
    /// The level-2 threshold rule of 4.3.3 with this section's `level2_*` values (DR/MM2).
    pub fn level2_rule(&self) -> crate::qc::Level2 {
        crate::qc::Level2::ThresholdRule {
            sigma_m: self.level2_sigma_m,
            threshold1_m: self.level2_threshold1_m,
            threshold2_m: self.level2_threshold2_m,
        }
    }

    /// Checks every range; the error names the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_count("magnetic.profile_length_steps", self.profile_length_steps, 1, 200)?;
        check_range("magnetic.profile_spacing_m", self.profile_spacing_m, 0.01, 2.0)?;
        self.profile_mode()?;
        check_range("magnetic.min_profile_length_m", self.min_profile_length_m, 0.0, 500.0)?;
        check_range("magnetic.max_sample_gap_m", self.max_sample_gap_m, self.profile_spacing_m, 50.0)?;
        check_range("magnetic.max_field_ut", self.max_field_ut, 1.0, 10_000.0)?;
        check_range("magnetic.min_field_ut", self.min_field_ut, 0.0, self.max_field_ut)?;
        check_range("magnetic.max_stuck_std_ut", self.max_stuck_std_ut, 0.0, 10.0)?;
        check_range("magnetic.level1_min_range_gauss", self.level1_min_range_gauss, 0.0, 10.0)?;
        check_range("magnetic.level1_min_std_gauss", self.level1_min_std_gauss, 0.0, 10.0)?;
        check_count("magnetic.k_nearest", self.k_nearest, 1, 50)?;
        check_range("magnetic.knn_min_separation_m", self.knn_min_separation_m, 0.0, 100.0)?;
        check_range("magnetic.dtw_band_ratio", self.dtw_band_ratio, 0.0, 1.0)?;
        check_range("magnetic.candidate_length_tolerance_ratio", self.candidate_length_tolerance_ratio, 0.0, 0.5)?;
        check_count("magnetic.candidate_length_count", self.candidate_length_count, 1, 9)?;
        check_range("magnetic.index_cell_m", self.index_cell_m, 0.5, 1000.0)?;
        check_range("magnetic.wifi_search_radius_m", self.wifi_search_radius_m, 0.5, 10_000.0)?;
        self.dr_search_radius_mode()?;
        check_range("magnetic.dr_search_radius_m", self.dr_search_radius_m, 0.5, 10_000.0)?;
        check_range("magnetic.dr_search_scale_sigma", self.dr_search_scale_sigma, 0.5, 10.0)?;
        check_range("magnetic.min_search_radius_m", self.min_search_radius_m, 0.5, 10_000.0)?;
        check_range("magnetic.max_search_radius_m", self.max_search_radius_m, self.min_search_radius_m, 10_000.0)?;
        check_range("magnetic.feature_weight_b_ratio", self.feature_weight_b_ratio, 0.0, 100.0)?;
        check_range("magnetic.feature_weight_b_d_ratio", self.feature_weight_b_d_ratio, 0.0, 100.0)?;
        check_range("magnetic.feature_weight_b_h_ratio", self.feature_weight_b_h_ratio, 0.0, 100.0)?;
        if self.feature_weights().iter().all(|&w| w == 0.0) {
            return Err(Error::config(
                "magnetic.feature_weight_b_ratio",
                "at least one feature weight must be positive",
            ));
        }
        check_range("magnetic.max_turn_difference_deg", self.max_turn_difference_deg, 0.0, 180.0)?;
        check_range("magnetic.max_heading_difference_deg", self.max_heading_difference_deg, 0.0, 180.0)?;
        check_range("magnetic.max_match_rms_ut", self.max_match_rms_ut, 0.0, 1.0e6)?;
        check_range("magnetic.ambiguity_separation_m", self.ambiguity_separation_m, 0.0, 1000.0)?;
        check_range("magnetic.max_ambiguity_ratio", self.max_ambiguity_ratio, 0.0, 1.0)?;
        check_range("magnetic.consistency_radius_m", self.consistency_radius_m, 0.0, 1000.0)?;
        check_range("magnetic.consistency_min_gap_m", self.consistency_min_gap_m, 0.0, 1000.0)?;
        check_range("magnetic.consistency_max_gap_m", self.consistency_max_gap_m, self.consistency_min_gap_m, 1000.0)?;
        check_range("magnetic.level2_sigma_m", self.level2_sigma_m, 0.01, 1000.0)?;
        check_range("magnetic.level2_threshold1_m", self.level2_threshold1_m, 0.0, 10_000.0)?;
        check_range("magnetic.level2_threshold2_m", self.level2_threshold2_m, self.level2_threshold1_m, 10_000.0)?;
        Ok(())
    }

    /// The profile mode as a type.
    pub fn profile_mode(&self) -> Result<ProfileMode> {
        match self.profile_mode.as_str() {
            "difference" => Ok(ProfileMode::Difference),
            "raw" => Ok(ProfileMode::Raw),
            "mean" => Ok(ProfileMode::Mean),
            other => {
                Err(Error::config("magnetic.profile_mode", format!("`{other}` is not one of: difference, mean, raw")))
            }
        }
    }

    /// `[B, B_D, B_H]` weights of the DTW local cost.
    pub fn feature_weights(&self) -> [f64; 3] {
        [self.feature_weight_b_ratio, self.feature_weight_b_d_ratio, self.feature_weight_b_h_ratio]
    }

    /// The DR search-radius mode as a type.
    pub fn dr_search_radius_mode(&self) -> Result<SearchRadiusMode> {
        match self.dr_search_radius_mode.as_str() {
            "fixed" => Ok(SearchRadiusMode::Fixed),
            "covariance" => Ok(SearchRadiusMode::Covariance),
            other => Err(Error::config(
                "magnetic.dr_search_radius_mode",
                format!("`{other}` is not one of: fixed, covariance"),
            )),
        }
    }
}

impl Default for MagneticConfig {
    /// The `[magnetic]` section of the compiled-in defaults.
    fn default() -> Self {
        crate::Config::default().magnetic
    }
}
