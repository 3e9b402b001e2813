//! The readers on the real recordings in `../shared/data` (skipped with a message when absent).

mod common;

use std::path::{Path, PathBuf};

use common::shared_data;

use indoornav_io::{list_logs, read_recording, write_canonical, ReadOptions, SourceFormat};

fn ilc_dir(root: &Path) -> PathBuf {
    root.join("ilc2020-site2-F2/data/site2/F2/path_data_files")
}

fn ipin_dir(root: &Path) -> PathBuf {
    root.join("ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)")
}

#[test]
fn every_shared_walk_reads_in_strict_mode() {
    let Some(root) = shared_data() else { return };
    let ilc = list_logs(&root.join("ilc2020-site2-F2")).unwrap();
    assert_eq!(ilc.len(), 43);
    let ipin = list_logs(&root.join("ipin2023-floor0")).unwrap();
    assert_eq!(ipin.len(), 20);
    let opts = ReadOptions::default();
    let (mut scans, mut truth) = (0, 0);
    for p in ilc.iter().chain(&ipin) {
        let r = read_recording(p, &opts).unwrap_or_else(|e| panic!("{e}"));
        assert!(r.stats.skipped.is_empty() && r.stats.unknown_types.is_empty(), "{p:?}: {:?}", r.stats);
        // The plausibility checks find nothing in a real log (docs/formats/plausibility.md).
        assert!(r.stats.plausibility.is_empty(), "{p:?}: {:?}", r.stats.plausibility);
        assert!(r.accel_mps2.len() > 400 && !r.truth.is_empty() && !r.wifi.is_empty(), "{p:?}");
        scans += r.wifi.len();
        truth += r.truth.len();
    }
    // 599 ILC scans + 1,396 IPIN scans; 308 waypoints + 280 landmarks (the datasets' PROVENANCE figures).
    assert_eq!(scans, 599 + 1396);
    assert_eq!(truth, 308 + 280);
}

#[test]
fn golden_ilc_walk() {
    let Some(root) = shared_data() else { return };
    let p = ilc_dir(&root).join("5dd36cb827889b0006b768d8.txt");
    let r = read_recording(&p, &ReadOptions::default()).unwrap();
    assert_eq!(r.meta.source_format, SourceFormat::Ilc2020);
    assert_eq!(r.meta.device, "OPPO PBCM10");
    assert_eq!(r.meta.floor, "F2");
    assert_eq!(r.meta.start_unix_ns, 1_574_135_867_970_000_000);
    assert_eq!(r.accel_mps2.t_s.first(), Some(&0.13));
    eprintln!(
        "accel {} first {:?} last {:?}; wifi {} truth {} ooo {} stale {} dup {}",
        r.accel_mps2.len(),
        r.accel_mps2.t_s.first(),
        r.accel_mps2.t_s.last(),
        r.wifi.len(),
        r.truth.len(),
        r.stats.out_of_order,
        r.stats.stale_wifi,
        r.stats.duplicate_wifi
    );
    let plan = r.meta.floor_plan.as_ref().unwrap();
    assert!((plan.width_m - 236.71181213998395).abs() < 1e-12 && (plan.height_m - 219.74676479990106).abs() < 1e-12);
    assert!(plan.image_path.ends_with("floor_image.png"));
    assert!(r.truth.iter().all(|p| p.floor == 1));
    assert_eq!(r.truth[0].x_m, 32.436775);
}

#[test]
fn golden_ipin_walk() {
    let Some(root) = shared_data() else { return };
    let p = ipin_dir(&root).join("IPIN2023_T3_TrainingTrial01_repetition01.txt");
    let r = read_recording(&p, &ReadOptions::default()).unwrap();
    assert_eq!(r.meta.source_format, SourceFormat::Ipin);
    assert_eq!(r.meta.device, "samsung SM-A520F");
    assert!(r.meta.frame.description.contains("calib_mapa_Nuremberg.cal"), "{}", r.meta.frame.description);
    assert_eq!(r.meta.frame.origin_lat_deg, Some(49.46115181));
    eprintln!(
        "accel {} first {:?} last {:?}; gyro {} wifi {} truth {} ooo {} truth0 {:?}",
        r.accel_mps2.len(),
        r.accel_mps2.t_s.first(),
        r.accel_mps2.t_s.last(),
        r.gyro_rps.len(),
        r.wifi.len(),
        r.truth.len(),
        r.stats.out_of_order,
        r.truth[0]
    );
}

#[test]
fn canonical_round_trip_is_identical_on_real_files() {
    let Some(root) = shared_data() else { return };
    let tmp = std::env::temp_dir().join(format!("indoornav-io-rt-{}", std::process::id()));
    for (k, p) in [
        ilc_dir(&root).join("5dd36cb827889b0006b768d8.txt"),
        ipin_dir(&root).join("IPIN2023_T3_TrainingTrial04_repetition03.txt"),
    ]
    .iter()
    .enumerate()
    {
        let r = read_recording(p, &ReadOptions::default()).unwrap();
        let dir = tmp.join(format!("rec{k}"));
        write_canonical(&r, &dir).unwrap();
        let back = read_recording(&dir, &ReadOptions::default()).unwrap();
        assert_eq!(back, r, "{p:?}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
