//! Which floor the walker is on (issue 17): from the WiFi radio maps of the floors ([`wifi`]) and the
//! barometer ([`baro`]), tracked by [`FloorTracker`].
//!
//! The tracker is a discrete Bayes filter (a hidden Markov model) over floors. Each usable scan multiplies
//! every floor's probability by how well that floor's radio map explains it; between scans the walker may
//! change floor with a small probability, which is the hysteresis: a few scans in a row must agree before
//! the floor moves. A working barometer changes the model: between its floor changes the floor holds
//! (almost surely), and at a change of `n` floors the probability moves `n` floors (or `n +- 1`, a
//! miscount), also onto floors the map has no radio map for. WiFi then only says which floor the walk is
//! on as a whole; the barometer says when it changes. See `docs/algorithms/floors.md`.

pub mod baro;
#[cfg(test)]
mod baro_tests;
pub mod wifi;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::validate::{check_count, check_range};

/// `[floor]`: the floor tracker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorConfig {
    /// One scan's likelihood for a floor is never below this share of the best floor's (about what a
    /// match two calibrated widths worse than the best gets): one scan cannot rule a floor out.
    pub wifi_outlier_ratio: f64,
    /// Without a barometer: probability per scan that the walker changed floor since the last one.
    pub wifi_switch_probability: f64,
    /// With a working barometer, between the changes it detects: the same probability per scan.
    pub baro_hold_switch_probability: f64,
    /// At a barometric change of `dh` metres, a move of `n` floors has the likelihood of `dh` under a
    /// normal law around `n` floor heights whose standard deviation is this share of the floor height
    /// (times sqrt(|n|): storeys differ).
    pub baro_height_sigma_ratio: f64,
    /// At a barometric change, a floor without a radio map is this much less likely than a mapped one (a
    /// site map covers the floors where people are positioned).
    pub unmapped_floor_prior_ratio: f64,
    /// With a working barometer, each scan's floor likelihoods count with this exponent: the barometer
    /// says when the floor changes, WiFi which floor the walk is on over minutes (in a part of a floor the
    /// survey missed, the floor above can explain the scans better for a while).
    pub baro_wifi_exponent: f64,
    /// The reported floor moves only when another floor's probability exceeds this.
    pub switch_probability: f64,
    /// Floors above the highest and below the lowest mapped floor the barometer can take the walker to.
    pub unmapped_floors_count: usize,
    /// The barometric floor-change detector.
    pub baro: baro::BaroConfig,
}

impl Default for FloorConfig {
    fn default() -> Self {
        crate::config::Config::default().floor
    }
}

impl FloorConfig {
    /// Range checks; errors name the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_range("floor.wifi_outlier_ratio", self.wifi_outlier_ratio, 1e-9, 1.0)?;
        check_range("floor.wifi_switch_probability", self.wifi_switch_probability, 0.0, 0.5)?;
        check_range("floor.baro_hold_switch_probability", self.baro_hold_switch_probability, 0.0, 0.5)?;
        check_range("floor.baro_height_sigma_ratio", self.baro_height_sigma_ratio, 0.01, 2.0)?;
        check_range("floor.unmapped_floor_prior_ratio", self.unmapped_floor_prior_ratio, 1e-6, 1.0)?;
        self.baro.validate()?;
        check_range("floor.switch_probability", self.switch_probability, 0.5, 1.0)?;
        check_range("floor.baro_wifi_exponent", self.baro_wifi_exponent, 0.0, 1.0)?;
        check_count("floor.unmapped_floors_count", self.unmapped_floors_count, 0, 20)
    }
}

/// The discrete Bayes filter over floors (module documentation).
#[derive(Clone, Debug)]
pub struct FloorTracker {
    cfg: FloorConfig,
    /// Candidate floors, ascending and contiguous: the mapped ones and `unmapped_floors_count` beyond.
    floors: Vec<i32>,
    /// Whether each candidate has a radio map.
    mapped: Vec<bool>,
    /// Probability of each candidate (all zero before the first evidence without a start floor).
    p: Vec<f64>,
    /// The reported floor.
    current: Option<i32>,
    /// A barometer is working: floors hold between its changes.
    barometer: bool,
    /// Floor changes of the reported floor so far.
    changes: usize,
}

impl FloorTracker {
    /// A tracker over `mapped_floors` (the floors with a radio map; empty: floor 0 only), starting on
    /// `start_floor` when it is known, else undecided until the first scan.
    pub fn new(mapped_floors: &[i32], start_floor: Option<i32>, cfg: &FloorConfig) -> FloorTracker {
        let margin = cfg.unmapped_floors_count as i32;
        let lo = mapped_floors.iter().copied().chain(start_floor).min().unwrap_or(0) - margin;
        let hi = mapped_floors.iter().copied().chain(start_floor).max().unwrap_or(0) + margin;
        let floors: Vec<i32> = (lo..=hi).collect();
        let mapped: Vec<bool> = floors.iter().map(|f| mapped_floors.contains(f)).collect();
        let mut p = vec![0.0; floors.len()];
        if let Some(s) = start_floor {
            p[(s - lo) as usize] = 1.0;
        }
        FloorTracker { cfg: cfg.clone(), floors, mapped, p, current: start_floor, barometer: false, changes: 0 }
    }

    /// The reported floor (`None` before the first evidence without a start floor).
    pub fn floor(&self) -> Option<i32> {
        self.current
    }

    /// Probability of each candidate floor, ascending by floor.
    pub fn posterior(&self) -> impl Iterator<Item = (i32, f64)> + '_ {
        self.floors.iter().copied().zip(self.p.iter().copied())
    }

    /// How many times the reported floor changed.
    pub fn changes(&self) -> usize {
        self.changes
    }

    /// Says whether a barometer is working (its changes are then the only likely floor changes).
    pub fn set_barometer(&mut self, working: bool) {
        self.barometer = working;
    }

    fn undecided(&self) -> bool {
        self.p.iter().all(|&v| v == 0.0)
    }

    /// One scan's floor likelihoods (from [`wifi::scan_floor_likelihoods`]; a mapped floor missing there
    /// gets the outlier floor, so do the floors without a radio map).
    pub fn observe_scan(&mut self, likelihoods: &[(i32, f64)]) {
        if likelihoods.is_empty() {
            return;
        }
        if self.undecided() {
            // A uniform prior over the mapped floors.
            let m = self.mapped.iter().filter(|&&b| b).count().max(1) as f64;
            for (p, &mapped) in self.p.iter_mut().zip(&self.mapped) {
                *p = if mapped || self.mapped.iter().all(|&b| !b) { 1.0 / m } else { 0.0 };
            }
        } else {
            // The walker may have changed floor (onto a mapped one: only those can explain a scan).
            let ps =
                if self.barometer { self.cfg.baro_hold_switch_probability } else { self.cfg.wifi_switch_probability };
            let m = self.mapped.iter().filter(|&&b| b).count();
            if m >= 1 && ps > 0.0 {
                // Each floor keeps 1 - ps of its probability and spreads ps evenly over the other mapped floors.
                let old = self.p.clone();
                let mut next: Vec<f64> = old.iter().map(|&q| q * (1.0 - ps)).collect();
                for (j, &q) in old.iter().enumerate() {
                    let targets = m - usize::from(self.mapped[j]);
                    if q == 0.0 || targets == 0 {
                        next[j] += q * ps; // nowhere to go
                        continue;
                    }
                    let share = q * ps / targets as f64;
                    for (i, v) in next.iter_mut().enumerate() {
                        if i != j && self.mapped[i] {
                            *v += share;
                        }
                    }
                }
                self.p = next;
            }
        }
        let floor_ratio = self.cfg.wifi_outlier_ratio;
        let weight = if self.barometer { self.cfg.baro_wifi_exponent } else { 1.0 };
        for (i, p) in self.p.iter_mut().enumerate() {
            let l = likelihoods.iter().find(|e| e.0 == self.floors[i]).map_or(floor_ratio, |e| e.1.max(floor_ratio));
            *p *= l.powf(weight);
        }
        self.normalise();
        self.decide(self.cfg.switch_probability);
    }

    /// A barometric floor change of `altitude_change_m` (up positive) in a building whose storeys are
    /// `storey_height_m` high: each floor's probability moves to the floors whose height difference explains
    /// the change (module documentation).
    pub fn observe_floor_change(&mut self, altitude_change_m: f64, storey_height_m: f64) {
        if self.undecided() || !altitude_change_m.is_finite() || !storey_height_m.is_finite() || storey_height_m <= 0.0
        {
            return;
        }
        let old = std::mem::replace(&mut self.p, vec![0.0; self.floors.len()]);
        for (i, &q) in old.iter().enumerate() {
            if q == 0.0 {
                continue;
            }
            // A change is a change: staying on the floor is not one of its outcomes.
            let mut row: Vec<f64> = (0..self.floors.len())
                .map(|j| {
                    let n = (self.floors[j] - self.floors[i]) as f64;
                    if n == 0.0 {
                        return 0.0;
                    }
                    let sigma = self.cfg.baro_height_sigma_ratio * storey_height_m * n.abs().sqrt();
                    let z = (altitude_change_m - n * storey_height_m) / sigma;
                    let prior = if self.mapped[j] { 1.0 } else { self.cfg.unmapped_floor_prior_ratio };
                    prior * (-0.5 * z * z).exp() / sigma
                })
                .collect();
            let total: f64 = row.iter().sum();
            if total.is_nan() || total <= 0.0 {
                // Beyond every candidate: the farthest one in the change's direction.
                let j = if altitude_change_m > 0.0 { self.floors.len() - 1 } else { 0 };
                row.iter_mut().for_each(|v| *v = 0.0);
                row[j] = 1.0;
            } else {
                row.iter_mut().for_each(|v| *v /= total);
            }
            for (p, r) in self.p.iter_mut().zip(&row) {
                *p += q * r;
            }
        }
        self.normalise();
        // The detected change is itself the hysteresis: report the most probable floor after it.
        self.decide(0.0);
    }

    /// The floor [`observe_floor_change`](Self::observe_floor_change) would report for this change, without
    /// taking it (a change still under way: the floor to show while the barometer confirms it).
    pub fn floor_after_change(&self, altitude_change_m: f64, storey_height_m: f64) -> Option<i32> {
        let mut probe = self.clone();
        probe.observe_floor_change(altitude_change_m, storey_height_m);
        probe.floor()
    }

    fn normalise(&mut self) {
        let s: f64 = self.p.iter().sum();
        if s > 0.0 && s.is_finite() {
            self.p.iter_mut().for_each(|v| *v /= s);
        } else {
            // Every floor explains nothing (cannot happen with the outlier floor): keep the reported one.
            self.p.iter_mut().for_each(|v| *v = 0.0);
            if let Some(c) = self.current {
                let j = (c - self.floors[0]) as usize;
                self.p[j] = 1.0;
            }
        }
    }

    /// Reports the most probable floor when its probability exceeds `threshold` (or nothing was reported).
    fn decide(&mut self, threshold: f64) {
        let Some((j, &pmax)) = self.p.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else { return };
        let best = self.floors[j];
        match self.current {
            None => self.current = Some(best),
            Some(c) if c != best && pmax > threshold => {
                self.current = Some(best);
                self.changes += 1;
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> FloorConfig {
        crate::config::Config::default().floor
    }

    fn lik(best: i32, floors: &[i32]) -> Vec<(i32, f64)> {
        floors.iter().map(|&f| (f, if f == best { 1.0 } else { 0.0 })).collect()
    }

    #[test]
    fn the_first_scan_decides_then_a_lone_disagreeing_scan_does_not_move_the_floor() {
        let mut t = FloorTracker::new(&[0, 1, 2], None, &cfg());
        assert_eq!(t.floor(), None);
        t.observe_scan(&lik(1, &[0, 1, 2]));
        assert_eq!(t.floor(), Some(1));
        t.observe_scan(&lik(2, &[0, 1, 2]));
        assert_eq!(t.floor(), Some(1), "one scan is not enough");
        for _ in 0..6 {
            t.observe_scan(&lik(2, &[0, 1, 2]));
        }
        assert_eq!(t.floor(), Some(2), "a stream of scans is");
        assert_eq!(t.changes(), 1);
        let total: f64 = t.posterior().map(|e| e.1).sum();
        assert!((total - 1.0).abs() < 1e-12);
        assert!(t.posterior().all(|(f, p)| p >= 0.0 && (p == 0.0 || (-3..=5).contains(&f))));
    }

    #[test]
    fn with_a_barometer_the_floor_moves_at_its_changes_even_onto_an_unmapped_floor() {
        let mut t = FloorTracker::new(&[0, 2], Some(0), &cfg());
        t.set_barometer(true);
        for _ in 0..5 {
            t.observe_scan(&lik(0, &[0, 2]));
        }
        // Scans that favour floor 2 without a barometric change hardly move the floor ...
        for _ in 0..30 {
            t.observe_scan(&lik(2, &[0, 2]));
        }
        assert_eq!(t.floor(), Some(0));
        // ... a change of one storey up goes to floor 1, which has no radio map ...
        t.observe_floor_change(4.1, 4.0);
        assert_eq!(t.floor(), Some(1));
        t.observe_floor_change(3.8, 4.0);
        assert_eq!(t.floor(), Some(2));
        t.observe_floor_change(-8.3, 4.0);
        assert_eq!(t.floor(), Some(0));
        assert_eq!(t.changes(), 3);
    }

    #[test]
    fn a_step_between_one_and_two_storeys_prefers_the_mapped_floor() {
        // The IPIN building: levels 0 and -2 mapped, 5.9 m apart (1.5 default storeys).
        let mut t = FloorTracker::new(&[-2, 0], Some(0), &cfg());
        t.set_barometer(true);
        t.observe_floor_change(-5.9, 4.0);
        assert_eq!(t.floor(), Some(-2));
        t.observe_floor_change(5.7, 4.0);
        assert_eq!(t.floor(), Some(0));
        // A clean one-storey step still goes to the unmapped floor between.
        t.observe_floor_change(-4.0, 4.0);
        assert_eq!(t.floor(), Some(-1));
    }

    #[test]
    fn without_evidence_nothing_is_decided() {
        let mut t = FloorTracker::new(&[3], None, &cfg());
        t.observe_floor_change(4.0, 4.0);
        t.observe_scan(&[]);
        assert_eq!(t.floor(), None);
        t.observe_scan(&[(3, 1.0)]);
        assert_eq!(t.floor(), Some(3));
    }

    #[test]
    fn defaults_are_valid_and_ranges_are_checked() {
        cfg().validate().unwrap();
        let bad = FloorConfig { switch_probability: 0.2, ..cfg() };
        assert!(bad.validate().unwrap_err().to_string().contains("floor.switch_probability"));
    }
}
