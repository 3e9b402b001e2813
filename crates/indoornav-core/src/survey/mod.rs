//! Site survey: walk-survey labelling of survey walks and building the [`SiteMap`] from them (thesis 4.2.1,
//! 5.2).
//!
//! A survey walk is a recording with a few truth points (waypoints, landmarks). [`label::label_walk`] gives
//! every moment between the first and the last truth point a position: between two truth points the
//! samples are placed by step count, with the path shaped by the walking heading and fitted onto both truth
//! points. [`walk::survey_walk`] turns one labelled walk into magnetic reference points along the path
//! (4-1..4-5) and WiFi reference points (one per scan, 5.2); [`SiteMapBuilder`] gathers the walks of a site,
//! numbers the access points and computes their statistics, and [`quality::survey_quality`] says how good
//! the result is (coverage, density, APs per scan, magnetic distinctiveness, thin areas).
//!
//! Everything here is pure: no I/O, deterministic, errors instead of panics.

pub mod label;
pub mod magrps;
pub mod prepare;
pub mod quality;
pub mod walk;
pub mod wifirps;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::validate::{check_count, check_range};

pub use label::{label_walk, Labelling, LinkMode, LinkReport, SurveyStep};
pub use prepare::survey_recording;
pub use quality::{survey_quality, SurveyQuality};
pub use walk::{survey_walk, MagFeatureSeries, WalkSurvey};
pub use wifirps::{walkable_space, weighted_ap_count, SiteMapBuilder};

/// `[survey]`: walk-survey labelling and site-map building.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveyConfig {
    /// Spacing of magnetic RPs interpolated between steps along the path, metres (thesis 4.4: 0.1 m).
    pub mag_rp_spacing_m: f64,
    /// Step length for the labelling residual when the step detector gives none, metres.
    pub default_step_length_m: f64,
    /// Longest time one step is taken to last, seconds: a cap on the walk's median step period, which is
    /// how long a step after a stop is taken to last.
    pub max_step_duration_s: f64,
    /// Straightness (net displacement / path length) at or above which a link is fitted by rotation and
    /// scale; below it the link keeps the PDR step length and spreads its closing error.
    pub min_link_straightness_ratio: f64,
    /// Links with fewer detected steps are placed by time interpolation.
    pub min_link_steps_count: usize,
    /// Longest magnetometer gap interpolated across, seconds.
    pub max_mag_gap_s: f64,
    /// Attitude epochs per second used to level the magnetometer, Hz.
    pub attitude_rate_hz: f64,
    /// Grid cell of the quality report, metres.
    pub quality_cell_m: f64,
    /// A cell is covered when an RP lies within this distance of its centre, metres.
    pub quality_coverage_radius_m: f64,
    /// Window of the magnetic distinctiveness figures, steps (thesis 4.4.1: 10).
    pub quality_window_steps: usize,
    /// Range of B over a window at or above which it counts as distinctive, Gauss (thesis 5.5.1: 0.1).
    pub quality_min_profile_range_gauss: f64,
    /// Compass: links between truth points shorter than this are not used, metres.
    pub heading_min_chord_m: f64,
    /// Compass: links whose step headings spread more than this were not walked straight, deg.
    pub heading_max_turn_deg: f64,
    /// Compass: fewest steps on a link.
    pub heading_min_steps_count: usize,
    /// Compass: steps whose field differs from the median by more than this share of it are left out.
    pub heading_max_field_deviation_ratio: f64,
    /// Compass: fewest steps in all for a calibration.
    pub heading_min_total_steps: usize,
    /// Walkable space: raster cell, metres.
    pub walkable_cell_m: f64,
    /// Walkable space: surveyed positions make the cells within this distance walkable, metres.
    pub walkable_buffer_m: f64,
}

impl SurveyConfig {
    /// Checks every key's range; the error names the dotted key.
    /// The compass settings.
    pub fn heading_settings(&self) -> crate::magnetic::heading::HeadingSettings {
        crate::magnetic::heading::HeadingSettings {
            min_chord_m: self.heading_min_chord_m,
            max_turn_rad: crate::units::deg_to_rad(self.heading_max_turn_deg),
            min_steps_count: self.heading_min_steps_count,
            max_field_deviation_ratio: self.heading_max_field_deviation_ratio,
        }
    }

    /// The walkable-space settings.
    pub fn walkable_settings(&self) -> crate::walkable::WalkableSettings {
        crate::walkable::WalkableSettings { cell_m: self.walkable_cell_m, buffer_m: self.walkable_buffer_m }
    }

    pub fn validate(&self) -> Result<()> {
        check_range("survey.mag_rp_spacing_m", self.mag_rp_spacing_m, 0.01, 10.0)?;
        check_range("survey.default_step_length_m", self.default_step_length_m, 0.1, 3.0)?;
        check_range("survey.max_step_duration_s", self.max_step_duration_s, 0.1, 10.0)?;
        check_range("survey.min_link_straightness_ratio", self.min_link_straightness_ratio, 0.0, 1.0)?;
        check_count("survey.min_link_steps_count", self.min_link_steps_count, 1, 1000)?;
        check_range("survey.max_mag_gap_s", self.max_mag_gap_s, 0.0, 60.0)?;
        check_range("survey.attitude_rate_hz", self.attitude_rate_hz, 1.0, 1000.0)?;
        check_range("survey.quality_cell_m", self.quality_cell_m, 0.1, 100.0)?;
        check_range("survey.quality_coverage_radius_m", self.quality_coverage_radius_m, 0.0, 100.0)?;
        check_count("survey.quality_window_steps", self.quality_window_steps, 2, 1000)?;
        check_range("survey.quality_min_profile_range_gauss", self.quality_min_profile_range_gauss, 0.0, 10.0)?;
        check_range("survey.heading_min_chord_m", self.heading_min_chord_m, 0.0, 1000.0)?;
        check_range("survey.heading_max_turn_deg", self.heading_max_turn_deg, 0.1, 180.0)?;
        check_count("survey.heading_min_steps_count", self.heading_min_steps_count, 1, 1000)?;
        check_range("survey.heading_max_field_deviation_ratio", self.heading_max_field_deviation_ratio, 0.0, 10.0)?;
        check_count("survey.heading_min_total_steps", self.heading_min_total_steps, 1, 1_000_000)?;
        check_range("survey.walkable_cell_m", self.walkable_cell_m, 0.05, 10.0)?;
        check_range("survey.walkable_buffer_m", self.walkable_buffer_m, 0.0, 100.0)?;
        Ok(())
    }
}

impl Default for SurveyConfig {
    /// The `[survey]` section of the compiled-in defaults.
    fn default() -> Self {
        crate::Config::default().survey
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::{TruthPoint, WifiObs, WifiScan};
    use crate::sitemap::ApFlag;
    use crate::Recording;

    /// A known field over the floor, microtesla: [B, B_D, B_H].
    fn field(x: f64, y: f64) -> [f64; 3] {
        let b = 48.0 + 6.0 * (0.31 * x).sin() * (0.17 * y).cos();
        let bd = 36.0 + 4.0 * (0.23 * y).sin();
        [b, bd, (b * b - bd * bd).sqrt()]
    }

    /// A walker going around a 12 m x 8 m rectangle clockwise from (2, 3), 0.6 m steps every 0.55 s,
    /// truth at the corners; magnetometer features at 50 Hz sampled from the known field at the true
    /// position; a WiFi scan every 2 s hearing two of three APs.
    fn rectangle_walk(name: &str, bssids: &[&str]) -> (Recording, Vec<SurveyStep>, MagFeatureSeries) {
        let corners: [[f64; 2]; 5] = [[2.0, 3.0], [2.0, 11.0], [14.0, 11.0], [14.0, 3.0], [2.0, 3.0]];
        let step_m = 0.6;
        let dt = 0.55;
        let mut rec = Recording::default();
        rec.meta.path = format!("/data/{name}.txt");
        rec.meta.site = "synthetic".into();
        rec.bssids = bssids.iter().map(|s| s.to_string()).collect();
        rec.ssids = vec![String::new(); bssids.len()];
        let mut steps = Vec::new();
        // True position as a function of time, piecewise over the legs.
        let mut knots_t = vec![0.0];
        let mut knots_p = vec![corners[0]];
        let mut t = 0.0;
        for leg in corners.windows(2) {
            let (a, b) = (leg[0], leg[1]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = (len / step_m).round() as usize;
            let heading = (b[0] - a[0]).atan2(b[1] - a[1]);
            for j in 1..=n {
                t += dt;
                let f = j as f64 / n as f64;
                knots_t.push(t);
                knots_p.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
                // Phone heading off by a constant 0.7 rad, PDR length 10 % short.
                steps.push(SurveyStep { t_s: t, heading_rad: heading + 0.7, length_m: 0.9 * len / n as f64 });
            }
            rec.truth.push(TruthPoint { t_s: knots_t[knots_t.len() - 1 - n], x_m: a[0], y_m: a[1], floor: 0 });
        }
        rec.truth.push(TruthPoint { t_s: t, x_m: corners[4][0], y_m: corners[4][1], floor: 0 });
        let pos = |tt: f64| {
            let k = knots_t.partition_point(|x| *x <= tt).clamp(1, knots_t.len() - 1);
            let w = ((tt - knots_t[k - 1]) / (knots_t[k] - knots_t[k - 1])).clamp(0.0, 1.0);
            let (a, b) = (knots_p[k - 1], knots_p[k]);
            [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
        };
        let mut mag = MagFeatureSeries::default();
        for i in 0..=((t * 50.0).ceil() as usize + 1) {
            let tt = i as f64 / 50.0;
            let p = pos(tt);
            mag.t_s.push(tt);
            mag.feat_ut.push(field(p[0], p[1]));
        }
        let mut k = 0;
        let mut ts = 1.0;
        while ts < t {
            let obs = (0..bssids.len() as u32)
                .filter(|i| (*i as usize + k) % 3 != 0)
                .map(|i| WifiObs {
                    ap: i,
                    rss_dbm: -50.0 - 10.0 * i as f64 - k as f64 % 5.0,
                    freq_mhz: 2437.0,
                    last_seen_s: None,
                })
                .collect();
            rec.wifi.push(WifiScan { t_s: ts, obs });
            ts += 2.0;
            k += 1;
        }
        (rec, steps, mag)
    }

    #[test]
    fn a_synthetic_site_gives_the_known_field_back_at_every_rp() {
        let config = crate::Config::default();
        let (rec, steps, mag) =
            rectangle_walk("rect", &["aa:00:00:00:00:01", "aa:00:00:00:00:02", "aa:00:00:00:00:03"]);
        let w = survey_walk(&rec, &steps, Some(&mag), &config).unwrap();
        assert!(w.labelling.links.iter().all(|l| l.mode == LinkMode::Similarity));
        // PDR is 10 % short on 8 m and 12 m legs: residuals 0.8 m and 1.2 m.
        for l in &w.labelling.links {
            assert!((l.residual_m - 0.1 * l.truth_distance_m).abs() < 1e-6, "{l:?}");
        }
        let mut b = SiteMapBuilder::new(&config);
        b.add_walk(w).unwrap();
        let map = b.finish(false);
        assert_eq!(map.mag_paths.len(), 1);
        let rps = &map.mag_paths[0].rps;
        // 40 m around the rectangle, RPs at most 0.1 m apart (8 m legs have 0.615 m steps cut in 7).
        let gaps: Vec<f64> = rps.windows(2).map(|w| w[1].s_m - w[0].s_m).collect();
        assert!(gaps.iter().all(|g| *g > 0.08 && *g <= 0.1 + 1e-9), "{:?}", gaps.iter().fold(0.0f64, |a, b| a.max(*b)));
        assert_eq!(rps.len(), 2 * 13 * 7 + 2 * 20 * 6 + 1);
        assert_eq!(rps.iter().filter(|r| r.at_step).count(), 66);
        let worst = rps
            .iter()
            .map(|r| {
                let f = field(r.x_m, r.y_m);
                (r.b_ut - f[0]).abs().max((r.b_d_ut - f[1]).abs()).max((r.b_h_ut - f[2]).abs())
            })
            .fold(0.0, f64::max);
        // The features are interpolated in time from 50 Hz samples of a smooth field.
        assert!(worst < 0.02, "worst feature error {worst} uT");
        assert!((rps.last().unwrap().s_m - 40.0).abs() < 1e-6);
        assert_eq!(map.floors, vec![0]);
        assert_eq!(map.wifi_rps.len(), rec.wifi.len());
    }

    #[test]
    fn walks_share_ap_indices_and_statistics() {
        let mut config = crate::Config::default();
        config.aps.min_observations_count = 12;
        let (r1, s1, m1) = rectangle_walk("one", &["aa:00:00:00:00:01", "aa:00:00:00:00:02", "aa:00:00:00:00:03"]);
        let (r2, s2, m2) = rectangle_walk("two", &["aa:00:00:00:00:03", "bb:00:00:00:00:09"]);
        let mut b = SiteMapBuilder::new(&config);
        b.add_walk(survey_walk(&r1, &s1, Some(&m1), &config).unwrap()).unwrap();
        b.add_walk(survey_walk(&r2, &s2, Some(&m2), &config).unwrap()).unwrap();
        let unlocalised = b.clone().finish(false);
        let map = b.finish(true);
        let bssids: Vec<&str> = map.aps.iter().map(|a| a.bssid.as_str()).collect();
        assert_eq!(bssids, ["aa:00:00:00:00:02", "aa:00:00:00:00:03", "aa:00:00:00:00:01", "bb:00:00:00:00:09"]);
        // Every RSS entry points at the AP with that BSSID.
        let counted: Vec<usize> = (0..map.aps.len())
            .map(|i| map.wifi_rps.iter().filter(|r| r.rss.iter().any(|e| e.0 == i as u32)).count())
            .collect();
        for (i, (ap, plain)) in map.aps.iter().zip(&unlocalised.aps).enumerate() {
            assert_eq!(ap.observations, counted[i]);
            assert_eq!(plain.observations, counted[i]);
            assert!(plain.rss_mean_dbm < -40.0 && plain.importance_db > 0.0);
            assert_eq!(plain.importance_db, ap.importance_db, "one importance definition");
            if ap.observations < 12 {
                assert_eq!(ap.flag, Some(ApFlag::TooFewObservations), "{}", ap.bssid);
                assert_eq!(plain.flag, Some(ApFlag::TooFewObservations));
            } else {
                assert!(ap.flag.is_some(), "localization gives every AP a flag");
                assert_eq!(plain.flag, None, "not attempted");
            }
            assert!(plain.estimate.is_none());
        }
        assert!(map.wifi_rps.iter().all(|r| r.rss.windows(2).all(|w| w[0].0 < w[1].0)));
        assert_eq!(map.walks.len(), 2);
        assert_eq!(map.walks[1].name, "two");
    }

    #[test]
    fn walks_from_another_site_are_refused() {
        let config = crate::Config::default();
        let (r1, s1, m1) = rectangle_walk("one", &["aa:00:00:00:00:01"]);
        let (mut r2, s2, m2) = rectangle_walk("two", &["aa:00:00:00:00:01"]);
        r2.meta.site = "elsewhere".into();
        let mut b = SiteMapBuilder::new(&config);
        b.add_walk(survey_walk(&r1, &s1, Some(&m1), &config).unwrap()).unwrap();
        let e = b.add_walk(survey_walk(&r2, &s2, Some(&m2), &config).unwrap()).unwrap_err();
        assert!(e.to_string().contains("elsewhere") && e.to_string().contains("two"), "{e}");
        // Same site, but a frame with another origin.
        let (mut r3, s3, m3) = rectangle_walk("three", &["aa:00:00:00:00:01"]);
        r3.meta.frame.origin_lat_deg = Some(49.0);
        r3.meta.frame.origin_lon_deg = Some(11.0);
        let e = b.add_walk(survey_walk(&r3, &s3, Some(&m3), &config).unwrap()).unwrap_err();
        assert!(e.to_string().contains("origin"), "{e}");
        // A different description with the same origin is fine.
        let (mut r4, s4, m4) = rectangle_walk("four", &["aa:00:00:00:00:01"]);
        r4.meta.frame.description = "plan frame, floor F3".into();
        b.add_walk(survey_walk(&r4, &s4, Some(&m4), &config).unwrap()).unwrap();
        assert_eq!(b.walk_count(), 2);
    }
}
