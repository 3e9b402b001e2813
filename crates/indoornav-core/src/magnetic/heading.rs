//! The magnetometer as a compass in the site frame: the heading from the first second of a walk.
//!
//! The attitude filter's heading track (the PDR's raw walking heading) has an arbitrary origin: it is
//! referenced to the field at alignment and then drifts with the gyro. The levelled magnetometer gives, at
//! any moment, the device's heading relative to the local horizontal field ([`device_heading_from_field_rad`]),
//! so `d = raw - that` is where the field points in the track's frame, and `raw - d` is the walking heading
//! relative to magnetic north. Indoors magnetic north is not the site's north (the plan's "up" of a Microsoft
//! floor, the local frame of an IPIN site), and steel bends the field; the survey walks learn, per site map,
//! the rotation between the two ([`HeadingCalibration`]): on straight links between truth points, the truth
//! direction minus the magnetic walking heading of every step, with its spread. The walking heading in the
//! site frame is then `raw - d + rotation`, i.e. the raw heading plus [`HeadingCalibration::offset_rad`].
//!
//! Where the field is disturbed its direction cannot be trusted either: the survey keeps the typical total
//! intensity of the site, and a reading far from it ([`HeadingCalibration::trusts_field`]) is not used.

use nalgebra::Vector3;

use crate::frames::{level, quat_from_wxyz};
use crate::recording::TruthPoint;
use crate::stats::median_in_place;
use crate::units::wrap_pi;

/// Heading of the device's forward direction clockwise from the horizontal magnetic field, radians, from an
/// attitude (`q_nav_device`, w first) and a magnetometer reading (uT, device frame). `None` when the
/// horizontal field is too weak to give a direction (below 1 uT) or the inputs are not finite.
pub fn device_heading_from_field_rad(q_nav_device: [f64; 4], m_ut: [f64; 3]) -> Option<f64> {
    if !q_nav_device.iter().chain(&m_ut).all(|v| v.is_finite()) {
        return None;
    }
    let l = level(&quat_from_wxyz(q_nav_device), &Vector3::new(m_ut[0], m_ut[1], m_ut[2]));
    // In the level frame forward is +y and right is +x: the field lies atan2(x, y) clockwise of forward, so
    // forward lies the same angle anticlockwise of the field.
    (l.x.hypot(l.y) >= 1.0).then(|| wrap_pi(-l.x.atan2(l.y)))
}

/// Circular mean of angles, radians (`None` for none, or when they cancel out).
pub fn circular_mean_rad(angles: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut s, mut c, mut n) = (0.0, 0.0, 0usize);
    for a in angles {
        if a.is_finite() {
            s += a.sin();
            c += a.cos();
            n += 1;
        }
    }
    (n > 0 && s.hypot(c) > 1e-9 * n as f64).then(|| s.atan2(c))
}

/// The rotation between magnetic and site headings of one site map, learned from its survey walks.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HeadingCalibration {
    /// Site-frame walking heading minus magnetic walking heading, radians (robust circular centre).
    pub rotation_rad: f64,
    /// Robust spread of the per-step residuals about it, radians (1.4826 x their median absolute
    /// deviation): how far one step's magnetic heading is off.
    pub sigma_rad: f64,
    /// Robust spread of the per-walk rotations, radians: how far a whole walk's is off (a walker's own
    /// carrying offset and the field where he walks), the uncertainty a start from the compass has.
    pub walk_sigma_rad: f64,
    /// Steps it was learned from.
    pub steps: usize,
    /// Straight links between truth points they lay on.
    pub links: usize,
    /// Walks that contributed.
    pub walks: usize,
    /// Median total intensity of the field over those steps, uT.
    pub field_median_ut: f64,
    /// A reading whose total intensity differs from the median by more than this is not trusted, uT.
    pub field_tolerance_ut: f64,
}

impl HeadingCalibration {
    /// The offset to add to the raw (attitude-track) walking heading for the site-frame walking heading,
    /// given `d_rad`, the circular mean of `raw - device_heading_from_field_rad` over recent readings.
    pub fn offset_rad(&self, d_rad: f64) -> f64 {
        wrap_pi(self.rotation_rad - d_rad)
    }

    /// Whether a reading of total intensity `b_ut` is close enough to the site's typical field to trust its
    /// direction.
    pub fn trusts_field(&self, b_ut: f64) -> bool {
        b_ut.is_finite() && (b_ut - self.field_median_ut).abs() <= self.field_tolerance_ut
    }
}

/// How the calibration is learned (`[survey] heading_*`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingSettings {
    /// Links between consecutive truth points shorter than this are not used, metres.
    pub min_chord_m: f64,
    /// Links whose steps' headings spread more than this (circular standard deviation) were not walked
    /// straight and are not used, radians.
    pub max_turn_rad: f64,
    /// Fewest steps on a link.
    pub min_steps_count: usize,
    /// Steps whose field differs from the median by more than this share of it are left out (and readings
    /// beyond it are not trusted at run time).
    pub max_field_deviation_ratio: f64,
}

/// One step of a survey walk as the calibration sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompassStep {
    /// Time of the step, seconds.
    pub t_s: f64,
    /// Raw (attitude-track) walking heading over the step, radians.
    pub raw_heading_rad: f64,
    /// Circular mean of raw heading minus [`device_heading_from_field_rad`] over the step's readings,
    /// radians (NaN when it had none).
    pub d_rad: f64,
    /// Mean total intensity of the field over the step, uT (NaN when it had no reading).
    pub field_ut: f64,
}

/// Collects survey walks and learns the calibration from them.
#[derive(Clone, Debug, Default)]
pub struct HeadingCalibrationBuilder {
    /// (walk, residual, field) per usable step.
    residuals: Vec<(usize, f64, f64)>,
    links: usize,
    walks: usize,
}

/// Share of a circle's worth of spread at which the circular standard deviation of headings is computed.
fn circular_std_rad(angles: &[f64]) -> f64 {
    let n = angles.len() as f64;
    let (s, c) = angles.iter().fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    let r = (s.hypot(c) / n).clamp(1e-12, 1.0);
    (-2.0 * r.ln()).sqrt()
}

/// Robust centre and spread of angles on the circle: the circular mean, refined by the median of the
/// deviations from it; the spread is 1.4826 times the median absolute deviation about the centre.
fn robust_circular(angles: &mut [f64]) -> Option<(f64, f64)> {
    let mean = circular_mean_rad(angles.iter().copied())?;
    let mut dev: Vec<f64> = angles.iter().map(|a| wrap_pi(a - mean)).collect();
    let centre = wrap_pi(mean + median_in_place(&mut dev)?);
    for (d, a) in dev.iter_mut().zip(angles.iter()) {
        *d = wrap_pi(a - centre).abs();
    }
    Some((centre, 1.4826 * median_in_place(&mut dev)?))
}

impl HeadingCalibrationBuilder {
    /// One survey walk: its steps and truth points. Links between consecutive truth points that were walked
    /// straight and long enough contribute, per step, the truth chord's direction minus the step's magnetic
    /// walking heading.
    pub fn add_walk(&mut self, steps: &[CompassStep], truth: &[TruthPoint], s: &HeadingSettings) {
        let walk = self.walks;
        let before = self.residuals.len();
        for link in truth.windows(2) {
            let (a, b) = (link[0], link[1]);
            let chord_m = (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
            if a.floor != b.floor || chord_m < s.min_chord_m {
                continue;
            }
            let on: Vec<&CompassStep> = steps.iter().filter(|st| st.t_s > a.t_s && st.t_s <= b.t_s).collect();
            if on.len() < s.min_steps_count {
                continue;
            }
            let raw: Vec<f64> = on.iter().map(|st| st.raw_heading_rad).collect();
            if circular_std_rad(&raw) > s.max_turn_rad {
                continue;
            }
            let chord_rad = (b.x_m - a.x_m).atan2(b.y_m - a.y_m);
            let mut used = false;
            for st in on {
                if st.d_rad.is_finite() && st.field_ut.is_finite() {
                    self.residuals.push((walk, wrap_pi(chord_rad - (st.raw_heading_rad - st.d_rad)), st.field_ut));
                    used = true;
                }
            }
            self.links += used as usize;
        }
        self.walks += 1;
        if self.residuals.len() == before {
            self.walks -= 1;
        }
    }

    /// The calibration, when at least `min_steps` steps of undisturbed field remain.
    pub fn finish(&self, s: &HeadingSettings, min_steps: usize) -> Option<HeadingCalibration> {
        let mut fields: Vec<f64> = self.residuals.iter().map(|r| r.2).collect();
        let field_median_ut = median_in_place(&mut fields)?;
        let field_tolerance_ut = s.max_field_deviation_ratio * field_median_ut;
        let good: Vec<(usize, f64)> = self
            .residuals
            .iter()
            .filter(|r| (r.2 - field_median_ut).abs() <= field_tolerance_ut)
            .map(|r| (r.0, r.1))
            .collect();
        if good.len() < min_steps.max(1) {
            return None;
        }
        let mut all: Vec<f64> = good.iter().map(|g| g.1).collect();
        let (rotation_rad, sigma_rad) = robust_circular(&mut all)?;
        // One rotation per walk, then their spread about the site's.
        let walks: std::collections::BTreeSet<usize> = good.iter().map(|g| g.0).collect();
        let mut per_walk: Vec<f64> = walks
            .iter()
            .filter_map(|w| circular_mean_rad(good.iter().filter(|g| g.0 == *w).map(|g| g.1)))
            .map(|r| wrap_pi(r - rotation_rad).abs())
            .collect();
        let walk_sigma_rad = if per_walk.len() >= 2 { 1.4826 * median_in_place(&mut per_walk)? } else { sigma_rad };
        Some(HeadingCalibration {
            rotation_rad,
            sigma_rad,
            walk_sigma_rad,
            steps: good.len(),
            links: self.links,
            walks: walks.len(),
            field_median_ut,
            field_tolerance_ut,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::magnetic::synthetic::Rng;

    /// Attitude of a flat phone whose forward direction has heading `h` in the navigation frame.
    fn flat(h: f64) -> [f64; 4] {
        // A heading increase is a clockwise turn seen from above: a rotation of -h about up.
        [(h / 2.0).cos(), 0.0, 0.0, -(h / 2.0).sin()]
    }

    /// The field in the device frame of a flat phone at heading `h`, the field pointing to `north_rad`
    /// (clockwise from the navigation frame's north), 30 uT horizontal and 40 uT down.
    fn field(h: f64, north_rad: f64) -> [f64; 3] {
        // The field's direction relative to forward, clockwise.
        let rel = north_rad - h;
        [30.0 * rel.sin(), 30.0 * rel.cos(), -40.0]
    }

    #[test]
    fn the_compass_reads_the_heading_relative_to_the_field() {
        for (h, north) in [(0.0, 0.0), (1.0, 0.0), (-2.0, 0.5), (3.0, -1.0)] {
            let got = device_heading_from_field_rad(flat(h), field(h, north)).unwrap();
            assert!(wrap_pi(got - (h - north)).abs() < 1e-9, "h {h} north {north}: {got}");
        }
        assert_eq!(device_heading_from_field_rad(flat(0.0), [0.1, 0.1, -40.0]), None);
        assert_eq!(device_heading_from_field_rad(flat(0.0), [f64::NAN, 0.0, 0.0]), None);
    }

    fn settings() -> HeadingSettings {
        HeadingSettings {
            min_chord_m: 5.0,
            max_turn_rad: 15f64.to_radians(),
            min_steps_count: 5,
            max_field_deviation_ratio: 0.25,
        }
    }

    /// A survey walk of straight legs with a known rotation between magnetic and site north and the
    /// attitude track's own arbitrary origin; `noise` per step; a disturbed stretch with a wrong direction.
    fn walk(rotation: f64, origin: f64, noise: f64, seed: u64, b: &mut HeadingCalibrationBuilder) {
        let mut rng = Rng::new(seed);
        let legs = [(0.3, 20), (1.9, 15), (-2.5, 25)];
        let (mut x, mut y, mut t) = (0.0, 0.0, 0.0);
        let mut truth = vec![TruthPoint { t_s: 0.0, x_m: 0.0, y_m: 0.0, floor: 0 }];
        let mut steps = Vec::new();
        for (h_site, n) in legs {
            for k in 0..n {
                t += 0.5;
                x += 0.7 * f64::sin(h_site);
                y += 0.7 * f64::cos(h_site);
                let raw = h_site - origin + 0.01 * rng.normal();
                // Magnetic walking heading = site heading - rotation (+ noise); d = raw - that.
                let disturbed = k == 3;
                let mag_walk = h_site - rotation + noise * rng.normal() + if disturbed { 1.0 } else { 0.0 };
                let field_ut = if disturbed { 90.0 } else { 50.0 + rng.normal() };
                steps.push(CompassStep { t_s: t, raw_heading_rad: raw, d_rad: wrap_pi(raw - mag_walk), field_ut });
            }
            truth.push(TruthPoint { t_s: t, x_m: x, y_m: y, floor: 0 });
        }
        b.add_walk(&steps, &truth, &settings());
    }

    #[test]
    fn the_rotation_is_learned_from_straight_links_and_the_disturbed_field_left_out() {
        for (rotation, seed) in [(0.0, 1), (1.2, 2), (-2.9, 3), (3.1, 4)] {
            let mut b = HeadingCalibrationBuilder::default();
            for w in 0..4 {
                walk(rotation, 0.7 * w as f64 - 1.0, 0.1, seed * 10 + w, &mut b);
            }
            let c = b.finish(&settings(), 20).unwrap();
            assert!(wrap_pi(c.rotation_rad - rotation).abs() < 0.03, "{rotation}: {c:?}");
            assert!(c.sigma_rad > 0.05 && c.sigma_rad < 0.2, "{c:?}");
            assert_eq!((c.walks, c.links), (4, 12));
            assert!((c.field_median_ut - 50.0).abs() < 1.0 && c.trusts_field(55.0) && !c.trusts_field(90.0));
            assert_eq!(c.steps, 4 * (60 - 3), "the disturbed steps are left out");
            // The offset turns a raw heading into the site heading.
            let raw = 0.4;
            let d = wrap_pi(raw - (0.9 - rotation)); // walking at site heading 0.9
            assert!(wrap_pi(raw + c.offset_rad(d) - 0.9).abs() < 0.03);
        }
    }

    #[test]
    fn curved_or_short_links_teach_nothing() {
        let s = settings();
        let mut b = HeadingCalibrationBuilder::default();
        let truth = [
            TruthPoint { t_s: 0.0, x_m: 0.0, y_m: 0.0, floor: 0 },
            TruthPoint { t_s: 10.0, x_m: 3.0, y_m: 0.0, floor: 0 },
            TruthPoint { t_s: 20.0, x_m: 13.0, y_m: 0.0, floor: 0 },
        ];
        // A full turn on the long link.
        let steps: Vec<CompassStep> = (1..=40)
            .map(|k| CompassStep { t_s: k as f64 * 0.5, raw_heading_rad: k as f64 * 0.3, d_rad: 0.0, field_ut: 50.0 })
            .collect();
        b.add_walk(&steps, &truth, &s);
        assert_eq!(b.finish(&s, 1), None);
        assert_eq!(circular_mean_rad([0.5, f64::NAN]), Some(0.5));
        assert_eq!(circular_mean_rad(std::iter::empty()), None);
    }
}
