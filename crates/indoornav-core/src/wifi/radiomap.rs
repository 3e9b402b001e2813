//! The radio map: the WiFi RPs of a site (thesis 2-1) indexed for fast matching.
//!
//! Every RSS is stored shifted by the missing-value floor, `r' = r - missing_rss_dbm`, so an AP that an RP
//! did not hear has `r' = 0` and needs no storage. The Euclidean distance (2-2) over the union of the APs of
//! a scan `q` and an RP `r` then splits as
//!
//! ```text
//! d^2 = sum_a (q'_a - r'_a)^2 = |r'|^2 + |q'|^2 - 2 q'.r'
//! ```
//!
//! where `|r'|^2` is precomputed per RP and the dot product only touches the RPs that heard one of the
//! scan's APs, found through an inverted index AP -> RPs. A scan of 300 APs against 600 RPs costs one pass
//! over the inverted lists of its APs instead of 600 x 2,000 dense differences.

use crate::error::{Error, Result};
use crate::grid::PointGrid;
use crate::sitemap::{ApEstimate, ApFlag, SiteMap};

use super::config::WifiConfig;
use super::errmodel::WifiErrorModel;

/// AP index standing for "not in this radio map" in scans handed to the locator.
pub const UNKNOWN_AP: u32 = u32::MAX;

/// One reference point given to [`RadioMap::new`]: a position and the RSS per AP index heard there.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RadioPoint {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
    /// Building id (0 where the site has one building).
    pub building: i32,
    /// (AP index, RSS dBm); any order, one entry per AP.
    pub rss: Vec<(u32, f64)>,
}

/// The path-loss model of one localised AP (5-1): `RSS = -10 n log10(d) - A`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApModel {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Path-loss exponent n.
    pub n: f64,
    /// The constant A, dB.
    pub a_db: f64,
    /// Standard deviation of the model's RSS residuals, dB.
    pub sigma_db: f64,
    /// Floor the model was fitted on (trilateration uses only the models of the fix's floor); `None`
    /// when unknown.
    pub floor: Option<i32>,
}

impl ApModel {
    /// The model of an estimate from the site map.
    pub fn from_estimate(e: &ApEstimate) -> ApModel {
        ApModel {
            x_m: e.x_m,
            y_m: e.y_m,
            n: e.path_loss_exponent,
            a_db: e.a_db,
            sigma_db: e.rss_residual_std_db,
            floor: None,
        }
    }

    /// Predicted RSS at (x, y), dBm (5-1 without the shadowing term), the distance clamped to `min_range_m`.
    #[inline]
    pub fn predict_rss_dbm(&self, x_m: f64, y_m: f64, min_range_m: f64) -> f64 {
        let d = (x_m - self.x_m).hypot(y_m - self.y_m).max(min_range_m);
        -10.0 * self.n * d.log10() - self.a_db
    }

    /// Distance at which the model predicts `rss_dbm` (the inverse of 5-1), metres.
    #[inline]
    pub fn range_m(&self, rss_dbm: f64) -> f64 {
        10f64.powf((-rss_dbm - self.a_db) / (10.0 * self.n))
    }
}

/// A scan prepared for matching: in-map APs only, sorted by AP index, RSS above the threshold, and the
/// shifted values `q' = q - missing_rss_dbm`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PreparedScan {
    /// AP indices, strictly increasing.
    pub aps: Vec<u32>,
    /// RSS in dBm, same order.
    pub rss_dbm: Vec<f64>,
    /// `sum q'^2`.
    pub sq: f64,
    /// `sum q'`.
    pub lin: f64,
}

impl PreparedScan {
    /// Empties it, keeping the buffers.
    pub fn clear(&mut self) {
        self.aps.clear();
        self.rss_dbm.clear();
        self.sq = 0.0;
        self.lin = 0.0;
    }

    /// Number of APs.
    pub fn len(&self) -> usize {
        self.aps.len()
    }

    /// True without APs.
    pub fn is_empty(&self) -> bool {
        self.aps.is_empty()
    }

    /// Recomputes the sums from the RSS values for the floor `missing_rss_dbm`.
    pub fn finish(&mut self, missing_rss_dbm: f64) {
        self.sq = 0.0;
        self.lin = 0.0;
        for r in &self.rss_dbm {
            let s = r - missing_rss_dbm;
            self.sq += s * s;
            self.lin += s;
        }
    }
}

/// Per-RP accumulators of one query pass, reused between queries.
#[derive(Clone, Debug, Default)]
pub struct MatchScratch {
    /// `q'.r'` per RP.
    pub dot: Vec<f64>,
    /// Number of APs both heard, per RP.
    pub common: Vec<u32>,
    /// `sum r'^2` over the scan's APs, per RP (differential distance).
    pub sq_in: Vec<f64>,
    /// `sum r'` over the scan's APs, per RP (differential distance).
    pub lin_in: Vec<f64>,
}

/// The WiFi RPs of a site, indexed for matching, with the AP models when the APs were localised.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RadioMap {
    ap_names: Vec<String>,
    min_rss_dbm: f64,
    missing_rss_dbm: f64,
    xy: Vec<[f64; 2]>,
    floor: Vec<i32>,
    building: Vec<i32>,
    rp_sq: Vec<f64>,
    rp_lin: Vec<f64>,
    rp_count: Vec<u32>,
    rp_offsets: Vec<u32>,
    rp_aps: Vec<u32>,
    rp_shifted: Vec<f64>,
    inv_offsets: Vec<u32>,
    inv_rps: Vec<u32>,
    inv_shifted: Vec<f64>,
    models: Vec<Option<ApModel>>,
    bbox: [f64; 4],
    /// The RPs' spatial index (cells of `wifi.profile_max_rp_distance_m`).
    grid: PointGrid,
    /// Group of each RP (the survey walk it came from; empty when the map has none).
    group: Vec<u32>,
    /// True for the RPs that take no part in matching (leave-one-walk-out inside the survey); empty: none.
    excluded: Vec<bool>,
    /// The error model learned from the survey (`errmodel`), when the map has one.
    error_model: Option<WifiErrorModel>,
}

impl RadioMap {
    /// Builds the index. `ap_names` names every AP index the points may use. RSS below
    /// `wifi.min_rss_dbm` is dropped (the same preprocessing as the scans, fig. 5-1).
    ///
    /// Errors: a non-finite position or RSS, an RSS outside the physical range, an AP index out of range,
    /// or an AP twice in one point, each naming the point.
    pub fn new(ap_names: Vec<String>, points: &[RadioPoint], cfg: &WifiConfig) -> Result<RadioMap> {
        cfg.validate()?;
        let n_aps = ap_names.len();
        if n_aps >= UNKNOWN_AP as usize {
            return Err(Error::invalid("radio map", format!("{n_aps} APs is more than the index supports")));
        }
        let f = cfg.missing_rss_dbm;
        let mut map = RadioMap {
            ap_names,
            min_rss_dbm: cfg.min_rss_dbm,
            missing_rss_dbm: f,
            models: vec![None; n_aps],
            ..RadioMap::default()
        };
        map.rp_offsets.push(0);
        let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let mut entries: Vec<(u32, f64)> = Vec::new();
        let mut per_ap = vec![0u32; n_aps + 1];
        for (i, p) in points.iter().enumerate() {
            let what = || format!("radio map point {i}");
            if !p.x_m.is_finite() || !p.y_m.is_finite() {
                return Err(Error::invalid(what(), "position is not finite"));
            }
            entries.clear();
            for &(ap, rss) in &p.rss {
                if ap as usize >= n_aps {
                    return Err(Error::invalid(what(), format!("AP index {ap} out of range (map has {n_aps} APs)")));
                }
                if !rss.is_finite() || rss > cfg.max_valid_rss_dbm || rss < cfg.min_valid_rss_dbm {
                    return Err(Error::invalid(
                        what(),
                        format!(
                            "RSS {rss} dBm of AP {ap} is outside [{}, {}] dBm",
                            cfg.min_valid_rss_dbm, cfg.max_valid_rss_dbm
                        ),
                    ));
                }
                if rss >= cfg.min_rss_dbm {
                    entries.push((ap, rss));
                }
            }
            entries.sort_by_key(|e| e.0);
            if let Some(w) = entries.windows(2).find(|w| w[0].0 == w[1].0) {
                return Err(Error::invalid(what(), format!("AP index {} appears twice", w[0].0)));
            }
            let (mut sq, mut lin) = (0.0, 0.0);
            for &(ap, rss) in &entries {
                let s = rss - f;
                sq += s * s;
                lin += s;
                map.rp_aps.push(ap);
                map.rp_shifted.push(s);
                per_ap[ap as usize + 1] += 1;
            }
            map.rp_sq.push(sq);
            map.rp_lin.push(lin);
            map.rp_count.push(entries.len() as u32);
            map.rp_offsets.push(map.rp_aps.len() as u32);
            map.xy.push([p.x_m, p.y_m]);
            map.floor.push(p.floor);
            map.building.push(p.building);
            bbox = [bbox[0].min(p.x_m), bbox[1].min(p.y_m), bbox[2].max(p.x_m), bbox[3].max(p.y_m)];
        }
        // Inverted index AP -> (RP, r'), RPs in increasing order within each list.
        for a in 1..per_ap.len() {
            per_ap[a] += per_ap[a - 1];
        }
        let mut fill = per_ap.clone();
        map.inv_rps = vec![0; map.rp_aps.len()];
        map.inv_shifted = vec![0.0; map.rp_aps.len()];
        for rp in 0..map.xy.len() {
            let (lo, hi) = (map.rp_offsets[rp] as usize, map.rp_offsets[rp + 1] as usize);
            for e in lo..hi {
                let a = map.rp_aps[e] as usize;
                let slot = fill[a] as usize;
                map.inv_rps[slot] = rp as u32;
                map.inv_shifted[slot] = map.rp_shifted[e];
                fill[a] += 1;
            }
        }
        map.inv_offsets = per_ap;
        if map.xy.is_empty() {
            bbox = [0.0; 4];
        }
        map.bbox = bbox;
        map.grid = PointGrid::build(&map.xy, bbox, cfg.profile_max_rp_distance_m.max(0.1));
        Ok(map)
    }

    /// The radio map of a site map: its WiFi RPs (building 0), its APs by BSSID, and the AP models of
    /// every AP whose flag is `ok` (or unset) and that has an estimate.
    pub fn from_site_map(site: &SiteMap, cfg: &WifiConfig) -> Result<RadioMap> {
        let names: Vec<String> = site.aps.iter().map(|a| a.bssid.clone()).collect();
        let points: Vec<RadioPoint> = site
            .wifi_rps
            .iter()
            .map(|rp| RadioPoint { x_m: rp.x_m, y_m: rp.y_m, floor: rp.floor, building: 0, rss: rp.rss.clone() })
            .collect();
        let mut map = RadioMap::new(names, &points, cfg)?;
        map.group = site.wifi_rps.iter().map(|rp| rp.walk).collect();
        map.error_model = site.wifi_error_model.clone();
        let models = site
            .aps
            .iter()
            .enumerate()
            .map(|(i, a)| match (&a.estimate, a.flag) {
                (Some(e), None | Some(ApFlag::Ok)) => {
                    Some(ApModel { floor: map.dominant_floor(i), ..ApModel::from_estimate(e) })
                }
                _ => None,
            })
            .collect();
        map.set_ap_models(models)?;
        Ok(map)
    }

    /// Attaches AP models (one per AP index, `None` where an AP is not localised). Non-finite models are
    /// refused.
    pub fn set_ap_models(&mut self, models: Vec<Option<ApModel>>) -> Result<()> {
        if models.len() != self.ap_names.len() {
            return Err(Error::invalid(
                "AP models",
                format!("{} models for {} APs", models.len(), self.ap_names.len()),
            ));
        }
        for (i, m) in models.iter().enumerate() {
            if let Some(m) = m {
                let ok = [m.x_m, m.y_m, m.n, m.a_db, m.sigma_db].iter().all(|v| v.is_finite()) && m.n > 0.0;
                if !ok {
                    return Err(Error::invalid("AP models", format!("model of AP {i} is not finite or has n <= 0")));
                }
            }
        }
        self.models = models;
        Ok(())
    }

    /// The error model fixes on this map take their sigma from (`None`: the spread of the RPs).
    pub fn error_model(&self) -> Option<&WifiErrorModel> {
        self.error_model.as_ref()
    }

    /// Attaches (or removes) the error model.
    pub fn set_error_model(&mut self, model: Option<WifiErrorModel>) {
        self.error_model = model;
    }

    /// Group (survey walk) of an RP, `None` when the map has no groups.
    pub fn rp_group(&self, rp: usize) -> Option<u32> {
        self.group.get(rp).copied()
    }

    /// Takes the RPs of `group` out of matching (`None`: every RP takes part again). A map without groups
    /// excludes nothing.
    pub fn exclude_group(&mut self, group: Option<u32>) {
        self.excluded.clear();
        if let (Some(g), false) = (group, self.group.is_empty()) {
            self.excluded.extend(self.group.iter().map(|&x| x == g));
        }
    }

    /// True when an RP takes no part in matching ([`RadioMap::exclude_group`]).
    #[inline]
    pub fn is_excluded(&self, rp: usize) -> bool {
        !self.excluded.is_empty() && self.excluded[rp]
    }

    /// Number of RPs.
    pub fn rp_count(&self) -> usize {
        self.xy.len()
    }

    /// Number of AP indices.
    pub fn ap_count(&self) -> usize {
        self.ap_names.len()
    }

    /// Name (BSSID, or WAP column) of each AP index.
    pub fn ap_names(&self) -> &[String] {
        &self.ap_names
    }

    /// Index of an AP by name.
    pub fn ap_index(&self, name: &str) -> Option<u32> {
        self.ap_names.iter().position(|a| a == name).map(|i| i as u32)
    }

    /// Map indices for a list of names (e.g. `Recording::bssids`), [`UNKNOWN_AP`] where the map lacks one.
    pub fn index_names(&self, names: &[String]) -> Vec<u32> {
        let mut sorted: Vec<(&str, u32)> =
            self.ap_names.iter().enumerate().map(|(i, n)| (n.as_str(), i as u32)).collect();
        sorted.sort_unstable();
        names
            .iter()
            .map(|n| match sorted.binary_search_by(|e| e.0.cmp(n.as_str())) {
                Ok(pos) => sorted[pos].1,
                Err(_) => UNKNOWN_AP,
            })
            .collect()
    }

    /// The RSS threshold applied at build time, dBm.
    pub fn min_rss_dbm(&self) -> f64 {
        self.min_rss_dbm
    }

    /// The missing-value floor, dBm.
    pub fn missing_rss_dbm(&self) -> f64 {
        self.missing_rss_dbm
    }

    /// Position of an RP, metres.
    #[inline]
    pub fn rp_xy(&self, rp: usize) -> [f64; 2] {
        self.xy[rp]
    }

    /// Floor of an RP.
    #[inline]
    pub fn rp_floor(&self, rp: usize) -> i32 {
        self.floor[rp]
    }

    /// Building of an RP.
    #[inline]
    pub fn rp_building(&self, rp: usize) -> i32 {
        self.building[rp]
    }

    /// Number of APs an RP heard above the threshold.
    #[inline]
    pub fn rp_ap_count(&self, rp: usize) -> usize {
        self.rp_count[rp] as usize
    }

    /// `sum r'^2` of an RP.
    #[inline]
    pub fn rp_sq(&self, rp: usize) -> f64 {
        self.rp_sq[rp]
    }

    /// `sum r'` of an RP.
    #[inline]
    pub fn rp_lin(&self, rp: usize) -> f64 {
        self.rp_lin[rp]
    }

    /// The APs of an RP (sorted) and their shifted RSS `r - missing_rss_dbm`.
    #[inline]
    pub fn rp_fingerprint(&self, rp: usize) -> (&[u32], &[f64]) {
        let (lo, hi) = (self.rp_offsets[rp] as usize, self.rp_offsets[rp + 1] as usize);
        (&self.rp_aps[lo..hi], &self.rp_shifted[lo..hi])
    }

    /// An RP's fingerprint as a query scan, into `scan` (cleared first): what leave-one-walk-out checks
    /// inside a survey ask of the other walks' RPs. The map keeps RSS shifted by its floor value; a scan
    /// carries it in dBm.
    pub fn rp_as_scan(&self, rp: usize, scan: &mut PreparedScan) {
        scan.clear();
        let (aps, shifted) = self.rp_fingerprint(rp);
        scan.aps.extend_from_slice(aps);
        scan.rss_dbm.extend(shifted.iter().map(|s| s + self.missing_rss_dbm()));
        scan.finish(self.missing_rss_dbm());
    }

    /// The RPs that heard an AP and their shifted RSS.
    #[inline]
    pub fn ap_rps(&self, ap: usize) -> (&[u32], &[f64]) {
        let (lo, hi) = (self.inv_offsets[ap] as usize, self.inv_offsets[ap + 1] as usize);
        (&self.inv_rps[lo..hi], &self.inv_shifted[lo..hi])
    }

    /// The model of an AP, when it is localised.
    #[inline]
    pub fn ap_model(&self, ap: usize) -> Option<&ApModel> {
        self.models.get(ap).and_then(|m| m.as_ref())
    }

    /// The floor on which an AP was heard by the most RPs (ties: the lower floor); `None` when no RP
    /// heard it. AP localization uses this floor's RPs (the model is 2-D).
    pub fn dominant_floor(&self, ap: usize) -> Option<i32> {
        let (rps, _) = self.ap_rps(ap);
        let mut floors: Vec<(i32, usize)> = Vec::new();
        for &rp in rps {
            let f = self.floor[rp as usize];
            match floors.iter_mut().find(|e| e.0 == f) {
                Some(e) => e.1 += 1,
                None => floors.push((f, 1)),
            }
        }
        floors.into_iter().max_by(|x, y| x.1.cmp(&y.1).then(y.0.cmp(&x.0))).map(|e| e.0)
    }

    /// Number of APs with a model.
    pub fn model_count(&self) -> usize {
        self.models.iter().filter(|m| m.is_some()).count()
    }

    /// Bounding box of the RPs: (x_min, y_min, x_max, y_max), metres.
    pub fn bbox_m(&self) -> [f64; 4] {
        self.bbox
    }

    /// One pass over the inverted lists of the scan's APs: `dot` and `common` per RP.
    pub fn accumulate(&self, scan: &PreparedScan, s: &mut MatchScratch) {
        let n = self.rp_count();
        s.dot.clear();
        s.dot.resize(n, 0.0);
        s.common.clear();
        s.common.resize(n, 0);
        let f = self.missing_rss_dbm;
        for (&ap, &rss) in scan.aps.iter().zip(&scan.rss_dbm) {
            let q = rss - f;
            let (rps, vals) = self.ap_rps(ap as usize);
            for (&rp, &v) in rps.iter().zip(vals) {
                s.dot[rp as usize] += q * v;
                s.common[rp as usize] += 1;
            }
        }
    }

    /// Only `dot` per RP (the Euclidean ranking needs no more; `common` is left untouched).
    pub fn accumulate_dot(&self, scan: &PreparedScan, s: &mut MatchScratch) {
        s.dot.clear();
        s.dot.resize(self.rp_count(), 0.0);
        let f = self.missing_rss_dbm;
        let dot = &mut s.dot[..];
        for (&ap, &rss) in scan.aps.iter().zip(&scan.rss_dbm) {
            let q = rss - f;
            let (lo, hi) = (self.inv_offsets[ap as usize] as usize, self.inv_offsets[ap as usize + 1] as usize);
            for (&rp, &v) in self.inv_rps[lo..hi].iter().zip(&self.inv_shifted[lo..hi]) {
                dot[rp as usize] += q * v;
            }
        }
    }

    /// Like [`RadioMap::accumulate`], and also `sum r'` and `sum r'^2` over the scan's APs per RP: what the
    /// differential distance over the scan's APs needs.
    pub fn accumulate_over_scan(&self, scan: &PreparedScan, s: &mut MatchScratch) {
        let n = self.rp_count();
        for v in [&mut s.dot, &mut s.sq_in, &mut s.lin_in] {
            v.clear();
            v.resize(n, 0.0);
        }
        s.common.clear();
        s.common.resize(n, 0);
        let f = self.missing_rss_dbm;
        for (&ap, &rss) in scan.aps.iter().zip(&scan.rss_dbm) {
            let q = rss - f;
            let (rps, vals) = self.ap_rps(ap as usize);
            for (&rp, &v) in rps.iter().zip(vals) {
                let rp = rp as usize;
                s.dot[rp] += q * v;
                s.common[rp] += 1;
                s.sq_in[rp] += v * v;
                s.lin_in[rp] += v;
            }
        }
    }

    /// Number of APs both the scan and an RP heard (a merge of the two sorted lists).
    pub fn common_count(&self, rp: usize, scan: &PreparedScan) -> usize {
        let (aps, _) = self.rp_fingerprint(rp);
        let (mut i, mut j, mut c) = (0, 0, 0);
        while i < aps.len() && j < scan.aps.len() {
            match aps[i].cmp(&scan.aps[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    c += 1;
                    i += 1;
                    j += 1;
                }
            }
        }
        c
    }

    /// The nearest RP to (x, y) on `floor` within `max_distance_m`, if any.
    pub fn nearest_rp(&self, x_m: f64, y_m: f64, floor: i32, max_distance_m: f64) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        self.for_each_rp_within(x_m, y_m, floor, max_distance_m, |rp, d2| {
            if best.is_none_or(|(b, _)| d2 < b) {
                best = Some((d2, rp));
            }
        });
        best.map(|(_, rp)| rp)
    }

    /// Calls `visit(rp, squared distance)` for every RP on `floor` within `max_distance_m` of (x, y), in
    /// grid order (deterministic).
    pub fn for_each_rp_within(
        &self,
        x_m: f64,
        y_m: f64,
        floor: i32,
        max_distance_m: f64,
        mut visit: impl FnMut(usize, f64),
    ) {
        self.grid.for_each_within(&self.xy, x_m, y_m, max_distance_m, |rp, d2| {
            if self.floor[rp as usize] == floor && !self.is_excluded(rp as usize) {
                visit(rp as usize, d2);
            }
        });
    }

    /// [`RadioMap::for_each_rp_within`] over the RPs of every floor (the horizontal neighbourhood).
    pub fn for_each_rp_within_any_floor(
        &self,
        x_m: f64,
        y_m: f64,
        max_distance_m: f64,
        mut visit: impl FnMut(usize, f64),
    ) {
        self.grid.for_each_within(&self.xy, x_m, y_m, max_distance_m, |rp, d2| {
            if !self.is_excluded(rp as usize) {
                visit(rp as usize, d2);
            }
        });
    }

    /// For every RP, the squared Euclidean distance (2-2, union rule) to `scan` divided by the number of
    /// APs in the union: the mean squared RSS difference per AP, dB^2. One pass over the inverted index.
    pub fn per_ap_distances(&self, scan: &PreparedScan, s: &mut MatchScratch, out: &mut Vec<f64>) {
        self.accumulate(scan, s);
        out.clear();
        out.extend((0..self.rp_count()).map(|rp| {
            let d2 = (self.rp_sq[rp] + scan.sq - 2.0 * s.dot[rp]).max(0.0);
            let union = scan.len() + self.rp_count[rp] as usize - s.common[rp] as usize;
            if union > 0 {
                d2 / union as f64
            } else {
                0.0
            }
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn cfg() -> WifiConfig {
        Config::default().wifi
    }

    fn point(x: f64, y: f64, rss: &[(u32, f64)]) -> RadioPoint {
        RadioPoint { x_m: x, y_m: y, floor: 0, building: 0, rss: rss.to_vec() }
    }

    #[test]
    fn the_split_distance_equals_the_dense_union_distance() {
        let mut c = cfg();
        c.min_rss_dbm = -85.0;
        c.missing_rss_dbm = -100.0;
        let pts = vec![
            point(0.0, 0.0, &[(0, -50.0), (2, -70.0), (3, -90.0)]),
            point(5.0, 0.0, &[(1, -60.0), (2, -65.0)]),
            point(0.0, 5.0, &[]),
        ];
        let map = RadioMap::new(vec!["a".into(), "b".into(), "c".into(), "d".into()], &pts, &c).unwrap();
        // AP 3 at -90 is below the -85 threshold and must be gone from the map.
        assert_eq!(map.rp_ap_count(0), 2);
        let mut q = PreparedScan { aps: vec![0, 1, 3], rss_dbm: vec![-55.0, -62.0, -80.0], ..Default::default() };
        q.finish(c.missing_rss_dbm);
        let mut s = MatchScratch::default();
        map.accumulate(&q, &mut s);
        let f = c.missing_rss_dbm;
        let dense_q = [-55.0, -62.0, f, -80.0];
        let dense_r = [[-50.0, f, -70.0, f], [f, -60.0, -65.0, f], [f, f, f, f]];
        for (rp, dense) in dense_r.iter().enumerate() {
            let want: f64 = dense_q.iter().zip(dense).map(|(a, b)| (a - b) * (a - b)).sum();
            let got = map.rp_sq(rp) + q.sq - 2.0 * s.dot[rp];
            assert!((got - want).abs() < 1e-9, "rp {rp}: {got} vs {want}");
        }
        assert_eq!(s.common, vec![1, 1, 0]);
    }

    #[test]
    fn bad_points_are_refused_with_their_index() {
        let c = cfg();
        let names = vec!["a".to_string(), "b".to_string()];
        let e = RadioMap::new(names.clone(), &[point(0.0, 0.0, &[(0, -50.0), (0, -60.0)])], &c).unwrap_err();
        assert!(e.to_string().contains("point 0") && e.to_string().contains("twice"), "{e}");
        let e = RadioMap::new(names.clone(), &[point(0.0, 0.0, &[]), point(f64::NAN, 0.0, &[])], &c).unwrap_err();
        assert!(e.to_string().contains("point 1"), "{e}");
        let e = RadioMap::new(names.clone(), &[point(0.0, 0.0, &[(5, -50.0)])], &c).unwrap_err();
        assert!(e.to_string().contains("out of range"), "{e}");
        let e = RadioMap::new(names, &[point(0.0, 0.0, &[(1, 10.0)])], &c).unwrap_err();
        assert!(e.to_string().contains("outside"), "{e}");
    }

    #[test]
    fn nearest_rp_respects_floor_and_radius() {
        let mut pts = vec![point(0.0, 0.0, &[]), point(10.0, 0.0, &[]), point(1.0, 0.0, &[])];
        pts[2].floor = 1;
        let map = RadioMap::new(vec![], &pts, &cfg()).unwrap();
        assert_eq!(map.nearest_rp(0.8, 0.0, 0, 3.0), Some(0));
        assert_eq!(map.nearest_rp(0.8, 0.0, 1, 3.0), Some(2));
        assert_eq!(map.nearest_rp(5.0, 0.0, 0, 3.0), None);
        assert_eq!(map.nearest_rp(8.0, 0.5, 0, 3.0), Some(1));
        assert_eq!(map.nearest_rp(f64::NAN, 0.0, 0, 3.0), None);
    }

    #[test]
    fn names_map_to_indices_or_unknown() {
        let map = RadioMap::new(vec!["x".into(), "y".into()], &[], &cfg()).unwrap();
        assert_eq!(map.index_names(&["y".into(), "z".into(), "x".into()]), vec![1, UNKNOWN_AP, 0]);
    }
}
