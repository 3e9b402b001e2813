//! A site map built and read back in Rust alone (no Python) from the real survey walks in `../shared/data`
//! (skipped with a message when absent): read the logs, survey every walk, write the map, read it back.

mod common;

use common::shared_data;

use indoornav_core::survey::{survey_recording, SiteMapBuilder};
use indoornav_core::Config;
use indoornav_io::{list_logs, read_recording, read_site_map, write_site_map, ReadOptions};

#[test]
fn the_ipin_site_map_is_built_and_read_back_without_python() {
    let Some(root) = shared_data() else { return };
    let config = Config::default();
    let mut b = SiteMapBuilder::new(&config);
    let logs = list_logs(&root.join("ipin2023-floor0")).unwrap();
    assert_eq!(logs.len(), 20);
    for p in &logs {
        let rec = read_recording(p, &ReadOptions::default()).unwrap();
        let w = survey_recording(&rec, &config, None).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(w.labelling.residual_rms_m.is_finite() && w.labelling.residual_rms_m < 5.0, "{}", w.walk.name);
        b.add_walk(w).unwrap();
    }
    let map = b.finish(true);
    assert_eq!(map.walks.len(), 20);
    assert!(map.mag_rp_count() > 18_000 && map.wifi_rps.len() > 850, "{} {}", map.mag_rp_count(), map.wifi_rps.len());
    assert!(map.aps.iter().all(|a| a.flag.is_some()), "AP localization gives every AP a flag");
    let dir = std::env::temp_dir().join(format!("indoornav-sitemap-real-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ipin.db");
    write_site_map(&path, &map).unwrap();
    let back = read_site_map(&path).unwrap();
    assert_eq!(back, map);
    std::fs::remove_dir_all(&dir).unwrap();
}
