//! The engine's magnetic matching: a profile ready after a step is matched inside the strategy's search
//! area (the whole map, the WiFi circle of 5.3, the DR/WiFi circle of 5.4, the particle cloud's area),
//! screened, and either output or offered to the estimator under its level-2 rule, or its candidates handed
//! to an estimator that weighs hypotheses by them.

use super::wifi::widened_rule;
use super::Engine;
use crate::fusion::{MmArea, Strategy};
use crate::magnetic::errmodel::MagErrorModel;
use crate::magnetic::{dr_search_radius_m, MagMatch, SearchArea};
use crate::qc::{Level2, Reason};
use crate::trajectory::{Epoch, EpochKind, FixRecord, FixSource};

impl Engine {
    pub(super) fn mag_step(&mut self, t_s: f64, length_m: f64, heading_rad: f64) {
        if self.mm_off_by_survey() {
            return;
        }
        let Some(pipe) = self.mag.as_mut() else { return };
        if !pipe.step(t_s, length_m, heading_rad) {
            return;
        }
        if self.estimator.as_ref().is_some_and(|e| !e.wants_magnetic_match()) {
            return;
        }
        let area = match self.search_area(t_s) {
            Ok(a) => a,
            Err(why) => return self.record(FixRecord::without_position(t_s, FixSource::Mm, why, f64::NAN)),
        };
        let Some(pipe) = self.mag.as_mut() else { return };
        match pipe.match_in(self.map.mag(), &area) {
            Ok(m) => self.use_match(t_s, &m),
            Err(_) => self.record(FixRecord::without_position(t_s, FixSource::Mm, Reason::InvalidSearchArea, f64::NAN)),
        }
    }

    pub(super) fn search_area(&mut self, t_s: f64) -> std::result::Result<SearchArea, Reason> {
        let area = match self.plan.mm.map(|m| m.area) {
            Some(MmArea::Whole) | None => SearchArea::whole(),
            Some(MmArea::WifiCircle) => match self.last_wifi_fix {
                Some((tf, [x, y])) if t_s - tf <= self.fc.max_wifi_fix_age_s => {
                    SearchArea::circle(x, y, self.cfg.magnetic.wifi_search_radius_m)
                }
                _ => return Err(Reason::NoWifiFixForSearch),
            },
            Some(MmArea::FilterCircle) => match &self.estimator {
                Some(e) => {
                    let m = &self.cfg.magnetic;
                    let ([x, y], r) = e
                        .magnetic_search(m.min_search_radius_m, m.max_search_radius_m)
                        .unwrap_or_else(|| (e.position_m(), dr_search_radius_m(e.cov_xy_m2(), &self.cfg.magnetic)));
                    self.diag.last_search_radius_m = r;
                    SearchArea::circle(x, y, r)
                }
                None => return Err(Reason::NoEstimateForSearch),
            },
        };
        Ok(if self.map.floors().len() > 1 { area.on_floor(self.floor) } else { area })
    }

    /// The map's magnetic error model of the current floor, when this strategy weighs its fixes by it
    /// (structures 1, 2 and `pf` with `fusion.use_mm_survey_model`).
    pub(super) fn mm_survey_model(&self) -> Option<&MagErrorModel> {
        let fused = matches!(self.plan.strategy, Strategy::Structure1 | Strategy::Structure2 | Strategy::Pf);
        (fused && self.fc.use_mm_survey_model).then(|| self.map.mag_error_model(self.floor)).flatten()
    }

    /// The survey's own magnetic fixes on this map were no better than chance, and this strategy listens
    /// to the survey: it does not match at all (every match would pull the estimate to some surveyed
    /// corridor near it, wherever the walker is).
    pub(super) fn mm_off_by_survey(&self) -> bool {
        self.mm_survey_model().is_some_and(|m| !m.beats_chance())
    }

    /// Distance from `xy_m` to the estimator's current position, metres (NaN before it starts).
    pub(super) fn distance_to_estimate_m(&self, xy_m: [f64; 2]) -> f64 {
        self.estimator.as_ref().map_or(f64::NAN, |e| {
            let [ex, ey] = e.position_m();
            (xy_m[0] - ex).hypot(xy_m[1] - ey)
        })
    }

    pub(super) fn use_match(&mut self, t_s: f64, m: &MagMatch) {
        let cost = m.best_cost_ut2;
        // A match that found places (one, or several that fit about as well) weighs the hypotheses of an
        // estimator that holds several; its own checks against mismatches are the likelihood's floor.
        if matches!(m.outcome, Reason::Matched | Reason::Ambiguous) && !m.candidates.is_empty() {
            // The survey's own magnetic error on this floor, where it has one, is the candidates' spread.
            let nominal = self.cfg.particle.mm_position_sigma_m;
            let sigma_m = self.mm_survey_model().map_or(nominal, |model| model.sigma_m);
            if let Some(o) = self.estimator.as_mut().and_then(|e| e.observe_magnetic_match(m, sigma_m)) {
                let xy = m.position_m.or(m.knn_position_m).unwrap_or([m.candidates[0].x_m, m.candidates[0].y_m]);
                let rec = FixRecord {
                    t_s,
                    source: FixSource::Mm,
                    x_m: xy[0],
                    y_m: xy[1],
                    sigma_m,
                    used: true,
                    reason: o.reason,
                    innovation_m: o.innovation_m,
                    cost,
                };
                self.record(rec);
                return self.fix_used(t_s, EpochKind::Mm);
            }
        }
        let Some(xy) = m.position_m else {
            return self.record(FixRecord::without_position(t_s, FixSource::Mm, m.outcome, cost));
        };
        let floor = m.floor.unwrap_or(self.floor);
        // Offered, not put through the estimator: refused by the engine's checks, the output itself, or
        // before the start.
        let offered = |sigma_m: f64, used: bool, reason: Reason, innovation_m: f64| FixRecord {
            t_s,
            source: FixSource::Mm,
            x_m: xy[0],
            y_m: xy[1],
            sigma_m,
            used,
            reason,
            innovation_m,
            cost,
        };
        let max_spread_m = self.fc.mm_max_spread_m;
        if let Some(why) = self.mag.as_mut().and_then(|p| p.screen(m, xy, max_spread_m)) {
            return self.record(offered(f64::NAN, false, why, self.distance_to_estimate_m(xy)));
        }
        let Some(mm) = self.plan.mm else { return };
        let Some(nominal) = mm.into_estimator else {
            let sigma = self.fc.mm_sigma_m;
            self.record(offered(sigma, true, Reason::Matched, self.distance_to_estimate_m(xy)));
            if t_s >= self.start_t_s {
                let v = sigma * sigma;
                self.emit(Epoch {
                    t_s,
                    x_m: xy[0],
                    y_m: xy[1],
                    floor,
                    heading_rad: f64::NAN,
                    cov_xy_m2: [[v, 0.0], [0.0, v]],
                    kind: EpochKind::Mm,
                });
            }
            return;
        };
        let rule = match self.mm_survey_model() {
            Some(model) => mm_rule_from_model(nominal, model),
            None => nominal,
        };
        let Some(est) = self.estimator.as_mut() else {
            return self.record(offered(f64::NAN, false, Reason::BeforeStart, f64::NAN));
        };
        let (outcome, fix) = est.offer_fix(&rule, &rule.probe(FixSource::Mm, t_s, xy, mm.sigma_m));
        self.record(outcome.record(&fix, cost));
        if outcome.used {
            self.fix_used(t_s, EpochKind::Mm);
        }
    }
}

/// The level-2 rule of a magnetic fix on a map with a magnetic error model: the fusion rule of 5.4 with
/// the larger of the survey's per-axis sigma and `fusion.mm_sigma_m`, the first band widened in proportion
/// and the gate kept (the survey can make magnetic fixes less trusted, never more; trusting them more where
/// the survey's fixes were better than the nominal sigma was measured and lost on four Microsoft floors:
/// docs/algorithms/magnetic-matching.md).
pub(super) fn mm_rule_from_model(nominal: Level2, model: &MagErrorModel) -> Level2 {
    widened_rule(nominal, model.sigma_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(sigma_m: f64) -> MagErrorModel {
        MagErrorModel {
            floor: 0,
            sigma_m,
            median_error_m: sigma_m,
            over_10m_ratio: 0.0,
            matched: 50,
            tried: 200,
            walks: 10,
            search_radius_m: 10.0,
        }
    }

    #[test]
    fn the_survey_widens_a_magnetic_fix_never_narrows_it() {
        let nominal = Level2::Fusion { sigma_m: 5.0, threshold1_m: 5.0, gate_m: 10.0, widen_sigma: 0.0 };
        assert_eq!(mm_rule_from_model(nominal, &model(0.5)), nominal);
        let wide = Level2::Fusion { sigma_m: 6.0, threshold1_m: 6.0, gate_m: 10.0, widen_sigma: 0.0 };
        assert_eq!(mm_rule_from_model(nominal, &model(6.0)), wide);
        // Other rules are not the fusion's: unchanged.
        assert_eq!(mm_rule_from_model(Level2::PLAIN, &model(8.0)), Level2::PLAIN);
    }
}
