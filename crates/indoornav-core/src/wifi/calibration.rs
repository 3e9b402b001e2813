//! A WiFi likelihood over the whole radio map, calibrated on the site's own survey.
//!
//! For a scan and an RP, the likelihood compares the scan's fingerprint distance to that RP (RMS per AP,
//! 2-2) with its distance to the best-matching RP anywhere: `exp(-1/2 ((d - d_best) / sigma)^2)`. Comparing
//! with the best keeps it blind to a device offset (it moves every distance alike). The particle filter
//! reads it at a place as a kernel average over the RPs around it (`fusion::particle`).
//!
//! The width `sigma` is the site's: every survey scan is taken as a query against the RPs of the *other*
//! walks (leave one walk out), and how much worse than the best the RP nearest to its labelled position
//! matches it is, over the survey, a half-normal spread ([`calibrate_likelihood`]). The same queries say
//! what a cloud at the true place reads on average, the reference that tells a lost cloud.
//!
//! How well a scan matches its best RP also says whether the walker is on the surveyed paths at all: a scan
//! taken away from every RP of the survey matches everything poorly. The survey's queries with and without
//! an RP of another walk within the kernel's radius give two spreads of the best distance; their ratio at a
//! scan's best distance ([`LikelihoodCalibration::unmapped_odds`]) scales the likelihood of an unmapped place.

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
    /// Radius of the particle filter's kernel on this site (twice `best_error_median_m`, never below
    /// `particle.wifi_rp_radius_m`), m.
    pub rp_radius_m: f64,
    /// Mean likelihood the particle filter reads at the true place (its candidates, kernel and unmapped
    /// value): what a cloud that is where the user is should see on average; a cloud that sees much less
    /// is lost.
    pub true_place_likelihood_mean: f64,
    /// Survey scans it was learned from.
    pub queries: usize,
    /// Of them, those with an RP of another walk on their floor within the kernel's radius: mapped...
    pub mapped_queries: usize,
    /// ...and those without: unmapped.
    pub unmapped_queries: usize,
    /// Mean best fingerprint distance of the mapped queries, dB.
    pub mapped_best_mean_db: f64,
    /// Mean best fingerprint distance of the unmapped queries, dB (NaN without any).
    pub unmapped_best_mean_db: f64,
    /// Standard deviation of the best distance about its class's mean, pooled over both classes, dB.
    pub best_pooled_sd_db: f64,
}

/// Fewer unmapped (or mapped) survey queries than this and the best distance says nothing about being off
/// the map (odds 1): two means and a spread from a handful of scans would be noise.
const MIN_CLASS_QUERIES: usize = 20;

impl LikelihoodCalibration {
    /// How much likelier a scan whose best match is `best_db` is at a place without RPs than at a surveyed
    /// place: the ratio of the two classes' normal densities of the best distance (common spread, so the
    /// log-odds is linear in it, a logistic rule). 1 when the survey has too few queries of either class.
    pub fn unmapped_odds(&self, best_db: f64) -> f64 {
        let (m, u, sd) = (self.mapped_best_mean_db, self.unmapped_best_mean_db, self.best_pooled_sd_db);
        let enough = self.unmapped_queries.min(self.mapped_queries) >= MIN_CLASS_QUERIES;
        if !(enough && best_db.is_finite() && u.is_finite() && sd > 0.0) {
            return 1.0;
        }
        (((best_db - m).powi(2) - (best_db - u).powi(2)) / (2.0 * sd * sd)).exp()
    }

    /// The likelihood of an unmapped place for a scan whose best match is `best_db`: the configured ratio,
    /// scaled by [`Self::unmapped_odds`] when `reading` asks for it, never above a best match's (1).
    pub fn unmapped_ratio(&self, reading: &LikelihoodReading, best_db: f64) -> f64 {
        let odds = if reading.use_match_quality { self.unmapped_odds(best_db) } else { 1.0 };
        (reading.unmapped_ratio * odds).min(1.0)
    }
}

/// One survey scan asked of the other walks' RPs.
struct Query {
    /// The scan's RP.
    rp: usize,
    /// Its best distance over the other walks' RPs, dB.
    best_db: f64,
    /// The filter's candidates: (RP, distance over the best match).
    candidates: Vec<(usize, f64)>,
}

/// The RMS fingerprint distance (dB per AP of the union) of `scan` to every RP of `map`, into `out`.
pub fn rms_to_all(map: &RadioMap, scan: &PreparedScan, scratch: &mut MatchScratch, out: &mut Vec<f64>) {
    map.per_ap_distances(scan, scratch, out);
    out.iter_mut().for_each(|d2| *d2 = d2.sqrt());
}

/// The best (smallest) finite fingerprint distance of a scan to the RPs, dB (infinite without any).
pub fn best_distance_db(rms_db: &[f64]) -> f64 {
    rms_db.iter().copied().filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min)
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

/// How the particle filter reads the likelihood at a place (`fusion::particle`), so that the calibration
/// can read the true place the same way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LikelihoodReading {
    /// A place reads a Gaussian kernel average (sigma half this) of the RPs within this distance, at
    /// least, m; the site's own scale (twice the median distance of a survey scan's best match from where
    /// it was taken) widens it.
    pub min_rp_radius_m: f64,
    /// Likelihood of a place with no RP within the radius (relative to the best match).
    pub unmapped_ratio: f64,
    /// Only the scan's best-matching RPs count; every other RP reads zero.
    pub candidates_count: usize,
    /// The likelihood's width is never taken below this, dB.
    pub min_sigma_db: f64,
    /// The unmapped likelihood follows how well the scan matches its best RP
    /// ([`LikelihoodCalibration::unmapped_odds`]); false: always `unmapped_ratio`.
    pub use_match_quality: bool,
}

/// The kernel weight at the radius (sigma is half the radius): where the unmapped value enters.
pub fn kernel_edge_weight() -> f64 {
    (-2.0f64).exp()
}

/// The reading's kernel weight at squared distance `d2_m2` for a kernel of radius `radius_m`.
pub fn kernel_weight(d2_m2: f64, radius_m: f64) -> f64 {
    (-d2_m2 / (2.0 * (0.5 * radius_m).powi(2))).exp()
}

/// Leave-one-walk-out calibration over at most `max_queries` survey scans (evenly spread): `walk_of_rp`
/// gives each RP's survey walk.
///
/// - The width in dB comes from the RP of another walk nearest to the query's labelled position within
///   `reading.min_rp_radius_m`: how much worse than the best it matches.
/// - The kernel radius is twice the median distance of a query's best match from its labelled position
///   (never below `reading.min_rp_radius_m`): a particle reads the scan at the scale at which the site's
///   WiFi is right. Consecutive scans err alike (the same APs, the same shadows), so a reading sharper
///   than that lets a run of biased scans carry a cloud away from the truth.
/// - The expected likelihood is what the particle filter reads at the labelled position from the other
///   walks' RPs (`reading`: the same candidates, kernel and unmapped value), so that a cloud at the true
///   place sees it on average and the injection compares like with like.
///
/// `None` with fewer than ten scans that have a near RP.
pub fn calibrate_likelihood(
    map: &RadioMap,
    walk_of_rp: &[u32],
    reading: &LikelihoodReading,
    max_queries: usize,
) -> Option<LikelihoodCalibration> {
    let n = map.rp_count().min(walk_of_rp.len());
    if n < 2 {
        return None;
    }
    let stride = n.div_ceil(max_queries.max(1));
    let (mut scratch, mut rms, mut scan) = (MatchScratch::default(), Vec::new(), PreparedScan::default());
    let (mut excess, mut bests, mut asked) = (Vec::new(), Vec::new(), 0usize);
    // The width and the radius are known only at the end.
    let mut queries: Vec<Query> = Vec::new();
    let mut order: Vec<usize> = Vec::new();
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
        // The filter's candidates: the best matches among the map's RPs (here the other walks', any floor).
        order.clear();
        order.extend((0..n).filter(|&r| walk_of_rp[r] != own && rms[r].is_finite()));
        order.sort_by(|&a, &b| rms[a].total_cmp(&rms[b]).then(a.cmp(&b)));
        order.truncate(reading.candidates_count);
        let overall_best = order.first().map_or(f64::INFINITY, |&r| rms[r]);
        let [qx, qy] = map.rp_xy(q);
        let mut near: Option<(f64, usize)> = None;
        map.for_each_rp_within(qx, qy, floor, reading.min_rp_radius_m, |r, d2| {
            if walk_of_rp[r] != own && near.is_none_or(|(b, _)| d2 < b) {
                near = Some((d2, r));
            }
        });
        let [bx, by] = map.rp_xy(best);
        bests.push((bx - qx).hypot(by - qy));
        if let Some((_, r)) = near {
            excess.push((rms[r] - rms[best]).max(0.0));
        }
        queries.push(Query {
            rp: q,
            best_db: overall_best,
            candidates: order.iter().map(|&r| (r, rms[r] - overall_best)).collect(),
        });
    }
    if excess.len() < 10 {
        return None;
    }
    let mapped_ratio = excess.len() as f64 / asked.max(1) as f64;
    // For a half-normal spread the median is 0.6745 sigma.
    let rms_sigma_db = (median_in_place(&mut excess)? / 0.6745).max(0.1);
    let best_error_median_m = median_in_place(&mut bests)?;
    let radius_m = (2.0 * best_error_median_m).max(reading.min_rp_radius_m);
    let s = rms_sigma_db.max(reading.min_sigma_db);
    // Mapped or not as the particle filter sees it: an RP of another walk on the floor within the radius.
    let mapped: Vec<bool> = queries
        .iter()
        .map(|q| {
            let [qx, qy] = map.rp_xy(q.rp);
            let mut any = false;
            map.for_each_rp_within(qx, qy, map.rp_floor(q.rp), radius_m, |r, _| {
                any |= walk_of_rp[r] != walk_of_rp[q.rp]
            });
            any
        })
        .collect();
    let class = |want: bool| -> Vec<f64> {
        queries
            .iter()
            .zip(&mapped)
            .filter(|(q, &m)| m == want && q.best_db.is_finite())
            .map(|(q, _)| q.best_db)
            .collect()
    };
    let (on, off) = (class(true), class(false));
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let (mapped_best_mean_db, unmapped_best_mean_db) = (mean(&on), mean(&off));
    let ss = |v: &[f64], m: f64| v.iter().map(|b| (b - m).powi(2)).sum::<f64>();
    let pooled_n = (on.len() + off.len()).saturating_sub(if off.is_empty() { 1 } else { 2 }).max(1);
    let off_ss = if off.is_empty() { 0.0 } else { ss(&off, unmapped_best_mean_db) };
    let best_pooled_sd_db = ((ss(&on, mapped_best_mean_db) + off_ss) / pooled_n as f64).sqrt();
    let mut cal = LikelihoodCalibration {
        rms_sigma_db,
        best_error_median_m,
        mapped_ratio,
        rp_radius_m: radius_m,
        true_place_likelihood_mean: f64::NAN,
        queries: asked,
        mapped_queries: on.len(),
        unmapped_queries: off.len(),
        mapped_best_mean_db,
        unmapped_best_mean_db,
        best_pooled_sd_db,
    };
    let edge = kernel_edge_weight();
    let mut sum = 0.0;
    for q in &queries {
        let own = walk_of_rp[q.rp];
        let [qx, qy] = map.rp_xy(q.rp);
        let (mut num, mut den) = (edge * cal.unmapped_ratio(reading, q.best_db), edge);
        map.for_each_rp_within(qx, qy, map.rp_floor(q.rp), radius_m, |r, d2| {
            if walk_of_rp[r] != own {
                let k = kernel_weight(d2, radius_m);
                if let Some(&(_, e)) = q.candidates.iter().find(|c| c.0 == r) {
                    num += k * (-0.5 * (e / s).powi(2)).exp();
                }
                den += k;
            }
        });
        sum += num / den;
    }
    cal.true_place_likelihood_mean = sum / queries.len() as f64;
    Some(cal)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wifi::synthetic::{SyntheticParams, SyntheticSite};
    use crate::Config;

    const READING: LikelihoodReading = LikelihoodReading {
        min_rp_radius_m: 4.0,
        unmapped_ratio: 0.135,
        candidates_count: 10,
        min_sigma_db: 0.1,
        use_match_quality: true,
    };

    fn calibrated(shadowing_db: f64) -> LikelihoodCalibration {
        let cfg = Config::default().wifi;
        let s = SyntheticSite::generate(SyntheticParams { seed: 4, shadowing_db, ..SyntheticParams::default() });
        let map = RadioMap::new(s.ap_names.clone(), &s.rps, &cfg).unwrap();
        // Four survey walks of interleaved RPs.
        let walks: Vec<u32> = (0..map.rp_count() as u32).map(|i| i % 4).collect();
        calibrate_likelihood(&map, &walks, &READING, 400).unwrap()
    }

    #[test]
    fn the_likelihood_widens_with_the_shadowing() {
        let (calm, noisy) = (calibrated(1.0), calibrated(8.0));
        assert!(calm.queries >= 100 && calm.mapped_ratio > 0.9, "{calm:?}");
        assert!(calm.rms_sigma_db < noisy.rms_sigma_db, "{calm:?} {noisy:?}");
        assert!(calm.best_error_median_m < noisy.best_error_median_m, "{calm:?} {noisy:?}");
        // A place is read as a particle reads it: a kernel over the RPs around it, of which only the scan's
        // ten best count, so the true place reads below a perfect match, and less where the scans are
        // noisier (the truth is then less often among the best).
        for c in [&calm, &noisy] {
            assert!((0.05..0.9).contains(&c.true_place_likelihood_mean), "{c:?}");
            // The kernel is the site's scale: twice the median error of the best matches, at least 4 m.
            assert!((c.rp_radius_m - (2.0 * c.best_error_median_m).max(4.0)).abs() < 1e-12, "{c:?}");
        }
        assert!(calm.true_place_likelihood_mean > noisy.true_place_likelihood_mean, "{calm:?} {noisy:?}");
        assert!(noisy.rp_radius_m > calm.rp_radius_m, "{calm:?} {noisy:?}");
        assert!(calibrate_likelihood(&RadioMap::default(), &[0; 10], &READING, 10).is_none());
    }

    #[test]
    fn a_poor_best_match_makes_an_unmapped_place_likelier() {
        let cfg = Config::default().wifi;
        let s = SyntheticSite::generate(SyntheticParams { seed: 5, ..SyntheticParams::default() });
        let map = RadioMap::new(s.ap_names.clone(), &s.rps, &cfg).unwrap();
        // Four interleaved walks cover the west two thirds; one walk alone covers the east third, so its
        // scans there have no other walk's RP near them and match the others' RPs poorly.
        let walks: Vec<u32> =
            s.rps.iter().enumerate().map(|(i, rp)| if rp.x_m < 40.0 { i as u32 % 4 } else { 4 }).collect();
        let c = calibrate_likelihood(&map, &walks, &READING, 400).unwrap();
        assert!(c.unmapped_queries >= MIN_CLASS_QUERIES && c.mapped_queries >= MIN_CLASS_QUERIES, "{c:?}");
        assert_eq!(c.mapped_queries + c.unmapped_queries, c.queries, "{c:?}");
        assert!(c.unmapped_best_mean_db > c.mapped_best_mean_db + 1.0, "{c:?}");
        assert!(c.best_pooled_sd_db > 0.0 && c.best_pooled_sd_db.is_finite(), "{c:?}");
        // Halfway between the two means the classes are as likely; beyond, the odds follow the nearer.
        let mid = 0.5 * (c.mapped_best_mean_db + c.unmapped_best_mean_db);
        assert!((c.unmapped_odds(mid) - 1.0).abs() < 1e-9, "{c:?}");
        let (good, poor) = (c.unmapped_odds(c.mapped_best_mean_db), c.unmapped_odds(c.unmapped_best_mean_db));
        assert!(good < 1.0 && poor > 1.0, "{good} {poor}");
        // The unmapped likelihood never exceeds a best match's, and without the rule it is the configured one.
        assert_eq!(c.unmapped_ratio(&READING, c.unmapped_best_mean_db + 100.0), 1.0);
        let plain = LikelihoodReading { use_match_quality: false, ..READING };
        assert_eq!(c.unmapped_ratio(&plain, c.unmapped_best_mean_db), READING.unmapped_ratio);
        // A cloud at the true place reads more where the unmapped places follow the match quality: the
        // east third's scans no longer read their own place as an unmapped 2-sigma miss.
        let c_plain = calibrate_likelihood(&map, &walks, &plain, 400).unwrap();
        assert!(c.true_place_likelihood_mean > c_plain.true_place_likelihood_mean, "{c:?} {c_plain:?}");
        // A survey whose walks all overlap has (almost) no unmapped scans: the rule stays out of the way.
        let all = calibrated(4.0);
        assert!(all.unmapped_queries < MIN_CLASS_QUERIES, "{all:?}");
        assert_eq!(all.unmapped_odds(all.mapped_best_mean_db + 10.0), 1.0);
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
