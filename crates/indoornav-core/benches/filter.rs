//! Cost of the position-tracking filter's two operations: one step prediction and one position-fix update
//! (plain and adaptive). Run with `cargo bench -p indoornav-core --bench filter`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use indoornav_core::filter::{FilterInit, PositionFilter, PositionFix};
use indoornav_core::trajectory::FixSource;
use indoornav_core::Config;

fn bench_filter(c: &mut Criterion) {
    let cfg = Config::default().filter;
    let init = FilterInit::pose(0.0, 0.0, 0.0, 0.3, 0);

    c.bench_function("filter/predict_step", |b| {
        let mut f = PositionFilter::new(&init, &cfg).unwrap();
        let mut t = 0.0;
        b.iter(|| {
            t += 0.5;
            f.predict_step(black_box(t), black_box(0.7), black_box(0.01)).unwrap();
        })
    });

    // Each update starts from the same predicted state so the cost does not drift with the covariance.
    let mut base = PositionFilter::new(&init, &cfg).unwrap();
    for k in 0..50 {
        base.predict_step(0.5 * (k + 1) as f64, 0.7, 0.01).unwrap();
    }
    let [e, n] = base.position_m();
    let fix = PositionFix::isotropic(FixSource::Wifi, base.t_s(), e + 2.0, n - 1.0, 5.0);

    c.bench_function("filter/update_position", |b| {
        b.iter_batched_ref(
            || base.clone(),
            |f| black_box(f.update_position(black_box(&fix))),
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("filter/update_position_adaptive", |b| {
        b.iter_batched_ref(
            || base.clone(),
            |f| black_box(f.update_position_adaptive(black_box(&fix))),
            criterion::BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench_filter);
criterion_main!(benches);
