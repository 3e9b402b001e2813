//! The fusion engine from Python: `PreparedMap` (a site map prepared once for positioning), `locate` (batch
//! replay of a recording through the streaming engine), `Engine` (the streaming engine itself), and the
//! strategy table. Wrapped by `indoornav.locate` (see `python/indoornav/locate.py`).

use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::config::PyConfig;
use crate::errors::{core_err, InputError, StrategyError};
use crate::pdr::PyStepModel;
use crate::recording::PyRecording;
use crate::sitemap::PySiteMap;
use crate::trajectory::trajectory_to_dict;
use indoornav_core::attitude::GyroBiasPrior;
use indoornav_core::fusion::{
    self, condition, Diagnostics, Engine, Estimate, Init, PreparedMap, SourceCounts, StartPose, Strategy,
};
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

fn counts_dict<'py>(py: Python<'py>, c: &SourceCounts) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("attempts", c.attempts)?;
    d.set_item("positions", c.positions)?;
    d.set_item("used", c.used)?;
    let r = PyDict::new(py);
    for (k, v) in &c.by_reason {
        r.set_item(*k, *v)?;
    }
    d.set_item("by_reason", r)?;
    d.set_item("last_used_s", c.last_used_s)?;
    d.set_item("last_reason", c.last_reason)?;
    Ok(d)
}

fn diagnostics_dict<'py>(py: Python<'py>, g: &Diagnostics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("accel_events", g.accel_events)?;
    d.set_item("gyro_events", g.gyro_events)?;
    d.set_item("mag_events", g.mag_events)?;
    d.set_item("wifi_events", g.wifi_events)?;
    d.set_item("invalid_time_events", g.invalid_time_events)?;
    d.set_item("reordered_events", g.reordered_events)?;
    d.set_item("late_events", g.late_events)?;
    d.set_item("overflow_events", g.overflow_events)?;
    d.set_item("steps", g.steps)?;
    d.set_item("mag_saturated", g.mag_saturated)?;
    d.set_item("mag_missing", g.mag_missing)?;
    d.set_item("wifi", counts_dict(py, &g.wifi)?)?;
    d.set_item("mm", counts_dict(py, &g.mm)?)?;
    d.set_item("aligned_at_s", g.aligned_at_s)?;
    d.set_item("started_at_s", g.started_at_s)?;
    d.set_item("start", g.start)?;
    match &g.heading_fit {
        Some(f) => {
            let h = PyDict::new(py);
            h.set_item("offset_rad", f.offset_rad)?;
            h.set_item("offset_sigma_rad", f.offset_sigma_rad)?;
            h.set_item("t_s", f.t_s)?;
            h.set_item("x_m", f.x_m)?;
            h.set_item("y_m", f.y_m)?;
            h.set_item("position_sigma_m", f.position_sigma_m)?;
            h.set_item("fixes", f.fixes)?;
            h.set_item("inliers", f.inliers)?;
            h.set_item("residual_rms_m", f.residual_rms_m)?;
            h.set_item("baseline_m", f.baseline_m)?;
            d.set_item("heading_fit", h)?;
        }
        None => d.set_item("heading_fit", py.None())?,
    }
    d.set_item("start_attempts", g.start_attempts)?;
    d.set_item("dr_only_spans", g.dr_only_spans)?;
    d.set_item("dr_only_s", g.dr_only_s)?;
    d.set_item("recoveries", g.recoveries)?;
    d.set_item("resets", g.resets)?;
    d.set_item("outside_map_steps", g.outside_map_steps)?;
    d.set_item("conditions_seen", condition::names(g.conditions_seen))?;
    d.set_item("last_search_radius_m", g.last_search_radius_m)?;
    Ok(d)
}

fn estimate_dict<'py>(py: Python<'py>, e: &Estimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let p = &e.epoch;
    d.set_item("t_s", p.t_s)?;
    d.set_item("x_m", p.x_m)?;
    d.set_item("y_m", p.y_m)?;
    d.set_item("floor", p.floor)?;
    d.set_item("heading_rad", p.heading_rad)?;
    d.set_item("cov_xy_m2", vec![p.cov_xy_m2[0].to_vec(), p.cov_xy_m2[1].to_vec()])?;
    d.set_item("mode", e.mode.name())?;
    d.set_item("conditions", condition::names(e.conditions))?;
    d.set_item("now_s", e.now_s)?;
    d.set_item("since_fix_s", e.since_fix_s)?;
    Ok(d)
}

fn traj_out<'py>(py: Python<'py>, t: &Trajectory, g: &Diagnostics) -> PyResult<Bound<'py, PyDict>> {
    let d = trajectory_to_dict(py, t)?;
    d.set_item("diagnostics", diagnostics_dict(py, g)?)?;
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
#[pyo3(signature = (prepared, recording, strategy, config = None, init = None, step_model = None))]
fn locate<'py>(
    py: Python<'py>,
    prepared: &PyPreparedMap,
    recording: &PyRecording,
    strategy: &str,
    config: Option<&PyConfig>,
    init: Option<&Bound<'py, PyAny>>,
    step_model: Option<&PyStepModel>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = strategy_of(strategy)?;
    let cfg = config_or_default(config);
    check_prepared(prepared, &cfg)?;
    let init = match init {
        None => Init::Truth,
        Some(v) if v.is_none() => Init::Truth,
        Some(v) => {
            if let Ok(name) = v.extract::<String>() {
                match name.as_str() {
                    "truth" => Init::Truth,
                    "wifi" => Init::Wifi,
                    other => {
                        return Err(StrategyError::new_err(format!(
                            "unknown initialisation {other:?}; known: truth, wifi, or a start-pose dict"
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
    let (traj, diag) =
        py.detach(move || fusion::run_with_output(&map, &rec, s, &cfg, &init, model.as_ref())).map_err(core_err)?;
    traj_out(py, &traj, &diag)
}

/// The known start pose of `--init truth` for a recording (first truth point, heading by the PDR rule).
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
    let p = py.detach(move || fusion::truth_start_pose(&rec, &cfg, model.as_ref())).map_err(core_err)?;
    pose_dict(py, &p)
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

    /// Processes every buffered event now.
    fn flush(&mut self) -> PyResult<()> {
        self.engine()?.flush();
        Ok(())
    }

    /// The current estimate as a dict (None before the first one).
    fn estimate<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        match self.engine()?.estimate() {
            Some(e) => Ok(Some(estimate_dict(py, &e)?)),
            None => Ok(None),
        }
    }

    /// Diagnostics so far.
    fn diagnostics<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.engine()?.diagnostics().clone();
        diagnostics_dict(py, &d)
    }

    /// Epochs and fixes produced since the last call, as a trajectory dict.
    fn drain<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.engine()?;
        let out = e.drain();
        let t =
            Trajectory { strategy: e.strategy().name().into(), epochs: out.epochs, fixes: out.fixes, notes: vec![] };
        trajectory_to_dict(py, &t)
    }

    /// Ends the stream: everything not drained yet, with the run's notes and diagnostics.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.inner.take().ok_or_else(|| InputError::new_err("the engine was finished"))?;
        let (t, d) = e.finish();
        traj_out(py, &t, &d)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPreparedMap>()?;
    m.add_class::<PyEngine>()?;
    m.add_function(wrap_pyfunction!(locate, m)?)?;
    m.add_function(wrap_pyfunction!(truth_start_pose, m)?)?;
    m.add_function(wrap_pyfunction!(fusion_strategies, m)?)?;
    m.add_function(wrap_pyfunction!(fusion_condition_names, m)?)?;
    Ok(())
}
