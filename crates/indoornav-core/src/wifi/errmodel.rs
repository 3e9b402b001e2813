//! Honest WiFi fixes: an error model learned from the site's own survey.
//!
//! A fix's sigma from the spread of its k RPs says how much the RPs disagree, not how far the fix is from
//! the walker: a scan taken where nobody surveyed matches some RPs elsewhere that agree perfectly with each
//! other. What the survey can tell instead is how wrong fixes of each kind of match actually were: every
//! survey scan is located, as the engine would locate it, against the RPs of the *other* walks only (leave
//! one walk out inside the survey), and its error is known, because the survey labelled where it was taken.
//! Those residuals, binned by how well the scan matched ([`MatchQuality`]), give a small table of sigmas
//! ([`WifiErrorModel`]) stored with the site map; the locator takes a fix's sigma from it.
//!
//! Walks of a survey overlap as much as a user's walk overlaps the survey (a user's walk is one more walk),
//! so the residuals include the scans taken far from every other walk's RPs, which are the dominant error on
//! thinly surveyed floors.

use serde::{Deserialize, Serialize};

use super::config::WifiConfig;
use super::locator::{ProfileLink, WifiLocator, WifiMethod};
use super::radiomap::RadioMap;
use crate::error::{Error, Result};
use crate::qc::Reason;
use crate::sitemap::SiteMap;

/// How well a scan matched the radio map: what the error model bins by. Computed by the locator for every
/// fingerprint fix that got a position.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MatchQuality {
    /// RMS RSS difference per AP of the union to the best RP (criterion 3's quantity), dB.
    pub best_rms_db: f64,
    /// Weighted RMS distance of the kept RPs from the estimate, per axis, metres.
    pub spread_m: f64,
    /// APs of the matched scan (after the threshold and the averaging).
    pub ap_count: usize,
    /// Share of the matched scan's APs the best RP heard too.
    pub shared_ap_ratio: f64,
    /// Fingerprint distance of the best candidate that is not at the estimate (farther than
    /// `wifi.max_rp_spread_m`, or on another floor) over the best RP's distance: near 1, another place
    /// matches about as well. When no such candidate is among the [`RIVAL_CANDIDATES`] nearest, the last
    /// candidate's ratio (a lower bound).
    pub rival_ratio: f64,
}

/// Nearest RPs searched for a rival place ([`MatchQuality::rival_ratio`]).
pub const RIVAL_CANDIDATES: usize = 12;

/// One survey scan located against the other walks' RPs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SurveyResidual {
    /// Walk of the scan (index into `SiteMap::walks`).
    pub walk: u32,
    /// Scan time within the walk, seconds.
    pub t_s: f64,
    /// Where the survey labelled the scan, metres.
    pub true_xy_m: [f64; 2],
    /// The fix, metres (NaN without a position).
    pub fix_xy_m: [f64; 2],
    /// The locator accepted it.
    pub accepted: bool,
    /// Why it was accepted or refused.
    pub reason: Reason,
    /// The fix is on the labelled floor.
    pub floor_hit: bool,
    /// Distance from the labelled position to the nearest RP of the other walks on its floor, metres
    /// (infinite when that floor has none): how well the rest of the survey covers the place.
    pub nearest_rp_m: f64,
    /// The match, when there was one.
    pub quality: Option<MatchQuality>,
}

impl SurveyResidual {
    /// Horizontal error, metres (NaN without a position).
    pub fn error_m(&self) -> f64 {
        (self.fix_xy_m[0] - self.true_xy_m[0]).hypot(self.fix_xy_m[1] - self.true_xy_m[1])
    }
}

/// Earlier scans of a survey walk within this long get a link (the labelled displacement) in the
/// leave-one-walk-out run, as dead reckoning gives the engine's locator.
const LINK_WINDOW_S: f64 = 30.0;

/// Every WiFi RP of `site` located with `method` against the RPs of the other walks, walk by walk in time
/// order with a fresh locator per walk (averaging, the device offset and the history check as in the
/// engine). With `with_links`, each scan is linked to the walk's earlier scans by the labelled
/// displacement (perfect dead reckoning: what the structures' DR-aligned averaging approximates). The map
/// is built with `cfg`; a site with fewer than two walks gives no residuals.
pub fn survey_residuals(
    site: &SiteMap,
    cfg: &WifiConfig,
    method: WifiMethod,
    with_links: bool,
) -> Result<Vec<SurveyResidual>> {
    let mut map = RadioMap::from_site_map(site, cfg)?;
    map.set_error_model(None);
    let walks: std::collections::BTreeSet<u32> = site.wifi_rps.iter().map(|r| r.walk).collect();
    if walks.len() < 2 {
        return Ok(Vec::new());
    }
    let mut loc = WifiLocator::new(cfg, method)?;
    let mut out = Vec::with_capacity(site.wifi_rps.len());
    let mut links: Vec<ProfileLink> = Vec::new();
    for &w in &walks {
        map.exclude_group(Some(w));
        loc.reset();
        let mut rps: Vec<usize> = (0..site.wifi_rps.len()).filter(|&i| site.wifi_rps[i].walk == w).collect();
        rps.sort_by(|&a, &b| site.wifi_rps[a].t_s.total_cmp(&site.wifi_rps[b].t_s));
        for (j, &i) in rps.iter().enumerate() {
            let rp = &site.wifi_rps[i];
            links.clear();
            if with_links {
                for &e in rps[..j].iter().rev() {
                    let prev = &site.wifi_rps[e];
                    if rp.t_s - prev.t_s > LINK_WINDOW_S {
                        break;
                    }
                    links.push(ProfileLink { t_s: prev.t_s, dx_m: rp.x_m - prev.x_m, dy_m: rp.y_m - prev.y_m });
                }
            }
            let fix = loc.locate(&map, rp.t_s, &rp.rss, &links);
            let nearest = nearest_rp_distance_m(&map, rp.x_m, rp.y_m, rp.floor);
            let (fix_xy_m, floor_hit) = match fix.position {
                Some(p) => ([p.x_m, p.y_m], p.floor == rp.floor),
                None => ([f64::NAN; 2], false),
            };
            out.push(SurveyResidual {
                walk: w,
                t_s: rp.t_s,
                true_xy_m: [rp.x_m, rp.y_m],
                fix_xy_m,
                accepted: fix.accepted,
                reason: fix.reason,
                floor_hit,
                nearest_rp_m: nearest,
                quality: fix.quality,
            });
        }
    }
    map.exclude_group(None);
    Ok(out)
}

/// Distance to the nearest RP on `floor` that takes part in matching, metres (infinite: none).
fn nearest_rp_distance_m(map: &RadioMap, x_m: f64, y_m: f64, floor: i32) -> f64 {
    let mut radius = 8.0;
    while radius <= 1024.0 {
        if let Some(rp) = map.nearest_rp(x_m, y_m, floor, radius) {
            let [px, py] = map.rp_xy(rp);
            return (px - x_m).hypot(py - y_m);
        }
        radius *= 4.0;
    }
    f64::INFINITY
}

/// A quantity of [`MatchQuality`] the error model bins by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum ErrorFeature {
    /// [`MatchQuality::best_rms_db`].
    BestRmsDb,
    /// [`MatchQuality::rival_ratio`].
    RivalRatio,
    /// [`MatchQuality::spread_m`].
    SpreadM,
    /// [`MatchQuality::ap_count`].
    ApCount,
    /// [`MatchQuality::shared_ap_ratio`].
    SharedApRatio,
}

impl ErrorFeature {
    /// Every feature.
    pub const ALL: [ErrorFeature; 5] = [
        ErrorFeature::BestRmsDb,
        ErrorFeature::RivalRatio,
        ErrorFeature::SpreadM,
        ErrorFeature::ApCount,
        ErrorFeature::SharedApRatio,
    ];

    /// The stable name (config keys, the map file).
    pub fn name(self) -> &'static str {
        match self {
            ErrorFeature::BestRmsDb => "best_rms_db",
            ErrorFeature::RivalRatio => "rival_ratio",
            ErrorFeature::SpreadM => "spread_m",
            ErrorFeature::ApCount => "ap_count",
            ErrorFeature::SharedApRatio => "shared_ap_ratio",
        }
    }

    /// Inverse of [`ErrorFeature::name`].
    pub fn from_name(name: &str) -> Option<ErrorFeature> {
        ErrorFeature::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The feature's value for a match (always finite: an unbounded rival ratio is capped).
    pub fn value(self, q: &MatchQuality) -> f64 {
        let v = match self {
            ErrorFeature::BestRmsDb => q.best_rms_db,
            ErrorFeature::RivalRatio => q.rival_ratio.min(MAX_RIVAL_RATIO),
            ErrorFeature::SpreadM => q.spread_m,
            ErrorFeature::ApCount => q.ap_count as f64,
            ErrorFeature::SharedApRatio => q.shared_ap_ratio,
        };
        if v.is_finite() {
            v
        } else {
            0.0
        }
    }
}

/// Rival ratios above this all mean "no other place comes close".
const MAX_RIVAL_RATIO: f64 = 10.0;

/// How the error model is learned. One set for every site ([`ErrorModelSettings::STANDARD`]): the table
/// adapts to the site through its own residuals, not through settings.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorModelSettings {
    /// What to bin by (one or two features).
    pub features: Vec<ErrorFeature>,
    /// Fewest accepted residuals for a model; fewer: no model (fixes keep the spread sigma).
    pub min_samples_count: usize,
    /// Residuals per cell the number of bins aims at.
    pub cell_samples_count: usize,
    /// Most bins per feature.
    pub max_bins_count: usize,
    /// The sigma of a cell is the per-axis sigma of the 2-D Gaussian whose radial error has this quantile
    /// where the cell's errors have it.
    pub quantile: f64,
    /// Pseudo-count with which each cell's variance is shrunk towards the whole survey's.
    pub prior_count: usize,
}

impl ErrorModelSettings {
    /// The settings every site map is built with: bins by the best RP's RMS difference and by whether
    /// another place matches about as well, about 60 residuals a cell, at most 4 bins a feature, sigmas
    /// matched at the 80 % quantile of the radial error (the errors have heavier tails than a Gaussian; a
    /// lower quantile would make the tail fixes overconfident), each cell shrunk towards the survey's
    /// sigma with the weight of 20 residuals.
    pub const STANDARD: ErrorModelSettings = ErrorModelSettings {
        features: Vec::new(),
        min_samples_count: 40,
        cell_samples_count: 60,
        max_bins_count: 4,
        quantile: 0.8,
        prior_count: 20,
    };

    /// [`ErrorModelSettings::STANDARD`] with its features.
    pub fn standard() -> ErrorModelSettings {
        ErrorModelSettings {
            features: vec![ErrorFeature::BestRmsDb, ErrorFeature::RivalRatio],
            ..ErrorModelSettings::STANDARD
        }
    }
}

/// The error model of a site map: the survey's own scans located against its other walks
/// ([`survey_residuals`], with links as dead reckoning gives them) and the table fitted to them with
/// [`ErrorModelSettings::standard`]; `None` when the survey has too few walks or residuals.
pub fn learn_error_model(site: &SiteMap, cfg: &WifiConfig, method: WifiMethod) -> Result<Option<WifiErrorModel>> {
    if method == WifiMethod::Trilat {
        return Ok(None); // trilateration fixes carry no match quality
    }
    let residuals = survey_residuals(site, cfg, method, true)?;
    Ok(WifiErrorModel::fit(&residuals, method, &ErrorModelSettings::standard()))
}

/// The learned sigma of a fix, by how well its scan matched: a table over one or two features of
/// [`MatchQuality`] with quantile bin edges from the survey's own residuals.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WifiErrorModel {
    /// The WiFi method whose fixes it describes (its strategy name).
    pub method: String,
    /// What the table bins by, in order ([`ErrorFeature::name`]).
    pub features: Vec<String>,
    /// Inner bin edges per feature, increasing (a feature with `b` bins has `b - 1`).
    pub edges: Vec<Vec<f64>>,
    /// Per-axis sigma of each cell, metres, row-major (the first feature's bin varies slowest).
    pub sigma_m: Vec<f64>,
    /// Residuals in each cell.
    pub counts: Vec<u32>,
    /// The radial-error quantile the sigmas match.
    pub quantile: f64,
    /// Residuals it was learned from.
    pub samples: usize,
    /// Correlation of the error vectors of consecutive accepted scans of a survey walk (0: independent;
    /// kept in [0, `MAX_CORRELATION`]). The fixes of a walk share their errors for many scans (the same
    /// unsurveyed corridor, the averaged scans overlapping): a filter that took each at its own sigma would
    /// count the same error many times.
    #[serde(default)]
    pub error_correlation: f64,
}

/// Largest error correlation kept (a factor of about 14 on the sigma).
pub const MAX_CORRELATION: f64 = 0.99;

/// Correlation of consecutive error vectors within the walks of `residuals` (accepted pairs of the same
/// walk next to each other in `residuals`, which [`survey_residuals`] gives in time order), in
/// [0, [`MAX_CORRELATION`]]; 0 without pairs.
fn consecutive_correlation(residuals: &[SurveyResidual]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for w in residuals.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a.walk != b.walk || !(a.accepted && b.accepted) {
            continue;
        }
        let ea = [a.fix_xy_m[0] - a.true_xy_m[0], a.fix_xy_m[1] - a.true_xy_m[1]];
        let eb = [b.fix_xy_m[0] - b.true_xy_m[0], b.fix_xy_m[1] - b.true_xy_m[1]];
        let dot = ea[0] * eb[0] + ea[1] * eb[1];
        let sq = 0.5 * (ea[0] * ea[0] + ea[1] * ea[1] + eb[0] * eb[0] + eb[1] * eb[1]);
        if dot.is_finite() && sq.is_finite() {
            num += dot;
            den += sq;
        }
    }
    if den > 0.0 {
        (num / den).clamp(0.0, MAX_CORRELATION)
    } else {
        0.0
    }
}

/// Radial-error quantile of a 2-D isotropic Gaussian with unit sigma (Rayleigh): sqrt(-2 ln(1 - q)).
fn rayleigh_quantile(q: f64) -> f64 {
    (-2.0 * (1.0 - q).ln()).sqrt()
}

/// The `q` quantile of `v` (linear interpolation between order statistics), reordering it; NaN when empty.
fn quantile_in_place(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (pos - lo as f64) * (v[hi] - v[lo])
}

impl WifiErrorModel {
    /// Learns the table from the accepted residuals of `method` (see the module documentation); `None`
    /// with fewer than `min_samples_count` of them.
    pub fn fit(residuals: &[SurveyResidual], method: WifiMethod, s: &ErrorModelSettings) -> Option<WifiErrorModel> {
        let samples: Vec<(Vec<f64>, f64)> = residuals
            .iter()
            .filter(|r| r.accepted)
            .filter_map(|r| {
                let q = r.quality.as_ref()?;
                let e = r.error_m();
                e.is_finite().then(|| (s.features.iter().map(|f| f.value(q)).collect(), e))
            })
            .collect();
        let n = samples.len();
        if n < s.min_samples_count.max(1) || s.features.is_empty() {
            return None;
        }
        // Bins per feature so that cells hold about `cell_samples_count` residuals each.
        let cells_wanted = (n as f64 / s.cell_samples_count.max(1) as f64).max(1.0);
        let per = (cells_wanted.powf(1.0 / s.features.len() as f64).floor() as usize).clamp(1, s.max_bins_count.max(1));
        let mut edges = Vec::with_capacity(s.features.len());
        for k in 0..s.features.len() {
            let mut v: Vec<f64> = samples.iter().map(|(f, _)| f[k]).collect();
            let mut e: Vec<f64> = (1..per).map(|i| quantile_in_place(&mut v, i as f64 / per as f64)).collect();
            e.dedup();
            edges.push(e);
        }
        let dims: Vec<usize> = edges.iter().map(|e| e.len() + 1).collect();
        let cells = dims.iter().product::<usize>();
        let mut by_cell: Vec<Vec<f64>> = vec![Vec::new(); cells];
        for (f, e) in &samples {
            by_cell[cell_of(&edges, &dims, f)].push(*e);
        }
        let c = rayleigh_quantile(s.quantile);
        let mut all: Vec<f64> = samples.iter().map(|(_, e)| *e).collect();
        let global = quantile_in_place(&mut all, s.quantile) / c;
        let prior = s.prior_count as f64;
        let mut sigma_m = Vec::with_capacity(cells);
        let mut counts = Vec::with_capacity(cells);
        for errs in &mut by_cell {
            let m = errs.len() as f64;
            let own = if errs.is_empty() { global } else { quantile_in_place(errs, s.quantile) / c };
            // Few residuals in a cell: lean on the whole survey.
            let var = (m * own * own + prior * global * global) / (m + prior).max(1e-9);
            sigma_m.push(var.sqrt());
            counts.push(errs.len() as u32);
        }
        Some(WifiErrorModel {
            method: method.name().to_string(),
            features: s.features.iter().map(|f| f.name().to_string()).collect(),
            edges,
            sigma_m,
            counts,
            quantile: s.quantile,
            samples: n,
            error_correlation: consecutive_correlation(residuals),
        })
    }

    /// The sigma of a fix that matched with `q`, metres; `None` when the table names a feature this build
    /// does not know.
    pub fn sigma_for(&self, q: &MatchQuality) -> Option<f64> {
        let mut f = Vec::with_capacity(self.features.len());
        for name in &self.features {
            f.push(ErrorFeature::from_name(name)?.value(q));
        }
        let dims: Vec<usize> = self.edges.iter().map(|e| e.len() + 1).collect();
        self.sigma_m.get(cell_of(&self.edges, &dims, &f)).copied()
    }

    /// The factor on a fix's sigma that makes a stream of fixes whose errors have this correlation from
    /// one to the next carry, taken as independent, the information they really have: an AR(1) error's
    /// mean over many fixes has the variance of independent ones times (1 + rho) / (1 - rho).
    pub fn correlation_factor(&self) -> f64 {
        let r = self.error_correlation.clamp(0.0, MAX_CORRELATION);
        ((1.0 + r) / (1.0 - r)).sqrt()
    }

    /// Whether it describes fixes of `method`.
    pub fn applies_to(&self, method: WifiMethod) -> bool {
        self.method == method.name()
    }

    /// Checks the table: known features, increasing finite edges, one positive finite sigma per cell.
    pub fn validate(&self) -> Result<()> {
        let bad = |why: String| Err(Error::invalid("WiFi error model", why));
        if WifiMethod::from_name(&self.method).is_none() {
            return bad(format!("unknown WiFi method `{}`", self.method));
        }
        if self.features.is_empty() || self.features.len() != self.edges.len() {
            return bad(format!("{} features with {} edge lists", self.features.len(), self.edges.len()));
        }
        if let Some(f) = self.features.iter().find(|f| ErrorFeature::from_name(f).is_none()) {
            return bad(format!("unknown feature `{f}`"));
        }
        if self.edges.iter().any(|e| e.iter().any(|v| !v.is_finite()) || e.windows(2).any(|w| w[0] >= w[1])) {
            return bad("bin edges must be finite and increasing".into());
        }
        let cells: usize = self.edges.iter().map(|e| e.len() + 1).product();
        if self.sigma_m.len() != cells || self.counts.len() != cells {
            return bad(format!("{cells} cells but {} sigmas and {} counts", self.sigma_m.len(), self.counts.len()));
        }
        if self.sigma_m.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return bad("every sigma must be positive and finite".into());
        }
        if !(0.0..=MAX_CORRELATION).contains(&self.error_correlation) {
            return bad(format!("error correlation {} is not in [0, {MAX_CORRELATION}]", self.error_correlation));
        }
        if !(self.quantile > 0.0 && self.quantile < 1.0) {
            return bad(format!("quantile {} is not in (0, 1)", self.quantile));
        }
        Ok(())
    }
}

/// Row-major cell of feature values `f` (bin of each feature by its inner edges).
fn cell_of(edges: &[Vec<f64>], dims: &[usize], f: &[f64]) -> usize {
    let mut cell = 0;
    for ((e, d), v) in edges.iter().zip(dims).zip(f) {
        cell = cell * d + e.partition_point(|x| x <= v);
    }
    cell
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wifi::synthetic::Rng;

    /// A residual with a known error draw: the fix lies `sigma_m` times a 2-D standard normal from the truth.
    fn residual(rng: &mut Rng, best_rms_db: f64, rival_ratio: f64, sigma_m: f64) -> SurveyResidual {
        let (ex, ey) = (sigma_m * rng.normal(), sigma_m * rng.normal());
        SurveyResidual {
            walk: 0,
            t_s: 0.0,
            true_xy_m: [10.0, 20.0],
            fix_xy_m: [10.0 + ex, 20.0 + ey],
            accepted: true,
            reason: Reason::Accepted,
            floor_hit: true,
            nearest_rp_m: 1.0,
            quality: Some(MatchQuality { best_rms_db, spread_m: 1.0, ap_count: 10, shared_ap_ratio: 1.0, rival_ratio }),
        }
    }

    /// Seeded residuals whose true per-axis sigma is 2 m for a good match (best RMS below 6 dB) and 9 m for
    /// a poor one, whatever the rival ratio: the table must find both, and not invent a rival effect.
    fn two_regimes(seed: u64, n: usize) -> Vec<SurveyResidual> {
        let mut rng = Rng::new(seed);
        (0..n)
            .map(|_| {
                let rms = rng.range(2.0, 10.0);
                let rival = rng.range(1.0, 3.0);
                residual(&mut rng, rms, rival, if rms < 6.0 { 2.0 } else { 9.0 })
            })
            .collect()
    }

    #[test]
    fn the_table_recovers_known_sigmas_by_match_quality() {
        let res = two_regimes(16, 4000);
        let s = ErrorModelSettings { features: vec![ErrorFeature::BestRmsDb], ..ErrorModelSettings::standard() };
        let m = WifiErrorModel::fit(&res, WifiMethod::Knn, &s).expect("enough residuals");
        m.validate().unwrap();
        assert_eq!(m.samples, 4000);
        assert_eq!(m.edges[0].len(), 3, "four bins: {:?}", m.edges);
        let q = |rms: f64| MatchQuality {
            best_rms_db: rms,
            spread_m: 1.0,
            ap_count: 10,
            shared_ap_ratio: 1.0,
            rival_ratio: 2.0,
        };
        // The outer bins lie wholly inside one regime each (edges near 4, 6, 8 dB).
        let good = m.sigma_for(&q(2.5)).unwrap();
        let poor = m.sigma_for(&q(9.5)).unwrap();
        assert!((good - 2.0).abs() < 0.3, "good match: sigma {good}, truth 2 m");
        assert!((poor - 9.0).abs() < 1.0, "poor match: sigma {poor}, truth 9 m");
        // Honest on the whole: about 80 % of the fixes within the Rayleigh 80 % radius of their sigma.
        let c = rayleigh_quantile(0.8);
        let inside = res.iter().filter(|r| r.error_m() <= c * m.sigma_for(r.quality.as_ref().unwrap()).unwrap()).count()
            as f64
            / res.len() as f64;
        assert!((inside - 0.8).abs() < 0.05, "coverage {inside}");
    }

    #[test]
    fn the_error_correlation_of_a_walk_is_recovered() {
        // Errors of an AR(1) process per walk, rho = 0.8: e_i = rho e_(i-1) + sqrt(1 - rho^2) w_i.
        let mut rng = Rng::new(42);
        let rho: f64 = 0.8;
        let mut res = Vec::new();
        for walk in 0..40u32 {
            let mut e = [3.0 * rng.normal(), 3.0 * rng.normal()];
            for _ in 0..100 {
                let g = (1.0 - rho * rho).sqrt();
                e = [rho * e[0] + g * 3.0 * rng.normal(), rho * e[1] + g * 3.0 * rng.normal()];
                let mut r = residual(&mut rng, 4.0, 2.0, 0.0);
                r.walk = walk;
                r.fix_xy_m = [r.true_xy_m[0] + e[0], r.true_xy_m[1] + e[1]];
                res.push(r);
            }
        }
        let m = WifiErrorModel::fit(&res, WifiMethod::Knn, &ErrorModelSettings::standard()).unwrap();
        assert!((m.error_correlation - rho).abs() < 0.03, "{}", m.error_correlation);
        assert!((m.correlation_factor() - 3.0).abs() < 0.3, "sqrt(1.8 / 0.2) = 3: {}", m.correlation_factor());
        // Independent draws: no correlation, factor 1.
        let flat =
            WifiErrorModel::fit(&two_regimes(9, 2000), WifiMethod::Knn, &ErrorModelSettings::standard()).unwrap();
        assert!(flat.error_correlation < 0.05 && flat.correlation_factor() < 1.06, "{}", flat.error_correlation);
    }

    #[test]
    fn a_feature_that_says_nothing_gives_flat_sigmas() {
        let res = two_regimes(7, 4000);
        let s = ErrorModelSettings { features: vec![ErrorFeature::RivalRatio], ..ErrorModelSettings::standard() };
        let m = WifiErrorModel::fit(&res, WifiMethod::Knn, &s).unwrap();
        let (lo, hi) = m.sigma_m.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(hi / lo < 1.25, "rival ratio is independent of the error here: {:?}", m.sigma_m);
    }

    #[test]
    fn too_few_or_refused_residuals_give_no_model() {
        let mut res = two_regimes(3, 30);
        let s = ErrorModelSettings::standard();
        assert!(WifiErrorModel::fit(&res, WifiMethod::Knn, &s).is_none(), "30 < 40 residuals");
        res.extend(two_regimes(4, 30).into_iter().map(|r| SurveyResidual { accepted: false, ..r }));
        assert!(WifiErrorModel::fit(&res, WifiMethod::Knn, &s).is_none(), "refused fixes do not count");
        let no_features = ErrorModelSettings { features: Vec::new(), ..ErrorModelSettings::standard() };
        assert!(WifiErrorModel::fit(&two_regimes(5, 500), WifiMethod::Knn, &no_features).is_none());
    }

    #[test]
    fn two_features_and_the_checks_of_a_stored_table() {
        let m = WifiErrorModel::fit(&two_regimes(11, 3000), WifiMethod::Knn, &ErrorModelSettings::standard()).unwrap();
        m.validate().unwrap();
        assert_eq!(m.features, vec!["best_rms_db", "rival_ratio"]);
        assert_eq!(m.sigma_m.len(), m.edges.iter().map(|e| e.len() + 1).product::<usize>());
        assert_eq!(m.counts.iter().map(|&c| c as usize).sum::<usize>(), 3000);
        assert!(m.applies_to(WifiMethod::Knn) && !m.applies_to(WifiMethod::Profile));
        // Every value lands in some cell, including the ones beyond the edges and the non-finite ones.
        for (rms, rival) in [(-5.0, 0.0), (100.0, 1e9), (f64::NAN, f64::INFINITY)] {
            let q =
                MatchQuality { best_rms_db: rms, spread_m: 0.0, ap_count: 0, shared_ap_ratio: 0.0, rival_ratio: rival };
            let s = m.sigma_for(&q).unwrap();
            assert!(s.is_finite() && s > 0.0);
        }
        let mut bad = m.clone();
        bad.sigma_m[0] = 0.0;
        assert!(bad.validate().is_err());
        let mut bad = m.clone();
        bad.features[0] = "no_such_feature".into();
        assert!(bad.validate().is_err());
        assert_eq!(
            bad.sigma_for(&MatchQuality {
                best_rms_db: 1.0,
                spread_m: 0.0,
                ap_count: 0,
                shared_ap_ratio: 0.0,
                rival_ratio: 1.0
            }),
            None
        );
        let mut bad = m.clone();
        bad.edges[0].reverse();
        assert!(bad.edges[0].len() < 2 || bad.validate().is_err());
        let mut bad = m;
        bad.sigma_m.pop();
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_rayleigh_quantile_is_the_radial_error_s() {
        // Median radial error of a unit 2-D Gaussian: sqrt(2 ln 2).
        assert!((rayleigh_quantile(0.5) - (2.0 * 2f64.ln()).sqrt()).abs() < 1e-12);
        let mut v = vec![3.0, 1.0, 2.0, 4.0];
        assert_eq!(quantile_in_place(&mut v, 0.5), 2.5);
        assert!(quantile_in_place(&mut [], 0.5).is_nan());
    }
}
