//! Pedestrian dead reckoning from Python: step detection, truth segments, step-length fits and models.
//! Wrapped by `indoornav.pdr` (see `python/indoornav/pdr.py`).

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::PyConfig;
use crate::errors::{core_err, InputError};
use crate::recording::PyRecording;
use crate::trajectory::trajectory_to_dict;
use indoornav_core::filter::{FilterInit, FixOutcome, Gate, PositionFilter, PositionFix};
use indoornav_core::pdr::{self, DrInit, FitLaw, StepEvent, StepLaw, StepModel, StepStats, TruthSegment};
use indoornav_core::trajectory::FixSource;
use indoornav_core::Config;

fn config_or_default(config: Option<&PyConfig>) -> Config {
    config.map(|c| c.inner.clone()).unwrap_or_default()
}

/// A step-length model (linear 2-7 or Weinberg), serialisable as TOML.
#[pyclass(name = "StepModel", module = "indoornav._core", frozen)]
#[derive(Clone)]
pub struct PyStepModel {
    pub inner: StepModel,
}

#[pymethods]
impl PyStepModel {
    /// The default model of a configuration: Weinberg with `pdr.k_weinberg`.
    #[staticmethod]
    #[pyo3(signature = (config = None))]
    fn default(config: Option<&PyConfig>) -> Self {
        PyStepModel { inner: StepModel::default_weinberg(&config_or_default(config).pdr) }
    }

    /// A linear model SL = a f + b v + c (2-7), plus d |dpsi| for the step's turn (0: plain 2-7).
    #[staticmethod]
    #[pyo3(signature = (a_m_per_hz, b_m_per_m2s4, c_m, device = String::new(), d_m_per_rad = 0.0))]
    fn linear(a_m_per_hz: f64, b_m_per_m2s4: f64, c_m: f64, device: String, d_m_per_rad: f64) -> PyResult<Self> {
        let inner =
            StepModel { device, law: StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad }, fit: None };
        inner.validate().map_err(core_err)?;
        Ok(PyStepModel { inner })
    }

    /// A Weinberg model SL = K (a_max - a_min)^(1/4).
    #[staticmethod]
    #[pyo3(signature = (k, device = String::new()))]
    fn weinberg(k: f64, device: String) -> PyResult<Self> {
        let inner = StepModel { device, law: StepLaw::Weinberg { k }, fit: None };
        inner.validate().map_err(core_err)?;
        Ok(PyStepModel { inner })
    }

    /// Reads a model written by `to_toml`.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        StepModel::from_toml(text).map(|inner| PyStepModel { inner }).map_err(core_err)
    }

    /// The model as TOML (what a site map stores).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// `linear` or `weinberg`.
    #[getter]
    fn law(&self) -> &'static str {
        match self.inner.law {
            StepLaw::Linear { .. } => "linear",
            StepLaw::Weinberg { .. } => "weinberg",
        }
    }

    #[getter]
    fn device(&self) -> String {
        self.inner.device.clone()
    }

    /// The parameters: `a_m_per_hz`, `b_m_per_m2s4`, `c_m`, `d_m_per_rad` (linear) or `k` (Weinberg).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        match self.inner.law {
            StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } => {
                d.set_item("a_m_per_hz", a_m_per_hz)?;
                d.set_item("b_m_per_m2s4", b_m_per_m2s4)?;
                d.set_item("c_m", c_m)?;
                d.set_item("d_m_per_rad", d_m_per_rad)?;
            }
            StepLaw::Weinberg { k } => d.set_item("k", k)?,
        }
        Ok(d)
    }

    /// Training figures of a fitted model (None when not fitted).
    #[getter]
    fn fit<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(f) = &self.inner.fit else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("walks_count", f.walks_count)?;
        d.set_item("segments_count", f.segments_count)?;
        d.set_item("rejected_segments_count", f.rejected_segments_count)?;
        d.set_item("distance_m", f.distance_m)?;
        d.set_item("steps", f.steps)?;
        d.set_item("residual_rms_m", f.residual_rms_m)?;
        d.set_item("residual_percent", f.residual_percent)?;
        Ok(Some(d))
    }

    /// Model lengths for step arrays (frequency, variance, swing, and optionally each step's heading change
    /// for the turn term), clamped to the configured bounds.
    #[pyo3(signature = (f_hz, accel_var_m2s4, swing_mps2, config = None, dheading_rad = None))]
    fn lengths_m<'py>(
        &self,
        py: Python<'py>,
        f_hz: Vec<f64>,
        accel_var_m2s4: Vec<f64>,
        swing_mps2: Vec<f64>,
        config: Option<&PyConfig>,
        dheading_rad: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if f_hz.len() != accel_var_m2s4.len() || f_hz.len() != swing_mps2.len() {
            return Err(InputError::new_err("lengths_m: f_hz, accel_var_m2s4 and swing_mps2 differ in length"));
        }
        if dheading_rad.as_ref().is_some_and(|d| d.len() != f_hz.len()) {
            return Err(InputError::new_err("lengths_m: dheading_rad and f_hz differ in length"));
        }
        let cfg = config_or_default(config).pdr;
        let dpsi = dheading_rad.unwrap_or_else(|| vec![0.0; f_hz.len()]);
        let out = f_hz.iter().zip(&accel_var_m2s4).zip(&swing_mps2).zip(&dpsi).map(|(((f, v), s), dp)| {
            let ev = StepEvent {
                t_s: 0.0,
                period_s: 1.0 / f,
                f_hz: *f,
                accel_var_m2s4: *v,
                swing_mps2: *s,
                first_of_bout: false,
            };
            self.inner.length_turning_m(&ev, *dp, &cfg)
        });
        Ok(PyArray1::from_iter(py, out))
    }

    /// Distance the model assigns to each truth segment (the dict `step_segments` returns), metres.
    fn segment_distances_m<'py>(
        &self,
        py: Python<'py>,
        segments: &Bound<'py, PyDict>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let segs = segments_from_dict(segments)?;
        Ok(PyArray1::from_iter(py, segs.iter().map(|s| s.model_distance_m(&self.inner))))
    }

    fn __repr__(&self) -> String {
        format!("<StepModel {} device={:?} {:?}>", self.law(), self.inner.device, self.inner.law)
    }
}

fn stats_dict<'py>(py: Python<'py>, s: &StepStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("samples", s.samples)?;
    d.set_item("skipped_samples", s.skipped_samples)?;
    d.set_item("implausible_samples", s.implausible_samples)?;
    d.set_item("swing_resets", s.swing_resets)?;
    d.set_item("capped_peaks", s.capped_peaks)?;
    d.set_item("gaps", s.gaps)?;
    d.set_item("peaks", s.peaks)?;
    d.set_item("rejected_small", s.rejected_small)?;
    d.set_item("merged_too_fast", s.merged_too_fast)?;
    d.set_item("steps", s.steps)?;
    d.set_item("bouts", s.bouts)?;
    d.set_item("short_bouts", s.short_bouts)?;
    d.set_item("short_bout_steps", s.short_bout_steps)?;
    Ok(d)
}

/// Step arrays: `t_s`, `period_s`, `f_hz`, `accel_var_m2s4`, `swing_mps2`, `first_of_bout`.
pub fn events_dict<'py>(py: Python<'py>, ev: &[StepEvent]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", PyArray1::from_iter(py, ev.iter().map(|e| e.t_s)))?;
    d.set_item("period_s", PyArray1::from_iter(py, ev.iter().map(|e| e.period_s)))?;
    d.set_item("f_hz", PyArray1::from_iter(py, ev.iter().map(|e| e.f_hz)))?;
    d.set_item("accel_var_m2s4", PyArray1::from_iter(py, ev.iter().map(|e| e.accel_var_m2s4)))?;
    d.set_item("swing_mps2", PyArray1::from_iter(py, ev.iter().map(|e| e.swing_mps2)))?;
    d.set_item("first_of_bout", PyArray1::from_iter(py, ev.iter().map(|e| e.first_of_bout)))?;
    Ok(d)
}

/// Detects the steps of a recording: a dict of step arrays plus `stats` (detector counters).
#[pyfunction]
#[pyo3(signature = (recording, config = None))]
fn detect_steps<'py>(
    py: Python<'py>,
    recording: &PyRecording,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config_or_default(config);
    let rec = recording.inner.clone();
    let (events, stats) = py.detach(move || pdr::detect_steps(&rec.accel_mps2, &cfg.pdr));
    let d = events_dict(py, &events)?;
    d.set_item("stats", stats_dict(py, &stats)?)?;
    Ok(d)
}

const SEGMENT_KEYS: [&str; 8] =
    ["walk", "t0_s", "t1_s", "distance_m", "steps", "sum_f_hz", "sum_var_m2s4", "sum_swing_qr"];

fn segments_dict<'py>(py: Python<'py>, segs: &[TruthSegment]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(SEGMENT_KEYS[0], PyArray1::from_iter(py, segs.iter().map(|s| s.walk)))?;
    d.set_item(SEGMENT_KEYS[1], PyArray1::from_iter(py, segs.iter().map(|s| s.t0_s)))?;
    d.set_item(SEGMENT_KEYS[2], PyArray1::from_iter(py, segs.iter().map(|s| s.t1_s)))?;
    d.set_item(SEGMENT_KEYS[3], PyArray1::from_iter(py, segs.iter().map(|s| s.distance_m)))?;
    d.set_item(SEGMENT_KEYS[4], PyArray1::from_iter(py, segs.iter().map(|s| s.steps)))?;
    d.set_item(SEGMENT_KEYS[5], PyArray1::from_iter(py, segs.iter().map(|s| s.sum_f_hz)))?;
    d.set_item(SEGMENT_KEYS[6], PyArray1::from_iter(py, segs.iter().map(|s| s.sum_var_m2s4)))?;
    d.set_item(SEGMENT_KEYS[7], PyArray1::from_iter(py, segs.iter().map(|s| s.sum_swing_qr)))?;
    d.set_item(TURN_KEY, PyArray1::from_iter(py, segs.iter().map(|s| s.sum_turn_rad)))?;
    Ok(d)
}

/// The turn sums of the segments; optional when reading segments back (a dict without it: straight steps).
const TURN_KEY: &str = "sum_turn_rad";

fn segments_from_dict(d: &Bound<'_, PyDict>) -> PyResult<Vec<TruthSegment>> {
    let mut cols: Vec<Vec<f64>> = Vec::with_capacity(SEGMENT_KEYS.len());
    for k in SEGMENT_KEYS {
        let v = d.get_item(k)?.ok_or_else(|| InputError::new_err(format!("segments: missing key `{k}`")))?;
        cols.push(v.extract::<Vec<f64>>().map_err(|e| InputError::new_err(format!("segments: `{k}`: {e}")))?);
    }
    let turn: Option<Vec<f64>> = match d.get_item(TURN_KEY)? {
        Some(v) => {
            Some(v.extract::<Vec<f64>>().map_err(|e| InputError::new_err(format!("segments: `{TURN_KEY}`: {e}")))?)
        }
        None => None,
    };
    let n = cols[0].len();
    if cols.iter().any(|c| c.len() != n) || turn.as_ref().is_some_and(|c| c.len() != n) {
        return Err(InputError::new_err("segments: the arrays differ in length"));
    }
    Ok((0..n)
        .map(|i| TruthSegment {
            walk: cols[0][i] as u32,
            t0_s: cols[1][i],
            t1_s: cols[2][i],
            distance_m: cols[3][i],
            steps: cols[4][i],
            sum_f_hz: cols[5][i],
            sum_var_m2s4: cols[6][i],
            sum_swing_qr: cols[7][i],
            sum_turn_rad: turn.as_ref().map_or(0.0, |c| c[i]),
        })
        .collect())
}

/// Truth segments of several walks (walk numbers are the list positions): one row per pair of consecutive
/// truth points with the step shares and sums the fit uses.
#[pyfunction]
#[pyo3(signature = (recordings, config = None))]
fn step_segments<'py>(
    py: Python<'py>,
    recordings: Vec<PyRef<'py, PyRecording>>,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config_or_default(config);
    let recs: Vec<_> = recordings.iter().map(|r| r.inner.clone()).collect();
    let segs = py.detach(move || {
        let mut out = Vec::new();
        for (w, rec) in recs.iter().enumerate() {
            out.extend(pdr::walk_truth_segments(rec, &cfg, w as u32));
        }
        out
    });
    segments_dict(py, &segs)
}

fn parse_law(law: &str) -> PyResult<FitLaw> {
    match law {
        "linear" => Ok(FitLaw::Linear),
        "weinberg" => Ok(FitLaw::Weinberg),
        other => Err(InputError::new_err(format!("unknown step-length law `{other}` (known: linear, weinberg)"))),
    }
}

/// Fits a step-length model from truth segments (the dict `step_segments` returns, or a subset of it).
#[pyfunction]
#[pyo3(signature = (segments, law = "linear", device = String::new(), config = None))]
fn fit_step_model_segments(
    segments: &Bound<'_, PyDict>,
    law: &str,
    device: String,
    config: Option<&PyConfig>,
) -> PyResult<PyStepModel> {
    let segs = segments_from_dict(segments)?;
    let cfg = config_or_default(config);
    pdr::fit_step_model(&segs, parse_law(law)?, &device, &cfg.pdr).map(|inner| PyStepModel { inner }).map_err(core_err)
}

/// Which segments a fit would use (`pdr::is_plausible_segment`), as a bool array.
#[pyfunction]
#[pyo3(signature = (segments, config = None))]
fn plausible_segments<'py>(
    py: Python<'py>,
    segments: &Bound<'py, PyDict>,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let segs = segments_from_dict(segments)?;
    let cfg = config_or_default(config);
    Ok(PyArray1::from_iter(py, segs.iter().map(|s| pdr::is_plausible_segment(s, &cfg.pdr))))
}

fn fix_source(name: &str) -> PyResult<FixSource> {
    let all = [
        FixSource::Wifi,
        FixSource::WifiDiff,
        FixSource::WifiProfile,
        FixSource::WifiTrilat,
        FixSource::Mm,
        FixSource::Known,
    ];
    all.into_iter().find(|s| s.name() == name).ok_or_else(|| {
        let known: Vec<&str> = all.iter().map(|s| s.name()).collect();
        InputError::new_err(format!("unknown fix source `{name}` (known: {})", known.join(", ")))
    })
}

fn outcome_dict<'py>(py: Python<'py>, o: &FixOutcome) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("innovation_e_m", o.innovation_e_m)?;
    d.set_item("innovation_n_m", o.innovation_n_m)?;
    d.set_item("innovation_m", o.innovation_m)?;
    d.set_item("nis", o.nis)?;
    d.set_item("used", o.used)?;
    d.set_item("reason", o.reason)?;
    d.set_item("effective_sigma_m", o.effective_sigma_m)?;
    Ok(d)
}

/// The position-tracking Kalman filter (4-10, 4-11) for experiments from Python: predict per step, update
/// with 2-D fixes. Gates: `"config"` (both `[filter]` gates), `"none"`, `"innovation"`, `"chi2"`.
#[pyclass(name = "PositionFilter", module = "indoornav._core")]
pub struct PyPositionFilter {
    inner: PositionFilter,
    cfg: Config,
}

#[pymethods]
impl PyPositionFilter {
    #[new]
    #[pyo3(signature = (t_s, x_m, y_m, heading_rad, floor = 0, config = None, position_sigma_m = None, heading_sigma_rad = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        t_s: f64,
        x_m: f64,
        y_m: f64,
        heading_rad: f64,
        floor: i32,
        config: Option<&PyConfig>,
        position_sigma_m: Option<f64>,
        heading_sigma_rad: Option<f64>,
    ) -> PyResult<Self> {
        let cfg = config_or_default(config);
        let init = FilterInit { t_s, x_m, y_m, heading_rad, floor, position_sigma_m, heading_sigma_rad };
        let inner = PositionFilter::new(&init, &cfg.filter).map_err(core_err)?;
        Ok(PyPositionFilter { inner, cfg })
    }

    /// One step: model length (m) after a heading change (rad).
    fn predict_step(&mut self, t_s: f64, length_m: f64, dheading_rad: f64) -> PyResult<()> {
        self.inner.predict_step(t_s, length_m, dheading_rad).map_err(core_err)
    }

    /// The plain update with a fix (isotropic `sigma_m`, or a 2x2 `cov_m2`); returns the outcome dict.
    #[pyo3(signature = (t_s, x_m, y_m, sigma_m = None, cov_m2 = None, source = "known", gate = "config", adaptive = false))]
    #[allow(clippy::too_many_arguments)]
    fn update_position<'py>(
        &mut self,
        py: Python<'py>,
        t_s: f64,
        x_m: f64,
        y_m: f64,
        sigma_m: Option<f64>,
        cov_m2: Option<[[f64; 2]; 2]>,
        source: &str,
        gate: &str,
        adaptive: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let src = fix_source(source)?;
        let fix = match (sigma_m, cov_m2) {
            (Some(s), None) => PositionFix::isotropic(src, t_s, x_m, y_m, s),
            (None, Some(c)) => PositionFix { source: src, t_s, x_m, y_m, cov_m2: c },
            _ => return Err(InputError::new_err("update_position: give exactly one of sigma_m and cov_m2")),
        };
        let f = &self.cfg.filter;
        let gate = match gate {
            "config" => Gate::from_config(f),
            "none" => Gate::None,
            "innovation" => Gate::Innovation { max_m: f.max_innovation_m },
            "chi2" => Gate::ChiSquare { max_nis: f.max_nis },
            other => {
                return Err(InputError::new_err(format!(
                    "unknown gate `{other}` (known: config, none, innovation, chi2)"
                )))
            }
        };
        let out = if adaptive {
            self.inner.update_position_adaptive(&fix, gate)
        } else {
            self.inner.update_position(&fix, gate)
        };
        outcome_dict(py, &out)
    }

    #[getter]
    fn t_s(&self) -> f64 {
        self.inner.t_s()
    }
    /// (east, north), metres.
    #[getter]
    fn position_m(&self) -> (f64, f64) {
        let [e, n] = self.inner.position_m();
        (e, n)
    }
    #[getter]
    fn heading_rad(&self) -> f64 {
        self.inner.heading_rad()
    }
    #[getter]
    fn step_scale(&self) -> f64 {
        self.inner.step_scale()
    }
    /// Position covariance, 2x2, m^2.
    #[getter]
    fn cov_xy_m2(&self) -> [[f64; 2]; 2] {
        self.inner.cov_xy_m2()
    }
    /// Full 4x4 covariance in the order POS_E, POS_N, HEADING, STEP_SCALE.
    #[getter]
    fn covariance(&self) -> [[f64; 4]; 4] {
        self.inner.covariance()
    }
    #[getter]
    fn steps(&self) -> u64 {
        self.inner.steps()
    }
}

/// The strategy `dr` on one recording. `start_pose` (t_s, x_m, y_m, heading_rad, floor) replaces the known
/// start pose from the truth. Returns `trajectory` (the dict `Trajectory.from_dict` takes), `steps` (every
/// detected step with `length_m`, `heading_rad`, `dheading_rad`), `first_used_step`, `heading_offset_rad`,
/// `step_model` and `stats`.
#[pyfunction]
#[pyo3(signature = (recording, config = None, step_model = None, start_pose = None))]
fn run_dr<'py>(
    py: Python<'py>,
    recording: &PyRecording,
    config: Option<&PyConfig>,
    step_model: Option<&PyStepModel>,
    start_pose: Option<(f64, f64, f64, f64, i32)>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config_or_default(config);
    let rec = recording.inner.clone();
    let model = step_model.map(|m| m.inner.clone());
    let init = match start_pose {
        None => DrInit::FirstTruthPose,
        Some((t_s, x_m, y_m, heading_rad, floor)) => DrInit::Pose { t_s, x_m, y_m, heading_rad, floor },
    };
    let out = py.detach(move || pdr::dead_reckon(&rec, &cfg, &init, model.as_ref())).map_err(core_err)?;
    let d = PyDict::new(py);
    d.set_item("trajectory", trajectory_to_dict(py, &out.trajectory)?)?;
    let events: Vec<StepEvent> = out.steps.iter().map(|s| s.event).collect();
    let steps = events_dict(py, &events)?;
    steps.set_item("length_m", PyArray1::from_iter(py, out.steps.iter().map(|s| s.length_m)))?;
    steps.set_item("heading_rad", PyArray1::from_iter(py, out.steps.iter().map(|s| s.heading_rad)))?;
    steps.set_item("dheading_rad", PyArray1::from_iter(py, out.steps.iter().map(|s| s.dheading_rad)))?;
    d.set_item("steps", steps)?;
    d.set_item("first_used_step", out.first_used_step)?;
    d.set_item("heading_offset_rad", out.heading_offset_rad)?;
    d.set_item("step_model", PyStepModel { inner: out.model })?;
    d.set_item("stats", stats_dict(py, &out.stats)?)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyStepModel>()?;
    m.add_class::<PyPositionFilter>()?;
    m.add_function(wrap_pyfunction!(detect_steps, m)?)?;
    m.add_function(wrap_pyfunction!(step_segments, m)?)?;
    m.add_function(wrap_pyfunction!(fit_step_model_segments, m)?)?;
    m.add_function(wrap_pyfunction!(plausible_segments, m)?)?;
    m.add_function(wrap_pyfunction!(run_dr, m)?)?;
    Ok(())
}
