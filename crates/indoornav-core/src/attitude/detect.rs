//! Condition detectors of the updates: the accelerometer bands of (3-9), quasi-static magnetic-field (QSMF)
//! periods (3-10, 3-11, fig. 3-2) and quasi-static periods of the device (3-15).
//!
//! Both period detectors work on per-epoch summaries of the raw samples kept in a fixed ring buffer, so a
//! window statistic is exact (sums combine) and costs nothing per sample. Every statistic they use is
//! invariant to a constant gyro bias, so a biased and an unbiased run of the same data see the same periods.

use nalgebra::Vector3;

use super::config::{window_epochs, AttitudeConfig, MAX_WINDOW_EPOCHS};
use crate::units::deg_to_rad;

/// Sums of the raw samples of one update epoch (device frame).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct EpochSums {
    pub n_gyro: u32,
    pub gyro_sum: Vector3<f64>,
    pub gyro_sq: Vector3<f64>,
    pub n_accel: u32,
    pub accel_sum: Vector3<f64>,
    pub accel_sq: Vector3<f64>,
    pub n_mag: u32,
    pub mag_sum: Vector3<f64>,
    pub mag_norm_sum: f64,
    /// Sum of the field samples rotated into the navigation frame with the current attitude.
    pub mag_nav_sum: Vector3<f64>,
    /// A gap, saturation or dropped sample happened in this epoch: the window restarts.
    pub disturbed: bool,
}

impl EpochSums {
    pub fn clear(&mut self) {
        *self = EpochSums::default();
    }

    #[inline]
    pub fn add_gyro(&mut self, w: &Vector3<f64>) {
        self.n_gyro += 1;
        self.gyro_sum += w;
        self.gyro_sq += w.component_mul(w);
    }

    #[inline]
    pub fn add_accel(&mut self, f: &Vector3<f64>) {
        self.n_accel += 1;
        self.accel_sum += f;
        self.accel_sq += f.component_mul(f);
    }

    #[inline]
    pub fn add_mag(&mut self, m: &Vector3<f64>) {
        let n = m.norm();
        self.n_mag += 1;
        self.mag_sum += m;
        self.mag_norm_sum += n;
    }
}

/// A ring of the last `len` epoch summaries.
#[derive(Clone, Debug)]
pub(crate) struct Window {
    buf: [EpochSums; MAX_WINDOW_EPOCHS],
    len: usize,
    head: usize,
    count: usize,
}

impl Window {
    pub fn new(len: usize) -> Self {
        let mut e = EpochSums::default();
        e.clear();
        Window { buf: [e; MAX_WINDOW_EPOCHS], len: len.clamp(1, MAX_WINDOW_EPOCHS), head: 0, count: 0 }
    }

    pub fn clear(&mut self) {
        self.count = 0;
        self.head = 0;
    }

    pub fn push(&mut self, e: &EpochSums) {
        if e.disturbed {
            self.clear();
        }
        self.buf[self.head] = *e;
        self.head = (self.head + 1) % self.len;
        self.count = (self.count + 1).min(self.len);
    }

    pub fn full(&self) -> bool {
        self.count == self.len
    }

    /// The i-th epoch of the window, oldest first.
    fn get(&self, i: usize) -> &EpochSums {
        let start = (self.head + self.len - self.count) % self.len;
        &self.buf[(start + i) % self.len]
    }

    fn iter(&self) -> impl Iterator<Item = &EpochSums> {
        (0..self.count).map(move |i| self.get(i))
    }
}

/// Statistics of the device's motion over the quasi-static window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionStats {
    /// Root of the summed per-axis gyro variances, rad/s.
    pub gyro_std_rps: f64,
    /// Root of the summed per-axis accelerometer variances, m/s^2.
    pub accel_std_mps2: f64,
    /// Angle between the mean accelerometer direction of the window's first and second halves, rad.
    pub accel_turn_rad: f64,
    /// The same for the horizontal part of the field (perpendicular to gravity; 0 without magnetometer
    /// samples), rad.
    pub mag_turn_rad: f64,
    /// Distance of the newest epoch's mean gyro from the window's mean, rad/s: the window statistics lag
    /// behind the start of a motion, the newest epoch does not.
    pub gyro_step_rps: f64,
}

fn std_of(n: u32, sum: Vector3<f64>, sq: Vector3<f64>) -> f64 {
    if n < 2 {
        return f64::INFINITY;
    }
    let n = n as f64;
    let mean = sum / n;
    let var = (sq / n - mean.component_mul(&mean)).map(|v| v.max(0.0));
    (var.sum() * n / (n - 1.0)).sqrt()
}

fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let na = a.norm();
    let nb = b.norm();
    if na == 0.0 || nb == 0.0 {
        return 0.0;
    }
    // atan2 of |a x b| and a.b is accurate for small angles, unlike acos.
    a.cross(b).norm().atan2(a.dot(b))
}

/// Quasi-static detector of the device (3-15): low gyro and accelerometer spread *and* no steady turn of the
/// gravity and field directions over the window, with hysteresis. Works for a phone held in the hand: hand
/// tremor passes the spread thresholds while walking does not.
#[derive(Clone, Debug)]
pub(crate) struct QuasiStatic {
    window: Window,
    max_gyro_std_rps: f64,
    max_accel_std_mps2: f64,
    max_turn_rad: f64,
    exit_ratio: f64,
    active: bool,
    /// Directions of gravity and of the horizontal field (device frame) when the period began: a steady slow
    /// turn passes every windowed test but not this one.
    entry: Option<(Vector3<f64>, Vector3<f64>)>,
    pub last: MotionStats,
}

impl QuasiStatic {
    pub fn new(cfg: &AttitudeConfig) -> Self {
        QuasiStatic {
            window: Window::new(window_epochs(cfg.quasi_static_window_s, cfg.update_interval_s)),
            max_gyro_std_rps: deg_to_rad(cfg.quasi_static_max_gyro_std_dps),
            max_accel_std_mps2: cfg.quasi_static_max_accel_std_mps2,
            max_turn_rad: deg_to_rad(cfg.quasi_static_max_rotation_deg),
            exit_ratio: cfg.quasi_static_exit_ratio,
            active: false,
            entry: None,
            last: MotionStats::default(),
        }
    }

    /// The window's statistics, with the recent (last-quarter) gravity and horizontal-field directions.
    fn stats(&self) -> (MotionStats, Vector3<f64>, Vector3<f64>) {
        let mut n_g = 0;
        let mut g_sum = Vector3::zeros();
        let mut g_sq = Vector3::zeros();
        let mut n_a = 0;
        let mut a_sum = Vector3::zeros();
        let mut a_sq = Vector3::zeros();
        let half = self.window.count / 2;
        let mut a_first = Vector3::zeros();
        let mut a_second = Vector3::zeros();
        let mut m_first = Vector3::zeros();
        let mut m_second = Vector3::zeros();
        let mut mag_both = (0u32, 0u32);
        let quarter = self.window.count - (self.window.count / 4).max(1);
        let (mut a_last, mut m_last, mut n_m_last) = (Vector3::zeros(), Vector3::zeros(), 0u32);
        for (i, e) in self.window.iter().enumerate() {
            if i >= quarter {
                a_last += e.accel_sum;
                m_last += e.mag_sum;
                n_m_last += e.n_mag;
            }
            n_g += e.n_gyro;
            g_sum += e.gyro_sum;
            g_sq += e.gyro_sq;
            n_a += e.n_accel;
            a_sum += e.accel_sum;
            a_sq += e.accel_sq;
            if i < half {
                a_first += e.accel_sum;
                m_first += e.mag_sum;
                mag_both.0 += e.n_mag;
            } else {
                a_second += e.accel_sum;
                m_second += e.mag_sum;
                mag_both.1 += e.n_mag;
            }
        }
        // The field's turn is measured on its part perpendicular to gravity: a turn about the vertical moves the
        // whole field vector by only cos(inclination) of the turn, its horizontal part by all of it.
        let up = (a_first + a_second).normalize();
        let h1 = m_first - up * up.dot(&m_first);
        let h2 = m_second - up * up.dot(&m_second);
        let mag_turn_rad = if mag_both.0 > 0 && mag_both.1 > 0 { angle(&h1, &h2) } else { 0.0 };
        let newest = self.window.get(self.window.count - 1);
        let gyro_step_rps = if newest.n_gyro > 0 && n_g > 0 {
            (newest.gyro_sum / newest.n_gyro as f64 - g_sum / n_g as f64).norm()
        } else {
            0.0
        };
        let stats = MotionStats {
            gyro_step_rps,
            gyro_std_rps: std_of(n_g, g_sum, g_sq),
            accel_std_mps2: std_of(n_a, a_sum, a_sq),
            accel_turn_rad: angle(&a_first, &a_second),
            mag_turn_rad,
        };
        let h_recent = if n_m_last > 0 { m_last - up * up.dot(&m_last) } else { Vector3::zeros() };
        (stats, a_last, h_recent)
    }

    /// Whether the latest epoch was quasi-static.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Adds one epoch and says whether the device is quasi-static now.
    pub fn push(&mut self, e: &EpochSums) -> bool {
        self.window.push(e);
        if e.disturbed || !self.window.full() || e.n_gyro == 0 {
            self.active = false;
            return false;
        }
        let (s, a_recent, h_recent) = self.stats();
        self.last = s;
        let k = if self.active { self.exit_ratio } else { 1.0 };
        let mut still = s.gyro_std_rps < k * self.max_gyro_std_rps
            && s.gyro_step_rps < k * self.max_gyro_std_rps
            && s.accel_std_mps2 < k * self.max_accel_std_mps2
            && s.accel_turn_rad < k * self.max_turn_rad
            && s.mag_turn_rad < k * self.max_turn_rad;
        if still && self.active {
            if let Some((a0, h0)) = &self.entry {
                // Turned since the period began (horizontal field only when both have one).
                let mag_turn = if h0.norm() > 0.0 && h_recent.norm() > 0.0 { angle(h0, &h_recent) } else { 0.0 };
                still = angle(a0, &a_recent) < self.max_turn_rad && mag_turn < self.max_turn_rad;
            }
        }
        if still && !self.active {
            self.entry = Some((a_recent, h_recent));
        }
        if !still {
            self.entry = None;
        }
        self.active = still;
        self.active
    }
}

/// Detector of the start of quasi-static magnetic-field periods: the field magnitude stayed within a range
/// over the window (Afzal et al., 2011, as the thesis cites in 3.3.3). Ending a period is decided by the
/// filter, which compares each epoch's field with the period's reference (drift, direction and innovation).
#[derive(Clone, Debug)]
pub(crate) struct QsmfStart {
    window: Window,
    max_change_ut: f64,
    max_turn_rad: f64,
}

impl QsmfStart {
    pub fn new(cfg: &AttitudeConfig) -> Self {
        QsmfStart {
            window: Window::new(window_epochs(cfg.qsmf_window_s, cfg.update_interval_s)),
            max_change_ut: cfg.qsmf_max_change_ut,
            max_turn_rad: deg_to_rad(cfg.qsmf_max_turn_deg),
        }
    }

    /// Adds one epoch; returns the window's mean field magnitude when a period may start now.
    pub fn push(&mut self, e: &EpochSums) -> Option<f64> {
        self.window.push(e);
        if e.disturbed || e.n_mag == 0 || !self.window.full() {
            return None;
        }
        let half = self.window.count / 2;
        let (mut first, mut second) = (Vector3::zeros(), Vector3::zeros());
        let (mut n1, mut s1, mut n2, mut s2) = (0u32, 0.0, 0u32, 0.0);
        for (i, e) in self.window.iter().enumerate() {
            if e.n_mag == 0 {
                return None;
            }
            if i < half {
                first += e.mag_nav_sum;
                n1 += e.n_mag;
                s1 += e.mag_norm_sum;
            } else {
                second += e.mag_nav_sum;
                n2 += e.n_mag;
                s2 += e.mag_norm_sum;
            }
        }
        if n1 == 0 || n2 == 0 {
            return None;
        }
        // The magnitude is compared between the halves of the window, not sample by sample: phone
        // magnetometers differ by a factor of four in noise, and a mean is robust to it.
        let change = (s1 / n1 as f64 - s2 / n2 as f64).abs();
        // Magnitude alone cannot see a field that turns at constant strength (a common indoor perturbation):
        // the direction in the navigation frame must hold still too.
        let turn = angle(&first, &second);
        (change <= self.max_change_ut && turn <= self.max_turn_rad).then(|| (s1 + s2) / (n1 + n2) as f64)
    }
}

/// The band of (3-9) for the linear acceleration `A = |norm(f) - g|`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelBand {
    /// `A <= Th_acc1`: R from the sensor specification.
    Still,
    /// `Th_acc1 < A <= Th_acc2`: R grows with A^2.
    Low,
    /// `A > Th_acc2`: the accelerometer is not used.
    High,
}

/// Classifies `a_mps2` into the bands of (3-9).
pub fn accel_band(a_mps2: f64, band1_mps2: f64, band2_mps2: f64) -> AccelBand {
    if a_mps2 <= band1_mps2 {
        AccelBand::Still
    } else if a_mps2 <= band2_mps2 {
        AccelBand::Low
    } else {
        AccelBand::High
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn epoch(g: [f64; 3], a: [f64; 3], m: [f64; 3], n: u32) -> EpochSums {
        let mut e = EpochSums::default();
        e.clear();
        for _ in 0..n {
            e.add_gyro(&Vector3::from(g));
            e.add_accel(&Vector3::from(a));
            e.add_mag(&Vector3::from(m));
        }
        e
    }

    #[test]
    fn bands_follow_the_thresholds() {
        assert_eq!(accel_band(0.1, 0.3, 2.0), AccelBand::Still);
        assert_eq!(accel_band(0.3, 0.3, 2.0), AccelBand::Still);
        assert_eq!(accel_band(1.0, 0.3, 2.0), AccelBand::Low);
        assert_eq!(accel_band(2.5, 0.3, 2.0), AccelBand::High);
    }

    #[test]
    fn quasi_static_ignores_a_constant_gyro_bias_but_sees_a_steady_turn() {
        let cfg = AttitudeConfig::default();
        let mut qs = QuasiStatic::new(&cfg);
        // A 3 deg/s constant gyro output with a fixed gravity direction: quasi-static (it is a bias).
        let b = 3f64.to_radians();
        let mut last = false;
        for _ in 0..40 {
            last = qs.push(&epoch([b, -b, b], [0.0, 0.0, 9.8], [0.0, 20.0, -40.0], 5));
        }
        assert!(last);
        // The gravity direction turning by 10 deg over the window: not quasi-static.
        let mut qs = QuasiStatic::new(&cfg);
        for i in 0..40 {
            let a = (i as f64 * 0.5f64.to_radians()).sin_cos();
            last = qs.push(&epoch([0.0; 3], [0.0, 9.8 * a.0, 9.8 * a.1], [0.0, 20.0, -40.0], 5));
        }
        assert!(!last);
        // A disturbed epoch restarts the window.
        let mut qs = QuasiStatic::new(&cfg);
        for _ in 0..40 {
            qs.push(&epoch([0.0; 3], [0.0, 0.0, 9.8], [0.0, 20.0, -40.0], 5));
        }
        let mut e = epoch([0.0; 3], [0.0, 0.0, 9.8], [0.0, 20.0, -40.0], 5);
        e.disturbed = true;
        assert!(!qs.push(&e));
    }

    #[test]
    fn qsmf_start_needs_a_full_window_of_stable_magnitude() {
        let cfg = AttitudeConfig::default();
        let mut d = QsmfStart::new(&cfg);
        let k = window_epochs(cfg.qsmf_window_s, cfg.update_interval_s);
        for i in 0..k {
            let r = d.push(&epoch([0.0; 3], [0.0, 0.0, 9.8], [0.0, 20.0, -40.0], 3));
            assert_eq!(r.is_some(), i + 1 == k);
        }
        // A magnitude step larger than the range blocks the start until it leaves the window.
        let r = d.push(&epoch([0.0; 3], [0.0, 0.0, 9.8], [0.0, 25.0, -45.0], 3));
        assert!(r.is_none());
    }
}
