//! Throughput of the attitude filter: IMU samples per second on one core (goal: at least one million).
//!
//! The input is a synthetic 120 s walk with the rates of a typical phone log (gyro 100 Hz, accelerometer and
//! magnetometer 50 Hz), hand motion, turns, linear accelerations and a field that moves now and then, so the
//! filter runs every update it would run on real data. Throughput counts every pushed sample (gyro,
//! accelerometer and magnetometer). `scripts/bench_attitude.py` compares with x-io Fusion in the same run.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use indoornav_core::attitude::{run_attitude, AttitudeConfig, AttitudeFilter};
use indoornav_core::recording::Recording;
use nalgebra::{UnitQuaternion, Vector3};

fn synthetic_walk(duration_s: f64) -> Recording {
    let mut rec = Recording::default();
    let dt = 0.001;
    let n = (duration_s / dt) as usize;
    let mut q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.6);
    let field = |t: f64| {
        let a = ((t / 8.0).floor() * 0.7).sin() * 0.5;
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a).transform_vector(&Vector3::new(0.0, 21.0, -43.0))
    };
    let bias = Vector3::new(0.05, -0.05, 0.05);
    let w_step = std::f64::consts::TAU * 1.9;
    let mut noise = 0x2545_F491_4F6C_DD1Du64;
    let mut jitter = || {
        noise ^= noise << 13;
        noise ^= noise >> 7;
        noise ^= noise << 17;
        (noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for i in 0..=n {
        let t = i as f64 * dt;
        let turn = if (t % 15.0) > 8.0 && (t % 15.0) < 11.0 { 0.5 } else { 0.0 };
        let w = Vector3::new(0.35 * (w_step * t).cos(), 0.25 * (w_step * t).sin(), 0.15 * (0.5 * w_step * t).cos())
            + q.inverse_transform_vector(&Vector3::new(0.0, 0.0, turn));
        if i % 10 == 0 {
            let m = w + bias + Vector3::new(jitter(), jitter(), jitter()) * 0.005;
            rec.gyro_rps.push(t, m.into());
        }
        if i % 20 == 3 {
            let f_n =
                Vector3::new(0.6 * (w_step * t).sin(), 0.9 * (w_step * t).cos(), 9.806 + 1.8 * (w_step * t).sin());
            let f = q.inverse_transform_vector(&f_n) + Vector3::new(jitter(), jitter(), jitter()) * 0.05;
            rec.accel_mps2.push(t, f.into());
        }
        if i % 20 == 7 {
            let m = q.inverse_transform_vector(&field(t)) + Vector3::new(jitter(), jitter(), jitter()) * 0.5;
            rec.mag_ut.push(t, m.into());
        }
        q *= UnitQuaternion::from_scaled_axis(w * dt);
    }
    rec
}

fn samples(rec: &Recording) -> u64 {
    (rec.gyro_rps.len() + rec.accel_mps2.len() + rec.mag_ut.len()) as u64
}

/// The streaming path alone: the three streams pushed in time order, state read every 10 ms.
fn push_all(rec: &Recording, cfg: &AttitudeConfig) -> f64 {
    let mut f = AttitudeFilter::new(cfg).expect("valid config");
    let (g, a, m) = (&rec.gyro_rps, &rec.accel_mps2, &rec.mag_ut);
    let (mut j, mut k) = (0, 0);
    let mut acc = 0.0;
    for i in 0..g.len() {
        let t = g.t_s[i];
        while j < a.len() && a.t_s[j] < t {
            f.push_accel(a.t_s[j], a.xyz[j]);
            j += 1;
        }
        while k < m.len() && m.t_s[k] < t {
            f.push_mag(m.t_s[k], m.xyz[k]);
            k += 1;
        }
        f.push_gyro(t, g.xyz[i]);
        acc += f.state().heading_rad;
    }
    acc
}

fn bench(c: &mut Criterion) {
    let rec = synthetic_walk(120.0);
    let cfg = AttitudeConfig::default();
    let mut full = cfg.clone();
    full.use_accel_bias = true;
    full.use_gyro_scale = true;
    full.use_accel_scale = true;
    let mut fast = cfg.clone();
    fast.update_interval_s = 0.1;
    let mut group = c.benchmark_group("attitude");
    group.throughput(Throughput::Elements(samples(&rec)));
    group.sample_size(20);
    group.bench_function("replay_default_15_states", |b| b.iter(|| run_attitude(black_box(&rec), &cfg).unwrap()));
    group.bench_function("streaming_default_15_states", |b| b.iter(|| push_all(black_box(&rec), &cfg)));
    group.bench_function("replay_all_options_24_states", |b| b.iter(|| run_attitude(black_box(&rec), &full).unwrap()));
    group.bench_function("replay_update_interval_0.1s", |b| b.iter(|| run_attitude(black_box(&rec), &fast).unwrap()));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
