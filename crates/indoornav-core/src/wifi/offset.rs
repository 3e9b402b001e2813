//! Online estimation of the test phone's RSS offset against the radio map (device diversity, 5.2.2).
//!
//! Two phones in the same place read the same AP differently, mostly by a constant: the receiver's gain
//! `G_RC` of (5-9) adds to every RSS of a scan. On ipin2023-floor0 the SM-G930F reads about 6-8 dB below
//! the SM-A520F at the same spot. The differential fingerprints of 5-13 cancel such an offset, at the cost of
//! doubling the noise per component; here we estimate it instead and subtract it from every scan before
//! thresholding and matching, so plain KNN (2-2), profiles and trilateration all see the map's level.
//!
//! Per scan: the `device_offset_rps_count` best RPs by the differential distance (blind to the offset, with
//! its coverage rule), and the median of `q_a - r_a` over the APs each of them shares with the scan. The
//! offset applied is the median of the last `device_offset_window_count` per-scan estimates of the walk,
//! shrunk towards zero while few scans have been seen (`n / (n + device_offset_prior_count)`), and held
//! within `max_device_offset_db`. A phone's offset is a property of the phone, so one walk-long estimate is
//! far steadier than one per scan; the shrinkage keeps the first scans of a walk close to "no offset", where
//! a single scan's estimate is least reliable. Causal: the estimate uses the current and earlier scans only.

use std::collections::VecDeque;

use super::config::WifiConfig;
use super::knn::{nearest_rps, KnnScratch, Metric, Neighbour};
use super::radiomap::{PreparedScan, RadioMap};
use crate::stats::median_in_place;

/// The running estimate of one walk, with its buffers.
#[derive(Clone, Debug, Default)]
pub struct OffsetEstimator {
    window: VecDeque<f64>,
    /// Per-scan estimates of the walk so far (the shrinkage counts them all, not only the window's).
    seen: usize,
    diffs: Vec<f64>,
    sorted: Vec<f64>,
    nearest: Vec<Neighbour>,
    knn: KnnScratch,
}

impl OffsetEstimator {
    /// Forgets the walk.
    pub fn reset(&mut self) {
        self.window.clear();
        self.seen = 0;
    }

    /// Number of per-scan estimates in the window.
    pub fn len(&self) -> usize {
        self.window.len()
    }

    /// True before the first estimate.
    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }

    /// The per-scan estimate of `scan` (raw RSS above the threshold, the map's APs), pushed into the window;
    /// `None` when no selected RP shares an AP with the scan.
    pub fn observe(&mut self, map: &RadioMap, scan: &PreparedScan, cfg: &WifiConfig) -> Option<f64> {
        let metric = Metric::Differential { max_aps: 0, min_coverage_ratio: cfg.diff_min_coverage_ratio };
        nearest_rps(map, scan, metric, cfg.device_offset_rps_count, &mut self.knn, &mut self.nearest);
        let f = map.missing_rss_dbm();
        self.diffs.clear();
        for n in &self.nearest {
            let (aps, vals) = map.rp_fingerprint(n.rp as usize);
            // Merge of two lists sorted by AP index: the APs both heard.
            let (mut i, mut j) = (0, 0);
            while i < aps.len() && j < scan.aps.len() {
                match aps[i].cmp(&scan.aps[j]) {
                    std::cmp::Ordering::Less => i += 1,
                    std::cmp::Ordering::Greater => j += 1,
                    std::cmp::Ordering::Equal => {
                        self.diffs.push(scan.rss_dbm[j] - (vals[i] + f));
                        i += 1;
                        j += 1;
                    }
                }
            }
        }
        let est = median_in_place(&mut self.diffs)?;
        if !est.is_finite() {
            return None;
        }
        self.window.push_back(est);
        self.seen += 1;
        while self.window.len() > cfg.device_offset_window_count {
            self.window.pop_front();
        }
        Some(est)
    }

    /// The offset to subtract from the walk's scans now, dB (0 before any estimate).
    pub fn offset_db(&mut self, cfg: &WifiConfig) -> f64 {
        self.sorted.clear();
        self.sorted.extend(self.window.iter().copied());
        let Some(m) = median_in_place(&mut self.sorted) else { return 0.0 };
        let n = self.seen as f64;
        let shrunk = m * n / (n + cfg.device_offset_prior_count as f64);
        shrunk.clamp(-cfg.max_device_offset_db, cfg.max_device_offset_db)
    }
}
