//! Magnetic features of one sample (thesis 4-2..4-4): the total intensity B = |m|, the vertical component
//! B_D (positive down, the third row of the thesis's NED rotation 4-3 applied to m, 4-4) and the horizontal
//! intensity B_H = sqrt(B^2 - B_D^2). Heading does not enter B_D, so only the levelling (roll and pitch) of
//! the device matters: either as the up direction in the device frame (what a resting accelerometer
//! measures) or as the full attitude `q_nav_device`.

use crate::error::{Error, Result};
use crate::sitemap::MagRp;

/// The features of one magnetometer sample, microtesla.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MagFeatures {
    /// Total intensity B.
    pub b_ut: f64,
    /// Vertical intensity B_D, positive down (4-4).
    pub b_d_ut: f64,
    /// Horizontal intensity B_H.
    pub b_h_ut: f64,
}

impl MagFeatures {
    /// Features from B and B_D (B_H follows; a B_D slightly above B from rounding gives B_H = 0).
    pub fn from_b_and_down(b_ut: f64, b_d_ut: f64) -> Self {
        MagFeatures { b_ut, b_d_ut, b_h_ut: (b_ut * b_ut - b_d_ut * b_d_ut).max(0.0).sqrt() }
    }

    /// `[B, B_D, B_H]`, the order used in profiles.
    pub fn to_array(self) -> [f64; 3] {
        [self.b_ut, self.b_d_ut, self.b_h_ut]
    }

    /// Inverse of [`MagFeatures::to_array`].
    pub fn from_array(v: [f64; 3]) -> Self {
        MagFeatures { b_ut: v[0], b_d_ut: v[1], b_h_ut: v[2] }
    }

    /// True when all three are finite.
    pub fn is_finite(self) -> bool {
        self.b_ut.is_finite() && self.b_d_ut.is_finite() && self.b_h_ut.is_finite()
    }

    /// A map reference point (4-1) with these features at a labelled position.
    pub fn to_rp(self, x_m: f64, y_m: f64, s_m: f64, at_step: bool) -> MagRp {
        MagRp { x_m, y_m, s_m, b_ut: self.b_ut, b_d_ut: self.b_d_ut, b_h_ut: self.b_h_ut, at_step }
    }

    /// The features stored in a map reference point.
    pub fn of_rp(rp: &MagRp) -> Self {
        MagFeatures { b_ut: rp.b_ut, b_d_ut: rp.b_d_ut, b_h_ut: rp.b_h_ut }
    }
}

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Features from a magnetometer sample and the up direction, both in the device frame.
///
/// `up_device` is any vector pointing up (away from the ground) in the device frame, such as the
/// accelerometer's specific force of a device at rest (`[0, 0, +9.81]` lying flat, screen up), or a
/// low-pass filtered accelerometer while walking. Its length does not matter. B_D is the component of the
/// field along the downward unit vector, which is what 4-4 computes from roll and pitch.
pub fn features_from_up(mag_ut: [f64; 3], up_device: [f64; 3]) -> Result<MagFeatures> {
    if !finite3(mag_ut) {
        return Err(Error::invalid("magnetometer sample", format!("not finite: {mag_ut:?}")));
    }
    if !finite3(up_device) {
        return Err(Error::invalid("up direction", format!("not finite: {up_device:?}")));
    }
    let norm_up = (up_device[0] * up_device[0] + up_device[1] * up_device[1] + up_device[2] * up_device[2]).sqrt();
    if norm_up < 1e-9 {
        return Err(Error::invalid("up direction", "zero vector: the device attitude is unknown"));
    }
    let b = (mag_ut[0] * mag_ut[0] + mag_ut[1] * mag_ut[1] + mag_ut[2] * mag_ut[2]).sqrt();
    let u = up_device.map(|x| x / norm_up);
    let up_component = mag_ut[0] * u[0] + mag_ut[1] * u[1] + mag_ut[2] * u[2];
    // B_H = sqrt(B^2 - B_D^2) mathematically; the norm of the horizontal part avoids the cancellation of
    // that difference when the field is nearly vertical.
    let h = [0, 1, 2].map(|k| mag_ut[k] - up_component * u[k]);
    let b_h_ut = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    Ok(MagFeatures { b_ut: b, b_d_ut: -up_component, b_h_ut })
}

/// Features from a magnetometer sample in the device frame and the attitude `q_nav_device` (Hamilton, w
/// first, device to the ENU navigation frame). Only the up row of the rotation is needed: B_D = -(C m)_up.
pub fn features_from_attitude(mag_ut: [f64; 3], q_nav_device: [f64; 4]) -> Result<MagFeatures> {
    if !finite3(mag_ut) {
        return Err(Error::invalid("magnetometer sample", format!("not finite: {mag_ut:?}")));
    }
    let [w, x, y, z] = q_nav_device;
    let nq = (w * w + x * x + y * y + z * z).sqrt();
    if !nq.is_finite() || nq < 1e-9 {
        return Err(Error::invalid("q_nav_device", format!("not a rotation: {q_nav_device:?}")));
    }
    let (w, x, y, z) = (w / nq, x / nq, y / nq, z / nq);
    // Third row of the rotation matrix of a unit quaternion: the ENU up axis expressed in the device frame.
    let up_device = [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)];
    features_from_up(mag_ut, up_device)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotation of a vector by a unit quaternion (w first), written out independently of the code above.
    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let [w, x, y, z] = q;
        let r = [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ];
        [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }

    fn quat(axis: [f64; 3], angle_rad: f64) -> [f64; 4] {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let s = (angle_rad / 2.0).sin() / n;
        [(angle_rad / 2.0).cos(), axis[0] * s, axis[1] * s, axis[2] * s]
    }

    #[test]
    fn a_flat_phone_reads_the_vertical_component_directly() {
        // Flat, screen up: device z is up. A field pointing down and north: B_D = 40, B_H = 20.
        let f = features_from_up([0.0, 20.0, -40.0], [0.0, 0.0, 9.81]).unwrap();
        assert!((f.b_d_ut - 40.0).abs() < 1e-12);
        assert!((f.b_h_ut - 20.0).abs() < 1e-12);
        assert!((f.b_ut - (2000.0f64).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn features_do_not_depend_on_the_attitude() {
        // The same field in the navigation frame (ENU: east 3, north 18, up -42) seen by tilted devices.
        let b_nav = [3.0, 18.0, -42.0];
        let want_down = 42.0;
        let want_h = (3.0f64 * 3.0 + 18.0 * 18.0).sqrt();
        for (axis, angle) in
            [([1.0, 0.0, 0.0], 0.7), ([0.3, -1.0, 0.2], 2.1), ([0.0, 0.0, 1.0], -1.3), ([1.0, 1.0, 1.0], 3.0)]
        {
            let q = quat(axis, angle);
            let q_conj = [q[0], -q[1], -q[2], -q[3]];
            let m_dev = rotate(q_conj, b_nav);
            let up_dev = rotate(q_conj, [0.0, 0.0, 1.0]);
            for f in [features_from_attitude(m_dev, q).unwrap(), features_from_up(m_dev, up_dev).unwrap()] {
                assert!((f.b_d_ut - want_down).abs() < 1e-9, "{f:?}");
                assert!((f.b_h_ut - want_h).abs() < 1e-9, "{f:?}");
            }
        }
    }

    #[test]
    fn matches_the_thesis_roll_pitch_formula() {
        // 4-4 in NED body axes (x forward, y right, z down) with roll phi and pitch theta. The up vector of
        // such a body is -(third row of C_b^n), i.e. the gravity direction reversed.
        let (phi, theta) = (0.4f64, -0.25f64);
        let m = [12.0, -7.0, 35.0];
        let b_d_thesis = -theta.sin() * m[0] + phi.sin() * theta.cos() * m[1] + phi.cos() * theta.cos() * m[2];
        let down = [-theta.sin(), phi.sin() * theta.cos(), phi.cos() * theta.cos()];
        let f = features_from_up(m, [-down[0], -down[1], -down[2]]).unwrap();
        assert!((f.b_d_ut - b_d_thesis).abs() < 1e-12);
    }

    #[test]
    fn a_nearly_vertical_field_keeps_its_small_horizontal_part() {
        // sqrt(B^2 - B_D^2) would round this to 0.
        let f = features_from_up([0.0, 6e-8, -4.0], [0.0, 0.0, 1.0]).unwrap();
        assert!((f.b_h_ut - 6e-8).abs() < 1e-15, "{}", f.b_h_ut);
    }

    #[test]
    fn bad_samples_are_typed_errors() {
        assert!(features_from_up([f64::NAN, 0.0, 0.0], [0.0, 0.0, 1.0]).is_err());
        assert!(features_from_up([1.0, 0.0, 0.0], [0.0, 0.0, 0.0]).is_err());
        assert!(features_from_attitude([1.0, 0.0, 0.0], [0.0; 4]).is_err());
        assert!(features_from_attitude([1.0, 0.0, f64::INFINITY], [1.0, 0.0, 0.0, 0.0]).is_err());
        // A zero field is a valid (if useless) sample: B_H is 0, not NaN.
        let f = features_from_up([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        assert!(f.is_finite() && f.b_ut == 0.0);
    }

    #[test]
    fn rp_round_trip() {
        let f = MagFeatures::from_b_and_down(50.0, 30.0);
        assert!((f.b_h_ut - 40.0).abs() < 1e-12);
        let rp = f.to_rp(1.0, 2.0, 3.0, true);
        assert_eq!(MagFeatures::of_rp(&rp), f);
        assert_eq!(MagFeatures::from_array(f.to_array()), f);
    }
}
