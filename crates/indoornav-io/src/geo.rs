//! WGS84 latitude/longitude to local east/north metres: a local tangent plane at a fixed origin.
//!
//! The point and the origin go to Earth-centred Earth-fixed coordinates on the WGS84 ellipsoid (height 0),
//! and their difference is rotated into the origin's east-north-up axes. This is exact for the ellipsoid
//! (no small-angle approximation); over a building the "up" component is a few millimetres and is dropped.

use indoornav_core::units::deg_to_rad;

/// WGS84 semi-major axis, metres.
const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening.
const WGS84_F: f64 = 1.0 / 298.257_223_563;

fn ecef_m(lat_deg: f64, lon_deg: f64) -> [f64; 3] {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let (lat, lon) = (deg_to_rad(lat_deg), deg_to_rad(lon_deg));
    let (sl, cl) = lat.sin_cos();
    // Prime-vertical radius of curvature.
    let n = WGS84_A_M / (1.0 - e2 * sl * sl).sqrt();
    [n * cl * lon.cos(), n * cl * lon.sin(), n * (1.0 - e2) * sl]
}

/// A local tangent plane at an origin on the WGS84 ellipsoid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalTangentPlane {
    origin_lat_deg: f64,
    origin_lon_deg: f64,
    origin_ecef_m: [f64; 3],
}

impl LocalTangentPlane {
    /// The plane touching the ellipsoid at the origin.
    pub fn new(origin_lat_deg: f64, origin_lon_deg: f64) -> Self {
        LocalTangentPlane { origin_lat_deg, origin_lon_deg, origin_ecef_m: ecef_m(origin_lat_deg, origin_lon_deg) }
    }

    /// Latitude of the origin, degrees.
    pub fn origin_lat_deg(&self) -> f64 {
        self.origin_lat_deg
    }

    /// Longitude of the origin, degrees.
    pub fn origin_lon_deg(&self) -> f64 {
        self.origin_lon_deg
    }

    /// (east, north) metres of a point from the origin.
    pub fn east_north_m(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        let p = ecef_m(lat_deg, lon_deg);
        let d = [p[0] - self.origin_ecef_m[0], p[1] - self.origin_ecef_m[1], p[2] - self.origin_ecef_m[2]];
        let (sl, cl) = deg_to_rad(self.origin_lat_deg).sin_cos();
        let (so, co) = deg_to_rad(self.origin_lon_deg).sin_cos();
        let east = -so * d[0] + co * d[1];
        let north = -sl * co * d[0] - sl * so * d[1] + cl * d[2];
        (east, north)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_origin_is_zero_and_small_offsets_follow_the_radii_of_curvature() {
        let p = LocalTangentPlane::new(49.46, 11.11);
        let (e, n) = p.east_north_m(49.46, 11.11);
        assert!(e.abs() < 1e-9 && n.abs() < 1e-9);
        // 1e-4 deg of latitude is about 11.1 m; of longitude at 49.46 N about 7.2 m.
        let (e, n) = p.east_north_m(49.4601, 11.1101);
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let s = deg_to_rad(49.46).sin();
        let m = WGS84_A_M * (1.0 - e2) / (1.0 - e2 * s * s).powf(1.5);
        let nn = WGS84_A_M / (1.0 - e2 * s * s).sqrt();
        assert!((n - m * deg_to_rad(1e-4)).abs() < 1e-3, "{n}");
        assert!((e - nn * deg_to_rad(49.46).cos() * deg_to_rad(1e-4)).abs() < 1e-3, "{e}");
    }
}
