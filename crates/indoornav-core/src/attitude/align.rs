//! Initial alignment (3-13, 3-14): the accelerometer and magnetometer averaged over a window and their cross
//! product give the first attitude.
//!
//! The phone need not be still: every sample is rotated into the device frame at the window's start by the
//! gyro-integrated relative rotation before averaging, so hand motion averages out instead of smearing the
//! vectors (the unknown gyro bias turns that frame by at most bias x window, a fraction of a degree for a
//! one-second window). The result is rotated forward to the window's end.

use nalgebra::Vector3;

use crate::frames::{self, quat_exp, Quat};

/// Result of a finished alignment.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Aligned {
    /// `q_nav_device` at the end of the window.
    pub q: Quat,
    /// Mean specific-force magnitude over the window, m/s^2 (the local gravity the mechanization uses).
    pub g_mps2: f64,
    /// Whether the magnetometer defined the heading.
    pub used_mag: bool,
}

/// Accumulates the alignment window.
#[derive(Clone, Debug)]
pub(crate) struct Alignment {
    window_s: f64,
    t0_s: Option<f64>,
    /// Rotation from the device frame at the window start to the current device frame.
    q_rel: Quat,
    f_sum: Vector3<f64>,
    f_norm_sum: f64,
    n_f: u32,
    m_sum: Vector3<f64>,
    n_m: u32,
}

/// Fewest accelerometer samples an alignment accepts.
const MIN_ACCEL: u32 = 5;

impl Alignment {
    pub fn new(window_s: f64) -> Self {
        Alignment {
            window_s,
            t0_s: None,
            q_rel: Quat::identity(),
            f_sum: Vector3::zeros(),
            f_norm_sum: 0.0,
            n_f: 0,
            m_sum: Vector3::zeros(),
            n_m: 0,
        }
    }

    /// Discards what was accumulated (a gap or saturation inside the window) and starts again at `t_s`.
    pub fn restart(&mut self, t_s: f64) {
        *self = Alignment::new(self.window_s);
        self.t0_s = Some(t_s);
    }

    pub fn gyro(&mut self, t_s: f64, w_rps: &Vector3<f64>, dt_s: f64) {
        if self.t0_s.is_none() {
            self.t0_s = Some(t_s);
        }
        if dt_s > 0.0 {
            self.q_rel *= quat_exp(&(w_rps * dt_s));
            self.q_rel.renormalize_fast();
        }
    }

    pub fn accel(&mut self, f: &Vector3<f64>) {
        if self.t0_s.is_none() {
            return;
        }
        self.f_sum += self.q_rel.transform_vector(f);
        self.f_norm_sum += f.norm();
        self.n_f += 1;
    }

    pub fn mag(&mut self, m: &Vector3<f64>) {
        if self.t0_s.is_none() {
            return;
        }
        self.m_sum += self.q_rel.transform_vector(m);
        self.n_m += 1;
    }

    /// The alignment, once the window is complete at gyro time `t_s`.
    pub fn finished(&self, t_s: f64) -> Option<Aligned> {
        let t0 = self.t0_s?;
        if t_s - t0 < self.window_s || self.n_f < MIN_ACCEL {
            return None;
        }
        let f0 = self.f_sum / self.n_f as f64;
        let g_mps2 = self.f_norm_sum / self.n_f as f64;
        let by_mag = if self.n_m > 0 { frames::triad(&f0, &(self.m_sum / self.n_m as f64)) } else { None };
        let (q0, used_mag) = match by_mag {
            Some(q) => (q, true),
            None => (frames::from_gravity(&f0, 0.0)?, false),
        };
        // q_nav_device(now) = q_nav_device(t0) * q_device(t0)_device(now).
        Some(Aligned { q: q0 * self.q_rel, g_mps2, used_mag })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn alignment_of_a_rotating_phone_matches_its_final_attitude() {
        // Start attitude; rotate at a constant rate about a tilted axis for one second.
        let q_start = UnitQuaternion::from_euler_angles(0.3, -0.6, 1.9);
        let w = Vector3::new(0.4, -0.2, 0.9);
        let f_n = Vector3::new(0.0, 0.0, 9.81);
        // No east component: TRIAD's north is the field's horizontal direction.
        let m_n = Vector3::new(0.0, 20.0, -40.0);
        let mut al = Alignment::new(1.0);
        let dt = 0.01;
        let mut q = q_start;
        for i in 0..=110 {
            let t = i as f64 * dt;
            al.gyro(t, &w, if i == 0 { 0.0 } else { dt });
            if i > 0 {
                q *= UnitQuaternion::from_scaled_axis(w * dt);
            }
            al.accel(&q.inverse_transform_vector(&f_n));
            al.mag(&q.inverse_transform_vector(&m_n));
            if let Some(done) = al.finished(t) {
                assert!(done.used_mag);
                assert!(done.q.angle_to(&q) < 1e-6, "{}", done.q.angle_to(&q));
                assert!((done.g_mps2 - 9.81).abs() < 1e-9);
                return;
            }
        }
        panic!("alignment never finished");
    }

    #[test]
    fn without_magnetometer_the_heading_starts_at_zero() {
        let mut al = Alignment::new(0.5);
        for i in 0..=60 {
            al.gyro(i as f64 * 0.01, &Vector3::zeros(), 0.01);
            al.accel(&Vector3::new(0.0, 6.9, 6.9));
        }
        let done = al.finished(0.6).unwrap();
        assert!(!done.used_mag);
        assert!(frames::heading_rad(&done.q).abs() < 1e-9);
    }
}
