//! The site-map file: one SQLite database per site holding an [`indoornav_core::sitemap::SiteMap`].
//!
//! The schema is documented in `docs/formats/sitemap.md` and versioned: `PRAGMA user_version` holds
//! [`SCHEMA_VERSION`] and `PRAGMA application_id` holds [`APPLICATION_ID`] so any tool can tell an indoornav
//! map from another SQLite file. Readers refuse files from a newer schema with an error naming both versions.
//!
//! Writing is atomic: the map goes into a temporary file in the target's directory, is committed, closed and
//! synced to disk, and only then renamed over the target (and the directory synced). A crash, a kill or a
//! Ctrl-C at any moment leaves either the old file or the complete new one at the target path, never a
//! half-written map; a write that fails removes its temporary file.

use std::fs::{File, OpenOptions};
use std::io::Read;
use std::path::{Path, PathBuf};

use rusqlite::{params, Connection, OpenFlags, OptionalExtension};
use thiserror::Error;

use indoornav_core::magnetic::heading::HeadingCalibration;
use indoornav_core::recording::{FloorPlan, SiteFrame};
use indoornav_core::sitemap::{
    ApEstimate, ApFlag, ApRecord, FloorTransition, MagPath, MagRp, SiteMap, SurveyWalk, WifiRp,
};
use indoornav_core::walkable::{PlanPolygon, PolygonKind, WalkableGrid};
use indoornav_core::wifi::WifiErrorModel;

/// Version of the schema written by this build. Bump it (and document the change) whenever a table or
/// column changes meaning; readers accept every version up to this one.
pub const SCHEMA_VERSION: i64 = 4;

/// `PRAGMA application_id` of indoornav site maps: the ASCII bytes `INSM` (indoornav site map).
pub const APPLICATION_ID: i64 = 0x494E_534D;

/// The first 16 bytes of every SQLite 3 database file.
const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// Why a site-map file could not be read or written.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SiteMapError {
    /// The operating system refused (missing file, permissions, full disk, ...).
    #[error("{}: {reason}", path.display())]
    Io { path: PathBuf, reason: String },

    /// The file is not an SQLite database, or an SQLite database that is not an indoornav site map.
    #[error("{}: not an indoornav site map: {reason}", path.display())]
    NotASiteMap { path: PathBuf, reason: String },

    /// The file claims a schema version this build does not know.
    #[error(
        "{}: site-map schema version {found} is newer than this indoornav supports (version {supported}); \
         upgrade indoornav to read it",
        path.display()
    )]
    NewerVersion { path: PathBuf, found: i64, supported: i64 },

    /// The file is a site map but its content is damaged or inconsistent.
    #[error("{}: corrupt site map: {reason}", path.display())]
    Corrupt { path: PathBuf, reason: String },

    /// The map to be written breaks an invariant of the format (index out of range, non-finite value).
    #[error("{}: cannot write this site map: {reason}", path.display())]
    InvalidMap { path: PathBuf, reason: String },

    /// The caller's progress callback asked to stop; nothing was written at the target path.
    #[error("{}: writing the site map was cancelled; nothing was written", path.display())]
    Cancelled { path: PathBuf },
}

impl SiteMapError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            SiteMapError::Io { path, .. }
            | SiteMapError::NotASiteMap { path, .. }
            | SiteMapError::NewerVersion { path, .. }
            | SiteMapError::Corrupt { path, .. }
            | SiteMapError::InvalidMap { path, .. }
            | SiteMapError::Cancelled { path } => path,
        }
    }
}

/// The schema of version 1 (reproduced in `docs/formats/sitemap.md`); version 2 is it plus
/// [`SCHEMA_V2_SQL`].
pub const SCHEMA_SQL: &str = "\
CREATE TABLE site (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    name TEXT NOT NULL,
    frame_description TEXT NOT NULL,
    origin_lat_deg REAL,
    origin_lon_deg REAL,
    software_version TEXT NOT NULL,
    config_toml TEXT NOT NULL
);
CREATE TABLE floors (
    floor INTEGER PRIMARY KEY
);
CREATE TABLE floor_plan (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    image_path TEXT NOT NULL,
    x_min_m REAL NOT NULL,
    y_min_m REAL NOT NULL,
    width_m REAL NOT NULL,
    height_m REAL NOT NULL
);
CREATE TABLE walks (
    walk INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    device TEXT NOT NULL,
    source_path TEXT NOT NULL,
    truth_points INTEGER NOT NULL,
    labelling_residual_rms_m REAL
);
CREATE TABLE mag_paths (
    path INTEGER PRIMARY KEY,
    walk INTEGER NOT NULL REFERENCES walks (walk),
    floor INTEGER NOT NULL
);
CREATE TABLE mag_rps (
    path INTEGER NOT NULL REFERENCES mag_paths (path),
    seq INTEGER NOT NULL,
    x_m REAL NOT NULL,
    y_m REAL NOT NULL,
    s_m REAL NOT NULL,
    b_ut REAL NOT NULL,
    b_d_ut REAL NOT NULL,
    b_h_ut REAL NOT NULL,
    at_step INTEGER NOT NULL,
    PRIMARY KEY (path, seq)
) WITHOUT ROWID;
CREATE TABLE aps (
    ap INTEGER PRIMARY KEY,
    bssid TEXT NOT NULL UNIQUE,
    ssid TEXT NOT NULL,
    freq_mhz REAL NOT NULL,
    observations INTEGER NOT NULL,
    rss_mean_dbm REAL,
    importance_db REAL,
    flag TEXT,
    x_m REAL,
    y_m REAL,
    path_loss_exponent REAL,
    a_db REAL,
    cov_f64le BLOB,
    hdop REAL,
    rss_residual_std_db REAL
);
CREATE TABLE wifi_rps (
    rp INTEGER PRIMARY KEY,
    walk INTEGER NOT NULL REFERENCES walks (walk),
    t_s REAL NOT NULL,
    x_m REAL NOT NULL,
    y_m REAL NOT NULL,
    floor INTEGER NOT NULL
);
CREATE TABLE wifi_rss (
    rp INTEGER NOT NULL REFERENCES wifi_rps (rp),
    ap INTEGER NOT NULL REFERENCES aps (ap),
    rss_dbm REAL NOT NULL,
    PRIMARY KEY (rp, ap)
) WITHOUT ROWID;
";

/// What version 2 adds: the floor plans' polygons, the walkable space per floor and the site's compass.
/// A version-1 map has none of them: reading one derives the walkable space from its survey paths (the
/// default `[survey]` raster) and leaves it without a compass.
pub const SCHEMA_V2_SQL: &str = "\
CREATE TABLE plan_polygons (
    polygon INTEGER PRIMARY KEY,
    floor INTEGER NOT NULL,
    kind TEXT NOT NULL,
    points_f64le BLOB NOT NULL
);
CREATE TABLE walkable (
    floor INTEGER PRIMARY KEY,
    x0_m REAL NOT NULL,
    y0_m REAL NOT NULL,
    cell_m REAL NOT NULL,
    cols INTEGER NOT NULL,
    rows INTEGER NOT NULL,
    has_plan INTEGER NOT NULL,
    cells BLOB NOT NULL
);
CREATE TABLE heading_calibration (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    rotation_rad REAL NOT NULL,
    sigma_rad REAL NOT NULL,
    walk_sigma_rad REAL NOT NULL,
    steps INTEGER NOT NULL,
    links INTEGER NOT NULL,
    walks INTEGER NOT NULL,
    field_median_ut REAL NOT NULL,
    field_tolerance_ut REAL NOT NULL
);
";

/// What version 3 adds: the WiFi error model learned from the survey (`indoornav_core::wifi::errmodel`),
/// one row holding the table as JSON (its shape is the model's serde form), or no row when the survey could
/// not learn one. A version-2 map has none: preparing it for positioning learns the model from its RPs then
/// (the same survey, the same result), so old maps open and position the same as new ones.
pub const SCHEMA_V3_SQL: &str = "\
CREATE TABLE wifi_error_model (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    model_json TEXT NOT NULL
);
";

/// What version 4 adds: a building's floors (issue 17). Where survey walks changed floor, one row per change
/// (the truth points on either side, the barometer's altitude change when the walk logged one), and the
/// storey height the survey's barometers measured (no row: none did). Older maps have no transitions and no
/// height; the floor tracker then takes `floor.baro.storey_height_m`.
pub const SCHEMA_V4_SQL: &str = "\
CREATE TABLE floor_transitions (
    walk INTEGER NOT NULL REFERENCES walks (walk),
    floor_from INTEGER NOT NULL,
    floor_to INTEGER NOT NULL,
    t_from_s REAL NOT NULL,
    t_to_s REAL NOT NULL,
    from_x_m REAL,
    from_y_m REAL,
    to_x_m REAL,
    to_y_m REAL,
    altitude_change_m REAL
);
CREATE TABLE building (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    storey_height_m REAL NOT NULL
);
";

/// Number of rows between two calls of the progress callback while writing.
const PROGRESS_EVERY_ROWS: usize = 4096;

fn io_err(path: &Path, e: &std::io::Error) -> SiteMapError {
    SiteMapError::Io { path: path.to_path_buf(), reason: e.to_string() }
}

fn sql_write_err(path: &Path, e: &rusqlite::Error) -> SiteMapError {
    SiteMapError::Io { path: path.to_path_buf(), reason: format!("SQLite: {e}") }
}

fn corrupt(path: &Path, reason: impl Into<String>) -> SiteMapError {
    SiteMapError::Corrupt { path: path.to_path_buf(), reason: reason.into() }
}

/// NaN cannot be stored in SQLite (it becomes NULL), so nullable columns map NaN to NULL and back.
fn nan_to_null(v: f64) -> Option<f64> {
    if v.is_nan() {
        None
    } else {
        Some(v)
    }
}

fn null_to_nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// Checks what the format relies on before anything is written, so a bad map is refused with a clear
/// message instead of a constraint failure halfway through.
fn check_map(map: &SiteMap) -> Result<(), String> {
    let finite = |what: &str, v: f64| if v.is_finite() { Ok(()) } else { Err(format!("{what} is {v}, not finite")) };
    if let Some(fp) = &map.floor_plan {
        for (k, v) in
            [("x_min_m", fp.x_min_m), ("y_min_m", fp.y_min_m), ("width_m", fp.width_m), ("height_m", fp.height_m)]
        {
            finite(&format!("floor plan {k}"), v)?;
        }
    }
    let n_walks = map.walks.len();
    for (p, path) in map.mag_paths.iter().enumerate() {
        if path.walk as usize >= n_walks {
            return Err(format!("magnetic path {p} refers to walk {} but the map has {n_walks} walks", path.walk));
        }
        for (i, rp) in path.rps.iter().enumerate() {
            for (k, v) in [
                ("x_m", rp.x_m),
                ("y_m", rp.y_m),
                ("s_m", rp.s_m),
                ("b_ut", rp.b_ut),
                ("b_d_ut", rp.b_d_ut),
                ("b_h_ut", rp.b_h_ut),
            ] {
                finite(&format!("magnetic path {p} RP {i} {k}"), v)?;
            }
        }
    }
    let n_aps = map.aps.len();
    let mut seen = std::collections::HashSet::with_capacity(n_aps);
    for (a, ap) in map.aps.iter().enumerate() {
        if !seen.insert(ap.bssid.as_str()) {
            return Err(format!("AP {a}: BSSID {} appears twice", ap.bssid));
        }
        finite(&format!("AP {a} freq_mhz"), ap.freq_mhz)?;
        if let Some(e) = &ap.estimate {
            for (k, v) in
                [("x_m", e.x_m), ("y_m", e.y_m), ("path_loss_exponent", e.path_loss_exponent), ("a_db", e.a_db)]
            {
                finite(&format!("AP {a} estimate {k}"), v)?;
            }
        }
    }
    for (r, rp) in map.wifi_rps.iter().enumerate() {
        if rp.walk as usize >= n_walks {
            return Err(format!("WiFi RP {r} refers to walk {} but the map has {n_walks} walks", rp.walk));
        }
        for (k, v) in [("t_s", rp.t_s), ("x_m", rp.x_m), ("y_m", rp.y_m)] {
            finite(&format!("WiFi RP {r} {k}"), v)?;
        }
        for (j, (ap, rss)) in rp.rss.iter().enumerate() {
            if *ap as usize >= n_aps {
                return Err(format!("WiFi RP {r} refers to AP {ap} but the map has {n_aps} APs"));
            }
            if j > 0 && rp.rss[j - 1].0 >= *ap {
                return Err(format!("WiFi RP {r}: RSS entries must be sorted by AP index with one entry per AP"));
            }
            finite(&format!("WiFi RP {r} RSS of AP {ap}"), *rss)?;
        }
    }
    Ok(())
}

/// Removes the temporary file unless the write went through.
struct TempGuard {
    path: PathBuf,
    armed: bool,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.path);
            // SQLite may have created a side file if a journal mode other than OFF was ever in effect.
            let mut journal = self.path.clone().into_os_string();
            journal.push("-journal");
            let _ = std::fs::remove_file(PathBuf::from(journal));
        }
    }
}

/// Creates a fresh temporary file next to `target`, never reusing an existing one.
fn create_temp_next_to(target: &Path) -> Result<(PathBuf, TempGuard), SiteMapError> {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target
        .file_name()
        .ok_or_else(|| SiteMapError::Io { path: target.to_path_buf(), reason: "not a file name".into() })?
        .to_string_lossy()
        .into_owned();
    let pid = std::process::id();
    for attempt in 0u32..1000 {
        let tmp = dir.join(format!(".{name}.{pid}.{attempt}.tmp"));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(_) => {
                let guard = TempGuard { path: tmp.clone(), armed: true };
                return Ok((tmp, guard));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io_err(target, &e)),
        }
    }
    Err(SiteMapError::Io { path: target.to_path_buf(), reason: "could not create a temporary file".into() })
}

/// Writes `map` to `path` atomically (see the module documentation). Replaces an existing file.
pub fn write_site_map(path: &Path, map: &SiteMap) -> Result<(), SiteMapError> {
    write_site_map_with_progress(path, map, &mut |_| true)
}

/// Like [`write_site_map`], calling `progress(fraction_done)` every few thousand rows; when it returns
/// `false` the write stops, the temporary file is removed and [`SiteMapError::Cancelled`] is returned (the
/// target path is left as it was).
pub fn write_site_map_with_progress(
    path: &Path,
    map: &SiteMap,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<(), SiteMapError> {
    check_map(map).map_err(|reason| SiteMapError::InvalidMap { path: path.to_path_buf(), reason })?;
    let (tmp, mut guard) = create_temp_next_to(path)?;
    write_into(&tmp, map, progress).map_err(|e| match e {
        WriteFail::Cancelled => SiteMapError::Cancelled { path: path.to_path_buf() },
        WriteFail::Sql(e) => sql_write_err(path, &e),
    })?;
    // The content is on disk; make it durable before it becomes visible under the target name.
    File::open(&tmp).and_then(|f| f.sync_all()).map_err(|e| io_err(path, &e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, &e))?;
    guard.armed = false;
    sync_parent_dir(path);
    Ok(())
}

/// Makes the rename itself durable where the platform allows it (a best effort: some file systems refuse).
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

enum WriteFail {
    Cancelled,
    Sql(rusqlite::Error),
}

impl From<rusqlite::Error> for WriteFail {
    fn from(e: rusqlite::Error) -> Self {
        WriteFail::Sql(e)
    }
}

/// The folder of a map file (`.` for a bare file name).
fn folder_of(file: &Path) -> &Path {
    match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// `target` relative to the folder `base` (both absolute and canonical), or None when they share no root
/// (another drive on Windows).
fn relative_to(target: &Path, base: &Path) -> Option<PathBuf> {
    let t: Vec<_> = target.components().collect();
    let b: Vec<_> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return None;
    }
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &t[common..] {
        rel.push(c.as_os_str());
    }
    Some(rel)
}

/// How the floor-plan image path is stored in a map written at `map_file`: relative to the map's folder, so
/// the map and its plan can move together and the map opens from any working directory. A relative
/// `image` is taken relative to the working directory (as the readers give it); an image that cannot be
/// found, or that shares no root with the map, is stored as it is.
fn plan_path_to_store(image: &str, map_file: &Path) -> String {
    if image.is_empty() {
        return String::new();
    }
    let Ok(abs) = Path::new(image).canonicalize() else { return image.to_string() };
    let Ok(dir) = folder_of(map_file).canonicalize() else { return abs.display().to_string() };
    match relative_to(&abs, &dir) {
        Some(rel) => rel.display().to_string(),
        None => abs.display().to_string(),
    }
}

/// The floor-plan image path of a map read from `map_file`: a stored relative path that names a file
/// next to the map (maps from this version on) becomes that file's absolute path; any other stored value
/// is returned as it is (absolute paths, and maps written before paths were stored relative to the map,
/// whose paths are relative to the folder the survey ran in).
fn plan_path_as_read(stored: &str, map_file: &Path) -> String {
    let p = Path::new(stored);
    if stored.is_empty() || p.is_absolute() {
        return stored.to_string();
    }
    let candidate = folder_of(map_file).join(p);
    if candidate.is_file() {
        return candidate.canonicalize().unwrap_or(candidate).display().to_string();
    }
    stored.to_string()
}

fn write_into(tmp: &Path, map: &SiteMap, progress: &mut dyn FnMut(f64) -> bool) -> Result<(), WriteFail> {
    let mut conn =
        Connection::open_with_flags(tmp, OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX)?;
    // The temporary file is thrown away on any failure, so no rollback journal is needed; durability comes
    // from the explicit sync before the rename.
    conn.execute_batch("PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF; PRAGMA foreign_keys = ON;")?;
    conn.pragma_update(None, "application_id", APPLICATION_ID)?;
    conn.pragma_update(None, "user_version", SCHEMA_VERSION)?;

    let total_rows = (1
        + map.floors.len()
        + map.walks.len()
        + map.mag_paths.len()
        + map.mag_rp_count()
        + map.aps.len()
        + map.wifi_rps.len()
        + map.wifi_rps.iter().map(|r| r.rss.len()).sum::<usize>())
    .max(1);
    let mut rows_done = 0usize;
    let mut tick = |n: usize| -> Result<(), WriteFail> {
        let before = rows_done / PROGRESS_EVERY_ROWS;
        rows_done += n;
        if rows_done / PROGRESS_EVERY_ROWS != before && !progress(rows_done as f64 / total_rows as f64) {
            return Err(WriteFail::Cancelled);
        }
        Ok(())
    };

    let tx = conn.transaction()?;
    tx.execute_batch(SCHEMA_SQL)?;
    tx.execute_batch(SCHEMA_V2_SQL)?;
    write_v2_tables(&tx, map)?;
    tx.execute_batch(SCHEMA_V3_SQL)?;
    write_v3_tables(&tx, map)?;
    tx.execute_batch(SCHEMA_V4_SQL)?;
    tx.execute(
        "INSERT INTO site (id, name, frame_description, origin_lat_deg, origin_lon_deg, software_version, \
         config_toml) VALUES (0, ?1, ?2, ?3, ?4, ?5, ?6)",
        params![
            map.site,
            map.frame.description,
            map.frame.origin_lat_deg.and_then(nan_to_null),
            map.frame.origin_lon_deg.and_then(nan_to_null),
            map.software_version,
            map.config_toml
        ],
    )?;
    tick(1)?;
    {
        let mut st = tx.prepare("INSERT INTO floors (floor) VALUES (?1)")?;
        for f in &map.floors {
            st.execute(params![f])?;
            tick(1)?;
        }
    }
    if let Some(fp) = &map.floor_plan {
        tx.execute(
            "INSERT INTO floor_plan (id, image_path, x_min_m, y_min_m, width_m, height_m) VALUES (0, ?1, ?2, ?3, ?4, ?5)",
            params![plan_path_to_store(&fp.image_path, tmp), fp.x_min_m, fp.y_min_m, fp.width_m, fp.height_m],
        )?;
    }
    {
        let mut st = tx.prepare(
            "INSERT INTO walks (walk, name, device, source_path, truth_points, labelling_residual_rms_m) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
        )?;
        for (i, w) in map.walks.iter().enumerate() {
            st.execute(params![
                i as i64,
                w.name,
                w.device,
                w.source_path,
                w.truth_points as i64,
                nan_to_null(w.labelling_residual_rms_m)
            ])?;
            tick(1)?;
        }
    }
    {
        let mut st_path = tx.prepare("INSERT INTO mag_paths (path, walk, floor) VALUES (?1, ?2, ?3)")?;
        let mut st_rp = tx.prepare(
            "INSERT INTO mag_rps (path, seq, x_m, y_m, s_m, b_ut, b_d_ut, b_h_ut, at_step) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
        )?;
        for (p, path) in map.mag_paths.iter().enumerate() {
            st_path.execute(params![p as i64, path.walk as i64, path.floor])?;
            tick(1)?;
            for (i, rp) in path.rps.iter().enumerate() {
                st_rp.execute(params![
                    p as i64,
                    i as i64,
                    rp.x_m,
                    rp.y_m,
                    rp.s_m,
                    rp.b_ut,
                    rp.b_d_ut,
                    rp.b_h_ut,
                    rp.at_step as i64
                ])?;
                tick(1)?;
            }
        }
    }
    {
        let mut st = tx.prepare(
            "INSERT INTO aps (ap, bssid, ssid, freq_mhz, observations, rss_mean_dbm, importance_db, flag, x_m, y_m, \
             path_loss_exponent, a_db, cov_f64le, hdop, rss_residual_std_db) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
        )?;
        for (a, ap) in map.aps.iter().enumerate() {
            let e = ap.estimate.as_ref();
            let cov: Option<Vec<u8>> =
                e.map(|e| e.cov.iter().flat_map(|row| row.iter()).flat_map(|v| v.to_le_bytes()).collect());
            st.execute(params![
                a as i64,
                ap.bssid,
                ap.ssid,
                ap.freq_mhz,
                ap.observations as i64,
                nan_to_null(ap.rss_mean_dbm),
                nan_to_null(ap.importance_db),
                ap.flag.map(ApFlag::name),
                e.map(|e| e.x_m),
                e.map(|e| e.y_m),
                e.map(|e| e.path_loss_exponent),
                e.map(|e| e.a_db),
                cov,
                e.and_then(|e| nan_to_null(e.hdop)),
                e.and_then(|e| nan_to_null(e.rss_residual_std_db)),
            ])?;
            tick(1)?;
        }
    }
    {
        let mut st_rp =
            tx.prepare("INSERT INTO wifi_rps (rp, walk, t_s, x_m, y_m, floor) VALUES (?1, ?2, ?3, ?4, ?5, ?6)")?;
        let mut st_rss = tx.prepare("INSERT INTO wifi_rss (rp, ap, rss_dbm) VALUES (?1, ?2, ?3)")?;
        for (r, rp) in map.wifi_rps.iter().enumerate() {
            st_rp.execute(params![r as i64, rp.walk as i64, rp.t_s, rp.x_m, rp.y_m, rp.floor])?;
            tick(1)?;
            for (ap, rss) in &rp.rss {
                st_rss.execute(params![r as i64, *ap as i64, rss])?;
            }
            tick(rp.rss.len())?;
        }
    }
    // After the walks: the transitions refer to them.
    write_v4_tables(&tx, map)?;
    tx.commit()?;
    conn.close().map_err(|(_, e)| WriteFail::Sql(e))?;
    if !progress(1.0) {
        return Err(WriteFail::Cancelled);
    }
    Ok(())
}

/// Reads the first bytes to tell "not SQLite at all" from "SQLite, but damaged".
fn check_magic(path: &Path) -> Result<(), SiteMapError> {
    let mut f = File::open(path).map_err(|e| io_err(path, &e))?;
    let meta = f.metadata().map_err(|e| io_err(path, &e))?;
    if meta.is_dir() {
        return Err(SiteMapError::Io {
            path: path.to_path_buf(),
            reason: "is a directory, not a site-map file".into(),
        });
    }
    let mut head = [0u8; 16];
    let mut got = 0;
    while got < head.len() {
        match f.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) => return Err(io_err(path, &e)),
        }
    }
    check_head(path, &head[..got])
}

/// The first bytes of a site map: empty, or not the SQLite header.
fn check_head(path: &Path, head: &[u8]) -> Result<(), SiteMapError> {
    if head.is_empty() {
        return Err(SiteMapError::NotASiteMap { path: path.to_path_buf(), reason: "the file is empty".into() });
    }
    if head.len() < SQLITE_MAGIC.len() || &head[..SQLITE_MAGIC.len()] != SQLITE_MAGIC {
        return Err(SiteMapError::NotASiteMap {
            path: path.to_path_buf(),
            reason: "not an SQLite database (wrong file header)".into(),
        });
    }
    Ok(())
}

/// Reads a site map written by [`write_site_map`] (any schema version up to [`SCHEMA_VERSION`]).
pub fn read_site_map(path: &Path) -> Result<SiteMap, SiteMapError> {
    check_magic(path)?;
    let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX)
        .map_err(|e| corrupt(path, format!("SQLite cannot open it: {e}")))?;
    read_checked(path, &conn)
}

/// Reads a site map held in memory (the bytes of a file written by [`write_site_map`], e.g. an app's bundled
/// asset), without a temporary file. `name` only names it in errors.
pub fn read_site_map_bytes(name: &Path, bytes: &[u8]) -> Result<SiteMap, SiteMapError> {
    check_head(name, &bytes[..bytes.len().min(SQLITE_MAGIC.len())])?;
    let mut conn = Connection::open_in_memory().map_err(|e| corrupt(name, format!("SQLite: {e}")))?;
    conn.deserialize_read_exact(rusqlite::MAIN_DB, bytes, bytes.len(), true)
        .map_err(|e| corrupt(name, format!("SQLite cannot open it: {e}")))?;
    read_checked(name, &conn)
}

/// The application id, the schema version and the integrity of an open site map, then its content.
fn read_checked(path: &Path, conn: &Connection) -> Result<SiteMap, SiteMapError> {
    let sql = |e: rusqlite::Error| corrupt(path, format!("SQLite: {e}"));
    let app_id: i64 = conn.pragma_query_value(None, "application_id", |r| r.get(0)).map_err(sql)?;
    let version: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0)).map_err(sql)?;
    if app_id != APPLICATION_ID {
        return Err(SiteMapError::NotASiteMap {
            path: path.to_path_buf(),
            reason: format!("an SQLite database with application id {app_id:#x}, not {APPLICATION_ID:#x}"),
        });
    }
    if version > SCHEMA_VERSION {
        return Err(SiteMapError::NewerVersion { path: path.to_path_buf(), found: version, supported: SCHEMA_VERSION });
    }
    if version < 1 {
        return Err(corrupt(path, format!("schema version {version} is not a valid site-map version")));
    }
    let check: String = conn.query_row("PRAGMA quick_check", [], |r| r.get(0)).map_err(sql)?;
    if check != "ok" {
        return Err(corrupt(path, format!("integrity check failed: {check}")));
    }
    let mut map = read_v1(path, conn)?;
    if version >= 3 {
        read_v3_tables(path, conn, &mut map)?;
    }
    if version >= 4 {
        read_v4_tables(path, conn, &mut map)?;
    }
    if version >= 2 {
        read_v2_tables(path, conn, &mut map)?;
    } else {
        let survey = indoornav_core::Config::default().survey;
        map.walkable = indoornav_core::survey::walkable_space(&map, &survey.walkable_settings());
    }
    Ok(map)
}

fn f64s_to_le(values: impl Iterator<Item = f64>) -> Vec<u8> {
    values.flat_map(|v| v.to_le_bytes()).collect()
}

fn le_to_f64s(b: &[u8]) -> Option<Vec<f64>> {
    (b.len() % 8 == 0).then(|| b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect())
}

fn write_v2_tables(tx: &rusqlite::Transaction<'_>, map: &SiteMap) -> rusqlite::Result<()> {
    let mut st =
        tx.prepare("INSERT INTO plan_polygons (polygon, floor, kind, points_f64le) VALUES (?1, ?2, ?3, ?4)")?;
    for (i, p) in map.plan_polygons.iter().enumerate() {
        let pts = f64s_to_le(p.points_m.iter().flat_map(|q| q.iter().copied()));
        st.execute(params![i as i64, p.floor, p.kind.name(), pts])?;
    }
    let mut st = tx.prepare(
        "INSERT INTO walkable (floor, x0_m, y0_m, cell_m, cols, rows, has_plan, cells) \
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
    )?;
    for g in &map.walkable.floors {
        st.execute(params![
            g.floor,
            g.x0_m,
            g.y0_m,
            g.cell_m,
            g.cols as i64,
            g.rows as i64,
            g.has_plan as i64,
            g.cells
        ])?;
    }
    if let Some(h) = &map.heading {
        tx.execute(
            "INSERT INTO heading_calibration (id, rotation_rad, sigma_rad, walk_sigma_rad, steps, links, walks, \
             field_median_ut, field_tolerance_ut) VALUES (0, ?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
            params![
                h.rotation_rad,
                h.sigma_rad,
                h.walk_sigma_rad,
                h.steps as i64,
                h.links as i64,
                h.walks as i64,
                h.field_median_ut,
                h.field_tolerance_ut
            ],
        )?;
    }
    Ok(())
}

fn write_v3_tables(tx: &rusqlite::Transaction<'_>, map: &SiteMap) -> rusqlite::Result<()> {
    if let Some(m) = &map.wifi_error_model {
        let json = serde_json::to_string(m).map_err(|e| rusqlite::Error::ToSqlConversionFailure(Box::new(e)))?;
        tx.execute("INSERT INTO wifi_error_model (id, model_json) VALUES (0, ?1)", params![json])?;
    }
    Ok(())
}

/// NaN (unknown) stored as NULL, so the column reads back as what was written.
fn nan_as_null(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn write_v4_tables(tx: &rusqlite::Transaction<'_>, map: &SiteMap) -> rusqlite::Result<()> {
    let mut st = tx.prepare(
        "INSERT INTO floor_transitions (walk, floor_from, floor_to, t_from_s, t_to_s, from_x_m, from_y_m, to_x_m, \
         to_y_m, altitude_change_m) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
    )?;
    for t in &map.floor_transitions {
        st.execute(params![
            t.walk,
            t.floor_from,
            t.floor_to,
            t.t_from_s,
            t.t_to_s,
            nan_as_null(t.from_xy_m[0]),
            nan_as_null(t.from_xy_m[1]),
            nan_as_null(t.to_xy_m[0]),
            nan_as_null(t.to_xy_m[1]),
            t.altitude_change_m,
        ])?;
    }
    if let Some(h) = map.storey_height_m {
        tx.execute("INSERT INTO building (id, storey_height_m) VALUES (0, ?1)", params![h])?;
    }
    Ok(())
}

fn read_v4_tables(path: &Path, conn: &Connection, map: &mut SiteMap) -> Result<(), SiteMapError> {
    let sql = |e: rusqlite::Error| corrupt(path, format!("SQLite: {e}"));
    let mut st = conn
        .prepare(
            "SELECT walk, floor_from, floor_to, t_from_s, t_to_s, from_x_m, from_y_m, to_x_m, to_y_m, \
             altitude_change_m FROM floor_transitions ORDER BY rowid",
        )
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            let xy = |a: Option<f64>, b: Option<f64>| [a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)];
            Ok(FloorTransition {
                walk: r.get(0)?,
                floor_from: r.get(1)?,
                floor_to: r.get(2)?,
                t_from_s: r.get(3)?,
                t_to_s: r.get(4)?,
                from_xy_m: xy(r.get(5)?, r.get(6)?),
                to_xy_m: xy(r.get(7)?, r.get(8)?),
                altitude_change_m: r.get(9)?,
            })
        })
        .map_err(sql)?;
    for t in rows {
        let t = t.map_err(sql)?;
        if t.walk as usize >= map.walks.len() {
            return Err(corrupt(
                path,
                format!("floor transition of walk {} beyond the {} walks", t.walk, map.walks.len()),
            ));
        }
        map.floor_transitions.push(t);
    }
    map.storey_height_m = conn
        .query_row("SELECT storey_height_m FROM building WHERE id = 0", [], |r| r.get(0))
        .optional()
        .map_err(sql)?;
    if map.storey_height_m.is_some_and(|h: f64| !(h.is_finite() && h > 0.0)) {
        return Err(corrupt(path, "building: storey_height_m is not a positive height"));
    }
    Ok(())
}

fn read_v3_tables(path: &Path, conn: &Connection, map: &mut SiteMap) -> Result<(), SiteMapError> {
    let sql = |e: rusqlite::Error| corrupt(path, format!("SQLite: {e}"));
    let json: Option<String> = conn
        .query_row("SELECT model_json FROM wifi_error_model WHERE id = 0", [], |r| r.get(0))
        .optional()
        .map_err(sql)?;
    map.wifi_error_model = match json {
        None => None,
        Some(j) => {
            let m: WifiErrorModel = serde_json::from_str(&j)
                .map_err(|e| corrupt(path, format!("WiFi error model: not its JSON form: {e}")))?;
            m.validate().map_err(|e| corrupt(path, format!("WiFi error model: {e}")))?;
            Some(m)
        }
    };
    Ok(())
}

fn read_v2_tables(path: &Path, conn: &Connection, map: &mut SiteMap) -> Result<(), SiteMapError> {
    let sql = |e: rusqlite::Error| corrupt(path, format!("SQLite: {e}"));
    let mut st =
        conn.prepare("SELECT polygon, floor, kind, points_f64le FROM plan_polygons ORDER BY polygon").map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok((r.get::<_, i64>(0)?, r.get::<_, i32>(1)?, r.get::<_, String>(2)?, r.get::<_, Vec<u8>>(3)?))
        })
        .map_err(sql)?;
    for row in rows {
        let (id, floor, kind, pts) = row.map_err(sql)?;
        let kind = PolygonKind::from_name(&kind)
            .ok_or_else(|| corrupt(path, format!("plan polygon {id}: unknown kind `{kind}`")))?;
        let v = le_to_f64s(&pts)
            .filter(|v| v.len() % 2 == 0 && v.iter().all(|x| x.is_finite()))
            .ok_or_else(|| corrupt(path, format!("plan polygon {id}: its points are not finite (x, y) pairs")))?;
        map.plan_polygons.push(PlanPolygon {
            floor,
            kind,
            points_m: v.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        });
    }
    let mut st = conn
        .prepare("SELECT floor, x0_m, y0_m, cell_m, cols, rows, has_plan, cells FROM walkable ORDER BY floor")
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok(WalkableGrid {
                floor: r.get(0)?,
                x0_m: r.get(1)?,
                y0_m: r.get(2)?,
                cell_m: r.get(3)?,
                cols: r.get::<_, i64>(4)?.max(0) as usize,
                rows: r.get::<_, i64>(5)?.max(0) as usize,
                has_plan: r.get::<_, i64>(6)? != 0,
                cells: r.get(7)?,
            })
        })
        .map_err(sql)?;
    for row in rows {
        let g = row.map_err(sql)?;
        let sound = g.cells.len() == g.cols * g.rows && g.cell_m.is_finite() && g.cell_m > 0.0;
        if !(sound && g.x0_m.is_finite() && g.y0_m.is_finite()) {
            return Err(corrupt(
                path,
                format!("walkable raster of floor {}: {} cells for {} x {}", g.floor, g.cells.len(), g.cols, g.rows),
            ));
        }
        map.walkable.floors.push(g);
    }
    map.heading = conn
        .query_row(
            "SELECT rotation_rad, sigma_rad, walk_sigma_rad, steps, links, walks, field_median_ut, field_tolerance_ut \
             FROM heading_calibration WHERE id = 0",
            [],
            |r| {
                Ok(HeadingCalibration {
                    rotation_rad: r.get(0)?,
                    sigma_rad: r.get(1)?,
                    walk_sigma_rad: r.get(2)?,
                    steps: r.get::<_, i64>(3)?.max(0) as usize,
                    links: r.get::<_, i64>(4)?.max(0) as usize,
                    walks: r.get::<_, i64>(5)?.max(0) as usize,
                    field_median_ut: r.get(6)?,
                    field_tolerance_ut: r.get(7)?,
                })
            },
        )
        .optional()
        .map_err(sql)?;
    Ok(())
}

fn read_v1(path: &Path, conn: &Connection) -> Result<SiteMap, SiteMapError> {
    let sql = |e: rusqlite::Error| corrupt(path, format!("SQLite: {e}"));
    let mut map = SiteMap::default();
    let site = conn
        .query_row(
            "SELECT name, frame_description, origin_lat_deg, origin_lon_deg, software_version, config_toml \
             FROM site WHERE id = 0",
            [],
            |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, Option<f64>>(2)?,
                    r.get::<_, Option<f64>>(3)?,
                    r.get::<_, String>(4)?,
                    r.get::<_, String>(5)?,
                ))
            },
        )
        .optional()
        .map_err(sql)?
        .ok_or_else(|| corrupt(path, "the site table has no row"))?;
    map.site = site.0;
    map.frame = SiteFrame { description: site.1, origin_lat_deg: site.2, origin_lon_deg: site.3 };
    map.software_version = site.4;
    map.config_toml = site.5;

    let mut st = conn.prepare("SELECT floor FROM floors ORDER BY floor").map_err(sql)?;
    map.floors = st.query_map([], |r| r.get::<_, i32>(0)).map_err(sql)?.collect::<Result<_, _>>().map_err(sql)?;

    map.floor_plan = conn
        .query_row("SELECT image_path, x_min_m, y_min_m, width_m, height_m FROM floor_plan WHERE id = 0", [], |r| {
            Ok(FloorPlan {
                image_path: plan_path_as_read(&r.get::<_, String>(0)?, path),
                x_min_m: r.get(1)?,
                y_min_m: r.get(2)?,
                width_m: r.get(3)?,
                height_m: r.get(4)?,
            })
        })
        .optional()
        .map_err(sql)?;

    let mut st = conn
        .prepare(
            "SELECT walk, name, device, source_path, truth_points, labelling_residual_rms_m FROM walks ORDER BY walk",
        )
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                SurveyWalk {
                    name: r.get(1)?,
                    device: r.get(2)?,
                    source_path: r.get(3)?,
                    truth_points: r.get::<_, i64>(4)?.max(0) as usize,
                    labelling_residual_rms_m: null_to_nan(r.get(5)?),
                },
            ))
        })
        .map_err(sql)?;
    for (i, row) in rows.enumerate() {
        let (id, w) = row.map_err(sql)?;
        if id != i as i64 {
            return Err(corrupt(path, format!("walk ids are not 0..n (found {id} at position {i})")));
        }
        map.walks.push(w);
    }

    let mut st = conn.prepare("SELECT path, walk, floor FROM mag_paths ORDER BY path").map_err(sql)?;
    let rows =
        st.query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, i64>(1)?, r.get::<_, i32>(2)?))).map_err(sql)?;
    for (i, row) in rows.enumerate() {
        let (id, walk, floor) = row.map_err(sql)?;
        if id != i as i64 {
            return Err(corrupt(path, format!("magnetic path ids are not 0..n (found {id} at position {i})")));
        }
        if walk < 0 || walk as usize >= map.walks.len() {
            return Err(corrupt(path, format!("magnetic path {id} refers to missing walk {walk}")));
        }
        map.mag_paths.push(MagPath { walk: walk as u32, floor, rps: Vec::new() });
    }
    let mut st = conn
        .prepare("SELECT path, seq, x_m, y_m, s_m, b_ut, b_d_ut, b_h_ut, at_step FROM mag_rps ORDER BY path, seq")
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                MagRp {
                    x_m: r.get(2)?,
                    y_m: r.get(3)?,
                    s_m: r.get(4)?,
                    b_ut: r.get(5)?,
                    b_d_ut: r.get(6)?,
                    b_h_ut: r.get(7)?,
                    at_step: r.get::<_, i64>(8)? != 0,
                },
            ))
        })
        .map_err(sql)?;
    for row in rows {
        let (p, seq, rp) = row.map_err(sql)?;
        let path_rps = map
            .mag_paths
            .get_mut(usize::try_from(p).unwrap_or(usize::MAX))
            .ok_or_else(|| corrupt(path, format!("magnetic RP refers to missing path {p}")))?;
        if seq != path_rps.rps.len() as i64 {
            return Err(corrupt(path, format!("magnetic path {p}: RP sequence numbers are not 0..n (gap at {seq})")));
        }
        path_rps.rps.push(rp);
    }

    let mut st = conn
        .prepare(
            "SELECT ap, bssid, ssid, freq_mhz, observations, rss_mean_dbm, importance_db, flag, x_m, y_m, \
             path_loss_exponent, a_db, cov_f64le, hdop, rss_residual_std_db FROM aps ORDER BY ap",
        )
        .map_err(sql)?;
    type ApRow = (i64, ApRecord, Option<String>, [Option<f64>; 4], Option<Vec<u8>>, Option<f64>, Option<f64>);
    let rows = st
        .query_map([], |r| -> rusqlite::Result<ApRow> {
            Ok((
                r.get(0)?,
                ApRecord {
                    bssid: r.get(1)?,
                    ssid: r.get(2)?,
                    freq_mhz: r.get(3)?,
                    observations: r.get::<_, i64>(4)?.max(0) as usize,
                    rss_mean_dbm: null_to_nan(r.get(5)?),
                    importance_db: null_to_nan(r.get(6)?),
                    estimate: None,
                    flag: None,
                },
                r.get(7)?,
                [r.get(8)?, r.get(9)?, r.get(10)?, r.get(11)?],
                r.get(12)?,
                r.get(13)?,
                r.get(14)?,
            ))
        })
        .map_err(sql)?;
    for (i, row) in rows.enumerate() {
        let (id, mut ap, flag, est, cov, hdop, resid) = row.map_err(sql)?;
        if id != i as i64 {
            return Err(corrupt(path, format!("AP ids are not 0..n (found {id} at position {i})")));
        }
        if let Some(f) = flag {
            ap.flag =
                Some(ApFlag::from_name(&f).ok_or_else(|| corrupt(path, format!("AP {id} has an unknown flag `{f}`")))?);
        }
        match (est, cov) {
            ([Some(x_m), Some(y_m), Some(n), Some(a_db)], Some(blob)) => {
                if blob.len() != 16 * 8 {
                    return Err(corrupt(path, format!("AP {id}: covariance blob has {} bytes, not 128", blob.len())));
                }
                let mut cov = [[0.0; 4]; 4];
                for (k, chunk) in blob.chunks_exact(8).enumerate() {
                    let mut b = [0u8; 8];
                    b.copy_from_slice(chunk);
                    cov[k / 4][k % 4] = f64::from_le_bytes(b);
                }
                ap.estimate = Some(ApEstimate {
                    x_m,
                    y_m,
                    path_loss_exponent: n,
                    a_db,
                    cov,
                    hdop: null_to_nan(hdop),
                    rss_residual_std_db: null_to_nan(resid),
                });
            }
            ([None, None, None, None], None) => {}
            _ => return Err(corrupt(path, format!("AP {id} has a partial position estimate"))),
        }
        map.aps.push(ap);
    }

    let mut st = conn.prepare("SELECT rp, walk, t_s, x_m, y_m, floor FROM wifi_rps ORDER BY rp").map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                WifiRp { walk: 0, t_s: r.get(2)?, x_m: r.get(3)?, y_m: r.get(4)?, floor: r.get(5)?, rss: Vec::new() },
            ))
        })
        .map_err(sql)?;
    for (i, row) in rows.enumerate() {
        let (id, walk, mut rp) = row.map_err(sql)?;
        if id != i as i64 {
            return Err(corrupt(path, format!("WiFi RP ids are not 0..n (found {id} at position {i})")));
        }
        if walk < 0 || walk as usize >= map.walks.len() {
            return Err(corrupt(path, format!("WiFi RP {id} refers to missing walk {walk}")));
        }
        rp.walk = walk as u32;
        map.wifi_rps.push(rp);
    }
    let mut st = conn.prepare("SELECT rp, ap, rss_dbm FROM wifi_rss ORDER BY rp, ap").map_err(sql)?;
    let rows =
        st.query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, i64>(1)?, r.get::<_, f64>(2)?))).map_err(sql)?;
    let n_aps = map.aps.len();
    for row in rows {
        let (rp, ap, rss) = row.map_err(sql)?;
        if ap < 0 || ap as usize >= n_aps {
            return Err(corrupt(path, format!("WiFi RP {rp} refers to missing AP {ap}")));
        }
        let target = map
            .wifi_rps
            .get_mut(usize::try_from(rp).unwrap_or(usize::MAX))
            .ok_or_else(|| corrupt(path, format!("an RSS row refers to missing WiFi RP {rp}")))?;
        target.rss.push((ap as u32, rss));
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("indoornav-sitemap-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_plan_path_is_stored_relative_to_the_map_and_resolved_from_anywhere() {
        let root = std::env::temp_dir().join(format!("indoornav-plan-{}", std::process::id()));
        let plans = root.join("plans");
        let maps = root.join("maps").join("deep");
        std::fs::create_dir_all(&plans).unwrap();
        std::fs::create_dir_all(&maps).unwrap();
        let image = plans.join("floor.png");
        std::fs::write(&image, b"png").unwrap();
        let image = image.canonicalize().unwrap();
        let mut map = sample_map();
        map.floor_plan.as_mut().unwrap().image_path = image.display().to_string();
        let db = maps.join("site.db");
        write_site_map(&db, &map).unwrap();
        let conn = Connection::open(&db).unwrap();
        let stored: String = conn.query_row("SELECT image_path FROM floor_plan", [], |r| r.get(0)).unwrap();
        assert_eq!(Path::new(&stored), Path::new("../../plans/floor.png"));
        assert_eq!(read_site_map(&db).unwrap().floor_plan.unwrap().image_path, image.display().to_string());
        // Moving the map and the plan together keeps the plan found.
        let moved = std::env::temp_dir().join(format!("indoornav-plan-moved-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&moved);
        std::fs::rename(&root, &moved).unwrap();
        let back = read_site_map(&moved.join("maps/deep/site.db")).unwrap();
        let want = moved.join("plans/floor.png").canonicalize().unwrap();
        assert_eq!(back.floor_plan.unwrap().image_path, want.display().to_string());
        // A stored path that names no file next to the map (an older map) is kept as it was stored.
        assert_eq!(plan_path_as_read("data/floor.png", &moved.join("maps/deep/site.db")), "data/floor.png");
        std::fs::remove_dir_all(&moved).unwrap();
    }

    fn sample_map() -> SiteMap {
        let mut cov = [[0.0; 4]; 4];
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = if i == j { 1.5 + i as f64 } else { 0.125 * (i + j) as f64 };
            }
        }
        SiteMap {
            site: "test site".into(),
            frame: SiteFrame {
                description: "ENU from landmark 0".into(),
                origin_lat_deg: Some(49.4478123456789),
                origin_lon_deg: Some(11.0765432109876),
            },
            floors: vec![-1, 0, 2],
            floor_plan: Some(FloorPlan {
                image_path: "floor_image.png".into(),
                x_min_m: 0.0,
                y_min_m: 0.0,
                width_m: 236.7,
                height_m: 219.8,
            }),
            walks: vec![
                SurveyWalk {
                    name: "w0".into(),
                    device: "phone A".into(),
                    source_path: "/data/w0.txt".into(),
                    truth_points: 5,
                    labelling_residual_rms_m: 1.234567890123,
                },
                SurveyWalk {
                    name: "w1 ünïcödé".into(),
                    device: String::new(),
                    source_path: "w1.txt".into(),
                    truth_points: 2,
                    labelling_residual_rms_m: 0.1 + 0.2,
                },
            ],
            mag_paths: vec![
                MagPath {
                    walk: 0,
                    floor: 0,
                    rps: (0..50)
                        .map(|i| MagRp {
                            x_m: 1.0 / 3.0 + i as f64 * 0.1,
                            y_m: -2.0 * i as f64,
                            s_m: i as f64 * 0.1,
                            b_ut: 45.0 + (i as f64).sin(),
                            b_d_ut: 30.0 - 1e-9 * i as f64,
                            b_h_ut: 20.0 + std::f64::consts::PI,
                            at_step: i % 7 == 0,
                        })
                        .collect(),
                },
                MagPath { walk: 1, floor: 2, rps: vec![] },
            ],
            wifi_rps: vec![
                WifiRp { walk: 0, t_s: 1.5, x_m: 2.0, y_m: 3.0, floor: 0, rss: vec![(0, -45.0), (1, -87.5)] },
                WifiRp { walk: 1, t_s: 0.0, x_m: -2.0, y_m: 1e-12, floor: 2, rss: vec![] },
                WifiRp { walk: 1, t_s: 2.0, x_m: 5.0, y_m: 5.0, floor: 2, rss: vec![(1, -60.0)] },
            ],
            aps: vec![
                ApRecord {
                    bssid: "aa:bb:cc:dd:ee:01".into(),
                    ssid: "net".into(),
                    freq_mhz: 2412.0,
                    observations: 1,
                    rss_mean_dbm: -45.0,
                    importance_db: 0.0,
                    estimate: Some(ApEstimate {
                        x_m: 10.5,
                        y_m: -3.25,
                        path_loss_exponent: 2.7,
                        a_db: 38.1,
                        cov,
                        hdop: 1.7,
                        rss_residual_std_db: 4.2,
                    }),
                    flag: Some(ApFlag::Ok),
                },
                ApRecord {
                    bssid: "aa:bb:cc:dd:ee:02".into(),
                    ssid: String::new(),
                    freq_mhz: 5180.0,
                    observations: 2,
                    rss_mean_dbm: -73.75,
                    importance_db: 13.75,
                    estimate: None,
                    flag: Some(ApFlag::TooFewObservations),
                },
            ],
            config_toml: "[reader]\nwifi_stale_threshold_s = 3.0\n".into(),
            software_version: "0.1.0".into(),
            plan_polygons: vec![PlanPolygon {
                floor: 0,
                kind: PolygonKind::Obstacle,
                points_m: vec![[0.0, 0.0], [1.0 / 3.0, 0.0], [0.5, 2.0]],
            }],
            walkable: indoornav_core::walkable::WalkableSpace {
                floors: vec![WalkableGrid {
                    floor: 0,
                    x0_m: -1.5,
                    y0_m: 2.25,
                    cell_m: 0.5,
                    cols: 3,
                    rows: 2,
                    cells: vec![0, 1, 2, 3, 3, 0],
                    has_plan: true,
                }],
            },
            heading: Some(HeadingCalibration {
                rotation_rad: -2.5,
                sigma_rad: 0.3,
                walk_sigma_rad: 0.2,
                steps: 400,
                links: 12,
                walks: 3,
                field_median_ut: 48.5,
                field_tolerance_ut: 12.125,
            }),
            wifi_error_model: Some(WifiErrorModel {
                method: "wifi".into(),
                features: vec!["best_rms_db".into(), "rival_ratio".into()],
                edges: vec![vec![4.25, 6.0 + 1.0 / 3.0], vec![1.5]],
                sigma_m: vec![1.75, 2.5, 3.0, 4.125, 7.0, 11.0 / 3.0],
                counts: vec![60, 61, 59, 60, 58, 62],
                quantile: 0.8,
                samples: 360,
                error_correlation: 0.875,
            }),
            floor_transitions: vec![FloorTransition {
                walk: 1,
                floor_from: 0,
                floor_to: -1,
                t_from_s: 10.5,
                t_to_s: 30.25,
                from_xy_m: [1.5, 2.5],
                to_xy_m: [1.75, 2.0 + 1.0 / 3.0],
                altitude_change_m: Some(-4.125),
            }],
            storey_height_m: Some(4.125),
        }
    }

    #[test]
    fn a_map_round_trips_exactly() {
        let d = tmpdir("roundtrip");
        let p = d.join("site.db");
        let map = sample_map();
        write_site_map(&p, &map).unwrap();
        let back = read_site_map(&p).unwrap();
        assert_eq!(back, map);
        // No temporary file is left behind.
        let names: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
        // Overwriting an existing map replaces it.
        let mut map2 = map.clone();
        map2.site = "second".into();
        map2.floor_plan = None;
        write_site_map(&p, &map2).unwrap();
        assert_eq!(read_site_map(&p).unwrap(), map2);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn nan_residuals_survive_as_nan() {
        let d = tmpdir("nan");
        let p = d.join("site.db");
        let mut map = sample_map();
        map.walks[0].labelling_residual_rms_m = f64::NAN;
        map.aps[1].importance_db = f64::NAN;
        write_site_map(&p, &map).unwrap();
        let back = read_site_map(&p).unwrap();
        assert!(back.walks[0].labelling_residual_rms_m.is_nan());
        assert!(back.aps[1].importance_db.is_nan());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_empty_map_round_trips() {
        let d = tmpdir("empty");
        let p = d.join("empty.db");
        let map = SiteMap::default();
        write_site_map(&p, &map).unwrap();
        assert_eq!(read_site_map(&p).unwrap(), map);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_write_cancelled_midway_leaves_no_file_and_keeps_the_old_one() {
        let d = tmpdir("cancel");
        let p = d.join("site.db");
        // A map big enough for several progress calls.
        let mut map = sample_map();
        map.mag_paths[0].rps =
            (0..20_000).map(|i| MagRp { x_m: i as f64, s_m: i as f64, b_ut: 50.0, ..MagRp::default() }).collect();
        let mut calls = 0;
        let e = write_site_map_with_progress(&p, &map, &mut |f| {
            calls += 1;
            f < 0.5
        })
        .unwrap_err();
        assert!(matches!(e, SiteMapError::Cancelled { .. }), "{e}");
        assert!(calls >= 2);
        assert!(!p.exists(), "a cancelled write must not leave a file at the target");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "the temporary file was not removed");

        // With an existing map at the target, a cancelled overwrite keeps the old map intact.
        let old = sample_map();
        write_site_map(&p, &old).unwrap();
        let e = write_site_map_with_progress(&p, &map, &mut |f| f < 0.5).unwrap_err();
        assert!(matches!(e, SiteMapError::Cancelled { .. }));
        assert_eq!(read_site_map(&p).unwrap(), old);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_inconsistent_map_is_refused_before_writing() {
        let d = tmpdir("invalid");
        let p = d.join("site.db");
        let mut map = sample_map();
        map.wifi_rps[0].rss.push((99, -50.0));
        let e = write_site_map(&p, &map).unwrap_err();
        assert!(matches!(e, SiteMapError::InvalidMap { .. }));
        assert!(e.to_string().contains("AP 99"), "{e}");
        let mut map = sample_map();
        map.mag_paths[0].rps[3].b_ut = f64::NAN;
        let e = write_site_map(&p, &map).unwrap_err();
        assert!(e.to_string().contains("b_ut"), "{e}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_directory_is_an_io_error() {
        let p = std::env::temp_dir().join("indoornav-no-such-dir-xyz").join("a").join("site.db");
        let e = write_site_map(&p, &SiteMap::default()).unwrap_err();
        assert!(matches!(e, SiteMapError::Io { .. }), "{e}");
        let e = read_site_map(&p).unwrap_err();
        assert!(matches!(e, SiteMapError::Io { .. }), "{e}");
    }

    /// `map` written to `p` as a map of schema `version` would be: today's file without the tables
    /// `drop_sql` drops, and the older version number.
    fn write_as_version(p: &Path, map: &SiteMap, drop_sql: &str, version: i64) {
        write_site_map(p, map).unwrap();
        let c = Connection::open(p).unwrap();
        c.execute_batch(drop_sql).unwrap();
        c.pragma_update(None, "user_version", version).unwrap();
    }

    #[test]
    fn a_version_1_map_still_opens_and_gets_its_walkable_space_from_its_paths() {
        let d = tmpdir("v1");
        let p = d.join("v1.db");
        let mut map = sample_map();
        write_as_version(&p, &map, "DROP TABLE plan_polygons; DROP TABLE walkable; DROP TABLE heading_calibration;", 1);
        let back = read_site_map(&p).unwrap();
        assert!(back.plan_polygons.is_empty() && back.heading.is_none());
        // Floor 0 has a 5 m magnetic path and a WiFi RP: its raster is built from them; floor 2 from its RPs.
        assert_eq!(back.walkable.floors.iter().map(|g| g.floor).collect::<Vec<_>>(), vec![0, 2]);
        assert!(back.walkable.cell(0, 1.0 / 3.0 + 2.0, -40.0).is_walkable());
        map.plan_polygons.clear();
        map.walkable = back.walkable.clone();
        map.heading = None;
        map.wifi_error_model = None;
        map.floor_transitions.clear();
        map.storey_height_m = None;
        assert_eq!(back, map);
    }

    #[test]
    fn a_version_3_map_opens_without_floor_transitions_and_bad_ones_are_corrupt() {
        let d = tmpdir("v3");
        let p = d.join("v3.db");
        let mut map = sample_map();
        write_as_version(&p, &map, "DROP TABLE floor_transitions; DROP TABLE building;", 3);
        map.floor_transitions.clear();
        map.storey_height_m = None;
        assert_eq!(read_site_map(&p).unwrap(), map);
        // A transition of a walk the map does not have, and a height that is no height.
        for (i, bad) in [
            "PRAGMA foreign_keys = OFF; UPDATE floor_transitions SET walk = 7",
            "UPDATE building SET storey_height_m = -1.0",
        ]
        .into_iter()
        .enumerate()
        {
            let q = d.join(format!("bad{i}.db"));
            write_site_map(&q, &sample_map()).unwrap();
            Connection::open(&q).unwrap().execute_batch(bad).unwrap();
            let e = read_site_map(&q).unwrap_err();
            assert!(matches!(e, SiteMapError::Corrupt { .. }), "{e}");
            assert!(e.to_string().contains(if i == 0 { "floor transition" } else { "storey_height_m" }), "{e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_version_2_map_opens_without_an_error_model_and_a_bad_model_is_corrupt() {
        let d = tmpdir("v2");
        let p = d.join("v2.db");
        let mut map = sample_map();
        write_as_version(&p, &map, "DROP TABLE wifi_error_model;", 2);
        let back = read_site_map(&p).unwrap();
        map.wifi_error_model = None;
        map.floor_transitions.clear();
        map.storey_height_m = None;
        assert_eq!(back, map);
        let q = d.join("bad.db");
        write_site_map(&q, &sample_map()).unwrap();
        {
            let c = Connection::open(&q).unwrap();
            // One sigma too few for its six cells.
            let json = "{\"method\":\"wifi\",\"features\":[\"best_rms_db\"],\"edges\":[[1.0]],\"sigma_m\":[2.0],\
                        \"counts\":[1,1],\"quantile\":0.8,\"samples\":2}";
            c.execute("UPDATE wifi_error_model SET model_json = ?1", params![json]).unwrap();
        }
        let e = read_site_map(&q).unwrap_err();
        assert!(matches!(&e, SiteMapError::Corrupt { reason, .. } if reason.contains("WiFi error model")), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn newer_versions_are_refused_naming_both_versions() {
        let d = tmpdir("newer");
        let p = d.join("site.db");
        write_site_map(&p, &sample_map()).unwrap();
        {
            let c = Connection::open(&p).unwrap();
            c.pragma_update(None, "user_version", SCHEMA_VERSION + 1).unwrap();
        }
        let e = read_site_map(&p).unwrap_err();
        assert_eq!(
            e,
            SiteMapError::NewerVersion { path: p.clone(), found: SCHEMA_VERSION + 1, supported: SCHEMA_VERSION }
        );
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("version {}", SCHEMA_VERSION + 1))
                && msg.contains(&format!("version {SCHEMA_VERSION}"))
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn foreign_and_damaged_files_are_clear_errors() {
        let d = tmpdir("corrupt");
        // Not SQLite at all.
        let p = d.join("text.db");
        std::fs::write(&p, "this is a text file, not a database\n").unwrap();
        assert!(matches!(read_site_map(&p).unwrap_err(), SiteMapError::NotASiteMap { .. }));
        // Empty file.
        let p = d.join("empty.db");
        std::fs::write(&p, "").unwrap();
        let e = read_site_map(&p).unwrap_err();
        assert!(matches!(e, SiteMapError::NotASiteMap { .. }) && e.to_string().contains("empty"), "{e}");
        // SQLite, but some other application's database.
        let p = d.join("other.db");
        {
            let c = Connection::open(&p).unwrap();
            c.execute_batch("CREATE TABLE t (x INTEGER); INSERT INTO t VALUES (1);").unwrap();
        }
        let e = read_site_map(&p).unwrap_err();
        assert!(matches!(e, SiteMapError::NotASiteMap { .. }), "{e}");
        // A real map with its pages overwritten in the middle.
        let p = d.join("damaged.db");
        let mut map = sample_map();
        map.mag_paths[0].rps =
            (0..5000).map(|i| MagRp { x_m: i as f64, s_m: i as f64, b_ut: 50.0, ..MagRp::default() }).collect();
        write_site_map(&p, &map).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        let n = bytes.len();
        for b in &mut bytes[n / 3..n / 3 + 8192] {
            *b = 0xA5;
        }
        std::fs::write(&p, &bytes).unwrap();
        let e = read_site_map(&p).unwrap_err();
        assert!(matches!(e, SiteMapError::Corrupt { .. }), "{e}");
        // Truncated to half its size.
        let p2 = d.join("truncated.db");
        write_site_map(&p2, &map).unwrap();
        let bytes = std::fs::read(&p2).unwrap();
        std::fs::write(&p2, &bytes[..bytes.len() / 2]).unwrap();
        let e = read_site_map(&p2).unwrap_err();
        assert!(matches!(e, SiteMapError::Corrupt { .. }), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
