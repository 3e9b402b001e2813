//! Streaming PDR for the real-time engine: push accelerometer samples and attitude epochs in time order,
//! get a [`Step`] (length, walking heading, heading change) whenever one is confirmed. The batch strategy
//! `dr` replays recordings through this same code.

use std::collections::VecDeque;

use super::heading::WalkingHeading;
use super::length::StepModel;
use super::steps::{StepDetector, StepEvent, StepStats};
use super::{HeadingSource, PdrConfig, Step};
use crate::attitude::AttitudeState;

/// Step detection, step length and walking heading, one sensor event at a time.
#[derive(Clone, Debug)]
pub struct PdrStream {
    cfg: PdrConfig,
    model: StepModel,
    detector: StepDetector,
    heading: WalkingHeading,
    offset_rad: f64,
    recent: VecDeque<StepEvent>,
    prev_raw_rad: Option<f64>,
    // Steps confirmed before the first heading epoch (attitude still aligning) wait here.
    waiting: VecDeque<StepEvent>,
}

impl PdrStream {
    /// A stream with the `[pdr]` settings and a step model (the config is assumed validated).
    pub fn new(cfg: &PdrConfig, model: StepModel) -> Self {
        // Keep enough attitude history for the longest heading window plus the detector's delay, which
        // includes holding the first steps of a bout until it has `min_bout_steps`.
        let keep_s = (cfg.heading_window_steps as f64 + cfg.min_bout_steps as f64 + 1.0) * cfg.max_step_period_s + 1.0;
        PdrStream {
            cfg: cfg.clone(),
            model,
            detector: StepDetector::new(cfg),
            heading: WalkingHeading::new(keep_s),
            offset_rad: 0.0,
            recent: VecDeque::with_capacity(cfg.heading_window_steps + 1),
            prev_raw_rad: None,
            waiting: VecDeque::new(),
        }
    }

    /// Sets the constant offset added to the attitude heading to get the walking heading (from a known
    /// start pose, or from a position filter that learned it).
    pub fn set_heading_offset(&mut self, offset_rad: f64) {
        if offset_rad.is_finite() {
            self.offset_rad = offset_rad;
        }
    }

    /// The offset in use, radians.
    pub fn heading_offset_rad(&self) -> f64 {
        self.offset_rad
    }

    /// The step model in use.
    pub fn model(&self) -> &StepModel {
        &self.model
    }

    /// Pushes an attitude epoch (`q_nav_device`, w first): the heading then follows the filter's attitude,
    /// its heading corrections included (`pdr.heading_source_mode = attitude` behaviour, whatever the config
    /// says). [`PdrStream::push_attitude_state`] follows the config.
    pub fn push_attitude(&mut self, t_s: f64, q_nav_device: [f64; 4]) {
        self.heading.push(t_s, q_nav_device);
    }

    /// Pushes the attitude filter's state after a gyro sample (or any decimation of them): the walking
    /// heading comes from `gyro_heading_rad` or from `q_nav_device` as `pdr.heading_source_mode` says.
    /// States before the alignment are ignored.
    pub fn push_attitude_state(&mut self, state: &AttitudeState) {
        if !state.aligned {
            return;
        }
        match self.cfg.heading_source_mode {
            HeadingSource::Gyro => self.heading.push_heading(state.t_s, state.gyro_heading_rad),
            HeadingSource::Attitude => self.heading.push(state.t_s, state.q_nav_device),
        }
    }

    /// Pushes an already integrated heading epoch (see [`super::HeadingTrack`]).
    pub fn push_heading(&mut self, t_s: f64, psi_rad: f64) {
        self.heading.push_heading(t_s, psi_rad);
    }

    /// Pushes an accelerometer sample; returns a step when one is confirmed. A step confirmed before the
    /// first heading epoch waits until one arrives (it then takes the first heading, as a batch track held at
    /// its start would); waiting steps come out one per call, so at most one step is returned per sample.
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) -> Option<Step> {
        if let Some(ev) = self.detector.push(t_s, accel_mps2) {
            self.waiting.push_back(ev);
        }
        if self.heading.is_empty() {
            return None;
        }
        let ev = self.waiting.pop_front()?;
        Some(self.make_step(ev))
    }

    /// Ends the stream: every step still waiting (for confirmation or for a heading), in time order.
    pub fn finish(&mut self) -> Vec<Step> {
        let rest = self.detector.finish();
        self.waiting.extend(rest);
        let waiting: Vec<StepEvent> = self.waiting.drain(..).collect();
        waiting.into_iter().map(|ev| self.make_step(ev)).collect()
    }

    /// Step-detector counters so far.
    pub fn stats(&self) -> StepStats {
        self.detector.stats()
    }

    /// Current walking heading (attitude heading plus offset), radians, unwrapped.
    pub fn current_heading_rad(&self) -> f64 {
        self.heading.current_rad() + self.offset_rad
    }

    fn make_step(&mut self, ev: StepEvent) -> Step {
        if ev.first_of_bout {
            self.recent.clear();
        }
        self.recent.push_back(ev);
        while self.recent.len() > self.cfg.heading_window_steps {
            self.recent.pop_front();
        }
        // The window: this step's period and those of the steps before it in the same bout.
        let from = self.recent.front().map(|e| e.t_s - e.period_s).unwrap_or(ev.t_s - ev.period_s);
        let raw = self.heading.mean_over(from, ev.t_s).unwrap_or_else(|| self.heading.current_rad());
        let dheading_rad = self.prev_raw_rad.map(|p| raw - p).unwrap_or(0.0);
        self.prev_raw_rad = Some(raw);
        Step {
            event: ev,
            length_m: self.model.length_turning_m(&ev, dheading_rad, &self.cfg),
            heading_rad: raw + self.offset_rad,
            dheading_rad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pdr::steps::tests::{regular_steps, synth_accel, Carry};
    use crate::Config;

    #[test]
    fn steps_before_the_first_heading_wait_for_it() {
        let cfg = Config::default().pdr;
        let truth = regular_steps(1.0, 0.55, 20);
        let acc = synth_accel(&truth, 14.0, 50.0, Carry::InFront, 5);
        let mut s = PdrStream::new(&cfg, StepModel::default_weinberg(&cfg));
        let mut steps = Vec::new();
        for (t, a) in acc.t_s.iter().zip(&acc.xyz) {
            // The attitude delivers its first epoch only at 5 s (a long alignment).
            if *t >= 5.0 {
                s.push_heading(*t, 1.2);
            }
            steps.extend(s.push_accel(*t, *a));
        }
        steps.extend(s.finish());
        assert_eq!(steps.len(), 20);
        assert!(steps.windows(2).all(|w| w[1].event.t_s > w[0].event.t_s));
        assert!(steps.iter().all(|x| (x.heading_rad - 1.2).abs() < 1e-12 && x.dheading_rad.abs() < 1e-12));
    }

    #[test]
    fn steps_held_for_a_long_bout_confirmation_keep_their_own_heading() {
        // min_bout_steps = 10 at a slow 0.9 s cadence: the first step waits about 8 s for the tenth; its
        // heading is still the one at its own time, not the heading at its release.
        let cfg = PdrConfig { min_bout_steps: 10, ..Config::default().pdr };
        let truth = regular_steps(1.0, 0.9, 30);
        let acc = synth_accel(&truth, 30.0, 50.0, Carry::InFront, 37);
        let mut s = PdrStream::new(&cfg, StepModel::default_weinberg(&cfg));
        let mut steps = Vec::new();
        for (t, a) in acc.t_s.iter().zip(&acc.xyz) {
            s.push_heading(*t, 0.2 * t);
            steps.extend(s.push_accel(*t, *a));
        }
        steps.extend(s.finish());
        assert_eq!(steps.len(), 30);
        for st in &steps {
            let mid = st.event.t_s - 0.5 * st.event.period_s;
            assert!((st.heading_rad - 0.2 * mid).abs() < 0.02, "{:?}", st);
        }
    }

    #[test]
    fn attitude_states_feed_the_configured_heading() {
        use crate::attitude::AttitudeState;
        use crate::pdr::HeadingSource;
        let state = |t: f64, aligned: bool| AttitudeState {
            t_s: t,
            aligned,
            // The attitude faces 1.0 rad; the gyro alone says 0.5 rad.
            q_nav_device: [(-0.5f64).cos(), 0.0, 0.0, (-0.5f64).sin()],
            heading_rad: 1.0,
            gyro_bias_rps: [0.0; 3],
            gyro_bias_std_rps: [0.0; 3],
            flags: 0,
            gyro_heading_rad: 0.5,
        };
        let mut cfg = Config::default().pdr;
        let mut s = PdrStream::new(&cfg, StepModel::default_weinberg(&cfg));
        s.push_attitude_state(&state(0.0, false));
        assert_eq!(s.current_heading_rad(), 0.0, "a state before the alignment is ignored");
        s.push_attitude_state(&state(0.1, true));
        assert_eq!(s.current_heading_rad(), 0.5);
        cfg.heading_source_mode = HeadingSource::Attitude;
        let mut s = PdrStream::new(&cfg, StepModel::default_weinberg(&cfg));
        s.push_attitude_state(&state(0.1, true));
        assert!((s.current_heading_rad() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn streaming_steps_carry_length_and_heading() {
        let cfg = Config::default().pdr;
        let truth = regular_steps(2.0, 0.55, 30);
        let acc = synth_accel(&truth, 22.0, 50.0, Carry::InFront, 31);
        let mut s = PdrStream::new(&cfg, StepModel::default_weinberg(&cfg));
        s.set_heading_offset(0.25);
        let mut steps = Vec::new();
        for (t, a) in acc.t_s.iter().zip(&acc.xyz) {
            // A heading that turns steadily at 0.1 rad/s, pushed at 25 Hz.
            if ((t * 50.0).round() as i64) % 2 == 0 {
                s.push_heading(*t, 0.1 * t);
            }
            steps.extend(s.push_accel(*t, *a));
        }
        steps.extend(s.finish());
        assert_eq!(steps.len(), 30);
        for w in steps.windows(2) {
            // Mid-step heading: 0.1 rad/s times the mid-step time, plus the offset.
            let mid = w[1].event.t_s - 0.5 * w[1].event.period_s;
            assert!((w[1].heading_rad - (0.1 * mid + 0.25)).abs() < 0.01, "{:?}", w[1]);
            assert!((w[1].dheading_rad - 0.1 * (w[1].event.t_s - w[0].event.t_s)).abs() < 0.01);
            assert!(w[1].length_m >= cfg.min_step_length_m && w[1].length_m <= cfg.max_step_length_m);
        }
        assert_eq!(steps[0].dheading_rad, 0.0);
    }
}
