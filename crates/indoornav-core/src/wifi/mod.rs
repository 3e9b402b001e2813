//! WiFi positioning (thesis 2.2, 5.2) and access-point localization (5.2.1).
//!
//! - [`radiomap`]: the radio map built from a site map's WiFi RPs (or any table of fingerprints), with an
//!   inverted index AP -> RPs and the AP path-loss models.
//! - [`knn`]: nearest RPs by the Euclidean (2-2) or differential (5-13) distance and the KNN position
//!   (2-3) with level-1 criteria 3 and 4 (5.4).
//! - [`profile`]: profile-based matching of the dead-reckoned history with MD-DTW (5.2.3, 5-16).
//! - [`trilat`]: trilateration from the AP models with its DOP (level-1 criterion 6).
//! - [`locator`]: the streaming, causal [`WifiLocator`] that runs one method scan by scan with the
//!   preprocessing of fig. 5-1 and the history check (criterion 5); every fix carries a reason
//!   (`crate::qc::Reason`).
//! - [`aploc`]: AP position and path-loss parameters by iterative least squares (5-1..5-6) with
//!   covariance, error ellipse and DOP; AP importance (5-7); predicted RSS.
//! - [`synthetic`]: seeded synthetic sites with known truth.
//!
//! See `docs/algorithms/wifi-fingerprinting.md` and `docs/algorithms/ap-localization.md`.

pub mod aploc;
pub mod calibration;
pub mod config;
pub mod errmodel;
pub mod knn;
pub mod locator;
pub mod offset;
pub mod profile;
pub mod radiomap;
pub mod synthetic;
pub mod trilat;

pub use aploc::{localize_ap, localize_radio_map_aps, localize_site_map_aps, ApFit, ApObservation, ErrorEllipse};
pub use config::{ApsConfig, WifiConfig};
pub use errmodel::{survey_residuals, MatchQuality, SurveyResidual, WifiErrorModel};
pub use locator::{locate_independent, FixPosition, ProfileLink, WifiFix, WifiLocator, WifiMethod};
pub use radiomap::{ApModel, RadioMap, RadioPoint, UNKNOWN_AP};

#[cfg(test)]
mod tests {
    use super::synthetic::{Rng, SyntheticParams, SyntheticSite};
    use super::*;
    use crate::config::Config;
    use crate::qc::Reason;
    use crate::sitemap::{ApFlag, ApRecord, SiteMap, WifiRp};

    fn site(seed: u64) -> SyntheticSite {
        SyntheticSite::generate(SyntheticParams { seed, ..SyntheticParams::default() })
    }

    fn map_of(s: &SyntheticSite, cfg: &WifiConfig) -> RadioMap {
        RadioMap::new(s.ap_names.clone(), &s.rps, cfg).unwrap()
    }

    fn errors(fixes: &[(f64, f64, Option<FixPosition>)]) -> Vec<f64> {
        fixes.iter().filter_map(|(x, y, p)| p.map(|p| (p.x_m - x).hypot(p.y_m - y))).collect()
    }

    fn mean(v: &[f64]) -> f64 {
        v.iter().sum::<f64>() / v.len() as f64
    }

    /// Test points at random places, each located independently.
    fn run_points(s: &mut SyntheticSite, map: &RadioMap, cfg: &WifiConfig, method: WifiMethod, n: usize) -> Vec<f64> {
        let mut c = cfg.clone();
        c.use_history_check = false;
        c.average_scans_count = 1;
        let mut loc = WifiLocator::new(&c, method).unwrap();
        let mut out = Vec::new();
        for _ in 0..n {
            let (x, y, f) = s.random_place();
            let scan = s.scan_at(x, y, f);
            loc.reset();
            let fix = loc.locate(map, 0.0, &scan, &[]);
            if let Some(p) = fix.position {
                assert!(p.x_m.is_finite() && p.y_m.is_finite());
            }
            out.push((x, y, if fix.accepted { fix.position } else { None }));
        }
        errors(&out)
    }

    #[test]
    fn knn_locates_synthetic_points_to_a_few_metres() {
        let cfg = Config::default().wifi;
        let mut s = site(11);
        let map = map_of(&s, &cfg);
        let e = run_points(&mut s, &map, &cfg, WifiMethod::Knn, 200);
        assert!(e.len() >= 190, "only {} of 200 fixes", e.len());
        let m = mean(&e);
        // 25 APs over 60 x 40 m, 4 dB shadowing, RPs every 2 m: about 2-3 m mean error.
        assert!(m < 4.0 && m > 0.5, "mean error {m}");
        // Differencing doubles the noise per component: a little worse than plain without device offsets.
        let diff = run_points(&mut s, &map, &cfg, WifiMethod::Diff, 200);
        assert!(mean(&diff) < 6.5, "diff mean error {}", mean(&diff));
        let all_pairs = WifiConfig { diff_max_aps_count: 0, ..cfg.clone() };
        let map_all = map_of(&s, &all_pairs);
        let diff = run_points(&mut s, &map_all, &all_pairs, WifiMethod::Diff, 200);
        assert!(mean(&diff) < 5.5, "all-pairs diff mean error {}", mean(&diff));
    }

    #[test]
    fn differential_beats_plain_under_a_device_offset() {
        let cfg = Config::default().wifi;
        let mut s = site(12);
        let map = map_of(&s, &cfg);
        let mut c = cfg.clone();
        c.use_history_check = false;
        c.average_scans_count = 1;
        c.max_best_rms_db = 0.0;
        c.use_device_offset = false;
        let mut plain = WifiLocator::new(&c, WifiMethod::Knn).unwrap();
        let mut diff = WifiLocator::new(&c, WifiMethod::Diff).unwrap();
        let (mut ep, mut ed) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            let (x, y, f) = s.random_place();
            // A phone that reads 12 dB strong.
            let scan = s.scan_with_offset(x, y, f, 12.0);
            plain.reset();
            diff.reset();
            ep.push((x, y, plain.locate(&map, 0.0, &scan, &[]).position));
            ed.push((x, y, diff.locate(&map, 0.0, &scan, &[]).position));
        }
        let (mp, md) = (mean(&errors(&ep)), mean(&errors(&ed)));
        assert!(md < mp, "diff {md} should beat plain {mp} with a 12 dB device offset");
    }

    #[test]
    fn the_device_offset_is_estimated_over_a_walk_and_removed() {
        let cfg = Config::default().wifi;
        let mut s = site(14);
        let map = map_of(&s, &cfg);
        let mut c = cfg.clone();
        c.use_history_check = false;
        c.average_scans_count = 1;
        c.max_best_rms_db = 0.0;
        let off = WifiConfig { use_device_offset: false, ..c.clone() };
        let mut with = WifiLocator::new(&c, WifiMethod::Knn).unwrap();
        let mut without = WifiLocator::new(&off, WifiMethod::Knn).unwrap();
        let (mut ew, mut eo, mut est) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..80 {
            let (x, y, f) = s.random_place();
            // One walk of a phone that reads 8 dB low (as the SM-G930F against the SM-A520F).
            let scan = s.scan_with_offset(x, y, f, -8.0);
            let t = i as f64 * 2.0;
            let fw = with.locate(&map, t, &scan, &[]);
            let fo = without.locate(&map, t, &scan, &[]);
            assert_eq!(fo.device_offset_db, 0.0);
            if i >= 20 {
                est.push(fw.device_offset_db);
                ew.push((x, y, fw.position));
                eo.push((x, y, fo.position));
            }
        }
        // Once the walk has a few scans, the applied offset sits near the true one; a little short of it
        // (about 1.5 dB here), as the APs a low phone still hears are those that happen to read strong.
        let m = mean(&est);
        assert!((-9.5..=-5.5).contains(&m), "mean applied offset {m} dB, truth -8 dB");
        assert!(est.iter().all(|o| o.is_finite() && o.abs() <= c.max_device_offset_db));
        let (mw, mo) = (mean(&errors(&ew)), mean(&errors(&eo)));
        assert!(mw < mo, "with the offset removed {mw} m should beat {mo} m");
        // Against a phone without offset located the same way: about as good.
        let e0 = run_points(&mut s, &map, &c, WifiMethod::Knn, 200);
        assert!(mw < mean(&e0) * 1.3 + 0.5, "offset-corrected {mw} m vs unbiased {} m", mean(&e0));
    }

    #[test]
    fn ap_localization_recovers_the_aps_within_their_ellipses() {
        let s = site(13);
        let cfg = Config::default().aps;
        let (mut inside_std, mut inside_95, mut total) = (0, 0, 0);
        let mut pos_err = Vec::new();
        for (a, ap) in s.aps.iter().enumerate() {
            let obs: Vec<ApObservation> = s
                .rps
                .iter()
                .filter_map(|rp| {
                    rp.rss.iter().find(|e| e.0 == a as u32).map(|e| ApObservation {
                        x_m: rp.x_m,
                        y_m: rp.y_m,
                        rss_dbm: e.1,
                    })
                })
                .collect();
            let fit = localize_ap(&obs, &cfg);
            assert_eq!(fit.flag, ApFlag::Ok, "AP {a}: {fit:?}");
            let e = fit.estimate.unwrap();
            let cov = [[e.cov[0][0], e.cov[0][1]], [e.cov[1][0], e.cov[1][1]]];
            let md = aploc::mahalanobis_2d(cov, ap.model.x_m - e.x_m, ap.model.y_m - e.y_m);
            total += 1;
            inside_std += (md <= 1.0) as usize;
            inside_95 += (md <= ErrorEllipse::scale_for_probability(0.95)) as usize;
            pos_err.push((e.x_m - ap.model.x_m).hypot(e.y_m - ap.model.y_m));
            assert!(
                (e.path_loss_exponent - ap.model.n).abs() < 0.35,
                "AP {a}: n {} vs {}",
                e.path_loss_exponent,
                ap.model.n
            );
        }
        // The ellipses are honest: about 39 % inside the standard one, about 95 % inside the 95 % one.
        let (fs, f95) = (inside_std as f64 / total as f64, inside_95 as f64 / total as f64);
        assert!((0.2..=0.7).contains(&fs), "{inside_std}/{total} inside the standard ellipse");
        assert!(f95 >= 0.85, "{inside_95}/{total} inside the 95 % ellipse");
        assert!(mean(&pos_err) < 2.0, "mean AP position error {}", mean(&pos_err));
    }

    #[test]
    fn trilateration_locates_with_the_estimated_models() {
        let cfg = Config::default().wifi;
        let mut s = site(14);
        let mut map = map_of(&s, &cfg);
        let fits = localize_radio_map_aps(&mut map, &Config::default().aps);
        assert_eq!(fits.len(), s.aps.len());
        assert_eq!(map.model_count(), fits.iter().filter(|f| f.flag == ApFlag::Ok).count());
        assert!(map.model_count() >= s.aps.len() - 2);
        let e = run_points(&mut s, &map, &cfg, WifiMethod::Trilat, 150);
        assert!(e.len() >= 120, "only {} of 150 trilateration fixes", e.len());
        let m = mean(&e);
        assert!(m < 6.0, "trilateration mean error {m}");
    }

    /// A walk along a corridor-like path through the site, with exact dead-reckoned displacements.
    fn walk(s: &mut SyntheticSite) -> Vec<(f64, f64, f64)> {
        let mut pts = Vec::new();
        let mut t = 0.0;
        // Out and back along y = 10 and y = 30, scans every 2 m of walking (2 s at 1 m/s).
        for leg in 0..4 {
            let y = if leg % 2 == 0 { 10.0 } else { 30.0 };
            for i in 0..28 {
                let x = if leg % 2 == 0 { 2.0 + 2.0 * i as f64 } else { 56.0 - 2.0 * i as f64 };
                pts.push((t, x, y));
                t += 2.0;
            }
        }
        let _ = s;
        pts
    }

    #[test]
    fn profile_matching_is_no_worse_than_single_scan_on_a_walk_and_falls_back_without_history() {
        let cfg = Config::default().wifi;
        let mut s = SyntheticSite::generate(SyntheticParams {
            seed: 15,
            shadowing_db: 6.0,
            aps_per_floor: 12,
            ..SyntheticParams::default()
        });
        let map = map_of(&s, &cfg);
        let path = walk(&mut s);
        let mut single = WifiLocator::new(&cfg, WifiMethod::Knn).unwrap();
        let mut prof = WifiLocator::new(&cfg, WifiMethod::Profile).unwrap();
        let (mut es, mut ep) = (Vec::new(), Vec::new());
        let mut used_profiles = 0;
        for (i, &(t, x, y)) in path.iter().enumerate() {
            let scan = s.scan_at(x, y, 0);
            // Links to the earlier scans of the last ~7 m (10 steps of 0.7 m).
            let links: Vec<ProfileLink> = path[..i]
                .iter()
                .rev()
                .take_while(|p| t - p.0 <= 7.0)
                .map(|p| ProfileLink { t_s: p.0, dx_m: x - p.1, dy_m: y - p.2 })
                .collect();
            let fs = single.locate(&map, t, &scan, &[]);
            let fp = prof.locate(&map, t, &scan, &links);
            if i == 0 {
                assert_eq!(fp.profile_scans, 0);
            }
            used_profiles += (fp.profile_scans > 0) as usize;
            if let Some(p) = fs.position {
                es.push((p.x_m - x).hypot(p.y_m - y));
            }
            if let Some(p) = fp.position {
                ep.push((p.x_m - x).hypot(p.y_m - y));
            }
        }
        assert!(used_profiles > path.len() / 2);
        let big = |v: &[f64]| v.iter().filter(|e| **e > 6.0).count();
        assert!(mean(&ep) <= mean(&es) * 1.05, "profile {} vs single {}", mean(&ep), mean(&es));
        assert!(big(&ep) <= big(&es), "large errors: profile {} vs single {}", big(&ep), big(&es));
    }

    #[test]
    fn bad_input_gives_a_reason_and_never_a_nan_position() {
        let cfg = Config::default().wifi;
        let mut s = site(16);
        let map = map_of(&s, &cfg);
        let good = s.scan_at(20.0, 20.0, 0);
        for method in WifiMethod::ALL {
            let mut loc = WifiLocator::new(&cfg, method).unwrap();
            let check = |fix: WifiFix, why: Reason| {
                assert_eq!(fix.reason, why, "{method:?}");
                assert!(!fix.accepted && fix.position.is_none());
            };
            check(loc.locate(&map, 0.0, &[(UNKNOWN_AP, -50.0), (9999, -60.0)], &[]), Reason::NoKnownAp);
            check(loc.locate(&map, 0.0, &[], &[]), Reason::NoKnownAp);
            let mut dup = good.clone();
            dup.push(dup[0]);
            check(loc.locate(&map, 0.0, &dup, &[]), Reason::DuplicateAp);
            for bad in [5.0, -130.0, f64::NAN, f64::INFINITY] {
                let mut b = good.clone();
                b[1].1 = bad;
                check(loc.locate(&map, 0.0, &b, &[]), Reason::RssOutOfRange);
            }
            check(loc.locate(&map, f64::NAN, &good, &[]), Reason::InvalidTime);
            check(loc.locate(&map, 0.0, &good[..2], &[]), Reason::TooFewAps);
            let weak: Vec<(u32, f64)> = good.iter().map(|e| (e.0, cfg.min_rss_dbm - 5.0)).collect();
            check(loc.locate(&map, 0.0, &weak, &[]), Reason::WeakRss);
            // A map with one RP, and an empty one.
            let one = RadioMap::new(s.ap_names.clone(), &s.rps[..1], &cfg).unwrap();
            check(loc.locate(&one, 0.0, &good, &[]), Reason::RadioMapTooSmall);
            let none = RadioMap::new(s.ap_names.clone(), &[], &cfg).unwrap();
            check(loc.locate(&none, 0.0, &good, &[]), Reason::RadioMapTooSmall);
            // Time running backwards after a good scan.
            let f = loc.locate(&map, 10.0, &good, &[ProfileLink { t_s: 0.0, dx_m: f64::NAN, dy_m: 1.0 }]);
            assert!(f.position.is_none_or_finite());
            check(loc.locate(&map, 5.0, &good, &[]), Reason::InvalidTime);
        }
        // Trilateration without AP models.
        let mut loc = WifiLocator::new(&cfg, WifiMethod::Trilat).unwrap();
        assert_eq!(loc.locate(&map, 0.0, &good, &[]).reason, Reason::TooFewModelledAps);
    }

    trait FiniteOpt {
        fn is_none_or_finite(&self) -> bool;
    }
    impl FiniteOpt for Option<FixPosition> {
        fn is_none_or_finite(&self) -> bool {
            self.is_none_or(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.sigma_m.is_finite())
        }
    }

    #[test]
    fn history_rejects_a_lone_jump_and_follows_a_real_move() {
        // No averaging across scans here: it would blend the jump with the scan before.
        let mut cfg = Config::default().wifi;
        cfg.average_scans_count = 1;
        let mut s = site(17);
        let map = map_of(&s, &cfg);
        let mut loc = WifiLocator::new(&cfg, WifiMethod::Knn).unwrap();
        let mut t = 0.0;
        let mut step = |loc: &mut WifiLocator, x: f64, y: f64| {
            t += 2.0;
            let scan = s.scan_at(x, y, 0);
            loc.locate(&map, t, &scan, &[])
        };
        for _ in 0..4 {
            assert!(step(&mut loc, 10.0, 10.0).accepted);
        }
        // A scan 45 m away, once: refused.
        let f = step(&mut loc, 50.0, 30.0);
        assert_eq!(f.reason, Reason::HistoryInconsistent);
        assert!(f.history_distance_m > cfg.max_history_distance_m && f.position.is_some());
        // Back home: fine; then a real move that persists: refused once, then followed (the history is the
        // median of the last three fixes).
        assert!(step(&mut loc, 10.0, 10.0).accepted);
        let outcomes: Vec<bool> = (0..4).map(|_| step(&mut loc, 50.0, 30.0).accepted).collect();
        assert_eq!(outcomes, vec![false, true, true, true]);
    }

    #[test]
    fn floors_are_classified_from_fingerprints() {
        let cfg = Config::default().wifi;
        let mut s = SyntheticSite::generate(SyntheticParams { seed: 18, floors: 3, ..SyntheticParams::default() });
        let map = map_of(&s, &cfg);
        let mut c = cfg.clone();
        c.use_history_check = false;
        let mut loc = WifiLocator::new(&c, WifiMethod::Knn).unwrap();
        let (mut hit, mut n) = (0, 0);
        for _ in 0..150 {
            let (x, y, f) = s.random_place();
            let scan = s.scan_at(x, y, f);
            loc.reset();
            if let Some(p) = loc.locate(&map, 0.0, &scan, &[]).position {
                n += 1;
                hit += (p.floor == f) as usize;
            }
        }
        assert!(n > 140 && hit as f64 / n as f64 > 0.95, "{hit}/{n}");
    }

    #[test]
    fn site_map_aps_are_localised_flagged_and_feed_the_radio_map() {
        let s = site(19);
        let mut sm = SiteMap {
            aps: s.ap_names.iter().map(|b| ApRecord { bssid: b.clone(), ..ApRecord::default() }).collect(),
            ..SiteMap::default()
        };
        // One extra AP nobody heard.
        sm.aps.push(ApRecord { bssid: "ghost".into(), ..ApRecord::default() });
        sm.wifi_rps = s
            .rps
            .iter()
            .map(|rp| {
                let mut rss = rp.rss.clone();
                rss.sort_by_key(|e| e.0);
                WifiRp { walk: 0, t_s: 0.0, x_m: rp.x_m, y_m: rp.y_m, floor: 0, rss }
            })
            .collect();
        let c = Config::default();
        aploc::localize_site_map_aps(&mut sm, &c.aps, c.wifi.missing_rss_dbm);
        let ghost = sm.aps.last().unwrap();
        assert_eq!(ghost.flag, Some(ApFlag::TooFewObservations));
        assert!(ghost.estimate.is_none() && ghost.importance_db == 0.0 && ghost.rss_mean_dbm.is_finite());
        let ok = sm.aps.iter().filter(|a| a.flag == Some(ApFlag::Ok)).count();
        assert!(ok >= s.aps.len() - 1, "{ok} of {} localised", s.aps.len());
        assert!(sm.aps.iter().take(s.aps.len()).all(|a| a.importance_db > 0.0 && a.observations > 0));
        let map = RadioMap::from_site_map(&sm, &c.wifi).unwrap();
        assert_eq!(map.model_count(), ok);
        assert_eq!(map.rp_count(), s.rps.len());
    }

    #[test]
    fn fix_records_carry_the_source_and_reason() {
        let cfg = Config::default().wifi;
        let mut s = site(20);
        let map = map_of(&s, &cfg);
        let mut loc = WifiLocator::new(&cfg, WifiMethod::Diff).unwrap();
        let scan = s.scan_at(30.0, 20.0, 0);
        let fix = loc.locate(&map, 1.0, &scan, &[]);
        let r = fix.to_fix_record().unwrap();
        assert_eq!(r.source.name(), "wifi-diff");
        assert_eq!(r.reason, Reason::Accepted);
        assert!(r.used && r.sigma_m >= cfg.min_sigma_m);
        let none = loc.locate(&map, 2.0, &[], &[]);
        assert!(none.to_fix_record().is_none());
        for m in WifiMethod::ALL {
            assert_eq!(WifiMethod::from_name(m.name()), Some(m));
        }
        let mut rng = Rng::new(3);
        assert!((0..100).map(|_| rng.uniform()).all(|u| (0.0..1.0).contains(&u)));
    }
}
