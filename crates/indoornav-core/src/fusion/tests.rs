//! Tests of the fusion engine on the seeded synthetic building (known truth everywhere).

use std::sync::Arc;

use super::synthetic::{corridor_loop, SyntheticBuilding, SyntheticWalk, WalkSpec};
use super::*;
use crate::pdr::{detect_steps, StepLaw, StepModel};
use crate::qc::Reason;
use crate::trajectory::Trajectory;
use crate::Config;

pub(crate) struct Case {
    pub building: SyntheticBuilding,
    pub map: Arc<PreparedMap>,
    pub cfg: Config,
}

pub(crate) fn case(seed: u64) -> Case {
    let building = SyntheticBuilding::generate(seed);
    let mut cfg = Config::default();
    cfg.attitude.use_mag = false;
    let map = Arc::new(PreparedMap::new(&building.map, &cfg).unwrap());
    Case { building, map, cfg }
}

/// A Weinberg model calibrated to the synthetic gait, off by `scale_error` (a realistic step-length error).
pub(crate) fn model_for(w: &SyntheticWalk, cfg: &Config, true_len: f64, scale_error: f64) -> StepModel {
    let (events, _) = detect_steps(&w.recording.accel_mps2, &cfg.pdr);
    let mean_qr = events.iter().map(|e| e.swing_mps2.powf(0.25)).sum::<f64>() / events.len().max(1) as f64;
    StepModel {
        device: "synthetic phone".into(),
        law: StepLaw::Weinberg { k: true_len * (1.0 + scale_error) / mean_qr },
        fit: None,
    }
}

/// Errors of a trajectory at every truth point after the first (interpolated in time, held after the last
/// epoch), as the evaluation harness scores.
pub(crate) fn errors(traj: &Trajectory, w: &SyntheticWalk) -> Vec<f64> {
    let e = &traj.epochs;
    let mut out = Vec::new();
    for p in w.recording.truth.iter().skip(1) {
        if e.is_empty() || p.t_s < e[0].t_s {
            continue;
        }
        let k = e.partition_point(|q| q.t_s <= p.t_s);
        let (x, y) = if k >= e.len() {
            (e[e.len() - 1].x_m, e[e.len() - 1].y_m)
        } else {
            let (a, b) = (e[k - 1], e[k]);
            let u = if b.t_s > a.t_s { (p.t_s - a.t_s) / (b.t_s - a.t_s) } else { 1.0 };
            (a.x_m + u * (b.x_m - a.x_m), a.y_m + u * (b.y_m - a.y_m))
        };
        out.push((x - p.x_m).hypot(y - p.y_m));
    }
    out
}

pub(crate) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn run_ok(c: &Case, w: &SyntheticWalk, s: Strategy, init: Init, model: &StepModel) -> (Trajectory, Diagnostics) {
    let out = run_with_output(&c.map, &w.recording, s, &c.cfg, &init, Some(model))
        .unwrap_or_else(|e| panic!("{}: {e}", s.name()));
    (out.trajectory, out.diagnostics)
}

fn max(v: &[f64]) -> f64 {
    v.iter().cloned().fold(0.0, f64::max)
}

/// Errors of the epochs after `t0` at the truth points.
fn errors_after(traj: &Trajectory, w: &SyntheticWalk, t0: f64) -> Vec<f64> {
    let e = errors(traj, w);
    w.recording.truth.iter().skip(1).zip(e).filter(|(p, _)| p.t_s >= t0).map(|(_, e)| e).collect()
}

fn standard() -> (Case, SyntheticWalk, StepModel) {
    let c = case(3);
    let spec = WalkSpec::default();
    let w = c.building.walk(&corridor_loop(), &spec);
    // An 8 % step-length error and a gyro bias: the dead reckoning drifts, the fixes must hold it.
    let model = model_for(&w, &c.cfg, spec.step_length_m, 0.08);
    (c, w, model)
}

#[test]
fn every_strategy_runs_and_structure_2_is_best_from_the_known_start() {
    let (c, w, model) = standard();
    let mut means = std::collections::HashMap::new();
    for s in Strategy::ALL {
        let (t, d) = run_ok(&c, &w, s, Init::Truth, &model);
        assert_eq!(t.strategy, s.name());
        assert!(!t.epochs.is_empty(), "{}: no epochs", s.name());
        for e in &t.epochs {
            assert!(e.x_m.is_finite() && e.y_m.is_finite(), "{}: {e:?}", s.name());
            let cv = e.cov_xy_m2;
            assert!(cv[0][0] > 0.0 && cv[1][1] > 0.0 && (cv[0][1] - cv[1][0]).abs() < 1e-9, "{}: {cv:?}", s.name());
            assert!(cv[0][0] * cv[1][1] - cv[0][1] * cv[1][0] > 0.0, "{}: {cv:?}", s.name());
        }
        assert!(t.epochs.windows(2).all(|p| p[0].t_s <= p[1].t_s), "{}: epochs out of order", s.name());
        // Every fix offered is recorded with its outcome.
        assert_eq!(t.fixes.len() as u64, d.wifi.attempts + d.mm.attempts, "{}", s.name());
        // (Trilateration needs AP positions the synthetic survey does not locate well enough.)
        let plan = Plan::new(s, &c.cfg).unwrap();
        if plan.uses_wifi() && s != Strategy::Wifi(crate::wifi::WifiMethod::Trilat) {
            assert!(d.wifi.used > 0, "{}: no WiFi fix used", s.name());
        }
        if plan.mm.is_some() {
            assert!(d.mm.used > 0, "{}: no magnetic fix used", s.name());
        }
        if plan.output == OutputOf::Estimator {
            // One epoch per step at least (and the start).
            assert!(t.epochs.len() as u64 > d.steps, "{}: {} epochs, {} steps", s.name(), t.epochs.len(), d.steps);
        }
        means.insert(s.name(), mean(&errors(&t, &w)));
    }
    let h = means["dr+wifi+mm@dr+wifi"];
    assert!(h < 1.5, "structure 2 mean error {h:.2} m");
    for other in ["dr", "wifi", "wifi-diff", "wifi-profile", "dr+wifi"] {
        assert!(h < means[other], "structure 2 ({h:.2} m) not better than {other} ({:.2} m)", means[other]);
    }
    // The synthetic field is distinctive everywhere, so whole-map matching alone is about as good here.
    let best_mm = ["dr+mm1", "dr+mm2", "dr+mm3"].iter().map(|n| means[n]).fold(f64::INFINITY, f64::min);
    assert!(h < 1.25 * best_mm + 0.05, "structure 2 ({h:.2} m) far behind DR/MM ({best_mm:.2} m)");
}

#[test]
fn structure_2_starts_from_wifi_alone_and_then_tracks() {
    let (c, w, model) = standard();
    let (t, d) = run_ok(&c, &w, Strategy::Structure2, Init::Nothing, &model);
    assert_eq!(d.start, StartKind::Wifi);
    let fit = d.heading_fit.expect("a heading fit");
    let start = d.started_at_s.unwrap();
    // The loop is 280 m; the start comes within its first third.
    assert!(start < 80.0, "started at {start}");
    let e = errors_after(&t, &w, start);
    assert!(mean(&e) < 2.0 && max(&e) < 6.0, "after the start: mean {:.2} max {:.2} ({fit:?})", mean(&e), max(&e));
    // Before the start the output is the WiFi fixes alone.
    assert!(t.epochs.iter().filter(|e| e.t_s < start).all(|e| e.heading_rad.is_nan()));
}

#[test]
fn unknown_strategy_names_the_known_ones() {
    let e = Strategy::from_name("dr+magic").unwrap_err().to_string();
    assert!(e.contains("dr+magic") && e.contains("dr+wifi+mm@dr+wifi") && e.contains("dr+mm3"), "{e}");
    for s in Strategy::ALL {
        assert_eq!(Strategy::from_name(s.name()).unwrap(), s);
    }
}

/// The recording's events in time order, as the replay pushes them.
/// (time, kind 0..3 = gyro, accel, mag, WiFi, vector, scan).
type Ev = (f64, u8, Vec<f64>, Vec<(u32, f64)>);

fn events(rec: &crate::Recording, map: &PreparedMap) -> Vec<Ev> {
    let ap_of = map.index_names(&rec.bssids);
    let mut v: Vec<Ev> = Vec::new();
    for (t, x) in rec.gyro_rps.t_s.iter().zip(&rec.gyro_rps.xyz) {
        v.push((*t, 0, x.to_vec(), vec![]));
    }
    for (t, x) in rec.accel_mps2.t_s.iter().zip(&rec.accel_mps2.xyz) {
        v.push((*t, 1, x.to_vec(), vec![]));
    }
    for (t, x) in rec.mag_ut.t_s.iter().zip(&rec.mag_ut.xyz) {
        v.push((*t, 2, x.to_vec(), vec![]));
    }
    for s in &rec.wifi {
        let scan = s.obs.iter().map(|o| (ap_of[o.ap as usize], o.rss_dbm)).collect();
        v.push((s.t_s, 3, vec![], scan));
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    v
}

fn push(e: &mut Engine, ev: &Ev) {
    let x = |v: &[f64]| [v[0], v[1], v[2]];
    match ev.1 {
        0 => e.push_gyro(ev.0, x(&ev.2)),
        1 => e.push_accel(ev.0, x(&ev.2)),
        2 => e.push_mag(ev.0, x(&ev.2)),
        _ => e.push_wifi(ev.0, &ev.3),
    }
}

#[test]
fn streaming_equals_batch_and_out_of_order_events_are_put_back() {
    let (c, w, model) = standard();
    let s = Strategy::Structure2;
    let (batch, _) = run_ok(&c, &w, s, Init::Truth, &model);
    let pose = truth_start_pose(&w.recording, &c.cfg, Some(&model)).unwrap().pose;
    let evs = events(&w.recording, &c.map);
    for shuffle in [false, true] {
        let mut eng = Engine::new(c.map.clone(), s, &c.cfg, Some(pose), Some(model.clone())).unwrap();
        let mut order: Vec<usize> = (0..evs.len()).collect();
        if shuffle {
            // Delay every 7th event by 0.3 s worth of events (well inside the 1 s window).
            let mut rng = crate::wifi::synthetic::Rng::new(5);
            for i in (0..order.len().saturating_sub(40)).step_by(7) {
                let j = i + 1 + (rng.uniform() * 30.0) as usize;
                order[i..=j].rotate_left(1);
            }
        }
        let mut epochs = Vec::new();
        let mut fixes = Vec::new();
        let mut next_read = 0.0;
        for &i in &order {
            push(&mut eng, &evs[i]);
            if evs[i].0 >= next_read {
                // Read the estimate at 2 Hz and drain the output as an app would.
                next_read = evs[i].0 + 0.5;
                if let Some(est) = eng.estimate() {
                    assert!(est.epoch.x_m.is_finite() && est.now_s >= est.epoch.t_s);
                }
                let o = eng.drain();
                epochs.extend(o.epochs);
                fixes.extend(o.fixes);
            }
        }
        let d = eng.diagnostics().clone();
        if shuffle {
            assert!(d.reordered_events > 100, "{d:?}");
        } else {
            assert_eq!(d.reordered_events, 0);
        }
        assert_eq!(d.late_events, 0);
        let (rest, _, _) = eng.finish();
        epochs.extend(rest.epochs);
        fixes.extend(rest.fixes);
        assert_eq!(epochs.len(), batch.epochs.len());
        for (a, b) in epochs.iter().zip(&batch.epochs) {
            // Bit-identical.
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
        assert_eq!(format!("{fixes:?}"), format!("{:?}", batch.fixes));
    }
}

#[test]
fn events_later_than_the_window_are_dropped_and_counted() {
    let (c, w, model) = standard();
    let pose = truth_start_pose(&w.recording, &c.cfg, Some(&model)).unwrap().pose;
    let evs = events(&w.recording, &c.map);
    let mut eng = Engine::new(c.map.clone(), Strategy::Dr, &c.cfg, Some(pose), Some(model)).unwrap();
    let n = evs.len() / 2;
    for ev in &evs[..n] {
        push(&mut eng, ev);
    }
    // A gyro sample 3 s old, and one without a finite time.
    eng.push_gyro(evs[n].0 - 3.0, [0.0, 0.0, 0.0]);
    eng.push_gyro(f64::NAN, [0.0, 0.0, 0.0]);
    for ev in &evs[n..] {
        push(&mut eng, ev);
    }
    let d = eng.diagnostics();
    assert_eq!(d.late_events, 1);
    assert_eq!(d.invalid_time_events, 1);
    let (t, _, _) = eng.finish();
    assert!(t.notes.iter().any(|n| n.contains("too late")), "{:?}", t.notes);
}

#[test]
fn a_burst_of_wrong_wifi_fixes_is_rejected_by_the_level_2_gate() {
    let (c, mut w, model) = standard();
    // From 60 s to 100 s the scans are those of a place 30 m away (a burst of consistent but wrong fixes).
    let mut site = c.building.wifi.clone();
    let (t0, t1) = (60.0, 100.0);
    let truth = w.clone();
    for s in w.recording.wifi.iter_mut().filter(|s| s.t_s >= t0 && s.t_s <= t1) {
        let p = truth.position_at(s.t_s);
        let (x, y) = if p[0] < 30.0 { (p[0] + 30.0, p[1]) } else { (p[0] - 30.0, p[1]) };
        for (o, (_, r)) in s.obs.iter_mut().zip(site.scan_at(x, y, 0)) {
            o.rss_dbm = r;
        }
    }
    for s in [Strategy::DrWifi, Strategy::Structure2] {
        let (t, _) = run_ok(&c, &w, s, Init::Truth, &model);
        let bad: Vec<_> = t
            .fixes
            .iter()
            .filter(|f| f.source != crate::trajectory::FixSource::Mm && f.t_s >= t0 && f.t_s <= t1)
            .collect();
        assert!(bad.len() >= 15);
        let far = |f: &&&crate::trajectory::FixRecord| {
            let p = w.position_at(f.t_s);
            (f.x_m - p[0]).hypot(f.y_m - p[1]) > 20.0
        };
        let far_fixes: Vec<_> = bad.iter().filter(far).collect();
        assert!(far_fixes.len() >= 10, "{}: the burst did not give wrong fixes", s.name());
        // Level 1 (the locator's consistency check) catches the first ones, the level-2 gate the rest.
        assert!(far_fixes.iter().all(|f| !f.used), "{}: {far_fixes:?}", s.name());
        let gated = far_fixes.iter().filter(|f| f.reason == Reason::InnovationAboveGate).count();
        assert!(gated * 2 >= far_fixes.len(), "{}: {far_fixes:?}", s.name());
        let e = errors_after(&t, &w, t0);
        let times: Vec<_> = w.recording.truth.iter().skip(1).filter(|p| p.t_s >= t0).map(|p| p.t_s).collect();
        let resets =
            t.fixes.iter().filter(|f| f.reason == Reason::GateRefitFromWifi).map(|f| f.t_s).collect::<Vec<_>>();
        assert!(
            max(&e) < 5.0,
            "{}: max error {:.2} after the burst: {:?} at {:?}, refits {:?}",
            s.name(),
            max(&e),
            e,
            times,
            resets
        );
    }
}

#[test]
fn a_wrong_magnetic_field_gives_matches_that_quality_control_rejects() {
    let c = case(3);
    let spec = WalkSpec::default();
    // From 70 s to 110 s the phone senses the field of a place 26 m east (a magnet, furniture...).
    let field = c.building.field.clone();
    let w0 = c.building.walk(&corridor_loop(), &spec);
    let w = c.building.walk_with(&corridor_loop(), &spec, |t, f| {
        if (70.0..110.0).contains(&t) {
            let p = w0.position_at(t);
            let v = field.vector_ned_ut((p[0] + 26.0) % 60.0, p[1]);
            [v[1], v[0], -v[2]]
        } else {
            f
        }
    });
    let model = model_for(&w, &c.cfg, spec.step_length_m, 0.08);
    for s in [Strategy::DrMm2, Strategy::Structure2] {
        let (t, _) = run_ok(&c, &w, s, Init::Truth, &model);
        let mm: Vec<_> =
            t.fixes.iter().filter(|f| f.source == crate::trajectory::FixSource::Mm && f.x_m.is_finite()).collect();
        let wrong: Vec<_> = mm
            .iter()
            .filter(|f| {
                let p = w.position_at(f.t_s);
                (f.x_m - p[0]).hypot(f.y_m - p[1]) > 15.0
            })
            .collect();
        if s == Strategy::DrMm2 {
            assert!(wrong.len() >= 5, "{}: the wrong field gave no wrong matches", s.name());
        }
        // The thesis rules may still use a far match with a sigma scaled to its innovation (4.3.3), never
        // with its nominal sigma.
        assert!(
            wrong.iter().all(|f| !f.used || f.sigma_m >= 0.9 * f.innovation_m),
            "{}: a wrong match was used: {wrong:?}",
            s.name()
        );
        let rejected = wrong.iter().filter(|f| !f.used).count();
        assert!(rejected * 2 >= wrong.len(), "{}: {rejected} of {} wrong matches rejected", s.name(), wrong.len());
        let e = errors(&t, &w);
        assert!(max(&e) < 5.0, "{}: max error {:.2}", s.name(), max(&e));
    }
}

#[test]
fn wifi_gone_for_a_minute_runs_on_dead_reckoning_and_recovers() {
    let (c, mut w, model) = standard();
    let (t0, t1) = (50.0, 110.0);
    w.recording.wifi.retain(|s| s.t_s < t0 || s.t_s > t1);
    let (t, d) = run_ok(&c, &w, Strategy::DrWifi, Init::Truth, &model);
    assert!(d.dr_only_spans >= 1 && d.recoveries >= 1, "{d:?}");
    assert!(d.dr_only_s > 30.0, "{d:?}");
    assert!(d.conditions_seen & condition::NO_WIFI_SCANS != 0, "{:?}", condition::names(d.conditions_seen));
    assert!(t.notes.iter().any(|n| n.contains("dead reckoning alone")), "{:?}", t.notes);
    let e = errors_after(&t, &w, t1 + 20.0);
    assert!(mean(&e) < 3.0, "after the gap: {:.2}", mean(&e));
}

#[test]
fn a_saturated_magnetometer_is_kept_out_and_said() {
    let c = case(3);
    let spec = WalkSpec::default();
    let w = c.building.walk_with(&corridor_loop(), &spec, |t, f| {
        if (60.0..90.0).contains(&t) {
            [3000.0, 3000.0, 3000.0]
        } else {
            f
        }
    });
    let model = model_for(&w, &c.cfg, spec.step_length_m, 0.08);
    let (t, d) = run_ok(&c, &w, Strategy::Structure2, Init::Truth, &model);
    assert!(d.mag_saturated > 1000, "{d:?}");
    assert!(d.conditions_seen & condition::MAG_SATURATED != 0 || t.notes.iter().any(|n| n.contains("saturated")));
    assert!(t.notes.iter().any(|n| n.contains("saturated")), "{:?}", t.notes);
    let e = errors(&t, &w);
    assert!(max(&e) < 5.0 && e.iter().all(|v| v.is_finite()), "max {:.2}", max(&e));
}

#[test]
fn a_walk_out_of_the_mapped_area_is_flagged_and_recovers() {
    let c = case(3);
    let spec = WalkSpec::default();
    // Out of the building's west side 25 m and back, then along a corridor.
    let route = vec![[4.0, 4.0], [30.0, 4.0], [30.0, 20.0], [-21.0, 20.0], [4.0, 20.0], [4.0, 36.0], [56.0, 36.0]];
    let w = c.building.walk(&route, &spec);
    let model = model_for(&w, &c.cfg, spec.step_length_m, 0.08);
    let (t, d) = run_ok(&c, &w, Strategy::Structure2, Init::Truth, &model);
    assert!(d.outside_map_steps > 5, "{d:?}");
    assert!(t.notes.iter().any(|n| n.contains("outside the mapped area")), "{:?}", t.notes);
    let e = errors(&t, &w);
    assert!(e.iter().all(|v| v.is_finite()));
    let tail = &e[e.len() - 3..];
    assert!(max(tail) < 4.0, "no recovery: {tail:?}");
}

#[test]
fn a_filter_started_with_a_wrong_heading_is_refitted_from_the_wifi_fixes() {
    let (c, w, model) = standard();
    let mut pose = truth_start_pose(&w.recording, &c.cfg, Some(&model)).unwrap().pose;
    // 50 deg off, and sure of it: the level-2 gate soon rejects every (good) WiFi fix.
    pose.heading_rad += 50f64.to_radians();
    pose.heading_sigma_rad = Some(2f64.to_radians());
    let tail = |cfg: &Config| {
        let out =
            run_with_output(&c.map, &w.recording, Strategy::DrWifi, cfg, &Init::Pose(pose), Some(&model)).unwrap();
        let (t, d) = (out.trajectory, out.diagnostics);
        (mean(&errors_after(&t, &w, 120.0)), d.resets, t)
    };
    let mut thesis = c.cfg.clone();
    thesis.fusion.reset_after_rejections_count = 0;
    let (e_thesis, resets_thesis, _) = tail(&thesis);
    let (e_refit, resets, t) = tail(&c.cfg);
    assert_eq!(resets_thesis, 0);
    assert!(resets >= 1, "no refit");
    assert!(t.fixes.iter().any(|f| f.reason == Reason::GateRefitFromWifi && !f.used));
    assert!(e_refit < 3.0 && e_refit < 0.5 * e_thesis, "refit {e_refit:.2} m, thesis rules {e_thesis:.2} m");
}

#[test]
fn dr_follows_the_walk_from_the_known_start_with_the_model_s_length() {
    let (c, w, _) = standard();
    // The true step length: what is left is the heading drift of a biased gyro.
    let model = model_for(&w, &c.cfg, WalkSpec::default().step_length_m, 0.0);
    let out = run_with_output(&c.map, &w.recording, Strategy::Dr, &c.cfg, &Init::Truth, Some(&model)).unwrap();
    let (t, d, ks) = (&out.trajectory, &out.diagnostics, out.known_start.unwrap());
    // The start epoch, then one epoch per step after the start.
    assert_eq!(t.epochs.len() as u64, 1 + d.steps - d.steps_before_start);
    assert_eq!(out.steps.len() as u64, d.steps);
    assert_eq!(t.epochs[0].t_s, w.recording.truth[0].t_s);
    assert!(ks.truth_points_used >= 2 && d.start == StartKind::KnownPose);
    let e = errors(t, &w);
    assert!(mean(&e) < 2.5 && max(&e) < 6.0, "mean {:.2} max {:.2}", mean(&e), max(&e));
    // Every step is in the site frame, those confirmed before the start too: consecutive headings differ
    // by the step's own heading change.
    for p in out.steps.windows(2) {
        assert!((p[1].heading_rad - p[0].heading_rad - p[1].dheading_rad).abs() < 1e-9, "{p:?}");
    }
    assert!(t.notes.iter().any(|n| n.contains("steps detected") && n.contains("step model")), "{:?}", t.notes);
    assert!(t.notes.iter().any(|n| n.starts_with("heading offset")), "{:?}", t.notes);
}

#[test]
fn dr_from_an_explicit_pose_and_clear_errors_for_what_it_lacks() {
    let (c, w, model) = standard();
    let p0 = w.recording.truth[0];
    let known = truth_start_pose(&w.recording, &c.cfg, Some(&model)).unwrap().pose;
    let pose = StartPose::pose(p0.t_s, p0.x_m, p0.y_m, known.heading_rad, p0.floor);
    let given = run_with_output(&c.map, &w.recording, Strategy::Dr, &c.cfg, &Init::Pose(pose), Some(&model)).unwrap();
    assert!(given.known_start.is_none());
    assert!(mean(&errors(&given.trajectory, &w)) < 3.0);
    let mut no_truth = w.recording.clone();
    no_truth.truth.clear();
    let e = run(&c.map, &no_truth, Strategy::Dr, &c.cfg, &Init::Truth, None).unwrap_err();
    assert!(matches!(e, crate::Error::InsufficientData { .. }) && e.to_string().contains("truth"), "{e}");
    let mut no_gyro = w.recording.clone();
    no_gyro.gyro_rps = Default::default();
    let e = run(&c.map, &no_gyro, Strategy::Dr, &c.cfg, &Init::Truth, None).unwrap_err();
    assert!(e.to_string().contains("gyroscope"), "{e}");
    let mut no_acc = w.recording.clone();
    no_acc.accel_mps2 = Default::default();
    let e = run(&c.map, &no_acc, Strategy::Dr, &c.cfg, &Init::Truth, None).unwrap_err();
    assert!(e.to_string().contains("accelerometer"), "{e}");
    let bad = StartPose::pose(p0.t_s, f64::NAN, 0.0, 0.0, 0);
    assert!(run(&c.map, &w.recording, Strategy::Dr, &c.cfg, &Init::Pose(bad), None).is_err());
}

#[test]
fn moving_the_truth_points_the_known_start_does_not_use_changes_nothing() {
    let (c, w, model) = standard();
    for s in Strategy::ALL {
        let a = run_with_output(&c.map, &w.recording, s, &c.cfg, &Init::Truth, Some(&model)).unwrap();
        let used = a.known_start.unwrap().truth_points_used;
        let mut moved = w.recording.clone();
        for p in &mut moved.truth[used..] {
            p.x_m += 37.0;
            p.y_m -= 11.0;
            p.floor += 1;
        }
        let b = run_with_output(&c.map, &moved, s, &c.cfg, &Init::Truth, Some(&model)).unwrap();
        // Compared as text: a NaN (no innovation, no heading) equals itself there.
        let (ta, tb) = (format!("{:?}", a.trajectory), format!("{:?}", b.trajectory));
        assert_eq!(ta, tb, "{}: the output depends on truth it may not see", s.name());
        // And without any truth (the WiFi start), no truth point matters at all.
        let mut none = w.recording.clone();
        none.truth.iter_mut().for_each(|p| p.x_m += 50.0);
        let a = run(&c.map, &w.recording, s, &c.cfg, &Init::Nothing, Some(&model)).unwrap();
        let b = run(&c.map, &none, s, &c.cfg, &Init::Nothing, Some(&model)).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{}: the WiFi start reads the truth", s.name());
    }
}
