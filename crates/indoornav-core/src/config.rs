//! Configuration: one TOML document of defaults (`configs/default.toml`, compiled in), overlaid per run by a
//! user file. Every key carries its unit in its name; the thesis values are the defaults where the thesis
//! gives them.
//!
//! Loading is strict: a key the defaults do not have is an error naming it, a value of the wrong type is an
//! error naming it, and every section checks its ranges ([`Config::validate`]). Each module of the engine
//! owns its section type and its checks; this file only composes them.

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use crate::error::{Error, Result};
use crate::validate::check_range;

/// The defaults, compiled into every build so the engine never needs the file system to configure itself.
pub const DEFAULT_TOML: &str = include_str!("../../../configs/default.toml");

/// The resolved configuration of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Log readers.
    pub reader: ReaderConfig,
    /// Attitude and gyro calibration (thesis chapter 3).
    pub attitude: crate::attitude::AttitudeConfig,
    /// Magnetic matching.
    pub magnetic: crate::magnetic::MagneticConfig,
    /// WiFi positioning.
    pub wifi: crate::wifi::WifiConfig,
    /// Access-point localization.
    pub aps: crate::wifi::ApsConfig,
    /// Pedestrian dead reckoning: step detection, step length, walking heading.
    pub pdr: crate::pdr::PdrConfig,
    /// The position-tracking Kalman filter.
    pub filter: crate::filter::FilterConfig,
    /// Walk-survey labelling and site-map building.
    pub survey: crate::survey::SurveyConfig,
    /// The fusion engine: gates, sigmas, what feeds what, the WiFi start.
    pub fusion: crate::fusion::FusionConfig,
    /// The particle filter of structure 3 (`pf`).
    pub particle: crate::fusion::ParticleConfig,
    /// Sensor health in the engine: when a stream counts as stopped, what silence does to the covariance.
    pub health: crate::fusion::HealthConfig,
    /// The floor tracker: WiFi floor likelihoods, hysteresis, barometric floor changes.
    pub floor: crate::floor::FloorConfig,
}

/// `[reader]`: how log files are turned into recordings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReaderConfig {
    /// WiFi entries last seen more than this many seconds before their scan's delivery time are dropped as
    /// stale (Microsoft logs carry a last-seen time per entry; cached results can be tens of seconds old).
    pub wifi_stale_threshold_s: f64,
    /// IPIN logs: quantile of `AppTimestamp - SensorTimestamp` over a stream taken as that stream's clock
    /// offset (a low quantile follows the smallest app-side latency and ignores a few early outliers).
    pub ipin_clock_offset_quantile_ratio: f64,
    /// IPIN logs: take the local frame's origin from a `.cal` georeference found in the dataset tree.
    pub use_ipin_cal_origin: bool,
    /// IPIN logs: when no `.cal` origin is used, take the origin from `ipin_origin_lat_deg` /
    /// `ipin_origin_lon_deg` instead of the log's first landmark.
    pub use_ipin_config_origin: bool,
    /// WGS84 latitude of the configured IPIN origin, degrees.
    pub ipin_origin_lat_deg: f64,
    /// WGS84 longitude of the configured IPIN origin, degrees.
    pub ipin_origin_lon_deg: f64,
    /// A record may carry a time up to this much earlier than the latest record of its stream (lines written
    /// out of order); further back is going back in time (a concatenated or restarted log), s.
    pub max_time_back_s: f64,
    /// A sensor stream stepping forward by more than this is a time jump unless the next sample goes on from
    /// there (then it is a gap and both are kept), s.
    pub max_sensor_step_s: f64,
    /// The same for WiFi scans, BLE sightings and truth points, which may be silent for a long while, s.
    pub max_event_step_s: f64,
    /// A hole longer than this in a sensor stream is counted as a gap (nothing is dropped), s.
    pub sensor_gap_s: f64,
}

impl ReaderConfig {
    fn validate(&self) -> Result<()> {
        check_range("reader.wifi_stale_threshold_s", self.wifi_stale_threshold_s, 0.0, 600.0)?;
        check_range("reader.ipin_clock_offset_quantile_ratio", self.ipin_clock_offset_quantile_ratio, 0.0, 1.0)?;
        check_range("reader.ipin_origin_lat_deg", self.ipin_origin_lat_deg, -90.0, 90.0)?;
        check_range("reader.ipin_origin_lon_deg", self.ipin_origin_lon_deg, -180.0, 180.0)?;
        check_range("reader.max_time_back_s", self.max_time_back_s, 0.0, 3600.0)?;
        check_range("reader.max_sensor_step_s", self.max_sensor_step_s, 0.1, 86_400.0)?;
        check_range("reader.max_event_step_s", self.max_event_step_s, 1.0, 86_400.0)?;
        check_range("reader.sensor_gap_s", self.sensor_gap_s, 0.01, 86_400.0)
    }
}

impl Default for Config {
    /// The compiled-in defaults. They are checked by the test suite, so parsing them cannot fail at run time.
    fn default() -> Self {
        Config::from_toml_str("", "<defaults>").expect("configs/default.toml is valid (checked by tests)")
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "string",
        Value::Integer(_) => "integer",
        Value::Float(_) => "float",
        Value::Boolean(_) => "boolean",
        Value::Datetime(_) => "datetime",
        Value::Array(_) => "array",
        Value::Table(_) => "table",
    }
}

/// 1-based line of byte offset `at` in `text`.
fn line_number(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The 1-based line where the user file sets the dotted `key` (`[section]` headers followed by `name = ...`),
/// if it does.
fn line_of_key(user_toml: &str, key: &str) -> Option<usize> {
    let mut section = String::new();
    for (i, raw) in user_toml.lines().enumerate() {
        let line = raw.trim();
        if let Some(header) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
            section = header.trim().to_string();
            continue;
        }
        let Some((name, _)) = line.split_once('=') else { continue };
        let name = name.trim().trim_matches('"');
        let full = if section.is_empty() { name.to_string() } else { format!("{section}.{name}") };
        if full == key {
            return Some(i + 1);
        }
    }
    None
}

/// Names the user file (and the line, when the file sets the key) in a configuration error, so a bad
/// `--config FILE` reads `FILE:LINE: key: reason`.
fn locate_in_file(e: Error, user_toml: &str, source: &str) -> Error {
    match e {
        Error::Config { key, reason } => {
            let at = match line_of_key(user_toml, &key) {
                Some(line) => format!("{source}:{line}"),
                None => source.to_string(),
            };
            Error::config(if key.is_empty() { at } else { format!("{at}: {key}") }, reason)
        }
        other => other,
    }
}

/// Overlays `user` onto `base` in place. Unknown keys and type changes are errors naming the dotted key.
fn overlay(base: &mut Table, user: Table, prefix: &str) -> Result<()> {
    for (key, user_value) in user {
        let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
        let Some(base_value) = base.get_mut(&key) else {
            let known: Vec<&str> = base.keys().map(String::as_str).collect();
            return Err(Error::config(path, format!("unknown key (known here: {})", known.join(", "))));
        };
        match (base_value, user_value) {
            (Value::Table(b), Value::Table(u)) => overlay(b, u, &path)?,
            (b @ Value::Float(_), Value::Integer(i)) => *b = Value::Float(i as f64),
            (b, u) if std::mem::discriminant(b) == std::mem::discriminant(&u) => *b = u,
            (b, u) => return Err(Error::config(path, format!("expected a {}, got a {}", type_name(b), type_name(&u)))),
        }
    }
    Ok(())
}

impl Config {
    /// Parses `user_toml` (which may be empty), overlays it on the defaults and validates the result.
    /// `source` names the user file in error messages.
    pub fn from_toml_str(user_toml: &str, source: &str) -> Result<Config> {
        let mut base: Table =
            DEFAULT_TOML.parse().map_err(|e: toml::de::Error| Error::config("<defaults>", e.to_string()))?;
        let user: Table = user_toml.parse().map_err(|e: toml::de::Error| {
            let at = match e.span() {
                Some(span) => format!("{source}:{}", line_number(user_toml, span.start)),
                None => source.to_string(),
            };
            Error::config(at, format!("not valid TOML: {}", e.message().trim_end()))
        })?;
        let config = overlay(&mut base, user, "")
            .and_then(|()| {
                Value::Table(base).try_into().map_err(|e: toml::de::Error| Error::config("", e.message().to_string()))
            })
            .and_then(|config: Config| config.validate().map(|()| config));
        config.map_err(|e| locate_in_file(e, user_toml, source))
    }

    /// Checks every section's ranges; the first violation is returned with its dotted key.
    pub fn validate(&self) -> Result<()> {
        self.reader.validate()?;
        self.attitude.validate()?;
        self.magnetic.validate()?;
        self.wifi.validate()?;
        self.aps.validate()?;
        self.pdr.validate()?;
        self.filter.validate()?;
        self.survey.validate()?;
        self.fusion.validate()?;
        self.particle.validate()?;
        self.health.validate()?;
        self.floor.validate()?;
        Ok(())
    }

    /// The resolved configuration as TOML (what `indoornav config` prints and site maps store).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# could not serialise the configuration: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_validate() {
        let c = Config::default();
        c.validate().unwrap();
        // Round trip through the printed form.
        let again = Config::from_toml_str(&c.to_toml(), "printed").unwrap();
        assert_eq!(c, again);
    }

    #[test]
    fn every_default_key_names_its_unit() {
        // Keys end in a unit (`_s`, `_m`, `_deg`, ...) or are counts, flags or names. This keeps the
        // convention honest as sections are added.
        let table: Table = DEFAULT_TOML.parse().unwrap();
        let suffixes = [
            "_s",
            "_m",
            "_deg",
            "_dps",
            "_rad",
            "_rps",
            "_hz",
            "_ut",
            "_ut2",
            "_gauss",
            "_dbm",
            "_db",
            "_mps",
            "_mps2",
            "_m2",
            "_count",
            "_steps",
            "_ratio",
            "_percent",
            "_sigma",
            "_per_s",
            "_dps_per_s",
            "_mps2_per_s",
            "_hpa",
            "_seed",
            "_probability",
            "_exponent",
        ];
        let unitless_prefixes = ["use_", "enable_", "min_", "max_", "k_", "n_"];
        fn walk(t: &Table, prefix: &str, out: &mut Vec<String>) {
            for (k, v) in t {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                match v {
                    Value::Table(sub) => walk(sub, &path, out),
                    _ => out.push(path),
                }
            }
        }
        let mut keys = Vec::new();
        walk(&table, "", &mut keys);
        for path in keys {
            let leaf = path.rsplit('.').next().unwrap();
            let ok = suffixes.iter().any(|s| leaf.ends_with(s))
                || unitless_prefixes.iter().any(|p| leaf.starts_with(p))
                || leaf.ends_with("_mode")
                || leaf.ends_with("_method")
                || leaf.ends_with("_name");
            assert!(ok, "config key `{path}` does not say its unit (suffix) or kind (prefix)");
        }
    }

    #[test]
    fn unknown_keys_and_wrong_types_name_the_key() {
        let e = Config::from_toml_str("[reader]\nwifi_stale_thresh_s = 3.0\n", "user.toml").unwrap_err();
        assert!(e.to_string().contains("reader.wifi_stale_thresh_s"), "{e}");
        let e = Config::from_toml_str("[reader]\nwifi_stale_threshold_s = \"x\"\n", "user.toml").unwrap_err();
        assert!(e.to_string().contains("reader.wifi_stale_threshold_s"), "{e}");
        let e = Config::from_toml_str("[nosuch]\n", "user.toml").unwrap_err();
        assert!(e.to_string().contains("nosuch"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        let e = Config::from_toml_str("[reader]\nwifi_stale_threshold_s = -1\n", "user.toml").unwrap_err();
        assert!(e.to_string().contains("reader.wifi_stale_threshold_s"), "{e}");
    }

    #[test]
    fn errors_name_the_file_and_the_line() {
        let text = "# mine\n[reader]\n\nwifi_stale_threshold_s = -1\n";
        let e = Config::from_toml_str(text, "user.toml").unwrap_err().to_string();
        assert!(e.contains("user.toml:4: reader.wifi_stale_threshold_s: -1 is out of range"), "{e}");
        let e = Config::from_toml_str("[reader]\nfoo_s = 1\n", "user.toml").unwrap_err().to_string();
        assert!(e.contains("user.toml:2: reader.foo_s: unknown key"), "{e}");
        let e = Config::from_toml_str("[reader]\n\nwifi_stale_threshold_s = abc\n", "user.toml").unwrap_err();
        assert!(e.to_string().contains("user.toml:3: not valid TOML"), "{e}");
    }

    #[test]
    fn integers_are_accepted_for_float_keys() {
        let c = Config::from_toml_str("[reader]\nwifi_stale_threshold_s = 5\n", "user.toml").unwrap();
        assert_eq!(c.reader.wifi_stale_threshold_s, 5.0);
    }
}
