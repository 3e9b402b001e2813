//! The output of every positioning strategy: a time series of estimates with their uncertainty, and every
//! position fix that was offered to the filter with what happened to it.

use crate::qc::Reason;

/// Where a position fix came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FixSource {
    /// Single-scan WiFi fingerprinting (KNN).
    Wifi,
    /// Differential WiFi fingerprinting (5-13).
    WifiDiff,
    /// Profile-based WiFi fingerprinting (5.2.3).
    WifiProfile,
    /// Trilateration from the site map's AP estimates.
    WifiTrilat,
    /// Magnetic matching (any search area).
    Mm,
    /// A known position (truth initialisation, user input).
    Known,
}

impl FixSource {
    /// Stable lower-case name used in JSON (`fixes: {SOURCE: ...}`).
    pub fn name(self) -> &'static str {
        match self {
            FixSource::Wifi => "wifi",
            FixSource::WifiDiff => "wifi-diff",
            FixSource::WifiProfile => "wifi-profile",
            FixSource::WifiTrilat => "wifi-trilat",
            FixSource::Mm => "mm",
            FixSource::Known => "known",
        }
    }
}

/// What made an output epoch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EpochKind {
    /// The start of the estimator (a known pose, or the WiFi start's fit).
    Start,
    /// A step predicted the state.
    Step,
    /// A WiFi fix: used by the estimator, or output as it is (WiFi strategies, before a start).
    Wifi,
    /// A magnetic fix: used by the estimator, or output as it is (the standalone matching strategies).
    Mm,
}

impl EpochKind {
    /// Stable name (the `kind` column of a trajectory CSV).
    pub fn name(self) -> &'static str {
        match self {
            EpochKind::Start => "start",
            EpochKind::Step => "step",
            EpochKind::Wifi => "wifi",
            EpochKind::Mm => "mm",
        }
    }

    /// Every kind.
    pub const ALL: [EpochKind; 4] = [EpochKind::Start, EpochKind::Step, EpochKind::Wifi, EpochKind::Mm];
}

impl serde::Serialize for EpochKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// One estimate of the walker's state.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Epoch {
    /// Seconds from the recording start.
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
    /// Walking heading, clockwise from north, radians (NaN for strategies without heading, e.g. WiFi alone).
    pub heading_rad: f64,
    /// Position covariance [[ee, en], [ne, nn]], m^2.
    pub cov_xy_m2: [[f64; 2]; 2],
    /// What made it.
    pub kind: EpochKind,
}

/// A position fix offered to a strategy, and its fate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixRecord {
    /// Seconds from the recording start.
    pub t_s: f64,
    /// Source of the fix.
    pub source: FixSource,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Standard deviation the fix was given (per axis), metres.
    pub sigma_m: f64,
    /// Whether it changed the estimate.
    pub used: bool,
    /// Why it was used or rejected ([`Reason::name`] is the stable code: `used`, `innovation_above_gate`,
    /// `level1_flat_profile`, `too_few_aps`, ...).
    pub reason: Reason,
    /// Distance between the fix and the predicted position, metres (NaN when there was no prediction).
    pub innovation_m: f64,
    /// Source-specific match cost (KNN distance in dB, DTW cost), NaN when not applicable.
    pub cost: f64,
}

impl FixRecord {
    /// A fix that was offered but never got a position (no search area, a refused match): recorded so the
    /// fixes table counts it, with its reason and, where known, its cost.
    pub fn without_position(t_s: f64, source: FixSource, reason: Reason, cost: f64) -> Self {
        FixRecord {
            t_s,
            source,
            x_m: f64::NAN,
            y_m: f64::NAN,
            sigma_m: f64::NAN,
            used: false,
            reason,
            innovation_m: f64::NAN,
            cost,
        }
    }
}

/// Estimates and fixes of one strategy over one recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Strategy name (`dr`, `wifi`, `dr+wifi+mm@dr+wifi`, ...).
    pub strategy: String,
    /// Estimates in time order.
    pub epochs: Vec<Epoch>,
    /// Every fix offered, in time order.
    pub fixes: Vec<FixRecord>,
    /// Run-level diagnostics in plain words (e.g. "no magnetometer: magnetic updates off").
    pub notes: Vec<String>,
}
