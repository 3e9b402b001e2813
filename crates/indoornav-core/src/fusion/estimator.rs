//! The estimator a strategy's steps and fixes drive, behind one interface: the position-tracking Kalman
//! filter of 4.3 ([`KalmanEstimator`]) and the particle filter of structure 3
//! (`super::particle::ParticleFilter`). The engine owns the event loop, the start, the floor and the
//! output; an estimator only carries the state. Every estimator takes steps and position fixes; one that
//! can weigh hypotheses by a whole WiFi scan or a magnetic match's candidates says so by answering
//! [`Estimator::observe_wifi_scan`] and [`Estimator::observe_magnetic_match`].

use super::particle::{ParticleStats, WifiStartInput};
use super::smoother::SmoothedPoint;
use crate::error::Result;
use crate::filter::{FilterConfig, FilterInit, FixOutcome, PositionFilter, PositionFix};
use crate::magnetic::MagMatch;
use crate::qc::Level2;
use crate::trajectory::{Epoch, EpochKind};

/// What the engine asks of an estimator.
pub trait Estimator: Send + Sync {
    /// Time of the state, seconds (the last step or fix).
    fn t_s(&self) -> f64;
    /// Position (east, north), metres.
    fn position_m(&self) -> [f64; 2];
    /// Walking heading, clockwise from north, radians.
    fn heading_rad(&self) -> f64;
    /// Position covariance [[ee, en], [ne, nn]], m^2.
    fn cov_xy_m2(&self) -> [[f64; 2]; 2];
    /// Relative correction of the step model's length (the corrected length is `s (1 + k)`).
    fn step_scale(&self) -> f64;
    /// One step of `length_m` (model length) after a walking-heading change of `dheading_rad`, ending at
    /// `t_s`. False when the step was refused (not finite, or before the state's time); the state is then
    /// unchanged.
    fn predict_step(&mut self, t_s: f64, length_m: f64, dheading_rad: f64) -> bool;
    /// A position fix judged by the level-2 `rule`: what happened, and the fix as it was applied (or offered,
    /// when refused).
    fn offer_fix(&mut self, rule: &Level2, fix: &PositionFix) -> (FixOutcome, PositionFix);
    /// Starts again at `init` (the re-fit after a divergence).
    fn restart(&mut self, init: &FilterInit) -> Result<()>;
    /// Makes the position less certain by `variance_m2` per axis: time passed in which the walker may have
    /// moved unseen (the inertial sensors were silent; `fusion::engine::health`).
    fn add_position_variance(&mut self, variance_m2: f64);

    /// Weighs the state by a whole WiFi scan (its nearest RPs). `None`: this estimator takes the locator's
    /// fix instead ([`Estimator::offer_fix`] under the plan's rule).
    fn observe_wifi_scan(&mut self, _scan: &WifiStartInput<'_>) -> Option<FixOutcome> {
        None
    }

    /// Weighs the state by a magnetic match's candidates, each spread in space by `position_sigma_m`.
    /// `None`: this estimator takes the match's position as a fix instead.
    fn observe_magnetic_match(&mut self, _m: &MagMatch, _position_sigma_m: f64) -> Option<FixOutcome> {
        None
    }

    /// The circle (centre, radius) magnetic matching should search for this estimator, given the radius
    /// limits; `None`: the plan's search area.
    fn magnetic_search(&self, _min_m: f64, _max_m: f64) -> Option<([f64; 2], f64)> {
        None
    }

    /// Whether a magnetic match now would be of use (false spares the matching).
    fn wants_magnetic_match(&self) -> bool {
        true
    }

    /// The floor tracker moved the walker to `floor` (stairs and lifts are vertical: the horizontal state
    /// stays). A single-hypothesis filter holds no floor of its own.
    fn move_to_floor(&mut self, _floor: i32) {}

    /// What a particle filter did (resamplings, injections), for the diagnostics.
    fn particle_stats(&self) -> Option<ParticleStats> {
        None
    }

    /// The offline smoother's track (one point per kept state, in time order), when the estimator keeps
    /// its past (`particle.enable_smoothing`).
    fn smoothed_track(&self) -> Option<Vec<SmoothedPoint>> {
        None
    }

    /// The state as an output epoch on `floor`, made by `kind`.
    fn epoch(&self, floor: i32, kind: EpochKind) -> Epoch {
        let [x_m, y_m] = self.position_m();
        let (heading_rad, cov_xy_m2) = (self.heading_rad(), self.cov_xy_m2());
        Epoch { t_s: self.t_s(), x_m, y_m, floor, heading_rad, cov_xy_m2, kind }
    }
}

/// The position-tracking KF of 4-10, 4-11 (`filter::PositionFilter`) as an estimator.
pub struct KalmanEstimator {
    filter: PositionFilter,
    cfg: FilterConfig,
}

impl KalmanEstimator {
    /// The filter at `init`. Errors: a pose that is not finite, sigmas that are not positive.
    pub fn new(init: &FilterInit, cfg: &FilterConfig) -> Result<KalmanEstimator> {
        Ok(KalmanEstimator { filter: PositionFilter::new(init, cfg)?, cfg: cfg.clone() })
    }
}

impl Estimator for KalmanEstimator {
    fn t_s(&self) -> f64 {
        self.filter.t_s()
    }

    fn position_m(&self) -> [f64; 2] {
        self.filter.position_m()
    }

    fn heading_rad(&self) -> f64 {
        self.filter.heading_rad()
    }

    fn cov_xy_m2(&self) -> [[f64; 2]; 2] {
        self.filter.cov_xy_m2()
    }

    fn step_scale(&self) -> f64 {
        self.filter.step_scale()
    }

    fn predict_step(&mut self, t_s: f64, length_m: f64, dheading_rad: f64) -> bool {
        self.filter.predict_step(t_s, length_m, dheading_rad).is_ok()
    }

    fn offer_fix(&mut self, rule: &Level2, fix: &PositionFix) -> (FixOutcome, PositionFix) {
        rule.offer(&mut self.filter, fix)
    }

    fn restart(&mut self, init: &FilterInit) -> Result<()> {
        self.filter = PositionFilter::new(init, &self.cfg)?;
        Ok(())
    }

    fn add_position_variance(&mut self, variance_m2: f64) {
        self.filter.add_position_variance(variance_m2);
    }
}
