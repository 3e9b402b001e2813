//! The one place where human units are converted to SI and back. Config keys and plots speak degrees,
//! deg/s and Gauss; everything inside the engine speaks radians, rad/s and microtesla.

/// Standard gravity in m/s^2 (used where no local value is estimated).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// Microtesla per Gauss (the thesis quotes magnetic thresholds in Gauss).
pub const UT_PER_GAUSS: f64 = 100.0;

/// Degrees to radians.
#[inline]
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Radians to degrees.
#[inline]
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// Gauss to microtesla.
#[inline]
pub fn gauss_to_ut(gauss: f64) -> f64 {
    gauss * UT_PER_GAUSS
}

/// Microtesla to Gauss.
#[inline]
pub fn ut_to_gauss(ut: f64) -> f64 {
    ut / UT_PER_GAUSS
}

/// Wraps an angle to (-pi, pi].
#[inline]
pub fn wrap_pi(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = angle_rad % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_pi_stays_in_range_and_keeps_the_angle() {
        for k in -20..=20 {
            let a = 0.3 + k as f64 * std::f64::consts::TAU;
            assert!((wrap_pi(a) - 0.3).abs() < 1e-9);
        }
        assert!((wrap_pi(std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn gauss_round_trip() {
        assert_eq!(gauss_to_ut(0.15), 15.0);
        assert!((ut_to_gauss(gauss_to_ut(0.57)) - 0.57).abs() < 1e-12);
    }
}
