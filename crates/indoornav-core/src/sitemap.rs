//! The site map in memory: what a survey produces and what every positioning strategy matches against.
//!
//! It holds, per site: the frame and floor plan, the survey walks it was built from, magnetic reference
//! points kept in path order per walk (so candidate profiles can be cut in either walking direction, thesis
//! 4.2.1), WiFi reference points (one per survey scan, thesis 5.2) and access points with their estimated
//! positions and path-loss parameters (5.2.1). `indoornav-io` stores it as a versioned SQLite file; the
//! engine only ever sees this struct.

use crate::magnetic::heading::HeadingCalibration;
use crate::recording::{FloorPlan, SiteFrame};
use crate::walkable::{PlanPolygon, WalkableSpace};
use crate::wifi::WifiErrorModel;

/// One survey walk the map was built from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurveyWalk {
    /// Walk name (file stem of the log).
    pub name: String,
    /// Device model that recorded it.
    pub device: String,
    /// Path of the source log.
    pub source_path: String,
    /// Number of truth points used to label it.
    pub truth_points: usize,
    /// Labelling residual: RMS over links of how far the step-based path missed the next truth point
    /// before correction, metres (thesis 4.2.1 walk-survey).
    pub labelling_residual_rms_m: f64,
}

/// A magnetic reference point (thesis 4-1): features of the levelled field at a labelled position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MagRp {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Distance along the survey path from its start, metres (increasing within a path).
    pub s_m: f64,
    /// Total intensity B, microtesla.
    pub b_ut: f64,
    /// Vertical intensity B_D (4-4), microtesla (positive down, as in the thesis's NED).
    pub b_d_ut: f64,
    /// Horizontal intensity B_H = sqrt(B^2 - B_D^2), microtesla.
    pub b_h_ut: f64,
    /// True for RPs at detected steps, false for the ones interpolated between steps.
    pub at_step: bool,
}

/// The magnetic RPs of one survey walk on one floor, in walking order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MagPath {
    /// Index into [`SiteMap::walks`].
    pub walk: u32,
    /// Floor of the path.
    pub floor: i32,
    /// RPs in walking order, spaced about `survey.mag_rp_spacing_m` apart.
    pub rps: Vec<MagRp>,
}

/// A WiFi reference point: one survey scan at its labelled position (thesis 2-1, 5.2).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WifiRp {
    /// Index into [`SiteMap::walks`].
    pub walk: u32,
    /// Scan time within its walk, seconds.
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
    /// (AP index into [`SiteMap::aps`], RSS dBm), sorted by AP index, one entry per AP, stale entries dropped.
    pub rss: Vec<(u32, f64)>,
}

/// Why an AP has no usable position estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ApFlag {
    /// Localized; the estimate is usable.
    Ok,
    /// Seen at fewer RPs than `aps.min_observations_count`.
    TooFewObservations,
    /// The observation geometry is degenerate (all on a line, or the normal matrix is singular).
    DegenerateGeometry,
    /// The least-squares iteration did not converge or ended outside physical parameter ranges.
    NotConverged,
}

impl ApFlag {
    /// Stable name used in the map file and JSON.
    pub fn name(self) -> &'static str {
        match self {
            ApFlag::Ok => "ok",
            ApFlag::TooFewObservations => "too_few_observations",
            ApFlag::DegenerateGeometry => "degenerate_geometry",
            ApFlag::NotConverged => "not_converged",
        }
    }

    /// Inverse of [`ApFlag::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "ok" => Some(ApFlag::Ok),
            "too_few_observations" => Some(ApFlag::TooFewObservations),
            "degenerate_geometry" => Some(ApFlag::DegenerateGeometry),
            "not_converged" => Some(ApFlag::NotConverged),
            _ => None,
        }
    }
}

/// Position and path-loss model of one AP from least squares on the survey RSS (thesis 5-1..5-6):
/// `RSS = -10 n log10(d) - A`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ApEstimate {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Path-loss exponent n (typically 2-6 indoors).
    pub path_loss_exponent: f64,
    /// The constant A of (5-1), dB (RSS at 1 m is -A).
    pub a_db: f64,
    /// Covariance of (x, y, n, A), row-major 4x4.
    pub cov: [[f64; 4]; 4],
    /// Horizontal dilution of precision of the fit.
    pub hdop: f64,
    /// Standard deviation of the RSS residuals, dB.
    pub rss_residual_std_db: f64,
}

/// One access point of the site.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ApRecord {
    /// BSSID, lower case `aa:bb:cc:dd:ee:ff`.
    pub bssid: String,
    /// SSID when known.
    pub ssid: String,
    /// Frequency in MHz (0 when unknown).
    pub freq_mhz: f64,
    /// Number of WiFi RPs that heard it.
    pub observations: usize,
    /// Mean and spread of its RSS over the RPs, dBm / dB.
    pub rss_mean_dbm: f64,
    /// AP importance (thesis 5-7 read as the spread of the AP's RSS over the map), dB.
    pub importance_db: f64,
    /// Position and path-loss estimate when the AP could be localised.
    pub estimate: Option<ApEstimate>,
    /// Why not, when it could not.
    pub flag: Option<ApFlag>,
}

/// A place where a survey walk changed floor (stairs, a lift, an escalator): the last truth point on the old
/// floor and the first on the new one.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FloorTransition {
    /// Index into [`SiteMap::walks`].
    pub walk: u32,
    /// The floor the walk left.
    pub floor_from: i32,
    /// The floor it reached.
    pub floor_to: i32,
    /// Time of the last truth point on the old floor, seconds from the walk's start.
    pub t_from_s: f64,
    /// Time of the first truth point on the new floor.
    pub t_to_s: f64,
    /// Where the walker left the old floor, site frame, metres.
    pub from_xy_m: [f64; 2],
    /// Where the walker reached the new floor.
    pub to_xy_m: [f64; 2],
    /// The barometer's altitude change over the transition, m, when the walk logged one and it saw the
    /// change.
    pub altitude_change_m: Option<f64>,
}

/// Everything positioning needs about one site.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SiteMap {
    /// Site name.
    pub site: String,
    /// The metric frame of every coordinate in the map.
    pub frame: SiteFrame,
    /// Floors present in the map.
    pub floors: Vec<i32>,
    /// Floor-plan image, when the dataset has one.
    pub floor_plan: Option<FloorPlan>,
    /// Walks the map was built from.
    pub walks: Vec<SurveyWalk>,
    /// Magnetic RPs, one path per walk and floor.
    pub mag_paths: Vec<MagPath>,
    /// WiFi RPs.
    pub wifi_rps: Vec<WifiRp>,
    /// Access points; [`WifiRp::rss`] refers to them by index.
    pub aps: Vec<ApRecord>,
    /// Closed polygons of the floor plans (outlines and obstacles), site frame, when the site has them.
    pub plan_polygons: Vec<PlanPolygon>,
    /// Where a walker can be, per floor (from the survey paths and the plan polygons).
    pub walkable: WalkableSpace,
    /// The rotation between magnetic and site headings, when the survey could learn it.
    pub heading: Option<HeadingCalibration>,
    /// How wrong the survey's own WiFi fixes were, by how well they matched (leave one walk out inside the
    /// survey), when it had enough walks: the sigma of every fix on this map.
    pub wifi_error_model: Option<WifiErrorModel>,
    /// Where survey walks changed floor (empty when none did).
    pub floor_transitions: Vec<FloorTransition>,
    /// Storey height learned from the survey walks' barometers over their floor changes, metres (the
    /// median of altitude change per floor; `None` when no walk with a barometer changed floor).
    pub storey_height_m: Option<f64>,
    /// The resolved configuration the map was built with (TOML).
    pub config_toml: String,
    /// Version of the software that built it.
    pub software_version: String,
}

impl SiteMap {
    /// Number of magnetic RPs over all paths.
    pub fn mag_rp_count(&self) -> usize {
        self.mag_paths.iter().map(|p| p.rps.len()).sum()
    }

    /// Index of an AP by BSSID.
    pub fn ap_index(&self, bssid: &str) -> Option<u32> {
        self.aps.iter().position(|a| a.bssid == bssid).map(|i| i as u32)
    }
}
