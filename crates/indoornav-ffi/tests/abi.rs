//! The C ABI called as a C program calls it (through the exported functions): a replay through the log
//! stream equals the batch replay bit for bit; handles, arguments, versions and threads behave as the
//! header says.

use std::ffi::{c_char, CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use indoornav_core::fusion::synthetic::{corridor_loop, SyntheticBuilding, WalkSpec};
use indoornav_core::fusion::{condition, run_with_output, Init, PreparedMap, Strategy};
use indoornav_core::trajectory::Epoch;
use indoornav_core::Config;
use indoornav_ffi::*;

/// A fresh directory under the system's temporary directory.
fn temp_dir(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "indoornav-ffi-{}-{}-{name}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn c(s: &str) -> CString {
    CString::new(s).unwrap()
}

fn c_path(p: &Path) -> CString {
    c(p.to_str().unwrap())
}

fn last_error() -> String {
    // SAFETY: the library returns a NUL-terminated string valid until the next failed call on this thread.
    unsafe { CStr::from_ptr(indoornav_last_error_message()) }.to_string_lossy().into_owned()
}

/// A synthetic building's map as a site-map file and one walk as a canonical log directory.
struct Fixture {
    dir: PathBuf,
    map_path: PathBuf,
    log_path: PathBuf,
    building: SyntheticBuilding,
}

impl Fixture {
    fn new() -> Fixture {
        let building = SyntheticBuilding::generate(3);
        let dir = temp_dir("fixture");
        let map_path = dir.join("site.db");
        indoornav_io::write_site_map(&map_path, &building.map).unwrap();
        let walk = building.walk(&corridor_loop()[..4], &WalkSpec::default());
        let log_path = dir.join("walk");
        indoornav_io::write_canonical(&walk.recording, &log_path).unwrap();
        Fixture { dir, map_path, log_path, building }
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn open_map(path: &Path) -> *mut indoornav_site_map {
    let mut map = null_mut();
    // SAFETY: valid string and out pointer.
    let s = unsafe { indoornav_site_map_open(c_path(path).as_ptr(), &mut map) };
    assert_eq!(s, INDOORNAV_OK, "{}", last_error());
    map
}

fn open_log(path: &Path) -> *mut indoornav_log {
    let mut log = null_mut();
    // SAFETY: valid string and out pointer; NULL config.
    let s = unsafe { indoornav_log_open(c_path(path).as_ptr(), null(), &mut log) };
    assert_eq!(s, INDOORNAV_OK, "{}", last_error());
    log
}

fn new_engine(
    map: *mut indoornav_site_map,
    strategy: &str,
    start: Option<&indoornav_start_pose>,
) -> *mut indoornav_engine {
    let mut e = null_mut();
    let start = start.map_or(null(), |p| p as *const _);
    // SAFETY: valid strings, pose and out pointer.
    let s = unsafe { indoornav_engine_new(map, c(strategy).as_ptr(), null(), start, &mut e) };
    assert_eq!(s, INDOORNAV_OK, "{}", last_error());
    e
}

fn start_pose(log: *mut indoornav_log) -> indoornav_start_pose {
    let mut p: indoornav_start_pose = unsafe { std::mem::zeroed() };
    p.struct_size = std::mem::size_of::<indoornav_start_pose>() as u32;
    // SAFETY: a struct with its size set.
    assert_eq!(unsafe { indoornav_log_start_pose(log, &mut p) }, INDOORNAV_OK, "{}", last_error());
    p
}

fn log_info(log: *mut indoornav_log) -> indoornav_log_info {
    // SAFETY: all-zero is a valid value of this plain struct (NULL pointers, zero numbers).
    let mut info: indoornav_log_info = unsafe { std::mem::zeroed() };
    info.struct_size = std::mem::size_of::<indoornav_log_info>() as u32;
    // SAFETY: a struct with its size set.
    assert_eq!(unsafe { indoornav_log_get_info(log, &mut info) }, INDOORNAV_OK, "{}", last_error());
    info
}

/// Pushes one log event as an app would; the status of the push.
fn push(engine: *mut indoornav_engine, ev: &indoornav_event) -> i32 {
    let v = ev.values;
    match ev.kind {
        INDOORNAV_EVENT_GYRO => indoornav_engine_push_gyro(engine, ev.t_s, v[0], v[1], v[2]),
        INDOORNAV_EVENT_ACCEL => indoornav_engine_push_accel(engine, ev.t_s, v[0], v[1], v[2]),
        INDOORNAV_EVENT_MAG => indoornav_engine_push_mag(engine, ev.t_s, v[0], v[1], v[2]),
        INDOORNAV_EVENT_PRESSURE => indoornav_engine_push_pressure(engine, ev.t_s, v[0]),
        // SAFETY: the log's entries stay valid while the log lives.
        INDOORNAV_EVENT_WIFI => unsafe {
            indoornav_engine_push_wifi(
                engine,
                ev.t_s,
                ev.wifi,
                ev.wifi_count,
                std::mem::size_of::<indoornav_wifi_entry>(),
            )
        },
        // SAFETY: the beacon id lives as long as the log.
        INDOORNAV_EVENT_BLE => unsafe { indoornav_engine_push_ble(engine, ev.t_s, ev.ble_id, v[0]) },
        k => panic!("unknown event kind {k}"),
    }
}

fn next_epoch(engine: *mut indoornav_engine) -> Option<indoornav_epoch> {
    // SAFETY: all-zero is a valid value of this plain struct.
    let mut e: indoornav_epoch = unsafe { std::mem::zeroed() };
    e.struct_size = std::mem::size_of::<indoornav_epoch>() as u32;
    // SAFETY: a struct with its size set.
    match unsafe { indoornav_engine_next_epoch(engine, &mut e) } {
        INDOORNAV_OK => Some(e),
        INDOORNAV_DONE => None,
        s => panic!("next_epoch: {s}: {}", last_error()),
    }
}

/// Replays the whole log into the engine, reading the epochs every `read_every` events.
fn replay(log: *mut indoornav_log, engine: *mut indoornav_engine, read_every: usize) -> Vec<indoornav_epoch> {
    let mut out = Vec::new();
    // SAFETY: all-zero is a valid value of this plain struct.
    let mut ev: indoornav_event = unsafe { std::mem::zeroed() };
    let mut n = 0;
    loop {
        ev.struct_size = std::mem::size_of::<indoornav_event>() as u32;
        // SAFETY: a struct with its size set.
        let s = unsafe { indoornav_log_next(log, &mut ev) };
        if s == INDOORNAV_DONE {
            break;
        }
        assert_eq!(s, INDOORNAV_OK, "{}", last_error());
        assert_eq!(push(engine, &ev), INDOORNAV_OK, "{}", last_error());
        n += 1;
        if n % read_every == 0 {
            out.extend(std::iter::from_fn(|| next_epoch(engine)));
        }
    }
    assert_eq!(indoornav_engine_finish(engine), INDOORNAV_OK);
    out.extend(std::iter::from_fn(|| next_epoch(engine)));
    out
}

fn same(a: &indoornav_epoch, b: &Epoch) -> bool {
    let bits = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
    a.kind == indoornav_ffi_kind(b)
        && a.floor == b.floor
        && bits(a.t_s, b.t_s)
        && bits(a.x_m, b.x_m)
        && bits(a.y_m, b.y_m)
        && bits(a.heading_rad, b.heading_rad)
        && bits(a.cov_ee_m2, b.cov_xy_m2[0][0])
        && bits(a.cov_en_m2, b.cov_xy_m2[0][1])
        && bits(a.cov_nn_m2, b.cov_xy_m2[1][1])
}

fn indoornav_ffi_kind(e: &Epoch) -> i32 {
    use indoornav_core::trajectory::EpochKind;
    match e.kind {
        EpochKind::Start => INDOORNAV_EPOCH_START,
        EpochKind::Step => INDOORNAV_EPOCH_STEP,
        EpochKind::Wifi => INDOORNAV_EPOCH_WIFI,
        EpochKind::Mm => INDOORNAV_EPOCH_MM,
    }
}

#[test]
fn a_replay_through_the_c_abi_equals_the_batch_replay_bit_for_bit() {
    let fx = Fixture::new();
    let cfg = Config::default();
    let rec = indoornav_io::read_recording(&fx.log_path, &Default::default()).unwrap();
    let prepared = Arc::new(PreparedMap::new(&fx.building.map, &cfg).unwrap());
    // A known start (`--init truth`) and none (`--init none`: the Kalman strategies fit their start from WiFi
    // fixes, the particle filter `pf` starts at the first usable scan).
    let cases = [
        ("dr", true),
        ("dr+wifi+mm@dr+wifi", true),
        ("wifi", true),
        ("pf", true),
        ("dr+wifi+mm@dr+wifi", false),
        ("pf", false),
    ];
    for (strategy, known) in cases {
        let init = if known { Init::Truth } else { Init::Nothing };
        let batch = run_with_output(&prepared, &rec, Strategy::from_name(strategy).unwrap(), &cfg, &init, None)
            .unwrap()
            .trajectory;
        assert!(batch.epochs.len() > 20, "{strategy} (known start {known}): {} epochs", batch.epochs.len());
        for read_every in [1, 997] {
            let map = open_map(&fx.map_path);
            let log = open_log(&fx.log_path);
            let pose = known.then(|| start_pose(log));
            let engine = new_engine(map, strategy, pose.as_ref());
            assert_eq!(indoornav_engine_set_gyro_prior(engine, log_info(log).gyro_prior), INDOORNAV_OK);
            // The engine keeps what it needs from the map.
            assert_eq!(indoornav_site_map_free(map), INDOORNAV_OK);
            let got = replay(log, engine, read_every);
            assert_eq!(got.len(), batch.epochs.len(), "{strategy} (known start {known})");
            for (k, (a, b)) in got.iter().zip(&batch.epochs).enumerate() {
                assert!(same(a, b), "{strategy} (known start {known}), epoch {k}: {a:?} vs {b:?}");
            }
            assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);
            assert_eq!(indoornav_log_free(log), INDOORNAV_OK);
        }
    }
}

#[test]
fn the_estimate_says_what_it_is_based_on_and_the_diagnostics_count_since_the_last_call() {
    let fx = Fixture::new();
    let map = open_map(&fx.map_path);
    let log = open_log(&fx.log_path);
    let engine = new_engine(map, "dr+wifi+mm@dr+wifi", Some(&start_pose(log)));
    // SAFETY (this test): structs are zeroed plain data with their sizes set before each call.
    let mut est: indoornav_estimate = unsafe { std::mem::zeroed() };
    est.struct_size = std::mem::size_of::<indoornav_estimate>() as u32;
    assert_eq!(unsafe { indoornav_engine_estimate(engine, &mut est) }, INDOORNAV_DONE);
    assert_eq!(est.mode, INDOORNAV_MODE_NO_ESTIMATE);
    replay(log, engine, 500);
    est.struct_size = std::mem::size_of::<indoornav_estimate>() as u32;
    assert_eq!(unsafe { indoornav_engine_estimate(engine, &mut est) }, INDOORNAV_OK);
    assert_eq!(est.struct_size as usize, std::mem::size_of::<indoornav_estimate>());
    assert!(est.x_m.is_finite() && est.cov_ee_m2 > 0.0 && est.now_s >= est.t_s);
    assert!(est.mode == INDOORNAV_MODE_TRACKING || est.mode == INDOORNAV_MODE_DEAD_RECKONING);
    // Sources: a bit exactly when that source's last used fix is within 10 s of the newest event.
    let recent = |t: f64| t.is_finite() && est.now_s - t <= 10.0;
    assert_eq!(est.sources_used & INDOORNAV_SOURCE_WIFI != 0, recent(est.wifi_last_used_s));
    assert_eq!(est.sources_used & INDOORNAV_SOURCE_MM != 0, recent(est.mm_last_used_s));
    assert!(est.wifi_last_used_s.is_finite(), "the synthetic walk has usable WiFi");

    let mut d: indoornav_diagnostics = unsafe { std::mem::zeroed() };
    d.struct_size = std::mem::size_of::<indoornav_diagnostics>() as u32;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine, &mut d) }, INDOORNAV_OK);
    let info = log_info(log);
    let events = d.accel_events + d.gyro_events + d.mag_events + d.wifi_events + d.pressure_events + d.ble_events;
    assert_eq!(events, info.event_count);
    assert!(d.steps > 50 && d.wifi_used > 0 && d.wifi_used <= d.wifi_attempts);
    assert_eq!(d.start_kind, INDOORNAV_START_KNOWN_POSE);
    assert!(!d.wifi_last_reason.is_null());
    // A second call: nothing happened since.
    d.struct_size = std::mem::size_of::<indoornav_diagnostics>() as u32;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine, &mut d) }, INDOORNAV_OK);
    assert_eq!((d.accel_events, d.steps, d.wifi_attempts), (0, 0, 0));
    // Fixes come with a reason of static storage.
    let mut f: indoornav_fix = unsafe { std::mem::zeroed() };
    f.struct_size = std::mem::size_of::<indoornav_fix>() as u32;
    let mut reasons = std::collections::BTreeSet::new();
    while unsafe { indoornav_engine_next_fix(engine, &mut f) } == INDOORNAV_OK {
        reasons.insert(unsafe { CStr::from_ptr(f.reason) }.to_str().unwrap().to_string());
        f.struct_size = std::mem::size_of::<indoornav_fix>() as u32;
    }
    assert!(reasons.contains("used"), "{reasons:?}");
    // The JSON holds every diagnostic.
    let mut len = 0usize;
    assert_eq!(
        unsafe { indoornav_engine_diagnostics_json(engine, null_mut(), 0, &mut len) },
        INDOORNAV_ERR_BUFFER_TOO_SMALL
    );
    let mut buf = vec![0 as c_char; len + 1];
    assert_eq!(
        unsafe { indoornav_engine_diagnostics_json(engine, buf.as_mut_ptr(), buf.len(), &mut len) },
        INDOORNAV_OK
    );
    let json: serde_json::Value =
        serde_json::from_str(unsafe { CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap()).unwrap();
    assert!(json["wifi"]["used"].as_u64().unwrap() > 0);
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);
    assert_eq!(indoornav_log_free(log), INDOORNAV_OK);
    assert_eq!(indoornav_site_map_free(map), INDOORNAV_OK);
}

#[test]
fn the_particle_filter_starts_with_no_known_pose_and_says_so() {
    let fx = Fixture::new();
    let map = open_map(&fx.map_path);
    let log = open_log(&fx.log_path);
    let engine = new_engine(map, "pf", None);
    // SAFETY (this test): structs are zeroed plain data with their sizes set before each call.
    let mut d: indoornav_diagnostics = unsafe { std::mem::zeroed() };
    d.struct_size = std::mem::size_of::<indoornav_diagnostics>() as u32;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine, &mut d) }, INDOORNAV_OK);
    assert_eq!(d.start_kind, INDOORNAV_START_NONE);
    let epochs = replay(log, engine, 250);
    assert!(epochs.len() > 20 && epochs[0].kind == INDOORNAV_EPOCH_START);
    // The start came from a scan: no epoch before the first WiFi scan of the walk.
    d.struct_size = std::mem::size_of::<indoornav_diagnostics>() as u32;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine, &mut d) }, INDOORNAV_OK);
    assert_eq!(d.start_kind, INDOORNAV_START_WIFI);
    assert!(d.started_at_s.is_finite() && d.wifi_used > 0, "{:?}", (d.started_at_s, d.wifi_used));
    let mut est: indoornav_estimate = unsafe { std::mem::zeroed() };
    est.struct_size = std::mem::size_of::<indoornav_estimate>() as u32;
    assert_eq!(unsafe { indoornav_engine_estimate(engine, &mut est) }, INDOORNAV_OK);
    assert!(est.x_m.is_finite() && est.y_m.is_finite() && est.heading_rad.is_finite());
    // The cloud's spread: a covariance, positive on the diagonal and a valid 2x2 (det >= 0).
    assert!(est.cov_ee_m2 > 0.0 && est.cov_nn_m2 > 0.0);
    assert!(est.cov_ee_m2 * est.cov_nn_m2 >= est.cov_en_m2 * est.cov_en_m2);
    assert!(est.mode != INDOORNAV_MODE_NO_ESTIMATE);
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);
    assert_eq!(indoornav_log_free(log), INDOORNAV_OK);
    assert_eq!(indoornav_site_map_free(map), INDOORNAV_OK);
}

#[test]
fn misuse_is_an_error_code_with_a_message_never_a_crash() {
    let fx = Fixture::new();
    // A NULL handle.
    assert_eq!(indoornav_engine_push_accel(null_mut(), 0.0, 0.0, 0.0, 9.8), INDOORNAV_ERR_NULL_HANDLE);
    assert!(last_error().contains("NULL"), "{}", last_error());
    assert_eq!(indoornav_engine_flush(null_mut()), INDOORNAV_ERR_NULL_HANDLE);
    // Freeing NULL is fine.
    assert_eq!(indoornav_engine_free(null_mut()), INDOORNAV_OK);
    assert_eq!(indoornav_site_map_free(null_mut()), INDOORNAV_OK);
    // A freed handle, and freeing twice.
    let engine = new_engine(null_mut(), "dr", Some(&dr_start()));
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);
    assert_eq!(indoornav_engine_push_gyro(engine, 0.0, 0.0, 0.0, 0.0), INDOORNAV_ERR_INVALID_HANDLE);
    assert!(last_error().contains("not a live handle"), "{}", last_error());
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_ERR_INVALID_HANDLE);
    // A handle never issued, and a handle of another kind.
    let bogus = std::ptr::without_provenance_mut::<indoornav_engine>(0xdead_beef);
    assert_eq!(indoornav_engine_finish(bogus), INDOORNAV_ERR_INVALID_HANDLE);
    let map = open_map(&fx.map_path);
    assert_eq!(indoornav_engine_flush(map.cast()), INDOORNAV_ERR_INVALID_HANDLE);
    assert!(last_error().contains("a site map, not an engine"), "{}", last_error());
    assert_eq!(indoornav_log_free(map.cast()), INDOORNAV_ERR_INVALID_HANDLE);

    // Values that are not finite: refused, counted, the engine goes on.
    let engine = new_engine(map, "dr+wifi", None);
    assert_eq!(indoornav_engine_push_accel(engine, f64::NAN, 0.0, 0.0, 9.8), INDOORNAV_ERR_INVALID_ARGUMENT);
    assert!(last_error().contains("t_s = NaN"), "{}", last_error());
    assert_eq!(indoornav_engine_push_gyro(engine, 1.0, 0.0, f64::INFINITY, 0.0), INDOORNAV_ERR_INVALID_ARGUMENT);
    assert_eq!(indoornav_engine_push_pressure(engine, 1.0, f64::NAN), INDOORNAV_ERR_INVALID_ARGUMENT);
    let bssid = c("aa:bb:cc:dd:ee:ff");
    let entries = [indoornav_wifi_entry { bssid: bssid.as_ptr(), rss_dbm: f64::NAN, frequency_mhz: 0.0, t_s: 1.0 }];
    let size = std::mem::size_of::<indoornav_wifi_entry>();
    // SAFETY: valid entries.
    assert_eq!(
        unsafe { indoornav_engine_push_wifi(engine, 1.0, entries.as_ptr(), 1, size) },
        INDOORNAV_ERR_INVALID_ARGUMENT
    );
    assert!(last_error().contains("entry 0: rss_dbm = NaN"), "{}", last_error());
    let no_bssid = [indoornav_wifi_entry { bssid: null(), rss_dbm: -60.0, frequency_mhz: 0.0, t_s: 1.0 }];
    // SAFETY: valid entries (a NULL BSSID is the misuse under test).
    assert_eq!(
        unsafe { indoornav_engine_push_wifi(engine, 1.0, no_bssid.as_ptr(), 1, size) },
        INDOORNAV_ERR_INVALID_ARGUMENT
    );
    // SAFETY: NULL entries with a count is the misuse under test; entry_size too small likewise.
    assert_eq!(unsafe { indoornav_engine_push_wifi(engine, 1.0, null(), 3, size) }, INDOORNAV_ERR_INVALID_ARGUMENT);
    assert_eq!(
        unsafe { indoornav_engine_push_wifi(engine, 1.0, entries.as_ptr(), 1, 8) },
        INDOORNAV_ERR_INVALID_ARGUMENT
    );
    // An empty scan is a scan.
    assert_eq!(unsafe { indoornav_engine_push_wifi(engine, 1.0, null(), 0, size) }, INDOORNAV_OK);

    // Events out of order: within the reorder window they are put right; older ones are dropped.
    assert_eq!(indoornav_engine_push_accel(engine, 10.0, 0.0, 0.0, 9.8), INDOORNAV_OK);
    assert_eq!(indoornav_engine_push_accel(engine, 9.5, 0.0, 0.0, 9.8), INDOORNAV_OK);
    assert_eq!(indoornav_engine_push_accel(engine, 20.0, 0.0, 0.0, 9.8), INDOORNAV_OK);
    assert_eq!(indoornav_engine_push_accel(engine, 12.0, 0.0, 0.0, 9.8), INDOORNAV_OK);
    // 20 s released everything up to 19 s: an event at 8 s can no longer be put in its place.
    assert_eq!(indoornav_engine_push_accel(engine, 8.0, 0.0, 0.0, 9.8), INDOORNAV_ERR_OUT_OF_ORDER);
    assert!(last_error().contains("t_s = 8"), "{}", last_error());
    // SAFETY: a zeroed plain struct with its size set.
    let mut d: indoornav_diagnostics = unsafe { std::mem::zeroed() };
    d.struct_size = std::mem::size_of::<indoornav_diagnostics>() as u32;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine, &mut d) }, INDOORNAV_OK);
    assert_eq!((d.refused_events, d.late_events, d.reordered_events), (7, 1, 2));

    // A struct_size that is too small, a NULL output.
    d.struct_size = 4;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine, &mut d) }, INDOORNAV_ERR_INVALID_ARGUMENT);
    assert!(last_error().contains("struct_size"), "{}", last_error());
    assert_eq!(unsafe { indoornav_engine_estimate(engine, null_mut()) }, INDOORNAV_ERR_INVALID_ARGUMENT);

    // A finished engine takes no events; finishing twice is fine.
    assert_eq!(indoornav_engine_finish(engine), INDOORNAV_OK);
    assert_eq!(indoornav_engine_finish(engine), INDOORNAV_OK);
    assert_eq!(indoornav_engine_push_mag(engine, 30.0, 1.0, 2.0, 3.0), INDOORNAV_ERR_FINISHED);
    assert_eq!(indoornav_engine_set_gyro_prior(engine, INDOORNAV_GYRO_RAW), INDOORNAV_ERR_FINISHED);
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);

    // The gyro prior only before the first event, and only a known kind.
    let engine = new_engine(map, "dr+wifi", None);
    assert_eq!(indoornav_engine_set_gyro_prior(engine, 7), INDOORNAV_ERR_INVALID_ARGUMENT);
    assert_eq!(indoornav_engine_push_gyro(engine, 0.0, 0.0, 0.0, 0.0), INDOORNAV_OK);
    assert_eq!(indoornav_engine_set_gyro_prior(engine, INDOORNAV_GYRO_OS_CALIBRATED), INDOORNAV_ERR_INVALID_ARGUMENT);
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);
    assert_eq!(indoornav_site_map_free(map), INDOORNAV_OK);
}

fn dr_start() -> indoornav_start_pose {
    indoornav_start_pose {
        struct_size: std::mem::size_of::<indoornav_start_pose>() as u32,
        floor: 0,
        t_s: 1.0,
        x_m: 0.0,
        y_m: 0.0,
        heading_rad: 0.0,
        position_sigma_m: f64::NAN,
        heading_sigma_rad: f64::NAN,
    }
}

/// The status and message of creating an engine.
fn engine_new_status(map: *mut indoornav_site_map, strategy: &str, config: Option<&str>) -> (i32, String) {
    let mut e = null_mut();
    let config = config.map(c);
    // SAFETY: valid strings and out pointer.
    let s = unsafe {
        indoornav_engine_new(map, c(strategy).as_ptr(), config.as_ref().map_or(null(), |t| t.as_ptr()), null(), &mut e)
    };
    assert!(s != INDOORNAV_OK || !e.is_null());
    if s == INDOORNAV_OK {
        indoornav_engine_free(e);
    } else {
        assert!(e.is_null(), "a failed constructor leaves NULL");
    }
    (s, last_error())
}

#[test]
fn wrong_files_configurations_and_names_are_errors_that_say_why() {
    let fx = Fixture::new();
    let mut map = null_mut();
    // A missing map file, a text file, a log given as a map, a directory.
    let missing = fx.dir.join("nope.db");
    assert_eq!(unsafe { indoornav_site_map_open(c_path(&missing).as_ptr(), &mut map) }, INDOORNAV_ERR_IO);
    assert!(last_error().contains("nope.db"), "{}", last_error());
    let text = fx.dir.join("text.db");
    std::fs::write(&text, "kind,t_s\n").unwrap();
    assert_eq!(unsafe { indoornav_site_map_open(c_path(&text).as_ptr(), &mut map) }, INDOORNAV_ERR_FORMAT);
    assert!(last_error().contains("not an indoornav site map"), "{}", last_error());
    let log_file = std::fs::read_dir(&fx.log_path).unwrap().next().unwrap().unwrap().path();
    assert_eq!(unsafe { indoornav_site_map_open(c_path(&log_file).as_ptr(), &mut map) }, INDOORNAV_ERR_FORMAT);
    assert_eq!(unsafe { indoornav_site_map_open(c_path(&fx.dir).as_ptr(), &mut map) }, INDOORNAV_ERR_IO);
    assert_eq!(unsafe { indoornav_site_map_open(null(), &mut map) }, INDOORNAV_ERR_INVALID_ARGUMENT);
    assert_eq!(
        unsafe { indoornav_site_map_open(c_path(&fx.map_path).as_ptr(), null_mut()) },
        INDOORNAV_ERR_INVALID_ARGUMENT
    );
    assert!(map.is_null());
    // Bytes: garbage, nothing, and a real map.
    let junk = b"SQLite format 3\0 but then nothing";
    assert_eq!(unsafe { indoornav_site_map_open_bytes(junk.as_ptr(), junk.len(), &mut map) }, INDOORNAV_ERR_FORMAT);
    assert_eq!(unsafe { indoornav_site_map_open_bytes(null(), 0, &mut map) }, INDOORNAV_ERR_FORMAT);
    let bytes = std::fs::read(&fx.map_path).unwrap();
    assert_eq!(unsafe { indoornav_site_map_open_bytes(bytes.as_ptr(), bytes.len(), &mut map) }, INDOORNAV_OK);
    // SAFETY: a zeroed plain struct with its size set.
    let mut info: indoornav_site_map_info = unsafe { std::mem::zeroed() };
    info.struct_size = std::mem::size_of::<indoornav_site_map_info>() as u32;
    assert_eq!(unsafe { indoornav_site_map_get_info(map, &mut info) }, INDOORNAV_OK);
    assert_eq!(info.wifi_rp_count as usize, fx.building.map.wifi_rps.len());
    assert_eq!(info.ap_count as usize, fx.building.map.aps.len());

    // Strategies and configurations.
    let (s, m) = engine_new_status(map, "dr+magic", None);
    assert_eq!(s, INDOORNAV_ERR_UNKNOWN_STRATEGY);
    assert!(m.contains("dr+wifi+mm@dr+wifi"), "{m}");
    let (s, m) = engine_new_status(map, "dr+wifi", Some("[fusion]\nwifi_gate_m = -3\n"));
    assert_eq!(s, INDOORNAV_ERR_CONFIG);
    assert!(m.contains("fusion.wifi_gate_m"), "{m}");
    let (s, m) = engine_new_status(map, "dr+wifi", Some("[fusion]\nno_such_key = 1\n"));
    assert_eq!(s, INDOORNAV_ERR_CONFIG, "{m}");
    assert_eq!(engine_new_status(map, "dr+wifi", Some("not toml [")).0, INDOORNAV_ERR_CONFIG);
    assert_eq!(engine_new_status(map, "dr+wifi", Some("[fusion]\nwifi_gate_m = 20.0\n")).0, INDOORNAV_OK);
    // The map handle prepares itself again for another [particle] (or [wifi], [magnetic]) section.
    let (s, m) = engine_new_status(map, "pf", Some("[particle]\nparticles_count = 300\n"));
    assert_eq!(s, INDOORNAV_OK, "{m}");
    assert_eq!(engine_new_status(map, "pf", None).0, INDOORNAV_OK);
    // A WiFi strategy without a map.
    assert_eq!(engine_new_status(null_mut(), "wifi", None).0, INDOORNAV_ERR_INSUFFICIENT_DATA);
    // A start that is not finite.
    let mut bad = dr_start();
    bad.x_m = f64::NAN;
    let mut e = null_mut();
    assert_eq!(
        unsafe { indoornav_engine_new(map, c("dr").as_ptr(), null(), &bad, &mut e) },
        INDOORNAV_ERR_INVALID_ARGUMENT
    );
    assert_eq!(indoornav_site_map_free(map), INDOORNAV_OK);

    // Logs: missing, malformed (the message names the file and the line), a site map given as a log.
    let mut log = null_mut();
    assert_eq!(unsafe { indoornav_log_open(c_path(&missing).as_ptr(), null(), &mut log) }, INDOORNAV_ERR_IO);
    let bad_log = fx.dir.join("bad.txt");
    let mut text = String::from("ACCE;0.0542;65093.5471;-1.01514;8.26000;6.21535;3\n");
    text.push_str("GYRO;0.0536;65093.5461;-0.78496;zero;0.09835;3\n");
    std::fs::write(&bad_log, text).unwrap();
    let s = unsafe { indoornav_log_open(c_path(&bad_log).as_ptr(), null(), &mut log) };
    assert_eq!(s, INDOORNAV_ERR_FORMAT, "{}", last_error());
    assert!(last_error().contains("bad.txt:2"), "{}", last_error());
    assert_eq!(unsafe { indoornav_log_open(c_path(&fx.map_path).as_ptr(), null(), &mut log) }, INDOORNAV_ERR_FORMAT);
    assert!(log.is_null());
}

#[test]
fn the_constants_and_versions_are_the_engines() {
    assert_eq!(indoornav_abi_version(), INDOORNAV_ABI_VERSION);
    let v = unsafe { CStr::from_ptr(indoornav_version()) }.to_str().unwrap();
    assert_eq!(v, env!("CARGO_PKG_VERSION"));
    let pairs = [
        (INDOORNAV_CONDITION_NOT_ALIGNED, condition::NOT_ALIGNED),
        (INDOORNAV_CONDITION_NOT_STARTED, condition::NOT_STARTED),
        (INDOORNAV_CONDITION_NO_WIFI_SCANS, condition::NO_WIFI_SCANS),
        (INDOORNAV_CONDITION_WIFI_REJECTED, condition::WIFI_REJECTED),
        (INDOORNAV_CONDITION_MAG_SATURATED, condition::MAG_SATURATED),
        (INDOORNAV_CONDITION_MAG_MISSING, condition::MAG_MISSING),
        (INDOORNAV_CONDITION_MM_REJECTED, condition::MM_REJECTED),
        (INDOORNAV_CONDITION_OUTSIDE_MAP, condition::OUTSIDE_MAP),
        (INDOORNAV_CONDITION_INERTIAL_STALE, condition::INERTIAL_STALE),
        (INDOORNAV_CONDITION_SENSOR_GAP, condition::SENSOR_GAP),
    ];
    for (ours, core) in pairs {
        assert_eq!(ours, core);
    }
    assert_eq!(pairs.len(), condition::NAMES.len());
    let names: Vec<String> = (0..)
        .map(|i: usize| indoornav_strategy_name(i))
        .take_while(|p| !p.is_null())
        .map(|p| unsafe { CStr::from_ptr(p) }.to_str().unwrap().to_string())
        .collect();
    assert_eq!(names, Strategy::ALL.iter().map(|s| s.name()).collect::<Vec<_>>());
    for code in [INDOORNAV_OK, INDOORNAV_ERR_NULL_HANDLE, INDOORNAV_ERR_FOREIGN_MAP, INDOORNAV_ERR_PANIC] {
        assert!(unsafe { CStr::from_ptr(indoornav_status_name(code)) }.to_str().unwrap().starts_with("INDOORNAV_"));
    }
}

#[test]
fn an_older_caller_gets_the_fields_it_knows_and_nothing_past_its_struct() {
    let engine = new_engine(null_mut(), "dr", Some(&dr_start()));
    // A caller whose estimate struct ended after `floor` (a shorter, hypothetical older version) is refused,
    // since that is below the first version; a caller with a longer struct gets ours and the count.
    #[repr(C)]
    struct Longer {
        est: indoornav_estimate,
        future: [u8; 16],
    }
    // SAFETY: plain data, zeroed; then the size is set.
    let mut l: Longer = unsafe { std::mem::zeroed() };
    l.future = [0xAB; 16];
    l.est.struct_size = std::mem::size_of::<Longer>() as u32;
    // SAFETY: the struct is as long as it says.
    assert_eq!(unsafe { indoornav_engine_estimate(engine, &mut l.est) }, INDOORNAV_DONE);
    assert_eq!(l.est.struct_size as usize, std::mem::size_of::<indoornav_estimate>());
    assert_eq!(l.future, [0xAB; 16], "nothing written past our struct");
    let mut short: indoornav_estimate = unsafe { std::mem::zeroed() };
    short.struct_size = 16;
    assert_eq!(unsafe { indoornav_engine_estimate(engine, &mut short) }, INDOORNAV_ERR_INVALID_ARGUMENT);
    assert_eq!(indoornav_engine_free(engine), INDOORNAV_OK);
}

#[test]
fn engines_run_on_many_threads_and_one_engine_may_move_between_threads() {
    let fx = Fixture::new();
    let map = open_map(&fx.map_path) as usize;
    let run = |map: usize| {
        let log = open_log(&fx.log_path);
        let engine = new_engine(map as *mut _, "dr+wifi", Some(&start_pose(log)));
        let epochs = replay(log, engine, 300);
        indoornav_engine_free(engine);
        indoornav_log_free(log);
        epochs.iter().map(|e| (e.x_m.to_bits(), e.y_m.to_bits())).collect::<Vec<_>>()
    };
    let alone = run(map);
    let together: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..3).map(|_| s.spawn(|| run(map))).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for t in together {
        assert_eq!(t, alone);
    }
    // One engine pushed from two threads in turn (the handle's lock serialises them).
    let engine = new_engine(map as *mut _, "dr", Some(&dr_start())) as usize;
    std::thread::scope(|s| {
        for k in 0..2 {
            s.spawn(move || {
                for i in 0..500 {
                    let t = 1.0 + (2 * i + k) as f64 * 0.01;
                    let status = indoornav_engine_push_accel(engine as *mut _, t, 0.0, 0.0, 9.81);
                    assert!(status == INDOORNAV_OK || status == INDOORNAV_ERR_OUT_OF_ORDER, "{status}");
                }
            });
        }
    });
    let mut d: indoornav_diagnostics = unsafe { std::mem::zeroed() };
    d.struct_size = std::mem::size_of::<indoornav_diagnostics>() as u32;
    assert_eq!(unsafe { indoornav_engine_diagnostics(engine as *mut _, &mut d) }, INDOORNAV_OK);
    assert_eq!(d.accel_events + d.refused_events, 1000);
    assert_eq!(indoornav_engine_free(engine as *mut _), INDOORNAV_OK);
    assert_eq!(indoornav_site_map_free(map as *mut _), INDOORNAV_OK);
    // The message of a failure belongs to the thread that failed.
    assert_eq!(indoornav_log_rewind(null_mut()), INDOORNAV_ERR_NULL_HANDLE);
    let mine = last_error();
    std::thread::spawn(|| {
        assert_eq!(last_error(), "");
        assert_eq!(indoornav_engine_free(std::ptr::without_provenance_mut(0x5_0000)), INDOORNAV_ERR_INVALID_HANDLE);
    })
    .join()
    .unwrap();
    assert_eq!(last_error(), mine);
}
