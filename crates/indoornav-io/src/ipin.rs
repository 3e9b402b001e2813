//! IPIN competition / GetSensorData logfiles (see `docs/formats/ipin.md`).
//!
//! Semicolon-separated text; `%` lines are the header. Every record has the app's timestamp (one clock for
//! all records, seconds from the log start); inertial records also carry the sensor's own timestamp, which
//! spaces the samples accurately. Inertial streams are timed by the sensor clock and moved onto the app
//! clock by one offset per stream, so all streams share one time axis.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use indoornav_core::recording::{
    BleObs, Metadata, QuatSeries, ReadStats, Recording, ScalarSeries, SiteFrame, SourceFormat, TruthPoint, Vec3Series,
    WifiObs, WifiScan,
};

use indoornav_core::plausibility::ValueLimits;

use crate::checks::{self, both, count_gaps, earliest, judge_times, judge_values, retain_mask, tally};
use crate::error::ReadError;
use crate::geo::LocalTangentPlane;
use crate::ilc::rotation_vector_to_quat;
use crate::source::{bump, for_each_line, num, shown, sort_by_time, LineError, Policy, TypeCounter};
use crate::ReadOptions;

/// Record types of GetSensorData that are recognised but not kept.
const IGNORED: &[&str] = &["LIGH", "SOUN", "PROX", "GNSS", "HUMI", "TEMP", "BLUE", "RFID", "IMUX", "IMUL", "IMUI"];

/// The sensor-timed streams.
const INERTIAL: [&str; 5] = ["ACCE", "GYRO", "MAGN", "AHRS", "PRES"];

/// Every kept record type with its stream name in the reader statistics; the first five are INERTIAL.
const STREAMS: [(&str, &str); 8] = [
    ("ACCE", "accel"),
    ("GYRO", "gyro"),
    ("MAGN", "mag"),
    ("AHRS", "orientation"),
    ("PRES", "pressure"),
    ("WIFI", "wifi"),
    ("BLE4", "ble"),
    ("POSI", "truth"),
];

/// How many directories above the log are searched for a `.cal` georeference.
const CAL_SEARCH_LEVELS: usize = 3;
/// How deep below each of those directories the search goes.
const CAL_SEARCH_DEPTH: usize = 4;
/// At most this many directory entries are looked at in the whole search (keeps it cheap anywhere).
const CAL_SEARCH_BUDGET: usize = 5000;

/// Timestamps beyond this magnitude (about 300 years in seconds) are rejected as out of range, so that no
/// later arithmetic on them can overflow.
const MAX_ABS_TIME_S: f64 = 1e10;

/// A finite timestamp within range.
fn time(s: &str, field: &dyn Fn() -> String) -> Result<f64, LineError> {
    let t = num(s, field)?;
    if t.abs() > MAX_ABS_TIME_S {
        return Err(LineError::new(field(), format!("{} is out of range for a timestamp", shown(s)), "out_of_range"));
    }
    Ok(t)
}

/// One inertial sample on both clocks.
struct Inertial<V> {
    app_s: f64,
    sensor_s: f64,
    value: V,
}

/// A WiFi row: MAC, SSID, RSS (dBm), frequency (MHz).
type WifiRow<'a> = (&'a str, String, f64, f64);
/// A landmark: latitude, longitude (degrees), floor, building.
type Landmark<'a> = (f64, f64, i32, &'a str);

#[derive(Default)]
struct Collected<'a> {
    accel: Vec<Inertial<[f64; 3]>>,
    gyro: Vec<Inertial<[f64; 3]>>,
    mag: Vec<Inertial<[f64; 3]>>,
    ahrs: Vec<Inertial<[f64; 4]>>,
    pres: Vec<Inertial<f64>>,
    wifi: Vec<(f64, WifiRow<'a>)>,
    ble: Vec<(f64, (&'a str, f64))>,
    posi: Vec<(f64, Landmark<'a>)>,
    gnss_unix_minus_app_s: Vec<f64>,
    // The 1-based line of every kept record, per stream (indexed like STREAMS), in file order.
    lines: [Vec<u64>; STREAMS.len()],
}

#[derive(Default)]
struct Header {
    manufacturer: String,
    model: String,
    created_unix_s: Option<i64>,
}

#[inline]
fn split_semis<'a>(line: &'a str, out: &mut [&'a str; 16]) -> usize {
    let mut n = 0;
    for f in line.split(';') {
        if n < out.len() {
            out[n] = f;
        }
        n += 1;
    }
    n
}

fn need(n: usize, k: usize, ty: &str, names: &[&str]) -> Result<(), LineError> {
    if n < k {
        let missing = names.get(n).copied().unwrap_or("value");
        return Err(LineError::missing(format!("{ty}.{missing}")));
    }
    Ok(())
}

/// Days from 1970-01-01 to a proleptic Gregorian date.
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Parses Java's `Date.toString()` as GetSensorData writes it: `Wed Jun 14 10:00:58 GMT+02:00 2023`.
/// Zones understood: `GMT`/`UTC` with an optional `+hh:mm` / `+hhmm` offset. Unix seconds, or `None`.
pub fn parse_creation_date(s: &str) -> Option<i64> {
    let tok: Vec<&str> = s.split_whitespace().collect();
    if tok.len() != 6 {
        return None;
    }
    const MONTHS: [&str; 12] = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"];
    let month = MONTHS.iter().position(|m| *m == tok[1])? as i64 + 1;
    let day: i64 = tok[2].parse().ok().filter(|d| (1..=31).contains(d))?;
    let hms: Vec<i64> = tok[3].split(':').map(|x| x.parse().ok()).collect::<Option<Vec<_>>>()?;
    if hms.len() != 3 || hms[0] > 23 || hms[1] > 59 || hms[2] > 60 {
        return None;
    }
    let year: i64 = tok[5].parse().ok()?;
    let zone = tok[4];
    let offset = zone.strip_prefix("GMT").or_else(|| zone.strip_prefix("UTC"))?;
    let offset_s = if offset.is_empty() {
        0
    } else {
        let sign = match offset.as_bytes()[0] {
            b'+' => 1,
            b'-' => -1,
            _ => return None,
        };
        let digits: String = offset[1..].chars().filter(|c| *c != ':').collect();
        if digits.len() != 4 || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let h: i64 = digits[..2].parse().ok()?;
        let m: i64 = digits[2..].parse().ok()?;
        sign * (h * 3600 + m * 60)
    };
    let days = days_from_civil(year, month, day);
    Some(days * 86_400 + hms[0] * 3600 + hms[1] * 60 + hms[2] - offset_s)
}

fn parse_header(line: &str, h: &mut Header) {
    let body = line.trim_start_matches('%').trim();
    let Some((k, v)) = body.split_once(':') else { return };
    let v = v.trim();
    match k.trim() {
        "Manufacturer" => h.manufacturer = v.to_string(),
        "Model" => h.model = v.to_string(),
        "Date of creation" => h.created_unix_s = parse_creation_date(v),
        _ => {}
    }
}

fn inertial3(f: &[&str; 16], n: usize, ty: &str) -> Result<Inertial<[f64; 3]>, LineError> {
    const N: &[&str] = &["type", "app_timestamp_s", "sensor_timestamp_s", "x", "y", "z", "accuracy"];
    need(n, 6, ty, N)?;
    let app_s = time(f[1], &|| format!("{ty}.app_timestamp_s"))?;
    let sensor_s = time(f[2], &|| format!("{ty}.sensor_timestamp_s"))?;
    let mut v = [0.0; 3];
    for (k, slot) in v.iter_mut().enumerate() {
        *slot = num(f[3 + k], &|| format!("{ty}.{}", N[3 + k]))?;
    }
    Ok(Inertial { app_s, sensor_s, value: v })
}

/// Parses one kept record; returns its app time and, for inertial records, its sensor time.
fn parse_data<'a>(
    f: &[&'a str; 16],
    mut n: usize,
    ty: &str,
    c: &mut Collected<'a>,
) -> Result<(f64, Option<f64>), LineError> {
    match ty {
        "ACCE" | "GYRO" | "MAGN" => {
            let s = inertial3(f, n, ty)?;
            let times = (s.app_s, Some(s.sensor_s));
            match ty {
                "ACCE" => c.accel.push(s),
                "GYRO" => c.gyro.push(s),
                _ => c.mag.push(s),
            }
            Ok(times)
        }
        "AHRS" => {
            const N: &[&str] = &[
                "type",
                "app_timestamp_s",
                "sensor_timestamp_s",
                "pitch_deg",
                "roll_deg",
                "yaw_deg",
                "qx",
                "qy",
                "qz",
            ];
            need(n, 9, ty, N)?;
            let app_s = time(f[1], &|| "AHRS.app_timestamp_s".into())?;
            let sensor_s = time(f[2], &|| "AHRS.sensor_timestamp_s".into())?;
            for (k, name) in N.iter().enumerate().take(6).skip(3) {
                num(f[k], &|| format!("AHRS.{name}"))?;
            }
            let x = num(f[6], &|| "AHRS.qx".into())?;
            let y = num(f[7], &|| "AHRS.qy".into())?;
            let z = num(f[8], &|| "AHRS.qz".into())?;
            // Quat(2..4) are the vector part of Android's rotation vector (device to east-north-up).
            let q = rotation_vector_to_quat(x, y, z, None)
                .map_err(|r| LineError::new("AHRS.qx", r, "bad_rotation_vector"))?;
            c.ahrs.push(Inertial { app_s, sensor_s, value: q });
            Ok((app_s, Some(sensor_s)))
        }
        "PRES" => {
            const N: &[&str] = &["type", "app_timestamp_s", "sensor_timestamp_s", "pressure_hpa"];
            need(n, 4, ty, N)?;
            let app_s = time(f[1], &|| "PRES.app_timestamp_s".into())?;
            let sensor_s = time(f[2], &|| "PRES.sensor_timestamp_s".into())?;
            let v = num(f[3], &|| "PRES.pressure_hpa".into())?;
            c.pres.push(Inertial { app_s, sensor_s, value: v });
            Ok((app_s, Some(sensor_s)))
        }
        "WIFI" => {
            // The SSID may itself contain `;`: the MAC, frequency and RSS are the last three fields.
            if n <= f.len() && n > 0 && f[n - 1].trim().is_empty() {
                n -= 1;
            }
            const N: &[&str] = &["type", "app_timestamp_s", "sensor_timestamp_s", "ssid", "mac", "freq_mhz", "rss_dbm"];
            need(n, 7, ty, N)?;
            if n > f.len() {
                return Err(LineError::new("WIFI.ssid", "too many `;`-separated fields", "too_many_fields"));
            }
            let app_s = time(f[1], &|| "WIFI.app_timestamp_s".into())?;
            let mac = f[n - 3].trim();
            if mac.is_empty() {
                return Err(LineError::new("WIFI.mac", "empty", "missing_field"));
            }
            let freq = num(f[n - 2], &|| "WIFI.freq_mhz".into())?;
            let rss = num(f[n - 1], &|| "WIFI.rss_dbm".into())?;
            let ssid = f[3..n - 3].join(";");
            c.wifi.push((app_s, (mac, ssid, rss, freq)));
            Ok((app_s, None))
        }
        "BLE4" => {
            const N: &[&str] = &["type", "app_timestamp_s", "kind", "mac", "rss_dbm"];
            need(n, 5, ty, N)?;
            let app_s = time(f[1], &|| "BLE4.app_timestamp_s".into())?;
            let mac = f[3].trim();
            if mac.is_empty() {
                return Err(LineError::new("BLE4.mac", "empty", "missing_field"));
            }
            let rss = num(f[4], &|| "BLE4.rss_dbm".into())?;
            c.ble.push((app_s, (mac, rss)));
            Ok((app_s, None))
        }
        "POSI" => {
            const N: &[&str] = &["type", "app_timestamp_s", "counter", "lat_deg", "lon_deg", "floor", "building"];
            need(n, 6, ty, N)?;
            let app_s = time(f[1], &|| "POSI.app_timestamp_s".into())?;
            let lat = num(f[3], &|| "POSI.lat_deg".into())?;
            let lon = num(f[4], &|| "POSI.lon_deg".into())?;
            if !(-90.0..=90.0).contains(&lat) {
                return Err(LineError::new("POSI.lat_deg", format!("{lat} is not a latitude"), "out_of_range"));
            }
            if !(-180.0..=180.0).contains(&lon) {
                return Err(LineError::new("POSI.lon_deg", format!("{lon} is not a longitude"), "out_of_range"));
            }
            let floor = f[5].trim().parse::<i32>().map_err(|_| {
                LineError::new("POSI.floor", format!("{} is not an integer", shown(f[5])), "not_an_integer")
            })?;
            let building = if n >= 7 { f[6].trim() } else { "" };
            c.posi.push((app_s, (lat, lon, floor, building)));
            Ok((app_s, None))
        }
        _ => Err(LineError::new("type", format!("{} is not a kept record type", shown(ty)), "unknown")),
    }
}

/// The `q` quantile (lower nearest rank) of the values.
fn quantile(mut v: Vec<f64>, q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = ((v.len() - 1) as f64 * q).floor() as usize;
    let k = k.min(v.len() - 1);
    let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*x)
}

/// Sensor-timed samples on the app clock: t = SensorTimestamp + offset, the offset being a low quantile of
/// AppTimestamp - SensorTimestamp over the stream.
fn on_app_clock<V: Copy>(samples: &[Inertial<V>], q: f64) -> Vec<(f64, V)> {
    let offset = quantile(samples.iter().map(|s| s.app_s - s.sensor_s).collect(), q).unwrap_or(0.0);
    let mut out: Vec<(f64, V)> = samples.iter().map(|s| (s.sensor_s + offset, s.value)).collect();
    sort_by_time(&mut out);
    out
}

fn find_cal_files(dir: &Path, depth: usize, budget: &mut usize, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = Vec::new();
    for e in rd.flatten() {
        if *budget == 0 {
            return;
        }
        *budget -= 1;
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        entries.push(e.path());
    }
    entries.sort();
    for p in entries {
        let Ok(ft) = std::fs::symlink_metadata(&p).map(|m| m.file_type()) else { continue };
        if ft.is_dir() {
            if depth > 0 {
                find_cal_files(&p, depth - 1, budget, out);
            }
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("cal")) {
            out.push(p);
        }
    }
}

/// The `.cal` georeference nearest to the log: the log's ancestor directories (nearest first), searched a
/// few levels down; a file under a `Calibration Maps` directory is preferred.
pub fn find_cal(log: &Path) -> Option<PathBuf> {
    let mut budget = CAL_SEARCH_BUDGET;
    let abs = std::fs::canonicalize(log).ok()?;
    for dir in abs.ancestors().skip(1).take(CAL_SEARCH_LEVELS) {
        if dir.parent().is_none() {
            break; // never search the whole file system
        }
        let mut found = Vec::new();
        find_cal_files(dir, CAL_SEARCH_DEPTH, &mut budget, &mut found);
        if let Some(p) = found.iter().find(|p| p.components().any(|c| c.as_os_str() == "Calibration Maps")) {
            return Some(p.clone());
        }
        if let Some(p) = found.into_iter().next() {
            return Some(p);
        }
    }
    None
}

/// The image centre (lat, lon in degrees) of the first map in a `.cal` georeference file.
pub fn parse_cal(path: &Path) -> Result<(f64, f64), ReadError> {
    let bad = |line: u64, field: &str, reason: String| ReadError::Malformed {
        path: path.to_path_buf(),
        line,
        field: field.to_string(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| ReadError::io(path, &e))?;
    let text = String::from_utf8_lossy(&bytes);
    let rows: Vec<(u64, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i as u64 + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('%'))
        .collect();
    // Rows: bitmap names, floors, buildings, latitudes, longitudes, rotations, scales.
    if rows.len() < 5 {
        return Err(bad(rows.last().map(|r| r.0).unwrap_or(1), "rows", format!("{} data rows, need 7", rows.len())));
    }
    let first = |(line, row): (u64, &str), field: &str| -> Result<f64, ReadError> {
        let tok = row.split_whitespace().next().unwrap_or("");
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(bad(line, field, format!("{} is not a number", shown(tok)))),
        }
    };
    let lat = first(rows[3], "image_centre_lat_deg")?;
    let lon = first(rows[4], "image_centre_lon_deg")?;
    if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
        return Err(bad(rows[3].0, "image_centre_lat_deg", format!("({lat}, {lon}) is not a WGS84 position")));
    }
    Ok((lat, lon))
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default()
}

/// Reads a GetSensorData logfile from its (decompressed) bytes.
pub(crate) fn read(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Recording, ReadError> {
    let policy = Policy { path, strict: opts.strict };
    let mut stats = ReadStats::default();
    let mut header = Header::default();
    let mut c = Collected::default();
    let mut last_app: Option<f64> = None;
    // Last sensor time per inertial stream, indexed like INERTIAL.
    let mut last_sensor: [Option<f64>; 5] = [None; 5];
    let mut data_lines = 0u64;
    let mut records = TypeCounter::default();
    let mut ignored = TypeCounter::default();
    let mut unknown = TypeCounter::default();
    let mut fields: [&str; 16] = [""; 16];

    stats.lines = for_each_line(bytes, |line| {
        let text = match line.text {
            Ok(t) => t,
            Err(ref e) => return policy.bad_line(&mut stats, &line, e.clone()),
        };
        if text.trim().is_empty() {
            return Ok(());
        }
        if text.starts_with('%') {
            parse_header(text, &mut header);
            return Ok(());
        }
        data_lines += 1;
        let n = split_semis(text, &mut fields);
        if n < 2 {
            return policy.bad_line(&mut stats, &line, LineError::missing("type"));
        }
        let ty = fields[0].trim();
        records.bump(ty);
        let kept: Option<&'static str> = match ty {
            "ACCE" => Some("ACCE"),
            "GYRO" => Some("GYRO"),
            "MAGN" => Some("MAGN"),
            "AHRS" => Some("AHRS"),
            "PRES" => Some("PRES"),
            "WIFI" => Some("WIFI"),
            "BLE4" => Some("BLE4"),
            "POSI" => Some("POSI"),
            _ => None,
        };
        let Some(kind) = kept else {
            if IGNORED.contains(&ty) {
                ignored.bump(ty);
                if ty == "GNSS" && n >= 3 {
                    // The fix's Unix time: a fallback for the absolute start when the header has no date.
                    if let (Ok(app), Ok(unix)) = (fields[1].trim().parse::<f64>(), fields[2].trim().parse::<f64>()) {
                        if app.is_finite() && unix.is_finite() && unix > 0.0 {
                            c.gnss_unix_minus_app_s.push(unix - app);
                        }
                    }
                }
            } else {
                unknown.bump(ty);
            }
            return Ok(());
        };
        match parse_data(&fields, n, kind, &mut c) {
            Ok((app, sensor)) => {
                if let Some(k) = STREAMS.iter().position(|s| s.0 == kind) {
                    c.lines[k].push(line.no);
                }
                let mut late = last_app.is_some_and(|p| app < p);
                last_app = Some(app);
                if let (Some(s), Some(k)) = (sensor, INERTIAL.iter().position(|t| *t == kind)) {
                    late |= last_sensor[k].is_some_and(|p| s < p);
                    last_sensor[k] = Some(s);
                }
                if late {
                    stats.out_of_order += 1;
                }
                Ok(())
            }
            Err(e) => policy.bad_line(&mut stats, &line, e),
        }
    })?;

    records.into_map(&mut stats.records);
    ignored.into_map(&mut stats.ignored_types);
    unknown.into_map(&mut stats.unknown_types);
    if data_lines == 0 {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    }

    // Time, in file order, per stream and clock: a record going back in time (a concatenated or restarted log)
    // or one wrong timestamp far ahead is an error in strict mode and dropped (counted) in lenient mode. The app
    // clock starts at 0 with the log; the sensor clock of the inertial streams has its own origin.
    let sensor = checks::sensor_limits(&opts.reader);
    let app_sensor = sensor.starting_at(0.0);
    let events = checks::event_limits(&opts.reader).starting_at(0.0);
    let mut fault = None;
    let mut keep: [Vec<bool>; STREAMS.len()] = Default::default();
    for (k, (ty, name)) in STREAMS.iter().enumerate() {
        let lines = &c.lines[k];
        let (app, sens): (Vec<f64>, Option<Vec<f64>>) = match k {
            0..=2 => {
                let s = [&c.accel, &c.gyro, &c.mag][k];
                (s.iter().map(|r| r.app_s).collect(), Some(s.iter().map(|r| r.sensor_s).collect()))
            }
            3 => (c.ahrs.iter().map(|r| r.app_s).collect(), Some(c.ahrs.iter().map(|r| r.sensor_s).collect())),
            4 => (c.pres.iter().map(|r| r.app_s).collect(), Some(c.pres.iter().map(|r| r.sensor_s).collect())),
            5 => (c.wifi.iter().map(|r| r.0).collect(), None),
            6 => (c.ble.iter().map(|r| r.0).collect(), None),
            _ => (c.posi.iter().map(|r| r.0).collect(), None),
        };
        let app_field = |_: usize| format!("{ty}.app_timestamp_s");
        let lim = if sens.is_some() { app_sensor } else { events };
        let (mut verdicts, f) = judge_times(ty, &app_field, &app, lines, lim);
        fault = earliest(fault, f);
        if let Some(sens) = sens {
            let sensor_field = |_: usize| format!("{ty}.sensor_timestamp_s");
            let (v2, f) = judge_times(ty, &sensor_field, &sens, lines, sensor);
            fault = earliest(fault, f);
            for (a, b) in verdicts.iter_mut().zip(v2) {
                *a = both(*a, b);
            }
        }
        keep[k] = tally(name, &verdicts, &mut stats);
    }
    if let (true, Some(f)) = (opts.strict, fault) {
        return Err(f.into_error(path));
    }
    retain_mask(&mut c.accel, &keep[0]);
    retain_mask(&mut c.gyro, &keep[1]);
    retain_mask(&mut c.mag, &keep[2]);
    retain_mask(&mut c.ahrs, &keep[3]);
    retain_mask(&mut c.pres, &keep[4]);
    retain_mask(&mut c.wifi, &keep[5]);
    retain_mask(&mut c.ble, &keep[6]);
    retain_mask(&mut c.posi, &keep[7]);

    // Values, in time order: what no phone produces, spikes, frozen streams are dropped; saturation counted.
    let q = opts.reader.ipin_clock_offset_quantile_ratio;
    let mut rec = Recording::default();
    let checked = |mut v: Vec<(f64, [f64; 3])>, name: &str, limits: ValueLimits, stats: &mut ReadStats| {
        let verdicts = judge_values(v.len(), limits, |i| v[i]);
        retain_mask(&mut v, &tally(name, &verdicts, stats));
        v
    };
    let vec3 = |s: &[Inertial<[f64; 3]>], name: &str, limits: ValueLimits, stats: &mut ReadStats| {
        let v = checked(on_app_clock(s, q), name, limits, stats);
        Vec3Series { t_s: v.iter().map(|r| r.0).collect(), xyz: v.iter().map(|r| r.1).collect() }
    };
    rec.accel_mps2 = vec3(&c.accel, "accel", ValueLimits::accel(), &mut stats);
    rec.gyro_rps = vec3(&c.gyro, "gyro", ValueLimits::gyro(), &mut stats);
    rec.mag_ut = vec3(&c.mag, "mag", ValueLimits::mag(), &mut stats);
    let ahrs = on_app_clock(&c.ahrs, q);
    rec.orientation_ref =
        QuatSeries { t_s: ahrs.iter().map(|r| r.0).collect(), q_nav_device: ahrs.iter().map(|r| r.1).collect() };
    let pres = on_app_clock(&c.pres, q).into_iter().map(|(t, p)| (t, [p, 0.0, 0.0])).collect();
    let pres = checked(pres, "pressure", ValueLimits::pressure(), &mut stats);
    rec.pressure_hpa =
        ScalarSeries { t_s: pres.iter().map(|r| r.0).collect(), value: pres.iter().map(|r| r.1[0]).collect() };
    for (name, t) in [
        ("accel", &rec.accel_mps2.t_s),
        ("gyro", &rec.gyro_rps.t_s),
        ("mag", &rec.mag_ut.t_s),
        ("orientation", &rec.orientation_ref.t_s),
        ("pressure", &rec.pressure_hpa.t_s),
    ] {
        count_gaps(name, t, opts.reader.sensor_gap_s, &mut stats);
    }

    // WiFi rows sharing an AppTimestamp are one scan.
    sort_by_time(&mut c.wifi);
    let verdicts = judge_values(c.wifi.len(), ValueLimits::rss(), |i| (c.wifi[i].0, [c.wifi[i].1 .2; 3]));
    retain_mask(&mut c.wifi, &tally("wifi", &verdicts, &mut stats));
    let mut ap_index: HashMap<String, u32> = HashMap::new();
    let mut i = 0;
    while i < c.wifi.len() {
        let t = c.wifi[i].0;
        let mut scan = WifiScan { t_s: t, obs: Vec::new() };
        while i < c.wifi.len() && c.wifi[i].0 == t {
            let (mac, ssid, rss, freq) = &c.wifi[i].1;
            i += 1;
            let lower = mac.to_ascii_lowercase();
            let ap = match ap_index.get(&lower) {
                Some(a) => *a,
                None => {
                    rec.bssids.push(lower.clone());
                    rec.ssids.push(String::new());
                    let a = (rec.bssids.len() - 1) as u32;
                    ap_index.insert(lower, a);
                    a
                }
            };
            if rec.ssids[ap as usize].is_empty() && !ssid.is_empty() {
                rec.ssids[ap as usize] = ssid.clone();
            }
            let obs = WifiObs { ap, rss_dbm: *rss, freq_mhz: *freq, last_seen_s: None };
            if let Some(prev) = scan.obs.iter_mut().find(|o| o.ap == ap) {
                stats.duplicate_wifi += 1;
                if obs.rss_dbm > prev.rss_dbm {
                    *prev = obs;
                }
            } else {
                scan.obs.push(obs);
            }
        }
        rec.wifi.push(scan);
    }

    sort_by_time(&mut c.ble);
    let verdicts = judge_values(c.ble.len(), ValueLimits::rss(), |i| (c.ble[i].0, [c.ble[i].1 .1; 3]));
    retain_mask(&mut c.ble, &tally("ble", &verdicts, &mut stats));
    let mut ble_index: HashMap<String, u32> = HashMap::new();
    for (t, (mac, rss)) in &c.ble {
        let id = mac.to_ascii_lowercase();
        let b = match ble_index.get(&id) {
            Some(b) => *b,
            None => {
                rec.ble_ids.push(id.clone());
                let b = (rec.ble_ids.len() - 1) as u32;
                ble_index.insert(id, b);
                b
            }
        };
        rec.ble.push(BleObs { t_s: *t, beacon: b, rss_dbm: *rss });
    }

    // The local frame's origin.
    sort_by_time(&mut c.posi);
    let verdicts = judge_values(c.posi.len(), ValueLimits::repeats_only(3), |i| {
        let (t, (lat, lon, floor, _)) = c.posi[i];
        (t, [lat, lon, floor as f64])
    });
    retain_mask(&mut c.posi, &tally("truth", &verdicts, &mut stats));
    let mut origin: Option<(f64, f64, String)> = None;
    if opts.reader.use_ipin_cal_origin {
        if let Some(cal) = find_cal(path) {
            match parse_cal(&cal) {
                Ok((lat, lon)) => {
                    origin = Some((lat, lon, format!("the image centre of the map georeference `{}`", file_name(&cal))))
                }
                Err(e) if opts.strict => return Err(e),
                Err(_) => bump(&mut stats.skipped, "cal_file"),
            }
        }
    }
    if origin.is_none() && opts.reader.use_ipin_config_origin {
        origin = Some((
            opts.reader.ipin_origin_lat_deg,
            opts.reader.ipin_origin_lon_deg,
            "the configured origin (reader.ipin_origin_lat_deg, reader.ipin_origin_lon_deg)".to_string(),
        ));
    }
    if origin.is_none() {
        if let Some((_, (lat, lon, _, _))) = c.posi.first() {
            origin = Some((*lat, *lon, "the log's first POSI landmark".to_string()));
        }
    }
    let frame = match &origin {
        Some((lat, lon, why)) => SiteFrame {
            description: format!(
                "local east-north-up tangent plane on the WGS84 ellipsoid, metres (x east, y north), origin at \
                 {why} ({lat:.8} N, {lon:.8} E)"
            ),
            origin_lat_deg: Some(*lat),
            origin_lon_deg: Some(*lon),
        },
        None => {
            SiteFrame { description: "no landmarks and no georeference: no site frame".into(), ..SiteFrame::default() }
        }
    };
    if let Some((lat0, lon0, _)) = origin {
        let plane = LocalTangentPlane::new(lat0, lon0);
        rec.truth = c
            .posi
            .iter()
            .map(|(t, (lat, lon, floor, _))| {
                let (x_m, y_m) = plane.east_north_m(*lat, *lon);
                TruthPoint { t_s: *t, x_m, y_m, floor: *floor }
            })
            .collect();
    }

    let start_unix_ns = match header.created_unix_s {
        Some(s) => s.saturating_mul(1_000_000_000),
        None => quantile(c.gnss_unix_minus_app_s.clone(), 0.5).map(|s| (s * 1e9).round() as i64).unwrap_or(0),
    };
    let device = [header.manufacturer.as_str(), header.model.as_str()]
        .iter()
        .filter(|s| !s.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join(" ");
    rec.meta = Metadata {
        source_format: SourceFormat::Ipin,
        path: path.display().to_string(),
        device,
        site: c.posi.first().map(|p| p.1 .3.to_string()).unwrap_or_default(),
        floor: c.posi.first().map(|p| p.1 .2.to_string()).unwrap_or_default(),
        start_unix_ns,
        frame,
        floor_plan: None,
    };
    rec.stats = stats;
    rec.validate().map_err(|e| ReadError::Invalid { path: path.to_path_buf(), source: e })?;
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "% LogFile created by the 'GetSensorData' App for Android.\n\
% Date of creation: Wed Jun 14 10:00:58 GMT+02:00 2023\n\
% Manufacturer:            \tsamsung\n\
% Model:                   \tSM-A520F\n\
\n\
ACCE;0.10;100.00;0.1;0.2;9.8;3\n\
GYRO;0.11;100.01;0.01;0.02;0.03;3\n\
ACCE;0.13;100.02;0.1;0.2;9.7;3\n\
ACCE;0.14;100.04;0.1;0.2;9.6;3\n\
AHRS;0.15;100.04;1;2;3;0.0;0.0;0.6;3\n\
PRES;0.16;100.05;976.5;3\n\
WIFI;0.50;100.4;net;AA:BB:00:00:00:01;2437;-60\n\
WIFI;0.50;100.4;;aa:bb:00:00:00:02;5180;-70\n\
WIFI;0.50;100.4;net;aa:bb:00:00:00:01;2437;-55\n\
WIFI;2.50;102.4;a;b;c;aa:bb:00:00:00:02;5180;-71\n\
LIGH;0.6;100.5;349.0;3\n\
BLE4;0.7;iBeacon;BE:AC:20:23:00:01;-90;0;1;1;1111\n\
POSI;1.0;1;49.46;11.11;0;100\n\
POSI;2.0;2;49.4601;11.11;0;100\n\
ZZZZ;1;2\n";

    fn opts() -> ReadOptions {
        let mut o = ReadOptions::default();
        o.reader.use_ipin_cal_origin = false;
        o
    }

    #[test]
    fn a_small_log_reads_on_one_time_axis() {
        let r = read(Path::new("mem.txt"), SMALL.as_bytes(), &opts()).unwrap();
        assert_eq!(r.meta.device, "samsung SM-A520F");
        // 2023-06-14 08:00:58 UTC.
        assert_eq!(r.meta.start_unix_ns, 1_686_729_658_000_000_000);
        // ACCE app - sensor = -99.90, -99.89, -99.90: the lowest is the offset (quantile 0.01 of 3 values).
        let t = &r.accel_mps2.t_s;
        assert!((t[0] - 0.10).abs() < 1e-9 && (t[2] - 0.14).abs() < 1e-9, "{t:?}");
        assert_eq!(r.wifi.len(), 2);
        assert_eq!(r.wifi[0].obs.len(), 2);
        assert_eq!(r.wifi[0].obs[0].rss_dbm, -55.0);
        assert_eq!(r.stats.duplicate_wifi, 1);
        assert_eq!(r.ssids[1], "a;b;c"); // the first non-empty SSID seen for the AP
        assert_eq!(r.wifi[1].obs[0].ap, 1);
        assert_eq!(r.ble_ids, vec!["be:ac:20:23:00:01".to_string()]);
        assert_eq!(r.truth.len(), 2);
        assert!(r.truth[0].x_m.abs() < 1e-9 && r.truth[0].y_m.abs() < 1e-9);
        assert!((r.truth[1].y_m - 11.12).abs() < 0.02, "{:?}", r.truth[1]);
        assert_eq!(r.stats.ignored_types.get("LIGH"), Some(&1));
        assert_eq!(r.stats.unknown_types.get("ZZZZ"), Some(&1));
        assert_eq!(r.pressure_hpa.value, vec![976.5]);
        assert!(r.meta.frame.description.contains("first POSI landmark"));
    }

    #[test]
    fn the_configured_origin_is_used_when_asked() {
        let mut o = opts();
        o.reader.use_ipin_config_origin = true;
        o.reader.ipin_origin_lat_deg = 49.46;
        o.reader.ipin_origin_lon_deg = 11.1101;
        let r = read(Path::new("mem.txt"), SMALL.as_bytes(), &o).unwrap();
        assert!(r.truth[0].x_m < -7.0 && r.truth[0].x_m > -7.5, "{:?}", r.truth[0]);
    }

    #[test]
    fn bad_lines_name_line_and_field() {
        let bad = SMALL.replace("PRES;0.16;100.05;976.5;3", "PRES;0.16;100.05;inf;3");
        match read(Path::new("m.txt"), bad.as_bytes(), &opts()) {
            Err(ReadError::Malformed { line: 11, field, .. }) => assert_eq!(field, "PRES.pressure_hpa"),
            other => panic!("{other:?}"),
        }
        let bad = SMALL.replace("POSI;2.0;2;49.4601;11.11;0;100", "POSI;2.0;2;49.4601");
        match read(Path::new("m.txt"), bad.as_bytes(), &opts()) {
            Err(ReadError::Malformed { line: 19, field, .. }) => assert_eq!(field, "POSI.lon_deg"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn creation_dates_parse_with_their_zone() {
        assert_eq!(parse_creation_date("Wed Jun 14 10:00:58 GMT+02:00 2023"), Some(1_686_729_658));
        assert_eq!(parse_creation_date("Thu Jan 01 00:00:00 GMT 1970"), Some(0));
        assert_eq!(parse_creation_date("Thu Jan 01 01:00:00 UTC+0100 1970"), Some(0));
        assert_eq!(parse_creation_date("Wed Jun 14 10:00:58 CEST 2023"), None);
        assert_eq!(parse_creation_date("garbage"), None);
    }

    #[test]
    fn quantiles_take_the_lower_rank() {
        assert_eq!(quantile(vec![3.0, 1.0, 2.0], 0.0), Some(1.0));
        assert_eq!(quantile(vec![3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(vec![], 0.5), None);
    }
}
