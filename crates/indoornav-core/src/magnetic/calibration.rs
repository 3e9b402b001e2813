//! Residual hard-iron offset of a phone magnetometer, estimated from a walk (our addition to 4.2.1).
//!
//! Why: differencing (4-5) cancels an offset that is constant in B, B_D and B_H. A magnetometer offset
//! that is constant in the *device* frame is not: it turns with the phone, so B and B_H change with the
//! walking direction, by up to the offset's horizontal size, and a walk through a corridor going north
//! no longer matches the map made going south. Android's `TYPE_MAGNETIC_FIELD` removes its own bias
//! estimate, but that estimate changes between sessions (on the Microsoft site2/F2 walks by up to 40 uT
//! from one walk to the next) and is not always right.
//!
//! Model: the levelled field `v_i = C_i m_i` (C_i = C_b^n of 4-3 at sample i, m_i the reading) is the
//! site's field plus the turned offset, `v_i = F(x_i) + C_i b`. Taking the site's field as its walk
//! average `F` (the spatial anomalies are the noise) gives a linear least-squares problem in `F` (navigation
//! frame) and `b` (device frame), minimising `sum |v_i - F - C_i b|^2 + lambda N |b|^2`. Eliminating `F`
//! leaves one 3 x 3 system,
//!
//! ```text
//! ((1 + lambda) I - Cm^T Cm) b = m_mean - Cm^T v_mean,     Cm = mean of C_i,
//! ```
//!
//! accumulated from running sums, so the estimate can be updated sample by sample. Only the part of `b`
//! that turned with the phone is observable: with the phone held flat the offset along the device's
//! vertical never changes direction in the navigation frame. Along such a direction both sides of the
//! system vanish together and the small ridge `lambda` leaves `b` at 0 there. [`HardIron::observability`]
//! is the smallest eigenvalue of `I - Cm^T Cm` over the two best-observed directions (0 when the phone
//! never turned, about 1 when it faced every direction equally).

use super::features::MagFeatures;
use crate::error::{Error, Result};

/// Running sums of one walk for the offset estimate.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HardIronEstimator {
    n: f64,
    /// Sum of C_i.
    sum_c: [[f64; 3]; 3],
    /// Sum of v_i = C_i m_i (navigation frame).
    sum_v: [f64; 3],
    /// Sum of m_i (device frame).
    sum_m: [f64; 3],
}

/// An estimated residual offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HardIron {
    /// The offset to subtract from every reading, device frame, microtesla.
    pub offset_ut: [f64; 3],
    /// How well the phone's turning observed it: the second-smallest eigenvalue of `I - Cm^T Cm`, in
    /// [0, 1] (see the module documentation).
    pub observability: f64,
    /// Samples used.
    pub samples: usize,
}

impl HardIron {
    /// No correction.
    pub const NONE: HardIron = HardIron { offset_ut: [0.0; 3], observability: 0.0, samples: 0 };

    /// The reading with the offset removed.
    pub fn apply(&self, mag_ut: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|k| mag_ut[k] - self.offset_ut[k])
    }
}

/// Rotation matrix C (device to navigation) of a unit quaternion, w first.
fn rotation(q: [f64; 4]) -> Option<[[f64; 3]; 3]> {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !n.is_finite() || n < 1e-9 {
        return None;
    }
    let [w, x, y, z] = q.map(|v| v / n);
    Some([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])
}

impl HardIronEstimator {
    /// Empty sums.
    pub fn new() -> Self {
        Self::default()
    }

    /// Samples pushed so far.
    pub fn samples(&self) -> usize {
        self.n as usize
    }

    /// Adds one reading (device frame, microtesla) with the attitude `q_nav_device` at its time.
    pub fn push(&mut self, mag_ut: [f64; 3], q_nav_device: [f64; 4]) -> Result<()> {
        if !mag_ut.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("magnetometer sample", format!("not finite: {mag_ut:?}")));
        }
        let c = rotation(q_nav_device)
            .ok_or_else(|| Error::invalid("q_nav_device", format!("not a rotation: {q_nav_device:?}")))?;
        self.n += 1.0;
        for i in 0..3 {
            let mut v = 0.0;
            for j in 0..3 {
                self.sum_c[i][j] += c[i][j];
                v += c[i][j] * mag_ut[j];
            }
            self.sum_v[i] += v;
            self.sum_m[i] += mag_ut[i];
        }
        Ok(())
    }

    /// The offset with ridge `ridge_ratio` (lambda above, e.g. 0.01), or `None` before any sample or when
    /// the system cannot be solved.
    pub fn estimate(&self, ridge_ratio: f64) -> Option<HardIron> {
        if self.n < 1.0 || !(ridge_ratio.is_finite() && ridge_ratio > 0.0) {
            return None;
        }
        let inv = 1.0 / self.n;
        let cm = self.sum_c.map(|r| r.map(|x| x * inv));
        let vm = self.sum_v.map(|x| x * inv);
        let mm = self.sum_m.map(|x| x * inv);
        // A = I - Cm^T Cm (symmetric, eigenvalues in [0, 1]); the system is (A + lambda I) b = rhs.
        let mut a = [[0.0; 3]; 3];
        let mut rhs = mm;
        for i in 0..3 {
            for j in 0..3 {
                let ctc: f64 = (0..3).map(|k| cm[k][i] * cm[k][j]).sum();
                a[i][j] = if i == j { 1.0 } else { 0.0 } - ctc;
            }
            rhs[i] -= (0..3).map(|k| cm[k][i] * vm[k]).sum::<f64>();
        }
        let eig = symmetric_eigenvalues(a);
        let mut m = a;
        for (i, row) in m.iter_mut().enumerate() {
            row[i] += ridge_ratio;
        }
        let b = solve3(m, rhs)?;
        b.iter().all(|v| v.is_finite()).then_some(HardIron {
            offset_ut: b,
            observability: eig[1].clamp(0.0, 1.0),
            samples: self.n as usize,
        })
    }
}

/// The recording with a device-frame offset `offset_ut` (a hard-iron estimate) removed from every
/// magnetometer reading.
pub fn without_mag_offset(rec: &crate::Recording, offset_ut: [f64; 3]) -> crate::Recording {
    let mut r = rec.clone();
    for m in r.mag_ut.xyz.iter_mut() {
        *m = [m[0] - offset_ut[0], m[1] - offset_ut[1], m[2] - offset_ut[2]];
    }
    r
}

/// Estimates the offset of a whole series of readings with their attitudes (pairs of equal length).
pub fn estimate_hard_iron(mag_ut: &[[f64; 3]], q_nav_device: &[[f64; 4]], ridge_ratio: f64) -> Result<HardIron> {
    if mag_ut.len() != q_nav_device.len() {
        return Err(Error::invalid(
            "hard-iron estimate",
            format!("{} readings but {} attitudes", mag_ut.len(), q_nav_device.len()),
        ));
    }
    let mut e = HardIronEstimator::new();
    for (m, q) in mag_ut.iter().zip(q_nav_device) {
        e.push(*m, *q)?;
    }
    e.estimate(ridge_ratio).ok_or_else(|| Error::insufficient("hard-iron estimate", "no usable reading"))
}

impl HardIronEstimator {
    /// Adds the readings of a recording over `[t_from_s, t_to_s]`, levelled with `track`: readings outside
    /// the track, across attitude gaps longer than `max_gap_s`, or with |B| outside
    /// `[min_field_ut, max_field_ut]` are left out. Returns how many were added. Pushing several
    /// recordings of one phone pools them: one offset for all, far better observed than per walk.
    #[allow(clippy::too_many_arguments)]
    pub fn push_recording(
        &mut self,
        rec: &crate::recording::Recording,
        track: &crate::attitude::AttitudeTrack,
        t_from_s: f64,
        t_to_s: f64,
        min_field_ut: f64,
        max_field_ut: f64,
        max_gap_s: f64,
    ) -> Result<usize> {
        let before = self.samples();
        for (t, m) in rec.mag_ut.t_s.iter().zip(&rec.mag_ut.xyz) {
            if *t < t_from_s || *t > t_to_s {
                continue;
            }
            let b = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
            if !(b >= min_field_ut && b <= max_field_ut) {
                continue;
            }
            if let Some(q) = track.q_nav_device_at(*t, max_gap_s) {
                self.push(*m, q)?;
            }
        }
        Ok(self.samples() - before)
    }
}

/// Solves the 3 x 3 system by Cramer's rule (well conditioned here: the ridge keeps it positive definite).
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    // NaN fails `is_finite`, so a degenerate or poisoned system gives None.
    if !d.is_finite() || d.abs() <= 1e-15 {
        return None;
    }
    Some([0, 1, 2].map(|c| {
        let mut mc = m;
        for i in 0..3 {
            mc[i][c] = r[i];
        }
        det(mc) / d
    }))
}

/// Eigenvalues of a symmetric 3 x 3 matrix, ascending (the closed form through the characteristic cubic).
fn symmetric_eigenvalues(a: [[f64; 3]; 3]) -> [f64; 3] {
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 < 1e-30 {
        let mut e = [a[0][0], a[1][1], a[2][2]];
        e.sort_by(f64::total_cmp);
        return e;
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (a[i][j] - if i == j { q } else { 0.0 }) / p));
    let det_b = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1]) - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let r = (det_b / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let e2 = 3.0 * q - e1 - e3;
    let mut e = [e1, e2, e3];
    e.sort_by(f64::total_cmp);
    e
}

/// Features of a reading after removing an estimated offset.
pub fn corrected_features(mag_ut: [f64; 3], q_nav_device: [f64; 4], hard_iron: &HardIron) -> Result<MagFeatures> {
    super::features::features_from_attitude(hard_iron.apply(mag_ut), q_nav_device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::magnetic::synthetic::{Rng, SyntheticField};

    fn yaw_pitch_roll(yaw: f64, pitch: f64, roll: f64) -> [f64; 4] {
        // q = q_z(yaw) * q_x(pitch) * q_y(roll), Hamilton, w first.
        let mul = |a: [f64; 4], b: [f64; 4]| {
            [
                a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
            ]
        };
        let qz = [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()];
        let qx = [(pitch / 2.0).cos(), (pitch / 2.0).sin(), 0.0, 0.0];
        let qy = [(roll / 2.0).cos(), 0.0, (roll / 2.0).sin(), 0.0];
        mul(mul(qz, qx), qy)
    }

    fn to_device(q: [f64; 4], v_nav: [f64; 3]) -> [f64; 3] {
        let c = rotation(q).unwrap();
        [0, 1, 2].map(|j| (0..3).map(|i| c[i][j] * v_nav[i]).sum())
    }

    /// A walk back and forth along a corridor of a smooth random field, the phone held nearly flat, with a
    /// device-frame offset on every reading.
    fn corridor_walk(offset: [f64; 3], seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 4]>, SyntheticField) {
        let field = SyntheticField::random(seed, 6.0, 2.0, 20.0);
        let mut rng = Rng::new(seed + 1);
        let (mut m, mut q) = (Vec::new(), Vec::new());
        for leg in 0..6 {
            // East, west, north, south... along two crossing corridors.
            let yaw = [0.0, std::f64::consts::PI, 0.5 * std::f64::consts::PI, 1.5 * std::f64::consts::PI][leg % 4];
            for i in 0..1500 {
                let s = i as f64 * 0.02;
                let (x, y) =
                    if leg % 4 < 2 { (if leg % 4 == 0 { s } else { 30.0 - s }, 0.0) } else { (15.0, s - 15.0) };
                let f_ned = field.vector_ned_ut(x, y);
                let f_enu = [f_ned[1], f_ned[0], -f_ned[2]];
                let qi = yaw_pitch_roll(-yaw + 0.05 * rng.normal(), 0.1 * rng.normal(), 0.1 * rng.normal());
                let d = to_device(qi, f_enu);
                m.push([0, 1, 2].map(|k| d[k] + offset[k] + 0.3 * rng.normal()));
                q.push(qi);
            }
        }
        (m, q, field)
    }

    #[test]
    fn a_device_frame_offset_is_recovered_where_the_phone_turned() {
        let offset = [12.0, -8.0, 20.0];
        let (m, q, _) = corridor_walk(offset, 3);
        let est = estimate_hard_iron(&m, &q, 0.01).unwrap();
        // Horizontal (device x, y: the phone is flat) recovered. The vertical (device z) turned only by the
        // few degrees of tilt: weakly observed, so the ridge shrinks it towards 0, never past the truth.
        assert!((est.offset_ut[0] - offset[0]).abs() < 2.0, "{:?}", est.offset_ut);
        assert!((est.offset_ut[1] - offset[1]).abs() < 2.0, "{:?}", est.offset_ut);
        assert!(est.offset_ut[2] > -2.0 && est.offset_ut[2] < offset[2] + 2.0, "{:?}", est.offset_ut);
        assert!(est.observability > 0.8, "{}", est.observability);
        // Without an offset the estimate stays small.
        let (m0, q0, _) = corridor_walk([0.0; 3], 3);
        let e0 = estimate_hard_iron(&m0, &q0, 0.01).unwrap();
        assert!(e0.offset_ut.iter().all(|v| v.abs() < 2.0), "{:?}", e0.offset_ut);
    }

    #[test]
    fn the_correction_removes_the_heading_dependence_of_b() {
        let offset = [10.0, 6.0, 0.0];
        let (m, q, field) = corridor_walk(offset, 5);
        let est = estimate_hard_iron(&m, &q, 0.01).unwrap();
        // The first two legs walk the same corridor east then west: compare B at the same place.
        let n = 1500;
        let (mut raw_diff, mut fixed_diff) = (0.0, 0.0);
        for i in (0..n).step_by(50) {
            let j = 2 * n - 1 - i; // the same x on the way back
            let b = |k: usize, h: &HardIron| corrected_features(m[k], q[k], h).unwrap().b_ut;
            raw_diff += (b(i, &HardIron::NONE) - b(j, &HardIron::NONE)).abs();
            fixed_diff += (b(i, &est) - b(j, &est)).abs();
        }
        let _ = field;
        assert!(fixed_diff < 0.3 * raw_diff, "{fixed_diff} vs {raw_diff}");
    }

    #[test]
    fn a_phone_that_never_turned_gives_no_correction() {
        let q = vec![[1.0, 0.0, 0.0, 0.0]; 500];
        let m: Vec<[f64; 3]> = (0..500).map(|i| [20.0 + (i as f64 * 0.01).sin(), 5.0, -40.0]).collect();
        let est = estimate_hard_iron(&m, &q, 0.01).unwrap();
        assert!(est.observability < 1e-9, "{}", est.observability);
        assert!(est.offset_ut.iter().all(|v| v.abs() < 1e-6), "{:?}", est.offset_ut);
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(estimate_hard_iron(&[[1.0, 2.0, 3.0]], &[], 0.01).is_err());
        assert!(estimate_hard_iron(&[], &[], 0.01).is_err());
        let mut e = HardIronEstimator::new();
        assert!(e.push([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]).is_err());
        assert!(e.push([1.0, 0.0, 0.0], [0.0; 4]).is_err());
        assert_eq!(e.samples(), 0);
        assert!(e.estimate(0.01).is_none());
        e.push([1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]).unwrap();
        assert!(e.estimate(0.0).is_none() && e.estimate(f64::NAN).is_none());
        let ev = symmetric_eigenvalues([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        assert!((ev[0] - 1.0).abs() < 1e-12 && (ev[1] - 3.0).abs() < 1e-12 && (ev[2] - 5.0).abs() < 1e-12);
    }
}
