//! Microsoft Indoor Location Competition 2.0 path files (see `docs/formats/ilc.md`).
//!
//! Tab-separated text; column 1 is Unix time in milliseconds, column 2 the record type, values follow.
//! `#` lines carry the header (start time, site, floor, device) and the `endTime` trailer. Lines are not in
//! time order in the files, so every stream is sorted after parsing and the out-of-order lines are counted.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use indoornav_core::recording::{
    BleObs, FloorPlan, Metadata, QuatSeries, ReadStats, Recording, ScalarSeries, SiteFrame, SourceFormat, TruthPoint,
    UncalibratedSeries, Vec3Series, WifiObs, WifiScan,
};

use indoornav_core::plausibility::ValueLimits;

use crate::checks::{self, count_gaps, earliest, judge_times, judge_values, retain_mask, tally};
use crate::error::ReadError;
use crate::source::{self, bump, for_each_line, int, num, sort_by_time, LineError, Policy, TypeCounter};
use crate::ReadOptions;

/// Record types recognised but deliberately not kept.
const IGNORED: &[&str] = &[
    "TYPE_ACCELEROMETER_UNCALIBRATED",
    "TYPE_BLU4",
    "TYPE_DIST1",
    "TYPE_DIST2",
    "TYPE_SENSOR_MAGNETIC_FIELD_ACCURACY_CHANGED",
];

/// Tolerance on the norm of a three-component rotation vector before it counts as invalid (the phone
/// rounds its values to float precision).
const ROTATION_NORM_TOLERANCE: f64 = 1e-3;

struct WifiRow<'a> {
    ssid: &'a str,
    bssid: &'a str,
    rss_dbm: f64,
    freq_mhz: f64,
    last_seen_ms: i64,
}

/// A BLE sighting: beacon id, RSS (dBm), and the record type it came from (for messages).
type BleRow<'a> = (Cow<'a, str>, f64, &'a str);

#[derive(Default)]
struct Header {
    start_ms: Option<i64>,
    /// The line the start time is on.
    start_line: u64,
    end_seen: bool,
    site_id: String,
    site_name: String,
    floor_name: String,
    brand: String,
    model: String,
}

#[derive(Default)]
struct Collected<'a> {
    accel: Vec<(i64, [f64; 3])>,
    gyro: Vec<(i64, [f64; 3])>,
    mag: Vec<(i64, [f64; 3])>,
    rot: Vec<(i64, [f64; 4])>,
    gyro_uncal: Vec<(i64, [[f64; 3]; 2])>,
    mag_uncal: Vec<(i64, [[f64; 3]; 2])>,
    wifi: Vec<(i64, WifiRow<'a>)>,
    ble: Vec<(i64, BleRow<'a>)>,
    truth: Vec<(i64, (f64, f64))>,
    // The 1-based line of every record, per stream (indexed like STREAMS), in file order.
    lines: [Vec<u64>; STREAMS.len()],
}

/// The streams a path file is read into, by name in the reader statistics, with the record type named in
/// messages about their time.
const STREAMS: [(&str, &str); 9] = [
    ("accel", "TYPE_ACCELEROMETER"),
    ("gyro", "TYPE_GYROSCOPE"),
    ("mag", "TYPE_MAGNETIC_FIELD"),
    ("orientation", "TYPE_ROTATION_VECTOR"),
    ("gyro_uncal", "TYPE_GYROSCOPE_UNCALIBRATED"),
    ("mag_uncal", "TYPE_MAGNETIC_FIELD_UNCALIBRATED"),
    ("wifi", "TYPE_WIFI"),
    ("ble", "TYPE_BEACON / TYPE_BLUE"),
    ("truth", "TYPE_WAYPOINT"),
];
const ACCEL: usize = 0;
const GYRO: usize = 1;
const MAG: usize = 2;
const ORIENT: usize = 3;
const GYRO_UNCAL: usize = 4;
const MAG_UNCAL: usize = 5;
const WIFI: usize = 6;
const BLE: usize = 7;
const TRUTH: usize = 8;

/// Splits at tabs into a fixed array; returns the number of fields (which may exceed the array).
#[inline]
fn split_tabs<'a>(line: &'a str, out: &mut [&'a str; 12]) -> usize {
    let mut n = 0;
    for f in line.split('\t') {
        if n < out.len() {
            out[n] = f;
        }
        n += 1;
    }
    n
}

fn need(n: usize, k: usize, ty: &str, names: &[&str]) -> Result<(), LineError> {
    if n < k {
        let missing = names.get(n.saturating_sub(2)).copied().unwrap_or("value");
        return Err(LineError::missing(format!("{ty}.{missing}")));
    }
    Ok(())
}

fn vec3(f: &[&str; 12], at: usize, ty: &str, names: &[&str]) -> Result<[f64; 3], LineError> {
    let mut v = [0.0; 3];
    for (k, slot) in v.iter_mut().enumerate() {
        *slot = num(f[at + k], &|| format!("{ty}.{}", names[at - 2 + k]))?;
    }
    Ok(v)
}

/// Android rotation vector (x, y, z[, w]) of the device-to-world rotation to a unit quaternion, w first.
pub(crate) fn rotation_vector_to_quat(x: f64, y: f64, z: f64, w: Option<f64>) -> Result<[f64; 4], String> {
    let s = x * x + y * y + z * z;
    let w = match w {
        Some(w) => w,
        None => {
            if s > 1.0 + ROTATION_NORM_TOLERANCE {
                return Err(format!("the vector part has norm {:.4} > 1", s.sqrt()));
            }
            (1.0 - s).max(0.0).sqrt()
        }
    };
    let norm = (s + w * w).sqrt();
    if norm < 1e-6 {
        return Err("the quaternion has zero norm".into());
    }
    Ok([w / norm, x / norm, y / norm, z / norm])
}

fn parse_header(line: &str, h: &mut Header) -> Result<(), LineError> {
    for kv in line.split('\t').skip(1) {
        let Some((k, v)) = kv.split_once(':') else { continue };
        let v = v.trim();
        match k.trim() {
            "startTime" => h.start_ms = Some(int(v, &|| "header.startTime".to_string())?),
            "endTime" => {
                int(v, &|| "header.endTime".to_string())?;
                h.end_seen = true;
            }
            "SiteID" => h.site_id = v.to_string(),
            "SiteName" => h.site_name = v.to_string(),
            "FloorName" => h.floor_name = v.to_string(),
            "Brand" => h.brand = v.to_string(),
            "Model" => h.model = v.to_string(),
            _ => {}
        }
    }
    Ok(())
}

/// Floor number from a Microsoft floor name: `F1 -> 0`, `F2 -> 1`, `1F -> 0`, `B1 -> -1`, `B2 -> -2`, a
/// plain integer as it is. `None` for names without a number we understand (e.g. `LG`, `P1`).
pub fn floor_number(name: &str) -> Option<i32> {
    let s = name.trim().to_ascii_uppercase();
    if let Ok(n) = s.parse::<i32>() {
        return Some(n);
    }
    let above = |d: &str| d.parse::<i32>().ok().filter(|n| *n >= 1).map(|n| n - 1);
    let below = |d: &str| d.parse::<i32>().ok().filter(|n| *n >= 1).map(|n| -n);
    if let Some(d) = s.strip_prefix('F') {
        return above(d);
    }
    if let Some(d) = s.strip_suffix('F') {
        return above(d);
    }
    if let Some(d) = s.strip_prefix('B') {
        return below(d);
    }
    if let Some(d) = s.strip_suffix('B') {
        return below(d);
    }
    None
}

/// Parses one kept record into its stream; returns its time and the stream (an index into STREAMS).
fn parse_data<'a>(f: &[&'a str; 12], n: usize, ty: &'a str, c: &mut Collected<'a>) -> Result<(i64, usize), LineError> {
    let t = int(f[0], &|| format!("{ty}.time_ms"))?;
    const XYZ: &[&str] = &["x", "y", "z", "accuracy"];
    const UNCAL: &[&str] = &["x", "y", "z", "bias_x", "bias_y", "bias_z", "accuracy"];
    match ty {
        "TYPE_ACCELEROMETER" => {
            need(n, 5, ty, XYZ)?;
            c.accel.push((t, vec3(f, 2, ty, XYZ)?));
            Ok((t, ACCEL))
        }
        "TYPE_GYROSCOPE" => {
            need(n, 5, ty, XYZ)?;
            c.gyro.push((t, vec3(f, 2, ty, XYZ)?));
            Ok((t, GYRO))
        }
        "TYPE_MAGNETIC_FIELD" => {
            need(n, 5, ty, XYZ)?;
            c.mag.push((t, vec3(f, 2, ty, XYZ)?));
            Ok((t, MAG))
        }
        "TYPE_ROTATION_VECTOR" => {
            const ROT: &[&str] = &["x", "y", "z", "w", "accuracy"];
            need(n, 5, ty, ROT)?;
            let v = vec3(f, 2, ty, ROT)?;
            // Column 6 is the accuracy (as in the competition's README); a seventh column means the phone
            // also wrote the scalar part w in column 6.
            let w = if n >= 7 { Some(num(f[5], &|| format!("{ty}.w"))?) } else { None };
            let q = rotation_vector_to_quat(v[0], v[1], v[2], w)
                .map_err(|r| LineError::new(format!("{ty}.x"), r, "bad_rotation_vector"))?;
            c.rot.push((t, q));
            Ok((t, ORIENT))
        }
        "TYPE_GYROSCOPE_UNCALIBRATED" | "TYPE_MAGNETIC_FIELD_UNCALIBRATED" => {
            need(n, 8, ty, UNCAL)?;
            let raw = vec3(f, 2, ty, UNCAL)?;
            let bias = vec3(f, 5, ty, UNCAL)?;
            if ty == "TYPE_GYROSCOPE_UNCALIBRATED" {
                c.gyro_uncal.push((t, [raw, bias]));
                Ok((t, GYRO_UNCAL))
            } else {
                c.mag_uncal.push((t, [raw, bias]));
                Ok((t, MAG_UNCAL))
            }
        }
        "TYPE_WIFI" => {
            const W: &[&str] = &["ssid", "bssid", "rssi_dbm", "freq_mhz", "last_seen_ms"];
            need(n, 7, ty, W)?;
            let bssid = f[3].trim();
            if bssid.is_empty() {
                return Err(LineError::new("TYPE_WIFI.bssid", "empty", "missing_field"));
            }
            let rss_dbm = num(f[4], &|| "TYPE_WIFI.rssi_dbm".to_string())?;
            let freq_mhz = num(f[5], &|| "TYPE_WIFI.freq_mhz".to_string())?;
            let last_seen_ms = int(f[6], &|| "TYPE_WIFI.last_seen_ms".to_string())?;
            c.wifi.push((t, WifiRow { ssid: f[2], bssid, rss_dbm, freq_mhz, last_seen_ms }));
            Ok((t, WIFI))
        }
        "TYPE_BEACON" => {
            const B: &[&str] = &["uuid", "major", "minor", "tx_power", "rssi_dbm", "distance", "mac"];
            need(n, 7, ty, B)?;
            let major = int(f[3], &|| "TYPE_BEACON.major".to_string())?;
            let minor = int(f[4], &|| "TYPE_BEACON.minor".to_string())?;
            let rss = num(f[6], &|| "TYPE_BEACON.rssi_dbm".to_string())?;
            let id = format!("{}:{major}:{minor}", f[2].trim().to_ascii_uppercase());
            c.ble.push((t, (Cow::Owned(id), rss, ty)));
            Ok((t, BLE))
        }
        "TYPE_BLUE" => {
            const B: &[&str] = &["name", "mac", "rssi_dbm"];
            need(n, 5, ty, B)?;
            let mac = f[3].trim();
            if mac.is_empty() {
                return Err(LineError::new("TYPE_BLUE.mac", "empty", "missing_field"));
            }
            let rss = num(f[4], &|| "TYPE_BLUE.rssi_dbm".to_string())?;
            let id = if mac.bytes().any(|b| b.is_ascii_uppercase()) {
                Cow::Owned(mac.to_ascii_lowercase())
            } else {
                Cow::Borrowed(mac)
            };
            c.ble.push((t, (id, rss, ty)));
            Ok((t, BLE))
        }
        "TYPE_WAYPOINT" => {
            const P: &[&str] = &["x_m", "y_m"];
            need(n, 4, ty, P)?;
            let x = num(f[2], &|| "TYPE_WAYPOINT.x_m".to_string())?;
            let y = num(f[3], &|| "TYPE_WAYPOINT.y_m".to_string())?;
            c.truth.push((t, (x, y)));
            Ok((t, TRUTH))
        }
        _ => Err(LineError::new("type", format!("{} is not a kept record type", source::shown(ty)), "unknown")),
    }
}

fn is_kept(ty: &str) -> bool {
    matches!(
        ty,
        "TYPE_ACCELEROMETER"
            | "TYPE_GYROSCOPE"
            | "TYPE_MAGNETIC_FIELD"
            | "TYPE_ROTATION_VECTOR"
            | "TYPE_GYROSCOPE_UNCALIBRATED"
            | "TYPE_MAGNETIC_FIELD_UNCALIBRATED"
            | "TYPE_WIFI"
            | "TYPE_BEACON"
            | "TYPE_BLUE"
            | "TYPE_WAYPOINT"
    )
}

/// `map_info.width` and `map_info.height` (metres) of a `floor_info.json` text, parsed as JSON; an error
/// carries the 1-based line, the field and the reason (a truncated or non-JSON file is one error, never a
/// partly read plan).
fn floor_dims(text: &str) -> Result<[f64; 2], (u64, String, String)> {
    let doc: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| (e.line().max(1) as u64, "floor_info".to_string(), format!("not valid JSON: {e}")))?;
    let mut dims = [0.0; 2];
    for (slot, key) in dims.iter_mut().zip(["width", "height"]) {
        let field = format!("map_info.{key}");
        let quoted = format!("\"{key}\"");
        let line = text.find(&quoted).map_or(1, |at| 1 + text[..at].bytes().filter(|b| *b == b'\n').count() as u64);
        match doc.get("map_info").and_then(|m| m.get(key)) {
            None => return Err((line, field, "missing".into())),
            Some(v) => match v.as_f64() {
                Some(x) if x.is_finite() && x > 0.0 => *slot = x,
                _ => return Err((line, field, format!("{v} is not a positive number"))),
            },
        }
    }
    Ok(dims)
}

/// The floor plan from `<floor>/floor_info.json` (and `floor_image.png`) next to the log's directory.
fn floor_plan(path: &Path, policy: &Policy<'_>, stats: &mut ReadStats) -> Result<Option<FloorPlan>, ReadError> {
    let parent = path.parent().unwrap_or(Path::new(""));
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Some(floor_dir) = parent.parent() {
        candidates.push(floor_dir.to_path_buf());
    }
    candidates.push(parent.to_path_buf());
    for dir in candidates {
        let info = dir.join("floor_info.json");
        let Ok(text) = std::fs::read_to_string(&info) else { continue };
        let dims = match floor_dims(&text) {
            Ok(dims) => dims,
            Err((line, field, reason)) => {
                if policy.strict {
                    return Err(ReadError::Malformed { path: info.clone(), line, field, reason });
                }
                bump(&mut stats.skipped, "floor_info");
                return Ok(None);
            }
        };
        let image = dir.join("floor_image.png");
        // Absolute, so a site map built from the walk finds the plan from any folder.
        let image_path =
            if image.is_file() { image.canonicalize().unwrap_or(image).display().to_string() } else { String::new() };
        return Ok(Some(FloorPlan { image_path, x_min_m: 0.0, y_min_m: 0.0, width_m: dims[0], height_m: dims[1] }));
    }
    Ok(None)
}

/// Reads a Microsoft ILC 2.0 path file from its (decompressed) bytes.
pub(crate) fn read(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Recording, ReadError> {
    let policy = Policy { path, strict: opts.strict };
    let mut stats = ReadStats::default();
    let mut header = Header::default();
    let mut c = Collected::default();
    let mut last_t: Option<i64> = None;
    let mut data_lines = 0u64;
    let mut records = TypeCounter::default();
    let mut ignored = TypeCounter::default();
    let mut unknown = TypeCounter::default();
    let mut fields: [&str; 12] = [""; 12];

    stats.lines = for_each_line(bytes, |line| {
        let text = match line.text {
            Ok(t) => t,
            Err(ref e) => return policy.bad_line(&mut stats, &line, e.clone()),
        };
        if text.trim().is_empty() {
            return Ok(());
        }
        if text.starts_with('#') {
            let had_start = header.start_ms.is_some();
            if let Err(e) = parse_header(text, &mut header) {
                return policy.bad_line(&mut stats, &line, e);
            }
            if !had_start && header.start_ms.is_some() {
                header.start_line = line.no;
            }
            return Ok(());
        }
        data_lines += 1;
        let n = split_tabs(text, &mut fields);
        if n < 2 {
            return policy.bad_line(&mut stats, &line, LineError::missing("type"));
        }
        let ty = fields[1].trim();
        records.bump(ty);
        if is_kept(ty) {
            match parse_data(&fields, n, ty, &mut c) {
                Ok((t, stream)) => {
                    c.lines[stream].push(line.no);
                    if last_t.is_some_and(|p| t < p) {
                        stats.out_of_order += 1;
                    }
                    last_t = Some(t);
                    Ok(())
                }
                Err(e) => policy.bad_line(&mut stats, &line, e),
            }
        } else {
            if IGNORED.contains(&ty) {
                ignored.bump(ty);
            } else {
                unknown.bump(ty);
            }
            Ok(())
        }
    })?;

    records.into_map(&mut stats.records);
    ignored.into_map(&mut stats.ignored_types);
    unknown.into_map(&mut stats.unknown_types);
    if data_lines == 0 {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    }
    if header.start_ms.is_some() && !header.end_seen {
        if opts.strict {
            return Err(ReadError::Truncated {
                path: path.to_path_buf(),
                line: None,
                reason: format!("no `endTime` trailer after line {} (the file is cut off)", stats.lines),
            });
        }
        bump(&mut stats.skipped, "truncated");
    }

    // Time origin: the header's start time, else the earliest record.
    let stream_firsts: Vec<i64> = [
        c.accel.first().map(|r| r.0),
        c.gyro.first().map(|r| r.0),
        c.mag.first().map(|r| r.0),
        c.wifi.iter().map(|r| r.0).min(),
        c.truth.iter().map(|r| r.0).min(),
        c.ble.iter().map(|r| r.0).min(),
        c.rot.first().map(|r| r.0),
    ]
    .into_iter()
    .flatten()
    .collect();
    let first_ms = stream_firsts.iter().copied().min();
    // A header start time further from the first record of every stream than any gap between events may be
    // is itself wrong (a mangled digit): the header's line is at fault. One wrong record moves one stream's
    // first time only, so it takes two streams or more to tell. Lenient: the earliest record is the origin.
    if let Some(s) = header.start_ms {
        let apart_s = |f: i64| (f as i128 - s as i128).abs() as f64 / 1000.0;
        let limit_s = opts.reader.max_event_step_s;
        if stream_firsts.len() >= 2 && stream_firsts.iter().all(|&f| apart_s(f) > limit_s) {
            let f = first_ms.unwrap_or(s);
            if opts.strict {
                return Err(ReadError::Malformed {
                    path: path.to_path_buf(),
                    line: header.start_line,
                    field: "header.startTime".into(),
                    reason: format!(
                        "{s} ms is {:.0} s from the first record of every stream (earliest {f} ms), more than \
                         reader.max_event_step_s ({limit_s} s)",
                        apart_s(f)
                    ),
                });
            }
            bump(&mut stats.skipped, "header_start_time");
            header.start_ms = None;
        }
    }
    let Some(start_ms) = header.start_ms.or(first_ms) else {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    };
    // In i128 so that no time in a file can overflow the subtraction.
    let ts = |ms: i64| (ms as i128 - start_ms as i128) as f64 / 1000.0;

    // Time, in file order, per stream: a record going back in time (a concatenated or restarted log) or one
    // wrong timestamp far ahead is an error in strict mode and dropped (counted) in lenient mode.
    let sensor = checks::sensor_limits(&opts.reader);
    let events = checks::event_limits(&opts.reader);
    let mut fault = None;
    let mut keep: [Vec<bool>; STREAMS.len()] = Default::default();
    {
        fn times<V>(v: &[(i64, V)], ts: &dyn Fn(i64) -> f64) -> Vec<f64> {
            v.iter().map(|r| ts(r.0)).collect()
        }
        let times: [Vec<f64>; STREAMS.len()] = [
            times(&c.accel, &ts),
            times(&c.gyro, &ts),
            times(&c.mag, &ts),
            times(&c.rot, &ts),
            times(&c.gyro_uncal, &ts),
            times(&c.mag_uncal, &ts),
            times(&c.wifi, &ts),
            times(&c.ble, &ts),
            times(&c.truth, &ts),
        ];
        for (k, (name, what)) in STREAMS.iter().enumerate() {
            let lim = if matches!(k, WIFI | BLE | TRUTH) { events } else { sensor };
            // The header's start time is the earliest plausible time.
            let lim = if header.start_ms.is_some() { lim.starting_at(0.0) } else { lim };
            let field = |i: usize| match k {
                BLE => format!("{}.time_ms", c.ble[i].1 .2),
                _ => format!("{what}.time_ms"),
            };
            let (verdicts, f) = judge_times(what, &field, &times[k], &c.lines[k], lim);
            fault = earliest(fault, f);
            keep[k] = tally(name, &verdicts, &mut stats);
        }
    }
    if let (true, Some(f)) = (opts.strict, fault) {
        return Err(f.into_error(path));
    }
    retain_mask(&mut c.accel, &keep[ACCEL]);
    retain_mask(&mut c.gyro, &keep[GYRO]);
    retain_mask(&mut c.mag, &keep[MAG]);
    retain_mask(&mut c.rot, &keep[ORIENT]);
    retain_mask(&mut c.gyro_uncal, &keep[GYRO_UNCAL]);
    retain_mask(&mut c.mag_uncal, &keep[MAG_UNCAL]);
    retain_mask(&mut c.wifi, &keep[WIFI]);
    retain_mask(&mut c.ble, &keep[BLE]);
    retain_mask(&mut c.truth, &keep[TRUTH]);

    // Values, in time order: what no phone produces, spikes, frozen streams are dropped; saturation counted.
    let mut rec = Recording { stats: ReadStats::default(), ..Recording::default() };
    let vec3_series = |v: &mut Vec<(i64, [f64; 3])>, name: &str, limits: ValueLimits, stats: &mut ReadStats| {
        sort_by_time(v);
        let verdicts = judge_values(v.len(), limits, |i| (ts(v[i].0), v[i].1));
        retain_mask(v, &tally(name, &verdicts, stats));
        Vec3Series { t_s: v.iter().map(|r| ts(r.0)).collect(), xyz: v.iter().map(|r| r.1).collect() }
    };
    rec.accel_mps2 = vec3_series(&mut c.accel, "accel", ValueLimits::accel(), &mut stats);
    rec.gyro_rps = vec3_series(&mut c.gyro, "gyro", ValueLimits::gyro(), &mut stats);
    rec.mag_ut = vec3_series(&mut c.mag, "mag", ValueLimits::mag(), &mut stats);
    sort_by_time(&mut c.rot);
    rec.orientation_ref =
        QuatSeries { t_s: c.rot.iter().map(|r| ts(r.0)).collect(), q_nav_device: c.rot.iter().map(|r| r.1).collect() };
    let uncal = |v: &mut Vec<(i64, [[f64; 3]; 2])>, name: &str, limits: ValueLimits, stats: &mut ReadStats| {
        sort_by_time(v);
        let verdicts = judge_values(v.len(), limits, |i| (ts(v[i].0), v[i].1[0]));
        retain_mask(v, &tally(name, &verdicts, stats));
        UncalibratedSeries {
            t_s: v.iter().map(|r| ts(r.0)).collect(),
            raw: v.iter().map(|r| r.1[0]).collect(),
            bias: v.iter().map(|r| r.1[1]).collect(),
        }
    };
    rec.gyro_uncal_rps = uncal(&mut c.gyro_uncal, "gyro_uncal", ValueLimits::gyro(), &mut stats);
    rec.mag_uncal_ut = uncal(&mut c.mag_uncal, "mag_uncal", ValueLimits::mag(), &mut stats);
    let gap_s = opts.reader.sensor_gap_s;
    for (name, t) in [
        ("accel", &rec.accel_mps2.t_s),
        ("gyro", &rec.gyro_rps.t_s),
        ("mag", &rec.mag_ut.t_s),
        ("orientation", &rec.orientation_ref.t_s),
        ("gyro_uncal", &rec.gyro_uncal_rps.t_s),
        ("mag_uncal", &rec.mag_uncal_ut.t_s),
    ] {
        count_gaps(name, t, gap_s, &mut stats);
    }
    rec.pressure_hpa = ScalarSeries::default();

    // WiFi: rows sharing a delivery time form one scan; stale rows dropped, duplicates keep the strongest.
    sort_by_time(&mut c.wifi);
    let verdicts = judge_values(c.wifi.len(), ValueLimits::rss(), |i| (ts(c.wifi[i].0), [c.wifi[i].1.rss_dbm; 3]));
    retain_mask(&mut c.wifi, &tally("wifi", &verdicts, &mut stats));
    let stale_ms = opts.reader.wifi_stale_threshold_s * 1000.0;
    let mut fast: HashMap<&str, u32> = HashMap::new();
    let mut by_lower: HashMap<String, u32> = HashMap::new();
    let mut i = 0;
    while i < c.wifi.len() {
        let t = c.wifi[i].0;
        let mut scan = WifiScan { t_s: ts(t), obs: Vec::new() };
        while i < c.wifi.len() && c.wifi[i].0 == t {
            let row = &c.wifi[i].1;
            i += 1;
            if (t as i128 - row.last_seen_ms as i128) as f64 > stale_ms {
                stats.stale_wifi += 1;
                continue;
            }
            let ap = match fast.get(row.bssid) {
                Some(ap) => *ap,
                None => {
                    let lower = row.bssid.to_ascii_lowercase();
                    let ap = *by_lower.entry(lower.clone()).or_insert_with(|| {
                        rec.bssids.push(lower);
                        rec.ssids.push(String::new());
                        (rec.bssids.len() - 1) as u32
                    });
                    fast.insert(row.bssid, ap);
                    ap
                }
            };
            if rec.ssids[ap as usize].is_empty() && !row.ssid.is_empty() {
                rec.ssids[ap as usize] = row.ssid.to_string();
            }
            let obs =
                WifiObs { ap, rss_dbm: row.rss_dbm, freq_mhz: row.freq_mhz, last_seen_s: Some(ts(row.last_seen_ms)) };
            if let Some(prev) = scan.obs.iter_mut().find(|o| o.ap == ap) {
                stats.duplicate_wifi += 1;
                if obs.rss_dbm > prev.rss_dbm {
                    *prev = obs;
                }
            } else {
                scan.obs.push(obs);
            }
        }
        if !scan.obs.is_empty() {
            rec.wifi.push(scan);
        }
    }

    sort_by_time(&mut c.ble);
    let verdicts = judge_values(c.ble.len(), ValueLimits::rss(), |i| (ts(c.ble[i].0), [c.ble[i].1 .1; 3]));
    retain_mask(&mut c.ble, &tally("ble", &verdicts, &mut stats));
    let mut ble_index: HashMap<String, u32> = HashMap::new();
    for (t, (id, rss, _)) in c.ble {
        let beacon = match ble_index.get(id.as_ref()) {
            Some(b) => *b,
            None => {
                rec.ble_ids.push(id.to_string());
                let b = (rec.ble_ids.len() - 1) as u32;
                ble_index.insert(id.into_owned(), b);
                b
            }
        };
        rec.ble.push(BleObs { t_s: ts(t), beacon, rss_dbm: rss });
    }

    let floor_dir_name = path
        .parent()
        .and_then(Path::parent)
        .and_then(Path::file_name)
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let floor_name = if header.floor_name.is_empty() { floor_dir_name } else { header.floor_name.clone() };
    let floor = floor_number(&floor_name).unwrap_or(0);
    sort_by_time(&mut c.truth);
    let verdicts = judge_values(c.truth.len(), ValueLimits::repeats_only(2), |i| {
        (ts(c.truth[i].0), [c.truth[i].1 .0, c.truth[i].1 .1, 0.0])
    });
    retain_mask(&mut c.truth, &tally("truth", &verdicts, &mut stats));
    rec.truth = c.truth.iter().map(|(t, (x, y))| TruthPoint { t_s: ts(*t), x_m: *x, y_m: *y, floor }).collect();

    let device = [header.brand.as_str(), header.model.as_str()]
        .iter()
        .filter(|s| !s.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join(" ");
    let site = if header.site_id.is_empty() { header.site_name.clone() } else { header.site_id.clone() };
    let plan = floor_plan(path, &policy, &mut stats)?;
    let floor_note = if floor_number(&floor_name).is_some() {
        format!("floor {floor_name} = {floor}")
    } else {
        format!("floor name `{floor_name}` not understood, truth floor set to 0")
    };
    rec.meta = Metadata {
        source_format: SourceFormat::Ilc2020,
        path: path.display().to_string(),
        device,
        site,
        floor: floor_name,
        start_unix_ns: start_ms.saturating_mul(1_000_000),
        frame: SiteFrame {
            description: format!(
                "Microsoft ILC floor-plan frame of site {} ({}), {floor_note}: metres, x to the right and y up \
                 on the floor plan, origin at the plan's lower-left corner (its 'north' is the plan's up, not \
                 geographic north)",
                header.site_name, header.site_id
            ),
            origin_lat_deg: None,
            origin_lon_deg: None,
        },
        floor_plan: plan,
    };
    rec.stats = stats;
    rec.validate().map_err(|e| ReadError::Invalid { path: path.to_path_buf(), source: e })?;
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(strict: bool) -> ReadOptions {
        ReadOptions { strict, ..ReadOptions::default() }
    }

    #[test]
    fn a_mangled_start_time_is_the_headers_fault_a_mangled_record_time_the_records() {
        // Digits added to the start time: every stream's first record is 31 years from it.
        let bad = |t: &str| read(Path::new("a.txt"), t.as_bytes(), &opts(true)).unwrap_err();
        match bad(&SMALL.replace("startTime:1000000", "startTime:1000000000000")) {
            ReadError::Malformed { line, field, .. } => assert_eq!((line, field.as_str()), (1, "header.startTime")),
            e => panic!("{e}"),
        }
        // One record far from the rest: that record's line.
        match bad(&SMALL.replace("1000500\tTYPE_WAYPOINT", "1000500000\tTYPE_WAYPOINT")) {
            ReadError::Malformed { line, field, .. } => {
                assert_eq!((line, field.as_str()), (13, "TYPE_WAYPOINT.time_ms"))
            }
            e => panic!("{e}"),
        }
        // Lenient: the header's start is dropped and counted, the walk starts at its first record.
        let r = read(
            Path::new("a.txt"),
            SMALL.replace("startTime:1000000", "startTime:1000000000000").as_bytes(),
            &opts(false),
        )
        .unwrap();
        assert_eq!(r.stats.skipped.get("header_start_time"), Some(&1));
    }

    const SMALL: &str = "#\tstartTime:1000000\n\
#\tSiteID:s1\tSiteName:Mall\tFloorId:f\tFloorName:F2\n\
#\tBrand:ACME\tModel:X1\n\
1000010\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3\n\
1000030\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.7\t3\n\
1000020\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.6\t3\n\
1000010\tTYPE_ROTATION_VECTOR\t0.0\t0.0\t0.6\t3\n\
1000010\tTYPE_GYROSCOPE_UNCALIBRATED\t0.1\t0.2\t0.3\t0.01\t0.02\t0.03\t3\n\
1000010\tTYPE_ACCELEROMETER_UNCALIBRATED\t0.1\t0.2\t0.3\t0\t0\t0\t3\n\
1002000\tTYPE_WIFI\tnet\tAA:BB:CC:DD:EE:01\t-50\t2412\t1001900\n\
1002000\tTYPE_WIFI\t\tAA:BB:CC:DD:EE:02\t-60\t5180\t999000\n\
1002000\tTYPE_WIFI\tnet\taa:bb:cc:dd:ee:01\t-45\t2412\t1001950\n\
1000500\tTYPE_WAYPOINT\t10.5\t20.25\n\
1000600\tTYPE_NEW_THING\t1\n\
#\tendTime:1003000\n";

    #[test]
    fn a_small_file_reads_with_sorting_stale_and_duplicates_handled() {
        let r = read(Path::new("mem/path_data_files/a.txt"), SMALL.as_bytes(), &opts(true)).unwrap();
        assert_eq!(r.meta.device, "ACME X1");
        assert_eq!(r.meta.floor, "F2");
        assert_eq!(r.meta.start_unix_ns, 1_000_000_000_000);
        assert_eq!(r.accel_mps2.t_s, vec![0.01, 0.02, 0.03]);
        assert_eq!(r.accel_mps2.xyz[1][2], 9.6);
        // Out of order: accel at 20 after 30, rotation at 10 after 20, waypoint at 500 after 2000.
        assert_eq!(r.stats.out_of_order, 3);
        let q = r.orientation_ref.q_nav_device[0];
        assert!((q[0] - 0.8).abs() < 1e-12 && (q[3] - 0.6).abs() < 1e-12);
        assert_eq!(r.gyro_uncal_rps.bias[0], [0.01, 0.02, 0.03]);
        assert_eq!(r.wifi.len(), 1);
        assert_eq!(r.stats.stale_wifi, 1);
        assert_eq!(r.stats.duplicate_wifi, 1);
        assert_eq!(r.wifi[0].obs.len(), 1);
        assert_eq!(r.wifi[0].obs[0].rss_dbm, -45.0);
        assert_eq!(r.bssids, vec!["aa:bb:cc:dd:ee:01".to_string()]);
        assert_eq!(r.ssids, vec!["net".to_string()]);
        assert_eq!(r.truth, vec![TruthPoint { t_s: 0.5, x_m: 10.5, y_m: 20.25, floor: 1 }]);
        assert_eq!(r.stats.unknown_types.get("TYPE_NEW_THING"), Some(&1));
        assert_eq!(r.stats.ignored_types.get("TYPE_ACCELEROMETER_UNCALIBRATED"), Some(&1));
        assert_eq!(r.stats.records.get("TYPE_WIFI"), Some(&3));
    }

    #[test]
    fn strict_stops_at_the_first_bad_line_and_lenient_counts_it() {
        let bad = SMALL.replace("1000030\tTYPE_ACCELEROMETER\t0.1", "1000030\tTYPE_ACCELEROMETER\tNaN");
        match read(Path::new("a.txt"), bad.as_bytes(), &opts(true)) {
            Err(ReadError::Malformed { line, field, .. }) => {
                assert_eq!(line, 5);
                assert_eq!(field, "TYPE_ACCELEROMETER.x");
            }
            other => panic!("{other:?}"),
        }
        let r = read(Path::new("a.txt"), bad.as_bytes(), &opts(false)).unwrap();
        assert_eq!(r.accel_mps2.len(), 2);
        assert_eq!(r.stats.skipped.get("not_finite"), Some(&1));
    }

    #[test]
    fn a_file_without_its_trailer_or_cut_mid_line_is_truncated() {
        let cut = &SMALL[..SMALL.find("#\tendTime").unwrap()];
        assert!(matches!(read(Path::new("a.txt"), cut.as_bytes(), &opts(true)), Err(ReadError::Truncated { .. })));
        let mid = &SMALL[..SMALL.find("\t2412\t1001950").unwrap() + 3];
        match read(Path::new("a.txt"), mid.as_bytes(), &opts(true)) {
            Err(ReadError::Truncated { line: Some(12), .. }) => {}
            other => panic!("{other:?}"),
        }
        let r = read(Path::new("a.txt"), mid.as_bytes(), &opts(false)).unwrap();
        assert_eq!(r.stats.skipped.get("truncated"), Some(&2));
    }

    #[test]
    fn a_byte_order_mark_and_crlf_line_endings_read_identically() {
        let clean = read(Path::new("a.txt"), SMALL.as_bytes(), &opts(true)).unwrap();
        let bom = format!("\u{feff}{SMALL}");
        let crlf = SMALL.replace('\n', "\r\n");
        for text in [bom.clone(), crlf, format!("\u{feff}{}", SMALL.replace('\n', "\r\n"))] {
            let r = read(Path::new("a.txt"), text.as_bytes(), &opts(true)).unwrap();
            assert_eq!(r.stats.unknown_types, clean.stats.unknown_types, "the header is not a record type");
            assert_eq!((r.meta.start_unix_ns, &r.meta.device), (clean.meta.start_unix_ns, &clean.meta.device));
            assert_eq!(r.accel_mps2, clean.accel_mps2);
            assert_eq!(r.wifi, clean.wifi);
            assert_eq!(r.truth, clean.truth);
        }
        // A cut file with a byte-order mark is still recognised as cut.
        let cut = &bom[..bom.find("#\tendTime").unwrap()];
        assert!(matches!(read(Path::new("a.txt"), cut.as_bytes(), &opts(true)), Err(ReadError::Truncated { .. })));
    }

    /// A 20 s log: header, accelerometer and gyroscope at 50 Hz, a WiFi scan every 2 s, a waypoint every 5 s.
    fn walk_20s() -> String {
        let mut s = String::from("#\tstartTime:1000000\n#\tSiteID:s1\tFloorName:F2\n#\tBrand:ACME\tModel:X1\n");
        for i in 0..1000 {
            let t = 1_000_000 + 20 * i;
            let z = 9.8 + (i as f64 * 0.25).sin();
            s.push_str(&format!(
                "{t}\tTYPE_ACCELEROMETER\t0.1\t0.2\t{z}\t3\n{t}\tTYPE_GYROSCOPE\t0.01\t0.02\t0.03\t3\n"
            ));
            if i % 100 == 50 {
                s.push_str(&format!("{t}\tTYPE_WIFI\tnet\taa:bb:cc:dd:ee:01\t-50\t2412\t{t}\n"));
            }
            if i % 250 == 0 {
                s.push_str(&format!("{t}\tTYPE_WAYPOINT\t{}\t2.0\n", i / 50));
            }
        }
        s.push_str("#\tendTime:1020000\n");
        s
    }

    #[test]
    fn a_concatenated_log_is_an_error_naming_the_line_or_dropped_and_counted() {
        let one = walk_20s();
        let twice = format!("{one}{one}");
        let first_of_copy_2 = one.lines().count() as u64 + 4;
        match read(Path::new("a.txt"), twice.as_bytes(), &opts(true)) {
            Err(ReadError::Malformed { line, field, reason, .. }) => {
                assert_eq!((line, field.as_str()), (first_of_copy_2, "TYPE_ACCELEROMETER.time_ms"), "{reason}");
                assert!(reason.contains("goes back 19.98 s"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        let once = read(Path::new("a.txt"), one.as_bytes(), &opts(false)).unwrap();
        let r = read(Path::new("a.txt"), twice.as_bytes(), &opts(false)).unwrap();
        assert_eq!(
            (&r.accel_mps2, &r.gyro_rps, &r.wifi, &r.truth),
            (&once.accel_mps2, &once.gyro_rps, &once.wifi, &once.truth)
        );
        assert!((r.duration_s() - once.duration_s()).abs() < 1e-12);
        let back = |s: &str| r.stats.plausibility.get(s).and_then(|m| m.get("time_backwards")).copied();
        assert_eq!(
            (back("accel"), back("gyro"), back("wifi"), back("truth")),
            (Some(1000), Some(1000), Some(10), Some(4))
        );
    }

    #[test]
    fn a_negative_or_far_future_timestamp_is_an_error_or_dropped() {
        for (bad, field) in [("-1", "TYPE_ACCELEROMETER.time_ms"), ("11800000", "TYPE_ACCELEROMETER.time_ms")] {
            let text = SMALL.replace("1000020\tTYPE_ACCELEROMETER", &format!("{bad}\tTYPE_ACCELEROMETER"));
            match read(Path::new("a.txt"), text.as_bytes(), &opts(true)) {
                Err(ReadError::Malformed { line: 6, field: f, .. }) => assert_eq!(f, field),
                other => panic!("{bad}: {other:?}"),
            }
            let r = read(Path::new("a.txt"), text.as_bytes(), &opts(false)).unwrap();
            assert_eq!(r.accel_mps2.t_s, vec![0.01, 0.03], "{bad}");
            assert!((r.duration_s() - 1.99).abs() < 1e-9, "{bad}: {}", r.duration_s());
            assert_eq!(r.stats.plausibility["accel"].values().sum::<u64>(), 1, "{bad}");
        }
    }

    #[test]
    fn header_only_is_empty() {
        let e = read(Path::new("a.txt"), b"#\tstartTime:1\n#\tendTime:2\n", &opts(true)).unwrap_err();
        assert!(matches!(e, ReadError::Empty { .. }));
    }

    #[test]
    fn floor_names_follow_the_convention() {
        assert_eq!(floor_number("F1"), Some(0));
        assert_eq!(floor_number("F2"), Some(1));
        assert_eq!(floor_number("1F"), Some(0));
        assert_eq!(floor_number("B1"), Some(-1));
        assert_eq!(floor_number("B2"), Some(-2));
        assert_eq!(floor_number("3"), Some(3));
        assert_eq!(floor_number("LG"), None);
    }

    #[test]
    fn rotation_vectors_become_unit_quaternions() {
        let q = rotation_vector_to_quat(0.0, 0.0, (0.5f64).sin(), None).unwrap();
        assert!((q[0] - (0.5f64).cos()).abs() < 1e-12);
        assert!(rotation_vector_to_quat(1.0, 1.0, 0.0, None).is_err());
        let q = rotation_vector_to_quat(0.0, 0.0, 1.0, Some(1.0)).unwrap();
        assert!((q[0] - q[3]).abs() < 1e-12 && (q[0] * q[0] + q[3] * q[3] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn floor_info_is_parsed_as_json_with_lines_and_fields() {
        let t = "{\n  \"map_info\": {\n    \"height\": 219.7,\n    \"width\": 236.7\n  }\n}";
        assert_eq!(floor_dims(t), Ok([236.7, 219.7]));
        let (line, field, _) = floor_dims("{\n\"map_info\": {\"width\": \"x\", \"height\": 2}}").unwrap_err();
        assert_eq!((line, field.as_str()), (2, "map_info.width"));
        let (_, field, reason) = floor_dims("{\"map_info\": {\"height\": 10, \"width\": 20}, \"x\": [1,").unwrap_err();
        assert!(field == "floor_info" && reason.starts_with("not valid JSON"), "{field}: {reason}");
        let (_, field, reason) = floor_dims("{bad").unwrap_err();
        assert!(field == "floor_info" && reason.starts_with("not valid JSON"), "{field}: {reason}");
        let (_, field, reason) = floor_dims("{\"map_info\": {\"width\": 3}}").unwrap_err();
        assert_eq!((field.as_str(), reason.as_str()), ("map_info.height", "missing"));
    }
}
