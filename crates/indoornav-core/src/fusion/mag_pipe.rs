//! The engine's magnetic pipeline (4.2, 4.3.3): magnetometer features into the streaming profile buffer,
//! a measured profile every `fusion.mm_every_steps` steps once the profile is full, the match, and the
//! engine-level checks of a match before it meets level 2 (candidate spread, consistency along the walk).

use crate::error::Result;
use crate::magnetic::{
    ConsistencyCheck, MagFeatures, MagIndex, MagMatch, MagMatcher, MagneticConfig, MeasuredProfile, ProfileBuffer,
    SearchArea,
};
use crate::qc::Reason;

/// See the module documentation.
pub(crate) struct MagPipe {
    matcher: MagMatcher,
    buffer: ProfileBuffer,
    profile: MeasuredProfile,
    /// Dead-reckoned distance walked, metres.
    distance_m: f64,
    /// Dead reckoning alone (sum of the step vectors, walking heading), for the consistency check.
    dr_xy_m: [f64; 2],
    /// Temporal consistency of the matches along the walk (`magnetic.consistency_*`).
    consistency: ConsistencyCheck,
    steps_since: usize,
    every_steps: usize,
}

impl MagPipe {
    /// A pipeline matching every `every_steps` steps. Errors: a `[magnetic]` section out of range.
    pub fn new(cfg: &MagneticConfig, every_steps: usize) -> Result<MagPipe> {
        Ok(MagPipe {
            matcher: MagMatcher::new(cfg)?,
            buffer: ProfileBuffer::new(cfg)?,
            profile: MeasuredProfile::default(),
            distance_m: 0.0,
            dr_xy_m: [0.0, 0.0],
            consistency: ConsistencyCheck::new(cfg),
            steps_since: 0,
            every_steps,
        })
    }

    /// The features of one magnetometer sample. A sample the buffer refuses (time going back) leaves a
    /// gap, which the profile's own checks report (`magnetometer_gap`).
    pub fn features(&mut self, t_s: f64, f: MagFeatures) {
        let _ = self.buffer.push_timed(t_s, f);
    }

    /// One step of `length_m` along the walking heading `heading_rad`. True when a profile is ready to be
    /// matched ([`MagPipe::match_in`]).
    pub fn step(&mut self, t_s: f64, length_m: f64, heading_rad: f64) -> bool {
        let length_m = length_m.max(0.0);
        self.distance_m += length_m;
        self.dr_xy_m[0] += length_m * heading_rad.sin();
        self.dr_xy_m[1] += length_m * heading_rad.cos();
        // With the step's walking heading the matcher can check the profile's shape (its turns) against the
        // candidate's. A refused step boundary shows up as a profile fault.
        let _ = self.buffer.step_timed_heading(t_s, self.distance_m, heading_rad);
        self.steps_since += 1;
        if self.steps_since < self.every_steps {
            return false;
        }
        self.buffer.profile(&mut self.profile);
        if self.profile.fault == Some(Reason::NotEnoughSteps) {
            return false;
        }
        self.steps_since = 0;
        true
    }

    /// Matches the current profile against `map` inside `area`.
    pub fn match_in(&mut self, map: &MagIndex, area: &SearchArea) -> Result<MagMatch> {
        self.matcher.match_profile(map, &self.profile, area)
    }

    /// The engine's checks of a match at `xy_m` before level 2: the spread of its candidates
    /// (`fusion.mm_max_spread_m`, 0: off), then its consistency with the earlier matches along the walk.
    /// `Some(reason)` refuses it.
    pub fn screen(&mut self, m: &MagMatch, xy_m: [f64; 2], max_spread_m: f64) -> Option<Reason> {
        if max_spread_m > 0.0 && m.spread_m > max_spread_m {
            return Some(Reason::MmCandidatesSpread);
        }
        self.consistency.check(self.distance_m, self.dr_xy_m, xy_m).verdict.refusal()
    }
}
