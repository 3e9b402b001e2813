//! Replay speed of the fusion engine and the cost of one event, on the seeded synthetic building
//! (`fusion::synthetic`: a 280 m loop, 50 Hz IMU and magnetometer, a WiFi scan every 2 s, a 60 m x 40 m map).
//! Throughput counts recording seconds, so criterion's "elem/s" is the real-time factor. After the groups the
//! bench prints the per-event cost distribution (p50, p99, max) of structure 2, each event timed on its own.
//! Real-data figures (the longest IPIN walk, peak memory): `scripts/bench_fusion.py`.
//! Run with `cargo bench -p indoornav-core --bench fusion`.

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use indoornav_core::fusion::synthetic::{corridor_loop, SyntheticBuilding, WalkSpec};
use indoornav_core::fusion::{run, truth_start_pose, Engine, Init, PreparedMap, Strategy};
use indoornav_core::Config;

fn bench_fusion(c: &mut Criterion) {
    let building = SyntheticBuilding::generate(3);
    let cfg = Config::default();
    let walk = building.walk(&corridor_loop(), &WalkSpec::default());
    let rec = walk.recording;
    let duration_s = rec.accel_mps2.t_s.last().copied().unwrap_or(1.0);

    let mut g = c.benchmark_group("fusion/prepare_map");
    g.sample_size(10);
    g.bench_function("synthetic", |b| b.iter(|| black_box(PreparedMap::new(&building.map, &cfg).unwrap())));
    g.finish();

    let map = Arc::new(PreparedMap::new(&building.map, &cfg).unwrap());
    let mut g = c.benchmark_group("fusion/replay");
    g.sample_size(10);
    g.throughput(Throughput::Elements(duration_s.round() as u64));
    for s in [Strategy::Dr, Strategy::DrWifi, Strategy::MmAtDrWifi, Strategy::Structure1, Strategy::Structure2] {
        g.bench_function(s.name(), |b| b.iter(|| black_box(run(&map, &rec, s, &cfg, &Init::Truth, None).unwrap())));
    }
    g.finish();

    // Per-event cost of structure 2: every event pushed and timed alone.
    let pose = truth_start_pose(&rec, &cfg, None).unwrap().pose;
    let mut events: Vec<(f64, u8, [f64; 3], usize)> = Vec::new();
    for (t, v) in rec.gyro_rps.t_s.iter().zip(&rec.gyro_rps.xyz) {
        events.push((*t, 0, *v, 0));
    }
    for (t, v) in rec.accel_mps2.t_s.iter().zip(&rec.accel_mps2.xyz) {
        events.push((*t, 1, *v, 0));
    }
    for (t, v) in rec.mag_ut.t_s.iter().zip(&rec.mag_ut.xyz) {
        events.push((*t, 2, *v, 0));
    }
    for (k, s) in rec.wifi.iter().enumerate() {
        events.push((s.t_s, 3, [0.0; 3], k));
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let ap_of = map.index_names(&rec.bssids);
    let scans: Vec<Vec<(u32, f64)>> =
        rec.wifi.iter().map(|s| s.obs.iter().map(|o| (ap_of[o.ap as usize], o.rss_dbm)).collect()).collect();
    let mut costs_ns: Vec<u128> = Vec::with_capacity(events.len() * 3);
    for _ in 0..3 {
        let mut e = Engine::new(map.clone(), Strategy::Structure2, &cfg, Some(pose), None).unwrap();
        for ev in &events {
            let t0 = Instant::now();
            match ev.1 {
                0 => e.push_gyro(ev.0, ev.2),
                1 => e.push_accel(ev.0, ev.2),
                2 => e.push_mag(ev.0, ev.2),
                _ => e.push_wifi(ev.0, &scans[ev.3]),
            }
            costs_ns.push(t0.elapsed().as_nanos());
        }
        black_box(e.finish());
    }
    costs_ns.sort_unstable();
    let q = |p: f64| costs_ns[((costs_ns.len() - 1) as f64 * p) as usize] as f64 / 1000.0;
    println!(
        "fusion/event_cost structure 2 ({} events x 3): p50 {:.2} us, p99 {:.2} us, p99.9 {:.1} us, max {:.1} us",
        events.len(),
        q(0.5),
        q(0.99),
        q(0.999),
        q(1.0)
    );
}

criterion_group!(benches, bench_fusion);
criterion_main!(benches);
