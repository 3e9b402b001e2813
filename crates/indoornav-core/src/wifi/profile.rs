//! Profile-based fingerprinting (thesis 5.2.3, figs. 5-4, 5-5): two readings of the method, selected by
//! `wifi.profile_match_mode`.
//!
//! **`place` (default): place consistency.** A candidate is a place `c` for the current scan. If the walker
//! is at `c` now, dead reckoning puts earlier scan `j` at `c - D_j`; the candidate is good when each scan,
//! the current one included (`D = 0`), sounds like the radio map near the place it implies. Per scan the
//! term is the best, over the RPs near the implied place, of the mean squared RSS difference per AP (2-2
//! over the union, divided by the union's size) plus a misplacement penalty `P^2 (d / sigma_j)^2` for the
//! RP's distance `d` from the implied place; `sigma_j^2 = sigma_0^2 + (rho |D_j|)^2` widens with the
//! dead-reckoned distance, whose error grows with it. The candidate's cost is the sum of the terms: the
//! mismatch probability of the profile is the product of the scans' (5-14, 5-15), and a sum of squared
//! differences is the log of a product of Gaussian likelihoods. Candidates: the best RPs of the current
//! scan, and (with DR-aligned averaging) the best RPs of the averaged scan moved to the current place. The
//! `k` of lowest cost are averaged with weights 1/sqrt(cost) (2-3). The spatial tolerance does what DTW
//! does in the thesis (absorb the step-length error), without letting several scans collapse onto one
//! matching sample.
//!
//! **`dtw`: MD-DTW (5-16) along the implied track.** Our first reading. The single-scan match proposes candidate RPs for the current scan. Each
//! candidate implies a history: if the walker is at candidate `c` now, and dead reckoning says the walker
//! moved by `D_j` since earlier scan `j`, then scan `j` was taken at `c - D_j`. The places of the earlier
//! scans, joined in time order and ending at `c`, form the candidate's implied track. Along it we sample
//! the radio map (every `profile_sample_spacing_m`: the nearest RP within `profile_max_rp_distance_m` on
//! the candidate's floor, else the fingerprint predicted by the AP models, else nothing heard) and compare
//! that sequence of fingerprints with the sequence of measured scans by MD-DTW: the local cost of (5-16)
//! sums the squared RSS differences over every AP at once, so all APs warp together. DTW absorbs the
//! step-length error of dead reckoning (the samples need not line up one-to-one with the scans). A
//! candidate whose implied history runs through places that sound unlike the earlier scans (fig. 5-4, the
//! two right-hand RPs), or through places where nothing was surveyed, gets a high cost. The `k` candidates
//! of lowest cost are averaged with weights 1/D as the single-scan KNN (2-3, 4-9).
//!
//! Dimensions: the APs of the measured scans, plus one extra dimension carrying, per sample, the energy of
//! the sample's APs that no measured scan heard (they would compare against the missing value in every
//! scan, so their cost does not depend on the alignment and folds into one number). Predicted fingerprints
//! cover the measured APs only.

use crate::dtw::{dtw_cost_with, DtwOptions, DtwScratch};

use super::config::WifiConfig;
use super::knn::{Neighbour, Place};
use super::radiomap::{MatchScratch, PreparedScan, RadioMap, UNKNOWN_AP};

/// An earlier scan with the dead-reckoned displacement from where it was taken to the current place.
#[derive(Clone, Copy, Debug)]
pub struct EarlierScan<'a> {
    /// APs of the scan (sorted, in the map, above the threshold).
    pub aps: &'a [u32],
    /// Their RSS, dBm.
    pub rss_dbm: &'a [f64],
    /// Displacement east from the earlier scan's place to now, metres.
    pub dx_m: f64,
    /// Displacement north, metres.
    pub dy_m: f64,
}

/// Reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct ProfileScratch {
    dim_of: Vec<u32>,
    dims: Vec<u32>,
    measured: Vec<f64>,
    candidate: Vec<f64>,
    offsets: Vec<[f64; 2]>,
    dtw: DtwScratch,
}

/// Most samples along one implied track (the spacing grows for long tracks).
const MAX_SAMPLES: usize = 64;

/// Ranks `candidates` by the MD-DTW cost of their implied histories; `out` gets them sorted ascending
/// with `distance = sqrt(cost)`. `earlier` is oldest first and must not be empty.
pub fn rank_candidates(
    map: &RadioMap,
    cfg: &WifiConfig,
    current: &PreparedScan,
    earlier: &[EarlierScan<'_>],
    candidates: &[Neighbour],
    s: &mut ProfileScratch,
    out: &mut Vec<Neighbour>,
) {
    out.clear();
    let f = map.missing_rss_dbm();
    // Dimension index per AP over the measured scans.
    s.dim_of.clear();
    s.dim_of.resize(map.ap_count(), UNKNOWN_AP);
    s.dims.clear();
    for ap in earlier.iter().flat_map(|e| e.aps.iter()).chain(current.aps.iter()) {
        let slot = &mut s.dim_of[*ap as usize];
        if *slot == UNKNOWN_AP {
            *slot = s.dims.len() as u32;
            s.dims.push(*ap);
        }
    }
    let d = s.dims.len() + 1;
    // The measured sequence, oldest first, values shifted by the floor (missing = 0).
    let m_pts = earlier.len() + 1;
    s.measured.clear();
    s.measured.resize(m_pts * d, 0.0);
    for (i, (aps, rss)) in earlier
        .iter()
        .map(|e| (e.aps, e.rss_dbm))
        .chain(std::iter::once((&current.aps[..], &current.rss_dbm[..])))
        .enumerate()
    {
        for (ap, r) in aps.iter().zip(rss) {
            s.measured[i * d + s.dim_of[*ap as usize] as usize] = r - f;
        }
    }
    // Sample offsets along the implied track relative to the candidate: vertices at -D_j (oldest first),
    // then 0; samples every `spacing` along the polyline, both ends included.
    let verts: Vec<[f64; 2]> = earlier.iter().map(|e| [-e.dx_m, -e.dy_m]).chain(std::iter::once([0.0, 0.0])).collect();
    let length: f64 = verts.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
    let spacing = cfg.profile_sample_spacing_m.max(length / (MAX_SAMPLES - 1) as f64);
    s.offsets.clear();
    let n_steps = if length > 0.0 { (length / spacing).floor() as usize } else { 0 };
    let mut seg = 0;
    let mut seg_start = 0.0; // distance along the track where segment `seg` begins
    for k in 0..=n_steps {
        let target = k as f64 * spacing;
        while seg + 2 < verts.len() {
            let len = (verts[seg + 1][0] - verts[seg][0]).hypot(verts[seg + 1][1] - verts[seg][1]);
            if seg_start + len >= target {
                break;
            }
            seg_start += len;
            seg += 1;
        }
        let (a, b) = (verts[seg], verts[(seg + 1).min(verts.len() - 1)]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let t = if len > 0.0 { ((target - seg_start) / len).clamp(0.0, 1.0) } else { 0.0 };
        s.offsets.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
    }
    // The track ends at the candidate itself: replace a last sample that is (nearly) there, else append.
    if length - n_steps as f64 * spacing <= 0.1 * spacing {
        if let Some(last) = s.offsets.last_mut() {
            *last = [0.0, 0.0];
        }
    } else {
        s.offsets.push([0.0, 0.0]);
    }
    let l_pts = s.offsets.len();
    let opts = DtwOptions::default();
    for c in candidates {
        let crp = c.rp as usize;
        let [cx, cy] = map.rp_xy(crp);
        let floor = map.rp_floor(crp);
        s.candidate.clear();
        s.candidate.resize(l_pts * d, 0.0);
        for (j, o) in s.offsets.iter().enumerate() {
            let row = &mut s.candidate[j * d..(j + 1) * d];
            let (x, y) = (cx + o[0], cy + o[1]);
            let rp =
                if j + 1 == l_pts { Some(crp) } else { map.nearest_rp(x, y, floor, cfg.profile_max_rp_distance_m) };
            match rp {
                Some(rp) => {
                    let (aps, vals) = map.rp_fingerprint(rp);
                    let mut extra = 0.0;
                    for (ap, v) in aps.iter().zip(vals) {
                        match s.dim_of[*ap as usize] {
                            UNKNOWN_AP => extra += v * v,
                            k => row[k as usize] = *v,
                        }
                    }
                    row[d - 1] = extra.sqrt();
                }
                None if cfg.use_predicted_rss => {
                    for (k, ap) in s.dims.iter().enumerate() {
                        if let Some(m) = map.ap_model(*ap as usize) {
                            let p = m.predict_rss_dbm(x, y, cfg.trilat_min_range_m);
                            if p >= map.min_rss_dbm() {
                                row[k] = p - f;
                            }
                        }
                    }
                }
                None => {}
            }
        }
        let cost = dtw_cost_with(&s.measured, &s.candidate, d, &opts, &mut s.dtw);
        let cells = (m_pts.max(l_pts) * d) as f64;
        out.push(Neighbour { rp: c.rp, distance: cost.sqrt(), rms_db: (cost / cells).sqrt() });
    }
    out.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.rp.cmp(&b.rp)));
}

/// Reusable buffers of [`rank_places`].
#[derive(Clone, Debug, Default)]
pub struct PlaceScratch {
    pass: MatchScratch,
    /// Per-AP distances to every RP, one row per scan (current first).
    dn: Vec<Vec<f64>>,
    dn_max: Vec<f64>,
    order: Vec<u32>,
    candidates: Vec<Place>,
    scan: PreparedScan,
    avg_row: Vec<f64>,
}

/// Smallest `n` RPs of `dn` (ties: lower RP index), in that order, into `order`.
fn best_rps(dn: &[f64], n: usize, order: &mut Vec<u32>) {
    order.clear();
    order.extend(0..dn.len() as u32);
    let by = |a: &u32, b: &u32| dn[*a as usize].total_cmp(&dn[*b as usize]).then(a.cmp(b));
    if n < order.len() {
        order.select_nth_unstable_by(n, by);
        order.truncate(n);
    }
    order.sort_unstable_by(by);
}

/// Profile matching by place consistency (see the module documentation). `averaged` is the DR-aligned
/// average with its shift to the current place, when there is one. `out` gets every candidate sorted by
/// cost (`distance = sqrt(cost)`, `rms_db` = RMS per AP and scan).
pub fn rank_places(
    map: &RadioMap,
    cfg: &WifiConfig,
    current: &PreparedScan,
    averaged: Option<(&PreparedScan, [f64; 2])>,
    earlier: &[EarlierScan<'_>],
    s: &mut PlaceScratch,
    out: &mut Vec<Place>,
) {
    out.clear();
    if map.rp_count() == 0 {
        return;
    }
    let terms = earlier.len() + 1;
    while s.dn.len() < terms {
        s.dn.push(Vec::new());
    }
    s.dn_max.clear();
    // Row 0: the current scan; rows 1..: the earlier scans, as in `earlier`.
    let mut scan = std::mem::take(&mut s.scan);
    for t in 0..terms {
        let mut row = std::mem::take(&mut s.dn[t]);
        if t == 0 {
            map.per_ap_distances(current, &mut s.pass, &mut row);
        } else {
            let e = &earlier[t - 1];
            scan.clear();
            scan.aps.extend_from_slice(e.aps);
            scan.rss_dbm.extend_from_slice(e.rss_dbm);
            scan.finish(map.missing_rss_dbm());
            map.per_ap_distances(&scan, &mut s.pass, &mut row);
        }
        s.dn_max.push(row.iter().copied().fold(0.0, f64::max));
        s.dn[t] = row;
    }
    s.scan = scan;
    // Candidates: the best RPs of the current scan, and those of the aligned average moved here.
    let n = cfg.profile_candidates_count;
    s.candidates.clear();
    best_rps(&s.dn[0], n, &mut s.order);
    for &rp in &s.order {
        let [x, y] = map.rp_xy(rp as usize);
        s.candidates.push(Place { neighbour: Neighbour { rp, distance: 0.0, rms_db: 0.0 }, x_m: x, y_m: y });
    }
    if let Some((avg, shift)) = averaged {
        let mut row = std::mem::take(&mut s.avg_row);
        map.per_ap_distances(avg, &mut s.pass, &mut row);
        best_rps(&row, n, &mut s.order);
        s.avg_row = row;
        for &rp in &s.order {
            let [x, y] = map.rp_xy(rp as usize);
            let place =
                Place { neighbour: Neighbour { rp, distance: 0.0, rms_db: 0.0 }, x_m: x + shift[0], y_m: y + shift[1] };
            s.candidates.push(place);
        }
    }
    let p2 = cfg.profile_place_penalty_db * cfg.profile_place_penalty_db;
    let s0 = cfg.profile_place_sigma_m;
    for c in &s.candidates {
        let floor = map.rp_floor(c.neighbour.rp as usize);
        let mut cost = 0.0;
        for t in 0..terms {
            let d = if t == 0 { [0.0, 0.0] } else { [earlier[t - 1].dx_m, earlier[t - 1].dy_m] };
            let sigma2 = s0 * s0 + (cfg.profile_dr_error_ratio * d[0].hypot(d[1])).powi(2);
            let lambda = p2 / sigma2;
            // Beyond 4 sigma the penalty alone (16 P^2) exceeds any plausible match.
            let reach = 4.0 * sigma2.sqrt();
            let dn = &s.dn[t];
            let mut best = 16.0 * p2 + s.dn_max[t];
            map.for_each_rp_within(c.x_m - d[0], c.y_m - d[1], floor, reach, |rp, d2| {
                best = best.min(dn[rp] + lambda * d2);
            });
            cost += best;
        }
        let mut place = *c;
        place.neighbour.distance = cost.sqrt();
        place.neighbour.rms_db = (cost / terms as f64).sqrt();
        out.push(place);
    }
    out.sort_by(|a, b| a.neighbour.distance.total_cmp(&b.neighbour.distance).then(a.neighbour.rp.cmp(&b.neighbour.rp)));
}
