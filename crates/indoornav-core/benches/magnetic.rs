//! Magnetic matching and DTW benchmarks (one core).
//!
//! The map is a synthetic floor the size of the Microsoft site2/F2 survey (225 m x 200 m, corridors every
//! 25 m, about 1.5 km of survey walks, about 15,000 RPs at 0.1 m); the measured profile is 10 steps of
//! 0.7 m (71 points) with a 5 % step-length error. Goals (DESIGN.md): one match inside a 15 m circle under
//! 1 ms, one over the whole floor under 50 ms.
//!
//! Run: `cargo bench -p indoornav-core --bench magnetic` (add `-- --quick` for a short run). The candidate
//! counts of each case are printed once before its timings. On Linux the times are the benchmark thread's
//! CPU time (`CLOCK_THREAD_CPUTIME_ID`), so other processes sharing the machine do not inflate them;
//! elsewhere they are wall-clock times.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;

use indoornav_core::dtw::{dtw_cost_with, DtwOptions, DtwQuery, DtwScratch, Pruning};
use indoornav_core::magnetic::synthetic::{
    corridor_site, walk_route, CorridorLayout, Rng, SyntheticField, WalkSettings,
};
use indoornav_core::magnetic::{MagIndex, MagMatcher, MagneticConfig, MeasuredProfile, SearchArea};

struct Fixture {
    index: MagIndex,
    profile: MeasuredProfile,
    end_xy: [f64; 2],
    cfg: MagneticConfig,
}

fn fixture() -> Fixture {
    let layout = CorridorLayout::site2_like();
    let site = corridor_site(2020, &layout, SyntheticField::random(42, 6.0, 2.0, 20.0));
    let cfg = MagneticConfig { use_level1: false, ..MagneticConfig::default() };
    let index = MagIndex::build(&site.map, &cfg).expect("synthetic map is valid");
    let mut rng = Rng::new(5);
    let route = site.routes.iter().find(|r| r.length_m() > 30.0).expect("a long route");
    let settings = WalkSettings { dr_scale: 1.05, ..WalkSettings::default() };
    let walk = walk_route(&site.field, route, 12.0, 19.0, &settings, &mut rng);
    let profile = walk.profile(&cfg).expect("valid walk");
    eprintln!(
        "map: {} RPs in {} paths -> {} points in {} segments; profile {} points ({} m)",
        site.map.mag_rp_count(),
        site.map.mag_paths.len(),
        index.point_count(),
        index.segments().len(),
        profile.len(),
        profile.length_m()
    );
    Fixture { index, profile, end_xy: walk.end_xy, cfg }
}

fn report(name: &str, f: &Fixture, area: &SearchArea, pruning: Pruning) {
    let mut m = MagMatcher::new(&f.cfg).expect("valid config");
    m.set_pruning(pruning);
    let r = m.match_profile(&f.index, &f.profile, area).expect("valid input");
    let s = r.stats;
    let err = r.position_m.map(|p| ((p[0] - f.end_xy[0]).powi(2) + (p[1] - f.end_xy[1]).powi(2)).sqrt());
    eprintln!(
        "{name}: {} points in area, {} candidate profiles (end x direction x length), {} don't fit; \
         pruned LB_Kim {}, LB_Keogh {}, abandoned {}, full DTW {}; error {:?} m",
        s.points_in_area,
        s.profiles_considered,
        s.profiles_not_fitting,
        s.pruned_kim,
        s.pruned_keogh,
        s.abandoned,
        s.dtw_completed,
        err
    );
}

/// CPU time of the calling thread, nanoseconds.
#[cfg(target_os = "linux")]
fn thread_cpu_ns() -> u64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec through a valid pointer; 64-bit Linux layout.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(not(target_os = "linux"))]
fn thread_cpu_ns() -> u64 {
    use std::sync::OnceLock;
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed().as_nanos() as u64
}

/// Criterion measurement of the thread's CPU time (nanoseconds, formatted like wall time).
struct ThreadCpu;

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_cpu_ns().saturating_sub(start)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

fn bench_matching(c: &mut Criterion<ThreadCpu>) {
    let f = fixture();
    // A WiFi-like fix 5 m from the truth.
    let circle = SearchArea::circle(f.end_xy[0] + 3.0, f.end_xy[1] + 4.0, 15.0);
    let whole = SearchArea::whole();
    let variants = [
        ("all", Pruning::ALL),
        ("no_lower_bounds", Pruning { lb_kim: false, lb_keogh: false, early_abandon: true }),
        ("no_early_abandon", Pruning { lb_kim: true, lb_keogh: true, early_abandon: false }),
        ("lb_kim_only", Pruning { lb_kim: true, lb_keogh: false, early_abandon: false }),
        ("plain", Pruning::NONE),
    ];
    let mut g = c.benchmark_group("match_circle_15m");
    for (name, pruning) in variants {
        report(&format!("circle/{name}"), &f, &circle, pruning);
        let mut m = MagMatcher::new(&f.cfg).expect("valid config");
        m.set_pruning(pruning);
        g.bench_function(name, |b| b.iter(|| m.match_profile(&f.index, black_box(&f.profile), &circle)));
    }
    g.finish();

    let mut g = c.benchmark_group("match_whole_floor");
    g.sample_size(10);
    for (name, pruning) in variants {
        report(&format!("whole/{name}"), &f, &whole, pruning);
        let mut m = MagMatcher::new(&f.cfg).expect("valid config");
        m.set_pruning(pruning);
        g.bench_function(name, |b| b.iter(|| m.match_profile(&f.index, black_box(&f.profile), &whole)));
    }
    // What the band buys: no band (every cell), and one candidate length instead of three.
    let no_band = MagneticConfig { dtw_band_ratio: 1.0, ..f.cfg.clone() };
    let one_length = MagneticConfig { candidate_length_count: 1, ..f.cfg.clone() };
    for (name, cfg) in [("no_band", no_band), ("one_length", one_length)] {
        let ff = Fixture { cfg, ..fixture_like(&f) };
        report(&format!("whole/{name}"), &ff, &whole, Pruning::ALL);
        let mut m = MagMatcher::new(&ff.cfg).expect("valid config");
        g.bench_function(name, |b| b.iter(|| m.match_profile(&ff.index, black_box(&ff.profile), &whole)));
    }
    g.finish();
}

fn fixture_like(f: &Fixture) -> Fixture {
    Fixture { index: f.index.clone(), profile: f.profile.clone(), end_xy: f.end_xy, cfg: f.cfg.clone() }
}

fn bench_dtw(c: &mut Criterion<ThreadCpu>) {
    // One measured-size pair, 3 features: 71 x 78 points, band 8.
    let mut rng = Rng::new(1);
    let a: Vec<f64> = (0..71 * 3).map(|_| rng.normal()).collect();
    let b: Vec<f64> = (0..78 * 3).map(|_| rng.normal()).collect();
    let mut g = c.benchmark_group("dtw_pair_71x78x3");
    let mut scratch = DtwScratch::default();
    for (name, band) in [("band_8", Some(8)), ("no_band", None)] {
        let opts = DtwOptions { band, abandon_above: f64::INFINITY };
        g.bench_function(name, |bn| bn.iter(|| dtw_cost_with(black_box(&a), black_box(&b), 3, &opts, &mut scratch)));
    }
    let mut q = DtwQuery::new();
    q.prepare(&a, 3, 78, Some(8));
    g.bench_function("query_band_8", |bn| bn.iter(|| q.cost(black_box(&b), &[0.0; 3], f64::INFINITY)));
    g.bench_function("prepare_query_band_8", |bn| {
        bn.iter_batched(DtwQuery::new, |mut q| q.prepare(black_box(&a), 3, 78, Some(8)), BatchSize::SmallInput)
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = bench_matching, bench_dtw
}
criterion_main!(benches);
