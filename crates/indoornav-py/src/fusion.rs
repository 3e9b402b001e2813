//! The fusion engine from Python: `PreparedMap` (a site map prepared once for positioning), `locate` (batch
//! replay of a recording through the streaming engine), `Engine` (the streaming engine itself), and the
//! strategy table. Wrapped by `indoornav.locate` (see `python/indoornav/locate.py`).

use std::sync::Arc;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::config::PyConfig;
use crate::errors::{core_err, InputError, StrategyError};
use crate::marshal::to_py;
use crate::pdr::{events_dict, PyStepModel};
use crate::recording::PyRecording;
use crate::sitemap::PySiteMap;
use crate::trajectory::trajectory_to_dict;
use indoornav_core::attitude::GyroBiasPrior;
use indoornav_core::fusion::{self, condition, Diagnostics, Engine, Init, PreparedMap, StartPose, Strategy};
use indoornav_core::pdr::{Step, StepEvent};
use indoornav_core::trajectory::Trajectory;
use indoornav_core::Config;

fn config_or_default(config: Option<&PyConfig>) -> Config {
    config.map(|c| c.inner.clone()).unwrap_or_default()
}

/// A site map prepared for positioning (radio map and magnetic index), shared by every walk positioned
/// against it. Build it once per map and configuration.
#[pyclass(name = "PreparedMap", module = "indoornav._core", frozen)]
#[derive(Clone)]
pub struct PyPreparedMap {
    pub inner: Arc<PreparedMap>,
    pub config_toml: String,
}

#[pymethods]
impl PyPreparedMap {
    /// Prepares `site_map` (None: an empty map, for `dr` with a known start) with `config`'s `[wifi]` and
    /// `[magnetic]` sections.
    #[new]
    #[pyo3(signature = (site_map = None, config = None))]
    fn new(py: Python<'_>, site_map: Option<&PySiteMap>, config: Option<&PyConfig>) -> PyResult<Self> {
        let cfg = config_or_default(config);
        let toml = cfg.to_toml();
        let map = site_map.map(|m| m.inner.clone());
        let prepared = py
            .detach(move || match map {
                Some(m) => PreparedMap::new(&m, &cfg),
                None => PreparedMap::empty(&cfg),
            })
            .map_err(core_err)?;
        Ok(PyPreparedMap { inner: Arc::new(prepared), config_toml: toml })
    }

    /// WiFi RPs in the radio map.
    #[getter]
    fn wifi_rp_count(&self) -> usize {
        self.inner.radio().rp_count()
    }

    /// APs in the radio map.
    #[getter]
    fn ap_count(&self) -> usize {
        self.inner.radio().ap_count()
    }

    /// Points of the magnetic index (paths resampled at the profile spacing).
    #[getter]
    fn mag_point_count(&self) -> usize {
        self.inner.mag().point_count()
    }

    /// Floors of the map.
    #[getter]
    fn floors(&self) -> Vec<i32> {
        self.inner.floors().to_vec()
    }

    /// Site name.
    #[getter]
    fn site(&self) -> String {
        self.inner.site().to_string()
    }

    /// The WiFi likelihood's width on this site (learned from its survey, leave one walk out), a dict, or
    /// None.
    #[getter]
    fn likelihood_calibration<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner.likelihood_calibration().map(|c| to_py(py, c)).transpose()
    }

    /// What the map cannot do, in plain words.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.inner.notes().to_vec()
    }

    /// The configuration (TOML) it was prepared with.
    #[getter]
    fn config_toml(&self) -> String {
        self.config_toml.clone()
    }

    /// AP index of a BSSID (`Engine.push_wifi` takes indices or BSSIDs), or None when the map lacks it.
    fn ap_index(&self, bssid: &str) -> Option<u32> {
        self.inner.radio().ap_index(bssid)
    }

    fn __repr__(&self) -> String {
        format!(
            "<PreparedMap {:?}: {} WiFi RPs, {} APs, {} magnetic points>",
            self.inner.site(),
            self.inner.radio().rp_count(),
            self.inner.radio().ap_count(),
            self.inner.mag().point_count()
        )
    }
}

fn strategy_of(name: &str) -> PyResult<Strategy> {
    Strategy::from_name(name).map_err(core_err)
}

/// Every strategy as (name, thesis label, description), in the thesis's order.
#[pyfunction]
fn fusion_strategies() -> Vec<(&'static str, &'static str, &'static str)> {
    Strategy::ALL.iter().map(|s| (s.name(), s.label(), s.description())).collect()
}

/// Names of the diagnostic conditions (bit order).
#[pyfunction]
fn fusion_condition_names() -> Vec<&'static str> {
    condition::names(u32::MAX)
}

fn traj_out<'py>(py: Python<'py>, t: &Trajectory, g: &Diagnostics) -> PyResult<Bound<'py, PyDict>> {
    let d = trajectory_to_dict(py, t)?;
    d.set_item("diagnostics", to_py(py, g)?)?;
    Ok(d)
}

fn pose_of(d: &Bound<'_, PyDict>) -> PyResult<StartPose> {
    let get = |k: &str| -> PyResult<f64> {
        d.get_item(k)?
            .ok_or_else(|| InputError::new_err(format!("start pose: missing key `{k}`")))?
            .extract::<f64>()
            .map_err(|e| InputError::new_err(format!("start pose: `{k}`: {e}")))
    };
    let floor = match d.get_item("floor")? {
        Some(v) if !v.is_none() => {
            v.extract::<i32>().map_err(|e| InputError::new_err(format!("start pose: `floor`: {e}")))?
        }
        _ => 0,
    };
    let mut p = StartPose::pose(get("t_s")?, get("x_m")?, get("y_m")?, get("heading_rad")?, floor);
    if let Some(v) = d.get_item("position_sigma_m")? {
        if !v.is_none() {
            p.position_sigma_m = Some(v.extract()?);
        }
    }
    if let Some(v) = d.get_item("heading_sigma_rad")? {
        if !v.is_none() {
            p.heading_sigma_rad = Some(v.extract()?);
        }
    }
    Ok(p)
}

fn pose_dict<'py>(py: Python<'py>, p: &StartPose) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", p.t_s)?;
    d.set_item("x_m", p.x_m)?;
    d.set_item("y_m", p.y_m)?;
    d.set_item("heading_rad", p.heading_rad)?;
    d.set_item("floor", p.floor)?;
    d.set_item("position_sigma_m", p.position_sigma_m)?;
    d.set_item("heading_sigma_rad", p.heading_sigma_rad)?;
    Ok(d)
}

fn check_prepared(prepared: &PyPreparedMap, cfg: &Config) -> PyResult<()> {
    prepared
        .inner
        .check_config(cfg)
        .map_err(|e| InputError::new_err(format!("{e} (PreparedMap(site_map, config) with the config of this run)")))
}

/// Runs `strategy` over `recording` through the streaming engine. `init`: `truth` (the known start pose
/// from the first truth point), `wifi` (WiFi alone), or a dict start pose (`t_s`, `x_m`, `y_m`,
/// `heading_rad`, `floor`). Returns the trajectory dict with `diagnostics`.
#[pyfunction]
#[pyo3(signature = (prepared, recording, strategy, config = None, init = None, step_model = None, smooth = false))]
#[allow(clippy::too_many_arguments)]
fn locate<'py>(
    py: Python<'py>,
    prepared: &PyPreparedMap,
    recording: &PyRecording,
    strategy: &str,
    config: Option<&PyConfig>,
    init: Option<&Bound<'py, PyAny>>,
    step_model: Option<&PyStepModel>,
    smooth: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let s = strategy_of(strategy)?;
    let mut cfg = config_or_default(config);
    check_prepared(prepared, &cfg)?;
    if smooth {
        if s != Strategy::Pf {
            return Err(StrategyError::new_err(format!(
                "smoothing needs the particle filter's past: only strategy pf can be smoothed, not {strategy}"
            )));
        }
        cfg.particle.enable_smoothing = true;
    }
    let init = match init {
        None => Init::Truth,
        Some(v) if v.is_none() => Init::Truth,
        Some(v) => {
            if let Ok(name) = v.extract::<String>() {
                match name.as_str() {
                    "truth" => Init::Truth,
                    // `wifi` is the name the start from nothing had before (`--init wifi`).
                    "none" | "wifi" => Init::Nothing,
                    other => {
                        return Err(StrategyError::new_err(format!(
                            "unknown initialisation {other:?}; known: truth, none (alias wifi), or a start-pose dict"
                        )))
                    }
                }
            } else if let Ok(d) = v.cast::<PyDict>() {
                Init::Pose(pose_of(d)?)
            } else {
                return Err(InputError::new_err("init must be 'truth', 'wifi' or a start-pose dict"));
            }
        }
    };
    let map = prepared.inner.clone();
    let rec = recording.inner.clone();
    let model = step_model.map(|m| m.inner.clone());
    let out =
        py.detach(move || fusion::run_with_output(&map, &rec, s, &cfg, &init, model.as_ref())).map_err(core_err)?;
    let d = traj_out(py, &out.trajectory, &out.diagnostics)?;
    d.set_item("steps", steps_dict(py, &out.steps)?)?;
    d.set_item("truth_points_used", out.known_start.map(|k| k.truth_points_used))?;
    let smoothed = match &out.smoothed {
        Some(t) => Some(traj_out(py, t, &out.diagnostics)?),
        None => None,
    };
    d.set_item("smoothed", smoothed)?;
    Ok(d)
}

/// Steps as arrays: the detector's event fields, `length_m`, `heading_rad` (site frame) and
/// `dheading_rad`.
fn steps_dict<'py>(py: Python<'py>, steps: &[Step]) -> PyResult<Bound<'py, PyDict>> {
    let events: Vec<StepEvent> = steps.iter().map(|s| s.event).collect();
    let d = events_dict(py, &events)?;
    d.set_item("length_m", PyArray1::from_iter(py, steps.iter().map(|s| s.length_m)))?;
    d.set_item("heading_rad", PyArray1::from_iter(py, steps.iter().map(|s| s.heading_rad)))?;
    d.set_item("dheading_rad", PyArray1::from_iter(py, steps.iter().map(|s| s.dheading_rad)))?;
    Ok(d)
}

/// The known start pose of `--init truth` for a recording (first truth point, heading by the chord rule),
/// with `truth_points_used`: the leading truth points it is made of.
#[pyfunction]
#[pyo3(signature = (recording, config = None, step_model = None))]
fn truth_start_pose<'py>(
    py: Python<'py>,
    recording: &PyRecording,
    config: Option<&PyConfig>,
    step_model: Option<&PyStepModel>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config_or_default(config);
    let rec = recording.inner.clone();
    let model = step_model.map(|m| m.inner.clone());
    let k = py.detach(move || fusion::truth_start_pose(&rec, &cfg, model.as_ref())).map_err(core_err)?;
    let d = pose_dict(py, &k.pose)?;
    d.set_item("truth_points_used", k.truth_points_used)?;
    Ok(d)
}

/// How many leading truth points the known start of `--init truth` uses (the first, and up to the first one
/// `pdr.init_baseline_m` from it): scoring leaves them out.
#[pyfunction]
#[pyo3(signature = (recording, config = None))]
fn known_start_truth_points(recording: &PyRecording, config: Option<&PyConfig>) -> usize {
    let cfg = config_or_default(config);
    fusion::known_start_truth_points(&recording.inner.truth, cfg.pdr.init_baseline_m)
}

/// The streaming engine: push sensor events in time order (up to `fusion.reorder_window_s` out of order is
/// put back in order), read the estimate and the diagnostics at any time.
#[pyclass(name = "Engine", module = "indoornav._core")]
pub struct PyEngine {
    inner: Option<Engine>,
    map: Arc<PreparedMap>,
}

impl PyEngine {
    fn engine(&mut self) -> PyResult<&mut Engine> {
        self.inner.as_mut().ok_or_else(|| InputError::new_err("the engine was finished"))
    }
}

#[pymethods]
impl PyEngine {
    /// `start_pose`: a dict (`t_s`, `x_m`, `y_m`, `heading_rad`, `floor`), or None to start from WiFi alone.
    /// `gyro_os_calibrated`: True when the gyro samples are already calibrated by the OS (Android
    /// `TYPE_GYROSCOPE`), False for a raw gyro, None for `attitude.gyro_bias_prior_mode`.
    #[new]
    #[pyo3(signature = (prepared, strategy, config = None, start_pose = None, step_model = None, gyro_os_calibrated = None))]
    fn new(
        prepared: &PyPreparedMap,
        strategy: &str,
        config: Option<&PyConfig>,
        start_pose: Option<&Bound<'_, PyDict>>,
        step_model: Option<&PyStepModel>,
        gyro_os_calibrated: Option<bool>,
    ) -> PyResult<Self> {
        let s = strategy_of(strategy)?;
        let cfg = config_or_default(config);
        check_prepared(prepared, &cfg)?;
        let pose = start_pose.map(pose_of).transpose()?;
        let mut engine = Engine::new(prepared.inner.clone(), s, &cfg, pose, step_model.map(|m| m.inner.clone()))
            .map_err(core_err)?;
        if let Some(os) = gyro_os_calibrated {
            let prior = if os { GyroBiasPrior::OsCalibrated } else { GyroBiasPrior::Raw };
            engine.set_gyro_bias_prior(prior).map_err(core_err)?;
        }
        Ok(PyEngine { inner: Some(engine), map: prepared.inner.clone() })
    }

    /// One accelerometer sample, m/s^2.
    fn push_accel(&mut self, t_s: f64, x: f64, y: f64, z: f64) -> PyResult<()> {
        self.engine()?.push_accel(t_s, [x, y, z]);
        Ok(())
    }

    /// One gyroscope sample, rad/s.
    fn push_gyro(&mut self, t_s: f64, x: f64, y: f64, z: f64) -> PyResult<()> {
        self.engine()?.push_gyro(t_s, [x, y, z]);
        Ok(())
    }

    /// One magnetometer sample, uT.
    fn push_mag(&mut self, t_s: f64, x: f64, y: f64, z: f64) -> PyResult<()> {
        self.engine()?.push_mag(t_s, [x, y, z]);
        Ok(())
    }

    /// One WiFi scan: a list of (BSSID or AP index, RSS dBm).
    fn push_wifi(&mut self, t_s: f64, scan: &Bound<'_, PyList>) -> PyResult<()> {
        let mut out = Vec::with_capacity(scan.len());
        for item in scan.iter() {
            let (ap, rss): (Bound<'_, PyAny>, f64) =
                item.extract().map_err(|e| InputError::new_err(format!("WiFi scan entry: {e}")))?;
            let idx = if let Ok(name) = ap.extract::<String>() {
                self.map.ap_index(&name)
            } else {
                ap.extract::<u32>().map_err(|e| InputError::new_err(format!("WiFi scan AP: {e}")))?
            };
            out.push((idx, rss));
        }
        self.engine()?.push_wifi(t_s, &out);
        Ok(())
    }

    /// One barometer sample, hPa.
    fn push_pressure(&mut self, t_s: f64, pressure_hpa: f64) -> PyResult<()> {
        self.engine()?.push_pressure(t_s, pressure_hpa);
        Ok(())
    }

    /// One BLE advertisement: the beacon (an index of the caller's numbering) and its RSS, dBm.
    fn push_ble(&mut self, t_s: f64, beacon: u32, rss_dbm: f64) -> PyResult<()> {
        self.engine()?.push_ble(t_s, beacon, rss_dbm);
        Ok(())
    }

    /// Processes every buffered event now.
    fn flush(&mut self) -> PyResult<()> {
        self.engine()?.flush();
        Ok(())
    }

    /// The current estimate as a dict (None before the first one).
    fn estimate<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match self.engine()?.estimate() {
            Some(e) => Ok(Some(to_py(py, &e)?)),
            None => Ok(None),
        }
    }

    /// Diagnostics so far.
    fn diagnostics<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = self.engine()?.diagnostics().clone();
        to_py(py, &d)
    }

    /// Epochs, fixes and steps produced since the last call, as a trajectory dict (`steps` as arrays).
    fn drain<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.engine()?;
        let out = e.drain();
        let t =
            Trajectory { strategy: e.strategy().name().into(), epochs: out.epochs, fixes: out.fixes, notes: vec![] };
        let d = trajectory_to_dict(py, &t)?;
        d.set_item("steps", steps_dict(py, &out.steps)?)?;
        Ok(d)
    }

    /// Ends the stream: everything not drained yet, with the run's notes, steps and diagnostics.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.inner.take().ok_or_else(|| InputError::new_err("the engine was finished"))?;
        let (t, steps, d) = e.finish();
        let out = traj_out(py, &t, &d)?;
        out.set_item("steps", steps_dict(py, &steps)?)?;
        Ok(out)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPreparedMap>()?;
    m.add_class::<PyEngine>()?;
    m.add_function(wrap_pyfunction!(locate, m)?)?;
    m.add_function(wrap_pyfunction!(truth_start_pose, m)?)?;
    m.add_function(wrap_pyfunction!(known_start_truth_points, m)?)?;
    m.add_function(wrap_pyfunction!(fusion_strategies, m)?)?;
    m.add_function(wrap_pyfunction!(fusion_condition_names, m)?)?;
    Ok(())
}
