//! Issue 18, defect 1, on real data: one accelerometer sample of 1e5 m/s^2 used to stop step detection for
//! the rest of a walk (an 87-minute walk gave 17 steps instead of 8,599). Here the accelerometer streams of the
//! real walks are laid end to end, each shifted to start 2 s after the previous one ends, until they make an
//! 87-minute walk; the step count with one injected spike (or one shock) must stay within 1 % of the clean
//! count.

use std::path::{Path, PathBuf};

use indoornav_core::pdr::detect_steps;
use indoornav_core::recording::Vec3Series;
use indoornav_core::Config;
use indoornav_io::{list_logs, read_recording, ReadOptions};

const LONG_WALK_S: f64 = 87.0 * 60.0;

/// A fault put into an accelerometer stream.
type Inject<'a> = dyn Fn(&mut Vec3Series) + 'a;

/// The accelerometer streams of every log under `dirs`, end to end (repeated in order until `LONG_WALK_S`).
fn long_walk(dirs: &[PathBuf]) -> Vec3Series {
    let mut streams = Vec::new();
    for d in dirs {
        for log in list_logs(d).unwrap() {
            let r = read_recording(&log, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
            streams.push(r.accel_mps2);
        }
    }
    assert!(!streams.is_empty());
    let mut out = Vec3Series::default();
    let mut offset = 0.0;
    'fill: loop {
        for s in &streams {
            let t0 = s.t_s[0];
            for (t, v) in s.t_s.iter().zip(&s.xyz) {
                out.push(offset + t - t0, *v);
            }
            offset = out.t_s.last().unwrap() + 2.0;
            if offset >= LONG_WALK_S {
                break 'fill;
            }
        }
    }
    out
}

fn check_long_walk(acc: &Vec3Series) {
    let cfg = Config::default().pdr;
    let (clean, clean_stats) = detect_steps(acc, &cfg);
    assert!(clean.len() > 5000, "{} steps over {:.0} s", clean.len(), acc.t_s.last().unwrap());
    assert_eq!((clean_stats.implausible_samples, clean_stats.swing_resets), (0, 0), "{clean_stats:?}");
    let at_10s = acc.t_s.iter().position(|t| *t >= 10.0).unwrap();
    let shock = |a: &mut Vec3Series| {
        for x in a.xyz.iter_mut().skip(at_10s).take(10) {
            x[2] += 150.0;
        }
    };
    let cases: [(&str, &Inject<'_>); 3] = [
        ("one sample of 1e5 m/s^2", &|a| a.xyz[at_10s][2] = 1e5),
        ("one sample of 150 m/s^2", &|a| a.xyz[at_10s][2] = 150.0),
        ("0.2 s at 15 g", &shock),
    ];
    for (what, inject) in cases {
        let mut faulty = acc.clone();
        inject(&mut faulty);
        let (steps, stats) = detect_steps(&faulty, &cfg);
        let diff = (steps.len() as f64 - clean.len() as f64).abs();
        eprintln!("{what}: {} steps, clean {}: {stats:?}", steps.len(), clean.len());
        assert!(diff <= 0.01 * clean.len() as f64, "{what}: {} steps, clean {}", steps.len(), clean.len());
        assert!(steps.last().unwrap().t_s > acc.t_s.last().unwrap() - 60.0, "{what}: the steps stop early");
    }
}

#[test]
fn one_spike_on_an_87_minute_walk_of_the_shipped_sample() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
    check_long_walk(&long_walk(&[data.join("ilc2020-site2-F2"), data.join("ipin2023-floor0")]));
}

#[test]
fn one_spike_on_an_87_minute_walk_of_the_shared_data() {
    let root = match std::env::var_os("INDOORNAV_SHARED_DATA") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    if !root.is_dir() {
        eprintln!("skipping: shared real data not found at {} (set INDOORNAV_SHARED_DATA)", root.display());
        return;
    }
    // The IPIN level-0 walks and the Microsoft site-2 F2 walks: 89 minutes, cut at 87.
    check_long_walk(&long_walk(&[root.join("ipin2023-floor0"), root.join("ilc2020-site2-F2")]));
}
