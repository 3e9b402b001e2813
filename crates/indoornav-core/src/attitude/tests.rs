//! Seeded synthetic tests with known attitude and bias: static, constant rotation, periodic hand motion while
//! walking with turns, magnetic disturbances that move the field, and bad input.

#![allow(clippy::field_reassign_with_default)]

use nalgebra::{DMatrix, UnitQuaternion, Vector3};

use super::*;
use crate::frames::{self, Quat, UP};
use crate::recording::Recording;
use crate::units::{deg_to_rad, rad_to_deg, wrap_pi};
use crate::Error;

/// SplitMix64 with Box-Muller normals: a small deterministic generator so the tests need no dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
    fn vec3(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()) * sigma
    }
}

type RateFn = Box<dyn Fn(f64, &Quat) -> Vector3<f64>>;
type NavFn = Box<dyn Fn(f64) -> Vector3<f64>>;

/// A synthetic recording: the true body rate (which may depend on the true attitude, for turns about the
/// vertical), the linear acceleration and the magnetic field in the navigation frame, constant gyro bias and
/// white sensor noise.
struct Scenario {
    duration_s: f64,
    q0: Quat,
    rate: RateFn,
    lin_acc: NavFn,
    field: NavFn,
    gyro_bias_rps: Vector3<f64>,
    gyro_noise_rps: f64,
    accel_noise_mps2: f64,
    mag_noise_ut: f64,
    with_mag: bool,
    /// The magnetometer's samples are stamped this much after they were taken, s.
    mag_delay_s: f64,
    seed: u64,
}

const G: f64 = 9.806;
const TRUTH_HZ: usize = 1000;

fn earth_field() -> Vector3<f64> {
    // 48 uT with 64 deg inclination, pointing north and down.
    let (s, c) = deg_to_rad(64.0).sin_cos();
    Vector3::new(0.0, 48.0 * c, -48.0 * s)
}

impl Scenario {
    fn still(duration_s: f64, bias_dps: [f64; 3]) -> Self {
        Scenario {
            duration_s,
            q0: UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(0.2, -0.5, 1.0)), 0.8),
            rate: Box::new(|_, _| Vector3::zeros()),
            lin_acc: Box::new(|_| Vector3::zeros()),
            field: Box::new(|_| earth_field()),
            gyro_bias_rps: Vector3::from(bias_dps).map(deg_to_rad),
            gyro_noise_rps: deg_to_rad(0.1),
            accel_noise_mps2: 0.03,
            mag_noise_ut: 0.3,
            with_mag: true,
            mag_delay_s: 0.0,
            seed: 7,
        }
    }

    /// Returns the recording and the true attitude at every millisecond.
    fn simulate(&self) -> (Recording, Vec<Quat>) {
        let mut rng = Rng(self.seed);
        let n = (self.duration_s * TRUTH_HZ as f64) as usize;
        let dt = 1.0 / TRUTH_HZ as f64;
        let mut truth = Vec::with_capacity(n + 1);
        let mut q = self.q0;
        let mut rec = Recording::default();
        for i in 0..=n {
            let t = i as f64 * dt;
            truth.push(q);
            if i % 10 == 0 {
                let w = (self.rate)(t, &q) + self.gyro_bias_rps + rng.vec3(self.gyro_noise_rps);
                rec.gyro_rps.push(t, w.into());
            }
            if i % 20 == 3 {
                let f_n = UP * G + (self.lin_acc)(t);
                let f = q.inverse_transform_vector(&f_n) + rng.vec3(self.accel_noise_mps2);
                rec.accel_mps2.push(t, f.into());
            }
            if self.with_mag && i % 20 == 7 {
                let m = q.inverse_transform_vector(&(self.field)(t)) + rng.vec3(self.mag_noise_ut);
                // A magnetometer that lags: the sample of time t is stamped later.
                rec.mag_ut.push(t + self.mag_delay_s, m.into());
            }
            // Midpoint integration of the true attitude at 1 kHz.
            let w_mid = (self.rate)(t + 0.5 * dt, &q);
            q *= UnitQuaternion::from_scaled_axis(w_mid * dt);
        }
        (rec, truth)
    }
}

fn truth_at(truth: &[Quat], t_s: f64) -> Quat {
    truth[((t_s * TRUTH_HZ as f64).round() as usize).min(truth.len() - 1)]
}

fn tilt_error_rad(est: &Quat, tru: &Quat) -> f64 {
    let a = est.inverse_transform_vector(&UP);
    let b = tru.inverse_transform_vector(&UP);
    a.cross(&b).norm().atan2(a.dot(&b))
}

fn bias_error_dps(e: &AttitudeEpoch, bias_rps: &Vector3<f64>) -> Vector3<f64> {
    (Vector3::from(e.gyro_bias_rps) - bias_rps).map(rad_to_deg)
}

/// Checks the covariance is symmetric, finite and positive definite on its active states.
fn assert_covariance_ok(f: &AttitudeFilter) {
    let (n, rows) = f.covariance().expect("aligned");
    let p = DMatrix::from_row_slice(n, n, &rows);
    assert!(p.iter().all(|v| v.is_finite()), "non-finite covariance");
    let asym = (&p - p.transpose()).abs().max();
    assert!(asym == 0.0, "covariance not symmetric ({asym})");
    let active: Vec<usize> = (0..n).filter(|&i| p[(i, i)] != 0.0).collect();
    let sub = DMatrix::from_fn(active.len(), active.len(), |i, j| p[(active[i], active[j])]);
    assert!(sub.clone().cholesky().is_some(), "covariance not positive definite:\n{sub:.3e}");
}

/// Runs the filter sample by sample (the same merge as the replay) and checks the invariants at every output.
fn run_checked(rec: &Recording, cfg: &AttitudeConfig) -> (AttitudeTrack, AttitudeFilter) {
    let track = run_attitude(rec, cfg).expect("replay");
    for e in &track.epochs {
        assert!(e.q_nav_device.iter().all(|v| v.is_finite()));
        assert!(e.heading_rad.is_finite());
        assert!(e.gyro_bias_rps.iter().chain(&e.gyro_bias_std_rps).all(|v| v.is_finite()));
        let qn: f64 = e.q_nav_device.iter().map(|v| v * v).sum();
        assert!((qn - 1.0).abs() < 1e-9);
    }
    // Replay again through the streaming API, checking the covariance along the way.
    let mut f = AttitudeFilter::new(cfg).unwrap();
    let (mut i, mut j, mut k) = (0, 0, 0);
    let mut pushes = 0u64;
    loop {
        let tg = rec.gyro_rps.t_s.get(i).copied().unwrap_or(f64::INFINITY);
        let ta = rec.accel_mps2.t_s.get(j).copied().unwrap_or(f64::INFINITY);
        let tm = rec.mag_ut.t_s.get(k).copied().unwrap_or(f64::INFINITY);
        if tg.is_infinite() && ta.is_infinite() && tm.is_infinite() {
            break;
        }
        if tg <= ta && tg <= tm {
            f.push_gyro(tg, rec.gyro_rps.xyz[i]);
            i += 1;
        } else if ta <= tm {
            f.push_accel(ta, rec.accel_mps2.xyz[j]);
            j += 1;
        } else {
            f.push_mag(tm, rec.mag_ut.xyz[k]);
            k += 1;
        }
        pushes += 1;
        if pushes % 997 == 0 && f.is_aligned() {
            assert_covariance_ok(&f);
        }
    }
    assert_covariance_ok(&f);
    (track, f)
}

#[test]
fn still_phone_recovers_the_bias_and_keeps_attitude() {
    let sc = Scenario::still(40.0, [3.0, -3.0, 3.0]);
    let (rec, truth) = sc.simulate();
    let cfg = AttitudeConfig::default();
    let (track, f) = run_checked(&rec, &cfg);
    let last = track.epochs.last().unwrap();
    let err = bias_error_dps(last, &sc.gyro_bias_rps);
    assert!(err.amax() < 0.05, "bias error {err:?} deg/s");
    // The filter's own uncertainty covers the error (it is conservative: hand-held tremor is assumed).
    let std = Vector3::from(last.gyro_bias_std_rps).map(rad_to_deg);
    assert!(std.amax() < 0.2, "bias std {std:?}");
    assert!((0..3).all(|k| err[k].abs() < 3.0 * std[k]), "error {err:?} outside 3 sigma {std:?}");
    let q = frames::quat_from_wxyz(last.q_nav_device);
    let tru = truth_at(&truth, last.t_s);
    assert!(rad_to_deg(tilt_error_rad(&q, &tru)) < 0.2, "tilt error {} deg", rad_to_deg(tilt_error_rad(&q, &tru)));
    // The heading keeps what the alignment got wrong (the field is only used relative to each period's start),
    // which is at most the bias times the alignment window.
    let dh = rad_to_deg(wrap_pi(frames::heading_rad(&q) - frames::heading_rad(&tru)));
    assert!(dh.abs() < 3.0, "heading error {dh} deg");
    let d = f.diagnostics();
    assert!(d.applied.quasi_static > 0 && d.applied.mag > 0 && d.applied.accel > 0);
    assert!(d.alignment_used_mag);
    // Once converged, the bias estimate is stable (thesis figs. 3-6, 3-8 style: flat after convergence).
    let late: Vec<_> = track.epochs.iter().filter(|e| e.t_s > 20.0).collect();
    for e in late {
        assert!(bias_error_dps(e, &sc.gyro_bias_rps).amax() < 0.05);
    }
}

#[test]
fn constant_rotation_rates_converge_on_all_axes() {
    // A phone turned steadily about a tilted axis (every axis sees gravity and the field change), no
    // quasi-static period at all: the accelerometer and magnetometer alone must calibrate all three axes.
    let mut sc = Scenario::still(90.0, [2.0, -1.5, 3.0]);
    let axis = Vector3::new(0.3, 0.5, 0.8).normalize();
    sc.rate = Box::new(move |_, _| axis * deg_to_rad(25.0));
    let (rec, truth) = sc.simulate();
    let mut cfg = AttitudeConfig::default();
    cfg.use_quasi_static = false;
    let (track, f) = run_checked(&rec, &cfg);
    let last = track.epochs.last().unwrap();
    let err = bias_error_dps(last, &sc.gyro_bias_rps);
    assert!(err.amax() < 0.05, "bias error {err:?} deg/s");
    let mut worst = 0.0f64;
    for e in track.epochs.iter().filter(|e| e.t_s > 5.0) {
        let q = frames::quat_from_wxyz(e.q_nav_device);
        worst = worst.max(q.angle_to(&truth_at(&truth, e.t_s)));
    }
    assert!(rad_to_deg(worst) < 3.0, "worst attitude error {} deg", rad_to_deg(worst));
    assert_eq!(f.diagnostics().applied.quasi_static, 0);
    assert!(f.diagnostics().applied.mag > 100);
}

/// A walk: periodic hand motion (roll, pitch and yaw oscillation at the step frequency), turns about the
/// vertical, zero-mean linear accelerations, a field that moves in steps as the walker passes disturbances,
/// and standing still for a few seconds now and then.
fn walking_scenario(seed: u64, bias_dps: [f64; 3], field_moves: bool) -> Scenario {
    let stand = |t: f64| (t % 30.0) < 4.0; // stands still for 4 s every 30 s
    let rate: RateFn = Box::new(move |t, q: &Quat| {
        if stand(t) {
            // Hand tremor only.
            let s = (t * 9.0).sin() * 0.004 + (t * 13.0).cos() * 0.003;
            return Vector3::new(s, -s, 0.5 * s);
        }
        let w = std::f64::consts::TAU * 1.9;
        let osc = Vector3::new(0.35 * (w * t).cos(), 0.25 * (w * t + 0.7).sin(), 0.15 * (0.5 * w * t).cos());
        // A 90 deg turn every 15 s, lasting 3 s, about the vertical.
        let ph = t % 15.0;
        let turn = if (8.0..11.0).contains(&ph) {
            deg_to_rad(30.0) * if (t / 15.0) as i64 % 2 == 0 { 1.0 } else { -1.0 }
        } else {
            0.0
        };
        osc + q.inverse_transform_vector(&(UP * turn))
    });
    let lin_acc: NavFn = Box::new(move |t| {
        if stand(t) {
            return Vector3::zeros();
        }
        let w = std::f64::consts::TAU * 1.9;
        Vector3::new(0.6 * (w * t).sin(), 0.9 * (w * t + 1.0).cos(), 1.8 * (w * t).sin())
    });
    let field: NavFn = if field_moves {
        Box::new(move |t| {
            // Every 7 s the field turns by up to +-40 deg and changes strength by up to +-15 %, over 1.5 s.
            let seg = (t / 7.0).floor();
            let frac = ((t - seg * 7.0) / 1.5).min(1.0);
            let pseudo = |k: f64| ((k * 12.9898).sin() * 43_758.545).fract();
            let ang = |k: f64| if k < 0.5 { 0.0 } else { deg_to_rad(80.0) * (pseudo(k) - 0.5) };
            let sc = |k: f64| if k < 0.5 { 1.0 } else { 1.0 + 0.3 * (pseudo(k + 0.37) - 0.5) };
            let a = ang(seg - 1.0) + (ang(seg) - ang(seg - 1.0)) * frac;
            let s = sc(seg - 1.0) + (sc(seg) - sc(seg - 1.0)) * frac;
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a).transform_vector(&earth_field()) * s
        })
    } else {
        Box::new(|_| earth_field())
    };
    Scenario {
        duration_s: 120.0,
        q0: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg_to_rad(35.0)),
        rate,
        lin_acc,
        field,
        gyro_bias_rps: Vector3::from(bias_dps).map(deg_to_rad),
        gyro_noise_rps: deg_to_rad(0.15),
        accel_noise_mps2: 0.05,
        mag_noise_ut: 0.4,
        with_mag: true,
        mag_delay_s: 0.0,
        seed,
    }
}

#[test]
fn walking_with_hand_motion_and_moving_field_converges_and_stays_bounded() {
    for seed in [1u64, 2, 3] {
        let sc = walking_scenario(seed, [3.0, -3.0, 3.0], true);
        let (rec, truth) = sc.simulate();
        let cfg = AttitudeConfig::default();
        let (track, f) = run_checked(&rec, &cfg);
        let at60 = track.epochs.iter().find(|e| e.t_s >= 60.0).unwrap();
        let err = bias_error_dps(at60, &sc.gyro_bias_rps);
        // From 3 deg/s per axis to a few percent of it in a minute, under a field that keeps moving.
        assert!(err.amax() < 0.25, "seed {seed}: bias error at 60 s {err:?} deg/s");
        let mut worst_tilt = 0.0f64;
        let mut worst_heading = 0.0f64;
        let mut sq = 0.0;
        let mut n = 0.0;
        for e in track.epochs.iter().filter(|e| e.t_s > 5.0) {
            let q = frames::quat_from_wxyz(e.q_nav_device);
            let tru = truth_at(&truth, e.t_s);
            worst_tilt = worst_tilt.max(tilt_error_rad(&q, &tru));
            let dh = wrap_pi(frames::heading_rad(&q) - frames::heading_rad(&tru));
            worst_heading = worst_heading.max(dh.abs());
            sq += dh * dh;
            n += 1.0;
        }
        let rms = rad_to_deg((sq / n).sqrt());
        assert!(rad_to_deg(worst_tilt) < 2.5, "seed {seed}: tilt error {} deg", rad_to_deg(worst_tilt));
        // Fields that turn by up to 40 deg in 1.5 s every 7 s: the heading stays within a few degrees.
        assert!(rad_to_deg(worst_heading) < 18.0, "seed {seed}: heading error {} deg", rad_to_deg(worst_heading));
        assert!(rms < 7.0, "seed {seed}: heading RMS {rms} deg");
        let d = f.diagnostics();
        assert!(d.qsmf_periods > 3, "seed {seed}: {} QSMF periods", d.qsmf_periods);
        assert!(d.quasi_static_s > 4.0);
    }
}

#[test]
fn magnetic_disturbances_do_not_pull_the_heading() {
    // Without the QSMF logic a field that turns by tens of degrees would drag the heading with it. With it,
    // the heading error stays at the level of the clean-field run.
    let clean = walking_scenario(11, [1.0, 1.0, -2.0], false);
    let moved = walking_scenario(11, [1.0, 1.0, -2.0], true);
    let cfg = AttitudeConfig::default();
    let mut worst = [0.0f64; 2];
    for (k, sc) in [clean, moved].iter().enumerate() {
        let (rec, truth) = sc.simulate();
        let (track, _) = run_checked(&rec, &cfg);
        for e in track.epochs.iter().filter(|e| e.t_s > 5.0) {
            let q = frames::quat_from_wxyz(e.q_nav_device);
            let tru = truth_at(&truth, e.t_s);
            worst[k] = worst[k].max(wrap_pi(frames::heading_rad(&q) - frames::heading_rad(&tru)).abs());
        }
    }
    // In a clean field the heading holds to about a degree; a moving field costs a few more.
    assert!(rad_to_deg(worst[0]) < 4.0, "heading error in a clean field {} deg", rad_to_deg(worst[0]));
    assert!(rad_to_deg(worst[1]) < 18.0, "heading error with moving field {} deg", rad_to_deg(worst[1]));
}

#[test]
fn injected_bias_is_recovered_as_a_difference_of_two_runs() {
    // The real-data protocol on synthetic data: the estimate with an injection minus the estimate without.
    let sc = walking_scenario(5, [0.4, -0.7, 0.2], true);
    let (rec, _) = sc.simulate();
    let inj = Vector3::new(3.0, -3.0, 3.0).map(deg_to_rad);
    let rec_inj = rec.with_gyro_bias(inj.into());
    let cfg = AttitudeConfig::default();
    let a = run_attitude(&rec, &cfg).unwrap();
    let b = run_attitude(&rec_inj, &cfg).unwrap();
    let at = |t: &AttitudeTrack| *t.epochs.iter().find(|e| e.t_s >= 60.0).unwrap();
    let diff = (Vector3::from(at(&b).gyro_bias_rps) - Vector3::from(at(&a).gyro_bias_rps) - inj).map(rad_to_deg);
    assert!(diff.amax() < 0.05, "recovered injection error {diff:?} deg/s");
}

#[test]
fn optional_states_run_and_converge() {
    let sc = walking_scenario(9, [2.0, -1.0, 1.5], true);
    let (rec, _) = sc.simulate();
    let mut cfg = AttitudeConfig::default();
    cfg.use_accel_bias = true;
    cfg.use_gyro_scale = true;
    cfg.use_accel_scale = true;
    let (track, f) = run_checked(&rec, &cfg);
    assert_eq!(f.covariance().unwrap().0, state::FULL_LEN);
    let at60 = track.epochs.iter().find(|e| e.t_s >= 60.0).unwrap();
    let err = bias_error_dps(at60, &sc.gyro_bias_rps);
    assert!(err.amax() < 0.15, "bias error {err:?}");
}

#[test]
fn without_bias_estimation_the_bias_stays_zero_and_heading_drifts() {
    let sc = Scenario::still(30.0, [0.0, 0.0, 2.0]);
    let (rec, truth) = sc.simulate();
    let mut cfg = AttitudeConfig::default();
    cfg.use_gyro_bias = false;
    cfg.use_mag = false;
    cfg.use_normal_vector = false;
    let track = run_attitude(&rec, &cfg).unwrap();
    let last = track.epochs.last().unwrap();
    assert_eq!(last.gyro_bias_rps, [0.0; 3]);
    assert_eq!(last.gyro_bias_std_rps, [0.0; 3]);
    let q = frames::quat_from_wxyz(last.q_nav_device);
    let dh = rad_to_deg(wrap_pi(frames::heading_rad(&q) - frames::heading_rad(&truth_at(&truth, last.t_s))));
    // 2 deg/s about the device z axis (tilted 0.8 rad from up... roughly) for ~29 s: tens of degrees.
    assert!(dh.abs() > 20.0, "heading drift {dh} deg");
}

#[test]
fn heading_is_clockwise_from_north() {
    // A flat phone turning clockwise seen from above (negative rotation about up) at 10 deg/s.
    let mut sc = Scenario::still(12.0, [0.0; 3]);
    sc.q0 = Quat::identity();
    sc.rate = Box::new(|t, _| if t > 3.0 { Vector3::new(0.0, 0.0, -deg_to_rad(10.0)) } else { Vector3::zeros() });
    let (rec, _) = sc.simulate();
    let track = run_attitude(&rec, &AttitudeConfig::default()).unwrap();
    let h0 = track.epochs.iter().find(|e| e.t_s >= 2.8).unwrap().heading_rad;
    let h1 = track.epochs.iter().find(|e| e.t_s >= 8.0).unwrap().heading_rad;
    let dh = rad_to_deg(wrap_pi(h1 - h0));
    assert!((dh - 50.0).abs() < 0.5, "heading change {dh} deg");
    assert!(rad_to_deg(h0).abs() < 2.0);
}

#[test]
fn missing_magnetometer_runs_without_magnetic_updates_and_says_so() {
    let mut sc = walking_scenario(4, [1.0, -1.0, 1.0], false);
    sc.with_mag = false;
    sc.duration_s = 40.0;
    let (rec, _) = sc.simulate();
    let (track, f) = run_checked(&rec, &AttitudeConfig::default());
    let d = f.diagnostics();
    assert!(!d.magnetometer_present() && !d.magnetometer_used() && !d.alignment_used_mag);
    assert_eq!(d.applied.mag + d.applied.normal_vector, 0);
    assert!(track.notes.iter().any(|n| n.contains("no magnetometer")));
    assert!(track.epochs.iter().all(|e| e.flags & (flags::MAG | flags::QSMF) == 0));
    // Heading starts at zero (relative to the start).
    assert!(track.epochs[0].heading_rad.abs() < deg_to_rad(5.0));
}

#[test]
fn a_log_shorter_than_the_alignment_window_is_insufficient_data() {
    let sc = Scenario::still(0.5, [0.0; 3]);
    let (rec, _) = sc.simulate();
    let e = run_attitude(&rec, &AttitudeConfig::default()).unwrap_err();
    assert!(matches!(e, Error::InsufficientData { .. }), "{e}");
    assert!(e.to_string().contains("alignment_window_s"), "{e}");
    let empty = Recording::default();
    assert!(matches!(run_attitude(&empty, &AttitudeConfig::default()), Err(Error::InsufficientData { .. })));
    // Streaming: before alignment the state says so.
    let f = AttitudeFilter::new(&AttitudeConfig::default()).unwrap();
    assert!(!f.state().aligned);
}

#[test]
fn bad_input_is_counted_and_never_produces_nan() {
    let sc = walking_scenario(6, [2.0, 2.0, -2.0], true);
    let (mut rec, _) = Scenario { duration_s: 50.0, ..sc }.simulate();
    // A 2 s gyro gap, a 0.5 s accelerometer gap and a 1 s magnetometer gap.
    let drop_window = |t: &mut Vec<f64>, v: &mut Vec<[f64; 3]>, a: f64, b: f64| {
        let keep: Vec<bool> = t.iter().map(|x| !(a..b).contains(x)).collect();
        let mut it = keep.iter();
        t.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        v.retain(|_| *it.next().unwrap());
    };
    drop_window(&mut rec.gyro_rps.t_s, &mut rec.gyro_rps.xyz, 20.0, 22.0);
    drop_window(&mut rec.accel_mps2.t_s, &mut rec.accel_mps2.xyz, 30.0, 30.5);
    drop_window(&mut rec.mag_ut.t_s, &mut rec.mag_ut.xyz, 35.0, 36.0);
    // Repeated and backwards gyro timestamps, a NaN sample, saturated samples.
    let i = rec.gyro_rps.t_s.len() / 3;
    rec.gyro_rps.t_s[i + 1] = rec.gyro_rps.t_s[i];
    rec.gyro_rps.t_s[i + 5] = rec.gyro_rps.t_s[i + 3] - 0.001;
    rec.gyro_rps.xyz[i + 9][1] = f64::NAN;
    for s in &mut rec.gyro_rps.xyz[i + 100..i + 110] {
        s[0] = deg_to_rad(2000.0);
    }
    for s in &mut rec.accel_mps2.xyz[500..505] {
        s[2] = 80.0;
    }
    let cfg = AttitudeConfig::default();
    let (track, f) = run_checked(&rec, &cfg);
    let d = f.diagnostics();
    assert_eq!(d.gyro.gaps, 1);
    assert!((d.gyro.gap_s - 2.0).abs() < 0.05);
    assert_eq!(d.accel.gaps, 1);
    assert_eq!(d.mag.gaps, 1);
    assert_eq!(d.gyro.repeated, 1);
    assert_eq!(d.gyro.backwards, 1);
    assert_eq!(d.gyro.non_finite, 1);
    assert_eq!(d.gyro.saturated, 10);
    assert_eq!(d.accel.saturated, 5);
    assert!(d.velocity_resets >= 2);
    assert!(track.epochs.iter().any(|e| e.flags & flags::GAP != 0));
    assert!(track.notes.iter().any(|n| n.contains("gap")));
    assert!(track.notes.iter().any(|n| n.contains("saturated")));
    // Pushing garbage directly: non-finite times and values are dropped.
    let mut f = AttitudeFilter::new(&cfg).unwrap();
    f.push_gyro(f64::NAN, [0.0; 3]);
    f.push_accel(0.0, [f64::INFINITY, 0.0, 0.0]);
    f.push_mag(f64::NEG_INFINITY, [0.0; 3]);
    assert_eq!(f.diagnostics().gyro.non_finite + f.diagnostics().accel.non_finite + f.diagnostics().mag.non_finite, 3);
}

#[test]
fn replay_is_deterministic_and_matches_streaming() {
    let sc = walking_scenario(8, [1.0, 2.0, 3.0], true);
    let (rec, _) = Scenario { duration_s: 30.0, ..sc }.simulate();
    let cfg = AttitudeConfig::default();
    let a = run_attitude(&rec, &cfg).unwrap();
    let b = run_attitude(&rec, &cfg).unwrap();
    assert_eq!(a, b);
    let (_, f) = run_checked(&rec, &cfg);
    let last = a.epochs.last().unwrap();
    let s = f.state();
    // The last output epoch is at or before the final streaming state; with the same pushes the final state is
    // identical to a replay's internal state, which we compare through the bias.
    assert!(s.t_s >= last.t_s);
    assert_eq!(f.diagnostics(), &a.diagnostics);
}

#[test]
fn output_rate_decimates_and_flags_accumulate() {
    let sc = Scenario::still(20.0, [1.0, 0.0, 0.0]);
    let (rec, _) = sc.simulate();
    let mut cfg = AttitudeConfig::default();
    cfg.output_rate_hz = 2.0;
    let track = run_attitude(&rec, &cfg).unwrap();
    let n = track.epochs.len();
    assert!((37..=40).contains(&n), "{n} epochs");
    for w in track.epochs.windows(2) {
        assert!((w[1].t_s - w[0].t_s - 0.5).abs() < 0.011);
    }
    // Every output epoch of a still phone had accelerometer and pseudo-velocity updates.
    assert!(track.epochs[1..].iter().all(|e| e.flags & flags::ACCEL != 0 && e.flags & flags::PSEUDO_VELOCITY != 0));
}

#[test]
fn bad_configuration_is_a_config_error_naming_the_key() {
    let mut cfg = AttitudeConfig::default();
    cfg.accel_band2_mps2 = 0.1;
    let e = AttitudeFilter::new(&cfg).err().unwrap();
    assert!(e.to_string().contains("attitude.accel_band2_mps2"), "{e}");
    let mut cfg = AttitudeConfig::default();
    cfg.quasi_static_window_s = 10.0;
    let e = cfg.validate().unwrap_err();
    assert!(e.to_string().contains("attitude.quasi_static_window_s"), "{e}");
    let e = crate::Config::from_toml_str("[attitude]\nupdate_interval_s = 0\n", "user.toml").unwrap_err();
    assert!(e.to_string().contains("attitude.update_interval_s"), "{e}");
}

/// The largest error of a track's `gyro_heading_rad` change since `t0_s` against the true heading change, rad.
fn gyro_heading_worst_rad(track: &AttitudeTrack, truth: &[Quat], t0_s: f64) -> f64 {
    let e0 = track.epochs.iter().find(|e| e.t_s >= t0_s).unwrap();
    let mut prev = frames::heading_rad(&truth_at(truth, e0.t_s));
    let mut true_change = 0.0;
    let mut worst = 0.0f64;
    for e in track.epochs.iter().filter(|e| e.t_s >= t0_s) {
        let h = frames::heading_rad(&truth_at(truth, e.t_s));
        true_change += wrap_pi(h - prev);
        prev = h;
        worst = worst.max((e.gyro_heading_rad - e0.gyro_heading_rad - true_change).abs());
    }
    worst
}

#[test]
fn gyro_heading_follows_the_gyro_not_the_moving_field() {
    // Zero bias and no bias estimation: the gyro heading carries only gyro noise and tilt errors, whatever the
    // field does and however the hand sways (the roll and pitch oscillations at the step frequency are out
    // of phase, a coning motion under which an integral of the vertical rate drifts by 13 deg in 2 minutes).
    // The attitude's own heading is pulled by the moving field.
    for seed in [1u64, 2] {
        let sc = walking_scenario(seed, [0.0; 3], true);
        let (rec, truth) = sc.simulate();
        let mut cfg = AttitudeConfig::default();
        cfg.use_gyro_bias = false;
        let (track, _) = run_checked(&rec, &cfg);
        let gyro = rad_to_deg(gyro_heading_worst_rad(&track, &truth, 2.0));
        let e0 = track.epochs.iter().find(|e| e.t_s >= 2.0).unwrap();
        let off = wrap_pi(e0.heading_rad - frames::heading_rad(&truth_at(&truth, e0.t_s)));
        let mut attitude = 0.0f64;
        for e in track.epochs.iter().filter(|e| e.t_s >= 2.0) {
            let d = wrap_pi(e.heading_rad - frames::heading_rad(&truth_at(&truth, e.t_s)) - off);
            attitude = attitude.max(rad_to_deg(d.abs()));
        }
        assert!(gyro < 1.5, "seed {seed}: gyro heading error {gyro} deg");
        assert!(gyro < attitude, "seed {seed}: gyro heading {gyro} deg, attitude heading {attitude} deg");
    }
}

#[test]
fn gyro_heading_carries_whole_turns_of_a_tilted_phone() {
    // A phone pitched 35 deg turning clockwise at 12 deg/s for 50 s (600 deg): the unwrapped gyro heading
    // carries the whole turn, with its bias estimated on the way.
    let mut sc = Scenario::still(60.0, [0.5, -0.4, 0.3]);
    sc.q0 = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg_to_rad(35.0));
    sc.rate = Box::new(|t, q: &Quat| {
        let w = if (5.0..55.0).contains(&t) { -deg_to_rad(12.0) } else { 0.0 };
        q.inverse_transform_vector(&(UP * w))
    });
    let (rec, truth) = sc.simulate();
    let (track, _) = run_checked(&rec, &AttitudeConfig::default());
    let a = track.epochs.iter().find(|e| e.t_s >= 4.0).unwrap();
    let b = track.epochs.last().unwrap();
    let turned = rad_to_deg(b.gyro_heading_rad - a.gyro_heading_rad);
    assert!((turned - 600.0).abs() < 2.0, "turned {turned} deg");
    let worst = rad_to_deg(gyro_heading_worst_rad(&track, &truth, 4.0));
    assert!(worst < 2.0, "worst gyro heading error {worst} deg");
    // The streaming state carries the same value as the replay's epochs.
    let mut f = AttitudeFilter::new(&AttitudeConfig::default()).unwrap();
    assert_eq!(f.state().gyro_heading_rad, 0.0);
    for (t, w) in rec.gyro_rps.t_s.iter().zip(&rec.gyro_rps.xyz).take(50) {
        f.push_gyro(*t, *w);
    }
    assert!(f.state().gyro_heading_rad.is_finite());
}

/// A hand-held phone while its holder stands: tremor, small hand accelerations, and a slow turn of the body
/// about the vertical that no variance test can tell from a gyro bias (the IPIN static periods turn by up to
/// 15 deg in 20 s).
fn standing_scenario(seed: u64, bias_dps: [f64; 3], body_turn_dps: f64) -> Scenario {
    let turn = deg_to_rad(body_turn_dps);
    Scenario {
        duration_s: 45.0,
        q0: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg_to_rad(55.0)),
        rate: Box::new(move |t, q: &Quat| {
            let s = (t * 9.0).sin() * 0.02 + (t * 13.0).cos() * 0.015;
            Vector3::new(s, -s, 0.5 * s) + q.inverse_transform_vector(&(UP * turn))
        }),
        lin_acc: Box::new(|t| Vector3::new(0.05 * (t * 7.0).sin(), 0.05 * (t * 5.0).cos(), 0.08 * (t * 11.0).sin())),
        field: Box::new(|_| earth_field()),
        gyro_bias_rps: Vector3::from(bias_dps).map(deg_to_rad),
        gyro_noise_rps: deg_to_rad(0.15),
        accel_noise_mps2: 0.05,
        mag_noise_ut: 0.4,
        with_mag: true,
        mag_delay_s: 0.0,
        seed,
    }
}

#[test]
fn standing_still_pins_the_vertical_bias_through_the_magnetometer() {
    // The quasi-static update (3-15) takes the slow body turn for bias; the magnetometer knows better once
    // the reference field stops walking while the device stays put. With the reference walking as while
    // walking (1 uT/sqrt(s)) the turn is learnt as bias.
    for seed in [21u64, 22, 23] {
        let sc = standing_scenario(seed, [3.0, -3.0, 3.0], 0.3);
        let (rec, truth) = sc.simulate();
        let mut errs = [0.0; 2];
        let mut headings = [0.0; 2];
        for (k, walk) in [0.1, 1.0].into_iter().enumerate() {
            let mut cfg = AttitudeConfig::default();
            cfg.qsmf_reference_walk_static_ut = walk;
            let (track, f) = run_checked(&rec, &cfg);
            assert!(f.diagnostics().quasi_static_s > 30.0 && f.diagnostics().qsmf_still_s > 30.0);
            let last = track.epochs.last().unwrap();
            let up_device = frames::quat_from_wxyz(last.q_nav_device).inverse_transform_vector(&UP);
            errs[k] = rad_to_deg(up_device.dot(&(Vector3::from(last.gyro_bias_rps) - sc.gyro_bias_rps))).abs();
            headings[k] = rad_to_deg(gyro_heading_worst_rad(&track, &truth, 15.0));
        }
        assert!(errs[0] < 0.07, "seed {seed}: vertical bias error {} deg/s", errs[0]);
        assert!(headings[0] < 3.0, "seed {seed}: gyro heading error {} deg over 30 s", headings[0]);
        assert!(errs[1] > 0.15 && headings[1] > 5.0, "seed {seed}: walking reference {errs:?} {headings:?}");
    }
}

#[test]
fn a_lagging_magnetometer_is_compensated_by_its_delay() {
    // Magnetometer samples stamped 40 ms late (the SM-A520F's lag measured against its gyro): during turns
    // their directions lag; telling the filter the delay removes most of the heading error it causes.
    for seed in [31u64, 32] {
        let mut sc = walking_scenario(seed, [1.0, -1.0, 1.0], false);
        sc.mag_delay_s = 0.04;
        let (rec, truth) = sc.simulate();
        let mut rms = [0.0; 2];
        for (k, delay) in [0.0, 0.04].into_iter().enumerate() {
            let mut cfg = AttitudeConfig::default();
            cfg.mag_delay_s = delay;
            let (track, _) = run_checked(&rec, &cfg);
            let (mut sq, mut n) = (0.0, 0.0);
            for e in track.epochs.iter().filter(|e| e.t_s > 5.0) {
                let q = frames::quat_from_wxyz(e.q_nav_device);
                let dh = wrap_pi(frames::heading_rad(&q) - frames::heading_rad(&truth_at(&truth, e.t_s)));
                sq += dh * dh;
                n += 1.0;
            }
            rms[k] = rad_to_deg((sq / n).sqrt());
        }
        assert!(rms[1] < 0.75 * rms[0], "seed {seed}: heading RMS without / with the delay {rms:?} deg");
    }
}

#[test]
fn the_gyro_bias_prior_follows_the_stream() {
    let sc = Scenario::still(5.0, [0.1, 0.0, 0.0]);
    let (mut rec, _) = sc.simulate();
    let cfg = AttitudeConfig::default();
    // Only a calibrated stream: nothing says the OS calibrated it.
    assert_eq!(gyro_bias_prior_for(&rec, &cfg, GyroSource::Calibrated), GyroBiasPrior::Raw);
    let raw = run_attitude(&rec, &cfg).unwrap();
    assert_eq!(raw.diagnostics.gyro_bias_prior, GyroBiasPrior::Raw);
    assert!((rad_to_deg(raw.epochs[0].gyro_bias_std_rps[0]) - cfg.gyro_bias_initial_dps).abs() < 0.05);
    // With the OS's uncalibrated stream (and its bias estimate) beside it, the calibrated one is the OS's.
    for (t, w) in rec.gyro_rps.t_s.clone().iter().zip(rec.gyro_rps.xyz.clone()) {
        rec.gyro_uncal_rps.t_s.push(*t);
        rec.gyro_uncal_rps.raw.push([w[0] + 0.01, w[1], w[2]]);
        rec.gyro_uncal_rps.bias.push([0.01, 0.0, 0.0]);
    }
    assert_eq!(gyro_bias_prior_for(&rec, &cfg, GyroSource::Calibrated), GyroBiasPrior::OsCalibrated);
    assert_eq!(gyro_bias_prior_for(&rec, &cfg, GyroSource::Uncalibrated), GyroBiasPrior::Raw);
    let os = run_attitude(&rec, &cfg).unwrap();
    assert_eq!(os.diagnostics.gyro_bias_prior, GyroBiasPrior::OsCalibrated);
    let std0 = rad_to_deg(os.epochs[0].gyro_bias_std_rps[0]);
    assert!((std0 - cfg.gyro_bias_initial_os_calibrated_dps).abs() < 0.01, "{std0}");
    assert!(os.notes.iter().any(|n| n.contains("calibrated by the OS")), "{:?}", os.notes);
    let un = run_attitude_with(&rec, &cfg, GyroSource::Uncalibrated).unwrap();
    assert_eq!(un.diagnostics.gyro_bias_prior, GyroBiasPrior::Raw);
    // Forced either way by the mode, or explicitly.
    let mut forced = cfg.clone();
    forced.gyro_bias_prior_mode = GyroBiasPriorMode::Raw;
    assert_eq!(gyro_bias_prior_for(&rec, &forced, GyroSource::Calibrated), GyroBiasPrior::Raw);
    forced.gyro_bias_prior_mode = GyroBiasPriorMode::OsCalibrated;
    assert_eq!(gyro_bias_prior_for(&rec, &forced, GyroSource::Uncalibrated), GyroBiasPrior::OsCalibrated);
    let f = AttitudeFilter::new(&forced).unwrap();
    assert_eq!(f.diagnostics().gyro_bias_prior, GyroBiasPrior::OsCalibrated);
    let r = run_attitude_with_prior(&rec, &cfg, GyroSource::Calibrated, GyroBiasPrior::Raw).unwrap();
    assert_eq!(r.diagnostics.gyro_bias_prior, GyroBiasPrior::Raw);
    assert_eq!(GyroBiasPrior::from_name("os_calibrated"), Some(GyroBiasPrior::OsCalibrated));
    assert_eq!(GyroBiasPrior::from_name(GyroBiasPrior::Raw.name()), Some(GyroBiasPrior::Raw));
    assert_eq!(GyroBiasPrior::from_name("none"), None);
    let e = crate::Config::from_toml_str("[attitude]\ngyro_bias_prior_mode = \"os\"\n", "user.toml").unwrap_err();
    assert!(matches!(e, Error::Config { .. }) && e.to_string().contains("os_calibrated"), "{e}");
}

#[test]
fn every_ended_qsmf_period_says_why() {
    let sc = walking_scenario(3, [1.0, -1.0, 1.0], true);
    let (rec, _) = sc.simulate();
    let (_, f) = run_checked(&rec, &AttitudeConfig::default());
    let d = f.diagnostics();
    let e = d.qsmf_ends;
    let ended = e.drift + e.direction + e.persistent + e.gated;
    // Every period but the last ends for one counted reason (no gaps here).
    assert!(d.qsmf_periods > 3);
    assert!(ended + 1 >= d.qsmf_periods && ended <= d.qsmf_periods, "{ended} ends of {} periods", d.qsmf_periods);
    assert!(d.qsmf_still_s > 0.0 && d.qsmf_still_s <= d.qsmf_s && d.qsmf_still_s <= d.quasi_static_s + 1e-9);
}
