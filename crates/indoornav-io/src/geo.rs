//! WGS84 latitude/longitude to local east/north metres: a local tangent plane at a fixed origin.
//!
//! The point and the origin go to Earth-centred Earth-fixed coordinates on the WGS84 ellipsoid (height 0),
//! and their difference is rotated into the origin's east-north-up axes. This is exact for the ellipsoid
//! (no small-angle approximation); over a building the "up" component is a few millimetres and is dropped.

use indoornav_core::recording::{Recording, SiteFrame};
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

    /// The latitude and longitude (degrees) of the point `east_m`, `north_m` from the origin: the inverse
    /// of [`Self::east_north_m`], by Newton's method on it (a few iterations reach well below a millimetre
    /// over a building).
    pub fn lat_lon_deg(&self, east_m: f64, north_m: f64) -> (f64, f64) {
        // From the origin; the Jacobian by forward differences of 1e-6 degrees (about 0.1 m).
        let (mut lat, mut lon) = (self.origin_lat_deg, self.origin_lon_deg);
        let h = 1e-6;
        for _ in 0..6 {
            let (e, n) = self.east_north_m(lat, lon);
            let (re, rn) = (east_m - e, north_m - n);
            if re.hypot(rn) < 1e-7 {
                break;
            }
            let (e_lat, n_lat) = self.east_north_m(lat + h, lon);
            let (e_lon, n_lon) = self.east_north_m(lat, lon + h);
            let j = [[(e_lat - e) / h, (e_lon - e) / h], [(n_lat - n) / h, (n_lon - n) / h]];
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det.abs() < f64::MIN_POSITIVE {
                break;
            }
            lat += (j[1][1] * re - j[0][1] * rn) / det;
            lon += (-j[1][0] * re + j[0][0] * rn) / det;
        }
        (lat, lon)
    }
}

/// Re-expresses the site-frame coordinates of `rec` (its truth points and floor-plan bounds) in `target`,
/// when both frames are tied to the globe at different origins: a log read away from its site's
/// georeference (an IPIN log without its `.cal` file takes its first landmark as the origin) must not be
/// scored, or started, in another frame than the map's. Returns the shift of the log's origin in the target
/// frame (east, north metres), `None` when nothing changed. The axes of two tangent planes a building apart
/// differ by microradians; the conversion goes through latitude and longitude, so even that is exact.
pub fn express_in_frame(rec: &mut Recording, target: &SiteFrame) -> Option<[f64; 2]> {
    let (Some(lat0), Some(lon0)) = (rec.meta.frame.origin_lat_deg, rec.meta.frame.origin_lon_deg) else {
        return None;
    };
    let (Some(lat1), Some(lon1)) = (target.origin_lat_deg, target.origin_lon_deg) else { return None };
    let (from, to) = (LocalTangentPlane::new(lat0, lon0), LocalTangentPlane::new(lat1, lon1));
    let (de, dn) = to.east_north_m(lat0, lon0);
    // Below a millimetre the two frames are one.
    if de.hypot(dn) < 1e-3 {
        return None;
    }
    let move_point = |x: f64, y: f64| -> (f64, f64) {
        let (lat, lon) = from.lat_lon_deg(x, y);
        to.east_north_m(lat, lon)
    };
    for p in &mut rec.truth {
        (p.x_m, p.y_m) = move_point(p.x_m, p.y_m);
    }
    if let Some(plan) = rec.meta.floor_plan.as_mut() {
        (plan.x_min_m, plan.y_min_m) = move_point(plan.x_min_m, plan.y_min_m);
    }
    rec.meta.frame = target.clone();
    Some([de, dn])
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

    #[test]
    fn the_inverse_returns_the_point_to_well_below_a_millimetre() {
        let p = LocalTangentPlane::new(49.46115, 11.11115);
        for (lat, lon) in [(49.46115, 11.11115), (49.4620, 11.1090), (49.4598, 11.1135)] {
            let (e, n) = p.east_north_m(lat, lon);
            let (lat2, lon2) = p.lat_lon_deg(e, n);
            let (e2, n2) = p.east_north_m(lat2, lon2);
            assert!((e - e2).hypot(n - n2) < 1e-5, "{lat} {lon}: {e} {n} -> {e2} {n2}");
        }
    }

    fn frame_at(lat: f64, lon: f64) -> SiteFrame {
        SiteFrame { description: format!("at {lat} {lon}"), origin_lat_deg: Some(lat), origin_lon_deg: Some(lon) }
    }

    #[test]
    fn a_log_in_another_origin_is_moved_into_the_map_frame_and_a_same_frame_log_is_left_alone() {
        use indoornav_core::recording::TruthPoint;
        let (map_frame, log_frame) = (frame_at(49.46115181, 11.11114911), frame_at(49.46131643, 11.11096444));
        let (map_plane, log_plane) =
            (LocalTangentPlane::new(49.46115181, 11.11114911), LocalTangentPlane::new(49.46131643, 11.11096444));
        // Two landmarks given in WGS84, as the log reads them, placed in the log's own frame.
        let landmarks = [(49.46131643, 11.11096444), (49.46090, 11.11150)];
        let mut rec = Recording::default();
        rec.meta.frame = log_frame;
        for (i, &(lat, lon)) in landmarks.iter().enumerate() {
            let (x_m, y_m) = log_plane.east_north_m(lat, lon);
            rec.truth.push(TruthPoint { t_s: i as f64, x_m, y_m, floor: 0 });
        }
        let shift = express_in_frame(&mut rec, &map_frame).expect("different origins");
        let (e0, n0) = map_plane.east_north_m(49.46131643, 11.11096444);
        assert!((shift[0] - e0).abs() < 1e-9 && (shift[1] - n0).abs() < 1e-9);
        for (p, &(lat, lon)) in rec.truth.iter().zip(&landmarks) {
            let (e, n) = map_plane.east_north_m(lat, lon);
            assert!((p.x_m - e).hypot(p.y_m - n) < 1e-4, "{} {} against {e} {n}", p.x_m, p.y_m);
        }
        assert_eq!(rec.meta.frame, map_frame);
        // Now in the map's frame: nothing more to do, and a frame without an origin is never moved.
        assert!(express_in_frame(&mut rec, &map_frame).is_none());
        let mut plain = Recording::default();
        plain.truth.push(TruthPoint { t_s: 0.0, x_m: 1.0, y_m: 2.0, floor: 0 });
        assert!(express_in_frame(&mut plain, &map_frame).is_none());
        assert_eq!((plain.truth[0].x_m, plain.truth[0].y_m), (1.0, 2.0));
    }
}
