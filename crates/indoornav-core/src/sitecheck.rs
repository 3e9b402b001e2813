//! Does a site map belong to a log? (issue 18, defect 2)
//!
//! Positioning a walk against the map of another building gives fixes that all fail, or worse, a plausible
//! track in the wrong place, with nothing to say so. Before a run, [`check_map_fits`] compares what the log
//! says about itself with what the map was built from:
//!
//! - the site: both name one (the Microsoft `SiteID`, the IPIN building) and the names differ: refused with
//!   [`Error::ForeignMap`], naming both;
//! - the floor: the log's truth points (when it has any) lie on floors none of which the map has: refused;
//! - the access points: of the APs the log's scans heard, the share the map knows. Below
//!   `min_ap_overlap_ratio` the map is most likely of another place (or the APs were replaced): a warning,
//!   and refused when the share is zero although the log heard enough APs to judge.
//!
//! The caller may skip the check on purpose (the command line's `--allow-foreign-map`).

use std::collections::HashSet;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::recording::Recording;
use crate::sitemap::SiteMap;

/// Fewest distinct APs a log must hear before "the map knows none of them" is taken as proof.
pub const MIN_APS_TO_JUDGE_COUNT: usize = 5;

/// What the check found when it let the map through.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapFit {
    /// The map's site name.
    pub map_site: String,
    /// The log's site name (empty when it names none).
    pub log_site: String,
    /// Distinct APs heard in the log's scans.
    pub log_aps: usize,
    /// Of them, the APs the map has.
    pub shared_aps: usize,
    /// `shared_aps / log_aps` (NaN without scans).
    pub ap_overlap_ratio: f64,
    /// What looks wrong without being proof, in plain words.
    pub warnings: Vec<String>,
}

/// Checks that `map` can be the map of `rec` (see the module documentation). `min_ap_overlap_ratio`: a
/// smaller share of the log's APs known to the map gets a warning.
///
/// Errors: [`Error::ForeignMap`] for a map of another site or floors, or one that knows none of the log's
/// APs.
pub fn check_map_fits(map: &SiteMap, rec: &Recording, min_ap_overlap_ratio: f64) -> Result<MapFit> {
    let (map_site, log_site) = (map.site.trim(), rec.meta.site.trim());
    let foreign =
        |reason: String| Error::ForeignMap { map_site: map_site.to_string(), log_site: log_site.to_string(), reason };
    if !map_site.is_empty() && !log_site.is_empty() && map_site != log_site {
        return Err(foreign("the map was built for another site".into()));
    }
    let mut log_floors: Vec<i32> = rec.truth.iter().map(|p| p.floor).collect();
    log_floors.sort_unstable();
    log_floors.dedup();
    if !map.floors.is_empty() && !log_floors.is_empty() && !log_floors.iter().any(|f| map.floors.contains(f)) {
        return Err(foreign(format!(
            "the log's truth is on floor(s) {:?}, the map has floor(s) {:?}",
            log_floors, map.floors
        )));
    }
    let heard: HashSet<&str> = rec
        .wifi
        .iter()
        .flat_map(|s| s.obs.iter())
        .filter_map(|o| rec.bssids.get(o.ap as usize))
        .map(|b| b.as_str())
        .collect();
    let known: HashSet<&str> = map.aps.iter().map(|a| a.bssid.as_str()).collect();
    let shared = heard.iter().filter(|b| known.contains(*b)).count();
    let ratio = if heard.is_empty() { f64::NAN } else { shared as f64 / heard.len() as f64 };
    if shared == 0 && heard.len() >= MIN_APS_TO_JUDGE_COUNT && !known.is_empty() {
        return Err(foreign(format!("the map knows none of the {} APs the log heard", heard.len())));
    }
    let mut warnings = Vec::new();
    if ratio < min_ap_overlap_ratio {
        warnings.push(format!(
            "the map knows only {shared} of the {} APs the log heard ({:.0} %, below {:.0} %): another place, or \
             APs replaced since the survey?",
            heard.len(),
            100.0 * ratio,
            100.0 * min_ap_overlap_ratio
        ));
    }
    Ok(MapFit {
        map_site: map_site.to_string(),
        log_site: log_site.to_string(),
        log_aps: heard.len(),
        shared_aps: shared,
        ap_overlap_ratio: ratio,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::{TruthPoint, WifiObs, WifiScan};
    use crate::sitemap::ApRecord;

    fn ap(bssid: &str) -> ApRecord {
        ApRecord { bssid: bssid.into(), ..Default::default() }
    }

    fn map_with(site: &str, aps: &[&str]) -> SiteMap {
        SiteMap { site: site.into(), floors: vec![1], aps: aps.iter().map(|b| ap(b)).collect(), ..Default::default() }
    }

    fn log_hearing(site: &str, bssids: &[&str]) -> Recording {
        let mut rec = Recording::default();
        rec.meta.site = site.into();
        rec.bssids = bssids.iter().map(|b| b.to_string()).collect();
        let obs = (0..bssids.len())
            .map(|i| WifiObs { ap: i as u32, rss_dbm: -60.0, freq_mhz: 2412.0, last_seen_s: None })
            .collect();
        rec.wifi.push(WifiScan { t_s: 1.0, obs });
        rec.truth.push(TruthPoint { t_s: 0.0, x_m: 0.0, y_m: 0.0, floor: 1 });
        rec
    }

    const APS: [&str; 6] = ["a", "b", "c", "d", "e", "f"];

    #[test]
    fn the_own_site_passes_without_a_warning() {
        let fit = check_map_fits(&map_with("s1", &APS), &log_hearing("s1", &APS[..4]), 0.2).unwrap();
        assert_eq!((fit.log_aps, fit.shared_aps, fit.ap_overlap_ratio), (4, 4, 1.0));
        assert!(fit.warnings.is_empty());
    }

    #[test]
    fn another_site_is_refused_naming_both() {
        let e = check_map_fits(&map_with("s1", &APS), &log_hearing("s2", &APS), 0.2).unwrap_err();
        assert!(matches!(e, Error::ForeignMap { .. }));
        let msg = e.to_string();
        assert!(msg.contains("`s1`") && msg.contains("`s2`") && msg.contains("another site"), "{msg}");
    }

    #[test]
    fn another_floor_is_refused() {
        let mut rec = log_hearing("s1", &APS);
        rec.truth[0].floor = 3;
        let msg = check_map_fits(&map_with("s1", &APS), &rec, 0.2).unwrap_err().to_string();
        assert!(msg.contains("floor(s) [3]") && msg.contains("[1]"), "{msg}");
    }

    #[test]
    fn no_shared_ap_is_refused_and_few_shared_warned() {
        let strangers = ["u", "v", "w", "x", "y", "z"];
        // An unnamed site: only the APs can tell.
        let e = check_map_fits(&map_with("", &APS), &log_hearing("s1", &strangers), 0.2).unwrap_err();
        assert!(e.to_string().contains("none of the 6 APs"), "{e}");
        let mut heard: Vec<&str> = strangers.to_vec();
        heard.extend(["u1", "u2", "u3", "a"]);
        let fit = check_map_fits(&map_with("", &APS), &log_hearing("s1", &heard), 0.2).unwrap();
        assert_eq!((fit.shared_aps, fit.log_aps), (1, 10));
        assert_eq!(fit.warnings.len(), 1, "{:?}", fit.warnings);
        assert!(fit.warnings[0].contains("1 of the 10 APs"), "{:?}", fit.warnings);
        // Too few APs heard to judge: a warning, not a refusal.
        let fit = check_map_fits(&map_with("", &APS), &log_hearing("s1", &strangers[..2]), 0.2).unwrap();
        assert_eq!(fit.warnings.len(), 1);
    }

    #[test]
    fn a_log_without_wifi_is_judged_by_site_and_floor_alone() {
        let mut rec = log_hearing("s1", &[]);
        rec.wifi.clear();
        let fit = check_map_fits(&map_with("s1", &APS), &rec, 0.2).unwrap();
        assert!(fit.ap_overlap_ratio.is_nan() && fit.warnings.is_empty());
    }
}
