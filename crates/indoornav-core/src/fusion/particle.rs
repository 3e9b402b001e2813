//! Structure 3 (beyond the thesis): a map-aware particle filter that finds position and heading without a
//! known start.
//!
//! Each particle is a hypothesis of position (east, north), walking heading in the site frame, relative
//! step-length correction and floor. Steps move every particle with its own heading and length noise; the
//! walkable space weighs them (a step into a wall of the plan all but kills a hypothesis, a step off the
//! surveyed corridors costs less, so a walker who leaves them is followed, not lost); WiFi scans and
//! magnetic matches weigh them by how well the place explains the measurement. The weights are resampled
//! when they degenerate, and a share of fresh hypotheses is drawn from the WiFi scan when the cloud stops
//! explaining the scans (the phone was carried somewhere else, or the start was wrong).
//!
//! - Start: from the first scan with enough APs, the particles are drawn around the RPs that match it
//!   (each in proportion to its likelihood), on walkable ground; the headings from the site's compass
//!   (`magnetic::heading`) where the map has one and the field is trusted, with a share of uniform
//!   headings; uniform otherwise. From a known pose, tightly around it.
//! - WiFi likelihood (`wifi::calibration`): each RP among the scan's `wifi_candidates_count` best matches
//!   gets exp(-1/2 ((d - d_best) / sigma)^2) from its fingerprint distance d, with the site's calibrated
//!   width; every other RP gets zero. A particle reads a Gaussian kernel average of the RPs within
//!   the site's kernel radius of it (twice the median error of the survey's own best matches, at least
//!   `wifi_rp_radius_m`), with `wifi_unmapped_ratio` entering at the kernel's weight at the radius (so an
//!   unmapped place is neither confirmed nor refuted), and never less than an outlier floor. The unmapped
//!   value follows the scan's best match (`use_match_quality_for_unmapped`): the survey says how much
//!   likelier a scan that matches that well is off the surveyed paths than on them.
//!   While the cloud explains the scans worse than a cloud at the true place does, each scan's likelihood is
//!   tempered (a run of scans that err alike is not as many independent measurements).
//! - Magnetic likelihood: a mixture over the matcher's candidates inside the cloud's area, each weighted by
//!   its DTW cost and spread by the survey's magnetic error on the floor, with an outlier floor.
//! - Output: the weighted geometric median of the cloud (least expected distance to the user), or, when
//!   that falls off the walkable space, the dominant mode; the covariance is the particles' spread about
//!   it, never below `particle.covariance_floor_m`, mixed with the newest scan's own view as far as the
//!   cloud explains the scans worse than a cloud at the true place would (`use_scan_in_covariance`).
//!
//! Deterministic: the generator is seeded from `particle.seed`. See `docs/algorithms/cold-start.md`.

use serde::{Deserialize, Serialize};

use super::estimator::Estimator;
use super::smoother::{ParticleHistory, SmoothedPoint};
use crate::error::{Error, Result};
use crate::filter::{FilterConfig, FilterInit, FixOutcome, PositionFix};
use crate::magnetic::MagMatch;
use crate::qc::{Level2, Reason};
use crate::random::Rng;
use crate::units::{deg_to_rad, wrap_pi};
use crate::validate::{check_count, check_range};
use crate::walkable::{Cell, WalkableSpace};
use crate::wifi::calibration::{best_distance_db, kernel_edge_weight, kernel_weight, LikelihoodReading};
use crate::wifi::RadioMap;

/// `[particle]`: the particle filter of structure 3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleConfig {
    /// Particles.
    pub particles_count: usize,
    /// Seed of the generator (the filter is deterministic).
    pub rng_seed: u64,
    /// Start from WiFi: particles are drawn this far around each candidate RP (standard deviation), m.
    pub init_position_sigma_m: f64,
    /// Start from WiFi: share of particles with a uniform heading when the compass gives one.
    pub init_uniform_heading_ratio: f64,
    /// The compass's heading uncertainty is never taken below this, deg.
    pub init_min_heading_sigma_deg: f64,
    /// Initial spread of the step-length correction (relative).
    pub init_step_scale_sigma_ratio: f64,
    /// Per-step noise of the step length (relative).
    pub step_length_sigma_ratio: f64,
    /// Per-step noise of the walking heading (a random walk), deg.
    pub heading_step_sigma_deg: f64,
    /// Per-step random walk of the step-length correction (relative).
    pub step_scale_walk_sigma_ratio: f64,
    /// Weight factor of a step that ends off the walkable space where only the survey is missing.
    pub off_map_weight_ratio: f64,
    /// Weight factor of a step that ends in a wall of the plan.
    pub wall_weight_ratio: f64,
    /// WiFi: width of the likelihood in fingerprint distance (RMS per AP) over the best: the site's own
    /// figure (`wifi::calibration`), never below this, dB.
    pub wifi_min_rms_sigma_db: f64,
    /// WiFi: only the RPs that match a scan best count (the rest read as unmatched): the candidates.
    pub wifi_candidates_count: usize,
    /// WiFi: a particle reads a kernel average (sigma half the radius) of the RPs within this distance at
    /// least, m; the site's calibration widens it to its own scale (`wifi::calibration`).
    pub wifi_rp_radius_m: f64,
    /// WiFi: likelihood (relative to the best place's) of a particle with no RP within the radius.
    pub wifi_unmapped_ratio: f64,
    /// WiFi: that likelihood follows how well the scan matches its best RP, by the odds the site's survey
    /// gives (`wifi::calibration`): a scan that matches everything poorly was likely taken off the survey.
    pub use_match_quality_for_unmapped: bool,
    /// WiFi: the likelihood never falls below this share of its peak (an outlier scan cannot kill the
    /// truth).
    pub wifi_outlier_ratio: f64,
    /// WiFi: while the cloud explains the scans worse than a cloud at the true place, each scan's likelihood
    /// is tempered by the power fast / expected, never below this (1: never tempered).
    pub wifi_min_evidence_ratio: f64,
    /// Magnetic: DTW cost per profile point over the best one at which a candidate's weight falls to
    /// exp(-1/2), uT^2.
    pub mm_cost_sigma_ut2: f64,
    /// Magnetic: spatial spread of each candidate's component where the floor has no survey error model
    /// (with one, its sigma), m.
    pub mm_position_sigma_m: f64,
    /// Magnetic: outlier floor, as for WiFi.
    pub mm_outlier_ratio: f64,
    /// Magnetic matching searches within this many standard deviations of the cloud (and at least
    /// `magnetic.min_search_radius_m`), up to `magnetic.max_search_radius_m`.
    pub mm_search_sigma: f64,
    /// Magnetic matching refines a cloud, it does not find one: it runs only while the cloud's standard
    /// deviation (major axis) is below this, m.
    pub mm_max_cloud_sigma_m: f64,
    /// Resample when the effective sample size falls below this share of the particles.
    pub resample_ess_ratio: f64,
    /// Position jitter after resampling, m.
    pub resample_jitter_m: f64,
    /// Fresh particles from the scan: at most this share per scan.
    pub inject_max_ratio: f64,
    /// Smoothing rate of the running mean WiFi likelihood of the cloud that decides the injected share.
    pub inject_fast_ratio: f64,
    /// Injection starts when that running mean falls below this share of the likelihood a cloud at the
    /// true place sees (the site's calibration).
    pub inject_below_expected_ratio: f64,
    /// The reported position covariance is never below this standard deviation per axis, m.
    pub covariance_floor_m: f64,
    /// The reported covariance mixes in what the newest scan alone says, as far as the cloud explains the
    /// scans worse than a cloud at the true place (false: the cloud's spread alone).
    pub use_scan_in_covariance: bool,
    /// Keep the particles' past for the offline smoother (`--smooth`; memory grows with the walk, so never
    /// on a phone). The causal output does not change.
    pub enable_smoothing: bool,
}

impl ParticleConfig {
    /// Range checks; errors name the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_count("particle.particles_count", self.particles_count, 10, 1_000_000)?;
        check_range("particle.init_position_sigma_m", self.init_position_sigma_m, 0.0, 100.0)?;
        check_range("particle.init_uniform_heading_ratio", self.init_uniform_heading_ratio, 0.0, 1.0)?;
        check_range("particle.init_min_heading_sigma_deg", self.init_min_heading_sigma_deg, 0.0, 180.0)?;
        check_range("particle.init_step_scale_sigma_ratio", self.init_step_scale_sigma_ratio, 0.0, 1.0)?;
        check_range("particle.step_length_sigma_ratio", self.step_length_sigma_ratio, 0.0, 1.0)?;
        check_range("particle.heading_step_sigma_deg", self.heading_step_sigma_deg, 0.0, 90.0)?;
        check_range("particle.step_scale_walk_sigma_ratio", self.step_scale_walk_sigma_ratio, 0.0, 0.5)?;
        check_range("particle.off_map_weight_ratio", self.off_map_weight_ratio, 0.0, 1.0)?;
        check_range("particle.wall_weight_ratio", self.wall_weight_ratio, 0.0, 1.0)?;
        check_range("particle.wifi_min_rms_sigma_db", self.wifi_min_rms_sigma_db, 0.01, 100.0)?;
        check_range("particle.wifi_rp_radius_m", self.wifi_rp_radius_m, 0.1, 100.0)?;
        check_range("particle.wifi_unmapped_ratio", self.wifi_unmapped_ratio, 0.0, 1.0)?;
        check_range("particle.wifi_outlier_ratio", self.wifi_outlier_ratio, 0.0, 1.0)?;
        check_range("particle.wifi_min_evidence_ratio", self.wifi_min_evidence_ratio, 0.01, 1.0)?;
        check_range("particle.mm_cost_sigma_ut2", self.mm_cost_sigma_ut2, 1e-3, 1e6)?;
        check_range("particle.mm_position_sigma_m", self.mm_position_sigma_m, 0.1, 100.0)?;
        check_range("particle.mm_outlier_ratio", self.mm_outlier_ratio, 0.0, 1.0)?;
        check_range("particle.mm_search_sigma", self.mm_search_sigma, 0.1, 100.0)?;
        check_range("particle.mm_max_cloud_sigma_m", self.mm_max_cloud_sigma_m, 0.0, 1000.0)?;
        check_range("particle.resample_ess_ratio", self.resample_ess_ratio, 0.0, 1.0)?;
        check_range("particle.resample_jitter_m", self.resample_jitter_m, 0.0, 10.0)?;
        check_count("particle.wifi_candidates_count", self.wifi_candidates_count, 1, 100_000)?;
        check_range("particle.inject_max_ratio", self.inject_max_ratio, 0.0, 1.0)?;
        check_range("particle.inject_fast_ratio", self.inject_fast_ratio, 0.0, 1.0)?;
        check_range("particle.inject_below_expected_ratio", self.inject_below_expected_ratio, 0.0, 1.0)?;
        check_range("particle.covariance_floor_m", self.covariance_floor_m, 0.0, 100.0)?;
        Ok(())
    }

    /// How a particle reads a scan's likelihood at its place (for the site's calibration).
    pub fn likelihood_reading(&self) -> LikelihoodReading {
        LikelihoodReading {
            min_rp_radius_m: self.wifi_rp_radius_m,
            unmapped_ratio: self.wifi_unmapped_ratio,
            candidates_count: self.wifi_candidates_count,
            min_sigma_db: self.wifi_min_rms_sigma_db,
            use_match_quality: self.use_match_quality_for_unmapped,
        }
    }
}

/// One WiFi scan as the particle filter weighs it: its fingerprint distance to every RP of the map, and
/// the heading from the compass, when known (for the particles drawn from the scan).
pub struct WifiStartInput<'a> {
    /// Time of the scan, seconds.
    pub t_s: f64,
    /// The radio map.
    pub radio: &'a RadioMap,
    /// RMS fingerprint distance of the scan to each RP (`wifi::calibration::rms_to_all`), dB.
    pub rms_db: &'a [f64],
    /// Width of the likelihood in fingerprint distance over the best, dB (the site's calibration).
    pub rms_sigma_db: f64,
    /// Radius of the kernel a particle reads the RPs' likelihoods with, m (the site's calibration).
    pub rp_radius_m: f64,
    /// Likelihood of a place with no RP within the radius, relative to the best match (the site's
    /// calibration for this scan's match quality, else `particle.wifi_unmapped_ratio`).
    pub unmapped_ratio: f64,
    /// Mean likelihood a cloud at the true place sees (the site's calibration): the reference that tells
    /// a lost cloud.
    pub expected_likelihood: f64,
    /// Site-frame walking heading from the compass and its standard deviation, radians, when trusted.
    pub heading: Option<(f64, f64)>,
    /// Floor of the start when no RP says otherwise.
    pub floor: i32,
    /// On a map of several floors, once the floor tracker knows the floor: the floor every particle is on.
    /// The scan then weighs the particles by the RPs around them on every floor (its best matches can be
    /// right above or below, where the walker's own floor was not surveyed: stairwells and atria), and
    /// fresh particles from the scan go onto this floor.
    pub tracked_floor: Option<i32>,
    /// The barometer says the walker is between floors (a change under way): the scan lies between two
    /// floors' radio maps, and a poor match does not mean the cloud is lost.
    pub between_floors: bool,
}

impl WifiStartInput<'_> {
    /// The best (smallest) distance, dB (infinite without RPs).
    fn best_db(&self) -> f64 {
        best_distance_db(self.rms_db)
    }

    /// The likelihood of each RP relative to the best one.
    fn rp_weights(&self) -> Vec<f64> {
        let best = self.best_db();
        let s = self.rms_sigma_db;
        self.rms_db.iter().map(|d| if d.is_finite() { (-0.5 * ((d - best) / s).powi(2)).exp() } else { 0.0 }).collect()
    }
}

/// The particle filter. See the module documentation.
pub struct ParticleFilter {
    cfg: ParticleConfig,
    filter_cfg: FilterConfig,
    walkable: WalkableSpace,
    rng: Rng,
    t_s: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    psi: Vec<f64>,
    k: Vec<f64>,
    floor: Vec<i32>,
    /// Normalised weights (sum 1).
    w: Vec<f64>,
    /// Likelihood scratch.
    lik: Vec<f64>,
    /// Running mean WiFi likelihood of the cloud (augmented MCL), `None` before the first scan.
    w_fast: Option<f64>,
    /// The summary, refreshed after every change.
    summary: Summary,
    /// What the newest scan alone says (its candidates' weighted mean and covariance), where the cloud
    /// was then, and the site's expected likelihood.
    wifi_view: Option<WifiView>,
    /// Counters for the diagnostics.
    pub stats: ParticleStats,
    /// The particles' past, when `enable_smoothing` asks for it.
    history: Option<ParticleHistory>,
}

/// What the filter did, for the diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ParticleStats {
    /// Resamplings.
    pub resamples: u64,
    /// Fresh particles drawn from scans after the start.
    pub injected: u64,
    /// WiFi scans that weighed the particles.
    pub wifi_updates: u64,
    /// Magnetic matches that weighed them.
    pub mm_updates: u64,
    /// Outputs that were the dominant mode because the mean fell off the walkable space.
    pub mode_outputs: u64,
    /// Times every particle had (nearly) zero weight and the weights were reset.
    pub weight_resets: u64,
}

/// What the newest scan alone says about the position: the likelihood-weighted mean and covariance of its
/// candidate RPs (each widened by the start's spread), carried along with the cloud since the scan.
#[derive(Clone, Copy, Debug)]
struct WifiView {
    /// The candidates' weighted mean, site frame, metres.
    mean_xy_m: [f64; 2],
    /// Their weighted covariance about it plus the start's spread, m^2.
    cov_xy_m2: [[f64; 2]; 2],
    /// The cloud's output when the view was taken, metres (NaN until the summary after the scan sets it).
    cloud_xy_m: [f64; 2],
    /// Mean likelihood a cloud at the true place sees on this site (relative to the best match, no unit).
    expected_likelihood: f64,
}

impl WifiView {
    fn of_scan(start: &WifiStartInput<'_>, weights: &[f64], spread_m: f64) -> WifiView {
        let total: f64 = weights.iter().sum();
        let (mut mx, mut my) = (0.0, 0.0);
        for (rp, &w) in weights.iter().enumerate().filter(|(_, &w)| w > 0.0) {
            let [x, y] = start.radio.rp_xy(rp);
            mx += w / total * x;
            my += w / total * y;
        }
        let s2 = spread_m * spread_m;
        let (mut cxx, mut cxy, mut cyy) = (s2, 0.0, s2);
        for (rp, &w) in weights.iter().enumerate().filter(|(_, &w)| w > 0.0) {
            let [x, y] = start.radio.rp_xy(rp);
            cxx += w / total * (x - mx).powi(2);
            cxy += w / total * (x - mx) * (y - my);
            cyy += w / total * (y - my).powi(2);
        }
        WifiView {
            mean_xy_m: [mx, my],
            cov_xy_m2: [[cxx, cxy], [cxy, cyy]],
            cloud_xy_m: [f64::NAN; 2],
            expected_likelihood: start.expected_likelihood,
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Summary {
    xy: [f64; 2],
    cov: [[f64; 2]; 2],
    reported_cov: [[f64; 2]; 2],
    heading_rad: f64,
    k: f64,
    floor: i32,
}

/// Zeroes every weight but the `count` largest (ties keep the lower index).
fn keep_strongest(w: &mut [f64], count: usize) {
    if w.len() <= count {
        return;
    }
    let mut order: Vec<usize> = (0..w.len()).collect();
    order.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(a.cmp(&b)));
    for &i in &order[count..] {
        w[i] = 0.0;
    }
}

/// Effective sample size of normalised weights.
fn ess(w: &[f64]) -> f64 {
    1.0 / w.iter().map(|v| v * v).sum::<f64>().max(1e-300)
}

impl ParticleFilter {
    fn empty(
        cfg: &ParticleConfig,
        filter: &FilterConfig,
        walkable: &WalkableSpace,
        t_s: f64,
    ) -> Result<ParticleFilter> {
        cfg.validate()?;
        let n = cfg.particles_count;
        Ok(ParticleFilter {
            cfg: cfg.clone(),
            filter_cfg: filter.clone(),
            walkable: walkable.clone(),
            rng: Rng::new(cfg.rng_seed),
            t_s,
            x: vec![0.0; n],
            y: vec![0.0; n],
            psi: vec![0.0; n],
            k: vec![0.0; n],
            floor: vec![0; n],
            w: vec![1.0 / n as f64; n],
            lik: vec![0.0; n],
            w_fast: None,
            wifi_view: None,
            summary: Summary::default(),
            stats: ParticleStats::default(),
            history: cfg.enable_smoothing.then(|| ParticleHistory::new(n, cfg.covariance_floor_m)),
        })
    }

    /// Every particle at a known pose, with its uncertainty (`filter`: the initial sigmas the pose leaves
    /// open).
    pub fn at_pose(
        init: &FilterInit,
        cfg: &ParticleConfig,
        filter: &FilterConfig,
        walkable: &WalkableSpace,
    ) -> Result<ParticleFilter> {
        if !init.is_finite() {
            return Err(Error::invalid("particle filter start", format!("not finite: {init:?}")));
        }
        let mut pf = ParticleFilter::empty(cfg, filter, walkable, init.t_s)?;
        let ps = init.position_sigma_m.unwrap_or(filter.init_position_sigma_m);
        let hs = init.heading_sigma_rad.unwrap_or_else(|| deg_to_rad(filter.init_heading_sigma_deg));
        for i in 0..pf.x.len() {
            pf.x[i] = init.x_m + ps * pf.rng.normal();
            pf.y[i] = init.y_m + ps * pf.rng.normal();
            pf.psi[i] = init.heading_rad + hs * pf.rng.normal();
            pf.k[i] = cfg.init_step_scale_sigma_ratio * pf.rng.normal();
            pf.floor[i] = init.floor;
        }
        pf.summarise();
        Ok(pf)
    }

    /// Particles drawn around the RPs that match a scan. Errors: no RP matches at all.
    pub fn from_wifi(
        start: &WifiStartInput<'_>,
        cfg: &ParticleConfig,
        filter: &FilterConfig,
        walkable: &WalkableSpace,
    ) -> Result<ParticleFilter> {
        let mut weights = start.rp_weights();
        keep_strongest(&mut weights, cfg.wifi_candidates_count);
        // A NaN sum is no match either.
        if weights.iter().sum::<f64>().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::insufficient("particle filter start", "no RP of the map matches the scan"));
        }
        let mut pf = ParticleFilter::empty(cfg, filter, walkable, start.t_s)?;
        let total: f64 = weights.iter().sum();
        for i in 0..pf.x.len() {
            pf.draw_from_rps(i, start, &weights, total);
        }
        pf.summarise();
        Ok(pf)
    }

    /// Redraws particle `i` around one RP (chosen by weight) on walkable ground where it can.
    fn draw_from_rps(&mut self, i: usize, start: &WifiStartInput<'_>, weights: &[f64], total: f64) {
        let mut u = self.rng.uniform() * total;
        let mut c = 0;
        while c + 1 < weights.len() && u >= weights[c] {
            u -= weights[c];
            c += 1;
        }
        let rp = c;
        let [cx, cy] = start.radio.rp_xy(rp);
        let floor = start.tracked_floor.unwrap_or_else(|| start.radio.rp_floor(rp));
        let s = self.cfg.init_position_sigma_m;
        // A few tries for walkable ground; keep the last draw otherwise (a map without walkable space).
        let (mut px, mut py) = (cx, cy);
        for _ in 0..8 {
            px = cx + s * self.rng.normal();
            py = cy + s * self.rng.normal();
            if self.walkable.is_empty() || self.walkable.cell(floor, px, py).is_walkable() {
                break;
            }
        }
        self.x[i] = px;
        self.y[i] = py;
        self.floor[i] = floor;
        let uniform = start.heading.is_none() || self.rng.uniform() < self.cfg.init_uniform_heading_ratio;
        self.psi[i] = match start.heading {
            Some((h, sigma)) if !uniform => h + sigma * self.rng.normal(),
            _ => self.rng.range(-std::f64::consts::PI, std::f64::consts::PI),
        };
        self.k[i] = self.cfg.init_step_scale_sigma_ratio * self.rng.normal();
    }

    /// A particle index drawn with probability equal to its weight.
    fn draw_by_weight(&mut self) -> usize {
        let mut u = self.rng.uniform();
        for (i, w) in self.w.iter().enumerate() {
            if u < *w {
                return i;
            }
            u -= w;
        }
        self.w.len() - 1
    }

    /// The particle count.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True with no particle (never, once built).
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Particle states (east, north, heading, step correction, floor) and weights, for plots and tests.
    pub fn particles(&self) -> impl Iterator<Item = ([f64; 2], f64, f64, i32, f64)> + '_ {
        (0..self.x.len()).map(|i| ([self.x[i], self.y[i]], self.psi[i], self.k[i], self.floor[i], self.w[i]))
    }

    /// Effective sample size now.
    pub fn effective_size(&self) -> f64 {
        ess(&self.w)
    }

    /// The floor of the dominant hypothesis.
    pub fn floor(&self) -> i32 {
        self.summary.floor
    }

    /// Puts every particle on `floor`, where it is (the floor tracker's change: stairs and lifts are
    /// vertical).
    pub fn set_floor(&mut self, floor: i32) {
        self.floor.iter_mut().for_each(|f| *f = floor);
        self.summarise();
    }

    /// Multiplies the weights by `self.lik` (each at least `floor_ratio` of the largest), renormalises, and
    /// returns the weighted mean likelihood before (for the injection; the likelihoods are relative to the
    /// best-matching place, so 1 is a perfect fit). A likelihood that is zero for every particle leaves the
    /// weights as they were.
    fn reweigh(&mut self, floor_ratio: f64) -> f64 {
        let peak = self.lik.iter().cloned().fold(0.0, f64::max);
        if !(peak > 0.0 && peak.is_finite()) {
            return 0.0;
        }
        let floor = floor_ratio * peak;
        let mut mean = 0.0;
        let mut sum = 0.0;
        for i in 0..self.w.len() {
            mean += self.w[i] * self.lik[i];
            self.w[i] *= self.lik[i].max(floor);
            sum += self.w[i];
        }
        self.normalise(sum);
        mean
    }

    fn normalise(&mut self, sum: f64) {
        if sum > 0.0 && sum.is_finite() {
            for v in &mut self.w {
                *v /= sum;
            }
        } else {
            // Every hypothesis ran out of weight (only walls around, say): start the weights afresh rather
            // than divide by zero.
            self.stats.weight_resets += 1;
            let u = 1.0 / self.w.len() as f64;
            self.w.iter_mut().for_each(|v| *v = u);
        }
    }

    /// Systematic resampling when the effective size is low, with a small jitter so copies spread.
    fn maybe_resample(&mut self) {
        let n = self.w.len();
        if ess(&self.w) >= self.cfg.resample_ess_ratio * n as f64 {
            return;
        }
        self.stats.resamples += 1;
        let step = 1.0 / n as f64;
        let mut u = self.rng.uniform() * step;
        let mut c = self.w[0];
        let mut j = 0;
        let mut idx = Vec::with_capacity(n);
        for _ in 0..n {
            while u > c && j + 1 < n {
                j += 1;
                c += self.w[j];
            }
            idx.push(j);
            u += step;
        }
        if let Some(h) = self.history.as_mut() {
            h.resampled(&idx);
        }
        let (x, y, psi, k, fl) = (self.x.clone(), self.y.clone(), self.psi.clone(), self.k.clone(), self.floor.clone());
        let jit = self.cfg.resample_jitter_m;
        for (i, &j) in idx.iter().enumerate() {
            self.x[i] = x[j] + jit * self.rng.normal();
            self.y[i] = y[j] + jit * self.rng.normal();
            self.psi[i] = psi[j] + 0.5 * deg_to_rad(self.cfg.heading_step_sigma_deg) * self.rng.normal();
            self.k[i] = k[j];
            self.floor[i] = fl[j];
            self.w[i] = step;
        }
    }

    /// Recomputes the output: mean (or dominant mode off the walkable space), spread, heading, floor.
    fn summarise(&mut self) {
        if let Some(h) = self.history.as_mut() {
            h.record(self.t_s, &self.x, &self.y, &self.floor, &self.w);
        }
        let n = self.w.len();
        // The floor with the most weight.
        let mut floors: Vec<(i32, f64)> = Vec::new();
        for i in 0..n {
            match floors.iter_mut().find(|f| f.0 == self.floor[i]) {
                Some(f) => f.1 += self.w[i],
                None => floors.push((self.floor[i], self.w[i])),
            }
        }
        let floor = floors.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map_or(0, |f| f.0);
        let mean = |pf: &ParticleFilter, sel: &dyn Fn(usize) -> bool| -> Option<([f64; 2], f64)> {
            let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
            for i in 0..n {
                if pf.floor[i] == floor && sel(i) {
                    sx += pf.w[i] * pf.x[i];
                    sy += pf.w[i] * pf.y[i];
                    sw += pf.w[i];
                }
            }
            (sw > 0.0).then(|| ([sx / sw, sy / sw], sw))
        };
        let Some((mean_xy, _)) = mean(self, &|_| true) else { return };
        // The weighted geometric median (a few Weiszfeld iterations from the mean): the point with the
        // least expected distance to the user, so a cloud split between two places is answered between
        // them in proportion, not by a gamble on one, and a few stray particles do not drag it.
        let mut xy = mean_xy;
        for _ in 0..8 {
            let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
            for i in 0..n {
                if self.floor[i] == floor {
                    let d = ((self.x[i] - xy[0]).powi(2) + (self.y[i] - xy[1]).powi(2)).sqrt().max(0.05);
                    let w = self.w[i] / d;
                    sx += w * self.x[i];
                    sy += w * self.y[i];
                    sw += w;
                }
            }
            if sw > 0.0 {
                xy = [sx / sw, sy / sw];
            }
        }
        let off = self.walkable.grid(floor).is_some() && !self.walkable.cell(floor, xy[0], xy[1]).is_walkable();
        // The median stands for the cloud when it is on walkable ground; in a wall (between hypotheses) the
        // dominant mode is the answer: the heaviest 5 m x 5 m neighbourhood (3 x 3 cells of 2.5 m), and the
        // weighted mean of the particles within 5 m of its centre.
        if off {
            let (cx, cy, _) = self.dominant_cell(floor, 2.5);
            if let Some((m, _)) = mean(self, &|i| (self.x[i] - cx).powi(2) + (self.y[i] - cy).powi(2) <= 25.0) {
                xy = m;
                self.stats.mode_outputs += 1;
            }
        }
        let (mut cxx, mut cxy, mut cyy, mut sw) = (0.0, 0.0, 0.0, 0.0);
        let (mut hs, mut hc, mut kk) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let w = self.w[i];
            kk += w * self.k[i];
            hs += w * self.psi[i].sin();
            hc += w * self.psi[i].cos();
            if self.floor[i] != floor {
                continue;
            }
            let (dx, dy) = (self.x[i] - xy[0], self.y[i] - xy[1]);
            cxx += w * dx * dx;
            cxy += w * dx * dy;
            cyy += w * dy * dy;
            sw += w;
        }
        let f2 = self.cfg.covariance_floor_m.powi(2);
        let (cxx, cxy, cyy) = if sw > 0.0 { (cxx / sw, cxy / sw, cyy / sw) } else { (0.0, 0.0, 0.0) };
        let cloud_cov = [[cxx + f2, cxy], [cxy, cyy + f2]];
        let reported_cov = self.reported_covariance(xy, cloud_cov);
        self.summary = Summary { xy, cov: cloud_cov, reported_cov, heading_rad: hs.atan2(hc), k: kk, floor };
    }

    /// The covariance the filter reports about its output `xy`: the cloud's spread, mixed with what the
    /// newest scan alone says in proportion to how much worse the cloud has explained the recent scans
    /// than a cloud at the true place does (`particle.use_scan_in_covariance`). A cloud locked in the
    /// wrong place looks compact and is not: with probability `p = 1 - fast / expected` (the running mean
    /// of its likelihood against the site's calibration, clamped to [0, 1]) the walker is where the scan
    /// says, so the second moment about `xy` is `(1 - p) C + p (W + d d^T)`, `d` from the scan's mean (moved
    /// with the cloud since the scan) to `xy`. The output and every decision of the filter (magnetic
    /// matching, its search circle) keep the cloud's own spread.
    fn reported_covariance(&mut self, xy: [f64; 2], cloud: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
        // The view is placed where the cloud is at the first summary with a running mean.
        let (Some(mut v), Some(_)) = (self.wifi_view, self.w_fast) else { return cloud };
        if v.cloud_xy_m[0].is_nan() {
            v.cloud_xy_m = xy;
            self.wifi_view = Some(v);
        }
        let Some(fit) = self.scan_fit_ratio(v.expected_likelihood) else { return cloud };
        let p = (1.0 - fit).clamp(0.0, 1.0);
        // The scan's mean moves with the cloud, so its offset from the output stays what it was at the scan.
        let d = [v.cloud_xy_m[0] - v.mean_xy_m[0], v.cloud_xy_m[1] - v.mean_xy_m[1]];
        let mut out = cloud;
        for (a, row) in out.iter_mut().enumerate() {
            for (b, c) in row.iter_mut().enumerate() {
                *c = (1.0 - p) * *c + p * (v.cov_xy_m2[a][b] + d[a] * d[b]);
            }
        }
        out
    }

    /// Centre of the heaviest 3 x 3 block of `cell_m` cells on `floor`, and the share of the floor's weight
    /// within `2 cell_m` of it.
    fn dominant_cell(&self, floor: i32, cell_m: f64) -> (f64, f64, f64) {
        let mut cells: std::collections::HashMap<(i64, i64), f64> = std::collections::HashMap::new();
        let mut total = 0.0;
        for i in 0..self.x.len() {
            if self.floor[i] == floor {
                let key = ((self.x[i] / cell_m).floor() as i64, (self.y[i] / cell_m).floor() as i64);
                *cells.entry(key).or_default() += self.w[i];
                total += self.w[i];
            }
        }
        let block = |k: &(i64, i64)| -> f64 {
            let mut s = 0.0;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    s += cells.get(&(k.0 + dx, k.1 + dy)).copied().unwrap_or(0.0);
                }
            }
            s
        };
        // Ties go to the lower cell so the answer does not depend on the map's iteration order.
        let best = cells
            .keys()
            .map(|k| (block(k), *k))
            .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
            .map_or((0.0, (0, 0)), |b| b);
        let (c0, c1) = ((best.1 .0 as f64 + 0.5) * cell_m, (best.1 .1 as f64 + 0.5) * cell_m);
        (c0, c1, if total > 0.0 { best.0 / total } else { 0.0 })
    }

    /// How well the cloud explains the scans: its running mean WiFi likelihood over the one a cloud at the
    /// true place sees on this site (1: as well; no unit). `None` before the first scan or without a
    /// reference. The honest covariance and the tempering both read it.
    fn scan_fit_ratio(&self, expected_likelihood: f64) -> Option<f64> {
        let fast = self.w_fast?;
        (expected_likelihood > 0.0 && fast.is_finite()).then(|| fast / expected_likelihood)
    }

    /// Tempers the scan's likelihoods (in `self.lik`) while the cloud explains the scans worse than a cloud at
    /// the true place does: each is raised to the power `fast / expected` (never below
    /// `wifi_min_evidence_ratio`), relative to the peak and above the outlier floor. Consecutive scans err
    /// alike (the same APs, the same shadows), so a run of scans that disagree with the cloud is worth less
    /// than as many independent ones. The analogue of structure 2 widening a fix's sigma by the square root
    /// of the recent excess NIS (`docs/algorithms/wifi-error-model.md`): a Gaussian's log-likelihood scaled
    /// by one over the excess. The fresh particles the scans draw still compete; they just win by the
    /// evidence of the walk, not of one biased stretch.
    fn temper_wifi_likelihood(&mut self, expected_likelihood: f64) {
        let Some(fit) = self.scan_fit_ratio(expected_likelihood) else { return };
        let alpha = fit.clamp(self.cfg.wifi_min_evidence_ratio, 1.0);
        let peak = self.lik.iter().cloned().fold(0.0, f64::max);
        if alpha >= 1.0 || !(peak > 0.0 && peak.is_finite()) {
            return;
        }
        let floor = self.cfg.wifi_outlier_ratio;
        for l in self.lik.iter_mut() {
            *l = (*l / peak).max(floor).powf(alpha) * peak;
        }
    }

    /// Weighs the particles by a WiFi scan: each reads the likelihood off the RP nearest to it (see the
    /// module documentation). Returns the outcome for the fix record, or `None` when no RP matches. Then,
    /// when the cloud explains the scans worse than it used to, replaces a share of the particles by fresh
    /// ones from the scan.
    pub fn observe_wifi(&mut self, start: &WifiStartInput<'_>) -> Option<FixOutcome> {
        if let Some(h) = self.history.as_mut() {
            h.advance_to(start.t_s);
        }
        let mut weights = start.rp_weights();
        keep_strongest(&mut weights, self.cfg.wifi_candidates_count);
        if weights.iter().sum::<f64>().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let (radius, unmapped) = (start.rp_radius_m.max(self.cfg.wifi_rp_radius_m), start.unmapped_ratio);
        // A kernel average of the RPs' likelihoods around the particle (Gaussian in distance, sigma half the
        // radius): one RP's fingerprint is noisy, its neighbours' together much less so. The unmapped value
        // enters with the kernel's weight at the radius, so the likelihood fades to it towards the edge of
        // the surveyed area instead of jumping.
        let edge = kernel_edge_weight();
        // On a map of several floors: the weight of the particles with an RP of their own floor around them.
        let mut own_floor_mapped = 0.0;
        for i in 0..self.x.len() {
            let mut acc = (edge * unmapped, edge);
            start.radio.for_each_rp_within(self.x[i], self.y[i], self.floor[i], radius, |rp, d2| {
                let k = kernel_weight(d2, radius);
                acc.0 += k * weights[rp];
                acc.1 += k;
            });
            let own = acc.1 > edge;
            if !own && start.tracked_floor.is_some() {
                // Where the particle's floor was not surveyed, the places right above and below speak for
                // it (their RPs are the scan's best matches there: stairwells and atria).
                start.radio.for_each_rp_within_any_floor(self.x[i], self.y[i], radius, |rp, d2| {
                    let k = kernel_weight(d2, radius);
                    acc.0 += k * weights[rp];
                    acc.1 += k;
                });
            }
            let (num, den) = acc;
            if own {
                own_floor_mapped += self.w[i];
            }
            self.lik[i] = num / den;
        }
        self.temper_wifi_likelihood(start.expected_likelihood);
        let before = self.summary.xy;
        let mean_lik = self.reweigh(self.cfg.wifi_outlier_ratio);
        self.stats.wifi_updates += 1;
        // The floor tracker carried the cloud onto its floor (stairs, lifts); where that floor was not
        // surveyed around the cloud, a scan can neither confirm nor refute it, and the calibrated
        // expectation (same-floor matches) says nothing about being lost: no injection there.
        if !start.between_floors && (start.tracked_floor.is_none() || own_floor_mapped >= 0.5) {
            self.inject(start, &weights, mean_lik);
        }
        self.maybe_resample();
        if self.cfg.use_scan_in_covariance {
            // Set before the summary, which places it where the cloud is now.
            self.wifi_view = Some(WifiView::of_scan(start, &weights, self.cfg.init_position_sigma_m));
        }
        self.summarise();
        let best = (0..weights.len()).max_by(|&a, &b| weights[a].total_cmp(&weights[b]));
        Some(self.outcome(best.map_or(before, |rp| start.radio.rp_xy(rp)), before))
    }

    /// Augmented Monte Carlo localisation: a running mean of the cloud's likelihood; when it falls well
    /// below what a cloud at the true place sees on this site, the cloud no longer explains the scans and a
    /// share of it is redrawn from this scan. The reference is the site's calibration, not the cloud's own
    /// past (a cloud that started in the wrong place would never look worse than it always did).
    fn inject(&mut self, start: &WifiStartInput<'_>, weights: &[f64], mean_lik: f64) {
        let fast = match self.w_fast {
            None => mean_lik,
            Some(f) => f + self.cfg.inject_fast_ratio * (mean_lik - f),
        };
        self.w_fast = Some(fast);
        let reference = self.cfg.inject_below_expected_ratio * start.expected_likelihood;
        if reference.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        let share = (1.0 - fast / reference).clamp(0.0, self.cfg.inject_max_ratio);
        let count = (share * self.x.len() as f64).round() as usize;
        if count == 0 {
            return;
        }
        let total: f64 = weights.iter().sum();
        let n = self.x.len();
        // The lightest particles give way; the fresh ones get the mean weight. A lost cloud has usually lost
        // its place, not its heading (it walks the user's path, shifted): most fresh particles take the
        // heading and step correction of a particle of the cloud (drawn by weight); the rest are drawn as
        // at the start, in case the heading is what went wrong.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| self.w[a].total_cmp(&self.w[b]));
        let mut donors = Vec::with_capacity(count);
        for _ in 0..count {
            let j = self.draw_by_weight();
            donors.push((self.psi[j], self.k[j]));
        }
        let mean_w = 1.0 / n as f64;
        let heading_sigma = deg_to_rad(self.cfg.heading_step_sigma_deg);
        for (&i, &(psi, k)) in order.iter().take(count).zip(&donors) {
            let keep_heading = self.rng.uniform() >= self.cfg.init_uniform_heading_ratio;
            self.draw_from_rps(i, start, weights, total);
            if let Some(h) = self.history.as_mut() {
                h.fresh(i);
            }
            if keep_heading {
                self.psi[i] = psi + heading_sigma * self.rng.normal();
                self.k[i] = k;
            }
            self.w[i] = mean_w;
        }
        let sum: f64 = self.w.iter().sum();
        self.normalise(sum);
        self.stats.injected += count as u64;
    }

    /// Weighs the particles by a magnetic match's candidates, each a Gaussian of `position_sigma_m` about
    /// its place. `None` when it has none.
    pub fn observe_magnetic(&mut self, m: &MagMatch, position_sigma_m: f64) -> Option<FixOutcome> {
        if m.candidates.is_empty() || !self.is_compact() {
            return None;
        }
        let n_pts = m.profile_points.max(1) as f64;
        let best = m.candidates.iter().map(|c| c.cost_ut2).fold(f64::INFINITY, f64::min);
        let s = self.cfg.mm_cost_sigma_ut2;
        let comps: Vec<([f64; 2], i32, f64)> = m
            .candidates
            .iter()
            .map(|c| ([c.x_m, c.y_m], c.floor, (-0.5 * ((c.cost_ut2 - best) / n_pts / s).powi(2)).exp()))
            .collect();
        let inv2s2 = 0.5 / position_sigma_m.max(0.1).powi(2);
        for i in 0..self.x.len() {
            let mut l = 0.0;
            for &(p, f, w) in &comps {
                if f == self.floor[i] {
                    l += w * (-((self.x[i] - p[0]).powi(2) + (self.y[i] - p[1]).powi(2)) * inv2s2).exp();
                }
            }
            self.lik[i] = l;
        }
        let before = self.summary.xy;
        self.reweigh(self.cfg.mm_outlier_ratio);
        self.stats.mm_updates += 1;
        self.maybe_resample();
        self.summarise();
        let target = m.position_m.or(m.knn_position_m).unwrap_or(comps[0].0);
        Some(self.outcome(target, before))
    }

    /// Whether the cloud is tight enough for magnetic matching to refine it (`mm_max_cloud_sigma_m`).
    pub fn is_compact(&self) -> bool {
        crate::qc::largest_variance_m2(self.summary.cov).sqrt() <= self.cfg.mm_max_cloud_sigma_m
    }

    /// Where magnetic matching should look: a circle about the output, `mm_search_sigma` standard
    /// deviations of the cloud wide, clamped to `[min_m, max_m]`.
    pub fn search_circle(&self, min_m: f64, max_m: f64) -> ([f64; 2], f64) {
        let c = self.summary.cov;
        let lmax = crate::qc::largest_variance_m2(c).max(0.0);
        (self.summary.xy, (self.cfg.mm_search_sigma * lmax.sqrt()).clamp(min_m, max_m))
    }

    /// The record of an observation: the measurement's own position (`fix_xy`), the innovation as its
    /// distance from the estimate before.
    fn outcome(&self, fix_xy: [f64; 2], before: [f64; 2]) -> FixOutcome {
        let (dx, dy) = (fix_xy[0] - before[0], fix_xy[1] - before[1]);
        FixOutcome {
            innovation_e_m: dx,
            innovation_n_m: dy,
            innovation_m: dx.hypot(dy),
            nis: f64::NAN,
            used: true,
            reason: Reason::Used,
            effective_sigma_m: f64::NAN,
        }
    }
}

impl Estimator for ParticleFilter {
    fn t_s(&self) -> f64 {
        self.t_s
    }

    fn move_to_floor(&mut self, floor: i32) {
        self.set_floor(floor);
    }

    fn position_m(&self) -> [f64; 2] {
        self.summary.xy
    }

    fn heading_rad(&self) -> f64 {
        self.summary.heading_rad
    }

    fn cov_xy_m2(&self) -> [[f64; 2]; 2] {
        self.summary.reported_cov
    }

    fn step_scale(&self) -> f64 {
        self.summary.k
    }

    fn predict_step(&mut self, t_s: f64, length_m: f64, dheading_rad: f64) -> bool {
        if !(t_s.is_finite() && length_m.is_finite() && dheading_rad.is_finite()) || length_m < 0.0 || t_s < self.t_s {
            return false;
        }
        let sh = deg_to_rad(self.cfg.heading_step_sigma_deg);
        let (sl, sk) = (self.cfg.step_length_sigma_ratio, self.cfg.step_scale_walk_sigma_ratio);
        let (off, wall) = (self.cfg.off_map_weight_ratio, self.cfg.wall_weight_ratio);
        let mut sum = 0.0;
        for i in 0..self.x.len() {
            self.psi[i] = wrap_pi(self.psi[i] + dheading_rad + sh * self.rng.normal());
            self.k[i] += sk * self.rng.normal();
            let l = (length_m * (1.0 + self.k[i]) * (1.0 + sl * self.rng.normal())).max(0.0);
            let (s, c) = self.psi[i].sin_cos();
            self.x[i] += l * s;
            self.y[i] += l * c;
            if let Some(g) = self.walkable.grid(self.floor[i]) {
                self.w[i] *= match g.cell(self.x[i], self.y[i]) {
                    Cell::Surveyed | Cell::PlanFree => 1.0,
                    Cell::Wall => wall,
                    Cell::Unknown if g.has_plan => wall,
                    Cell::Unknown => off,
                };
            }
            sum += self.w[i];
        }
        self.normalise(sum);
        self.t_s = t_s;
        self.maybe_resample();
        self.summarise();
        true
    }

    fn offer_fix(&mut self, rule: &Level2, fix: &PositionFix) -> (FixOutcome, PositionFix) {
        // A plain position fix (a known position, say): a Gaussian likelihood with the fix's own sigma and
        // the WiFi outlier floor; the level-2 rules are the Kalman filter's and do not apply.
        let _ = rule;
        let s = fix.sigma_m().max(0.1);
        let inv2s2 = 0.5 / (s * s);
        for i in 0..self.x.len() {
            self.lik[i] = (-((self.x[i] - fix.x_m).powi(2) + (self.y[i] - fix.y_m).powi(2)) * inv2s2).exp();
        }
        let before = self.summary.xy;
        self.reweigh(self.cfg.wifi_outlier_ratio);
        self.maybe_resample();
        self.summarise();
        (self.outcome([fix.x_m, fix.y_m], before), *fix)
    }

    fn restart(&mut self, init: &FilterInit) -> Result<()> {
        let history = self.history.take();
        *self = ParticleFilter::at_pose(init, &self.cfg, &self.filter_cfg, &self.walkable)?;
        // The past before the restart stays for the smoother; the new particles have none.
        if let Some(mut h) = history {
            h.all_fresh();
            self.history = Some(h);
            self.summarise();
        }
        Ok(())
    }

    fn smoothed_track(&self) -> Option<Vec<SmoothedPoint>> {
        self.history.as_ref().map(|h| h.smooth(&self.w))
    }

    fn add_position_variance(&mut self, variance_m2: f64) {
        // Every particle diffuses by the same spread; the cloud's covariance grows by it.
        if !(variance_m2.is_finite() && variance_m2 > 0.0) {
            return;
        }
        let s = variance_m2.sqrt();
        for i in 0..self.w.len() {
            self.x[i] += s * self.rng.normal();
            self.y[i] += s * self.rng.normal();
        }
        self.summarise();
    }

    fn observe_wifi_scan(&mut self, scan: &WifiStartInput<'_>) -> Option<FixOutcome> {
        ParticleFilter::observe_wifi(self, scan)
    }

    fn observe_magnetic_match(&mut self, m: &MagMatch, position_sigma_m: f64) -> Option<FixOutcome> {
        ParticleFilter::observe_magnetic(self, m, position_sigma_m)
    }

    fn magnetic_search(&self, min_m: f64, max_m: f64) -> Option<([f64; 2], f64)> {
        Some(self.search_circle(min_m, max_m))
    }

    fn wants_magnetic_match(&self) -> bool {
        self.is_compact()
    }

    fn particle_stats(&self) -> Option<ParticleStats> {
        Some(self.stats)
    }
}

#[cfg(test)]
mod tests {
    //! Seeded synthetic cases with known truth: a 60 m x 20 m hall of RPs every 2 m, and scans whose RMS
    //! distance to each RP grows with the RP's distance from the true place, plus noise. They exercise the
    //! filter itself (start, tracking, recovery, invariants), not the fingerprint matching.
    use super::*;
    use crate::config::Config;
    use crate::wifi::RadioPoint;

    struct Hall {
        radio: RadioMap,
        cfg: Config,
    }

    fn hall() -> Hall {
        let cfg = Config::default();
        let mut points = Vec::new();
        for ix in 0..=30 {
            for iy in 0..=10 {
                points.push(RadioPoint {
                    x_m: 2.0 * ix as f64,
                    y_m: 2.0 * iy as f64,
                    floor: 0,
                    building: 0,
                    rss: vec![(0, -60.0 - ix as f64), (1, -60.0 - iy as f64)],
                });
            }
        }
        let radio = RadioMap::new(vec!["a".into(), "b".into()], &points, &cfg.wifi).unwrap();
        Hall { radio, cfg }
    }

    /// The scan's RMS distance to every RP: 2 dB plus 0.5 dB per metre from the truth, plus 1.5 dB noise.
    fn distances(radio: &RadioMap, truth: [f64; 2], rng: &mut Rng) -> Vec<f64> {
        (0..radio.rp_count())
            .map(|rp| {
                let [x, y] = radio.rp_xy(rp);
                (2.0 + 0.5 * (x - truth[0]).hypot(y - truth[1]) + 1.5 * rng.normal()).max(0.0)
            })
            .collect()
    }

    fn input<'a>(h: &'a Hall, rms: &'a [f64], t_s: f64) -> WifiStartInput<'a> {
        WifiStartInput {
            t_s,
            radio: &h.radio,
            rms_db: rms,
            rms_sigma_db: 2.5,
            rp_radius_m: 4.0,
            unmapped_ratio: 0.135,
            expected_likelihood: 0.75,
            heading: None,
            floor: 0,
            tracked_floor: None,
            between_floors: false,
        }
    }

    /// One 0.7 m step of the truth along the hall, turning at either end; returns the step's heading change.
    fn hall_step(truth: &mut [f64; 2], heading: &mut f64) -> f64 {
        let mut dheading = 0.0;
        if (*heading > 0.0 && truth[0] > 55.0) || (*heading < 0.0 && truth[0] < 5.0) {
            *heading = -*heading;
            dheading = if *heading > 0.0 { std::f64::consts::PI } else { -std::f64::consts::PI };
        }
        truth[0] += 0.7 * heading.sin();
        dheading
    }

    /// Walks east and west along y = 10 m at 0.7 m a step, two steps a second, a scan every 4 steps; from
    /// step `kidnap_at` on, the truth is carried 30 m along the hall (the filter is not told). Returns the
    /// filter and the error after every scan.
    fn walk(steps: usize, kidnap_at: Option<usize>) -> (ParticleFilter, Vec<f64>) {
        let (pf, errors, _) = walk_kept(steps, kidnap_at, false);
        (pf, errors)
    }

    /// [`walk`], with the particles' past kept when `smooth`; also the truth after every step (time, x, y).
    fn walk_kept(steps: usize, kidnap_at: Option<usize>, smooth: bool) -> (ParticleFilter, Vec<f64>, Vec<[f64; 3]>) {
        let (pf, errors, truths, _) = walk_with(steps, kidnap_at, smooth, true);
        (pf, errors, truths)
    }

    /// [`walk_kept`] with `particle.use_scan_in_covariance` as given; also the truth's squared Mahalanobis
    /// distance from the output under the reported covariance after every scan.
    fn walk_with(
        steps: usize,
        kidnap_at: Option<usize>,
        smooth: bool,
        scan_in_cov: bool,
    ) -> (ParticleFilter, Vec<f64>, Vec<[f64; 3]>, Vec<f64>) {
        let mut h = hall();
        h.cfg.particle.enable_smoothing = smooth;
        h.cfg.particle.use_scan_in_covariance = scan_in_cov;
        let mut d2 = Vec::new();
        let mut rng = Rng::new(7);
        let mut truth = [5.0, 10.0];
        let mut heading = std::f64::consts::FRAC_PI_2; // east
        let rms = distances(&h.radio, truth, &mut rng);
        let walkable = WalkableSpace::default();
        let mut pf = ParticleFilter::from_wifi(&input(&h, &rms, 0.0), &h.cfg.particle, &h.cfg.filter, &walkable)
            .expect("a scan that matches RPs starts the filter");
        let mut errors = Vec::new();
        let mut truths = vec![[0.0, truth[0], truth[1]]];
        for step in 1..=steps {
            let t_s = 0.5 * step as f64;
            let dheading = hall_step(&mut truth, &mut heading);
            if kidnap_at == Some(step) {
                truth[0] = if truth[0] < 30.0 { truth[0] + 30.0 } else { truth[0] - 30.0 };
            }
            assert!(pf.predict_step(t_s, 0.7, dheading));
            truths.push([t_s, truth[0], truth[1]]);
            if step % 4 == 0 {
                let rms = distances(&h.radio, truth, &mut rng);
                pf.observe_wifi(&input(&h, &rms, t_s)).expect("the scan weighs the cloud");
                let p = pf.position_m();
                errors.push((p[0] - truth[0]).hypot(p[1] - truth[1]));
                let [[a, b], [_, c]] = pf.cov_xy_m2();
                let (ex, ey) = (truth[0] - p[0], truth[1] - p[1]);
                d2.push((c * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / (a * c - b * b));
            }
        }
        (pf, errors, truths, d2)
    }

    #[test]
    fn from_a_first_scan_the_cloud_finds_position_and_heading() {
        let (pf, errors) = walk(120, None);
        let settled = &errors[errors.len() / 2..];
        let worst = settled.iter().cloned().fold(0.0, f64::max);
        assert!(worst < 3.0, "errors after the first half {settled:?}");
        // The heading (east or west along the hall) is found too: the walk ends going one way.
        let h = pf.heading_rad().abs();
        assert!((h - std::f64::consts::FRAC_PI_2).abs() < 0.35, "heading {h}");
    }

    #[test]
    fn a_kidnapped_cloud_recovers_from_the_scans() {
        let (pf, errors) = walk(200, Some(100));
        // Before the jump the filter tracks; right after it the error is about the jump; 50 steps (about 12
        // scans) later the cloud has been redrawn where the scans say.
        assert!(errors[20] < 3.0, "before the jump {:?}", &errors[..25]);
        assert!(errors[25] > 15.0, "the jump shows {:?}", &errors[24..28]);
        let end = &errors[errors.len() - 5..];
        assert!(end.iter().all(|&e| e < 4.0), "after recovery {end:?}");
        assert!(pf.stats.injected > 0, "recovery came from fresh particles");
    }

    #[test]
    fn a_kidnapped_cloud_says_it_may_be_wrong_while_the_scans_disagree() {
        // Scan 24 is the first after the jump (step 100): the cloud is compact and 30 m off, and the next
        // scans redraw it (the recovery test above).
        let (_, errors, _, honest) = walk_with(200, Some(100), false, true);
        let (_, errors_alone, _, alone) = walk_with(200, Some(100), false, false);
        // The positions are the same either way: only the reported covariance changes.
        assert_eq!(errors, errors_alone);
        assert!(errors[24] > 25.0, "the jump shows: {:?}", &errors[22..27]);
        let chi2_95 = 5.991;
        assert!(alone[24] > 3.0 * chi2_95, "the cloud alone claims to know: {}", alone[24]);
        assert!(honest[24] < chi2_95, "with the scan the truth is inside the 95 % ellipse: {}", honest[24]);
        // While the cloud tracks, the truth stays inside the ellipse at least as often.
        let inside = |v: &[f64]| v.iter().filter(|&&d| d < chi2_95).count();
        assert!(inside(&honest[..24]) >= inside(&alone[..24]));
        assert!(inside(&honest[30..]) >= inside(&alone[30..]));
    }

    #[test]
    fn the_estimate_is_finite_and_its_covariance_symmetric_and_positive() {
        let (pf, _) = walk(60, None);
        let p = pf.position_m();
        let c = pf.cov_xy_m2();
        assert!(p.iter().all(|v| v.is_finite()) && pf.heading_rad().is_finite());
        assert_eq!(c[0][1], c[1][0]);
        let f2 = pf.cfg.covariance_floor_m.powi(2);
        assert!(c[0][0] >= f2 && c[1][1] >= f2 && c[0][0] * c[1][1] - c[0][1] * c[1][0] > 0.0);
        let sum: f64 = pf.w.iter().sum();
        assert!((sum - 1.0).abs() < 1e-9 && pf.w.iter().all(|&w| w >= 0.0));
    }

    /// From the known pose at the start of the hall, walks east and west; the scans of steps 40-80 are taken
    /// 6 m east of the truth (a stretch of biased scans: the same APs, the same shadows). Returns the mean
    /// error after the 11 scans of that stretch and the error at the end.
    fn walk_through_biased_scans(min_evidence_ratio: f64) -> (f64, f64) {
        const BIAS_M: f64 = 6.0;
        let mut h = hall();
        h.cfg.particle.wifi_min_evidence_ratio = min_evidence_ratio;
        let mut rng = Rng::new(11);
        let mut truth = [5.0, 10.0];
        let mut heading = std::f64::consts::FRAC_PI_2;
        let init = FilterInit::pose(0.0, truth[0], truth[1], heading, 0);
        let walkable = WalkableSpace::default();
        let mut pf = ParticleFilter::at_pose(&init, &h.cfg.particle, &h.cfg.filter, &walkable).unwrap();
        let (mut biased_mean, mut last) = (0.0, 0.0);
        for step in 1..=120 {
            let dheading = hall_step(&mut truth, &mut heading);
            assert!(pf.predict_step(0.5 * step as f64, 0.7, dheading));
            if step % 4 == 0 {
                let biased = (40..=80).contains(&step);
                let at = if biased { [truth[0] + BIAS_M, truth[1]] } else { truth };
                let rms = distances(&h.radio, at, &mut rng);
                pf.observe_wifi(&input(&h, &rms, 0.5 * step as f64)).expect("the scan weighs the cloud");
                let p = pf.position_m();
                last = (p[0] - truth[0]).hypot(p[1] - truth[1]);
                if biased {
                    biased_mean += last / 11.0;
                }
            }
        }
        (biased_mean, last)
    }

    #[test]
    fn a_stretch_of_biased_scans_moves_a_tracking_cloud_less_when_tempered() {
        // Measured 3.17 m tempered against 3.70 m (`wifi_min_evidence_ratio = 1`): these synthetic scans are
        // sharper than real ones (on the shared floors the gain is larger, docs/algorithms/cold-start.md).
        let (tempered, tempered_end) = walk_through_biased_scans(0.2);
        let (plain, plain_end) = walk_through_biased_scans(1.0);
        assert!(tempered < 0.9 * plain, "tempered {tempered} m, plain {plain} m");
        // Once the scans are right again both are back on the truth.
        assert!(tempered_end < 3.0 && plain_end < 3.0, "{tempered_end} {plain_end}");
    }

    #[test]
    fn the_smoother_knows_early_where_the_walk_was_and_leaves_the_causal_output_alone() {
        let (plain, causal_errors) = walk(120, None);
        let (pf, errors, truths) = walk_kept(120, None, true);
        assert_eq!(errors, causal_errors, "keeping the past changes nothing causal");
        assert_eq!(plain.position_m(), pf.position_m());
        assert!(plain.smoothed_track().is_none());
        let track = pf.smoothed_track().expect("the past was kept");
        // A snapshot per step and per scan, and the start: times never go back.
        assert_eq!(track.len(), 1 + 120 + 30);
        assert!(track.windows(2).all(|w| w[0].t_s <= w[1].t_s));
        let error_at = |p: &SmoothedPoint| {
            let t = truths.iter().rev().find(|t| t[0] <= p.t_s + 1e-9).unwrap();
            (p.xy_m[0] - t[1]).hypot(p.xy_m[1] - t[2])
        };
        // Over the first 20 s (before the filter has settled) the smoothed track is far better than the
        // filtered one at the same scans (measured 0.40 m against 1.74 m; 0.26 against 1.04 before the scans
        // that disagree with the cloud were tempered, which slows the first settling); afterwards both track.
        let early: Vec<f64> = track.iter().filter(|p| p.t_s > 0.0 && p.t_s <= 20.0).map(error_at).collect();
        let early_mean = early.iter().sum::<f64>() / early.len() as f64;
        let causal_early = causal_errors[..10].iter().sum::<f64>() / 10.0;
        assert!(early_mean < 0.5 * causal_early && early_mean < 0.45, "smoothed {early_mean} filtered {causal_early}");
        assert!(track.iter().map(error_at).fold(0.0, f64::max) < 0.6);
        for p in &track {
            let c = p.cov_xy_m2;
            assert!(c[0][1] == c[1][0] && c[0][0] > 0.0 && c[0][0] * c[1][1] - c[0][1] * c[1][0] > 0.0, "{p:?}");
        }
    }

    #[test]
    fn the_filter_is_deterministic_for_its_seed() {
        let (a, ea) = walk(40, None);
        let (b, eb) = walk(40, None);
        assert_eq!(ea, eb);
        assert_eq!(a.position_m(), b.position_m());
    }

    #[test]
    fn a_known_pose_starts_tight_and_a_refused_step_changes_nothing() {
        let cfg = Config::default();
        let init = FilterInit {
            position_sigma_m: Some(0.5),
            heading_sigma_rad: Some(0.05),
            ..FilterInit::pose(1.0, 3.0, 4.0, 0.5, 0)
        };
        let mut pf = ParticleFilter::at_pose(&init, &cfg.particle, &cfg.filter, &WalkableSpace::default()).unwrap();
        let p = pf.position_m();
        assert!((p[0] - 3.0).hypot(p[1] - 4.0) < 0.1);
        let before = (pf.position_m(), pf.cov_xy_m2());
        assert!(!pf.predict_step(0.5, 0.7, 0.0), "a step before the state's time is refused");
        assert!(!pf.predict_step(2.0, f64::NAN, 0.0));
        assert_eq!((pf.position_m(), pf.cov_xy_m2()), before);
    }

    #[test]
    fn only_the_best_candidates_keep_weight() {
        let mut w = vec![0.1, 0.9, 0.5, 0.9, 0.2];
        keep_strongest(&mut w, 2);
        assert_eq!(w, vec![0.0, 0.9, 0.0, 0.9, 0.0]);
    }
}
