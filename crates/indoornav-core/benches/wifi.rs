//! Cost per scan of every WiFi method on a synthetic map the size of Microsoft site2/F2 (about 600
//! scans, 2,000 APs over 237 x 220 m, a few hundred APs heard per scan), plus the pieces: building the
//! index, the differential distance in explicit-pair form (the cost trade-off of 5-13), a dense
//! brute-force distance pass (what a dense-matrix KNN does), AP localization.
//!
//! `cargo bench -p indoornav-core --bench wifi`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use indoornav_core::config::Config;
use indoornav_core::wifi::knn::differential_distance_explicit;
use indoornav_core::wifi::synthetic::{SyntheticParams, SyntheticSite};
use indoornav_core::wifi::{localize_radio_map_aps, ProfileLink, RadioMap, WifiConfig, WifiLocator, WifiMethod};

fn site2_like() -> SyntheticSite {
    SyntheticSite::generate(SyntheticParams {
        seed: 2020,
        width_m: 237.0,
        height_m: 220.0,
        floors: 1,
        aps_per_floor: 2000,
        rp_spacing_m: 9.2,
        detection_dbm: -86.0,
        integer_rss: true,
        ..SyntheticParams::default()
    })
}

fn bench(c: &mut Criterion) {
    let mut site = site2_like();
    let cfg = Config::default();
    let mut wcfg: WifiConfig = cfg.wifi.clone();
    wcfg.use_history_check = false;
    // One scan per fix: the benchmarked scans come from random places, averaging them would double the APs.
    wcfg.average_scans_count = 1;
    let heard: f64 = site.rps.iter().map(|r| r.rss.len() as f64).sum::<f64>() / site.rps.len() as f64;
    eprintln!("synthetic site2/F2: {} RPs, {} APs, {heard:.0} APs heard per scan", site.rps.len(), site.aps.len());
    let mut map = RadioMap::new(site.ap_names.clone(), &site.rps, &wcfg).unwrap();
    let scans: Vec<Vec<(u32, f64)>> = (0..64)
        .map(|_| {
            let (x, y, f) = site.random_place();
            site.scan_at(x, y, f)
        })
        .collect();

    c.bench_function("radio_map_build", |b| {
        b.iter(|| RadioMap::new(site.ap_names.clone(), black_box(&site.rps), &wcfg).unwrap())
    });

    // The scans benchmarked must give real fixes, not early refusals.
    {
        let mut loc = WifiLocator::new(&wcfg, WifiMethod::Knn).unwrap();
        let ok =
            scans.iter().enumerate().filter(|(i, s)| loc.locate(&map, *i as f64, s, &[]).position.is_some()).count();
        eprintln!("KNN fixes with a position: {ok} of {}", scans.len());
        assert!(ok > scans.len() / 2);
    }
    let mut group = c.benchmark_group("per_scan");
    for (name, method, diff_cap) in [
        ("wifi", WifiMethod::Knn, 0),
        ("wifi-diff", WifiMethod::Diff, 0),
        ("wifi-diff-strongest-20", WifiMethod::Diff, 20),
    ] {
        let mut c2 = wcfg.clone();
        c2.diff_max_aps_count = diff_cap;
        let mut loc = WifiLocator::new(&c2, method).unwrap();
        let (mut i, mut t) = (0, 0.0);
        group.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % scans.len();
                t += 2.0;
                loc.locate(&map, t, black_box(&scans[i]), &[])
            })
        });
    }
    // Profile: each scan with three earlier scans 2, 4, 6 m back.
    {
        let mut loc = WifiLocator::new(&wcfg, WifiMethod::Profile).unwrap();
        let mut t = 0.0;
        let mut i = 0;
        for s in &scans[..3] {
            t += 2.0;
            loc.locate(&map, t, s, &[]);
        }
        group.bench_function("wifi-profile", |b| {
            b.iter(|| {
                i = (i + 1) % scans.len();
                t += 2.0;
                let links = [
                    ProfileLink { t_s: t - 2.0, dx_m: 2.0, dy_m: 0.0 },
                    ProfileLink { t_s: t - 4.0, dx_m: 4.0, dy_m: 0.0 },
                    ProfileLink { t_s: t - 6.0, dx_m: 6.0, dy_m: 0.0 },
                ];
                loc.locate(&map, t, black_box(&scans[i]), &links)
            })
        });
    }
    group.finish();

    c.bench_function("ap_localization_all_aps", |b| {
        b.iter(|| {
            let mut m = map.clone();
            localize_radio_map_aps(&mut m, &cfg.aps)
        })
    });
    let fits = localize_radio_map_aps(&mut map, &cfg.aps);
    eprintln!("AP models: {} of {}", fits.iter().filter(|f| f.flag.name() == "ok").count(), fits.len());
    {
        let mut loc = WifiLocator::new(&wcfg, WifiMethod::Trilat).unwrap();
        let (mut i, mut t) = (0, 0.0);
        c.bench_function("per_scan/wifi-trilat", |b| {
            b.iter(|| {
                i = (i + 1) % scans.len();
                t += 2.0;
                loc.locate(&map, t, black_box(&scans[i]), &[])
            })
        });
    }

    // The references: a dense brute-force pass over (RPs x all APs), and explicit AP pairs.
    let n_aps = site.aps.len();
    let dense: Vec<f64> = site
        .rps
        .iter()
        .flat_map(|rp| {
            let mut row = vec![wcfg.missing_rss_dbm; n_aps];
            for &(a, r) in &rp.rss {
                if r >= wcfg.min_rss_dbm {
                    row[a as usize] = r;
                }
            }
            row
        })
        .collect();
    let mut q = vec![wcfg.missing_rss_dbm; n_aps];
    for &(a, r) in &scans[0] {
        if r >= wcfg.min_rss_dbm {
            q[a as usize] = r;
        }
    }
    c.bench_function("reference/dense_distances_one_scan", |b| {
        b.iter(|| {
            let mut best = f64::INFINITY;
            for row in dense.chunks_exact(n_aps) {
                let d: f64 = row.iter().zip(black_box(&q)).map(|(a, b)| (a - b) * (a - b)).sum();
                best = best.min(d);
            }
            best
        })
    });
    for n in [20usize, 50] {
        let mut strongest: Vec<(u32, f64)> = scans[0].iter().copied().filter(|e| e.1 >= wcfg.min_rss_dbm).collect();
        strongest.sort_by(|a, b| b.1.total_cmp(&a.1));
        strongest.truncate(n);
        c.bench_function(&format!("reference/diff_explicit_pairs_strongest_{n}_one_scan"), |b| {
            b.iter(|| {
                site.rps
                    .iter()
                    .map(|rp| differential_distance_explicit(black_box(&strongest), &rp.rss, -100.0, true))
                    .fold(f64::INFINITY, f64::min)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
