//! Walking heading from an attitude track.
//!
//! A person turns about the vertical, so what PDR needs is how the phone turned about the vertical axis,
//! whatever its tilt. The attitude module gives it two ways. `gyro_heading_rad` (the default,
//! `pdr.heading_source_mode = gyro`) is the heading of the device's forward direction as the bias-corrected
//! gyro alone turned it: the filter's tilt and gyro bias, none of its heading corrections, so a disturbed
//! magnetometer update cannot turn the walk, and no drift from hand sway (it is the heading of a direction,
//! not an integrated rate). `q_nav_device` (`attitude`) has the incremental rotations `q_b * conj(q_a)`
//! integrated about the up axis here, every correction of the filter included. Neither has a singularity (a
//! phone upright in a pocket has no meaningful "yaw" of its y axis, but it still turns with the walker).
//!
//! The walking heading of a step is the track's mean over the step's time window plus a constant offset
//! between the phone's reference direction and the walking direction (`dr` estimates it from the first
//! truth segment). Heading is clockwise from north; a counter-clockwise rotation about up lowers it.

use std::collections::VecDeque;

use super::HeadingSource;
use crate::attitude::AttitudeTrack;

/// Rotation about the navigation up axis from attitude `a` to attitude `b` (both `q_nav_device`, w first),
/// as a heading change (clockwise positive), radians.
pub fn heading_change_rad(q_a: [f64; 4], q_b: [f64; 4]) -> f64 {
    // q_rel = q_b * conj(q_a): the rotation in the navigation frame that takes attitude a to attitude b.
    let [aw, ax, ay, az] = q_a;
    let [bw, bx, by, bz] = q_b;
    let (cw, cx, cy, cz) = (aw, -ax, -ay, -az);
    let w = bw * cw - bx * cx - by * cy - bz * cz;
    let x = bw * cx + bx * cw + by * cz - bz * cy;
    let y = bw * cy - bx * cz + by * cw + bz * cx;
    let z = bw * cz + bx * cy - by * cx + bz * cw;
    // Shortest rotation (q and -q are the same attitude).
    let (w, _x, _y, z) = if w < 0.0 { (-w, -x, -y, -z) } else { (w, x, y, z) };
    let s = (x * x + y * y + z * z).sqrt();
    if s < 1e-15 {
        return 0.0;
    }
    let angle = 2.0 * s.atan2(w);
    -angle * z / s
}

/// Heading of the phone's y axis (top of the phone) projected on the horizontal plane, clockwise from
/// north, radians; when the y axis is near vertical (phone upright), the direction the back of the phone
/// faces (-z) is used. Only used to give the integrated track a sensible absolute starting value.
pub fn device_heading_rad(q: [f64; 4]) -> f64 {
    let rot = |v: [f64; 3]| -> [f64; 3] {
        let [w, x, y, z] = q;
        // v' = q v q*, expanded.
        let (vx, vy, vz) = (v[0], v[1], v[2]);
        let tx = 2.0 * (y * vz - z * vy);
        let ty = 2.0 * (z * vx - x * vz);
        let tz = 2.0 * (x * vy - y * vx);
        [vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx)]
    };
    let y_nav = rot([0.0, 1.0, 0.0]);
    if y_nav[0].hypot(y_nav[1]) > 0.3 {
        return y_nav[0].atan2(y_nav[1]);
    }
    let back = rot([0.0, 0.0, -1.0]);
    back[0].atan2(back[1])
}

/// An unwrapped heading track: the integrated rotation about the vertical, per attitude epoch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeadingTrack {
    /// Epoch times, seconds, non-decreasing.
    pub t_s: Vec<f64>,
    /// Heading, radians, continuous (not wrapped) so differences are turns.
    pub psi_rad: Vec<f64>,
}

impl HeadingTrack {
    /// Integrates a quaternion series. The track starts at the first epoch's device heading. Non-finite
    /// quaternions are skipped.
    pub fn from_quaternions(t_s: &[f64], q_nav_device: &[[f64; 4]]) -> Self {
        let mut out = HeadingTrack { t_s: Vec::with_capacity(t_s.len()), psi_rad: Vec::with_capacity(t_s.len()) };
        let mut prev: Option<[f64; 4]> = None;
        let mut psi = 0.0;
        for (t, q) in t_s.iter().zip(q_nav_device) {
            let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
            if !t.is_finite() || !n.is_finite() || n < 1e-9 {
                continue;
            }
            let q = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
            psi = match prev {
                None => device_heading_rad(q),
                Some(p) => psi + heading_change_rad(p, q),
            };
            prev = Some(q);
            out.t_s.push(*t);
            out.psi_rad.push(psi);
        }
        out
    }

    /// The heading track of an attitude run: its `gyro_heading_rad` epochs (already unwrapped) or the
    /// rotation about the vertical integrated from its quaternions, as `source` says.
    pub fn from_attitude(track: &AttitudeTrack, source: HeadingSource) -> Self {
        let t: Vec<f64> = track.epochs.iter().map(|e| e.t_s).collect();
        match source {
            HeadingSource::Gyro => {
                let mut out = HeadingTrack { t_s: Vec::with_capacity(t.len()), psi_rad: Vec::with_capacity(t.len()) };
                for e in &track.epochs {
                    if e.t_s.is_finite() && e.gyro_heading_rad.is_finite() {
                        out.t_s.push(e.t_s);
                        out.psi_rad.push(e.gyro_heading_rad);
                    }
                }
                out
            }
            HeadingSource::Attitude => {
                let q: Vec<[f64; 4]> = track.epochs.iter().map(|e| e.q_nav_device).collect();
                HeadingTrack::from_quaternions(&t, &q)
            }
        }
    }

    /// Number of epochs.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True without epochs.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Heading at `t_s`, linearly interpolated (held at the ends); `None` for an empty track.
    pub fn at(&self, t_s: f64) -> Option<f64> {
        interp_at(self, t_s)
    }

    /// Mean heading over `[t0_s, t1_s]` (the time average of the interpolated track), `None` for an empty
    /// track. A degenerate window gives the value at `t1_s`.
    pub fn mean_over(&self, t0_s: f64, t1_s: f64) -> Option<f64> {
        mean_over(self, t0_s, t1_s)
    }
}

/// Time-ordered (t_s, psi_rad) samples, stored either way (batch vectors or the streaming ring).
trait Samples {
    fn count(&self) -> usize;
    fn sample(&self, i: usize) -> (f64, f64);
    /// First index whose time satisfies `!pred(t)` (times are sorted, `pred` true then false).
    fn partition(&self, pred: impl Fn(f64) -> bool) -> usize {
        let (mut lo, mut hi) = (0, self.count());
        while lo < hi {
            let mid = (lo + hi) / 2;
            if pred(self.sample(mid).0) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

impl Samples for HeadingTrack {
    fn count(&self) -> usize {
        self.t_s.len().min(self.psi_rad.len())
    }
    fn sample(&self, i: usize) -> (f64, f64) {
        (self.t_s[i], self.psi_rad[i])
    }
}

impl Samples for VecDeque<(f64, f64)> {
    fn count(&self) -> usize {
        self.len()
    }
    fn sample(&self, i: usize) -> (f64, f64) {
        self[i]
    }
}

fn interp_at(s: &impl Samples, t_s: f64) -> Option<f64> {
    let n = s.count();
    if n == 0 {
        return None;
    }
    let i = s.partition(|t| t <= t_s);
    if i == 0 {
        return Some(s.sample(0).1);
    }
    if i == n {
        return Some(s.sample(n - 1).1);
    }
    let ((t0, p0), (t1, p1)) = (s.sample(i - 1), s.sample(i));
    let u = if t1 > t0 { (t_s - t0) / (t1 - t0) } else { 1.0 };
    Some(p0 + u * (p1 - p0))
}

fn mean_over(s: &impl Samples, t0_s: f64, t1_s: f64) -> Option<f64> {
    if t1_s <= t0_s {
        return interp_at(s, t1_s);
    }
    let a = interp_at(s, t0_s)?;
    let b = interp_at(s, t1_s)?;
    // Trapezoids between the window ends and the epochs strictly inside it.
    let lo = s.partition(|t| t <= t0_s);
    let hi = s.partition(|t| t < t1_s);
    let (mut area, mut t_prev, mut p_prev) = (0.0, t0_s, a);
    for i in lo..hi {
        let (t, p) = s.sample(i);
        area += 0.5 * (p_prev + p) * (t - t_prev);
        t_prev = t;
        p_prev = p;
    }
    area += 0.5 * (p_prev + b) * (t1_s - t_prev);
    Some(area / (t1_s - t0_s))
}

/// Streaming form of the heading track for the real-time engine: push attitude epochs as they come, ask
/// for the mean heading over a step window once the step is known. It keeps only a few seconds of epochs.
#[derive(Clone, Debug)]
pub struct WalkingHeading {
    prev_q: Option<[f64; 4]>,
    psi_rad: f64,
    window: VecDeque<(f64, f64)>,
    keep_s: f64,
}

impl WalkingHeading {
    /// Keeps `keep_s` seconds of epochs (enough for the longest step window plus the detector's delay).
    pub fn new(keep_s: f64) -> Self {
        WalkingHeading { prev_q: None, psi_rad: 0.0, window: VecDeque::with_capacity(1024), keep_s }
    }

    /// Pushes one attitude epoch (time-ordered). Non-finite or out-of-order epochs are ignored.
    pub fn push(&mut self, t_s: f64, q_nav_device: [f64; 4]) {
        let q = q_nav_device;
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if !t_s.is_finite() || !n.is_finite() || n < 1e-9 || self.window.back().is_some_and(|(t, _)| t_s < *t) {
            return;
        }
        let q = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
        self.psi_rad = match self.prev_q {
            None => device_heading_rad(q),
            Some(p) => self.psi_rad + heading_change_rad(p, q),
        };
        self.prev_q = Some(q);
        self.window.push_back((t_s, self.psi_rad));
        while self.window.front().is_some_and(|(t, _)| *t < t_s - self.keep_s) {
            self.window.pop_front();
        }
    }

    /// True before the first epoch.
    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }

    /// Current integrated heading, radians (unwrapped).
    pub fn current_rad(&self) -> f64 {
        self.psi_rad
    }

    /// Pushes an already integrated heading (a [`HeadingTrack`] epoch) instead of an attitude.
    pub fn push_heading(&mut self, t_s: f64, psi_rad: f64) {
        if !t_s.is_finite() || !psi_rad.is_finite() || self.window.back().is_some_and(|(t, _)| t_s < *t) {
            return;
        }
        self.psi_rad = psi_rad;
        self.window.push_back((t_s, psi_rad));
        while self.window.front().is_some_and(|(t, _)| *t < t_s - self.keep_s) {
            self.window.pop_front();
        }
    }

    /// Mean heading over `[t0_s, t1_s]` from the kept epochs; `None` before the first epoch.
    pub fn mean_over(&self, t0_s: f64, t1_s: f64) -> Option<f64> {
        mean_over(&self.window, t0_s, t1_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Attitude with heading psi (clockwise from north) and pitch theta about the device x axis.
    pub fn q_from_heading_pitch(psi: f64, pitch: f64) -> [f64; 4] {
        // Yaw about up by -psi (clockwise heading), then pitch about device x.
        let (cy, sy) = ((-psi / 2.0).cos(), (-psi / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        // q = q_yaw(z) * q_pitch(x)
        [cy * cp, cy * sp, sy * sp, sy * cp]
    }

    #[test]
    fn device_heading_follows_the_convention() {
        for deg in [-170.0_f64, -90.0, 0.0, 45.0, 90.0, 179.0] {
            let psi = deg.to_radians();
            let h = device_heading_rad(q_from_heading_pitch(psi, 0.4));
            assert!(crate::units::wrap_pi(h - psi).abs() < 1e-9, "{deg}: {h}");
        }
    }

    #[test]
    fn integrated_heading_tracks_turns_and_ignores_tilt_wobble() {
        // Turn 540 deg clockwise in 30 s while the phone wobbles in pitch by +-25 deg at 2 Hz.
        let n = 3000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let psi_true: Vec<f64> = t.iter().map(|t| 0.3 + 3.0 * std::f64::consts::PI * t / 30.0).collect();
        let q: Vec<[f64; 4]> = t
            .iter()
            .zip(&psi_true)
            .map(|(t, p)| q_from_heading_pitch(*p, 0.6 + 0.45 * (std::f64::consts::TAU * 2.0 * t).sin()))
            .collect();
        let track = HeadingTrack::from_quaternions(&t, &q);
        for i in (0..n).step_by(97) {
            assert!((track.psi_rad[i] - psi_true[i]).abs() < 2e-3, "{i}: {} vs {}", track.psi_rad[i], psi_true[i]);
        }
        // Unwrapped: the total turn is visible.
        assert!((track.psi_rad[n - 1] - track.psi_rad[0] - 3.0 * std::f64::consts::PI).abs() < 5e-3);
        // Mean over a window is the average of a linear ramp.
        let m = track.mean_over(10.0, 12.0).unwrap();
        let expect = 0.3 + 3.0 * std::f64::consts::PI * 11.0 / 30.0;
        assert!((m - expect).abs() < 2e-3);
        // The streaming form agrees.
        let mut w = WalkingHeading::new(5.0);
        for (ti, qi) in t.iter().zip(&q).take(1300) {
            w.push(*ti, *qi);
        }
        assert!((w.mean_over(10.0, 12.0).unwrap() - m).abs() < 1e-9);
    }

    #[test]
    fn upright_phone_still_turns_with_the_walker() {
        // Phone upright (pitch 90 deg, like in a trouser pocket): the y axis is vertical.
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let q: Vec<[f64; 4]> =
            t.iter().map(|t| q_from_heading_pitch(-0.5 + 0.1 * t, std::f64::consts::FRAC_PI_2)).collect();
        let track = HeadingTrack::from_quaternions(&t, &q);
        assert!((track.psi_rad[199] - track.psi_rad[0] - 0.1 * t[199]).abs() < 1e-6);
        assert!(track.psi_rad.iter().all(|p| p.is_finite()));
    }

    #[test]
    fn the_track_follows_the_configured_source() {
        use crate::attitude::{AttitudeEpoch, AttitudeTrack};
        // The attitude turns by 0.1 rad/s about up while its gyro heading (no corrections) turns by 0.08.
        let epochs: Vec<AttitudeEpoch> = (0..50)
            .map(|i| {
                let t = i as f64 * 0.1;
                AttitudeEpoch {
                    t_s: t,
                    q_nav_device: q_from_heading_pitch(0.1 * t, 0.3),
                    heading_rad: 0.1 * t,
                    gyro_bias_rps: [0.0; 3],
                    gyro_bias_std_rps: [0.0; 3],
                    flags: 0,
                    gyro_heading_rad: if i == 7 { f64::NAN } else { 0.08 * t + 10.0 },
                }
            })
            .collect();
        let att = AttitudeTrack { epochs, ..Default::default() };
        let gyro = HeadingTrack::from_attitude(&att, HeadingSource::Gyro);
        assert_eq!(gyro.len(), 49, "the non-finite epoch is skipped");
        assert!((gyro.at(4.0).unwrap() - 10.32).abs() < 1e-12);
        let q = HeadingTrack::from_attitude(&att, HeadingSource::Attitude);
        assert_eq!(q.len(), 50);
        assert!((q.at(4.0).unwrap() - q.at(0.0).unwrap() - 0.4).abs() < 1e-9);
    }

    #[test]
    fn empty_and_bad_epochs() {
        let track = HeadingTrack::from_quaternions(&[0.0, 1.0], &[[f64::NAN, 0.0, 0.0, 0.0], [0.0; 4]]);
        assert!(track.is_empty());
        assert_eq!(track.mean_over(0.0, 1.0), None);
    }
}
