//! What a strategy does, derived once from its name: which sources feed the estimator, where magnetic
//! matching searches, which level-2 rule each source's fixes meet, and what the output is. The engine
//! reads the plan instead of asking the strategy per event.

use super::{MmArea, Strategy};
use crate::config::Config;
use crate::error::Result;
use crate::qc::Level2;
use crate::wifi::WifiMethod;

/// What a strategy outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputOf {
    /// The estimator's state: one epoch at the start, per step and per used fix (A, C, G, H, DR/MM).
    Estimator,
    /// The accepted WiFi fixes (B).
    WifiFixes,
    /// The magnetic matches (D, E, F).
    MmFixes,
}

/// Which estimator carries the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimatorKind {
    /// The position-tracking Kalman filter of 4.3 (every thesis strategy).
    Kalman,
    /// The map-aware particle filter of structure 3 (`pf`).
    Particle,
}

/// What WiFi fixes are used for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WifiUse {
    /// Nothing beyond the start.
    None,
    /// They are the output (B).
    Output,
    /// They centre magnetic matching's search circle (E; also G, which feeds them to the filter too).
    SearchCircle,
    /// They update the estimator (C, F's DR/WiFi estimate, G, H).
    IntoEstimator,
}

/// How magnetic matching runs in a strategy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MmPlan {
    /// Where it searches.
    pub area: MmArea,
    /// The level-2 rule its fixes meet in the estimator; `None` when the matches are the output.
    pub into_estimator: Option<Level2>,
    /// Sigma a magnetic fix is offered with when the rule has none of its own (plain and adaptive KF), m.
    pub sigma_m: f64,
}

/// The plan of one strategy. See the module documentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    /// The strategy it was made from.
    pub strategy: Strategy,
    /// The estimator.
    pub estimator: EstimatorKind,
    /// The estimator runs, so it needs a start: every strategy that outputs it, and those that use it
    /// inside (the profile links of `wifi-profile`, the DR/WiFi circle of `mm@dr+wifi`).
    pub runs_estimator: bool,
    /// What the output is.
    pub output: OutputOf,
    /// The WiFi method of the strategy's fixes (its own for B, `fusion.wifi_method` otherwise).
    pub wifi_method: WifiMethod,
    /// What WiFi fixes are for.
    pub wifi: WifiUse,
    /// The level-2 rule WiFi fixes meet in the estimator (5.4).
    pub wifi_level2: Level2,
    /// Sigma of a WiFi fix offered to the estimator, metres.
    pub wifi_sigma_m: f64,
    /// Magnetic matching, when the strategy has it.
    pub mm: Option<MmPlan>,
    /// The estimator takes fixes of some source (not `dr`): its "no fix lately" state means something.
    pub estimator_takes_fixes: bool,
    /// Steps are needed (every strategy but single-scan WiFi: `wifi-profile` links its scans by them).
    pub needs_steps: bool,
}

impl Plan {
    /// The plan of `strategy` under `cfg`. Errors: `fusion.wifi_method` is not a WiFi method.
    pub fn new(strategy: Strategy, cfg: &Config) -> Result<Plan> {
        let fc = &cfg.fusion;
        let wifi_method = match strategy {
            Strategy::Wifi(m) => m,
            _ => fc.wifi_method()?,
        };
        let output = match strategy {
            Strategy::Wifi(_) => OutputOf::WifiFixes,
            Strategy::Mm | Strategy::MmAtWifi | Strategy::MmAtDrWifi => OutputOf::MmFixes,
            _ => OutputOf::Estimator,
        };
        let wifi = match strategy {
            Strategy::DrWifi | Strategy::MmAtDrWifi | Strategy::Structure1 | Strategy::Structure2 | Strategy::Pf => {
                WifiUse::IntoEstimator
            }
            Strategy::Wifi(_) => WifiUse::Output,
            Strategy::MmAtWifi => WifiUse::SearchCircle,
            _ => WifiUse::None,
        };
        let area = match strategy {
            Strategy::Mm | Strategy::DrMm1 | Strategy::DrMm2 | Strategy::DrMm3 => Some(MmArea::Whole),
            Strategy::MmAtWifi | Strategy::Structure1 => Some(MmArea::WifiCircle),
            Strategy::MmAtDrWifi | Strategy::Structure2 | Strategy::Pf => Some(MmArea::FilterCircle),
            _ => None,
        };
        // How magnetic fixes meet the estimator: `None` when the matches are the output (D, E, F).
        let mm_level2 = match strategy {
            // DR/MM1 of 4.4: level 1 only, the plain KF.
            Strategy::DrMm1 => Some(Level2::PLAIN),
            // DR/MM2: the level-2 threshold rule of 4.3.3.
            Strategy::DrMm2 => Some(cfg.magnetic.level2_rule()),
            // DR/MM3: the adaptive KF of 4-12..4-18.
            Strategy::DrMm3 => Some(Level2::ADAPTIVE),
            // Structures 1 and 2: the fusion level 2 of 5.4 (the particle filter weighs the candidates
            // instead and ignores the rule).
            Strategy::Structure1 | Strategy::Structure2 | Strategy::Pf => Some(Level2::Fusion {
                sigma_m: fc.mm_sigma_m,
                threshold1_m: fc.mm_threshold1_m,
                gate_m: fc.mm_gate_m,
                widen_sigma: fc.gate_widen_sigma,
            }),
            _ => None,
        };
        let mm = area.map(|area| MmPlan {
            area,
            into_estimator: mm_level2,
            // The chapter-4 sigma of a magnetic fix (4.4).
            sigma_m: cfg.magnetic.level2_sigma_m,
        });
        let runs_estimator = output == OutputOf::Estimator
            || strategy == Strategy::Wifi(WifiMethod::Profile)
            || wifi == WifiUse::IntoEstimator;
        let mm_into_estimator = mm.is_some_and(|m| m.into_estimator.is_some());
        Ok(Plan {
            strategy,
            estimator: if strategy == Strategy::Pf { EstimatorKind::Particle } else { EstimatorKind::Kalman },
            runs_estimator,
            output,
            wifi_method,
            // Structure 1 centres its search circle on the WiFi fixes and feeds them to the filter: the
            // filter use is the one that matters for the plan; the circle reads the newest fix either way.
            wifi,
            wifi_level2: Level2::Fusion {
                sigma_m: fc.wifi_sigma_m,
                threshold1_m: fc.wifi_threshold1_m,
                gate_m: fc.wifi_gate_m,
                widen_sigma: fc.gate_widen_sigma,
            },
            wifi_sigma_m: fc.wifi_sigma_m,
            mm,
            estimator_takes_fixes: wifi == WifiUse::IntoEstimator || mm_into_estimator,
            needs_steps: !matches!(strategy, Strategy::Wifi(m) if m != WifiMethod::Profile),
        })
    }

    /// WiFi is used beyond the start (B, C, E, F, G, H).
    pub fn uses_wifi(&self) -> bool {
        self.wifi != WifiUse::None
    }

    /// The output before the estimator starts: strategies that output the estimator output the accepted
    /// WiFi fixes alone until then; WiFi strategies output theirs anyway.
    pub fn outputs_wifi_before_start(&self) -> bool {
        matches!(self.output, OutputOf::Estimator | OutputOf::WifiFixes)
    }

    /// The scans need links to the earlier scans (the profile method of 5.2.3, and the locator's
    /// DR-aligned averaging of every method).
    pub fn wants_profile_links(&self, cfg: &Config) -> bool {
        self.wifi_method == WifiMethod::Profile || cfg.wifi.use_dr_alignment
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_strategy_has_the_plan_of_its_thesis_label() {
        let cfg = Config::default();
        for s in Strategy::ALL {
            let p = Plan::new(s, &cfg).unwrap();
            // What the old per-event predicates said, one by one.
            let outputs_filter =
                !matches!(s, Strategy::Wifi(_) | Strategy::Mm | Strategy::MmAtWifi | Strategy::MmAtDrWifi);
            assert_eq!(p.output == OutputOf::Estimator, outputs_filter, "{s:?}");
            let wifi_into = matches!(
                s,
                Strategy::DrWifi | Strategy::MmAtDrWifi | Strategy::Structure1 | Strategy::Structure2 | Strategy::Pf
            );
            assert_eq!(p.wifi == WifiUse::IntoEstimator, wifi_into, "{s:?}");
            assert_eq!(p.uses_wifi(), matches!(s, Strategy::Wifi(_) | Strategy::MmAtWifi) || wifi_into, "{s:?}");
            let mm = matches!(
                s,
                Strategy::Mm
                    | Strategy::MmAtWifi
                    | Strategy::MmAtDrWifi
                    | Strategy::Structure1
                    | Strategy::Structure2
                    | Strategy::DrMm1
                    | Strategy::DrMm2
                    | Strategy::DrMm3
                    | Strategy::Pf
            );
            assert_eq!(p.mm.is_some(), mm, "{s:?}");
            assert_eq!(p.estimator == EstimatorKind::Particle, s == Strategy::Pf, "{s:?}");
        }
        let h = Plan::new(Strategy::Structure2, &cfg).unwrap();
        assert!(h.runs_estimator && h.estimator_takes_fixes && h.needs_steps);
        assert!(matches!(h.mm.unwrap().into_estimator, Some(Level2::Fusion { .. })));
        let a = Plan::new(Strategy::Dr, &cfg).unwrap();
        assert!(a.runs_estimator && !a.estimator_takes_fixes && !a.uses_wifi() && a.mm.is_none());
        let b = Plan::new(Strategy::Wifi(WifiMethod::Knn), &cfg).unwrap();
        assert!(!b.runs_estimator && !b.needs_steps && b.output == OutputOf::WifiFixes);
        let profile = Plan::new(Strategy::Wifi(WifiMethod::Profile), &cfg).unwrap();
        assert!(profile.runs_estimator && profile.needs_steps && profile.output == OutputOf::WifiFixes);
        let f = Plan::new(Strategy::MmAtDrWifi, &cfg).unwrap();
        assert!(f.runs_estimator && f.output == OutputOf::MmFixes && f.mm.unwrap().into_estimator.is_none());
        assert_eq!(
            Plan::new(Strategy::DrMm2, &cfg).unwrap().mm.unwrap().into_estimator,
            Some(cfg.magnetic.level2_rule())
        );
    }
}
