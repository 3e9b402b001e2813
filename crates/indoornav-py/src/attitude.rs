//! The attitude filter from Python: a batch replay over a recording, returned as numpy arrays plus a dict of
//! diagnostics (wrapped by `indoornav.attitude`). The replay releases the GIL.

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::rows_to_array;
use crate::config::PyConfig;
use crate::errors::{core_err, IndoornavError};
use crate::recording::PyRecording;
use indoornav_core::attitude::{self, AttitudeDiagnostics, GyroBiasPrior, GyroSource, StreamStats, UpdateCounts};

fn stream_dict<'py>(py: Python<'py>, s: &StreamStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("samples", s.samples)?;
    d.set_item("used", s.used)?;
    d.set_item("gaps", s.gaps)?;
    d.set_item("gap_s", s.gap_s)?;
    d.set_item("repeated", s.repeated)?;
    d.set_item("backwards", s.backwards)?;
    d.set_item("saturated", s.saturated)?;
    d.set_item("non_finite", s.non_finite)?;
    Ok(d)
}

fn counts_dict<'py>(py: Python<'py>, c: &UpdateCounts) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("pseudo_position", c.pseudo_position)?;
    d.set_item("pseudo_velocity", c.pseudo_velocity)?;
    d.set_item("accel", c.accel)?;
    d.set_item("mag", c.mag)?;
    d.set_item("normal_vector", c.normal_vector)?;
    d.set_item("quasi_static", c.quasi_static)?;
    Ok(d)
}

fn diagnostics_dict<'py>(py: Python<'py>, g: &AttitudeDiagnostics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("gyro", stream_dict(py, &g.gyro)?)?;
    d.set_item("accel", stream_dict(py, &g.accel)?)?;
    d.set_item("mag", stream_dict(py, &g.mag)?)?;
    d.set_item("aligned_at_s", g.aligned_at_s)?;
    d.set_item("alignment_used_mag", g.alignment_used_mag)?;
    d.set_item("gyro_bias_prior", g.gyro_bias_prior.name())?;
    d.set_item("magnetometer_present", g.magnetometer_present())?;
    d.set_item("magnetometer_used", g.magnetometer_used())?;
    d.set_item("epochs", g.epochs)?;
    d.set_item("applied", counts_dict(py, &g.applied)?)?;
    d.set_item("gated", counts_dict(py, &g.gated)?)?;
    d.set_item("accel_high_epochs", g.accel_high_epochs)?;
    d.set_item("qsmf_periods", g.qsmf_periods)?;
    d.set_item("qsmf_s", g.qsmf_s)?;
    d.set_item("qsmf_still_s", g.qsmf_still_s)?;
    let ends = PyDict::new(py);
    ends.set_item("drift", g.qsmf_ends.drift)?;
    ends.set_item("direction", g.qsmf_ends.direction)?;
    ends.set_item("persistent", g.qsmf_ends.persistent)?;
    ends.set_item("gated", g.qsmf_ends.gated)?;
    d.set_item("qsmf_ends", ends)?;
    d.set_item("quasi_static_s", g.quasi_static_s)?;
    d.set_item("velocity_resets", g.velocity_resets)?;
    d.set_item("anchor_moves", g.anchor_moves)?;
    d.set_item("singular_updates", g.singular_updates)?;
    Ok(d)
}

/// Runs the attitude filter over a recording. Returns `t_s`, `q_nav_device` (n, 4), `heading_rad`,
/// `gyro_heading_rad`, `gyro_bias_rps` (n, 3), `gyro_bias_std_rps` (n, 3), `flags` (uint32), plus
/// `diagnostics` (dict), `notes` (list of str), `gyro_source` and `gyro_bias_prior`. `bias_prior` (`raw` or
/// `os_calibrated`) overrides `attitude.gyro_bias_prior_mode`.
#[pyfunction]
#[pyo3(signature = (recording, config = None, gyro = "calibrated", bias_prior = None))]
fn run_attitude<'py>(
    py: Python<'py>,
    recording: &Bound<'py, PyRecording>,
    config: Option<&Bound<'py, PyConfig>>,
    gyro: &str,
    bias_prior: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = GyroSource::from_name(gyro).ok_or_else(|| {
        PyValueError::new_err(format!("unknown gyro source {gyro:?}; known: calibrated, uncalibrated"))
    })?;
    let prior = match bias_prior {
        None => None,
        Some(name) => Some(GyroBiasPrior::from_name(name).ok_or_else(|| {
            PyValueError::new_err(format!("unknown gyro bias prior {name:?}; known: raw, os_calibrated"))
        })?),
    };
    let cfg = match config {
        Some(c) => c.get().inner.attitude.clone(),
        None => indoornav_core::Config::default().attitude,
    };
    let rec = recording.get().inner.clone();
    // The engine does not panic on data; should it ever, the panic becomes an exception here instead of
    // unwinding through Python.
    let result = py.detach(move || {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let prior = prior.unwrap_or_else(|| attitude::gyro_bias_prior_for(&rec, &cfg, source));
            attitude::run_attitude_with_prior(&rec, &cfg, source, prior)
        }))
    });
    let track = match result {
        Ok(r) => r.map_err(core_err)?,
        Err(_) => return Err(IndoornavError::new_err("internal error in the attitude filter (please report it)")),
    };
    let e = &track.epochs;
    let d = PyDict::new(py);
    d.set_item("t_s", PyArray1::from_iter(py, e.iter().map(|x| x.t_s)))?;
    let q: Vec<[f64; 4]> = e.iter().map(|x| x.q_nav_device).collect();
    d.set_item("q_nav_device", rows_to_array(py, &q)?)?;
    d.set_item("heading_rad", PyArray1::from_iter(py, e.iter().map(|x| x.heading_rad)))?;
    let b: Vec<[f64; 3]> = e.iter().map(|x| x.gyro_bias_rps).collect();
    d.set_item("gyro_bias_rps", rows_to_array(py, &b)?)?;
    let s: Vec<[f64; 3]> = e.iter().map(|x| x.gyro_bias_std_rps).collect();
    d.set_item("gyro_bias_std_rps", rows_to_array(py, &s)?)?;
    d.set_item("flags", PyArray1::from_iter(py, e.iter().map(|x| x.flags)))?;
    d.set_item("gyro_heading_rad", PyArray1::from_iter(py, e.iter().map(|x| x.gyro_heading_rad)))?;
    d.set_item("diagnostics", diagnostics_dict(py, &track.diagnostics)?)?;
    d.set_item("notes", track.notes.clone())?;
    d.set_item("gyro_source", track.gyro_source.name())?;
    d.set_item("gyro_bias_prior", track.diagnostics.gyro_bias_prior.name())?;
    Ok(d)
}

/// The bit of every attitude flag by its stable name.
#[pyfunction]
fn attitude_flag_bits(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (bit, name) in attitude::flags::NAMES {
        d.set_item(name, bit)?;
    }
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_attitude, m)?)?;
    m.add_function(wrap_pyfunction!(attitude_flag_bits, m)?)?;
    Ok(())
}
