//! indoornav's own canonical format: a directory of plain CSV files, one per stream, with the unit in every
//! column name, and a `meta.toml` (see `docs/formats/canonical.md`). Floats are written in their shortest
//! form that parses back to the same bits, so writing and reading gives back an identical recording.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use indoornav_core::recording::{
    BleObs, FloorPlan, Metadata, QuatSeries, ReadStats, Recording, ScalarSeries, SiteFrame, SourceFormat, TruthPoint,
    UncalibratedSeries, Vec3Series, WifiObs, WifiScan,
};
use toml::{Table, Value};

use indoornav_core::config::ReaderConfig;
use indoornav_core::plausibility::{TimeLimits, ValueLimits};

use crate::checks::{self, judge_times, judge_values, retain_mask, tally};
use crate::error::ReadError;
use crate::source::{self, for_each_line, shown, LineError, Policy};
use crate::ReadOptions;

/// The file that makes a directory a canonical recording.
pub const META_FILE: &str = "meta.toml";
/// The value of `format` in `meta.toml`.
pub const FORMAT_NAME: &str = "indoornav-canonical";
/// The version of the layout this code writes and reads.
pub const FORMAT_VERSION: i64 = 1;

/// True when `dir` holds a `meta.toml`.
pub fn is_canonical_dir(dir: &Path) -> bool {
    dir.join(META_FILE).is_file()
}

// ---------------------------------------------------------------------------------------------------------
// Writing

/// Shortest decimal text that parses back to exactly `v`.
fn f(out: &mut String, v: f64) {
    // Rust's `Debug` for f64 is the shortest round-trip representation (with an exponent for very large or
    // small magnitudes).
    let _ = write!(out, "{v:?}");
}

/// A CSV field, quoted when it holds a comma, a quote or surrounding spaces.
fn text_field(out: &mut String, s: &str) {
    if s.contains([',', '"']) || s.trim() != s {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

fn write_file(dir: &Path, name: &str, content: &str) -> Result<(), ReadError> {
    let p = dir.join(name);
    std::fs::write(&p, content).map_err(|e| ReadError::io(&p, &e))
}

fn vec3_csv(header: &str, s: &Vec3Series) -> String {
    let mut out = String::with_capacity(64 * s.len() + 64);
    out.push_str(header);
    out.push('\n');
    for (t, v) in s.t_s.iter().zip(&s.xyz) {
        f(&mut out, *t);
        for c in v {
            out.push(',');
            f(&mut out, *c);
        }
        out.push('\n');
    }
    out
}

fn uncal_csv(header: &str, s: &UncalibratedSeries) -> String {
    let mut out = String::with_capacity(100 * s.len() + 64);
    out.push_str(header);
    out.push('\n');
    for ((t, r), b) in s.t_s.iter().zip(&s.raw).zip(&s.bias) {
        f(&mut out, *t);
        for c in r.iter().chain(b) {
            out.push(',');
            f(&mut out, *c);
        }
        out.push('\n');
    }
    out
}

fn check_text(what: &str, s: &str) -> Result<(), String> {
    if s.contains(['\n', '\r']) {
        return Err(format!("{what} {s:?} contains a line break, which the canonical CSV files cannot hold"));
    }
    Ok(())
}

fn stats_table(s: &ReadStats) -> Table {
    let mut t = Table::new();
    let count = |v: u64| Value::Integer(i64::try_from(v).unwrap_or(i64::MAX));
    t.insert("lines".into(), count(s.lines));
    t.insert("out_of_order".into(), count(s.out_of_order));
    t.insert("stale_wifi".into(), count(s.stale_wifi));
    t.insert("duplicate_wifi".into(), count(s.duplicate_wifi));
    for (name, map) in [
        ("skipped", &s.skipped),
        ("unknown_types", &s.unknown_types),
        ("ignored_types", &s.ignored_types),
        ("records", &s.records),
    ] {
        let sub: Table = map.iter().map(|(k, v)| (k.clone(), count(*v))).collect();
        t.insert(name.into(), Value::Table(sub));
    }
    let checks: Table = s
        .plausibility
        .iter()
        .map(|(stream, m)| {
            let sub: Table = m.iter().map(|(k, v)| (k.clone(), count(*v))).collect();
            (stream.clone(), Value::Table(sub))
        })
        .collect();
    t.insert("plausibility".into(), Value::Table(checks));
    t
}

fn meta_toml(rec: &Recording) -> String {
    let m = &rec.meta;
    let mut t = Table::new();
    t.insert("format".into(), Value::String(FORMAT_NAME.into()));
    t.insert("version".into(), Value::Integer(FORMAT_VERSION));
    t.insert("source_format".into(), Value::String(m.source_format.name().into()));
    t.insert("source_path".into(), Value::String(m.path.clone()));
    t.insert("device".into(), Value::String(m.device.clone()));
    t.insert("site".into(), Value::String(m.site.clone()));
    t.insert("floor".into(), Value::String(m.floor.clone()));
    t.insert("start_unix_ns".into(), Value::Integer(m.start_unix_ns));
    let mut frame = Table::new();
    frame.insert("description".into(), Value::String(m.frame.description.clone()));
    if let Some(v) = m.frame.origin_lat_deg {
        frame.insert("origin_lat_deg".into(), Value::Float(v));
    }
    if let Some(v) = m.frame.origin_lon_deg {
        frame.insert("origin_lon_deg".into(), Value::Float(v));
    }
    t.insert("frame".into(), Value::Table(frame));
    if let Some(p) = &m.floor_plan {
        let mut fp = Table::new();
        fp.insert("image_path".into(), Value::String(p.image_path.clone()));
        fp.insert("x_min_m".into(), Value::Float(p.x_min_m));
        fp.insert("y_min_m".into(), Value::Float(p.y_min_m));
        fp.insert("width_m".into(), Value::Float(p.width_m));
        fp.insert("height_m".into(), Value::Float(p.height_m));
        t.insert("floor_plan".into(), Value::Table(fp));
    }
    t.insert("stats".into(), Value::Table(stats_table(&rec.stats)));
    let body = toml::to_string(&t).unwrap_or_default();
    format!("# indoornav canonical recording (docs/formats/canonical.md)\n{body}")
}

/// Writes `rec` as a canonical directory at `dir` (created if needed; our files in it are replaced).
pub fn write_canonical(rec: &Recording, dir: &Path) -> Result<(), ReadError> {
    rec.validate().map_err(|e| ReadError::Invalid { path: dir.to_path_buf(), source: e })?;
    let invalid = |reason: String| ReadError::Invalid {
        path: dir.to_path_buf(),
        source: indoornav_core::Error::invalid("recording", reason),
    };
    for s in rec.bssids.iter().chain(&rec.ssids).chain(&rec.ble_ids) {
        check_text("the name", s).map_err(invalid)?;
    }
    if let Some(k) = rec.wifi.iter().position(|s| s.obs.is_empty()) {
        return Err(invalid(format!("WiFi scan {k} is empty; the canonical files keep scans by their rows")));
    }
    std::fs::create_dir_all(dir).map_err(|e| ReadError::io(dir, &e))?;

    write_file(dir, "accel.csv", &vec3_csv("t_s,x_mps2,y_mps2,z_mps2", &rec.accel_mps2))?;
    write_file(dir, "gyro.csv", &vec3_csv("t_s,x_rps,y_rps,z_rps", &rec.gyro_rps))?;
    write_file(dir, "mag.csv", &vec3_csv("t_s,x_ut,y_ut,z_ut", &rec.mag_ut))?;
    write_file(
        dir,
        "gyro_uncal.csv",
        &uncal_csv("t_s,x_rps,y_rps,z_rps,bias_x_rps,bias_y_rps,bias_z_rps", &rec.gyro_uncal_rps),
    )?;
    write_file(
        dir,
        "mag_uncal.csv",
        &uncal_csv("t_s,x_ut,y_ut,z_ut,bias_x_ut,bias_y_ut,bias_z_ut", &rec.mag_uncal_ut),
    )?;

    let mut out = String::from("t_s,pressure_hpa\n");
    for (t, v) in rec.pressure_hpa.t_s.iter().zip(&rec.pressure_hpa.value) {
        f(&mut out, *t);
        out.push(',');
        f(&mut out, *v);
        out.push('\n');
    }
    write_file(dir, "pressure.csv", &out)?;

    let mut out = String::from("t_s,qw,qx,qy,qz\n");
    for (t, q) in rec.orientation_ref.t_s.iter().zip(&rec.orientation_ref.q_nav_device) {
        f(&mut out, *t);
        for c in q {
            out.push(',');
            f(&mut out, *c);
        }
        out.push('\n');
    }
    write_file(dir, "orientation.csv", &out)?;

    let mut out = String::from("bssid,ssid\n");
    for (b, s) in rec.bssids.iter().zip(&rec.ssids) {
        text_field(&mut out, b);
        out.push(',');
        text_field(&mut out, s);
        out.push('\n');
    }
    write_file(dir, "aps.csv", &out)?;

    let mut out = String::from("scan,t_s,bssid,rss_dbm,freq_mhz,last_seen_s\n");
    for (k, scan) in rec.wifi.iter().enumerate() {
        for o in &scan.obs {
            let _ = write!(out, "{k},");
            f(&mut out, scan.t_s);
            out.push(',');
            text_field(&mut out, &rec.bssids[o.ap as usize]);
            out.push(',');
            f(&mut out, o.rss_dbm);
            out.push(',');
            f(&mut out, o.freq_mhz);
            out.push(',');
            if let Some(ls) = o.last_seen_s {
                f(&mut out, ls);
            }
            out.push('\n');
        }
    }
    write_file(dir, "wifi.csv", &out)?;

    let mut out = String::from("id\n");
    for id in &rec.ble_ids {
        text_field(&mut out, id);
        out.push('\n');
    }
    write_file(dir, "beacons.csv", &out)?;

    let mut out = String::from("t_s,id,rss_dbm\n");
    for b in &rec.ble {
        f(&mut out, b.t_s);
        out.push(',');
        text_field(&mut out, &rec.ble_ids[b.beacon as usize]);
        out.push(',');
        f(&mut out, b.rss_dbm);
        out.push('\n');
    }
    write_file(dir, "ble.csv", &out)?;

    let mut out = String::from("t_s,x_m,y_m,floor\n");
    for p in &rec.truth {
        f(&mut out, p.t_s);
        out.push(',');
        f(&mut out, p.x_m);
        out.push(',');
        f(&mut out, p.y_m);
        let _ = writeln!(out, ",{}", p.floor);
    }
    write_file(dir, "truth.csv", &out)?;

    write_file(dir, META_FILE, &meta_toml(rec))
}

// ---------------------------------------------------------------------------------------------------------
// Reading

/// Splits one CSV line into fields, honouring double quotes.
fn split_csv(line: &str) -> Result<Vec<Cow<'_, str>>, String> {
    if !line.contains('"') {
        return Ok(line.split(',').map(Cow::Borrowed).collect());
    }
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut in_quotes = false;
    let mut was_quoted = false;
    while let Some(c) = chars.next() {
        if in_quotes {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    cur.push('"');
                    chars.next();
                } else {
                    in_quotes = false;
                }
            } else {
                cur.push(c);
            }
        } else if c == '"' && cur.is_empty() && !was_quoted {
            in_quotes = true;
            was_quoted = true;
        } else if c == ',' {
            out.push(Cow::Owned(std::mem::take(&mut cur)));
            was_quoted = false;
        } else if was_quoted {
            return Err("text after a closing quote".into());
        } else {
            cur.push(c);
        }
    }
    if in_quotes {
        return Err("a quoted field is not closed".into());
    }
    out.push(Cow::Owned(cur));
    Ok(out)
}

/// One CSV file: its path, and its rows as (line number, fields) with the header mapped to column indices.
struct Table2 {
    path: PathBuf,
    columns: HashMap<String, usize>,
    rows: Vec<(Line, Vec<String>)>,
}

#[derive(Clone, Copy)]
struct Line {
    no: u64,
    unterminated: bool,
}

/// Finds `<name>` or `<name>.gz` in `dir`.
fn stream_file(dir: &Path, name: &str) -> Option<PathBuf> {
    let plain = dir.join(name);
    if plain.is_file() {
        return Some(plain);
    }
    let gz = dir.join(format!("{name}.gz"));
    gz.is_file().then_some(gz)
}

fn load_table(
    dir: &Path,
    name: &str,
    required: &[&str],
    optional: &[&str],
    policy_strict: bool,
    stats: &mut ReadStats,
) -> Result<Option<Table2>, ReadError> {
    let Some(path) = stream_file(dir, name) else { return Ok(None) };
    let bytes = source::load(&path)?;
    let policy = Policy { path: &path, strict: policy_strict };
    let mut columns: Option<HashMap<String, usize>> = None;
    let mut rows = Vec::new();
    let header_err = |reason: String, field: &str| ReadError::Malformed {
        path: path.clone(),
        line: 1,
        field: field.to_string(),
        reason,
    };
    let lines = for_each_line(&bytes, |line| {
        let text = match line.text {
            Ok(t) => t,
            Err(ref e) => return policy.bad_line(stats, &line, e.clone()),
        };
        if text.trim().is_empty() {
            return Ok(());
        }
        let fields = match split_csv(text) {
            Ok(f) => f,
            Err(r) => return policy.bad_line(stats, &line, LineError::new("line", r, "bad_quoting")),
        };
        match &columns {
            None => {
                let mut map = HashMap::new();
                for (i, c) in fields.iter().enumerate() {
                    let c = c.trim();
                    if !required.contains(&c) && !optional.contains(&c) {
                        return Err(header_err(
                            format!(
                                "unknown column {} (known: {})",
                                shown(c),
                                [required, optional].concat().join(", ")
                            ),
                            c,
                        ));
                    }
                    if map.insert(c.to_string(), i).is_some() {
                        return Err(header_err("the column is listed twice".into(), c));
                    }
                }
                if let Some(missing) = required.iter().find(|r| !map.contains_key(**r)) {
                    return Err(header_err("required column missing from the header".into(), missing));
                }
                columns = Some(map);
            }
            Some(_) => rows.push((
                Line { no: line.no, unterminated: line.unterminated },
                fields.into_iter().map(Cow::into_owned).collect(),
            )),
        }
        Ok(())
    })?;
    stats.lines += lines;
    let Some(columns) = columns else { return Ok(None) };
    Ok(Some(Table2 { path, columns, rows }))
}

impl Table2 {
    fn get<'a>(&self, row: &'a [String], col: &str) -> Option<&'a str> {
        self.columns.get(col).and_then(|i| row.get(*i)).map(String::as_str)
    }

    fn num(&self, row: &[String], col: &str) -> Result<f64, LineError> {
        let s = self.get(row, col).ok_or_else(|| LineError::missing(col))?;
        source::num(s, &|| col.to_string())
    }

    fn opt_num(&self, row: &[String], col: &str) -> Result<Option<f64>, LineError> {
        match self.get(row, col) {
            None => Ok(None),
            Some(s) if s.trim().is_empty() => Ok(None),
            Some(s) => source::num(s, &|| col.to_string()).map(Some),
        }
    }

    /// Calls `f` on each row; bad rows are handled by the policy.
    fn each(
        &self,
        strict: bool,
        stats: &mut ReadStats,
        mut f: impl FnMut(&Table2, &[String], u64) -> Result<(), LineError>,
    ) -> Result<(), ReadError> {
        let policy = Policy { path: &self.path, strict };
        for (line, row) in &self.rows {
            if row.len() != self.columns.len() {
                let e = LineError::new(
                    "line",
                    format!("{} fields, the header has {}", row.len(), self.columns.len()),
                    "field_count",
                );
                policy.bad_line(
                    stats,
                    &source::Line { no: line.no, text: Ok(""), unterminated: line.unterminated },
                    e,
                )?;
                continue;
            }
            if let Err(e) = f(self, row, line.no) {
                policy.bad_line(
                    stats,
                    &source::Line { no: line.no, text: Ok(""), unterminated: line.unterminated },
                    e,
                )?;
            }
        }
        Ok(())
    }
}

fn sorted_count<V>(v: &mut [(f64, V)], stats: &mut ReadStats) {
    stats.out_of_order += v.windows(2).filter(|w| w[1].0 < w[0].0).count() as u64;
    source::sort_by_time(v);
}

/// How the plausibility checks run on a canonical directory.
struct Checks<'a> {
    strict: bool,
    /// False for a directory written by indoornav (its `meta.toml` carries the counts of the original read):
    /// its values were checked and its gaps counted when it was first read, so neither is done again.
    fresh: bool,
    reader: &'a ReaderConfig,
}

impl Checks<'_> {
    /// Time checks in file order on the rows that parsed (`lines[i]` is the line of `v[i]`): a time going back
    /// or one wrong time far ahead is an error (strict) or dropped and counted.
    fn times<V>(
        &self,
        t: &Table2,
        stream: &str,
        v: &mut Vec<(f64, V)>,
        lines: &[u64],
        limits: TimeLimits,
        stats: &mut ReadStats,
    ) -> Result<(), ReadError> {
        let times: Vec<f64> = v.iter().map(|r| r.0).collect();
        let what = t.path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        let (verdicts, fault) = judge_times(&what, &|_| "t_s".to_string(), &times, lines, limits.starting_at(0.0));
        if let (true, Some(f)) = (self.strict, fault) {
            return Err(f.into_error(&t.path));
        }
        retain_mask(v, &tally(stream, &verdicts, stats));
        Ok(())
    }

    /// Counts the gaps of a time-sorted sensor stream (fresh directories only).
    fn gaps<V>(&self, stream: &str, v: &[(f64, V)], stats: &mut ReadStats) {
        if self.fresh {
            let t: Vec<f64> = v.iter().map(|r| r.0).collect();
            checks::count_gaps(stream, &t, self.reader.sensor_gap_s, stats);
        }
    }

    fn sensor(&self) -> TimeLimits {
        checks::sensor_limits(self.reader)
    }

    fn events(&self) -> TimeLimits {
        checks::event_limits(self.reader)
    }

    /// Value checks of a time-sorted stream (fresh directories only).
    fn values<V>(
        &self,
        stream: &str,
        v: &mut Vec<(f64, V)>,
        limits: ValueLimits,
        value: impl Fn(&V) -> [f64; 3],
        stats: &mut ReadStats,
    ) {
        if self.fresh {
            let verdicts = judge_values(v.len(), limits, |i| (v[i].0, value(&v[i].1)));
            retain_mask(v, &tally(stream, &verdicts, stats));
        }
    }
}

fn read_vec3(
    dir: &Path,
    name: &str,
    cols: [&str; 3],
    (stream, limits): (&str, ValueLimits),
    ck: &Checks<'_>,
    stats: &mut ReadStats,
) -> Result<Vec3Series, ReadError> {
    let strict = ck.strict;
    let mut req = vec!["t_s"];
    req.extend(cols);
    let Some(t) = load_table(dir, name, &req, &[], strict, stats)? else { return Ok(Vec3Series::default()) };
    let mut v: Vec<(f64, [f64; 3])> = Vec::with_capacity(t.rows.len());
    let mut lines = Vec::with_capacity(t.rows.len());
    t.each(strict, stats, |t, r, line| {
        v.push((t.num(r, "t_s")?, [t.num(r, cols[0])?, t.num(r, cols[1])?, t.num(r, cols[2])?]));
        lines.push(line);
        Ok(())
    })?;
    ck.times(&t, stream, &mut v, &lines, ck.sensor(), stats)?;
    sorted_count(&mut v, stats);
    ck.values(stream, &mut v, limits, |x| *x, stats);
    ck.gaps(stream, &v, stats);
    Ok(Vec3Series { t_s: v.iter().map(|r| r.0).collect(), xyz: v.iter().map(|r| r.1).collect() })
}

fn read_uncal(
    dir: &Path,
    name: &str,
    unit: &str,
    (stream, limits): (&str, ValueLimits),
    ck: &Checks<'_>,
    stats: &mut ReadStats,
) -> Result<UncalibratedSeries, ReadError> {
    let strict = ck.strict;
    let cols: Vec<String> =
        ["x", "y", "z", "bias_x", "bias_y", "bias_z"].iter().map(|c| format!("{c}_{unit}")).collect();
    let mut req = vec!["t_s"];
    req.extend(cols.iter().map(String::as_str));
    let Some(t) = load_table(dir, name, &req, &[], strict, stats)? else {
        return Ok(UncalibratedSeries::default());
    };
    let mut v: Vec<(f64, [[f64; 3]; 2])> = Vec::with_capacity(t.rows.len());
    let mut lines = Vec::with_capacity(t.rows.len());
    t.each(strict, stats, |t, r, line| {
        let mut x = [0.0; 6];
        for (slot, c) in x.iter_mut().zip(&cols) {
            *slot = t.num(r, c)?;
        }
        v.push((t.num(r, "t_s")?, [[x[0], x[1], x[2]], [x[3], x[4], x[5]]]));
        lines.push(line);
        Ok(())
    })?;
    ck.times(&t, stream, &mut v, &lines, ck.sensor(), stats)?;
    sorted_count(&mut v, stats);
    ck.values(stream, &mut v, limits, |x| x[0], stats);
    ck.gaps(stream, &v, stats);
    Ok(UncalibratedSeries {
        t_s: v.iter().map(|r| r.0).collect(),
        raw: v.iter().map(|r| r.1[0]).collect(),
        bias: v.iter().map(|r| r.1[1]).collect(),
    })
}

fn meta_error(path: &Path, text: &str, key: &str, reason: String) -> ReadError {
    let line = text
        .lines()
        .position(|l| l.trim_start().starts_with(key.rsplit('.').next().unwrap_or(key)))
        .map(|i| i as u64 + 1)
        .unwrap_or(1);
    ReadError::Malformed { path: path.to_path_buf(), line, field: key.to_string(), reason }
}

/// Reads `meta.toml` into `meta` and `stats`; true when it has a `[stats]` table.
fn read_meta(dir: &Path, meta: &mut Metadata, stats: &mut ReadStats) -> Result<bool, ReadError> {
    let path = dir.join(META_FILE);
    let bytes = std::fs::read(&path).map_err(|e| ReadError::io(&path, &e))?;
    let text = String::from_utf8(source::strip_bom(&bytes).to_vec()).map_err(|_| ReadError::Malformed {
        path: path.clone(),
        line: 1,
        field: "file".into(),
        reason: "not valid UTF-8 text".into(),
    })?;
    let table: Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e.span().map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count() as u64).unwrap_or(1);
        ReadError::Malformed { path: path.clone(), line, field: "toml".into(), reason: e.message().to_string() }
    })?;
    let err = |key: &str, reason: String| meta_error(&path, &text, key, reason);
    let string = |t: &Table, key: &str, dotted: &str| -> Result<Option<String>, ReadError> {
        match t.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(_) => Err(err(dotted, "must be a string".into())),
        }
    };
    let float = |t: &Table, key: &str, dotted: &str| -> Result<Option<f64>, ReadError> {
        match t.get(key) {
            None => Ok(None),
            Some(Value::Float(v)) if v.is_finite() => Ok(Some(*v)),
            Some(Value::Integer(v)) => Ok(Some(*v as f64)),
            Some(_) => Err(err(dotted, "must be a finite number".into())),
        }
    };
    let count = |v: &Value, dotted: &str| -> Result<u64, ReadError> {
        match v {
            Value::Integer(i) if *i >= 0 => Ok(*i as u64),
            _ => Err(err(dotted, "must be a non-negative integer".into())),
        }
    };
    if let Some(f) = string(&table, "format", "format")? {
        if f != FORMAT_NAME {
            return Err(err("format", format!("{} is not `{FORMAT_NAME}`", shown(&f))));
        }
    }
    if let Some(v) = table.get("version") {
        if v.as_integer() != Some(FORMAT_VERSION) {
            return Err(err("version", format!("version {v} is not {FORMAT_VERSION}, the one this build reads")));
        }
    }
    if let Some(name) = string(&table, "source_format", "source_format")? {
        meta.source_format = SourceFormat::from_name(&name)
            .ok_or_else(|| err("source_format", format!("{} is not a format name", shown(&name))))?;
    }
    if let Some(p) = string(&table, "source_path", "source_path")? {
        meta.path = p;
    }
    meta.device = string(&table, "device", "device")?.unwrap_or_default();
    meta.site = string(&table, "site", "site")?.unwrap_or_default();
    meta.floor = string(&table, "floor", "floor")?.unwrap_or_default();
    if let Some(v) = table.get("start_unix_ns") {
        meta.start_unix_ns = v.as_integer().ok_or_else(|| err("start_unix_ns", "must be an integer".into()))?;
    }
    if let Some(v) = table.get("frame") {
        let Value::Table(fr) = v else { return Err(err("frame", "must be a table".into())) };
        meta.frame = SiteFrame {
            description: string(fr, "description", "frame.description")?.unwrap_or_default(),
            origin_lat_deg: float(fr, "origin_lat_deg", "frame.origin_lat_deg")?,
            origin_lon_deg: float(fr, "origin_lon_deg", "frame.origin_lon_deg")?,
        };
    }
    if let Some(v) = table.get("floor_plan") {
        let Value::Table(fp) = v else { return Err(err("floor_plan", "must be a table".into())) };
        let need = |k: &str| -> Result<f64, ReadError> {
            float(fp, k, &format!("floor_plan.{k}"))?.ok_or_else(|| err(&format!("floor_plan.{k}"), "missing".into()))
        };
        meta.floor_plan = Some(FloorPlan {
            image_path: string(fp, "image_path", "floor_plan.image_path")?.unwrap_or_default(),
            x_min_m: need("x_min_m")?,
            y_min_m: need("y_min_m")?,
            width_m: need("width_m")?,
            height_m: need("height_m")?,
        });
    }
    let has_stats = table.contains_key("stats");
    if let Some(v) = table.get("stats") {
        let Value::Table(st) = v else { return Err(err("stats", "must be a table".into())) };
        for (k, v) in st {
            let dotted = format!("stats.{k}");
            match k.as_str() {
                "lines" => stats.lines = count(v, &dotted)?,
                "out_of_order" => stats.out_of_order = count(v, &dotted)?,
                "stale_wifi" => stats.stale_wifi = count(v, &dotted)?,
                "duplicate_wifi" => stats.duplicate_wifi = count(v, &dotted)?,
                "skipped" | "unknown_types" | "ignored_types" | "records" => {
                    let Value::Table(sub) = v else { return Err(err(&dotted, "must be a table".into())) };
                    let mut map = BTreeMap::new();
                    for (name, c) in sub {
                        map.insert(name.clone(), count(c, &format!("{dotted}.{name}"))?);
                    }
                    match k.as_str() {
                        "skipped" => stats.skipped = map,
                        "unknown_types" => stats.unknown_types = map,
                        "ignored_types" => stats.ignored_types = map,
                        _ => stats.records = map,
                    }
                }
                "plausibility" => {
                    let Value::Table(streams) = v else { return Err(err(&dotted, "must be a table".into())) };
                    for (stream, sub) in streams {
                        let at = format!("{dotted}.{stream}");
                        let Value::Table(sub) = sub else { return Err(err(&at, "must be a table".into())) };
                        let m = stats.plausibility.entry(stream.clone()).or_default();
                        for (code, c) in sub {
                            m.insert(code.clone(), count(c, &format!("{at}.{code}"))?);
                        }
                    }
                }
                _ => return Err(err(&dotted, "unknown key".into())),
            }
        }
    }
    Ok(has_stats)
}

/// Reads a canonical directory (or its `meta.toml`).
pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<Recording, ReadError> {
    let dir = if path.is_dir() { path.to_path_buf() } else { path.parent().unwrap_or(Path::new(".")).to_path_buf() };
    if !is_canonical_dir(&dir) {
        return Err(ReadError::UnknownFormat {
            path: path.to_path_buf(),
            reason: format!("a canonical recording is a directory with a {META_FILE}"),
        });
    }
    let strict = opts.strict;
    let mut rec = Recording::default();
    rec.meta.source_format = SourceFormat::Canonical;
    rec.meta.path = dir.display().to_string();
    // Counts of this read (lines, out of order, skipped) add to those the meta file carries over from the
    // original source.
    let mut here = ReadStats::default();
    let mut carried = ReadStats::default();
    let has_stats = read_meta(&dir, &mut rec.meta, &mut carried)?;
    let ck = Checks { strict, fresh: !has_stats, reader: &opts.reader };

    let h = &mut here;
    rec.accel_mps2 =
        read_vec3(&dir, "accel.csv", ["x_mps2", "y_mps2", "z_mps2"], ("accel", ValueLimits::accel()), &ck, h)?;
    rec.gyro_rps = read_vec3(&dir, "gyro.csv", ["x_rps", "y_rps", "z_rps"], ("gyro", ValueLimits::gyro()), &ck, h)?;
    rec.mag_ut = read_vec3(&dir, "mag.csv", ["x_ut", "y_ut", "z_ut"], ("mag", ValueLimits::mag()), &ck, h)?;
    rec.gyro_uncal_rps = read_uncal(&dir, "gyro_uncal.csv", "rps", ("gyro_uncal", ValueLimits::gyro()), &ck, h)?;
    rec.mag_uncal_ut = read_uncal(&dir, "mag_uncal.csv", "ut", ("mag_uncal", ValueLimits::mag()), &ck, h)?;

    if let Some(t) = load_table(&dir, "pressure.csv", &["t_s", "pressure_hpa"], &[], strict, &mut here)? {
        let mut v: Vec<(f64, f64)> = Vec::new();
        let mut lines = Vec::new();
        t.each(strict, &mut here, |t, r, line| {
            v.push((t.num(r, "t_s")?, t.num(r, "pressure_hpa")?));
            lines.push(line);
            Ok(())
        })?;
        ck.times(&t, "pressure", &mut v, &lines, ck.sensor(), &mut here)?;
        sorted_count(&mut v, &mut here);
        ck.values("pressure", &mut v, ValueLimits::pressure(), |p| [*p, 0.0, 0.0], &mut here);
        ck.gaps("pressure", &v, &mut here);
        rec.pressure_hpa =
            ScalarSeries { t_s: v.iter().map(|r| r.0).collect(), value: v.iter().map(|r| r.1).collect() };
    }

    if let Some(t) = load_table(&dir, "orientation.csv", &["t_s", "qw", "qx", "qy", "qz"], &[], strict, &mut here)? {
        let mut v: Vec<(f64, [f64; 4])> = Vec::new();
        let mut lines = Vec::new();
        t.each(strict, &mut here, |t, r, line| {
            let q = [t.num(r, "qw")?, t.num(r, "qx")?, t.num(r, "qy")?, t.num(r, "qz")?];
            let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            if (n - 1.0).abs() > 1e-6 {
                return Err(LineError::new("qw", format!("the quaternion has norm {n}, not 1"), "out_of_range"));
            }
            v.push((t.num(r, "t_s")?, q));
            lines.push(line);
            Ok(())
        })?;
        ck.times(&t, "orientation", &mut v, &lines, ck.sensor(), &mut here)?;
        sorted_count(&mut v, &mut here);
        ck.gaps("orientation", &v, &mut here);
        rec.orientation_ref =
            QuatSeries { t_s: v.iter().map(|r| r.0).collect(), q_nav_device: v.iter().map(|r| r.1).collect() };
    }

    // WiFi. The AP table (aps.csv) is optional; without it APs are numbered in order of appearance.
    let mut ap_index: HashMap<String, u32> = HashMap::new();
    if let Some(t) = load_table(&dir, "aps.csv", &["bssid"], &["ssid"], strict, &mut here)? {
        t.each(strict, &mut here, |t, r, _| {
            let b = t.get(r, "bssid").unwrap_or("").trim().to_ascii_lowercase();
            if b.is_empty() {
                return Err(LineError::new("bssid", "empty", "missing_field"));
            }
            if ap_index.contains_key(&b) {
                return Err(LineError::new("bssid", format!("{} is listed twice", shown(&b)), "duplicate"));
            }
            ap_index.insert(b.clone(), rec.bssids.len() as u32);
            rec.bssids.push(b);
            rec.ssids.push(t.get(r, "ssid").unwrap_or("").to_string());
            Ok(())
        })?;
    }
    if let Some(t) = load_table(
        &dir,
        "wifi.csv",
        &["t_s", "bssid", "rss_dbm"],
        &["scan", "ssid", "freq_mhz", "last_seen_s"],
        strict,
        &mut here,
    )? {
        // (scan key, t_s, ap, obs) per row; a scan is the rows with one `scan` value, or one t_s without it.
        let mut rows: Vec<(f64, (String, WifiObs))> = Vec::new();
        let mut lines = Vec::new();
        let has_scan = t.columns.contains_key("scan");
        t.each(strict, &mut here, |t, r, line| {
            let ts = t.num(r, "t_s")?;
            let b = t.get(r, "bssid").unwrap_or("").trim().to_ascii_lowercase();
            if b.is_empty() {
                return Err(LineError::new("bssid", "empty", "missing_field"));
            }
            let ap = match ap_index.get(&b) {
                Some(a) => *a,
                None => {
                    let a = rec.bssids.len() as u32;
                    ap_index.insert(b.clone(), a);
                    rec.bssids.push(b);
                    rec.ssids.push(String::new());
                    a
                }
            };
            if let Some(s) = t.get(r, "ssid") {
                if rec.ssids[ap as usize].is_empty() {
                    rec.ssids[ap as usize] = s.to_string();
                }
            }
            let key = if has_scan { t.get(r, "scan").unwrap_or("").trim().to_string() } else { format!("{ts:?}") };
            let obs = WifiObs {
                ap,
                rss_dbm: t.num(r, "rss_dbm")?,
                freq_mhz: t.opt_num(r, "freq_mhz")?.unwrap_or(0.0),
                last_seen_s: t.opt_num(r, "last_seen_s")?,
            };
            rows.push((ts, (key, obs)));
            lines.push(line);
            Ok(())
        })?;
        ck.times(&t, "wifi", &mut rows, &lines, ck.events(), &mut here)?;
        let verdicts = judge_values(rows.len(), ValueLimits::rss(), |i| (rows[i].0, [rows[i].1 .1.rss_dbm; 3]));
        retain_mask(&mut rows, &tally("wifi", &verdicts, &mut here));
        let mut scans: Vec<(f64, WifiScan)> = Vec::new();
        let mut last_key: Option<String> = None;
        for (ts, (key, obs)) in rows {
            if last_key.as_deref() == Some(key.as_str()) {
                if let Some((_, scan)) = scans.last_mut() {
                    if let Some(prev) = scan.obs.iter_mut().find(|o| o.ap == obs.ap) {
                        here.duplicate_wifi += 1;
                        if obs.rss_dbm > prev.rss_dbm {
                            *prev = obs;
                        }
                    } else {
                        scan.obs.push(obs);
                    }
                    continue;
                }
            }
            last_key = Some(key);
            scans.push((ts, WifiScan { t_s: ts, obs: vec![obs] }));
        }
        sorted_count(&mut scans, &mut here);
        rec.wifi = scans.into_iter().map(|s| s.1).collect();
    }

    let mut ble_index: HashMap<String, u32> = HashMap::new();
    if let Some(t) = load_table(&dir, "beacons.csv", &["id"], &[], strict, &mut here)? {
        t.each(strict, &mut here, |t, r, _| {
            let id = t.get(r, "id").unwrap_or("").to_string();
            if ble_index.contains_key(&id) {
                return Err(LineError::new("id", format!("{} is listed twice", shown(&id)), "duplicate"));
            }
            ble_index.insert(id.clone(), rec.ble_ids.len() as u32);
            rec.ble_ids.push(id);
            Ok(())
        })?;
    }
    if let Some(t) = load_table(&dir, "ble.csv", &["t_s", "id", "rss_dbm"], &[], strict, &mut here)? {
        let mut v: Vec<(f64, BleObs)> = Vec::new();
        let mut lines = Vec::new();
        t.each(strict, &mut here, |t, r, line| {
            let ts = t.num(r, "t_s")?;
            let rss = t.num(r, "rss_dbm")?;
            let id = t.get(r, "id").unwrap_or("").to_string();
            let beacon = match ble_index.get(&id) {
                Some(b) => *b,
                None => {
                    let b = rec.ble_ids.len() as u32;
                    ble_index.insert(id.clone(), b);
                    rec.ble_ids.push(id);
                    b
                }
            };
            v.push((ts, BleObs { t_s: ts, beacon, rss_dbm: rss }));
            lines.push(line);
            Ok(())
        })?;
        ck.times(&t, "ble", &mut v, &lines, ck.events(), &mut here)?;
        sorted_count(&mut v, &mut here);
        ck.values("ble", &mut v, ValueLimits::rss(), |b| [b.rss_dbm; 3], &mut here);
        rec.ble = v.into_iter().map(|r| r.1).collect();
    }

    if let Some(t) = load_table(&dir, "truth.csv", &["t_s", "x_m", "y_m"], &["floor"], strict, &mut here)? {
        let mut v: Vec<(f64, TruthPoint)> = Vec::new();
        let mut lines = Vec::new();
        t.each(strict, &mut here, |t, r, line| {
            let ts = t.num(r, "t_s")?;
            let floor = match t.get(r, "floor") {
                None => 0,
                Some(s) if s.trim().is_empty() => 0,
                Some(s) => s.trim().parse::<i32>().map_err(|_| {
                    LineError::new("floor", format!("{} is not an integer", shown(s)), "not_an_integer")
                })?,
            };
            v.push((ts, TruthPoint { t_s: ts, x_m: t.num(r, "x_m")?, y_m: t.num(r, "y_m")?, floor }));
            lines.push(line);
            Ok(())
        })?;
        ck.times(&t, "truth", &mut v, &lines, ck.events(), &mut here)?;
        sorted_count(&mut v, &mut here);
        ck.values("truth", &mut v, ValueLimits::repeats_only(3), |p| [p.x_m, p.y_m, p.floor as f64], &mut here);
        rec.truth = v.into_iter().map(|r| r.1).collect();
    }

    // Merge: the carried-over counts describe the original source; this read's skips and re-sorts add on.
    let mut stats = carried;
    if !has_stats {
        stats.lines = here.lines;
    }
    stats.out_of_order += here.out_of_order;
    stats.duplicate_wifi += here.duplicate_wifi;
    for (k, v) in here.skipped {
        *stats.skipped.entry(k).or_insert(0) += v;
    }
    for (stream, m) in here.plausibility {
        for (code, n) in m {
            *stats.plausibility.entry(stream.clone()).or_default().entry(code).or_insert(0) += n;
        }
    }
    rec.stats = stats;
    rec.validate().map_err(|e| ReadError::Invalid { path: dir.clone(), source: e })?;
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_lines_split_with_quotes() {
        assert_eq!(split_csv("a,b,,c").unwrap(), vec!["a", "b", "", "c"]);
        assert_eq!(split_csv("\"a,b\",\"say \"\"hi\"\"\",c").unwrap(), vec!["a,b", "say \"hi\"", "c"]);
        assert!(split_csv("\"open").is_err());
        assert!(split_csv("\"a\"b").is_err());
    }

    fn hand_made(tag: &str, files: &[(&str, &str)]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("indoornav-canonical-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for (name, text) in files {
            std::fs::write(dir.join(name), text).unwrap();
        }
        dir
    }

    #[test]
    fn a_hand_made_directory_reads_with_defaults_for_what_it_leaves_out() {
        let dir = hand_made(
            "hand",
            &[
                ("meta.toml", "device = \"my phone\"\n"),
                ("accel.csv", "t_s,z_mps2,y_mps2,x_mps2\n0.02,9.8,0,0\n0.01,9.7,0,0\n"),
                (
                    "wifi.csv",
                    "t_s,bssid,rss_dbm,ssid\n1.0,AA:00:00:00:00:01,-50,\"cafe, free\"\n1.0,aa:00:00:00:00:02,-60,\n\
                     1.0,aa:00:00:00:00:01,-40,\n3.0,aa:00:00:00:00:02,-61,\n",
                ),
                ("truth.csv", "t_s,x_m,y_m\n0.5,1.5,2.5\n"),
            ],
        );
        let r = read(&dir, &ReadOptions::default()).unwrap();
        assert_eq!(r.meta.source_format, SourceFormat::Canonical);
        assert_eq!(r.meta.device, "my phone");
        assert_eq!(r.accel_mps2.t_s, vec![0.01, 0.02]);
        assert_eq!(r.accel_mps2.xyz[0], [0.0, 0.0, 9.7]);
        assert_eq!(r.stats.out_of_order, 1);
        assert_eq!(r.wifi.len(), 2);
        assert_eq!(r.wifi[0].obs.len(), 2);
        assert_eq!(r.wifi[0].obs[0].rss_dbm, -40.0);
        assert_eq!(r.stats.duplicate_wifi, 1);
        assert_eq!(r.ssids[0], "cafe, free");
        assert_eq!(r.truth[0].floor, 0);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_unit_typo_in_a_header_is_an_error_naming_the_column() {
        let dir = hand_made("typo", &[("meta.toml", ""), ("gyro.csv", "t_s,x_dps,y_rps,z_rps\n0,1,2,3\n")]);
        match read(&dir, &ReadOptions { strict: false, ..ReadOptions::default() }) {
            Err(ReadError::Malformed { line: 1, field, .. }) => assert_eq!(field, "x_dps"),
            other => panic!("{other:?}"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn shortest_floats_round_trip() {
        for v in [0.1, 1.0 / 3.0, 1e-300, 6.02e23, -0.0, 123_456_789.123_456_78, f64::MIN_POSITIVE] {
            let mut s = String::new();
            f(&mut s, v);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
        }
    }
}
