//! The engine's WiFi: every scan located (5.2), its fix counted towards the start while there is none,
//! then output or offered to the estimator under the fusion level 2 (5.4), with the re-fit after a
//! divergence; or, for an estimator that weighs hypotheses by whole scans (the particle filter), the scan's
//! nearest RPs, from the first scan on; and the floor from the accepted fixes.

use super::Engine;
use crate::filter::FilterInit;
use crate::fusion::particle::{ParticleFilter, WifiStartInput};
use crate::fusion::plan::{OutputOf, WifiUse};
use crate::fusion::start::{init_from_fit, Start};
use crate::fusion::Estimator;
use crate::fusion::{FusionConfig, StartKind};
use crate::qc::{Level2, Reason};
use crate::trajectory::{Epoch, EpochKind, FixRecord};
use crate::wifi::{FixPosition, WifiFix};

/// The WiFi likelihood the particle filter weighs a scan with (`Engine::likelihood_shape`).
struct LikelihoodShape {
    rms_sigma_db: f64,
    expected_likelihood: f64,
    rp_radius_m: f64,
}

impl Engine {
    pub(super) fn on_wifi(&mut self, t_s: f64, scan: &[(u32, f64)]) {
        self.last_wifi_scan_s = t_s;
        let starting = matches!(self.start, Start::Wifi(_) | Start::FirstScan);
        if self.wifi.is_none() || (!self.plan.uses_wifi() && !starting) {
            return;
        }
        if self.estimator.is_some() && self.plan.wants_profile_links(&self.cfg) {
            self.odometry.links(t_s, &mut self.links);
        } else {
            self.links.clear();
        }
        let Some(loc) = self.wifi.as_mut() else { return };
        let fix = loc.locate(self.map.radio(), t_s, scan, &self.links);
        self.odometry.scan(t_s, self.cfg.wifi.profile_max_scans_count);
        self.track_floor(&fix);
        if let (true, Some(p)) = (fix.accepted, fix.position) {
            self.last_wifi_fix = Some((t_s, [p.x_m, p.y_m]));
        }
        if matches!(self.start, Start::FirstScan) {
            self.start_from_scan(t_s, &fix);
        } else if starting {
            self.wifi_before_start(t_s, &fix);
        } else if !self.scan_into_estimator(t_s, &fix) {
            self.wifi_fix(t_s, &fix);
        }
    }

    /// The floor tracker takes the scan (on a map of several floors): each floor's likelihood from the
    /// scan's distances to every RP, which stay for the particle filter. Called once per scan, right after
    /// locating it: the last scan's distances are dropped here, so each scan's are computed at most once,
    /// by whichever needs them first.
    pub(super) fn track_floor(&mut self, fix: &WifiFix) {
        self.rp_rms_db.clear();
        self.floor_lik.clear();
        if !self.multi_floor || !Self::scan_is_usable(fix) {
            return;
        }
        let Some(loc) = self.wifi.as_mut() else { return };
        loc.distances_to_rps(self.map.radio(), &mut self.rp_rms_db);
        let sigma_db = self.likelihood_shape().rms_sigma_db;
        crate::floor::wifi::scan_floor_likelihoods(
            self.map.radio(),
            &self.rp_rms_db,
            sigma_db,
            self.cfg.floor.wifi_outlier_ratio,
            &mut self.floor_lik,
        );
        self.floors.observe_scan(&self.floor_lik);
        self.apply_tracked_floor();
    }

    /// Moves everything onto the tracker's floor (or the floor a barometric change under way leads to)
    /// when it changed.
    pub(super) fn apply_tracked_floor(&mut self) {
        let Some(f) = self.provisional_floor.or(self.floors.floor()) else { return };
        if f != self.floor {
            self.floor = f;
            self.diag.floor_changes += 1;
            if let Some(est) = self.estimator.as_mut() {
                est.move_to_floor(f);
            }
        }
    }

    /// The current floor, when a map of several floors knows it: the floor the particle filter's particles
    /// are on.
    fn tracked_floor(&self) -> Option<i32> {
        // The engine's floor: the tracker's, or the one a barometric change under way leads to.
        (self.multi_floor && self.floors.floor().is_some()).then_some(self.floor)
    }

    /// A barometric floor change is under way (the altitude has moved, the detector not yet confirmed).
    fn between_floors(&self) -> bool {
        self.baro.as_ref().is_some_and(|b| b.pending_change_m().is_some())
    }

    /// A scan good enough to weigh hypotheses by: enough APs above the threshold and a best RP that
    /// matches (level-1 criteria 1-3); the spread of the RPs and the history check are the particle
    /// filter's own business (it holds several places at once).
    fn scan_is_usable(fix: &WifiFix) -> bool {
        fix.accepted || matches!(fix.reason, Reason::RpSpread | Reason::HistoryInconsistent)
    }

    /// The site-frame walking heading the compass gives now, with its standard deviation, when the map has
    /// a compass and the recent field is undisturbed and steady.
    fn compass_heading(&self, t_s: f64) -> Option<(f64, f64)> {
        let cal = self.map.heading()?;
        // A compass whose walks disagree by more than a radian says nothing a uniform heading would not
        // (a site whose field is bent by the building itself).
        if cal.walk_sigma_rad > 1.0 {
            return None;
        }
        let r = self.front.compass(t_s)?;
        // A steady field over the window (the readings agree) and of the site's usual strength.
        if !(r.agreement_ratio >= 0.9 && cal.trusts_field(r.field_ut)) {
            return None;
        }
        let min = crate::units::deg_to_rad(self.cfg.particle.init_min_heading_sigma_deg);
        Some((self.front.raw_heading_rad() + cal.offset_rad(r.d_rad), cal.walk_sigma_rad.max(min)))
    }

    /// The WiFi likelihood on this site (its calibration, else that of a half-normal spread over a fully
    /// mapped floor with the configured kernel): the width in dB (never below the configured floor), the
    /// mean likelihood a cloud at the true place sees, and the kernel radius a particle reads it with, m.
    fn likelihood_shape(&self) -> LikelihoodShape {
        let p = &self.cfg.particle;
        self.map.likelihood_calibration().map_or(
            LikelihoodShape {
                rms_sigma_db: p.wifi_min_rms_sigma_db,
                expected_likelihood: 0.75,
                rp_radius_m: p.wifi_rp_radius_m,
            },
            |c| LikelihoodShape {
                rms_sigma_db: c.rms_sigma_db.max(p.wifi_min_rms_sigma_db),
                expected_likelihood: c.true_place_likelihood_mean,
                rp_radius_m: c.rp_radius_m,
            },
        )
    }

    /// The likelihood of an unmapped place for the current scan (`rp_rms_db`): the site's calibration at
    /// the scan's best match, else the configured ratio. Only the particle filter's weighing needs it.
    fn scan_unmapped_ratio(&self) -> f64 {
        let p = &self.cfg.particle;
        self.map.likelihood_calibration().map_or(p.wifi_unmapped_ratio, |c| {
            c.unmapped_ratio(&p.likelihood_reading(), crate::wifi::calibration::best_distance_db(&self.rp_rms_db))
        })
    }

    /// The scan's distances to every RP, when it is usable.
    fn scan_input(&mut self, fix: &WifiFix) -> bool {
        if !Self::scan_is_usable(fix) {
            self.rp_rms_db.clear();
            return false;
        }
        // Empty unless the floor tracker computed them for this scan already.
        if self.rp_rms_db.is_empty() {
            if let Some(loc) = self.wifi.as_mut() {
                loc.distances_to_rps(self.map.radio(), &mut self.rp_rms_db);
            }
        }
        !self.rp_rms_db.is_empty()
    }

    /// The particle filter's start from nothing: at the first usable scan once the attitude is aligned.
    fn start_from_scan(&mut self, t_s: f64, fix: &WifiFix) {
        let aligned = self.front.attitude().is_aligned() && self.front.aligned_at_s().is_some();
        if !aligned || !self.scan_input(fix) {
            let reason = if fix.accepted { Reason::BeforeStart } else { fix.reason };
            return self.record(Self::wifi_record(fix, false, reason));
        }
        let heading = self.compass_heading(t_s);
        let floor = self.tracked_floor().or(fix.position.map(|p| p.floor)).unwrap_or(self.floor);
        let shape = self.likelihood_shape();
        let input = WifiStartInput {
            t_s,
            radio: self.map.radio(),
            rms_db: &self.rp_rms_db,
            rms_sigma_db: shape.rms_sigma_db,
            rp_radius_m: shape.rp_radius_m,
            unmapped_ratio: self.scan_unmapped_ratio(),
            expected_likelihood: shape.expected_likelihood,
            heading,
            floor,
            tracked_floor: self.tracked_floor(),
            between_floors: self.between_floors(),
        };
        let Ok(pf) = ParticleFilter::from_wifi(&input, &self.cfg.particle, &self.cfg.filter, self.map.walkable())
        else {
            return self.record(Self::wifi_record(fix, false, Reason::BeforeStart));
        };
        // The walking heading the steps are told in: the compass's, else the attitude track's own (the
        // particles carry their headings; only the steps' output needs one).
        let raw = self.front.raw_heading_rad();
        self.front.set_heading_offset(heading.map_or(0.0, |h| h.0 - raw));
        let [x_m, y_m] = pf.position_m();
        let init = FilterInit {
            t_s,
            x_m,
            y_m,
            heading_rad: heading.map_or(raw, |h| h.0),
            floor: pf.floor(),
            position_sigma_m: None,
            heading_sigma_rad: None,
        };
        self.record(Self::wifi_record(fix, true, Reason::Used));
        self.started(Box::new(pf), &init, StartKind::Wifi);
        self.last_fix_used_s = self.last_fix_used_s.max(t_s);
    }

    /// An estimator that weighs hypotheses by whole scans takes this one (true), or says it takes fixes
    /// (false, and the caller offers the locator's fix).
    fn scan_into_estimator(&mut self, t_s: f64, fix: &WifiFix) -> bool {
        if self.plan.wifi != WifiUse::IntoEstimator
            || self.estimator.as_ref().and_then(|e| e.particle_stats()).is_none()
        {
            return false;
        }
        if !self.scan_input(fix) {
            let reason = if fix.accepted { Reason::NoMatchingRp } else { fix.reason };
            self.record(Self::wifi_record(fix, false, reason));
            return true;
        }
        let heading = self.compass_heading(t_s);
        let shape = self.likelihood_shape();
        let input = WifiStartInput {
            t_s,
            radio: self.map.radio(),
            rms_db: &self.rp_rms_db,
            rms_sigma_db: shape.rms_sigma_db,
            rp_radius_m: shape.rp_radius_m,
            unmapped_ratio: self.scan_unmapped_ratio(),
            expected_likelihood: shape.expected_likelihood,
            heading,
            floor: self.floor,
            tracked_floor: self.tracked_floor(),
            between_floors: self.between_floors(),
        };
        let Some(est) = self.estimator.as_mut() else { return false };
        match est.observe_wifi_scan(&input) {
            Some(o) => {
                let mut rec = Self::wifi_record(fix, true, o.reason);
                rec.innovation_m = o.innovation_m;
                self.record(rec);
                self.fix_used(t_s, EpochKind::Wifi);
            }
            None => self.record(Self::wifi_record(fix, false, Reason::NoMatchingRp)),
        }
        true
    }

    pub(super) fn wifi_record(fix: &WifiFix, used: bool, reason: Reason) -> FixRecord {
        let p = fix.position;
        FixRecord {
            t_s: fix.t_s,
            source: fix.method.source(),
            x_m: p.map_or(f64::NAN, |p| p.x_m),
            y_m: p.map_or(f64::NAN, |p| p.y_m),
            sigma_m: p.map_or(f64::NAN, |p| p.sigma_m),
            used,
            reason,
            innovation_m: f64::NAN,
            cost: fix.cost,
        }
    }

    pub(super) fn wifi_before_start(&mut self, t_s: f64, fix: &WifiFix) {
        let accepted = fix.accepted.then_some(fix.position).flatten();
        let output = accepted.is_some() && self.plan.outputs_wifi_before_start();
        let reason = if fix.accepted { Reason::BeforeStart } else { fix.reason };
        self.record(Self::wifi_record(fix, output, reason));
        if let (true, Some(p)) = (output, accepted) {
            self.emit(wifi_epoch(t_s, &p));
        }
        let Some(p) = accepted else { return };
        let Start::Wifi(ws) = &mut self.start else { return };
        ws.fix(p.x_m, p.y_m, &self.fc);
        let Some(fit) = ws.try_fit(&self.fc, self.cfg.wifi.min_sigma_m) else { return };
        let Some((t_last, raw_last)) = ws.last_step() else { return };
        let attempts = ws.attempts;
        self.front.set_heading_offset(fit.offset_rad);
        let init = init_from_fit(&fit, t_last, raw_last, p.floor, &self.cfg);
        if self.start_estimator(&init, StartKind::Wifi) {
            self.diag.heading_fit = Some(fit);
            self.diag.start_attempts = attempts;
            self.fix_used_without_output(t_s);
        }
    }

    /// A fix used whose effect is already in the output (the start epoch).
    pub(super) fn fix_used_without_output(&mut self, t_s: f64) {
        self.last_fix_used_s = self.last_fix_used_s.max(t_s);
    }

    pub(super) fn wifi_fix(&mut self, t_s: f64, fix: &WifiFix) {
        let into_estimator = self.plan.wifi == WifiUse::IntoEstimator;
        let position = fix.accepted.then_some(fix.position).flatten();
        let (Some(p), true, true) = (position, into_estimator, self.estimator.is_some()) else {
            // B and E use the locator's verdict as it is; a rejected fix is rejected everywhere.
            let (used, reason) = match (into_estimator, position.is_some()) {
                (true, true) => (false, Reason::BeforeStart),
                (true, false) => (false, fix.reason),
                (false, ok) => (ok, fix.reason),
            };
            self.record(Self::wifi_record(fix, used, reason));
            if let (true, Some(p)) =
                (used && self.plan.output == OutputOf::WifiFixes && t_s >= self.start_t_s, position)
            {
                self.emit(wifi_epoch(t_s, &p));
            }
            return;
        };
        let Some(est) = self.estimator.as_mut() else { return };
        let rule = if self.fc.use_wifi_survey_sigma && fix.learned_sigma_m.is_finite() {
            // The survey's sigma for a fix that matched this well, widened while the recent fixes have
            // disagreed with the filter by more than their sigmas allow (the NIS against that sigma), and
            // never below the nominal one: the bands of 5.4 with that sigma, the gate unchanged.
            let nis = nis_against(est.position_m(), est.cov_xy_m2(), [p.x_m, p.y_m], fix.learned_sigma_m);
            self.wifi_bias.observe(nis, self.fc.wifi_bias_memory_count as f64);
            let honest_m = fix.learned_sigma_m * self.wifi_bias.inflation();
            widened_rule(self.plan.wifi_level2, honest_m)
        } else {
            self.plan.wifi_level2
        };
        let sigma_m = match rule {
            Level2::Fusion { sigma_m, .. } => sigma_m,
            _ => self.plan.wifi_sigma_m,
        };
        let (outcome, applied) = est.offer_fix(&rule, &rule.probe(fix.method.source(), t_s, [p.x_m, p.y_m], sigma_m));
        let mut rec = outcome.record(&applied, fix.cost);
        if self.fc.reset_after_rejections_count > 0 {
            self.recent.fix(p.x_m, p.y_m, &self.fc);
        }
        let mut refitted = false;
        if outcome.used {
            self.gate_rejections = 0;
        } else if matches!(outcome.reason, Reason::InnovationAboveGate | Reason::NisAboveGate) {
            self.gate_rejections += 1;
            refitted = self.try_refit([p.x_m, p.y_m]);
            if refitted {
                // The fix itself failed the gate (kept as not used); the estimator now follows the fit of
                // the recent ones.
                rec.reason = Reason::GateRefitFromWifi;
            }
        }
        self.record(rec);
        if outcome.used || refitted {
            self.fix_used(t_s, EpochKind::Wifi);
        }
    }

    /// After `fusion.reset_after_rejections_count` WiFi fixes in a row that agree with each other (level 1)
    /// but not with the estimator (level 2), it has diverged (most often its heading): re-fit position and
    /// heading from the recent fixes against the PDR track, as the WiFi start does, and restart there when
    /// the fit is good and explains the rejection (the newest fix lies on the fitted track; a burst of
    /// wrong fixes among good ones gives a fit that follows the good ones, and no restart).
    pub(super) fn try_refit(&mut self, newest_m: [f64; 2]) -> bool {
        let n = self.fc.reset_after_rejections_count;
        if n == 0 || self.gate_rejections < n {
            return false;
        }
        let refit_cfg = FusionConfig { init_min_inlier_ratio: self.fc.refit_min_inlier_ratio, ..self.fc.clone() };
        let Some(fit) = self
            .recent
            .try_fit(&refit_cfg, self.cfg.wifi.min_sigma_m)
            .filter(|fit| (fit.x_m - newest_m[0]).hypot(fit.y_m - newest_m[1]) <= self.fc.wifi_gate_m)
        else {
            return false;
        };
        let (Some((_, last_heading)), Some(est)) = (self.recent.last_step(), self.estimator.as_mut()) else {
            return false;
        };
        let init = init_from_fit(&fit, est.t_s(), last_heading, self.floor, &self.cfg);
        if est.restart(&init).is_err() {
            return false;
        }
        self.gate_rejections = 0;
        self.wifi_bias = WifiBias::default();
        self.diag.resets += 1;
        true
    }
}

/// The WiFi fixes' recent consistency with the filter: a running mean of their normalised innovation
/// squared against the learned sigma (2 degrees of freedom: 2 on average when the sigmas are honest and the
/// filter's covariance too). A stream of biased fixes (a part of the floor the survey covers badly, a
/// device the map does not fit) keeps it high, and the fixes' sigma is widened by the square root of its
/// excess over 2, so such a stream moves the estimate little instead of pulling it off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct WifiBias {
    mean_nis: f64,
}

/// A level-2 fusion rule with a fix's honest sigma (WiFi: the survey's error model with the bias widening;
/// magnetic: the map's magnetic error model): the sigma and the first band widened to it when it is above
/// the nominal one (a fix is never trusted more than 5.5's sigma says), the gate kept.
pub(crate) fn widened_rule(nominal: Level2, honest_m: f64) -> Level2 {
    match nominal {
        Level2::Fusion { sigma_m, threshold1_m, gate_m, widen_sigma } if honest_m > sigma_m => {
            let threshold1_m = (threshold1_m * honest_m / sigma_m).min(gate_m).max(threshold1_m);
            Level2::Fusion { sigma_m: honest_m, threshold1_m, gate_m, widen_sigma }
        }
        other => other,
    }
}

/// One fix counts at most this much in the running mean (a lone outlier must not silence the good fixes
/// after it for long).
const MAX_NIS_COUNTED: f64 = 50.0;

impl Default for WifiBias {
    fn default() -> Self {
        WifiBias { mean_nis: 2.0 }
    }
}

impl WifiBias {
    /// Takes one fix's NIS into the running mean over about `memory_fixes` fixes (NaN: ignored).
    pub(crate) fn observe(&mut self, nis: f64, memory_fixes: f64) {
        if nis.is_finite() && nis >= 0.0 {
            self.mean_nis += (nis.min(MAX_NIS_COUNTED) - self.mean_nis) / memory_fixes.max(1.0);
        }
    }

    /// The factor on the learned sigma: 1 while the fixes are consistent.
    pub(crate) fn inflation(&self) -> f64 {
        (self.mean_nis / 2.0).max(1.0).sqrt()
    }
}

/// The normalised innovation squared of a fix at `fix_m` with isotropic `sigma_m` against an estimate at
/// `position_m` with covariance `cov_xy_m2` (NaN when the sum is not invertible).
pub(crate) fn nis_against(position_m: [f64; 2], cov_xy_m2: [[f64; 2]; 2], fix_m: [f64; 2], sigma_m: f64) -> f64 {
    let v = sigma_m * sigma_m;
    let (a, b, d) = (cov_xy_m2[0][0] + v, 0.5 * (cov_xy_m2[0][1] + cov_xy_m2[1][0]), cov_xy_m2[1][1] + v);
    let det = a * d - b * b;
    if !(det.is_finite() && det > 0.0) {
        return f64::NAN;
    }
    let (ex, ey) = (fix_m[0] - position_m[0], fix_m[1] - position_m[1]);
    (d * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / det
}

/// A WiFi fix output as it is (no estimator): its position, floor and covariance, no heading.
fn wifi_epoch(t_s: f64, p: &FixPosition) -> Epoch {
    let (x_m, y_m, floor, cov_xy_m2) = (p.x_m, p.y_m, p.floor, p.cov_xy_m2);
    Epoch { t_s, x_m, y_m, floor, heading_rad: f64::NAN, cov_xy_m2, kind: EpochKind::Wifi }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qc::Verdict;
    use crate::wifi::synthetic::Rng;

    #[test]
    fn the_nis_of_a_fix_is_its_mahalanobis_distance_squared() {
        // 6 m east of an estimate with variance 9 m^2 on each axis, fix sigma 4 m: 36 / (9 + 16).
        let nis = nis_against([0.0, 0.0], [[9.0, 0.0], [0.0, 9.0]], [6.0, 0.0], 4.0);
        assert!((nis - 36.0 / 25.0).abs() < 1e-12);
        // Correlation: along the long axis of the ellipse the same offset costs less.
        let along = nis_against([0.0, 0.0], [[10.0, 8.0], [8.0, 10.0]], [3.0, 3.0], 1.0);
        let across = nis_against([0.0, 0.0], [[10.0, 8.0], [8.0, 10.0]], [3.0, -3.0], 1.0);
        assert!(along < across, "{along} {across}");
        assert!(nis_against([0.0, 0.0], [[f64::NAN, 0.0], [0.0, 1.0]], [1.0, 1.0], 1.0).is_nan());
    }

    #[test]
    fn the_learned_sigma_never_trusts_a_fix_more_than_the_nominal_rule() {
        let nominal = Level2::Fusion { sigma_m: 10.0, threshold1_m: 10.0, gate_m: 15.0, widen_sigma: 0.0 };
        // Below the nominal sigma: the thesis's rule as it is.
        assert_eq!(widened_rule(nominal, 3.0), nominal);
        // Above: the sigma and the first band widened, the gate kept.
        let wide = widened_rule(nominal, 12.0);
        assert_eq!(wide, Level2::Fusion { sigma_m: 12.0, threshold1_m: 12.0, gate_m: 15.0, widen_sigma: 0.0 });
        let cov = [[4.0, 0.0], [0.0, 4.0]];
        for d in [1.0, 8.0, 11.0, 14.0, 14.9] {
            let sigma_of = |v| match v {
                Verdict::Keep(_) => 12.0,
                Verdict::Scale(s, _) => s,
                Verdict::Refuse(_) => f64::INFINITY,
            };
            let (w, n) = (wide.judge(d, 1.0, cov), nominal.judge(d, 1.0, cov));
            let nominal_sigma = match n {
                Verdict::Keep(_) => 10.0,
                Verdict::Scale(s, _) => s,
                Verdict::Refuse(_) => f64::INFINITY,
            };
            assert!(sigma_of(w) >= nominal_sigma, "d = {d}: {w:?} against {n:?}");
        }
        assert_eq!(wide.judge(15.5, 1.0, cov), Verdict::Refuse(Reason::InnovationAboveGate));
        // Far above: the first band stops at the gate.
        let very = widened_rule(nominal, 40.0);
        assert_eq!(very, Level2::Fusion { sigma_m: 40.0, threshold1_m: 15.0, gate_m: 15.0, widen_sigma: 0.0 });
    }

    #[test]
    fn honest_fixes_keep_their_sigma_and_a_biased_stream_is_widened() {
        let mut rng = Rng::new(16);
        let (p, sigma) = ([[4.0, 0.0], [0.0, 4.0]], 5.0);
        let s = (4.0f64 + sigma * sigma).sqrt();
        let mut honest = WifiBias::default();
        let mut most = 1.0f64;
        for _ in 0..500 {
            let fix = [s * rng.normal(), s * rng.normal()];
            honest.observe(nis_against([0.0, 0.0], p, fix, sigma), 8.0);
            most = most.max(honest.inflation());
        }
        assert!(honest.inflation() < 1.3 && most < 2.0, "honest stream: {} (max {most})", honest.inflation());
        // The same fixes 20 m off: after a few fixes their sigma is widened until they are consistent.
        let mut biased = WifiBias::default();
        for i in 0..12 {
            let fix = [20.0 + s * rng.normal(), s * rng.normal()];
            biased.observe(nis_against([0.0, 0.0], p, fix, sigma), 8.0);
            if i == 0 {
                assert!(biased.inflation() < 2.5, "one fix does not silence the stream");
            }
        }
        let widened = sigma * biased.inflation();
        // At equilibrium the NIS against the widened sigma is about 2: sigma near 20 / sqrt 2.
        assert!(widened > 11.0 && widened < 17.0, "biased stream: sigma widened to {widened} m");
        // NaN is ignored.
        let before = biased;
        biased.observe(f64::NAN, 8.0);
        assert_eq!(before, biased);
    }
}
