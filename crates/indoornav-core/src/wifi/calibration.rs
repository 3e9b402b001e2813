//! A WiFi likelihood over the whole radio map, calibrated on the site's own survey.
//!
//! For a scan and an RP, the likelihood compares the scan's fingerprint distance to that RP (RMS per AP,
//! 2-2) with its distance to the best-matching RP anywhere: `exp(-1/2 ((d - d_best) / sigma)^2)`. Comparing
//! with the best keeps it blind to a device offset (it moves every distance alike). The particle filter
//! reads it at a place as a kernel average over the RPs around it (`fusion::particle`).
//!
//! The width `sigma` is the site's: every survey scan is taken as a query against the RPs of the *other*
//! walks (leave one walk out), and how much worse than the best the RP nearest to its labelled position
//! matches it is, over the survey, a half-normal spread ([`calibrate_likelihood`]).

use super::knn::Neighbour;
use super::radiomap::{MatchScratch, PreparedScan, RadioMap};
use crate::stats::median_in_place;

/// What the survey says about its scans.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LikelihoodCalibration {
    /// Spread of (distance at the true place - best distance), dB: the likelihood's width.
    pub rms_sigma_db: f64,
    /// Median distance of the best-matching RP (other walks) from the labelled position, metres.
    pub best_error_median_m: f64,
    /// Share of the survey scans with an RP of another walk within the lookup radius.
    pub mapped_ratio: f64,
    /// Mean likelihood the true place gets (`unmapped_ratio` where no RP is near it): what a cloud that is
    /// where the user is should see on average; a cloud that sees much less is lost.
    pub true_place_likelihood_mean: f64,
    /// Survey scans it was learned from.
    pub queries: usize,
}

/// The RMS fingerprint distance (dB per AP of the union) of `scan` to every RP of `map`, into `out`.
pub fn rms_to_all(map: &RadioMap, scan: &PreparedScan, scratch: &mut MatchScratch, out: &mut Vec<f64>) {
    map.per_ap_distances(scan, scratch, out);
    out.iter_mut().for_each(|d2| *d2 = d2.sqrt());
}

/// Weight of each candidate from its fingerprint distance relative to the best:
/// `exp(-1/2 ((d - d_best) / sigma_db)^2)`.
pub fn candidate_weights(candidates: &[Neighbour], sigma_db: f64) -> Vec<f64> {
    let best = candidates.iter().map(|c| c.rms_db).filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return Vec::new();
    }
    candidates
        .iter()
        .map(|c| if c.rms_db.is_finite() { (-0.5 * ((c.rms_db - best) / sigma_db).powi(2)).exp() } else { 0.0 })
        .collect()
}

/// Leave-one-walk-out calibration over at most `max_queries` survey scans (evenly spread): `walk_of_rp`
/// gives each RP's survey walk; the true place's RP is the nearest one of another walk within `radius_m`
/// (none: the place is unmapped and has likelihood `unmapped_ratio`). `None` with fewer than ten scans
/// that have such an RP.
pub fn calibrate_likelihood(
    map: &RadioMap,
    walk_of_rp: &[u32],
    radius_m: f64,
    unmapped_ratio: f64,
    max_queries: usize,
) -> Option<LikelihoodCalibration> {
    let n = map.rp_count().min(walk_of_rp.len());
    if n < 2 {
        return None;
    }
    let stride = n.div_ceil(max_queries.max(1));
    let (mut scratch, mut rms, mut scan) = (MatchScratch::default(), Vec::new(), PreparedScan::default());
    let (mut excess, mut bests, mut asked, mut unmapped) = (Vec::new(), Vec::new(), 0usize, 0usize);
    for q in (0..n).step_by(stride) {
        map.rp_as_scan(q, &mut scan);
        if scan.is_empty() {
            continue;
        }
        asked += 1;
        rms_to_all(map, &scan, &mut scratch, &mut rms);
        let own = walk_of_rp[q];
        let floor = map.rp_floor(q);
        let best = (0..n)
            .filter(|&r| walk_of_rp[r] != own && map.rp_floor(r) == floor)
            .min_by(|&a, &b| rms[a].total_cmp(&rms[b]));
        let Some(best) = best else { continue };
        let [qx, qy] = map.rp_xy(q);
        let mut near: Option<(f64, usize)> = None;
        map.for_each_rp_within(qx, qy, floor, radius_m, |r, d2| {
            if walk_of_rp[r] != own && near.is_none_or(|(b, _)| d2 < b) {
                near = Some((d2, r));
            }
        });
        let [bx, by] = map.rp_xy(best);
        bests.push((bx - qx).hypot(by - qy));
        match near {
            Some((_, r)) => excess.push((rms[r] - rms[best]).max(0.0)),
            None => unmapped += 1,
        }
    }
    if excess.len() < 10 {
        return None;
    }
    let mapped_ratio = excess.len() as f64 / asked.max(1) as f64;
    // For a half-normal spread the median is 0.6745 sigma.
    let rms_sigma_db = (median_in_place(&mut excess)? / 0.6745).max(0.1);
    let mapped_sum: f64 = excess.iter().map(|e| (-0.5 * (e / rms_sigma_db).powi(2)).exp()).sum();
    let true_place_likelihood_mean = (mapped_sum + unmapped as f64 * unmapped_ratio) / (excess.len() + unmapped) as f64;
    Some(LikelihoodCalibration {
        rms_sigma_db,
        best_error_median_m: median_in_place(&mut bests)?,
        mapped_ratio,
        true_place_likelihood_mean,
        queries: asked,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wifi::synthetic::{SyntheticParams, SyntheticSite};
    use crate::Config;

    fn calibrated(shadowing_db: f64) -> LikelihoodCalibration {
        let cfg = Config::default().wifi;
        let s = SyntheticSite::generate(SyntheticParams { seed: 4, shadowing_db, ..SyntheticParams::default() });
        let map = RadioMap::new(s.ap_names.clone(), &s.rps, &cfg).unwrap();
        // Four survey walks of interleaved RPs.
        let walks: Vec<u32> = (0..map.rp_count() as u32).map(|i| i % 4).collect();
        calibrate_likelihood(&map, &walks, 4.0, 0.135, 400).unwrap()
    }

    #[test]
    fn the_likelihood_widens_with_the_shadowing() {
        let (calm, noisy) = (calibrated(1.0), calibrated(8.0));
        assert!(calm.queries >= 100 && calm.mapped_ratio > 0.9, "{calm:?}");
        assert!(calm.rms_sigma_db < noisy.rms_sigma_db, "{calm:?} {noisy:?}");
        assert!(calm.best_error_median_m < noisy.best_error_median_m, "{calm:?} {noisy:?}");
        // A half-normal spread has median likelihood exp(-0.6745^2 / 2) = 0.80; the mean is a bit lower.
        assert!((0.6..0.85).contains(&calm.true_place_likelihood_mean), "{calm:?}");
        assert!(calibrate_likelihood(&RadioMap::default(), &[0; 10], 4.0, 0.135, 10).is_none());
    }

    #[test]
    fn rms_to_all_agrees_with_the_nearest_rps() {
        let cfg = Config::default().wifi;
        let s = SyntheticSite::generate(SyntheticParams { seed: 7, ..SyntheticParams::default() });
        let map = RadioMap::new(s.ap_names.clone(), &s.rps, &cfg).unwrap();
        let mut scan = PreparedScan::default();
        map.rp_as_scan(10, &mut scan);
        let mut rms = Vec::new();
        rms_to_all(&map, &scan, &mut MatchScratch::default(), &mut rms);
        assert_eq!(rms.len(), map.rp_count());
        assert!(rms[10] < 1e-9, "an RP's own fingerprint is at distance 0: {}", rms[10]);
        let mut knn = Vec::new();
        super::super::knn::nearest_rps(
            &map,
            &scan,
            super::super::knn::Metric::Euclidean,
            5,
            &mut Default::default(),
            &mut knn,
        );
        for n in &knn {
            assert!((rms[n.rp as usize] - n.rms_db).abs() < 1e-9, "{n:?} vs {}", rms[n.rp as usize]);
        }
    }
}
