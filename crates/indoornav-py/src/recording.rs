//! `Recording`: a phone log in the common model, with its streams as numpy arrays.

use std::sync::Arc;

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{rows_to_array, vec_to_array};
use crate::errors::core_err;
use indoornav_core::recording::Recording;

/// A recording (read from a log or built in memory). Streams come out as numpy arrays (copies); times are
/// seconds from the recording start.
#[pyclass(name = "Recording", module = "indoornav._core", frozen)]
#[derive(Clone)]
pub struct PyRecording {
    pub inner: Arc<Recording>,
}

impl PyRecording {
    pub fn new(rec: Recording) -> Self {
        PyRecording { inner: Arc::new(rec) }
    }
}

#[pymethods]
impl PyRecording {
    /// Source format name (`ilc2020`, `ipin`, `canonical`, `memory`).
    #[getter]
    fn format(&self) -> &'static str {
        self.inner.meta.source_format.name()
    }
    #[getter]
    fn path(&self) -> String {
        self.inner.meta.path.clone()
    }
    #[getter]
    fn device(&self) -> String {
        self.inner.meta.device.clone()
    }
    #[getter]
    fn site(&self) -> String {
        self.inner.meta.site.clone()
    }
    #[getter]
    fn floor(&self) -> String {
        self.inner.meta.floor.clone()
    }
    /// Absolute start as Unix nanoseconds (0 when unknown).
    #[getter]
    fn start_unix_ns(&self) -> i64 {
        self.inner.meta.start_unix_ns
    }
    /// Seconds covered by any stream.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s()
    }

    #[getter]
    fn accel_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.accel_mps2.t_s)
    }
    /// Accelerometer, (n, 3), m/s^2, device frame.
    #[getter]
    fn accel_mps2<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.accel_mps2.xyz)
    }
    #[getter]
    fn gyro_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.gyro_rps.t_s)
    }
    /// Gyroscope, (n, 3), rad/s, device frame.
    #[getter]
    fn gyro_rps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.gyro_rps.xyz)
    }
    #[getter]
    fn mag_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.mag_ut.t_s)
    }
    /// Magnetometer, (n, 3), microtesla, device frame.
    #[getter]
    fn mag_ut<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.mag_ut.xyz)
    }
    #[getter]
    fn pressure_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.pressure_hpa.t_s)
    }
    /// Barometric pressure, hPa.
    #[getter]
    fn pressure_hpa<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.pressure_hpa.value)
    }
    #[getter]
    fn orientation_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.orientation_ref.t_s)
    }
    /// The phone's own orientation estimate, (n, 4) quaternions w first (reference only).
    #[getter]
    fn orientation_q_nav_device<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.orientation_ref.q_nav_device)
    }
    #[getter]
    fn gyro_uncal_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.gyro_uncal_rps.t_s)
    }
    /// Uncalibrated gyroscope, (n, 3), rad/s.
    #[getter]
    fn gyro_uncal_rps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.gyro_uncal_rps.raw)
    }
    /// The OS gyro bias estimate per uncalibrated sample, (n, 3), rad/s.
    #[getter]
    fn gyro_uncal_bias_rps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.gyro_uncal_rps.bias)
    }
    #[getter]
    fn mag_uncal_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, &self.inner.mag_uncal_ut.t_s)
    }
    /// Uncalibrated magnetometer, (n, 3), microtesla.
    #[getter]
    fn mag_uncal_ut<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.mag_uncal_ut.raw)
    }
    /// The OS hard-iron estimate per uncalibrated magnetometer sample, (n, 3), microtesla.
    #[getter]
    fn mag_uncal_bias_ut<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, &self.inner.mag_uncal_ut.bias)
    }

    #[getter]
    fn truth_t_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let t: Vec<f64> = self.inner.truth.iter().map(|p| p.t_s).collect();
        PyArray1::from_vec(py, t)
    }
    /// Truth positions, (n, 2), metres in the site frame (east, north).
    #[getter]
    fn truth_xy_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let xy: Vec<[f64; 2]> = self.inner.truth.iter().map(|p| [p.x_m, p.y_m]).collect();
        rows_to_array(py, &xy)
    }
    #[getter]
    fn truth_floor<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        let f: Vec<i32> = self.inner.truth.iter().map(|p| p.floor).collect();
        PyArray1::from_vec(py, f)
    }

    /// BSSIDs by AP index.
    #[getter]
    fn bssids(&self) -> Vec<String> {
        self.inner.bssids.clone()
    }
    /// SSIDs by AP index (empty when hidden or unknown).
    #[getter]
    fn ssids(&self) -> Vec<String> {
        self.inner.ssids.clone()
    }
    /// Beacon identifiers by beacon index.
    #[getter]
    fn ble_ids(&self) -> Vec<String> {
        self.inner.ble_ids.clone()
    }
    /// BLE advertisements as flat arrays: `t_s`, `beacon` (index into `ble_ids`), `rss_dbm`.
    #[getter]
    fn ble<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = &self.inner.ble;
        let d = PyDict::new(py);
        d.set_item("t_s", PyArray1::from_iter(py, b.iter().map(|x| x.t_s)))?;
        d.set_item("beacon", PyArray1::from_iter(py, b.iter().map(|x| x.beacon)))?;
        d.set_item("rss_dbm", PyArray1::from_iter(py, b.iter().map(|x| x.rss_dbm)))?;
        Ok(d)
    }
    /// The site frame of the truth points: `description`, `origin_lat_deg`, `origin_lon_deg` (None when the
    /// frame is not tied to the globe).
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.inner.meta.frame;
        let d = PyDict::new(py);
        d.set_item("description", f.description.clone())?;
        d.set_item("origin_lat_deg", f.origin_lat_deg)?;
        d.set_item("origin_lon_deg", f.origin_lon_deg)?;
        Ok(d)
    }
    /// The floor plan (`image_path`, `x_min_m`, `y_min_m`, `width_m`, `height_m`), or None.
    #[getter]
    fn floor_plan<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(p) = &self.inner.meta.floor_plan else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("image_path", p.image_path.clone())?;
        d.set_item("x_min_m", p.x_min_m)?;
        d.set_item("y_min_m", p.y_min_m)?;
        d.set_item("width_m", p.width_m)?;
        d.set_item("height_m", p.height_m)?;
        Ok(Some(d))
    }
    /// WiFi as flat arrays: `scan_t_s` (per scan), and per row `row_scan` (scan index), `row_ap` (AP index into
    /// `bssids`), `row_rss_dbm`, `row_freq_mhz`, `row_last_seen_s` (NaN where the log has no last-seen time).
    #[getter]
    fn wifi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rec = &self.inner;
        let scan_t: Vec<f64> = rec.wifi.iter().map(|s| s.t_s).collect();
        let mut row_scan = Vec::new();
        let mut row_ap = Vec::new();
        let mut row_rss = Vec::new();
        let mut row_freq = Vec::new();
        let mut row_seen = Vec::new();
        for (k, scan) in rec.wifi.iter().enumerate() {
            for o in &scan.obs {
                row_scan.push(k as u32);
                row_ap.push(o.ap);
                row_rss.push(o.rss_dbm);
                row_freq.push(o.freq_mhz);
                row_seen.push(o.last_seen_s.unwrap_or(f64::NAN));
            }
        }
        let d = PyDict::new(py);
        d.set_item("scan_t_s", PyArray1::from_vec(py, scan_t))?;
        d.set_item("row_scan", PyArray1::from_vec(py, row_scan))?;
        d.set_item("row_ap", PyArray1::from_vec(py, row_ap))?;
        d.set_item("row_rss_dbm", PyArray1::from_vec(py, row_rss))?;
        d.set_item("row_freq_mhz", PyArray1::from_vec(py, row_freq))?;
        d.set_item("row_last_seen_s", PyArray1::from_vec(py, row_seen))?;
        Ok(d)
    }

    /// What the reader saw: `lines`, `out_of_order`, `stale_wifi`, `duplicate_wifi`, and by name `skipped`
    /// (reason), `unknown_types`, `ignored_types` and `records` (every record type in the source), and
    /// `plausibility`: {stream: {reason code: count}} of the plausibility checks (`saturated` and `gap` kept,
    /// every other reason dropped).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.inner.stats;
        let d = PyDict::new(py);
        d.set_item("lines", s.lines)?;
        d.set_item("out_of_order", s.out_of_order)?;
        d.set_item("stale_wifi", s.stale_wifi)?;
        d.set_item("duplicate_wifi", s.duplicate_wifi)?;
        d.set_item("records", s.records.clone())?;
        d.set_item("skipped", s.skipped.clone())?;
        d.set_item("unknown_types", s.unknown_types.clone())?;
        d.set_item("ignored_types", s.ignored_types.clone())?;
        d.set_item("plausibility", s.plausibility.clone())?;
        Ok(d)
    }

    /// A copy with a constant gyro bias (rad/s) added to every gyro sample.
    fn with_gyro_bias(&self, bias_rps: [f64; 3]) -> Self {
        PyRecording::new(self.inner.with_gyro_bias(bias_rps))
    }

    /// Checks the recording's invariants; raises `InputError` on the first violation.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(core_err)
    }

    fn __repr__(&self) -> String {
        let m = &self.inner.meta;
        format!(
            "<Recording {} {} device={:?} {:.1} s, {} wifi scans, {} truth points>",
            m.source_format.name(),
            m.path,
            m.device,
            self.inner.duration_s(),
            self.inner.wifi.len(),
            self.inner.truth.len()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRecording>()?;
    Ok(())
}
