//! Tests of the barometric floor-change detector on seeded synthetic walks.

use super::baro::*;
use crate::random::Rng;
use crate::recording::TruthPoint;

/// Sea-level-ish reference pressure of the synthetic walks, hPa.
const P0_HPA: f64 = 980.0;
/// Barometer rate, Hz.
const RATE_HZ: f64 = 10.0;

/// Pressure at altitude `h_m` above the `P0_HPA` level (the inverse of the hypsometric relation).
fn pressure_at(h_m: f64) -> f64 {
    P0_HPA * (1.0 - h_m / 44_330.8).powf(1.0 / 0.190_263)
}

/// A synthetic walk: 10 Hz pressure from the altitude profile `alt(t)` plus 0.1 m of white noise.
fn walk(seed: u64, duration_s: f64, alt: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let n = (duration_s * RATE_HZ) as usize;
    let t: Vec<f64> = (0..n).map(|i| i as f64 / RATE_HZ).collect();
    let p = t.iter().map(|&t| pressure_at(alt(t) + 0.1 * rng.normal())).collect();
    (t, p)
}

/// Step times at `rate_hz` over `[from, to)`.
fn steps(from: f64, to: f64, rate_hz: f64) -> Vec<f64> {
    let n = ((to - from) * rate_hz) as usize;
    (0..n).map(|i| from + i as f64 / rate_hz).collect()
}

/// Linear ramp from `h0` to `h1` over `[t0, t1]`, flat outside.
fn ramp(t: f64, t0: f64, t1: f64, h0: f64, h1: f64) -> f64 {
    h0 + (h1 - h0) * ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
}

/// Stairs down two 4 m floors: level 40 s, 8 m down at 0.3 m/s with steps at 1.8 Hz (walking on before
/// and after as well), level 40 s.
fn stairs_down() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (t, p) = walk(7, 107.0, |t| ramp(t, 40.0, 66.67, 0.0, -8.0));
    (t, p, steps(5.0, 100.0, 1.8))
}

/// A lift up one 4 m floor: walk to the lift, stand 10 s, ride 4 m at 1 m/s (with 1 s of acceleration and
/// braking), stand, walk out.
fn lift_up() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let alt = |t: f64| {
        // Smoothstep: the cabin accelerates and brakes.
        let x = ((t - 40.0) / 5.0).clamp(0.0, 1.0);
        4.0 * x * x * (3.0 - 2.0 * x)
    };
    let (t, p) = walk(11, 80.0, alt);
    let mut s = steps(5.0, 30.0, 1.8);
    s.extend(steps(52.0, 75.0, 1.8));
    (t, p, s)
}

fn run(t: &[f64], p: &[f64], s: &[f64]) -> BaroTrack {
    detect_floor_changes(t, p, s, &BaroConfig::default()).unwrap()
}

#[test]
fn hypsometric_altitude_of_a_floor() {
    // 4 m up at 980 hPa is about 0.46 hPa less.
    let p = pressure_at(4.0);
    assert!((P0_HPA - p - 0.4646).abs() < 0.002, "{}", P0_HPA - p);
    assert!((altitude_from_pressure_m(p, P0_HPA) - 4.0).abs() < 1e-9);
    assert_eq!(altitude_from_pressure_m(P0_HPA, P0_HPA), 0.0);
}

#[test]
fn slow_drift_gives_no_change() {
    // 1 m over 20 min (weather), with the per-sample noise: no floor change, and the altitude follows.
    let (t, p) = walk(3, 1200.0, |t| t / 1200.0);
    let s = steps(0.0, 1200.0, 1.5);
    let track = run(&t, &p, &s);
    assert!(track.changes.is_empty(), "{:?}", track.changes);
    let last = *track.altitude_m.last().unwrap();
    assert!((last - 1.0).abs() < 0.15, "altitude at the end {last}");
}

#[test]
fn drift_faster_than_any_weather_is_still_not_a_floor() {
    // 4 m over 10 min (ten times the worst weather) passes the size test but not the speed test.
    let (t, p) = walk(5, 600.0, |t| 4.0 * t / 600.0);
    assert!(run(&t, &p, &[]).changes.is_empty());
}

#[test]
fn smoothed_noise_is_centimetres() {
    let (t, p) = walk(9, 60.0, |_| 0.0);
    let track = run(&t, &p, &[]);
    let n = track.altitude_m.len() as f64;
    let rms = (track.altitude_m.iter().map(|h| h * h).sum::<f64>() / n).sqrt();
    // 0.1 m per sample; a 10-sample median about 0.04 m (plus the offset of the first sample's noise).
    assert!(rms < 0.2, "rms {rms}");
}

#[test]
fn stairs_down_two_floors() {
    let (t, p, s) = stairs_down();
    let track = run(&t, &p, &s);
    assert_eq!(track.changes.len(), 1, "{:?}", track.changes);
    let c = track.changes[0];
    assert_eq!(c.floors_changed, -2);
    assert_eq!(c.kind, FloorChangeKind::Stairs);
    assert!((c.altitude_change_m + 8.0).abs() < 0.3, "{c:?}");
    // The 10 %-90 % edges of a ramp over 40-66.7 s lie at 42.7 and 64.
    assert!((c.start_t_s - 42.7).abs() < 1.5 && (c.end_t_s - 64.0).abs() < 1.5, "{c:?}");
    assert!(c.steps_count >= 30 && c.steps_count <= 45, "{c:?}");
}

#[test]
fn lift_up_one_floor() {
    let (t, p, s) = lift_up();
    let track = run(&t, &p, &s);
    assert_eq!(track.changes.len(), 1, "{:?}", track.changes);
    let c = track.changes[0];
    assert_eq!(c.floors_changed, 1);
    assert_eq!(c.kind, FloorChangeKind::Lift);
    assert_eq!(c.steps_count, 0);
    assert!((c.altitude_change_m - 4.0).abs() < 0.3, "{c:?}");
    assert!(c.start_t_s > 39.0 && c.end_t_s < 46.0, "{c:?}");
}

#[test]
fn a_pause_on_a_landing_is_one_change() {
    // Half a floor, 6 s on the landing (longer than level_min_s), the other half: one change of +1.
    let (t, p) = walk(13, 90.0, |t| ramp(t, 30.0, 37.0, 0.0, 2.0) + ramp(t, 43.0, 50.0, 0.0, 2.0));
    let track = run(&t, &p, &steps(25.0, 55.0, 1.8));
    assert_eq!(track.changes.len(), 1, "{:?}", track.changes);
    let c = track.changes[0];
    assert_eq!((c.floors_changed, c.kind), (1, FloorChangeKind::Stairs));
    assert!(c.start_t_s < 32.0 && c.end_t_s > 48.0, "{c:?}");
}

#[test]
fn a_pressure_bump_is_not_a_floor() {
    // A door or a gust: 1 m for 3 s and back.
    let (t, p) = walk(17, 60.0, |t| if (30.0..33.0).contains(&t) { 1.0 } else { 0.0 });
    assert!(run(&t, &p, &[]).changes.is_empty());
}

#[test]
fn latency_is_a_few_seconds_after_arrival() {
    let (t, p, s) = lift_up();
    let mut det = BaroFloorDetector::new(BaroConfig::default()).unwrap();
    let mut confirmed_at = None;
    let mut k = 0;
    for (&ti, &pi) in t.iter().zip(&p) {
        while k < s.len() && s[k] <= ti {
            det.push_step(s[k]).unwrap();
            k += 1;
        }
        det.push_pressure(ti, pi).unwrap();
        if !det.take_changes().is_empty() && confirmed_at.is_none() {
            confirmed_at = Some(ti);
        }
    }
    // The cabin stops at 45 s; about level_min_s + half the speed window + half the median later.
    let at = confirmed_at.expect("the ride is confirmed before the end of the data");
    assert!(at > 46.0 && at < 51.0, "confirmed at {at}");
}

#[test]
fn streaming_and_batch_agree_and_runs_repeat() {
    let (t, p, s) = stairs_down();
    let batch = run(&t, &p, &s);
    assert_eq!(batch, run(&t, &p, &s));
    let mut det = BaroFloorDetector::new(BaroConfig::default()).unwrap();
    let (mut alt, mut changes, mut k) = (Vec::new(), Vec::new(), 0);
    for (&ti, &pi) in t.iter().zip(&p) {
        while k < s.len() && s[k] <= ti {
            det.push_step(s[k]).unwrap();
            k += 1;
        }
        det.push_pressure(ti, pi).unwrap();
        alt.push(det.altitude_m().unwrap());
        changes.extend(det.take_changes());
    }
    det.finish();
    changes.extend(det.take_changes());
    assert_eq!(alt, batch.altitude_m);
    assert_eq!(changes, batch.changes);
    assert_eq!(batch.changes.len(), 1);
}

#[test]
fn a_walk_ending_on_arrival_is_confirmed_by_finish() {
    // The data ends 3.5 s after the lift stops: the speed window sees level for less than level_min_s,
    // so only the end of the data confirms the ride.
    let (t, p, _) = lift_up();
    let n = t.iter().position(|&x| x >= 48.5).unwrap();
    let mut det = BaroFloorDetector::new(BaroConfig::default()).unwrap();
    for (&ti, &pi) in t[..n].iter().zip(&p[..n]) {
        det.push_pressure(ti, pi).unwrap();
    }
    assert!(det.take_changes().is_empty());
    det.finish();
    let c = det.take_changes();
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(c[0].floors_changed, 1);
    // Ending while still riding (or still inside the speed window of the ride): nothing.
    let n = t.iter().position(|&x| x >= 44.0).unwrap();
    assert!(run(&t[..n], &p[..n], &[]).changes.is_empty());
}

#[test]
fn bad_input_is_refused() {
    let cfg = BaroConfig::default();
    let (t, mut p, _) = lift_up();
    let e = detect_floor_changes(&[], &[], &[], &cfg).unwrap_err();
    assert!(matches!(e, crate::Error::InsufficientData { .. }), "{e}");
    let e = detect_floor_changes(&t, &p[1..], &[], &cfg).unwrap_err();
    assert!(e.to_string().contains("pressures"), "{e}");
    p[100] = f64::NAN;
    let e = detect_floor_changes(&t, &p, &[], &cfg).unwrap_err();
    assert!(e.to_string().contains("NaN") && e.to_string().contains("10 s"), "{e}");
    let e = detect_floor_changes(&[0.0, 0.0], &[980.0, 980.0], &[], &cfg).unwrap_err();
    assert!(e.to_string().contains("does not come after"), "{e}");
    let e = detect_floor_changes(&[0.0, 1.0], &[980.0, 980.0], &[2.0, 1.0], &cfg).unwrap_err();
    assert!(e.to_string().contains("steps"), "{e}");

    // Streaming: the bad sample is refused and counted; the detector goes on as if it had not come.
    let mut det = BaroFloorDetector::new(cfg.clone()).unwrap();
    assert!(det.altitude_m().is_none());
    det.push_pressure(0.0, 980.0).unwrap();
    assert!(det.push_pressure(0.1, f64::NAN).is_err());
    assert!(det.push_pressure(0.2, 5.0).is_err());
    assert!(det.push_pressure(f64::INFINITY, 980.0).is_err());
    det.push_pressure(0.3, 980.0).unwrap();
    assert_eq!(det.rejected_count(), 3);
    assert_eq!(det.altitude_m(), Some(0.0));
}

#[test]
fn config_is_checked_and_strict() {
    assert!(BaroConfig::default().validate().is_ok());
    let cfg = BaroConfig { smoothing_s: -1.0, ..BaroConfig::default() };
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("floor.baro.smoothing_s"), "{e}");
    assert!(BaroFloorDetector::new(BaroConfig { storey_height_m: f64::NAN, ..BaroConfig::default() }).is_err());
    let text = toml::to_string(&BaroConfig::default()).unwrap();
    let back: BaroConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, BaroConfig::default());
    assert!(toml::from_str::<BaroConfig>(&format!("{text}\nbaro_typo_s = 1.0\n")).is_err());
}

#[test]
fn floor_height_is_learned_from_walks_that_change_floor() {
    let truth = |t_s: f64, floor: i32| TruthPoint { t_s, x_m: 0.0, y_m: 0.0, floor };
    // Stairs: 8 m down between floor 3 (at 20 s) and floor 1 (at 90 s): 4 m per floor.
    let (t, p, s) = stairs_down();
    let down = run(&t, &p, &s);
    let down_truth = [truth(20.0, 3), truth(90.0, 1)];
    // Lift: 4 m up between floors 1 and 2.
    let (t, p, s) = lift_up();
    let up = run(&t, &p, &s);
    let up_truth = [truth(10.0, 1), truth(70.0, 2)];
    let h = learn_storey_height_m(&[
        SurveyWalk { track: &down, truth: &down_truth },
        SurveyWalk { track: &up, truth: &up_truth },
    ])
    .unwrap();
    assert!((h - 4.0).abs() < 0.2, "{h}");
    // Truth that says the walk stays on one floor, or says nothing about the change: nothing learned.
    let flat = [truth(10.0, 1), truth(70.0, 1)];
    assert_eq!(learn_storey_height_m(&[SurveyWalk { track: &up, truth: &flat }]), None);
    assert_eq!(learn_storey_height_m(&[SurveyWalk { track: &up, truth: &up_truth[..1] }]), None);
    assert_eq!(learn_storey_height_m(&[]), None);
}
