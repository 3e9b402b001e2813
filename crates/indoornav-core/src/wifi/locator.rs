//! The streaming WiFi locator: one scan at a time, causal, against a [`RadioMap`] (fig. 5-1 and its
//! variants). It keeps the few scans it averages, the earlier scans of the profile, and the history of
//! recent fixes for level-1 criterion 5; everything else lives in reusable scratch buffers.

use std::collections::VecDeque;

use crate::error::Result;
use crate::trajectory::{FixRecord, FixSource};

use super::config::WifiConfig;
use super::errmodel::{MatchQuality, RIVAL_CANDIDATES};
use super::knn::{combine, combine_places, nearest_rps, KnnEstimate, KnnScratch, Metric, Neighbour, Place};
use super::offset::OffsetEstimator;
use super::profile::{rank_candidates, rank_places, EarlierScan, PlaceScratch, ProfileScratch};
use super::radiomap::{PreparedScan, RadioMap};
use super::trilat::{trilaterate, TrilatObs};
use crate::qc::Reason;
use crate::stats::median_in_place;

/// The WiFi positioning methods (the strategies `wifi`, `wifi-diff`, `wifi-profile`, `wifi-trilat`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WifiMethod {
    /// Single-scan KNN on the Euclidean distance (2-2, 2-3, fig. 5-1).
    Knn,
    /// Single-scan KNN on differential fingerprints (5-13).
    Diff,
    /// Profile-based matching with MD-DTW (5.2.3, 5-16).
    Profile,
    /// Trilateration from the AP models (5.2.1 models, level-1 criterion 6).
    Trilat,
}

impl WifiMethod {
    /// Every method.
    pub const ALL: [WifiMethod; 4] = [WifiMethod::Knn, WifiMethod::Diff, WifiMethod::Profile, WifiMethod::Trilat];

    /// The strategy name.
    pub fn name(self) -> &'static str {
        self.source().name()
    }

    /// Inverse of [`WifiMethod::name`].
    pub fn from_name(name: &str) -> Option<WifiMethod> {
        WifiMethod::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The fix source it produces.
    pub fn source(self) -> FixSource {
        match self {
            WifiMethod::Knn => FixSource::Wifi,
            WifiMethod::Diff => FixSource::WifiDiff,
            WifiMethod::Profile => FixSource::WifiProfile,
            WifiMethod::Trilat => FixSource::WifiTrilat,
        }
    }
}

/// Dead-reckoned displacement from where an earlier scan was taken to the current place (site frame),
/// given by the caller when dead reckoning runs: profile matching uses it for the history, the other
/// methods to align the averaged scans (`wifi.use_dr_alignment`). `t_s` is the time the earlier scan was
/// passed to [`WifiLocator::locate`] with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileLink {
    /// Time of the earlier scan, seconds.
    pub t_s: f64,
    /// Displacement east, metres.
    pub dx_m: f64,
    /// Displacement north, metres.
    pub dy_m: f64,
}

/// A computed WiFi position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixPosition {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
    /// Building.
    pub building: i32,
    /// Covariance, m^2 (symmetric positive definite).
    pub cov_xy_m2: [[f64; 2]; 2],
    /// Standard deviation per axis, metres.
    pub sigma_m: f64,
}

/// The outcome of one scan: a position (or none) and why it was accepted or rejected.
#[derive(Clone, Debug, PartialEq)]
pub struct WifiFix {
    /// Scan time, seconds.
    pub t_s: f64,
    /// Method used.
    pub method: WifiMethod,
    /// True when every check passed.
    pub accepted: bool,
    /// Why it was accepted or refused (one of [`Reason::WIFI`]).
    pub reason: Reason,
    /// The position when one was computed (also for fixes rejected by the history or DOP check).
    pub position: Option<FixPosition>,
    /// APs of the scan that are in the map.
    pub known_ap_count: usize,
    /// APs used after preprocessing (threshold, averaging).
    pub ap_count: usize,
    /// Match cost: RMS dB per AP (KNN), per AP pair (diff), sqrt of the DTW cost (profile), RSS residual RMS
    /// (trilat); NaN when nothing was matched.
    pub cost: f64,
    /// HDOP of a trilateration, NaN for the other methods.
    pub hdop: f64,
    /// Distance to the history reference, NaN without history.
    pub history_distance_m: f64,
    /// The RPs the position was averaged from (KNN, diff, profile), best first.
    pub neighbours: Vec<Neighbour>,
    /// Selected RPs dropped by the spread check.
    pub dropped_rps: usize,
    /// Earlier scans the profile used (0: the profile method fell back to the single scan).
    pub profile_scans: usize,
    /// The device RSS offset subtracted from the scan, dB (0 with `wifi.use_device_offset` off).
    pub device_offset_db: f64,
    /// Scans averaged into the matched fingerprint (fig. 5-1; the current one included).
    pub averaged_scans: usize,
    /// True when the averaged scans were aligned by dead reckoning and the estimate moved to the current
    /// place by their mean displacement.
    pub dr_aligned: bool,
    /// How well the scan matched (fingerprint methods, when a position was computed).
    pub quality: Option<MatchQuality>,
    /// The sigma per axis the map's error model gives a fix that matched this well, metres (NaN: the map
    /// has no model for this method, and the position's sigma is the spread of its RPs).
    pub learned_sigma_m: f64,
}

impl WifiFix {
    fn new(t_s: f64, method: WifiMethod) -> WifiFix {
        WifiFix {
            t_s,
            method,
            accepted: false,
            reason: Reason::Accepted,
            position: None,
            known_ap_count: 0,
            ap_count: 0,
            cost: f64::NAN,
            hdop: f64::NAN,
            history_distance_m: f64::NAN,
            neighbours: Vec::new(),
            dropped_rps: 0,
            profile_scans: 0,
            device_offset_db: 0.0,
            averaged_scans: 0,
            dr_aligned: false,
            quality: None,
            learned_sigma_m: f64::NAN,
        }
    }

    fn reject(mut self, why: Reason) -> WifiFix {
        self.accepted = false;
        self.reason = why;
        self
    }

    /// The fix as offered to a filter (`used` = accepted; no innovation yet); `None` without a position.
    pub fn to_fix_record(&self) -> Option<FixRecord> {
        let p = self.position?;
        Some(FixRecord {
            t_s: self.t_s,
            source: self.method.source(),
            x_m: p.x_m,
            y_m: p.y_m,
            sigma_m: p.sigma_m,
            used: self.accepted,
            reason: self.reason,
            innovation_m: f64::NAN,
            cost: self.cost,
        })
    }
}

#[derive(Clone, Debug, Default)]
struct StoredScan {
    t_s: f64,
    aps: Vec<u32>,
    rss_dbm: Vec<f64>,
}

/// Streaming WiFi positioning with one method. Feed scans in time order with [`WifiLocator::locate`].
#[derive(Clone, Debug)]
pub struct WifiLocator {
    cfg: WifiConfig,
    method: WifiMethod,
    last_t_s: Option<f64>,
    recent: VecDeque<StoredScan>,
    earlier: VecDeque<StoredScan>,
    history: VecDeque<(f64, f64, f64)>,
    spare: Vec<StoredScan>,
    known: Vec<(u32, f64)>,
    raw: PreparedScan,
    offset: OffsetEstimator,
    current: PreparedScan,
    averaged: PreparedScan,
    /// Mean dead-reckoned displacement from the averaged scans to the current place (DR alignment).
    shift_m: [f64; 2],
    knn: KnnScratch,
    selected: Vec<Neighbour>,
    ranked: Vec<Neighbour>,
    profile: ProfileScratch,
    places: PlaceScratch,
    place_out: Vec<Place>,
    merge: Vec<(u32, f64, u32)>,
}

impl WifiLocator {
    /// A locator with a validated configuration.
    pub fn new(cfg: &WifiConfig, method: WifiMethod) -> Result<WifiLocator> {
        cfg.validate()?;
        Ok(WifiLocator {
            cfg: cfg.clone(),
            method,
            last_t_s: None,
            recent: VecDeque::new(),
            earlier: VecDeque::new(),
            history: VecDeque::new(),
            spare: Vec::new(),
            known: Vec::new(),
            raw: PreparedScan::default(),
            offset: OffsetEstimator::default(),
            current: PreparedScan::default(),
            averaged: PreparedScan::default(),
            shift_m: [0.0; 2],
            knn: KnnScratch::default(),
            selected: Vec::new(),
            ranked: Vec::new(),
            profile: ProfileScratch::default(),
            places: PlaceScratch::default(),
            place_out: Vec::new(),
            merge: Vec::new(),
        })
    }

    /// The method.
    pub fn method(&self) -> WifiMethod {
        self.method
    }

    /// The configuration.
    pub fn config(&self) -> &WifiConfig {
        &self.cfg
    }

    /// Forgets every earlier scan and fix (e.g. at the start of a new walk).
    pub fn reset(&mut self) {
        self.last_t_s = None;
        while let Some(s) = self.recent.pop_front() {
            self.spare.push(s);
        }
        while let Some(s) = self.earlier.pop_front() {
            self.spare.push(s);
        }
        self.history.clear();
        self.offset.reset();
    }

    /// Locates one scan taken at `t_s`. `scan` is (AP index into `map`, RSS dBm) in any order; indices the
    /// map does not have (e.g. [`super::UNKNOWN_AP`]) are ignored. `links` gives, for profile matching, the
    /// dead-reckoned displacement since earlier scans (the caller keeps it to the last 10 steps); the
    /// other methods ignore it. Never panics; every refusal is a fix without position and a reason.
    pub fn locate(&mut self, map: &RadioMap, t_s: f64, scan: &[(u32, f64)], links: &[ProfileLink]) -> WifiFix {
        let fix = WifiFix::new(t_s, self.method);
        if !t_s.is_finite() || self.last_t_s.is_some_and(|last| t_s < last) {
            return fix.reject(Reason::InvalidTime);
        }
        if map.rp_count() < 2 {
            return fix.reject(Reason::RadioMapTooSmall);
        }
        let c = &self.cfg;
        if scan.iter().any(|&(_, r)| !r.is_finite() || r > c.max_valid_rss_dbm || r < c.min_valid_rss_dbm) {
            return fix.reject(Reason::RssOutOfRange);
        }
        self.known.clear();
        self.known.extend(scan.iter().copied().filter(|&(ap, _)| (ap as usize) < map.ap_count()));
        self.known.sort_by_key(|e| e.0);
        if self.known.windows(2).any(|w| w[0].0 == w[1].0) {
            return fix.reject(Reason::DuplicateAp);
        }
        let mut fix = fix;
        fix.known_ap_count = self.known.len();
        if self.known.is_empty() {
            return fix.reject(Reason::NoKnownAp);
        }
        self.last_t_s = Some(t_s);
        // The device offset, estimated from the scan as read (above the threshold) and the walk so far.
        let delta = if c.use_device_offset {
            self.raw.clear();
            for &(ap, r) in &self.known {
                if r >= c.min_rss_dbm {
                    self.raw.aps.push(ap);
                    self.raw.rss_dbm.push(r);
                }
            }
            self.raw.finish(map.missing_rss_dbm());
            if self.raw.len() >= c.min_aps_count {
                self.offset.observe(map, &self.raw, c);
            }
            self.offset.offset_db(c)
        } else {
            0.0
        };
        fix.device_offset_db = delta;
        // Preprocessing (fig. 5-1) at the map's level: offset, threshold, then the average of the latest
        // scans.
        self.current.clear();
        for &(ap, r) in &self.known {
            let r = r - delta;
            if r >= c.min_rss_dbm {
                self.current.aps.push(ap);
                self.current.rss_dbm.push(r);
            }
        }
        self.current.finish(map.missing_rss_dbm());
        self.push_recent(t_s);
        let (count, aligned) = self.average(t_s, map.missing_rss_dbm(), links);
        fix.averaged_scans = count;
        fix.dr_aligned = aligned;
        let fix = self.match_scan(map, fix, links);
        self.push_earlier(t_s);
        fix
    }

    /// The RMS fingerprint distance (2-2) of the last located scan to every RP, as it was matched for
    /// itself: the device offset removed, RSS below `wifi.min_rss_dbm` dropped, not averaged with the
    /// earlier scans (a filter that weighs every scan on its own wants them independent). Empty before the
    /// first scan, or when that scan had fewer than `wifi.min_aps_count` APs above the threshold.
    pub fn distances_to_rps(&mut self, map: &RadioMap, out: &mut Vec<f64>) {
        out.clear();
        if self.last_t_s.is_none() || self.current.len() < self.cfg.min_aps_count {
            return;
        }
        super::calibration::rms_to_all(map, &self.current, &mut self.knn.pass, out);
    }

    fn take_spare(&mut self) -> StoredScan {
        self.spare.pop().unwrap_or_default()
    }

    fn push_recent(&mut self, t_s: f64) {
        let mut s = self.take_spare();
        s.t_s = t_s;
        s.aps.clear();
        s.aps.extend_from_slice(&self.current.aps);
        s.rss_dbm.clear();
        s.rss_dbm.extend_from_slice(&self.current.rss_dbm);
        self.recent.push_back(s);
        while self.recent.len() > self.cfg.average_scans_count {
            if let Some(old) = self.recent.pop_front() {
                self.spare.push(old);
            }
        }
    }

    fn push_earlier(&mut self, t_s: f64) {
        if self.method != WifiMethod::Profile {
            return;
        }
        let mut s = self.take_spare();
        s.t_s = t_s;
        s.aps.clear();
        s.aps.extend_from_slice(&self.current.aps);
        s.rss_dbm.clear();
        s.rss_dbm.extend_from_slice(&self.current.rss_dbm);
        self.earlier.push_back(s);
        while self.earlier.len() > self.cfg.profile_max_scans_count {
            if let Some(old) = self.earlier.pop_front() {
                self.spare.push(old);
            }
        }
    }

    /// Per-AP mean over the recent scans no older than `average_max_age_s` (an AP missing from some of
    /// them is averaged over the scans that heard it). With DR alignment (links given), only the scans
    /// with a finite link take part and `shift_m` becomes their mean displacement to the current place
    /// (the current scan's is zero): the average describes the centroid of their places, not the current
    /// one. Returns the number of scans averaged and whether they were aligned.
    fn average(&mut self, t_s: f64, missing: f64, links: &[ProfileLink]) -> (usize, bool) {
        let aligned = self.cfg.use_dr_alignment && !links.is_empty();
        let link_of = |s: &StoredScan| -> Option<[f64; 2]> {
            if s.t_s == t_s {
                return Some([0.0, 0.0]);
            }
            links
                .iter()
                .find(|l| (l.t_s - s.t_s).abs() <= 1e-6 && l.dx_m.is_finite() && l.dy_m.is_finite())
                .map(|l| [l.dx_m, l.dy_m])
        };
        let max_age = self.cfg.average_max_age_s;
        let take = |s: &StoredScan| t_s - s.t_s <= max_age && (!aligned || link_of(s).is_some());
        self.shift_m = [0.0, 0.0];
        let mut count = 0usize;
        for s in self.recent.iter().filter(|s| take(s)) {
            count += 1;
            if aligned {
                let d = link_of(s).unwrap_or([0.0, 0.0]);
                self.shift_m[0] += d[0];
                self.shift_m[1] += d[1];
            }
        }
        if count > 0 {
            self.shift_m[0] /= count as f64;
            self.shift_m[1] /= count as f64;
        }
        if count <= 1 {
            // Only the current scan: nothing to merge.
            self.shift_m = [0.0, 0.0];
            self.averaged.clear();
            self.averaged.aps.extend_from_slice(&self.current.aps);
            self.averaged.rss_dbm.extend_from_slice(&self.current.rss_dbm);
            self.averaged.finish(missing);
            return (1, false);
        }
        self.merge.clear();
        for s in self.recent.iter().filter(|s| take(s)) {
            for (ap, r) in s.aps.iter().zip(&s.rss_dbm) {
                self.merge.push((*ap, *r, 1));
            }
        }
        self.merge.sort_by_key(|e| e.0);
        self.averaged.clear();
        let mut i = 0;
        while i < self.merge.len() {
            let ap = self.merge[i].0;
            let (mut sum, mut n) = (0.0, 0u32);
            while i < self.merge.len() && self.merge[i].0 == ap {
                sum += self.merge[i].1;
                n += self.merge[i].2;
                i += 1;
            }
            self.averaged.aps.push(ap);
            self.averaged.rss_dbm.push(sum / n as f64);
        }
        self.averaged.finish(missing);
        (count, aligned)
    }

    fn match_scan(&mut self, map: &RadioMap, mut fix: WifiFix, links: &[ProfileLink]) -> WifiFix {
        let cfg = self.cfg.clone();
        // Criteria 1-3 judge the averaged scan for every method, so profile matching accepts the scans the
        // single-scan method accepts and changes only where it puts them.
        let scan = &self.averaged;
        fix.ap_count = scan.len();
        if scan.len() < cfg.min_aps_count {
            let why = if fix.known_ap_count >= cfg.min_aps_count { Reason::WeakRss } else { Reason::TooFewAps };
            return fix.reject(why);
        }
        // Estimates from the averaged scan describe the centroid of its scans' places (DR alignment moves
        // them here); profile estimates are already at the current place.
        let mut apply_shift = true;
        let estimate: std::result::Result<KnnEstimate, Reason> = match self.method {
            WifiMethod::Knn | WifiMethod::Diff => {
                let metric = if self.method == WifiMethod::Knn {
                    Metric::Euclidean
                } else {
                    Metric::Differential {
                        max_aps: cfg.diff_max_aps_count,
                        min_coverage_ratio: cfg.diff_min_coverage_ratio,
                    }
                };
                // More candidates than k: the ones beyond k tell whether another place matches too.
                nearest_rps(map, scan, metric, cfg.k_nearest.max(RIVAL_CANDIDATES), &mut self.knn, &mut self.selected);
                fix.cost = self.selected.first().map_or(f64::NAN, |n| n.rms_db);
                let limit = if self.method == WifiMethod::Knn { cfg.max_best_rms_db } else { cfg.max_best_diff_rms_db };
                combine(map, first_k(&self.selected, cfg.k_nearest), &cfg, limit)
            }
            WifiMethod::Profile => {
                apply_shift = false;
                let k = cfg.k_nearest.max(RIVAL_CANDIDATES);
                nearest_rps(map, scan, Metric::Euclidean, k, &mut self.knn, &mut self.selected);
                let best_rms = self.selected.first().map_or(f64::NAN, |n| n.rms_db);
                fix.cost = best_rms;
                if cfg.max_best_rms_db > 0.0 && best_rms > cfg.max_best_rms_db {
                    Err(Reason::MinDistanceAboveThreshold)
                } else {
                    // The earlier scans the caller linked, oldest first.
                    let mut earlier: Vec<EarlierScan<'_>> = Vec::with_capacity(links.len());
                    for s in self.earlier.iter() {
                        if let Some(l) = links.iter().find(|l| (l.t_s - s.t_s).abs() <= 1e-6) {
                            if l.dx_m.is_finite() && l.dy_m.is_finite() {
                                earlier.push(EarlierScan {
                                    aps: &s.aps,
                                    rss_dbm: &s.rss_dbm,
                                    dx_m: l.dx_m,
                                    dy_m: l.dy_m,
                                });
                            }
                        }
                    }
                    fix.profile_scans = earlier.len();
                    if earlier.is_empty() {
                        // No history: the single-scan method (`wifi`) on the averaged scan.
                        apply_shift = true;
                        combine(map, first_k(&self.selected, cfg.k_nearest), &cfg, 0.0)
                    } else if cfg.profile_match_mode == "place" {
                        let avg = (fix.dr_aligned && fix.averaged_scans > 1).then_some((&self.averaged, self.shift_m));
                        rank_places(map, &cfg, &self.current, avg, &earlier, &mut self.places, &mut self.place_out);
                        self.place_out.truncate(cfg.k_nearest);
                        fix.cost = self.place_out.first().map_or(f64::NAN, |p| p.neighbour.rms_db);
                        combine_places(map, &self.place_out, &cfg, 0.0)
                    } else {
                        let k = cfg.profile_candidates_count.max(cfg.k_nearest);
                        let current = &self.current;
                        nearest_rps(map, current, Metric::Euclidean, k, &mut self.knn, &mut self.selected);
                        rank_candidates(
                            map,
                            &cfg,
                            current,
                            &earlier,
                            &self.selected,
                            &mut self.profile,
                            &mut self.ranked,
                        );
                        self.ranked.truncate(cfg.k_nearest);
                        fix.cost = self.ranked.first().map_or(f64::NAN, |n| n.distance);
                        combine(map, &self.ranked, &cfg, 0.0)
                    }
                }
            }
            WifiMethod::Trilat => self.trilat(map, &cfg, &mut fix),
        };
        let mut est = match estimate {
            Ok(e) => e,
            Err(why) => return fix.reject(why),
        };
        if apply_shift {
            // DR alignment: from the centroid of the averaged scans' places to the current place.
            est.x_m += self.shift_m[0];
            est.y_m += self.shift_m[1];
        }
        fix.dropped_rps = est.dropped;
        if self.method != WifiMethod::Trilat {
            let q = self.match_quality(map, &cfg, &est);
            fix.quality = Some(q);
            // The survey's own verdict on fixes that matched this well, in place of the RPs' spread.
            if let Some(model) = map.error_model().filter(|m| m.applies_to(self.method)) {
                fix.learned_sigma_m = model.sigma_for(&q).map_or(f64::NAN, |s| s.max(cfg.min_sigma_m));
            }
        }
        let (cov_xy_m2, sigma_m) = if fix.learned_sigma_m.is_finite() {
            let v = fix.learned_sigma_m * fix.learned_sigma_m;
            ([[v, 0.0], [0.0, v]], fix.learned_sigma_m)
        } else {
            (est.cov_xy_m2, est.sigma_m)
        };
        fix.position = Some(FixPosition {
            x_m: est.x_m,
            y_m: est.y_m,
            floor: est.floor,
            building: est.building,
            cov_xy_m2,
            sigma_m,
        });
        fix.neighbours = est.kept;
        if !(est.x_m.is_finite() && est.y_m.is_finite()) {
            fix.position = None;
            return fix.reject(Reason::TrilatNotConverged);
        }
        if self.method == WifiMethod::Trilat && fix.hdop > cfg.max_trilat_hdop {
            return fix.reject(Reason::DopAboveThreshold);
        }
        // Level-1 criterion 5: the median of the recent fixes as the reference, the gate widening with
        // the time since the newest of them. Every fix that got this far enters the history, so a real
        // jump is followed after a couple of scans while a lone outlier is refused.
        if cfg.use_history_check {
            let t = fix.t_s;
            while self.history.front().is_some_and(|h| t - h.0 > cfg.history_max_age_s) {
                self.history.pop_front();
            }
            if !self.history.is_empty() {
                let mut xs: Vec<f64> = self.history.iter().map(|h| h.1).collect();
                let mut ys: Vec<f64> = self.history.iter().map(|h| h.2).collect();
                // The history is not empty here.
                let (rx, ry) =
                    (median_in_place(&mut xs).unwrap_or(f64::NAN), median_in_place(&mut ys).unwrap_or(f64::NAN));
                let newest = self.history.iter().map(|h| h.0).fold(f64::NEG_INFINITY, f64::max);
                let d = (est.x_m - rx).hypot(est.y_m - ry);
                fix.history_distance_m = d;
                let allowed = cfg.max_history_distance_m + cfg.history_speed_mps * (t - newest).max(0.0);
                self.history.push_back((t, est.x_m, est.y_m));
                while self.history.len() > cfg.history_fixes_count {
                    self.history.pop_front();
                }
                if d > allowed {
                    return fix.reject(Reason::HistoryInconsistent);
                }
            } else {
                self.history.push_back((t, est.x_m, est.y_m));
            }
        }
        fix.accepted = true;
        fix.reason = Reason::Accepted;
        fix
    }

    /// The quality of the single-scan match in `selected` (nearest first) that gave `est`.
    fn match_quality(&self, map: &RadioMap, cfg: &WifiConfig, est: &KnnEstimate) -> MatchQuality {
        let scan = &self.averaged;
        let best = self.selected.first();
        let s2 = cfg.min_sigma_m * cfg.min_sigma_m;
        let spread_m = (0.5 * (est.cov_xy_m2[0][0] + est.cov_xy_m2[1][1] - 2.0 * s2)).max(0.0).sqrt();
        let shared = best.map_or(0, |n| map.common_count(n.rp as usize, scan));
        let d_best = best.map_or(f64::NAN, |n| n.distance);
        let floor = best.map(|n| (map.rp_floor(n.rp as usize), map.rp_building(n.rp as usize)));
        // The first candidate elsewhere: away from the estimate, or on another floor or building.
        let elsewhere = |n: &&Neighbour| {
            let rp = n.rp as usize;
            let [x, y] = map.rp_xy(rp);
            Some((map.rp_floor(rp), map.rp_building(rp))) != floor
                || (x - est.x_m).hypot(y - est.y_m) > cfg.max_rp_spread_m
        };
        let rival = self.selected.iter().find(elsewhere).or(self.selected.last()).map_or(f64::NAN, |n| n.distance);
        MatchQuality {
            best_rms_db: best.map_or(f64::NAN, |n| n.rms_db),
            spread_m,
            ap_count: scan.len(),
            shared_ap_ratio: if scan.is_empty() { 0.0 } else { shared as f64 / scan.len() as f64 },
            rival_ratio: if d_best > 0.0 { rival / d_best } else { f64::INFINITY },
        }
    }

    fn trilat(
        &mut self,
        map: &RadioMap,
        cfg: &WifiConfig,
        fix: &mut WifiFix,
    ) -> std::result::Result<KnnEstimate, Reason> {
        let scan = &self.averaged;
        // Floor and building from the fingerprints (the AP models are 2-D); then only the models of that
        // floor, as an AP on another floor is attenuated by the floors in between, which (5-1) ignores.
        nearest_rps(map, scan, Metric::Euclidean, cfg.k_nearest, &mut self.knn, &mut self.selected);
        let mut relaxed = cfg.clone();
        relaxed.use_rp_spread_check = false;
        let (floor, building) = combine(map, &self.selected, &relaxed, 0.0).map_or((0, 0), |e| (e.floor, e.building));
        let mut obs: Vec<TrilatObs> = scan
            .aps
            .iter()
            .zip(&scan.rss_dbm)
            .filter_map(|(ap, r)| map.ap_model(*ap as usize).map(|m| TrilatObs { model: *m, rss_dbm: *r }))
            .filter(|o| o.model.floor.is_none_or(|f| f == floor))
            .collect();
        if cfg.trilat_max_aps_count > 0 && obs.len() > cfg.trilat_max_aps_count {
            // The strongest APs: the nearest ones, where a dB of shadowing is the fewest metres of range.
            obs.sort_by(|a, b| b.rss_dbm.total_cmp(&a.rss_dbm).then(a.model.x_m.total_cmp(&b.model.x_m)));
            obs.truncate(cfg.trilat_max_aps_count);
        }
        if obs.len() < cfg.trilat_min_aps_count {
            return Err(Reason::TooFewModelledAps);
        }
        let Some(sol) = trilaterate(&obs, cfg.trilat_min_range_m, cfg.trilat_max_iterations_count) else {
            return Err(Reason::TrilatNotConverged);
        };
        let b = map.bbox_m();
        let m = cfg.trilat_max_outside_map_m;
        if sol.x_m < b[0] - m || sol.x_m > b[2] + m || sol.y_m < b[1] - m || sol.y_m > b[3] + m {
            return Err(Reason::TrilatNotConverged);
        }
        fix.cost = sol.residual_rms_db;
        fix.hdop = sol.hdop;
        let s2 = cfg.min_sigma_m * cfg.min_sigma_m;
        let cov = [[sol.cov_xy_m2[0][0] + s2, sol.cov_xy_m2[0][1]], [sol.cov_xy_m2[1][0], sol.cov_xy_m2[1][1] + s2]];
        Ok(KnnEstimate {
            x_m: sol.x_m,
            y_m: sol.y_m,
            floor,
            building,
            cov_xy_m2: cov,
            sigma_m: ((cov[0][0] + cov[1][1]) / 2.0).sqrt(),
            kept: Vec::new(),
            dropped: 0,
            spread_m: 0.0,
        })
    }
}

/// The first `k` of `ranked` (all when fewer).
fn first_k(ranked: &[Neighbour], k: usize) -> &[Neighbour] {
    &ranked[..k.min(ranked.len())]
}

/// Locates each scan on its own (no averaging across scans, no history): the mode of fingerprint tables
/// such as UJIIndoorLoc, where rows are independent. Uses a fresh state per scan.
pub fn locate_independent(
    map: &RadioMap,
    cfg: &WifiConfig,
    method: WifiMethod,
    scans: &[Vec<(u32, f64)>],
) -> Result<Vec<WifiFix>> {
    let mut c = cfg.clone();
    c.average_scans_count = 1;
    c.use_history_check = false;
    let mut loc = WifiLocator::new(&c, method)?;
    Ok(scans
        .iter()
        .map(|s| {
            loc.reset();
            loc.locate(map, 0.0, s, &[])
        })
        .collect())
}
