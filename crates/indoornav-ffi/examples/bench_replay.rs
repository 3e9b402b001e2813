//! The Rust side of `scripts/bench_ffi.sh`: the same replay as `examples/c/bench.c`, in Rust on the engine
//! directly (Engine::new, the recording's events pushed, drained every 1000 events, finish), and
//! `fusion::run_with_output` (what `indoornav locate` runs, the known start included), REPEATS times each;
//! prints the fastest and the median CPU time of one replay (the process's CPU clock, as the C side).
//!
//! `cargo run --release -p indoornav-ffi --example bench_replay -- SITE.db LOG STRATEGY REPEATS`

use std::path::Path;
use std::sync::Arc;

/// The process's CPU time, seconds (Linux `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`, as examples/c/bench.c).
fn cpu_s() -> f64 {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, t: *mut Timespec) -> i32;
    }
    const CLOCK_PROCESS_CPUTIME_ID: i32 = 2;
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid timespec (two 64-bit fields on the 64-bit Linux targets this bench runs on).
    unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    t.sec as f64 + 1e-9 * t.nsec as f64
}

use indoornav_core::fusion::{
    gyro_prior, push_event, run_with_output, truth_start_pose, Engine, Init, PreparedMap, RecordingEvents, Strategy,
};
use indoornav_core::Config;

fn timed(repeats: usize, mut f: impl FnMut() -> usize) -> (f64, f64, usize) {
    let n = f();
    let mut t: Vec<f64> = (0..repeats)
        .map(|_| {
            let t0 = cpu_s();
            std::hint::black_box(f());
            cpu_s() - t0
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[0] * 1e3, t[t.len() / 2] * 1e3, n)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 5 {
        eprintln!("usage: bench_replay SITE.db LOG STRATEGY REPEATS");
        std::process::exit(2);
    }
    let repeats: usize = args[4].parse().unwrap_or(1).max(1);
    let cfg = Config::default();
    let site = indoornav_io::read_site_map(Path::new(&args[1])).expect("site map");
    let map = Arc::new(PreparedMap::new(&site, &cfg).expect("prepared map"));
    let rec = indoornav_io::read_recording(Path::new(&args[2]), &Default::default()).expect("log");
    let strategy = Strategy::from_name(&args[3]).expect("strategy");
    let pose = truth_start_pose(&rec, &cfg, None).expect("start pose").pose;
    let prior = gyro_prior(&rec, &cfg);

    let stream = || {
        let mut e = Engine::new(map.clone(), strategy, &cfg, Some(pose), None).unwrap();
        e.set_gyro_bias_prior(prior).unwrap();
        let ap_of = map.index_names(&rec.bssids);
        let mut scan = Vec::new();
        let mut epochs = 0;
        for (k, (t, ev)) in RecordingEvents::new(&rec).enumerate() {
            push_event(&mut e, t, &ev, &ap_of, &mut scan);
            if (k + 1) % 1000 == 0 {
                epochs += e.drain().epochs.len();
            }
        }
        epochs + e.finish().0.epochs.len()
    };
    let (min, median, epochs) = timed(repeats, stream);
    println!("rust_stream strategy={} epochs={epochs} min_ms={min:.3} median_ms={median:.3}", args[3]);
    let batch = || run_with_output(&map, &rec, strategy, &cfg, &Init::Truth, None).unwrap().trajectory.epochs.len();
    let (min, median, epochs) = timed(repeats, batch);
    println!("rust_run_with_output strategy={} epochs={epochs} min_ms={min:.3} median_ms={median:.3}", args[3]);
    let (min, median, _) = timed(repeats, || truth_start_pose(&rec, &cfg, None).map(|_| 1).unwrap());
    println!("rust_truth_start_pose min_ms={min:.3} median_ms={median:.3}");
}
