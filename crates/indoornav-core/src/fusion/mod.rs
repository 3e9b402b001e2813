//! The fusion engine (thesis 5.3, 5.4, 5.5): every positioning strategy of DESIGN.md's table, run by one
//! streaming [`Engine`].
//!
//! The engine is the two-filter DR of 4.3 (the attitude filter of chapter 3 feeding PDR, PDR feeding the
//! position-tracking KF of 4-10) with WiFi fixes (5.2) and magnetic matching (4.2) wired in as each strategy
//! says. Sensor events are pushed in time order (a bounded buffer reorders those up to
//! `fusion.reorder_window_s` late); the estimate, its covariance and the diagnostics can be read at any
//! time. The batch replay of a [`Recording`](crate::Recording) ([`run`]) pushes the recording's events
//! through exactly the same calls.
//!
//! - [`Strategy`]: the strategies by name with their thesis labels.
//! - [`PreparedMap`]: the radio map and the magnetic index of one site map, built once and shared by every
//!   walk (and every thread) positioned against it.
//! - [`Engine`]: the streaming engine; [`Estimate`] and [`Diagnostics`] are what it reports.
//! - [`Plan`]: what a strategy does (which sources feed the estimator, which level-2 rules, what the output
//!   is), derived once from its name.
//! - [`Estimator`]: the state a strategy's steps and fixes drive ([`KalmanEstimator`], the filter of 4.3).
//! - [`Init`], [`StartPose`]: the known start pose (`--init truth`) or a start from WiFi alone.
//! - [`FusionConfig`]: the `[fusion]` section (gates, sigmas, what feeds what, the WiFi start).
//!
//! See `docs/algorithms/fusion.md`.

mod diagnostics;
mod engine;
mod estimator;
mod frontend;
mod mag_pipe;
mod odometry;
mod particle;
mod plan;
mod prepared;
mod reorder;
mod replay;
mod smoother;
mod start;
pub mod synthetic;
#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::validate::{check_count, check_range};
use crate::wifi::WifiMethod;

pub use diagnostics::{condition, Diagnostics, Estimate, Mode, Output, SourceCounts, StartKind};
pub use engine::health::{dedup_scan, HealthConfig, SensorGap, SensorHealth, StreamHealth, StreamState};
pub use engine::Engine;
pub use estimator::{Estimator, KalmanEstimator};
pub use odometry::time_share;
pub use particle::{ParticleConfig, ParticleFilter, ParticleStats, WifiStartInput};
pub use plan::{EstimatorKind, MmPlan, OutputOf, Plan, WifiUse};
pub use prepared::PreparedMap;
pub use replay::{
    gyro_prior, push_event, replay_steps, run, run_with_output, truth_start_pose, walk_truth_segments, Init,
    KnownStart, RecordingEvents, ReplayEvent, RunOutput,
};
pub use smoother::{ParticleHistory, SmoothedPoint};
pub use start::{known_start_truth_points, HeadingFit, StartPose};

/// Where magnetic matching looks for candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MmArea {
    /// The whole map (`mm`, and the DR/MM strategies of chapter 4).
    Whole,
    /// A circle around the newest WiFi fix (`mm@wifi`, structure 1; 5.3).
    WifiCircle,
    /// A circle around the DR/WiFi estimate, sized from its covariance (`mm@dr+wifi`, structure 2; 5.4
    /// level 3).
    FilterCircle,
}

/// A positioning strategy (DESIGN.md, "Strategies to compare").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// `dr` (A): PDR alone.
    Dr,
    /// `wifi`, `wifi-diff`, `wifi-profile`, `wifi-trilat` (B): WiFi positioning alone.
    Wifi(WifiMethod),
    /// `dr+wifi` (C): the position-tracking filter with WiFi fixes.
    DrWifi,
    /// `mm` (D): magnetic matching over the whole map.
    Mm,
    /// `mm@wifi` (E): magnetic matching inside the circle around the WiFi fix.
    MmAtWifi,
    /// `mm@dr+wifi` (F): magnetic matching inside the circle around the DR/WiFi estimate.
    MmAtDrWifi,
    /// `dr+wifi+mm@wifi` (G, structure 1): the filter with WiFi and E fixes.
    Structure1,
    /// `dr+wifi+mm@dr+wifi` (H, structure 2): the filter with WiFi and F fixes, three QC levels.
    Structure2,
    /// `dr+mm1` (chapter 4): PDR with whole-map MM fixes, plain KF, level 1 only.
    DrMm1,
    /// `dr+mm2` (chapter 4): the same with the level-2 threshold rule.
    DrMm2,
    /// `dr+mm3` (chapter 4): the same with the adaptive KF.
    DrMm3,
    /// `pf` (structure 3, beyond the thesis): the map-aware particle filter with PDR steps, WiFi and
    /// magnetic likelihoods and the walkable space; starts from nothing.
    Pf,
}

impl Strategy {
    /// Every strategy, in the thesis's order.
    pub const ALL: [Strategy; 15] = [
        Strategy::Dr,
        Strategy::Wifi(WifiMethod::Knn),
        Strategy::Wifi(WifiMethod::Diff),
        Strategy::Wifi(WifiMethod::Profile),
        Strategy::Wifi(WifiMethod::Trilat),
        Strategy::DrWifi,
        Strategy::Mm,
        Strategy::MmAtWifi,
        Strategy::MmAtDrWifi,
        Strategy::Structure1,
        Strategy::Structure2,
        Strategy::DrMm1,
        Strategy::DrMm2,
        Strategy::DrMm3,
        Strategy::Pf,
    ];

    /// The stable name (`dr+wifi+mm@dr+wifi`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Dr => "dr",
            Strategy::Wifi(m) => m.name(),
            Strategy::DrWifi => "dr+wifi",
            Strategy::Mm => "mm",
            Strategy::MmAtWifi => "mm@wifi",
            Strategy::MmAtDrWifi => "mm@dr+wifi",
            Strategy::Structure1 => "dr+wifi+mm@wifi",
            Strategy::Structure2 => "dr+wifi+mm@dr+wifi",
            Strategy::DrMm1 => "dr+mm1",
            Strategy::DrMm2 => "dr+mm2",
            Strategy::DrMm3 => "dr+mm3",
            Strategy::Pf => "pf",
        }
    }

    /// The thesis label (table 5-2: A-H; `ch. 4` for the DR/MM strategies of table 4-1).
    pub fn label(self) -> &'static str {
        match self {
            Strategy::Dr => "A",
            Strategy::Wifi(_) => "B",
            Strategy::DrWifi => "C",
            Strategy::Mm => "D",
            Strategy::MmAtWifi => "E",
            Strategy::MmAtDrWifi => "F",
            Strategy::Structure1 => "G",
            Strategy::Structure2 => "H",
            Strategy::DrMm1 | Strategy::DrMm2 | Strategy::DrMm3 => "ch. 4",
            Strategy::Pf => "S3",
        }
    }

    /// One line saying what it does.
    pub fn description(self) -> &'static str {
        match self {
            Strategy::Dr => "PDR only",
            Strategy::Wifi(WifiMethod::Knn) => "WiFi fingerprinting, single scan",
            Strategy::Wifi(WifiMethod::Diff) => "WiFi fingerprinting, differential (5-13)",
            Strategy::Wifi(WifiMethod::Profile) => "WiFi fingerprinting, profile-based (5.2.3)",
            Strategy::Wifi(WifiMethod::Trilat) => "WiFi trilateration from the AP models",
            Strategy::DrWifi => "PDR filter with WiFi fixes",
            Strategy::Mm => "magnetic matching over the whole map",
            Strategy::MmAtWifi => "magnetic matching inside the WiFi circle",
            Strategy::MmAtDrWifi => "magnetic matching inside the DR/WiFi circle",
            Strategy::Structure1 => "structure 1: PDR filter with WiFi and E fixes",
            Strategy::Structure2 => "structure 2: PDR filter with WiFi and F fixes, three QC levels",
            Strategy::DrMm1 => "PDR + MM, plain KF",
            Strategy::DrMm2 => "PDR + MM, threshold rule",
            Strategy::DrMm3 => "PDR + MM, adaptive KF (4-12..4-18)",
            Strategy::Pf => {
                "structure 3: map-aware particle filter, PDR with WiFi and magnetic likelihoods, from nothing"
            }
        }
    }

    /// The strategy of a name; [`Error::UnknownStrategy`] listing the known names otherwise.
    pub fn from_name(name: &str) -> Result<Strategy> {
        Strategy::ALL.into_iter().find(|s| s.name() == name).ok_or_else(|| Error::UnknownStrategy {
            name: name.to_string(),
            known: Strategy::ALL.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
        })
    }
}

/// `[fusion]`: the integration of DR, WiFi and magnetic matching (thesis 5.4, 5.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionConfig {
    /// WiFi method whose fixes feed C, E, F, G, H and the WiFi start: `wifi`, `wifi-diff`, `wifi-profile`,
    /// `wifi-trilat`.
    pub wifi_method: String,
    /// Standard deviation of a WiFi fix in the filter, m (5.5: 10 m).
    pub wifi_sigma_m: f64,
    /// Innovations up to this keep `wifi_sigma_m`; above, the sigma is the innovation itself (4.3.3), m.
    pub wifi_threshold1_m: f64,
    /// A WiFi fix whose innovation exceeds this is rejected, m (5.5: 15 m).
    pub wifi_gate_m: f64,
    /// Standard deviation of a magnetic fix in the structures' filter, m (5.5: 10 m).
    pub mm_sigma_m: f64,
    /// Innovations up to this keep `mm_sigma_m`; above, the sigma is the innovation itself, m.
    pub mm_threshold1_m: f64,
    /// A magnetic fix whose innovation exceeds this is rejected, m (5.5: 15 m).
    pub mm_gate_m: f64,
    /// Magnetic matching runs every this many steps once a full profile exists.
    pub mm_every_steps: usize,
    /// The WiFi search circle (E, G) is centred on the newest accepted WiFi fix no older than this, s.
    pub max_wifi_fix_age_s: f64,
    /// Events up to this much out of time order are put back in order, s (0: no buffering).
    pub reorder_window_s: f64,
    /// WiFi start: fewest accepted WiFi fixes in the heading fit.
    pub init_min_fixes_count: usize,
    /// WiFi start: the dead-reckoned track must span at least this between its fixes, m.
    pub init_min_baseline_m: f64,
    /// WiFi start: fixes within this of the fitted track are inliers, m.
    pub init_inlier_m: f64,
    /// WiFi start: smallest share of inliers among the fixes of the fit.
    pub init_min_inlier_ratio: f64,
    /// WiFi start: the fit is accepted when its heading standard deviation is below this, deg.
    pub init_max_heading_sigma_deg: f64,
    /// WiFi start: spacing of the coarse search over headings, deg.
    pub init_heading_grid_deg: f64,
    /// WiFi start: at most this many of the newest fixes enter the fit.
    pub init_max_fixes_count: usize,
    /// Diagnostics: no fix used for this long means the estimate runs on dead reckoning alone, s.
    pub dr_only_after_s: f64,
    /// Diagnostics: an estimate farther than this from every reference point is outside the mapped area, m.
    pub outside_map_m: f64,
    /// Profile-based WiFi (5.2.3): earlier scans within this many steps are linked (5.5: 10 steps).
    pub profile_links_steps: usize,
    /// Known start: the heading's standard deviation is at least atan(this / chord), the chord being the
    /// distance to the truth point the heading was taken from, m.
    pub start_chord_sigma_m: f64,
    /// Level-2 gates widen to this many standard deviations of the predicted innovation when that is larger
    /// than the gate in metres (0: fixed gates, as the thesis).
    pub gate_widen_sigma: f64,
    /// A magnetic match whose k candidates lie farther than this from their mean is rejected, m (0: off).
    pub mm_max_spread_m: f64,
    /// This many WiFi fixes in a row that passed level 1 but failed the level-2 gate move the filter onto the
    /// newest of them (the filter has diverged; 0: never).
    pub reset_after_rejections_count: usize,
    /// Smallest share of inliers in the re-fit after a divergence.
    pub refit_min_inlier_ratio: f64,
    /// A WiFi fix whose map has a learned error model enters the filter with the larger of the model's
    /// sigma (widened while the stream disagrees with the filter) and `wifi_sigma_m`, the first band
    /// widened with it, the gate `wifi_gate_m` kept (false: `wifi_sigma_m` and the bands always).
    pub use_wifi_survey_sigma: bool,
    /// With a learned sigma: the fixes' consistency with the filter (their NIS against that sigma) is a
    /// running mean over about this many fixes.
    pub wifi_bias_memory_count: usize,
    /// Structures 1, 2 and `pf` weigh magnetic fixes by the map's magnetic error model (the survey's own
    /// leave-one-walk-out matches, `magnetic::errmodel`): a fix enters the Kalman structures with the
    /// larger of the model's sigma and `mm_sigma_m`, and on a map whose survey fixes were no better than a
    /// point drawn at random in the search circle these strategies do not match at all (false: the
    /// nominal sigma always, as the thesis).
    pub use_mm_survey_model: bool,
}

impl FusionConfig {
    /// Range checks; errors name the dotted key.
    pub fn validate(&self) -> Result<()> {
        self.wifi_method()?;
        check_range("fusion.wifi_sigma_m", self.wifi_sigma_m, 0.1, 1000.0)?;
        check_range("fusion.wifi_threshold1_m", self.wifi_threshold1_m, 0.1, 10_000.0)?;
        check_range("fusion.wifi_gate_m", self.wifi_gate_m, self.wifi_threshold1_m, 10_000.0)?;
        check_range("fusion.mm_sigma_m", self.mm_sigma_m, 0.1, 1000.0)?;
        check_range("fusion.mm_threshold1_m", self.mm_threshold1_m, 0.1, 10_000.0)?;
        check_range("fusion.mm_gate_m", self.mm_gate_m, self.mm_threshold1_m, 10_000.0)?;
        check_count("fusion.mm_every_steps", self.mm_every_steps, 1, 100)?;
        check_range("fusion.max_wifi_fix_age_s", self.max_wifi_fix_age_s, 0.0, 600.0)?;
        check_range("fusion.reorder_window_s", self.reorder_window_s, 0.0, 10.0)?;
        check_count("fusion.init_min_fixes_count", self.init_min_fixes_count, 2, 1000)?;
        check_range("fusion.init_min_baseline_m", self.init_min_baseline_m, 0.0, 1000.0)?;
        check_range("fusion.init_inlier_m", self.init_inlier_m, 0.1, 1000.0)?;
        check_range("fusion.init_min_inlier_ratio", self.init_min_inlier_ratio, 0.0, 1.0)?;
        check_range("fusion.init_max_heading_sigma_deg", self.init_max_heading_sigma_deg, 0.1, 180.0)?;
        check_range("fusion.init_heading_grid_deg", self.init_heading_grid_deg, 0.1, 45.0)?;
        check_count("fusion.init_max_fixes_count", self.init_max_fixes_count, self.init_min_fixes_count, 10_000)?;
        check_range("fusion.dr_only_after_s", self.dr_only_after_s, 0.0, 3600.0)?;
        check_range("fusion.outside_map_m", self.outside_map_m, 0.1, 10_000.0)?;
        check_count("fusion.profile_links_steps", self.profile_links_steps, 1, 200)?;
        check_range("fusion.start_chord_sigma_m", self.start_chord_sigma_m, 0.0, 100.0)?;
        check_range("fusion.gate_widen_sigma", self.gate_widen_sigma, 0.0, 100.0)?;
        check_range("fusion.mm_max_spread_m", self.mm_max_spread_m, 0.0, 1000.0)?;
        check_count("fusion.reset_after_rejections_count", self.reset_after_rejections_count, 0, 1000)?;
        check_range("fusion.refit_min_inlier_ratio", self.refit_min_inlier_ratio, 0.0, 1.0)?;
        check_count("fusion.wifi_bias_memory_count", self.wifi_bias_memory_count, 1, 1000)?;
        Ok(())
    }

    /// `wifi_method` as a type.
    pub fn wifi_method(&self) -> Result<WifiMethod> {
        WifiMethod::from_name(&self.wifi_method).ok_or_else(|| {
            Error::config(
                "fusion.wifi_method",
                format!("`{}` is not one of: wifi, wifi-diff, wifi-profile, wifi-trilat", self.wifi_method),
            )
        })
    }
}
