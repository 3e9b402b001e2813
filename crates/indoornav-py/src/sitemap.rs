//! `SiteMap`: a site map in memory, its arrays for numpy, and the SQLite site-map file.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::rows_to_array;
use crate::errors::{InputError, ReadError};
use indoornav_core::sitemap::SiteMap;
use indoornav_io::sitemap_file::{self, SiteMapError};

/// Maps a site-map file error: a map that cannot be written as it is becomes `InputError`; everything
/// about the file itself becomes `ReadError` with `path` set (`line` and `field` are `None`).
pub fn sitemap_err(e: SiteMapError) -> PyErr {
    if let SiteMapError::InvalidMap { .. } = e {
        return InputError::new_err(e.to_string());
    }
    Python::attach(|py| {
        let err = ReadError::new_err(e.to_string());
        let value = err.value(py);
        let _ = value.setattr("path", e.path().display().to_string());
        let _ = value.setattr("line", None::<u64>);
        let _ = value.setattr("field", None::<String>);
        err
    })
}

/// A site map: survey walks, magnetic RPs along paths, WiFi RPs and APs. Arrays come out as numpy copies.
#[pyclass(name = "SiteMap", module = "indoornav._core", frozen)]
#[derive(Clone)]
pub struct PySiteMap {
    pub inner: Arc<SiteMap>,
}

impl PySiteMap {
    pub fn new(map: SiteMap) -> Self {
        PySiteMap { inner: Arc::new(map) }
    }
}

fn nan_if_none(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

#[pymethods]
impl PySiteMap {
    #[getter]
    fn site(&self) -> String {
        self.inner.site.clone()
    }
    /// The site frame: `description`, `origin_lat_deg`, `origin_lon_deg` (None when not tied to the globe).
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.inner.frame;
        let d = PyDict::new(py);
        d.set_item("description", f.description.clone())?;
        d.set_item("origin_lat_deg", f.origin_lat_deg)?;
        d.set_item("origin_lon_deg", f.origin_lon_deg)?;
        Ok(d)
    }
    #[getter]
    fn floors(&self) -> Vec<i32> {
        self.inner.floors.clone()
    }
    /// The floor plan (`image_path`, `x_min_m`, `y_min_m`, `width_m`, `height_m`) or None.
    #[getter]
    fn floor_plan<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(fp) = &self.inner.floor_plan else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("image_path", fp.image_path.clone())?;
        d.set_item("x_min_m", fp.x_min_m)?;
        d.set_item("y_min_m", fp.y_min_m)?;
        d.set_item("width_m", fp.width_m)?;
        d.set_item("height_m", fp.height_m)?;
        Ok(Some(d))
    }
    /// Survey walks: a list of dicts (`name`, `device`, `source_path`, `truth_points`,
    /// `labelling_residual_rms_m`).
    #[getter]
    fn walks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for w in &self.inner.walks {
            let d = PyDict::new(py);
            d.set_item("name", w.name.clone())?;
            d.set_item("device", w.device.clone())?;
            d.set_item("source_path", w.source_path.clone())?;
            d.set_item("truth_points", w.truth_points)?;
            d.set_item("labelling_residual_rms_m", w.labelling_residual_rms_m)?;
            out.append(d)?;
        }
        Ok(out)
    }
    /// Where survey walks changed floor: a list of dicts (`walk`, `floor_from`, `floor_to`, `t_from_s`,
    /// `t_to_s`, `from_xy_m`, `to_xy_m`, `altitude_change_m`).
    #[getter]
    fn floor_transitions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::marshal::to_py(py, &self.inner.floor_transitions)
    }

    /// The storey height the survey's barometers measured, metres (None: no survey walk with a barometer
    /// changed floor).
    #[getter]
    fn storey_height_m(&self) -> Option<f64> {
        self.inner.storey_height_m
    }

    /// Magnetic RPs of all paths, concatenated in path order: `path` (index), `x_m`, `y_m`, `s_m`, `b_ut`,
    /// `b_d_ut`, `b_h_ut`, `at_step`; and per path `path_walk`, `path_floor`, `path_start` (first row of
    /// the path; the path ends where the next starts).
    #[getter]
    fn mag<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner;
        let n = m.mag_rp_count();
        let mut path = Vec::with_capacity(n);
        let (mut x, mut y, mut s) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut b, mut bd, mut bh) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        let mut at_step = Vec::with_capacity(n);
        let mut start = Vec::with_capacity(m.mag_paths.len());
        for (p, mp) in m.mag_paths.iter().enumerate() {
            start.push(path.len() as u64);
            for r in &mp.rps {
                path.push(p as u32);
                x.push(r.x_m);
                y.push(r.y_m);
                s.push(r.s_m);
                b.push(r.b_ut);
                bd.push(r.b_d_ut);
                bh.push(r.b_h_ut);
                at_step.push(r.at_step);
            }
        }
        let d = PyDict::new(py);
        d.set_item("path", PyArray1::from_vec(py, path))?;
        d.set_item("x_m", PyArray1::from_vec(py, x))?;
        d.set_item("y_m", PyArray1::from_vec(py, y))?;
        d.set_item("s_m", PyArray1::from_vec(py, s))?;
        d.set_item("b_ut", PyArray1::from_vec(py, b))?;
        d.set_item("b_d_ut", PyArray1::from_vec(py, bd))?;
        d.set_item("b_h_ut", PyArray1::from_vec(py, bh))?;
        d.set_item("at_step", PyArray1::from_vec(py, at_step))?;
        d.set_item("path_walk", PyArray1::from_iter(py, m.mag_paths.iter().map(|p| p.walk)))?;
        d.set_item("path_floor", PyArray1::from_iter(py, m.mag_paths.iter().map(|p| p.floor)))?;
        d.set_item("path_start", PyArray1::from_vec(py, start))?;
        Ok(d)
    }
    /// WiFi RPs: per RP `walk`, `t_s`, `x_m`, `y_m`, `floor`; per RSS entry `row_rp`, `row_ap` (index into
    /// the APs) and `row_rss_dbm`.
    #[getter]
    fn wifi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rps = &self.inner.wifi_rps;
        let mut row_rp = Vec::new();
        let mut row_ap = Vec::new();
        let mut row_rss = Vec::new();
        for (i, r) in rps.iter().enumerate() {
            for (ap, rss) in &r.rss {
                row_rp.push(i as u32);
                row_ap.push(*ap);
                row_rss.push(*rss);
            }
        }
        let d = PyDict::new(py);
        d.set_item("walk", PyArray1::from_iter(py, rps.iter().map(|r| r.walk)))?;
        d.set_item("t_s", PyArray1::from_iter(py, rps.iter().map(|r| r.t_s)))?;
        d.set_item("x_m", PyArray1::from_iter(py, rps.iter().map(|r| r.x_m)))?;
        d.set_item("y_m", PyArray1::from_iter(py, rps.iter().map(|r| r.y_m)))?;
        d.set_item("floor", PyArray1::from_iter(py, rps.iter().map(|r| r.floor)))?;
        d.set_item("row_rp", PyArray1::from_vec(py, row_rp))?;
        d.set_item("row_ap", PyArray1::from_vec(py, row_ap))?;
        d.set_item("row_rss_dbm", PyArray1::from_vec(py, row_rss))?;
        Ok(d)
    }
    /// APs: `bssid`, `ssid`, `flag` (lists of str; flag `""` when unset); arrays `freq_mhz`,
    /// `observations`, `rss_mean_dbm`, `importance_db`, and the estimate `x_m`, `y_m`,
    /// `path_loss_exponent`, `a_db`, `hdop`, `rss_residual_std_db` (NaN without one) and `cov` (n, 4, 4)
    /// over (x, y, n, A).
    #[getter]
    fn aps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let aps = &self.inner.aps;
        let e = |f: fn(&indoornav_core::sitemap::ApEstimate) -> f64| -> Vec<f64> {
            aps.iter().map(|a| nan_if_none(a.estimate.as_ref().map(f))).collect()
        };
        let d = PyDict::new(py);
        d.set_item("bssid", aps.iter().map(|a| a.bssid.clone()).collect::<Vec<_>>())?;
        d.set_item("ssid", aps.iter().map(|a| a.ssid.clone()).collect::<Vec<_>>())?;
        d.set_item("flag", aps.iter().map(|a| a.flag.map_or("", |f| f.name())).collect::<Vec<_>>())?;
        d.set_item("freq_mhz", PyArray1::from_iter(py, aps.iter().map(|a| a.freq_mhz)))?;
        d.set_item("observations", PyArray1::from_iter(py, aps.iter().map(|a| a.observations as u64)))?;
        d.set_item("rss_mean_dbm", PyArray1::from_iter(py, aps.iter().map(|a| a.rss_mean_dbm)))?;
        d.set_item("importance_db", PyArray1::from_iter(py, aps.iter().map(|a| a.importance_db)))?;
        d.set_item("x_m", PyArray1::from_vec(py, e(|x| x.x_m)))?;
        d.set_item("y_m", PyArray1::from_vec(py, e(|x| x.y_m)))?;
        d.set_item("path_loss_exponent", PyArray1::from_vec(py, e(|x| x.path_loss_exponent)))?;
        d.set_item("a_db", PyArray1::from_vec(py, e(|x| x.a_db)))?;
        d.set_item("hdop", PyArray1::from_vec(py, e(|x| x.hdop)))?;
        d.set_item("rss_residual_std_db", PyArray1::from_vec(py, e(|x| x.rss_residual_std_db)))?;
        let cov: Vec<[f64; 16]> = aps
            .iter()
            .map(|a| match &a.estimate {
                Some(est) => {
                    let mut c = [0.0; 16];
                    for (k, v) in est.cov.iter().flatten().enumerate() {
                        c[k] = *v;
                    }
                    c
                }
                None => [f64::NAN; 16],
            })
            .collect();
        d.set_item("cov", rows_to_array(py, &cov)?.reshape([aps.len(), 4, 4])?)?;
        Ok(d)
    }
    /// The site's compass (the rotation between magnetic and site headings learned from the survey), a
    /// dict, or None when the survey could not learn one.
    #[getter]
    fn heading<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner.heading.as_ref().map(|h| crate::marshal::to_py(py, h)).transpose()
    }

    /// Floors with a walkable-space raster.
    #[getter]
    fn walkable_floors(&self) -> Vec<i32> {
        self.inner.walkable.floors.iter().map(|g| g.floor).collect()
    }

    /// The walkable space of `floor`: `x0_m`, `y0_m` (lower-left corner), `cell_m`, `has_plan`, and `cells`,
    /// a (rows, cols) uint8 array from the south-west corner (0 unknown, 1 free on the plan, 2 wall of the
    /// plan, 3 surveyed); None when the floor has none.
    fn walkable<'py>(&self, py: Python<'py>, floor: i32) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(g) = self.inner.walkable.grid(floor) else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("x0_m", g.x0_m)?;
        d.set_item("y0_m", g.y0_m)?;
        d.set_item("cell_m", g.cell_m)?;
        d.set_item("has_plan", g.has_plan)?;
        d.set_item("cells", PyArray1::from_slice(py, &g.cells).reshape([g.rows, g.cols])?)?;
        Ok(Some(d))
    }

    /// Plan polygons: a list of dicts `floor`, `kind` (`outline` or `obstacle`), `points_m` (n, 2).
    #[getter]
    fn plan_polygons<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyList>> {
        let out = pyo3::types::PyList::empty(py);
        for p in &self.inner.plan_polygons {
            let d = PyDict::new(py);
            d.set_item("floor", p.floor)?;
            d.set_item("kind", p.kind.name())?;
            d.set_item("points_m", rows_to_array(py, &p.points_m)?)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The configuration the map was built with (TOML).
    #[getter]
    fn config_toml(&self) -> String {
        self.inner.config_toml.clone()
    }
    /// Version of the software that built the map.
    #[getter]
    fn software_version(&self) -> String {
        self.inner.software_version.clone()
    }
    #[getter]
    fn mag_rp_count(&self) -> usize {
        self.inner.mag_rp_count()
    }
    #[getter]
    fn wifi_rp_count(&self) -> usize {
        self.inner.wifi_rps.len()
    }
    #[getter]
    fn ap_count(&self) -> usize {
        self.inner.aps.len()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "<SiteMap {:?}: {} walks, floors {:?}, {} magnetic RPs on {} paths, {} WiFi RPs, {} APs>",
            m.site,
            m.walks.len(),
            m.floors,
            m.mag_rp_count(),
            m.mag_paths.len(),
            m.wifi_rps.len(),
            m.aps.len()
        )
    }
}

/// Reads a site-map file; raises `ReadError` (with `path`) for a missing, foreign, corrupt or newer file.
#[pyfunction]
fn read_site_map(py: Python<'_>, path: PathBuf) -> PyResult<PySiteMap> {
    py.detach(|| sitemap_file::read_site_map(&path)).map(PySiteMap::new).map_err(sitemap_err)
}

/// Writes a site map atomically. `progress(fraction)` is called now and then; if it raises (for example
/// `KeyboardInterrupt`), the write stops, nothing is left at `path`, and the exception propagates.
#[pyfunction]
#[pyo3(signature = (path, map, progress = None))]
fn write_site_map(py: Python<'_>, path: PathBuf, map: &PySiteMap, progress: Option<Py<PyAny>>) -> PyResult<()> {
    let mut raised: Option<PyErr> = None;
    let result = {
        let mut cb = |f: f64| -> bool {
            // Signals (Ctrl-C) are checked here too, so an interrupt stops the write promptly.
            Python::attach(|py| {
                if let Err(e) = py.check_signals() {
                    raised = Some(e);
                    return false;
                }
                if let Some(p) = &progress {
                    if let Err(e) = p.call1(py, (f,)) {
                        raised = Some(e);
                        return false;
                    }
                }
                true
            })
        };
        let inner = map.inner.clone();
        py.detach(move || sitemap_file::write_site_map_with_progress(&path, &inner, &mut cb))
    };
    match result {
        Ok(()) => Ok(()),
        Err(SiteMapError::Cancelled { .. }) if raised.is_some() => Err(raised.take().expect("checked")),
        Err(e) => Err(sitemap_err(e)),
    }
}

/// The schema version this build writes (and the newest it reads).
#[pyfunction]
fn site_map_schema_version() -> i64 {
    sitemap_file::SCHEMA_VERSION
}

/// Whether `site_map` can be the map of `recording` (`indoornav_core::sitecheck`): a dict of what was found,
/// or `ForeignMapError` naming both sites.
#[pyfunction]
#[pyo3(signature = (site_map, recording, config = None))]
fn check_site_map<'py>(
    py: Python<'py>,
    site_map: &PySiteMap,
    recording: &crate::recording::PyRecording,
    config: Option<&crate::config::PyConfig>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let fit = indoornav_core::sitecheck::check_map_fits(
        &site_map.inner,
        &recording.inner,
        cfg.health.min_map_ap_overlap_ratio,
    )
    .map_err(crate::errors::core_err)?;
    crate::marshal::to_py(py, &fit)
}

/// `recording` with its truth points (and floor-plan bounds) in the site map's frame
/// (`indoornav_io::geo::express_in_frame`), and the shift of its origin in that frame (east, north metres),
/// `None` (and the recording itself) when both frames already agree or either is not tied to the globe.
#[pyfunction]
fn express_in_map_frame(
    site_map: &PySiteMap,
    recording: &crate::recording::PyRecording,
) -> (crate::recording::PyRecording, Option<(f64, f64)>) {
    let mut rec = (*recording.inner).clone();
    match indoornav_io::geo::express_in_frame(&mut rec, &site_map.inner.frame) {
        Some([e, n]) => (crate::recording::PyRecording::new(rec), Some((e, n))),
        None => (crate::recording::PyRecording { inner: recording.inner.clone() }, None),
    }
}

/// Leave-one-walk-out floor classification inside a site map's survey (`indoornav_core::floor::wifi`):
/// per survey walk, its floor, scans, single-scan and tracked hits and the walk's vote, as dicts.
#[pyfunction]
#[pyo3(signature = (site_map, config = None))]
fn survey_floor_check<'py>(
    py: Python<'py>,
    site_map: &PySiteMap,
    config: Option<&crate::config::PyConfig>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let map = &site_map.inner;
    let checks =
        py.detach(|| indoornav_core::floor::wifi::survey_floor_check(map, &cfg)).map_err(crate::errors::core_err)?;
    crate::marshal::to_py(py, &checks)
}

/// The site map's magnetic error model per floor (`indoornav_core::magnetic::errmodel`): each floor's survey
/// walks' profiles matched against the other walks' paths on it inside structure 2's search circle
/// (`magnetic.dr_search_radius_m`) around where they were; a list of dicts (`floor`, `sigma_m`,
/// `median_error_m`, `over_10m_ratio`, `matched`, `tried`, `walks`, `search_radius_m`,
/// `chance_median_error_m`, `beats_chance`), one per floor with at least two walks and enough matches.
#[pyfunction]
#[pyo3(signature = (site_map, config = None))]
fn survey_magnetic_check<'py>(
    py: Python<'py>,
    site_map: &PySiteMap,
    config: Option<&crate::config::PyConfig>,
) -> PyResult<Bound<'py, pyo3::types::PyList>> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let map = &site_map.inner;
    let models = py
        .detach(|| {
            indoornav_core::magnetic::errmodel::learn_mag_error_models(
                map,
                &cfg.magnetic,
                cfg.magnetic.dr_search_radius_m,
            )
        })
        .map_err(crate::errors::core_err)?;
    let out = pyo3::types::PyList::empty(py);
    for m in models {
        let d = crate::marshal::to_py(py, &m)?;
        d.set_item("chance_median_error_m", m.chance_median_error_m())?;
        d.set_item("beats_chance", m.beats_chance())?;
        out.append(d)?;
    }
    Ok(out)
}

/// The barometer of a recording through the floor-change detector (`indoornav_core::floor::baro`):
/// `{t_s, altitude_m, changes}`, each change a dict (start, end and confirmation times, altitude change,
/// floors at `floor.baro.storey_height_m`, kind, steps).
#[pyfunction]
#[pyo3(signature = (recording, config = None))]
fn baro_floor_changes<'py>(
    py: Python<'py>,
    recording: &crate::recording::PyRecording,
    config: Option<&crate::config::PyConfig>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let rec = &recording.inner;
    let track = py
        .detach(|| indoornav_core::floor::baro::recording_floor_changes(rec, &cfg))
        .map_err(crate::errors::core_err)?;
    crate::marshal::to_py(py, &track)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySiteMap>()?;
    m.add_function(wrap_pyfunction!(baro_floor_changes, m)?)?;
    m.add_function(wrap_pyfunction!(survey_floor_check, m)?)?;
    m.add_function(wrap_pyfunction!(survey_magnetic_check, m)?)?;
    m.add_function(wrap_pyfunction!(check_site_map, m)?)?;
    m.add_function(wrap_pyfunction!(express_in_map_frame, m)?)?;
    m.add_function(wrap_pyfunction!(read_site_map, m)?)?;
    m.add_function(wrap_pyfunction!(write_site_map, m)?)?;
    m.add_function(wrap_pyfunction!(site_map_schema_version, m)?)?;
    Ok(())
}
