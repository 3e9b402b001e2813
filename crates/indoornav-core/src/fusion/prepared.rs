//! A site map prepared for positioning: the radio map (WiFi RPs indexed by AP, the AP models), the
//! magnetic index (paths resampled in both directions with a grid), the walkable space and the site's
//! compass, built once per site map and shared, read-only, by every walk positioned against it.

use super::particle::ParticleConfig;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::magnetic::errmodel::{learn_mag_error_models, MagErrorModel};
use crate::magnetic::heading::HeadingCalibration;
use crate::magnetic::{MagIndex, MagneticConfig, SearchArea};
use crate::sitemap::SiteMap;
use crate::walkable::WalkableSpace;
use crate::wifi::calibration::{calibrate_likelihood, LikelihoodCalibration};
use crate::wifi::errmodel::learn_error_model;
use crate::wifi::{RadioMap, WifiConfig, UNKNOWN_AP};

/// The radio map and the magnetic index of one site map.
#[derive(Clone, Debug)]
pub struct PreparedMap {
    radio: RadioMap,
    mag: MagIndex,
    floors: Vec<i32>,
    walkable: WalkableSpace,
    heading: Option<HeadingCalibration>,
    storey_height_m: Option<f64>,
    likelihood: Option<LikelihoodCalibration>,
    mag_error: Vec<MagErrorModel>,
    site: String,
    wifi_cfg: WifiConfig,
    mag_cfg: MagneticConfig,
    particle_cfg: ParticleConfig,
    notes: Vec<String>,
}

impl PreparedMap {
    /// Prepares `site` with the `[wifi]` and `[magnetic]` settings of `cfg` (an engine run with other
    /// settings refuses the map, as the radio map's threshold and the index's spacing depend on them).
    pub fn new(site: &SiteMap, cfg: &Config) -> Result<PreparedMap> {
        let mut radio = RadioMap::from_site_map(site, &cfg.wifi)?;
        // A map from before the error model (schema 2), or learned for another WiFi method: learn it from
        // the map's own RPs now (the same survey gives the same table); without one the fusion keeps
        // `fusion.wifi_sigma_m`.
        let method = cfg.fusion.wifi_method()?;
        if !radio.error_model().is_some_and(|m| m.applies_to(method)) {
            radio.set_error_model(learn_error_model(site, &cfg.wifi, method)?);
        }
        let mag = MagIndex::build(site, &cfg.magnetic)?;
        // How wrong the survey's own magnetic fixes are on each floor, in structure 2's search circle.
        let mag_error = if mag.point_count() > 0 {
            learn_mag_error_models(site, &cfg.magnetic, cfg.magnetic.dr_search_radius_m)?
        } else {
            Vec::new()
        };
        let walk_of_rp: Vec<u32> = site.wifi_rps.iter().map(|r| r.walk).collect();
        let likelihood = calibrate_likelihood(&radio, &walk_of_rp, &cfg.particle.likelihood_reading(), 800);
        let mut floors = site.floors.clone();
        floors.extend(site.wifi_rps.iter().map(|r| r.floor));
        floors.extend(site.mag_paths.iter().map(|p| p.floor));
        floors.sort_unstable();
        floors.dedup();
        let mut notes = Vec::new();
        if radio.rp_count() < 2 {
            notes.push(format!("the site map has {} WiFi RP(s): WiFi fixes are not possible", radio.rp_count()));
        }
        if mag.point_count() == 0 {
            notes.push("the site map has no magnetic RPs: magnetic matching is not possible".into());
        }
        Ok(PreparedMap {
            radio,
            mag,
            floors,
            walkable: site.walkable.clone(),
            heading: site.heading,
            storey_height_m: site.storey_height_m,
            likelihood,
            mag_error,
            site: site.site.clone(),
            wifi_cfg: cfg.wifi.clone(),
            mag_cfg: cfg.magnetic.clone(),
            particle_cfg: cfg.particle.clone(),
            notes,
        })
    }

    /// A map with nothing in it, for strategies that need none (`dr` with a known start).
    pub fn empty(cfg: &Config) -> Result<PreparedMap> {
        PreparedMap::new(&SiteMap::default(), cfg)
    }

    /// The radio map.
    pub fn radio(&self) -> &RadioMap {
        &self.radio
    }

    /// The magnetic index.
    pub fn mag(&self) -> &MagIndex {
        &self.mag
    }

    /// Where a walker can be, per floor (empty for a map without survey paths).
    pub fn walkable(&self) -> &WalkableSpace {
        &self.walkable
    }

    /// The storey height the survey's barometers measured, metres (`None`: no survey walk with a barometer
    /// changed floor).
    pub fn storey_height_m(&self) -> Option<f64> {
        self.storey_height_m
    }

    /// The rotation between magnetic and site headings, when the survey learned one.
    pub fn heading(&self) -> Option<&HeadingCalibration> {
        self.heading.as_ref()
    }

    /// The WiFi likelihood's width on this site, learned from its survey (leave one walk out).
    pub fn likelihood_calibration(&self) -> Option<&LikelihoodCalibration> {
        self.likelihood.as_ref()
    }

    /// How wrong the survey's own magnetic fixes were on `floor` (leave one walk out inside the survey),
    /// when it had enough walks and matches there.
    pub fn mag_error_model(&self, floor: i32) -> Option<&MagErrorModel> {
        self.mag_error.iter().find(|m| m.floor == floor)
    }

    /// Site name of the map.
    pub fn site(&self) -> &str {
        &self.site
    }

    /// Floors present in the map.
    pub fn floors(&self) -> &[i32] {
        &self.floors
    }

    /// What the map cannot do (no WiFi RPs, no magnetic RPs), in plain words.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// AP index of a BSSID in the radio map, [`UNKNOWN_AP`] when the map does not have it.
    pub fn ap_index(&self, bssid: &str) -> u32 {
        self.radio.ap_index(bssid).unwrap_or(UNKNOWN_AP)
    }

    /// AP indices of the BSSIDs of a recording (`Recording::bssids` order), [`UNKNOWN_AP`] where unknown.
    pub fn index_names(&self, bssids: &[String]) -> Vec<u32> {
        self.radio.index_names(bssids)
    }

    /// Refuses an engine configuration whose `[wifi]`, `[magnetic]` or `[particle]` section differs from the
    /// one the map was prepared with.
    pub fn check_config(&self, cfg: &Config) -> Result<()> {
        if cfg.wifi != self.wifi_cfg {
            return Err(Error::invalid(
                "prepared map",
                "it was prepared with another [wifi] configuration than the engine's; prepare it again",
            ));
        }
        if cfg.magnetic != self.mag_cfg {
            return Err(Error::invalid(
                "prepared map",
                "it was prepared with another [magnetic] configuration than the engine's; prepare it again",
            ));
        }
        // Keeping the particles' past for the smoother changes nothing the map prepared.
        let particle = ParticleConfig { enable_smoothing: self.particle_cfg.enable_smoothing, ..cfg.particle.clone() };
        if particle != self.particle_cfg {
            return Err(Error::invalid(
                "prepared map",
                "it was prepared with another [particle] configuration than the engine's; prepare it again",
            ));
        }
        Ok(())
    }

    /// Whether some reference point (WiFi RP on `floor`, or magnetic point) lies within `radius_m` of
    /// (x, y). A map without any RP has no mapped area: always false.
    pub fn is_mapped_near(&self, x_m: f64, y_m: f64, floor: i32, radius_m: f64, scratch: &mut Vec<u32>) -> bool {
        if !(x_m.is_finite() && y_m.is_finite()) {
            return false;
        }
        if self.radio.nearest_rp(x_m, y_m, floor, radius_m).is_some() {
            return true;
        }
        let mut area = SearchArea::circle(x_m, y_m, radius_m);
        if self.floors.len() > 1 {
            area = area.on_floor(floor);
        }
        self.mag.points_in(&area, scratch);
        !scratch.is_empty()
    }

    /// True when the map has any reference point at all.
    pub fn has_rps(&self) -> bool {
        self.radio.rp_count() > 0 || self.mag.point_count() > 0
    }
}
