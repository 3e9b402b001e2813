//! Site maps: opened from a file or from bytes, prepared for an engine's configuration on first use and
//! kept (an app usually runs every walk with one configuration).

use std::collections::HashMap;
use std::ffi::CString;
use std::path::Path;
use std::sync::{Arc, Mutex};

use indoornav_core::fusion::{ParticleConfig, PreparedMap};
use indoornav_core::magnetic::MagneticConfig;
use indoornav_core::sitemap::SiteMap;
use indoornav_core::wifi::WifiConfig;
use indoornav_core::Config;

use crate::status::Res;
use crate::types::{c_string, indoornav_site_map_info};

/// A map prepared for one `[wifi]`, `[magnetic]` and `[particle]` configuration, with its BSSID lookup.
pub(crate) struct Prepared {
    pub map: Arc<PreparedMap>,
    wifi: WifiConfig,
    magnetic: MagneticConfig,
    particle: ParticleConfig,
    /// BSSID -> AP index of the radio map (the first AP of that name, as `PreparedMap::ap_index`).
    pub aps: HashMap<String, u32>,
}

impl Prepared {
    fn new(map: PreparedMap, cfg: &Config) -> Prepared {
        let mut aps = HashMap::with_capacity(map.radio().ap_count());
        for (i, name) in map.radio().ap_names().iter().enumerate() {
            aps.entry(name.clone()).or_insert(i as u32);
        }
        Prepared {
            map: Arc::new(map),
            wifi: cfg.wifi.clone(),
            magnetic: cfg.magnetic.clone(),
            particle: cfg.particle.clone(),
            aps,
        }
    }

    /// No map at all (strategies that need none, `dr` from a known start).
    pub fn empty(cfg: &Config) -> Res<Prepared> {
        Ok(Prepared::new(PreparedMap::empty(cfg)?, cfg))
    }
}

pub(crate) struct MapObj {
    site: SiteMap,
    name: CString,
    prepared: Mutex<Vec<Arc<Prepared>>>,
}

impl MapObj {
    pub fn open(path: &Path) -> Res<MapObj> {
        Ok(MapObj::from_site(indoornav_io::read_site_map(path)?))
    }

    pub fn from_bytes(bytes: &[u8]) -> Res<MapObj> {
        Ok(MapObj::from_site(indoornav_io::read_site_map_bytes(Path::new("<site-map bytes>"), bytes)?))
    }

    fn from_site(site: SiteMap) -> MapObj {
        MapObj { name: c_string(&site.site), site, prepared: Mutex::new(Vec::new()) }
    }

    /// The map prepared for `cfg`: made once per distinct `[wifi]` / `[magnetic]` / `[particle]` sections
    /// (the engine refuses a map prepared with other ones).
    pub fn prepared(&self, cfg: &Config) -> Res<Arc<Prepared>> {
        // Preparing never panics with the lock held in a way that leaves the list inconsistent (a push is
        // the only change), so a poisoned lock is taken as it is.
        let mut cache = self.prepared.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) =
            cache.iter().find(|p| p.wifi == cfg.wifi && p.magnetic == cfg.magnetic && p.particle == cfg.particle)
        {
            return Ok(p.clone());
        }
        let p = Arc::new(Prepared::new(PreparedMap::new(&self.site, cfg)?, cfg));
        cache.push(p.clone());
        Ok(p)
    }

    pub fn info(&self) -> indoornav_site_map_info {
        indoornav_site_map_info {
            struct_size: 0,
            floor_count: self.site.floors.len() as u32,
            ap_count: self.site.aps.len() as u64,
            wifi_rp_count: self.site.wifi_rps.len() as u64,
            mag_rp_count: self.site.mag_rp_count() as u64,
            name: self.name.as_ptr(),
        }
    }
}
