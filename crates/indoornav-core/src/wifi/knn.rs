//! Nearest RPs by fingerprint distance and the KNN position (2-2, 2-3) with level-1 criteria 3 and 4.
//!
//! Two metrics: the Euclidean distance (2-2) over the union of APs, and the differential distance of
//! 5-13 (all pairwise differences of the scan's APs, DIFF). The differential one never forms the pairs:
//! with the per-AP difference `e_a = q_a - r_a` over a set of `m` APs,
//!
//! ```text
//! sum_{j<k} ((q_j - q_k) - (r_j - r_k))^2 = sum_{j<k} (e_j - e_k)^2 = m sum e^2 - (sum e)^2
//! ```
//!
//! so it costs the same single pass over the inverted index as the plain distance, O(APs) instead of
//! O(APs^2) per RP. [`differential_distance_explicit`] forms the pairs and is the reference in tests.

use super::config::WifiConfig;
use super::radiomap::{MatchScratch, PreparedScan, RadioMap};
use crate::qc::Reason;

/// Fingerprint distance used to rank RPs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Metric {
    /// Euclidean distance over the union of APs (2-2).
    Euclidean,
    /// Pairwise-difference distance (5-13) over the pairs of the scan's APs (`max_aps >= 2`: of its
    /// strongest `max_aps`), among the RPs that heard at least `min_coverage_ratio` times as many of those
    /// APs as the best-covering RP.
    Differential {
        /// Cap on the scan's APs that form pairs (0: all).
        max_aps: usize,
        /// Share of the best RP coverage an RP needs to compete.
        min_coverage_ratio: f64,
    },
}

/// One selected RP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// RP index in the radio map.
    pub rp: u32,
    /// Distance by the metric used (dB for the fingerprint metrics, sqrt of the DTW cost for profiles).
    pub distance: f64,
    /// The distance as an RMS difference per compared component (per AP, or per AP pair), dB.
    pub rms_db: f64,
}

/// Buffers of [`nearest_rps`], reused between scans.
#[derive(Clone, Debug, Default)]
pub struct KnnScratch {
    /// Per-RP accumulators.
    pub pass: MatchScratch,
    /// The scan cut to its strongest APs (capped differential distance).
    pub strongest: PreparedScan,
    order: Vec<usize>,
}

/// Fills `out` with the `k` nearest RPs to `scan` by `metric`, nearest first (ties: lower RP index).
pub fn nearest_rps(
    map: &RadioMap,
    scan: &PreparedScan,
    metric: Metric,
    k: usize,
    s: &mut KnnScratch,
    out: &mut Vec<Neighbour>,
) {
    out.clear();
    if k == 0 || map.rp_count() == 0 {
        return;
    }
    match metric {
        Metric::Euclidean => {
            // The ranking needs only the dot products; the union size of the RMS is counted for the k
            // selected RPs alone (a merge each), which saves a third of the inner loop's memory traffic.
            map.accumulate_dot(scan, &mut s.pass);
            for rp in 0..map.rp_count() {
                if map.is_excluded(rp) {
                    continue;
                }
                let d2 = (map.rp_sq(rp) + scan.sq - 2.0 * s.pass.dot[rp]).max(0.0);
                insert(out, k, Neighbour { rp: rp as u32, distance: d2.sqrt(), rms_db: f64::NAN });
            }
            for n in out.iter_mut() {
                let rp = n.rp as usize;
                let m = (scan.len() + map.rp_ap_count(rp) - map.common_count(rp, scan)) as f64;
                n.rms_db = if m > 0.0 { n.distance / m.sqrt() } else { 0.0 };
            }
        }
        Metric::Differential { max_aps, min_coverage_ratio } => {
            // The components are the pairs of the scan's APs (5-13: n_r (n_r - 1) / 2 of them), or of its
            // strongest `max_aps`; an RP that did not hear one counts at the floor value.
            let q = if max_aps >= 2 && scan.len() > max_aps {
                strongest_aps(scan, max_aps, map.missing_rss_dbm(), &mut s.order, &mut s.strongest);
                &s.strongest
            } else {
                scan
            };
            map.accumulate_over_scan(q, &mut s.pass);
            // Coverage: an RP that heard few of the scan's APs has nearly constant (floor) values, which the
            // differences cannot tell from a device offset; only RPs sharing a good part of the best
            // coverage compete.
            let best_common =
                (0..map.rp_count()).filter(|&rp| !map.is_excluded(rp)).map(|rp| s.pass.common[rp]).max().unwrap_or(0);
            if best_common == 0 {
                return; // no RP heard any of the scan's APs
            }
            let need = (min_coverage_ratio * best_common as f64).ceil() as u32;
            let n = q.len() as f64;
            let pairs = n * (n - 1.0) / 2.0;
            for rp in 0..map.rp_count() {
                if s.pass.common[rp] < need || map.is_excluded(rp) {
                    continue;
                }
                let se2 = (q.sq - 2.0 * s.pass.dot[rp] + s.pass.sq_in[rp]).max(0.0);
                let se = q.lin - s.pass.lin_in[rp];
                let d2 = (n * se2 - se * se).max(0.0);
                let rms = if pairs > 0.0 { (d2 / pairs).sqrt() } else { 0.0 };
                insert(out, k, Neighbour { rp: rp as u32, distance: d2.sqrt(), rms_db: rms });
            }
        }
    }
}

/// Keeps `out` sorted ascending and at most `k` long.
#[inline]
fn insert(out: &mut Vec<Neighbour>, k: usize, n: Neighbour) {
    if out.len() == k && n.distance >= out[k - 1].distance {
        return;
    }
    let pos = out.partition_point(|e| e.distance <= n.distance);
    if out.len() == k {
        out.pop();
    }
    out.insert(pos, n);
}

/// The `n` strongest APs of `scan` (ties: lower AP index), sorted by AP index again.
fn strongest_aps(scan: &PreparedScan, n: usize, missing: f64, order: &mut Vec<usize>, out: &mut PreparedScan) {
    order.clear();
    order.extend(0..scan.len());
    order.sort_by(|&a, &b| scan.rss_dbm[b].total_cmp(&scan.rss_dbm[a]).then(scan.aps[a].cmp(&scan.aps[b])));
    order.truncate(n);
    order.sort_unstable();
    out.clear();
    for &i in order.iter() {
        out.aps.push(scan.aps[i]);
        out.rss_dbm.push(scan.rss_dbm[i]);
    }
    out.finish(missing);
}

/// The differential distance of 5-13 by forming every AP pair explicitly: the reference for the
/// one-pass form and the baseline of the cost trade-off. `q` and `r` are (AP, RSS dBm) lists; an AP heard
/// on one side only counts as `missing_rss_dbm` on the other. With `restrict_to_scan` the AP set is `q`'s
/// APs only (the capped form), else the union.
pub fn differential_distance_explicit(
    q: &[(u32, f64)],
    r: &[(u32, f64)],
    missing_rss_dbm: f64,
    restrict_to_scan: bool,
) -> f64 {
    let mut aps: Vec<u32> = q.iter().map(|e| e.0).collect();
    if !restrict_to_scan {
        aps.extend(r.iter().map(|e| e.0));
    }
    aps.sort_unstable();
    aps.dedup();
    let value = |list: &[(u32, f64)], ap: u32| list.iter().find(|e| e.0 == ap).map_or(missing_rss_dbm, |e| e.1);
    let qv: Vec<f64> = aps.iter().map(|&a| value(q, a)).collect();
    let rv: Vec<f64> = aps.iter().map(|&a| value(r, a)).collect();
    let mut sum = 0.0;
    for j in 0..aps.len() {
        for k in j + 1..aps.len() {
            let d = (qv[j] - qv[k]) - (rv[j] - rv[k]);
            sum += d * d;
        }
    }
    sum.sqrt()
}

/// A KNN position from selected RPs.
#[derive(Clone, Debug, PartialEq)]
pub struct KnnEstimate {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor by weighted vote of the kept RPs.
    pub floor: i32,
    /// Building by weighted vote of the kept RPs.
    pub building: i32,
    /// Weighted spread of the kept RPs about the estimate plus `min_sigma_m^2` on the diagonal, m^2.
    pub cov_xy_m2: [[f64; 2]; 2],
    /// `sqrt` of the mean diagonal of `cov_xy_m2`, metres.
    pub sigma_m: f64,
    /// The RPs the position was averaged from, best first.
    pub kept: Vec<Neighbour>,
    /// Number of selected RPs dropped by the spread check.
    pub dropped: usize,
    /// Largest distance of a kept RP from the estimate, metres.
    pub spread_m: f64,
}

/// A selected place for [`combine_places`]: an RP's position, or (profile matching) a place implied by an
/// RP and a dead-reckoned shift.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Place {
    /// The RP it comes from (floor and building are the RP's).
    pub neighbour: Neighbour,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
}

/// Level-1 criteria 3 (the best RP's `rms_db` at most `max_best_rms_db`; 0 switches it off) and 4 on the
/// selected RPs, then the weighted average (2-3).
///
/// Criterion 4 keeps the most consistent group: the selected RP with the most other selected RPs within
/// `max_rp_spread_m` (same floor and building; ties go to the better match) and those neighbours; the
/// rest are mismatches (fig. 5-2). When fewer than `min_consistent_rps_count` remain the selection is
/// ambiguous (fig. 5-3) and the scan gets no fix.
pub fn combine(
    map: &RadioMap,
    neighbours: &[Neighbour],
    cfg: &WifiConfig,
    max_best_rms_db: f64,
) -> Result<KnnEstimate, Reason> {
    let places: Vec<Place> = neighbours
        .iter()
        .map(|n| {
            let [x, y] = map.rp_xy(n.rp as usize);
            Place { neighbour: *n, x_m: x, y_m: y }
        })
        .collect();
    combine_places(map, &places, cfg, max_best_rms_db)
}

/// [`combine`] over places that need not sit on their RP (profile matching moves them by dead reckoning).
pub fn combine_places(
    map: &RadioMap,
    places: &[Place],
    cfg: &WifiConfig,
    max_best_rms_db: f64,
) -> Result<KnnEstimate, Reason> {
    let Some(best) = places.first() else {
        return Err(Reason::NoMatchingRp);
    };
    if max_best_rms_db > 0.0 && best.neighbour.rms_db > max_best_rms_db {
        return Err(Reason::MinDistanceAboveThreshold);
    }
    let close = |a: &Place, b: &Place| {
        let (ra, rb) = (a.neighbour.rp as usize, b.neighbour.rp as usize);
        map.rp_floor(ra) == map.rp_floor(rb)
            && map.rp_building(ra) == map.rp_building(rb)
            && (a.x_m - b.x_m).hypot(a.y_m - b.y_m) <= cfg.max_rp_spread_m
    };
    let mut kept: Vec<Place> = Vec::with_capacity(places.len());
    if cfg.use_rp_spread_check && places.len() > 1 {
        let mut anchor = 0;
        let mut anchor_count = 0;
        for (i, a) in places.iter().enumerate() {
            let c = places.iter().enumerate().filter(|(j, b)| *j != i && close(a, b)).count();
            if c > anchor_count {
                anchor = i;
                anchor_count = c;
            }
        }
        let a = places[anchor];
        kept.extend(places.iter().enumerate().filter(|(j, b)| *j == anchor || close(&a, b)).map(|(_, b)| *b));
        if kept.len() < cfg.min_consistent_rps_count.min(places.len()) {
            return Err(Reason::RpSpread);
        }
    } else {
        kept.extend_from_slice(places);
    }
    // (2-3): weights 1/d; an RP at distance zero is the estimate (several: their mean).
    let any_zero = kept.iter().any(|p| p.neighbour.distance == 0.0);
    let weight = |n: &Neighbour| {
        if any_zero {
            if n.distance == 0.0 {
                1.0
            } else {
                0.0
            }
        } else {
            1.0 / n.distance
        }
    };
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for p in &kept {
        let w = weight(&p.neighbour);
        sw += w;
        sx += w * p.x_m;
        sy += w * p.y_m;
    }
    let (x, y) = (sx / sw, sy / sw);
    let (mut cxx, mut cxy, mut cyy, mut spread) = (0.0, 0.0, 0.0, 0.0f64);
    for p in &kept {
        let w = weight(&p.neighbour) / sw;
        let (dx, dy) = (p.x_m - x, p.y_m - y);
        cxx += w * dx * dx;
        cxy += w * dx * dy;
        cyy += w * dy * dy;
        spread = spread.max(dx.hypot(dy));
    }
    let s2 = cfg.min_sigma_m * cfg.min_sigma_m;
    let cov = [[cxx + s2, cxy], [cxy, cyy + s2]];
    let kept: Vec<Neighbour> = kept.iter().map(|p| p.neighbour).collect();
    let building = vote(&kept, |n| map.rp_building(n.rp as usize), &weight, |_| true);
    let floor = vote(&kept, |n| map.rp_floor(n.rp as usize), &weight, |n| map.rp_building(n.rp as usize) == building);
    Ok(KnnEstimate {
        x_m: x,
        y_m: y,
        floor,
        building,
        cov_xy_m2: cov,
        sigma_m: ((cov[0][0] + cov[1][1]) / 2.0).sqrt(),
        dropped: places.len() - kept.len(),
        kept,
        spread_m: spread,
    })
}

/// Weighted majority of `label` over the neighbours passing `filter`; ties go to the best-ranked one.
fn vote(
    kept: &[Neighbour],
    label: impl Fn(&Neighbour) -> i32,
    weight: &impl Fn(&Neighbour) -> f64,
    filter: impl Fn(&Neighbour) -> bool,
) -> i32 {
    let mut best: Option<(i32, f64)> = None;
    for n in kept.iter().filter(|n| filter(n)) {
        let l = label(n);
        let total: f64 = kept.iter().filter(|m| filter(m) && label(m) == l).map(weight).sum();
        if best.is_none_or(|(_, w)| total > w) {
            best = Some((l, total));
        }
    }
    best.map_or(0, |(l, _)| l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::wifi::radiomap::RadioPoint;

    type Rp = (f64, f64, Vec<(u32, f64)>);

    fn map_of(points: &[Rp], n_aps: usize) -> RadioMap {
        let pts: Vec<RadioPoint> = points
            .iter()
            .map(|(x, y, r)| RadioPoint { x_m: *x, y_m: *y, floor: 0, building: 0, rss: r.clone() })
            .collect();
        // The thesis levels these cases were worked out with: -85 dBm threshold, -100 dBm floor.
        let mut cfg = Config::default().wifi;
        cfg.min_rss_dbm = -85.0;
        cfg.missing_rss_dbm = -100.0;
        RadioMap::new((0..n_aps).map(|i| format!("ap{i}")).collect(), &pts, &cfg).unwrap()
    }

    fn scan(list: &[(u32, f64)]) -> PreparedScan {
        let mut s = PreparedScan::default();
        for &(a, r) in list {
            s.aps.push(a);
            s.rss_dbm.push(r);
        }
        s.finish(-100.0);
        s
    }

    #[test]
    fn one_pass_differential_equals_the_explicit_pairs() {
        let rps = vec![
            (0.0, 0.0, vec![(0, -50.0), (1, -60.0), (3, -75.0), (5, -80.0)]),
            (3.0, 0.0, vec![(1, -55.0), (2, -70.0), (4, -62.0)]),
            (6.0, 0.0, vec![]),
            (9.0, 0.0, vec![(0, -45.0), (1, -47.0), (2, -49.0), (3, -51.0), (4, -53.0), (5, -55.0)]),
        ];
        let q = [(0u32, -52.0), (1, -58.0), (2, -66.0), (4, -61.0), (5, -84.0)];
        let ps = scan(&q);
        let mut s = KnnScratch::default();
        let mut out = Vec::new();
        let map = map_of(&rps, 6);
        for cap in [0usize, 3] {
            let metric = Metric::Differential { max_aps: cap, min_coverage_ratio: 0.0 };
            nearest_rps(&map, &ps, metric, 4, &mut s, &mut out);
            assert_eq!(out.len(), 4);
            let mut qq = q.to_vec();
            if cap > 0 {
                qq.sort_by(|a, b| b.1.total_cmp(&a.1));
                qq.truncate(cap);
            }
            for n in &out {
                let want = differential_distance_explicit(&qq, &rps[n.rp as usize].2, -100.0, true);
                assert!(
                    (n.distance - want).abs() < 1e-6 * want.max(1.0),
                    "cap {cap} rp {}: {} vs {want}",
                    n.rp,
                    n.distance
                );
            }
        }
        // Coverage: RP 3 heard all five scan APs; RPs 0 and 1 three of them, RP 2 none.
        for (ratio, want) in [(0.7, vec![3u32]), (0.6, vec![0, 1, 3])] {
            nearest_rps(&map, &ps, Metric::Differential { max_aps: 0, min_coverage_ratio: ratio }, 4, &mut s, &mut out);
            let mut got: Vec<u32> = out.iter().map(|n| n.rp).collect();
            got.sort_unstable();
            assert_eq!(got, want, "ratio {ratio}");
        }
    }

    #[test]
    fn a_constant_device_offset_cancels_in_the_differential_distance() {
        let rps = vec![
            (0.0, 0.0, vec![(0, -50.0), (1, -60.0), (2, -70.0)]),
            (5.0, 0.0, vec![(0, -70.0), (1, -50.0), (2, -60.0)]),
        ];
        let map = map_of(&rps, 3);
        // The first RP's fingerprint seen by a phone reading 8 dB low.
        let ps = scan(&[(0, -58.0), (1, -68.0), (2, -78.0)]);
        let mut s = KnnScratch::default();
        let mut out = Vec::new();
        nearest_rps(&map, &ps, Metric::Differential { max_aps: 0, min_coverage_ratio: 0.7 }, 2, &mut s, &mut out);
        assert_eq!(out[0].rp, 0);
        assert!(out[0].distance < 1e-6, "{}", out[0].distance);
        nearest_rps(&map, &ps, Metric::Euclidean, 2, &mut s, &mut out);
        assert!((out[0].distance - (3.0f64 * 64.0).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn weighting_follows_2_3_with_the_zero_distance_case() {
        let cfg = Config::default().wifi;
        let map = map_of(&[(0.0, 0.0, vec![]), (4.0, 0.0, vec![]), (0.0, 4.0, vec![])], 1);
        let n = |rp, d| Neighbour { rp, distance: d, rms_db: 1.0 };
        let e = combine(&map, &[n(0, 1.0), n(1, 3.0), n(2, 3.0)], &cfg, cfg.max_best_rms_db).unwrap();
        // Weights 1, 1/3, 1/3 -> (4/3 / (5/3), ...) = (0.8, 0.8).
        assert!((e.x_m - 0.8).abs() < 1e-12 && (e.y_m - 0.8).abs() < 1e-12);
        let e = combine(&map, &[n(1, 0.0), n(0, 2.0), n(2, 3.0)], &cfg, cfg.max_best_rms_db).unwrap();
        assert_eq!((e.x_m, e.y_m), (4.0, 0.0));
        assert!(e.sigma_m >= cfg.min_sigma_m);
    }

    #[test]
    fn a_far_minority_is_dropped_and_a_split_is_refused() {
        let cfg = Config::default().wifi;
        let map = map_of(&[(0.0, 0.0, vec![]), (2.0, 0.0, vec![]), (0.0, 2.0, vec![]), (60.0, 0.0, vec![])], 1);
        let n = |rp, d| Neighbour { rp, distance: d, rms_db: 1.0 };
        // Fig. 5-2: three close, one far -> the far one goes.
        let e = combine(&map, &[n(3, 1.0), n(0, 2.0), n(1, 2.0), n(2, 2.0)], &cfg, cfg.max_best_rms_db).unwrap();
        assert_eq!(e.dropped, 1);
        assert!(e.x_m < 3.0);
        // Every selected RP far from every other: no consistent group of two.
        let map = map_of(&[(0.0, 0.0, vec![]), (40.0, 0.0, vec![]), (0.0, 40.0, vec![]), (40.0, 40.0, vec![])], 1);
        let r = combine(&map, &[n(0, 1.0), n(1, 1.0), n(2, 1.0), n(3, 1.0)], &cfg, cfg.max_best_rms_db).unwrap_err();
        assert_eq!(r, Reason::RpSpread);
        // Criterion 3.
        let far = Neighbour { rp: 0, distance: 100.0, rms_db: cfg.max_best_rms_db + 1.0 };
        assert_eq!(combine(&map, &[far], &cfg, cfg.max_best_rms_db).unwrap_err(), Reason::MinDistanceAboveThreshold);
    }
}
