//! The floor from WiFi: how well each floor's radio map explains a scan, and what a walk's scans say
//! about its floor.
//!
//! A scan's fingerprint distance (RMS per AP, 2-2) to every RP is already computed for positioning. Per
//! floor, the best RP of that floor is compared with the best RP anywhere, with the width the site's
//! survey calibrated for "how much worse than the best the true place matches"
//! ([`crate::wifi::calibration`]): `exp(-1/2 ((d_floor - d_best) / sigma)^2)`, never below
//! `floor.wifi_outlier_ratio`. Comparing with the best keeps the score blind to a device offset, and the
//! outlier floor bounds what one scan can say (scans seconds apart share their errors).

use crate::wifi::calibration::rms_to_all;
use crate::wifi::radiomap::{MatchScratch, PreparedScan, RadioMap};

/// The floors of the RPs that take part in matching, ascending.
pub fn mapped_floors(radio: &RadioMap) -> Vec<i32> {
    let mut floors: Vec<i32> =
        (0..radio.rp_count()).filter(|&rp| !radio.is_excluded(rp)).map(|rp| radio.rp_floor(rp)).collect();
    floors.sort_unstable();
    floors.dedup();
    floors
}

/// Per mapped floor, the likelihood that the scan whose RMS distances to every RP are `rms_db` was taken
/// on it, relative to the best floor (which gets 1), never below `outlier_ratio`; into `out` as
/// (floor, likelihood), ascending by floor. Empty when no RP has a finite distance.
pub fn scan_floor_likelihoods(
    radio: &RadioMap,
    rms_db: &[f64],
    sigma_db: f64,
    outlier_ratio: f64,
    out: &mut Vec<(i32, f64)>,
) {
    out.clear();
    for (rp, &d) in rms_db.iter().enumerate().take(radio.rp_count()) {
        if radio.is_excluded(rp) || !d.is_finite() {
            continue;
        }
        let f = radio.rp_floor(rp);
        match out.iter_mut().find(|e| e.0 == f) {
            Some(e) => e.1 = e.1.min(d),
            None => out.push((f, d)),
        }
    }
    let best = out.iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        out.clear();
        return;
    }
    let s = sigma_db.max(1e-3);
    for e in out.iter_mut() {
        e.1 = (-0.5 * ((e.1 - best) / s).powi(2)).exp().max(outlier_ratio);
    }
    out.sort_unstable_by_key(|e| e.0);
}

/// What leave-one-walk-out floor classification says about one survey walk.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct WalkFloorCheck {
    /// Index of the walk in the site map.
    pub walk: u32,
    /// The walk's labelled floor (its most common RP floor).
    pub floor: i32,
    /// Scans of the walk that were classified.
    pub scans: usize,
    /// Of them, single scans whose best floor was the labelled one.
    pub scan_hits: usize,
    /// Of them, scans where the tracker (the scans in order, with hysteresis) was on the labelled floor.
    pub tracked_hits: usize,
    /// The floor the whole walk's scans vote for (sum of log-likelihoods).
    pub walk_floor: i32,
}

/// Leave one walk out inside a survey: each walk's scans (its own RPs, in time order) classified against
/// the RPs of the other walks, single scans, tracked with `cfg`'s hysteresis from a uniform start, and
/// the whole walk. `walk_of_rp` gives each RP's walk; the map's exclusions are restored afterwards.
pub fn leave_one_walk_out(
    radio: &mut RadioMap,
    walk_of_rp: &[u32],
    sigma_db: f64,
    cfg: &super::FloorConfig,
) -> Vec<WalkFloorCheck> {
    let n = radio.rp_count().min(walk_of_rp.len());
    let mut walks: Vec<u32> = walk_of_rp[..n].to_vec();
    walks.sort_unstable();
    walks.dedup();
    let (mut scratch, mut rms, mut scan, mut lik) =
        (MatchScratch::default(), Vec::new(), PreparedScan::default(), Vec::new());
    let mut out = Vec::new();
    for &w in &walks {
        let own: Vec<usize> = (0..n).filter(|&r| walk_of_rp[r] == w).collect();
        let mut floors: Vec<i32> = own.iter().map(|&r| radio.rp_floor(r)).collect();
        floors.sort_unstable();
        let floor = most_common(&floors);
        radio.exclude_group(Some(w));
        let candidates = mapped_floors(radio);
        if candidates.is_empty() {
            continue;
        }
        let mut tracker = super::FloorTracker::new(&candidates, None, cfg);
        let mut check = WalkFloorCheck { walk: w, floor, ..Default::default() };
        let mut votes: Vec<(i32, f64)> = candidates.iter().map(|&f| (f, 0.0)).collect();
        for &q in &own {
            radio.rp_as_scan(q, &mut scan);
            if scan.is_empty() {
                continue;
            }
            rms_to_all(radio, &scan, &mut scratch, &mut rms);
            scan_floor_likelihoods(radio, &rms, sigma_db, cfg.wifi_outlier_ratio, &mut lik);
            if lik.is_empty() {
                continue;
            }
            check.scans += 1;
            let best = lik.iter().max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0))).map(|e| e.0);
            check.scan_hits += usize::from(best == Some(floor));
            for v in votes.iter_mut() {
                v.1 += lik.iter().find(|e| e.0 == v.0).map_or(cfg.wifi_outlier_ratio, |e| e.1).ln();
            }
            tracker.observe_scan(&lik);
            check.tracked_hits += usize::from(tracker.floor() == Some(floor));
        }
        check.walk_floor = votes.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map_or(floor, |v| v.0);
        out.push(check);
    }
    radio.exclude_group(None);
    out
}

/// [`leave_one_walk_out`] on a site map's own survey, with the likelihood width the engine uses on it
/// (the survey's calibration, never below `particle.wifi_min_rms_sigma_db`).
pub fn survey_floor_check(
    site: &crate::sitemap::SiteMap,
    cfg: &crate::config::Config,
) -> crate::error::Result<Vec<WalkFloorCheck>> {
    cfg.validate()?;
    let mut radio = RadioMap::from_site_map(site, &cfg.wifi)?;
    let walk_of_rp: Vec<u32> = site.wifi_rps.iter().map(|r| r.walk).collect();
    let calibration =
        crate::wifi::calibration::calibrate_likelihood(&radio, &walk_of_rp, &cfg.particle.likelihood_reading(), 800);
    let floor_db = cfg.particle.wifi_min_rms_sigma_db;
    let sigma_db = calibration.map_or(floor_db, |c| c.rms_sigma_db.max(floor_db));
    Ok(leave_one_walk_out(&mut radio, &walk_of_rp, sigma_db, &cfg.floor))
}

/// The most common value of a sorted slice (ties: the lower); 0 when empty.
fn most_common(sorted: &[i32]) -> i32 {
    let (mut best, mut best_n, mut i) = (0, 0, 0);
    while i < sorted.len() {
        let j = sorted[i..].iter().take_while(|&&v| v == sorted[i]).count();
        if j > best_n {
            best = sorted[i];
            best_n = j;
        }
        i += j;
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::wifi::radiomap::RadioPoint;

    /// Two floors that hear different APs, the same ones weaker through the ceiling.
    fn two_floors() -> RadioMap {
        let mut points = Vec::new();
        for i in 0..20 {
            let x = i as f64;
            points.push(RadioPoint {
                x_m: x,
                y_m: 0.0,
                floor: 0,
                building: 0,
                rss: vec![(0, -50.0 - x), (1, -60.0), (2, -85.0)],
            });
            points.push(RadioPoint {
                x_m: x,
                y_m: 0.0,
                floor: 1,
                building: 0,
                rss: vec![(0, -80.0), (2, -50.0 - x), (3, -60.0)],
            });
        }
        let names = (0..4).map(|i| format!("ap{i}")).collect();
        RadioMap::new(names, &points, &Config::default().wifi).unwrap()
    }

    #[test]
    fn the_floor_whose_map_explains_the_scan_gets_one_the_other_the_outlier_floor() {
        let map = two_floors();
        let mut scan =
            PreparedScan { aps: vec![0, 2, 3], rss_dbm: vec![-80.0, -55.0, -61.0], ..PreparedScan::default() };
        scan.finish(map.missing_rss_dbm());
        let (mut s, mut rms, mut lik) = (MatchScratch::default(), Vec::new(), Vec::new());
        rms_to_all(&map, &scan, &mut s, &mut rms);
        scan_floor_likelihoods(&map, &rms, 3.0, 0.1, &mut lik);
        assert_eq!(lik.len(), 2);
        assert_eq!(lik[1], (1, 1.0));
        assert_eq!(lik[0], (0, 0.1));
        assert_eq!(mapped_floors(&map), vec![0, 1]);
    }

    #[test]
    fn no_finite_distance_gives_no_likelihood() {
        let map = two_floors();
        let mut lik = vec![(3, 1.0)];
        scan_floor_likelihoods(&map, &[f64::NAN; 40], 3.0, 0.1, &mut lik);
        assert!(lik.is_empty());
    }

    #[test]
    fn leave_one_walk_out_finds_each_walks_floor() {
        let mut map = two_floors();
        // Walk = floor * 2 + (x odd): two walks per floor, interleaved along the corridor.
        let walks: Vec<u32> = (0..40).map(|i| ((i % 2) * 2 + (i / 2) % 2) as u32).collect();
        let checks = leave_one_walk_out(&mut map, &walks, 3.0, &Config::default().floor);
        assert_eq!(checks.len(), 4);
        for c in &checks {
            assert_eq!(c.scans, 10);
            assert_eq!(c.scan_hits, 10, "{c:?}");
            assert_eq!(c.tracked_hits, 10, "{c:?}");
            assert_eq!(c.walk_floor, c.floor);
        }
        assert!(!map.is_excluded(0));
    }
}
