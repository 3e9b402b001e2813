//! WiFi reference points and access points of a site map (thesis 5.2, 5.2.1, 5.5.1).
//!
//! [`SiteMapBuilder`] collects surveyed walks: it keeps their magnetic paths, turns every labelled scan into
//! a WiFi RP, gives each BSSID one site-wide AP index (in order of first appearance, so the result depends
//! only on the order of the walks) and keeps per-AP statistics: how many RPs heard it, its mean RSS, and
//! its importance (5-7 read as the spread of its RSS over the map, as the wifi module computes it). AP
//! localization itself (5.2.1, 5-1..5-6) is the wifi module's.

use std::collections::{BTreeSet, HashMap};

use crate::config::Config;
use crate::error::{Error, Result};
use crate::magnetic::heading::HeadingCalibrationBuilder;
use crate::sitemap::{ApFlag, ApRecord, FloorTransition, MagPath, SiteMap, WifiRp};
use crate::survey::walk::WalkSurvey;
use crate::survey::SurveyConfig;
use crate::walkable::{build_floor, PlanPolygon, WalkableSettings, WalkableSpace};
use crate::wifi::aploc::{ap_importance_db, localize_site_map_aps};
use crate::wifi::errmodel::learn_error_model;
use crate::wifi::{ApsConfig, WifiConfig, WifiMethod};

/// Weight of one RSS in the weighted AP count of thesis 5.5.1 (fig. 5-12): 1 above -60 dBm, 0.75 from -70
/// to -60, 0.5 from -85 to -70, 0 below -85. The thesis leaves the band edges open; here -60 and -70 belong
/// to the weaker band and -85 still counts (positioning keeps RSS down to -85 dBm).
pub fn rss_weight(rss_dbm: f64) -> f64 {
    if rss_dbm > -60.0 {
        1.0
    } else if rss_dbm > -70.0 {
        0.75
    } else if rss_dbm >= -85.0 {
        0.5
    } else {
        0.0
    }
}

/// Weighted AP count of one scan (thesis 5.5.1): the sum of [`rss_weight`] over its APs.
pub fn weighted_ap_count(rss_dbm: impl IntoIterator<Item = f64>) -> f64 {
    rss_dbm.into_iter().map(rss_weight).sum()
}

/// Gathers surveyed walks into a [`SiteMap`].
#[derive(Clone, Debug)]
pub struct SiteMapBuilder {
    aps_cfg: ApsConfig,
    survey_cfg: SurveyConfig,
    missing_rss_dbm: f64,
    wifi_cfg: WifiConfig,
    wifi_method: Option<WifiMethod>,
    map: SiteMap,
    ap_index: HashMap<String, u32>,
    floors: BTreeSet<i32>,
    compass: HeadingCalibrationBuilder,
}

impl SiteMapBuilder {
    /// An empty builder; the map records `config` (as TOML) and this software's version.
    pub fn new(config: &Config) -> Self {
        let map = SiteMap {
            config_toml: config.to_toml(),
            software_version: crate::VERSION.to_string(),
            ..SiteMap::default()
        };
        SiteMapBuilder {
            aps_cfg: config.aps.clone(),
            survey_cfg: config.survey.clone(),
            missing_rss_dbm: config.wifi.missing_rss_dbm,
            wifi_cfg: config.wifi.clone(),
            wifi_method: config.fusion.wifi_method().ok(),
            map,
            ap_index: HashMap::new(),
            floors: BTreeSet::new(),
            compass: HeadingCalibrationBuilder::default(),
        }
    }

    /// Adds the closed polygons of a floor plan (site frame), for the walkable space; the polygons of a
    /// floor that already has some are not added again (every walk of a floor brings the same plan).
    pub fn add_plan_polygons(&mut self, polygons: Vec<PlanPolygon>) {
        let have: BTreeSet<i32> = self.map.plan_polygons.iter().map(|p| p.floor).collect();
        self.map.plan_polygons.extend(polygons.into_iter().filter(|p| !have.contains(&p.floor)));
    }

    /// Whether the map has plan polygons for `floor`.
    pub fn has_plan(&self, floor: i32) -> bool {
        self.map.plan_polygons.iter().any(|p| p.floor == floor)
    }

    /// Number of walks added so far.
    pub fn walk_count(&self) -> usize {
        self.map.walks.len()
    }

    /// Adds one walk. Walks from another site, or in a site frame with another origin, are refused: their
    /// coordinates would not be comparable.
    pub fn add_walk(&mut self, w: WalkSurvey) -> Result<()> {
        let what = format!("walk `{}`", w.walk.name);
        if self.map.walks.is_empty() {
            self.map.site = w.site.clone();
            self.map.frame = w.frame.clone();
        } else {
            if !w.site.is_empty() && !self.map.site.is_empty() && w.site != self.map.site {
                return Err(Error::invalid(
                    what,
                    format!("is from site `{}` but the map is for site `{}`", w.site, self.map.site),
                ));
            }
            if self.map.site.is_empty() {
                self.map.site = w.site.clone();
            }
            // Frames are the same when their origins are: descriptions may differ per floor (Microsoft
            // floor plans name their floor) without moving any coordinate.
            if w.frame.origin_lat_deg != self.map.frame.origin_lat_deg
                || w.frame.origin_lon_deg != self.map.frame.origin_lon_deg
            {
                return Err(Error::invalid(
                    what,
                    format!(
                        "uses a site frame with origin ({:?}, {:?}) but the map's origin is ({:?}, {:?}): \
                         coordinates would not be comparable",
                        w.frame.origin_lat_deg,
                        w.frame.origin_lon_deg,
                        self.map.frame.origin_lat_deg,
                        self.map.frame.origin_lon_deg
                    ),
                ));
            }
        }
        if self.map.floor_plan.is_none() {
            self.map.floor_plan = w.floor_plan.clone();
        }
        let walk = self.map.walks.len() as u32;
        for seg in &w.labelling.segments {
            self.floors.insert(seg.floor);
        }
        self.compass.add_walk(&w.compass, &w.truth, &self.survey_cfg.heading_settings());
        for (floor, rps) in w.mag_paths {
            self.map.mag_paths.push(MagPath { walk, floor, rps });
        }
        self.map.floor_transitions.extend(w.floor_transitions.iter().map(|t| FloorTransition { walk, ..*t }));
        // Walk-local AP index -> site AP index, created on first sight.
        let mut local_to_site: Vec<Option<u32>> = vec![None; w.bssids.len()];
        for scan in &w.scans {
            let mut rss = Vec::with_capacity(scan.rss.len());
            for &(local, value) in &scan.rss {
                let Some(slot) = local_to_site.get_mut(local as usize) else { continue };
                let site_ap = match slot {
                    Some(i) => *i,
                    None => {
                        let bssid = &w.bssids[local as usize];
                        let i = match self.ap_index.get(bssid) {
                            Some(i) => *i,
                            None => {
                                let i = self.map.aps.len() as u32;
                                self.ap_index.insert(bssid.clone(), i);
                                self.map.aps.push(ApRecord {
                                    bssid: bssid.clone(),
                                    ssid: w.ssids.get(local as usize).cloned().unwrap_or_default(),
                                    ..ApRecord::default()
                                });
                                i
                            }
                        };
                        *slot = Some(i);
                        i
                    }
                };
                let ap = &mut self.map.aps[site_ap as usize];
                if ap.freq_mhz == 0.0 {
                    ap.freq_mhz = w.freqs_mhz.get(local as usize).copied().unwrap_or(0.0);
                }
                if ap.ssid.is_empty() {
                    ap.ssid = w.ssids.get(local as usize).cloned().unwrap_or_default();
                }
                rss.push((site_ap, value));
            }
            rss.sort_by_key(|e| e.0);
            self.map.wifi_rps.push(WifiRp {
                walk,
                t_s: scan.t_s,
                x_m: scan.x_m,
                y_m: scan.y_m,
                floor: scan.floor,
                rss,
            });
        }
        self.map.walks.push(w.walk);
        Ok(())
    }

    /// Finishes the map: AP statistics (observations, mean RSS, importance as the wifi module defines it)
    /// and, with `localize_aps`, each AP's position and path-loss model from the wifi module's AP
    /// localization (5.2.1, `[aps]`), or the flag saying why there is none. Without localization, APs heard
    /// at fewer than `aps.min_observations_count` RPs are flagged and the others keep no estimate and no
    /// flag (not attempted).
    pub fn finish(mut self, localize_aps: bool) -> SiteMap {
        let rp_count = self.map.wifi_rps.len();
        let mut heard: Vec<Vec<f64>> = vec![Vec::new(); self.map.aps.len()];
        for rp in &self.map.wifi_rps {
            for &(ap, rss) in &rp.rss {
                heard[ap as usize].push(rss);
            }
        }
        for (ap, rss) in self.map.aps.iter_mut().zip(&heard) {
            ap.observations = rss.len();
            ap.rss_mean_dbm = if rss.is_empty() { f64::NAN } else { rss.iter().sum::<f64>() / rss.len() as f64 };
            ap.importance_db = ap_importance_db(rss, rp_count, self.missing_rss_dbm);
            ap.estimate = None;
            ap.flag = (ap.observations < self.aps_cfg.min_observations_count).then_some(ApFlag::TooFewObservations);
        }
        self.floors.extend(self.map.plan_polygons.iter().map(|p| p.floor));
        self.map.floors = self.floors.into_iter().collect();
        if localize_aps {
            localize_site_map_aps(&mut self.map, &self.aps_cfg, self.missing_rss_dbm);
        }
        let s = &self.survey_cfg;
        self.map.heading = self.compass.finish(&s.heading_settings(), s.heading_min_total_steps);
        self.map.walkable = walkable_space(&self.map, &s.walkable_settings());
        self.map.storey_height_m = storey_height_m(&self.map.floor_transitions);
        // The sigma of the fusion's WiFi fixes, learned from this survey (none: too few walks or scans).
        self.map.wifi_error_model =
            self.wifi_method.and_then(|m| learn_error_model(&self.map, &self.wifi_cfg, m).ok().flatten());
        self.map
    }
}

/// The storey height the survey's barometers measured: the median over the floor transitions they saw of
/// altitude change per floor of difference (`None`: no transition with a barometric change).
pub fn storey_height_m(transitions: &[FloorTransition]) -> Option<f64> {
    let mut per_floor: Vec<f64> = transitions
        .iter()
        .filter_map(|t| {
            let df = (t.floor_to - t.floor_from) as f64;
            let dh = t.altitude_change_m?;
            (df != 0.0 && dh.signum() == df.signum()).then_some(dh / df)
        })
        .collect();
    crate::stats::median_in_place(&mut per_floor)
}

/// The walkable space of every floor of `map`: its magnetic RPs (every surveyed position, 0.1 m apart) and
/// its WiFi RPs, with its plan polygons. A floor with nothing to build from gets no raster.
pub fn walkable_space(map: &SiteMap, s: &WalkableSettings) -> WalkableSpace {
    let mut floors = Vec::new();
    for &floor in &map.floors {
        let mut pts: Vec<[f64; 2]> = Vec::new();
        for p in map.mag_paths.iter().filter(|p| p.floor == floor) {
            pts.extend(p.rps.iter().map(|r| [r.x_m, r.y_m]));
        }
        pts.extend(map.wifi_rps.iter().filter(|r| r.floor == floor).map(|r| [r.x_m, r.y_m]));
        if let Ok(g) = build_floor(floor, &pts, &map.plan_polygons, s) {
            floors.push(g);
        }
    }
    WalkableSpace { floors }
}

#[cfg(test)]
mod floor_tests {
    use super::*;
    use crate::recording::TruthPoint;
    use crate::survey::label::label_walk;

    fn tr(floor_from: i32, floor_to: i32, dh: Option<f64>) -> FloorTransition {
        FloorTransition { floor_from, floor_to, altitude_change_m: dh, ..FloorTransition::default() }
    }

    #[test]
    fn the_storey_height_is_the_median_step_per_floor_and_ignores_steps_of_the_wrong_sign() {
        assert_eq!(storey_height_m(&[]), None);
        assert_eq!(storey_height_m(&[tr(0, 1, None)]), None, "no barometer");
        let t = [tr(0, 2, Some(8.2)), tr(2, 1, Some(-3.9)), tr(1, 0, Some(-4.1)), tr(0, 1, Some(-4.0))];
        // 4.1, 3.9, 4.1 per floor; the down step on the way up is not a measurement.
        assert_eq!(storey_height_m(&t), Some(4.1));
    }

    #[test]
    fn a_survey_walk_that_changes_floor_leaves_its_transition_in_the_map() {
        let tp = |t_s: f64, x_m: f64, y_m: f64, floor: i32| TruthPoint { t_s, x_m, y_m, floor };
        let truth = [tp(0.0, 0.0, 0.0, 0), tp(10.0, 10.0, 0.0, 0), tp(20.0, 11.0, 1.0, 1), tp(30.0, 0.0, 1.0, 1)];
        let cfg = Config::default();
        let lab = label_walk("stairs", &truth, &[], &cfg.survey).unwrap();
        let t = crate::survey::walk::transitions_of(&lab, &truth);
        assert_eq!(t.len(), 1);
        assert_eq!((t[0].floor_from, t[0].floor_to, t[0].t_from_s, t[0].t_to_s), (0, 1, 10.0, 20.0));
        assert_eq!((t[0].from_xy_m, t[0].to_xy_m), ([10.0, 0.0], [11.0, 1.0]));
        assert_eq!(t[0].altitude_change_m, None);
    }
}
