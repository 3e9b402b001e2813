//! Frames and rotations (thesis 2.1): quaternion helpers on nalgebra, the heading convention, levelling and
//! the accelerometer/magnetometer alignment of (3-13, 3-14).
//!
//! Conventions (`docs/conventions.md`): the navigation frame is east-north-up (ENU); the device frame is
//! Android's (x right, y to the top of the phone, z out of the screen); attitude is the Hamilton quaternion
//! `q_nav_device`, w first, with `v_nav = q * v_device * conj(q)`. A phone at rest measures the specific force
//! `+g` along the up axis.
//!
//! ## The device's forward direction
//!
//! Heading is the direction, clockwise from north, of the device's *forward* axis projected on the horizontal
//! plane. A phone is carried flat (screen up, forward = device +y), upright in front of the face (forward =
//! device -z) and everything in between, so neither axis alone works: +y is vertical when the phone is upright
//! and -z is vertical when it is flat. We take the blend
//!
//! ```text
//! forward = (z_n . up) * y_n - (y_n . up) * z_n  =  up x x_n
//! ```
//!
//! (x_n, y_n, z_n are the device axes in the navigation frame). It is +y for a flat phone, -z for an upright
//! one, turns smoothly in between, is horizontal by construction and does not depend on pitch at all, so it has
//! no singularity at pitch +-90 deg. Its length is the horizontal part of the device x axis: it vanishes only
//! when x itself is vertical (the phone held on its long edge, landscape). Near that pose we blend in the
//! horizontal part of -z (the screen's normal, which points away from the user in a landscape-facing hold)
//! with a weight that grows as `up x x_n` shrinks, so the heading stays defined and continuous.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Unit quaternion `q_nav_device` (Hamilton, rotating device vectors into the navigation frame).
pub type Quat = UnitQuaternion<f64>;

/// The up axis of the ENU navigation frame.
pub const UP: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// Below this horizontal length of the device x axis the -z fallback of the forward direction is blended in
/// (sin 15 deg): the x axis is then within 15 deg of vertical.
const FORWARD_BLEND_START: f64 = 0.258_819_045_102_520_76;

/// Quaternion from `[w, x, y, z]`, normalised. A zero or non-finite input gives the identity (callers that
/// need to reject such input check it first).
pub fn quat_from_wxyz(q: [f64; 4]) -> Quat {
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = raw.norm();
    if n.is_finite() && n > 1e-12 {
        UnitQuaternion::new_unchecked(raw / n)
    } else {
        UnitQuaternion::identity()
    }
}

/// `[w, x, y, z]` of a unit quaternion, with w >= 0 (the sign that keeps outputs continuous and comparable).
pub fn quat_to_wxyz(q: &Quat) -> [f64; 4] {
    let c = q.quaternion();
    let s = if c.w < 0.0 { -1.0 } else { 1.0 };
    [s * c.w, s * c.i, s * c.j, s * c.k]
}

/// The rotation by the rotation vector `phi` (axis times angle, rad). For small angles a fourth-order series
/// avoids the trigonometric calls of the exact map (error below 1e-12 for |phi| < 0.05 rad).
#[inline]
pub fn quat_exp(phi: &Vector3<f64>) -> Quat {
    let a2 = phi.norm_squared();
    if a2 < 0.0025 {
        // cos(a/2) and sin(a/2)/a to fourth order in a.
        let w = 1.0 - a2 / 8.0 + a2 * a2 / 384.0;
        let s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0;
        let q = Quaternion::new(w, s * phi.x, s * phi.y, s * phi.z);
        UnitQuaternion::new_unchecked(q / q.norm())
    } else {
        UnitQuaternion::from_scaled_axis(*phi)
    }
}

/// The skew-symmetric matrix `[v x]` with `[v x] u = v x u`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// A device-frame vector expressed in the navigation frame.
#[inline]
pub fn to_nav(q: &Quat, v_device: &Vector3<f64>) -> Vector3<f64> {
    q.transform_vector(v_device)
}

/// The horizontal forward direction of the device in the navigation frame (see the module docs), not
/// normalised; its length says how well defined the heading is (1 for a flat or upright phone).
pub fn forward_nav(q: &Quat) -> Vector3<f64> {
    let x_n = q.transform_vector(&Vector3::x());
    let primary = UP.cross(&x_n);
    let len = primary.norm();
    if len >= FORWARD_BLEND_START {
        return primary;
    }
    // x within 15 deg of vertical: blend in the horizontal part of -z, weighted so it takes over smoothly.
    let mz = -q.transform_vector(&Vector3::z());
    let mz_h = Vector3::new(mz.x, mz.y, 0.0);
    let w = 1.0 - len / FORWARD_BLEND_START;
    primary + mz_h * w
}

/// Heading of the device's forward direction, clockwise from north, in (-pi, pi].
pub fn heading_rad(q: &Quat) -> f64 {
    let f = forward_nav(q);
    if f.x == 0.0 && f.y == 0.0 {
        return 0.0;
    }
    crate::units::wrap_pi(f.x.atan2(f.y))
}

/// The same attitude turned about the up axis so that its heading is `heading_rad` (tilt unchanged).
pub fn with_heading(q: &Quat, heading_rad_target: f64) -> Quat {
    let delta = crate::units::wrap_pi(heading_rad_target - heading_rad(q));
    // A heading increase is a clockwise turn seen from above: a negative rotation about up.
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -delta) * q
}

/// A device vector in the *level* frame of the device: the navigation frame turned about up so that its y
/// axis is the device's forward direction (x to the right of forward, z up). Magnetic features use it: the
/// vertical component is independent of heading, and the horizontal part is expressed relative to forward.
pub fn level(q: &Quat, v_device: &Vector3<f64>) -> Vector3<f64> {
    let v_n = q.transform_vector(v_device);
    let h = heading_rad(q);
    let (s, c) = h.sin_cos();
    // Rotate by +heading about up (counter-clockwise), which brings the forward direction onto north.
    Vector3::new(c * v_n.x - s * v_n.y, s * v_n.x + c * v_n.y, v_n.z)
}

/// Attitude from one specific-force and one magnetic-field vector measured in the device frame: a TRIAD
/// construction of (3-13, 3-14). The navigation triad is (east, north, up); in the device frame up is the
/// normalised specific force, east is `m x up` (the normal vector of the two measurements) and north
/// completes the right-handed set. Building orthonormal triads instead of inverting the raw 3x3 matrix of
/// (3-14) keeps the result a rotation; no Euler angle is involved, so any pitch works, including +-90 deg.
///
/// Returns `None` when either vector is (nearly) zero or the two are (nearly) parallel (within about 3 deg),
/// where the horizontal direction is undefined.
pub fn triad(f_device: &Vector3<f64>, m_device: &Vector3<f64>) -> Option<Quat> {
    let fn_ = f_device.norm();
    let mn = m_device.norm();
    if fn_.is_nan() || mn.is_nan() || fn_ <= 1e-6 || mn <= 1e-9 {
        return None;
    }
    let up_b = f_device / fn_;
    let east_raw = m_device.cross(&up_b);
    let s = east_raw.norm() / mn;
    if s.is_nan() || s <= 0.05 {
        return None;
    }
    let east_b = east_raw / east_raw.norm();
    let north_b = up_b.cross(&east_b);
    // Rows of C_nav_device are the navigation axes written in the device frame.
    let c = Matrix3::from_rows(&[east_b.transpose(), north_b.transpose(), up_b.transpose()]);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(c);
    Some(UnitQuaternion::from_rotation_matrix(&rot))
}

/// Attitude from the specific force alone, with the heading set to `heading_rad_target`. The tilt is the
/// shortest rotation taking the measured up direction onto the navigation up axis. `None` for a zero vector.
pub fn from_gravity(f_device: &Vector3<f64>, heading_rad_target: f64) -> Option<Quat> {
    let n = f_device.norm();
    if n.is_nan() || n <= 1e-6 {
        return None;
    }
    let up_b = f_device / n;
    let q = UnitQuaternion::rotation_between(&up_b, &UP).unwrap_or_else(|| {
        // Exactly upside down: half a turn about the device x axis.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    Some(with_heading(&q, heading_rad_target))
}

/// Angle between two attitudes, rad in [0, pi].
pub fn angle_between(a: &Quat, b: &Quat) -> f64 {
    a.angle_to(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn rot(axis: Vector3<f64>, angle_deg: f64) -> Quat {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle_deg.to_radians())
    }

    #[test]
    fn flat_phone_heading_follows_the_top_of_the_phone() {
        // Identity: device y points north, heading 0. Turning clockwise (seen from above) by 30 deg is a
        // rotation of -30 deg about up and gives heading +30 deg.
        assert!(heading_rad(&Quat::identity()).abs() < 1e-12);
        let q = rot(UP, -30.0);
        assert!((heading_rad(&q) - 30f64.to_radians()).abs() < 1e-12);
        let q = rot(UP, 100.0);
        assert!((heading_rad(&q) + 100f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn upright_phone_heading_is_where_the_back_of_the_phone_looks() {
        // Pitch the flat phone up by 90 deg about its x axis: y up, screen (z) towards the user (south),
        // so the back of the phone (-z) looks north.
        let q = rot(Vector3::x(), 90.0);
        let z_n = q.transform_vector(&Vector3::z());
        assert!((z_n - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!(heading_rad(&q).abs() < 1e-12);
        // The heading does not depend on pitch anywhere in between, nor beyond 90 deg.
        for pitch in [-80.0, -45.0, 10.0, 60.0, 89.9, 90.0, 90.1, 120.0] {
            let q = rot(UP, -40.0) * rot(Vector3::x(), pitch);
            assert!((heading_rad(&q) - 40f64.to_radians()).abs() < 1e-9, "pitch {pitch}");
        }
    }

    #[test]
    fn heading_is_continuous_through_the_landscape_pose() {
        // Upright phone rolled about its screen normal through 90 deg (x goes vertical): heading must move
        // smoothly and stay near the direction the screen faces away from.
        let mut prev = None;
        for i in 0..=180 {
            let roll = i as f64 * 0.5;
            let q = rot(UP, -20.0) * rot(Vector3::x(), 90.0) * rot(Vector3::z(), roll);
            let h = heading_rad(&q);
            assert!(h.is_finite());
            assert!((h - 20f64.to_radians()).abs() < 1e-6, "roll {roll}: {}", h.to_degrees());
            if let Some(p) = prev {
                assert!(crate::units::wrap_pi(h - p).abs() < 0.05);
            }
            prev = Some(h);
        }
    }

    #[test]
    fn with_heading_sets_the_heading_and_keeps_the_tilt() {
        let q = rot(Vector3::new(0.3, -0.2, 0.9), 70.0) * rot(Vector3::x(), 25.0);
        for target in [-3.0, -1.0, 0.0, 0.5, 2.0, PI] {
            let r = with_heading(&q, target);
            assert!(crate::units::wrap_pi(heading_rad(&r) - target).abs() < 1e-9);
            let up_q = q.inverse_transform_vector(&UP);
            let up_r = r.inverse_transform_vector(&UP);
            assert!((up_q - up_r).norm() < 1e-12);
        }
    }

    #[test]
    fn exp_map_matches_the_exact_rotation() {
        for phi in [Vector3::new(1e-6, 0.0, 0.0), Vector3::new(0.01, -0.02, 0.03), Vector3::new(0.5, 0.2, -1.0)] {
            let a = quat_exp(&phi);
            let b = UnitQuaternion::from_scaled_axis(phi);
            assert!(a.angle_to(&b) < 1e-12, "{phi:?}");
        }
    }

    #[test]
    fn triad_recovers_any_attitude_including_pitch_90() {
        // A field pointing north and down (inclination 60 deg).
        let g = 9.81;
        let m_n = Vector3::new(0.0, 25.0, -43.3);
        let f_n = Vector3::new(0.0, 0.0, g);
        let cases = [
            Quat::identity(),
            rot(Vector3::x(), 90.0),
            rot(Vector3::x(), -90.0),
            rot(Vector3::y(), 90.0),
            rot(UP, 135.0) * rot(Vector3::x(), 90.0),
            rot(Vector3::new(1.0, 2.0, 3.0), 170.0),
        ];
        for q in cases {
            let f_b = q.inverse_transform_vector(&f_n);
            let m_b = q.inverse_transform_vector(&m_n);
            let est = triad(&f_b, &m_b).unwrap();
            assert!(est.angle_to(&q) < 1e-9, "{q:?}");
        }
        assert!(triad(&Vector3::new(0.0, 0.0, 9.8), &Vector3::new(0.0, 0.0, -40.0)).is_none());
        assert!(triad(&Vector3::zeros(), &m_n).is_none());
    }

    #[test]
    fn from_gravity_levels_and_sets_heading() {
        let q = rot(Vector3::new(0.4, 1.0, 0.1), 50.0);
        let f_b = q.inverse_transform_vector(&Vector3::new(0.0, 0.0, 9.8));
        let est = from_gravity(&f_b, 1.2).unwrap();
        assert!((est.transform_vector(&f_b).normalize() - UP).norm() < 1e-12);
        assert!((heading_rad(&est) - 1.2).abs() < 1e-9);
        // Upside down.
        let est = from_gravity(&Vector3::new(0.0, 0.0, -9.8), 0.0).unwrap();
        assert!((est.transform_vector(&Vector3::new(0.0, 0.0, -1.0)) - UP).norm() < 1e-12);
    }

    #[test]
    fn level_frame_puts_forward_on_y_and_keeps_vertical() {
        let q = rot(UP, -FRAC_PI_2.to_degrees()) * rot(Vector3::x(), 30.0);
        // The device's own y axis, levelled, has no x component and a positive y component.
        let l = level(&q, &Vector3::y());
        assert!(l.x.abs() < 1e-12 && l.y > 0.0);
        // Vertical component equals the navigation-frame one.
        let v = Vector3::new(0.3, -1.0, 2.0);
        assert!((level(&q, &v).z - to_nav(&q, &v).z).abs() < 1e-12);
    }

    #[test]
    fn wxyz_round_trip_and_sign() {
        let q = rot(Vector3::new(1.0, -1.0, 0.5), 200.0);
        let a = quat_to_wxyz(&q);
        assert!(a[0] >= 0.0);
        assert!(quat_from_wxyz(a).angle_to(&q) < 1e-12);
        assert_eq!(quat_to_wxyz(&quat_from_wxyz([0.0; 4])), [1.0, 0.0, 0.0, 0.0]);
    }
}
