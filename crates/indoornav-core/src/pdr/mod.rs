//! Pedestrian dead reckoning (thesis 2.3.2, 4.3.1): steps from the accelerometer, a length per step and a
//! walking heading per step. The strategy `dr` chains them through the position-tracking filter in the
//! fusion engine, like every other strategy (`fusion::Engine`).
//!
//! - [`steps`]: streaming step detection on the low-pass filtered accelerometer magnitude, with the step
//!   frequency f_k and acceleration variance v_k of (2-8) per step.
//! - [`length`]: step-length models, the linear model (2-7) fitted by least squares from walks with truth
//!   points, and the Weinberg model as the default.
//! - [`heading`]: the walking heading per step from an attitude track (integrated rotation about the
//!   vertical, plus a constant offset between phone and walking direction).
//! - [`stream`]: all three, one sensor event at a time, for the real-time engine.
//!
//! See `docs/algorithms/pdr.md`.

pub mod heading;
pub mod length;
pub mod steps;
pub mod stream;
#[cfg(test)]
mod walk_tests;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::validate::{check_count, check_range};

pub use heading::{HeadingTrack, WalkingHeading};
pub use length::{
    fit_step_model, is_plausible_segment, step_turn_rad, truth_segments, truth_segments_turning, FitLaw, FitSummary,
    StepLaw, StepModel, TruthSegment,
};
pub use steps::{detect_steps, StepDetector, StepEvent, StepStats};
pub use stream::PdrStream;

/// One step of the walker, as the position filter consumes it (`docs/architecture.md`, data contracts).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// What the detector saw: time, frequency, variance, swing.
    pub event: StepEvent,
    /// Step length from the step model, metres.
    pub length_m: f64,
    /// Walking heading over the step, clockwise from north, radians (attitude frame plus the phone-to-walk
    /// offset), unwrapped (continuous across +-pi so differences are turns).
    pub heading_rad: f64,
    /// Walking heading change since the previous step, radians.
    pub dheading_rad: f64,
}

/// Where PDR takes the walking heading from (`pdr.heading_source_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadingSource {
    /// The heading the bias-corrected gyro alone gives (`AttitudeState::gyro_heading_rad`): the attitude
    /// filter's tilt and bias, none of its heading corrections.
    Gyro,
    /// The rotation about the vertical of the filter's attitude `q_nav_device`, every correction included.
    Attitude,
}

/// `[pdr]`: step detection, step length and walking heading.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdrConfig {
    /// Cut-off of the low-pass filter on the accelerometer magnitude, Hz.
    pub lowpass_cutoff_hz: f64,
    /// Time constant of the slow mean (gravity level) removed from the filtered magnitude, s.
    pub gravity_window_s: f64,
    /// Peaks closer than this to the previous step are merged into it, s.
    pub min_step_period_s: f64,
    /// A longer gap ends a walking bout, s.
    pub max_step_period_s: f64,
    /// Step period assumed for the first step of a bout, s.
    pub first_step_period_s: f64,
    /// Fewest steps a bout needs before its steps count (shorter bouts are shuffling or turning on the spot).
    pub min_bout_steps: usize,
    /// Smallest peak-to-valley swing that can be a step, m/s^2.
    pub min_swing_mps2: f64,
    /// A swing must exceed this share of the recent typical swing.
    pub min_swing_ratio: f64,
    /// Time constant of the recent typical swing, s.
    pub swing_window_s: f64,
    /// Smallest step length any model may give, m.
    pub min_step_length_m: f64,
    /// Largest step length any model may give, m.
    pub max_step_length_m: f64,
    /// Weinberg constant K, m per (m/s^2)^(1/4).
    pub k_weinberg: f64,
    /// Ridge weight of the linear fit, relative to the data spread.
    pub fit_ridge_ratio: f64,
    /// Cap of the turn feature |dpsi| of the linear step-length law, rad (0 turns the term off).
    pub turn_cap_rad: f64,
    /// Fewest truth segments a fit needs.
    pub min_fit_segments_count: usize,
    /// Steps over which the attitude heading is averaged for the walking heading.
    pub heading_window_steps: usize,
    /// Where the walking heading comes from.
    pub heading_source_mode: HeadingSource,
    /// Known start pose: the heading comes from the first truth point at least this far from the start, m.
    pub init_baseline_m: f64,
}

impl PdrConfig {
    /// Range checks; errors name the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_range("pdr.lowpass_cutoff_hz", self.lowpass_cutoff_hz, 0.5, 20.0)?;
        check_range("pdr.gravity_window_s", self.gravity_window_s, 0.2, 60.0)?;
        check_range("pdr.min_step_period_s", self.min_step_period_s, 0.1, 1.0)?;
        check_range("pdr.max_step_period_s", self.max_step_period_s, 0.5, 5.0)?;
        if self.max_step_period_s <= self.min_step_period_s {
            return Err(crate::Error::config("pdr.max_step_period_s", "must exceed pdr.min_step_period_s"));
        }
        check_range(
            "pdr.first_step_period_s",
            self.first_step_period_s,
            self.min_step_period_s,
            self.max_step_period_s,
        )?;
        check_count("pdr.min_bout_steps", self.min_bout_steps, 1, 10)?;
        check_range("pdr.min_swing_mps2", self.min_swing_mps2, 0.0, 20.0)?;
        check_range("pdr.min_swing_ratio", self.min_swing_ratio, 0.0, 1.0)?;
        check_range("pdr.swing_window_s", self.swing_window_s, 0.2, 60.0)?;
        check_range("pdr.min_step_length_m", self.min_step_length_m, 0.0, 2.0)?;
        check_range("pdr.max_step_length_m", self.max_step_length_m, 0.1, 3.0)?;
        if self.max_step_length_m <= self.min_step_length_m {
            return Err(crate::Error::config("pdr.max_step_length_m", "must exceed pdr.min_step_length_m"));
        }
        check_range("pdr.k_weinberg", self.k_weinberg, 0.01, 5.0)?;
        check_range("pdr.fit_ridge_ratio", self.fit_ridge_ratio, 0.0, 1e3)?;
        check_range("pdr.turn_cap_rad", self.turn_cap_rad, 0.0, std::f64::consts::PI)?;
        check_count("pdr.min_fit_segments_count", self.min_fit_segments_count, 3, 100_000)?;
        check_count("pdr.heading_window_steps", self.heading_window_steps, 1, 8)?;
        check_range("pdr.init_baseline_m", self.init_baseline_m, 0.5, 100.0)?;
        Ok(())
    }
}
