//! The sensor front end shared by the engine and the start-pose pass: the attitude filter (chapter 3)
//! driving the streaming PDR (steps, lengths, walking heading), and the magnetometer checked and turned
//! into features (4-2..4-4) with the current attitude, and read as a compass (`magnetic::heading`): where
//! the field points in the attitude track's frame over the last seconds.

use std::collections::VecDeque;

use crate::attitude::{AttitudeFilter, GyroBiasPrior};
use crate::config::Config;
use crate::error::Result;
use crate::magnetic::heading::device_heading_from_field_rad;
use crate::magnetic::{features_from_attitude, MagFeatures};
use crate::pdr::{PdrStream, Step, StepModel};

/// What one magnetometer sample was.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MagSample {
    /// A plausible reading, with its features when the attitude is aligned.
    Good(Option<MagFeatures>),
    /// |B| above `magnetic.max_field_ut`: saturated, or a magnet next to the phone. Kept out of the
    /// attitude filter; its features still go to the profile so matching reports the fault.
    Saturated(Option<MagFeatures>),
    /// |B| below `magnetic.min_field_ut` (a dead sensor reporting zeros), or not finite.
    Missing,
}

pub struct Frontend {
    att: AttitudeFilter,
    pdr: PdrStream,
    period_s: f64,
    next_out_s: f64,
    max_field_ut: f64,
    min_field_ut: f64,
    /// Magnetometer samples above `magnetic.max_field_ut`.
    pub mag_saturated: u64,
    /// Magnetometer samples below `magnetic.min_field_ut` or not finite.
    pub mag_missing: u64,
    aligned_at_s: Option<f64>,
    /// (time, sin, cos of raw heading minus the compass heading, total field) of the recent readings.
    compass: VecDeque<(f64, f64, f64, f64)>,
}

/// How long the compass window keeps readings, seconds: long enough to average the sway of a walking hand,
/// short enough to follow a turn.
const COMPASS_WINDOW_S: f64 = 2.0;

/// Where the field points in the attitude track's frame, over the recent readings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompassReading {
    /// Circular mean of raw heading minus compass heading, radians (`magnetic::heading::HeadingCalibration::offset_rad` takes it).
    pub d_rad: f64,
    /// Mean resultant length of those angles in [0, 1]: near 1 when they agree.
    pub agreement_ratio: f64,
    /// Mean total field over them, uT.
    pub field_ut: f64,
    /// Readings averaged.
    pub count: usize,
}

impl Frontend {
    /// `prior`: where the gyro samples come from (`None`: as `attitude.gyro_bias_prior_mode` says for a
    /// stream of unknown origin, see `AttitudeFilter::new`).
    pub fn new(cfg: &Config, model: StepModel, prior: Option<GyroBiasPrior>) -> Result<Frontend> {
        model.validate()?;
        let att = match prior {
            Some(p) => AttitudeFilter::with_bias_prior(&cfg.attitude, p)?,
            None => AttitudeFilter::new(&cfg.attitude)?,
        };
        Ok(Frontend {
            att,
            pdr: PdrStream::new(&cfg.pdr, model),
            period_s: 1.0 / cfg.attitude.output_rate_hz,
            next_out_s: f64::NEG_INFINITY,
            max_field_ut: cfg.magnetic.max_field_ut,
            min_field_ut: cfg.magnetic.min_field_ut,
            mag_saturated: 0,
            mag_missing: 0,
            aligned_at_s: None,
            compass: VecDeque::new(),
        })
    }

    /// The attitude filter (its diagnostics and state).
    pub fn attitude(&self) -> &AttitudeFilter {
        &self.att
    }

    /// Sets the walking-heading offset (walking heading = attitude track + offset).
    pub fn set_heading_offset(&mut self, offset_rad: f64) {
        self.pdr.set_heading_offset(offset_rad);
    }

    /// The walking-heading offset now (walking heading = attitude track + offset), radians.
    pub fn heading_offset_rad(&self) -> f64 {
        self.pdr.heading_offset_rad()
    }

    /// What the step detector saw so far.
    pub fn step_stats(&self) -> crate::pdr::StepStats {
        self.pdr.stats()
    }

    /// When the attitude alignment finished.
    pub fn aligned_at_s(&self) -> Option<f64> {
        self.aligned_at_s
    }

    /// The attitude track's heading now, without the offset (radians, unwrapped).
    pub fn raw_heading_rad(&self) -> f64 {
        self.pdr.current_heading_rad() - self.pdr.heading_offset_rad()
    }

    /// One gyro sample. The attitude goes to PDR at `attitude.output_rate_hz`, decimated the way the
    /// attitude replay decimates its output, so `dr` here and `pdr::dead_reckon` see the same heading track.
    pub fn gyro(&mut self, t_s: f64, w_rps: [f64; 3]) {
        self.att.push_gyro(t_s, w_rps);
        if self.att.is_aligned() && t_s.is_finite() && t_s >= self.next_out_s {
            if self.aligned_at_s.is_none() {
                self.aligned_at_s = Some(t_s);
            }
            let s = self.att.state();
            // The walking heading follows `pdr.heading_source_mode` (the gyro heading or the attitude).
            self.pdr.push_attitude_state(&s);
            self.next_out_s =
                if self.next_out_s.is_finite() { self.next_out_s + self.period_s } else { t_s + self.period_s };
            if self.next_out_s <= t_s {
                self.next_out_s = t_s + self.period_s;
            }
        }
    }

    /// One accelerometer sample; a step when one is confirmed.
    pub fn accel(&mut self, t_s: f64, f_mps2: [f64; 3]) -> Option<Step> {
        self.att.push_accel(t_s, f_mps2);
        self.pdr.push_accel(t_s, f_mps2)
    }

    /// One magnetometer sample.
    pub fn mag(&mut self, t_s: f64, m_ut: [f64; 3]) -> MagSample {
        let b = (m_ut[0] * m_ut[0] + m_ut[1] * m_ut[1] + m_ut[2] * m_ut[2]).sqrt();
        if !(t_s.is_finite() && b.is_finite()) || b < self.min_field_ut {
            self.mag_missing += 1;
            return MagSample::Missing;
        }
        if b > self.max_field_ut {
            self.mag_saturated += 1;
            return MagSample::Saturated(self.features(m_ut));
        }
        self.att.push_mag(t_s, m_ut);
        self.compass_reading(t_s, m_ut, b);
        MagSample::Good(self.features(m_ut))
    }

    fn compass_reading(&mut self, t_s: f64, m_ut: [f64; 3], b_ut: f64) {
        if !self.att.is_aligned() || self.aligned_at_s.is_none() {
            return;
        }
        let Some(dev) = device_heading_from_field_rad(self.att.state().q_nav_device, m_ut) else { return };
        let d = self.raw_heading_rad() - dev;
        self.compass.push_back((t_s, d.sin(), d.cos(), b_ut));
        while self.compass.front().is_some_and(|c| t_s - c.0 > COMPASS_WINDOW_S) {
            self.compass.pop_front();
        }
    }

    /// The compass over the readings of the last two seconds before `now_s`, when there are any.
    pub fn compass(&self, now_s: f64) -> Option<CompassReading> {
        let (mut s, mut c, mut b, mut n) = (0.0, 0.0, 0.0, 0usize);
        for r in self.compass.iter().filter(|r| now_s - r.0 <= COMPASS_WINDOW_S) {
            s += r.1;
            c += r.2;
            b += r.3;
            n += 1;
        }
        (n > 0).then(|| CompassReading {
            d_rad: s.atan2(c),
            agreement_ratio: s.hypot(c) / n as f64,
            field_ut: b / n as f64,
            count: n,
        })
    }

    fn features(&self, m_ut: [f64; 3]) -> Option<MagFeatures> {
        if self.att.is_aligned() {
            features_from_attitude(m_ut, self.att.state().q_nav_device).ok()
        } else {
            None
        }
    }

    /// Steps still waiting at the end of the stream.
    pub fn finish(&mut self) -> Vec<Step> {
        self.pdr.finish()
    }
}
