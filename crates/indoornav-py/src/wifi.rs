//! WiFi positioning and AP localization for Python: `RadioMap`, the streaming `WifiLocator`, batch
//! location of dense scan matrices and of UJIIndoorLoc tables, single-AP localization, predicted RSS.
//! Wrapped by `indoornav.wifi`.

use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::PyConfig;
use crate::errors::{core_err, read_err, StrategyError};
use crate::sitemap::PySiteMap;
use indoornav_core::config::Config;
use indoornav_core::wifi::{
    self, localize_ap, localize_radio_map_aps, ApFit, ApObservation, ProfileLink, RadioMap, RadioPoint, WifiFix,
    WifiLocator, WifiMethod,
};

/// `locate_independent` over the scans, split across the machine's cores (each scan is located on its own,
/// so the result does not depend on the split).
fn locate_independent_parallel(
    map: &RadioMap,
    cfg: &indoornav_core::wifi::WifiConfig,
    method: WifiMethod,
    scans: &[Vec<(u32, f64)>],
) -> indoornav_core::Result<Vec<WifiFix>> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    if threads < 2 || scans.len() < 64 {
        return wifi::locate_independent(map, cfg, method, scans);
    }
    let chunk = scans.len().div_ceil(threads);
    let parts: Vec<indoornav_core::Result<Vec<WifiFix>>> = std::thread::scope(|sc| {
        let handles: Vec<_> = scans
            .chunks(chunk)
            .map(|part| sc.spawn(move || wifi::locate_independent(map, cfg, method, part)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| Err(indoornav_core::Error::invalid("WiFi batch", "a worker thread failed")))
            })
            .collect()
    });
    let mut out = Vec::with_capacity(scans.len());
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}

fn config_of(config: Option<&PyConfig>) -> Config {
    config.map_or_else(Config::default, |c| c.inner.clone())
}

fn method_of(name: &str) -> PyResult<WifiMethod> {
    WifiMethod::from_name(name).ok_or_else(|| {
        let known: Vec<&str> = WifiMethod::ALL.iter().map(|m| m.name()).collect();
        StrategyError::new_err(format!("unknown WiFi method `{name}`; known: {}", known.join(", ")))
    })
}

/// The WiFi RPs of a site indexed for matching, with AP models once localised.
#[pyclass(name = "RadioMap", module = "indoornav._core")]
#[derive(Clone)]
pub struct PyRadioMap {
    pub inner: Arc<RadioMap>,
}

/// Dense (n, a) RSS with NaN for "not heard" to sparse rows; errors name the row.
fn dense_rows(rss: &PyReadonlyArray2<'_, f64>) -> Vec<Vec<(u32, f64)>> {
    let a = rss.as_array();
    a.rows()
        .into_iter()
        .map(|row| row.iter().enumerate().filter(|(_, v)| !v.is_nan()).map(|(j, v)| (j as u32, *v)).collect())
        .collect()
}

#[pymethods]
impl PyRadioMap {
    /// A radio map from dense arrays: `xy_m` (n, 2), `rss_dbm` (n, a) with NaN where an AP was not heard,
    /// optional `floor`/`building` (n,) and AP names (default `ap0`, `ap1`, ...).
    #[staticmethod]
    #[pyo3(signature = (xy_m, rss_dbm, ap_names = None, floor = None, building = None, config = None))]
    fn from_dense(
        xy_m: PyReadonlyArray2<'_, f64>,
        rss_dbm: PyReadonlyArray2<'_, f64>,
        ap_names: Option<Vec<String>>,
        floor: Option<PyReadonlyArray1<'_, i32>>,
        building: Option<PyReadonlyArray1<'_, i32>>,
        config: Option<&PyConfig>,
    ) -> PyResult<Self> {
        let xy = xy_m.as_array();
        let (n, a) = (rss_dbm.as_array().nrows(), rss_dbm.as_array().ncols());
        if xy.nrows() != n || xy.ncols() != 2 {
            return Err(PyValueError::new_err(format!("xy_m must be ({n}, 2), got {:?}", xy.shape())));
        }
        let names = ap_names.unwrap_or_else(|| (0..a).map(|i| format!("ap{i}")).collect());
        if names.len() != a {
            return Err(PyValueError::new_err(format!("{} AP names for {a} columns", names.len())));
        }
        let labels = |v: &Option<PyReadonlyArray1<'_, i32>>, what: &str| -> PyResult<Vec<i32>> {
            match v {
                None => Ok(vec![0; n]),
                Some(v) => {
                    let v = v.as_array();
                    if v.len() != n {
                        return Err(PyValueError::new_err(format!("{what} has {} entries for {n} RPs", v.len())));
                    }
                    Ok(v.to_vec())
                }
            }
        };
        let floors = labels(&floor, "floor")?;
        let buildings = labels(&building, "building")?;
        let rows = dense_rows(&rss_dbm);
        let points: Vec<RadioPoint> = rows
            .into_iter()
            .enumerate()
            .map(|(i, rss)| RadioPoint {
                x_m: xy[[i, 0]],
                y_m: xy[[i, 1]],
                floor: floors[i],
                building: buildings[i],
                rss,
            })
            .collect();
        let cfg = config_of(config);
        let map = RadioMap::new(names, &points, &cfg.wifi).map_err(core_err)?;
        Ok(PyRadioMap { inner: Arc::new(map) })
    }

    /// The radio map of a UJIIndoorLoc-layout table (WAP columns as APs, LONGITUDE/LATITUDE as metres).
    #[staticmethod]
    #[pyo3(signature = (path, config = None))]
    fn from_uji(py: Python<'_>, path: std::path::PathBuf, config: Option<&PyConfig>) -> PyResult<Self> {
        let cfg = config_of(config);
        let built = py.detach(move || {
            let table = indoornav_io::uji::read_uji(&path).map_err(Err)?;
            RadioMap::new(table.wap_names.clone(), &table.radio_points(), &cfg.wifi).map_err(Ok)
        });
        match built {
            Ok(map) => Ok(PyRadioMap { inner: Arc::new(map) }),
            Err(Err(e)) => Err(read_err(e)),
            Err(Ok(e)) => Err(core_err(e)),
        }
    }

    /// The radio map of a site map (as the engine's strategies take it): its WiFi RPs, its APs by BSSID and
    /// the AP models of the APs the survey localised (flag `ok`).
    #[staticmethod]
    #[pyo3(signature = (site_map, config = None))]
    fn from_site_map(py: Python<'_>, site_map: &PySiteMap, config: Option<&PyConfig>) -> PyResult<Self> {
        let cfg = config_of(config);
        let site = site_map.inner.clone();
        let map = py.detach(move || RadioMap::from_site_map(&site, &cfg.wifi)).map_err(core_err)?;
        Ok(PyRadioMap { inner: Arc::new(map) })
    }

    #[getter]
    fn rp_count(&self) -> usize {
        self.inner.rp_count()
    }
    #[getter]
    fn ap_count(&self) -> usize {
        self.inner.ap_count()
    }
    #[getter]
    fn ap_names(&self) -> Vec<String> {
        self.inner.ap_names().to_vec()
    }
    /// Number of APs with a path-loss model (after `localize_aps`).
    #[getter]
    fn model_count(&self) -> usize {
        self.inner.model_count()
    }
    /// RP positions, (n, 2), metres.
    #[getter]
    fn rp_xy_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<[f64; 2]> = (0..self.inner.rp_count()).map(|i| self.inner.rp_xy(i)).collect();
        crate::arrays::rows_to_array(py, &rows)
    }
    #[getter]
    fn rp_floor<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        PyArray1::from_iter(py, (0..self.inner.rp_count()).map(|i| self.inner.rp_floor(i)))
    }
    #[getter]
    fn rp_building<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        PyArray1::from_iter(py, (0..self.inner.rp_count()).map(|i| self.inner.rp_building(i)))
    }

    /// Localises every AP from the map's RPs (5.2.1) and attaches the usable models (for trilateration and
    /// predicted fingerprints). Returns a dict of per-AP arrays (see `indoornav.wifi.ApTable`).
    #[pyo3(signature = (config = None))]
    fn localize_aps<'py>(&mut self, py: Python<'py>, config: Option<&PyConfig>) -> PyResult<Bound<'py, PyDict>> {
        let cfg = config_of(config);
        cfg.aps.validate().map_err(core_err)?;
        let mut map = (*self.inner).clone();
        let fits = py.detach(|| localize_radio_map_aps(&mut map, &cfg.aps));
        self.inner = Arc::new(map);
        fits_to_dict(py, &fits, self.inner.ap_names())
    }

    fn __repr__(&self) -> String {
        format!(
            "<indoornav RadioMap: {} RPs, {} APs, {} AP models>",
            self.inner.rp_count(),
            self.inner.ap_count(),
            self.inner.model_count()
        )
    }
}

fn fits_to_dict<'py>(py: Python<'py>, fits: &[ApFit], names: &[String]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let est =
        |f: &ApFit, g: &dyn Fn(&indoornav_core::sitemap::ApEstimate) -> f64| f.estimate.as_ref().map_or(f64::NAN, g);
    d.set_item("name", names.to_vec())?;
    d.set_item("flag", fits.iter().map(|f| f.flag.name()).collect::<Vec<_>>())?;
    d.set_item("observations", PyArray1::from_iter(py, fits.iter().map(|f| f.observations as i64)))?;
    d.set_item("readings", PyArray1::from_iter(py, fits.iter().map(|f| f.readings as i64)))?;
    d.set_item("iterations", PyArray1::from_iter(py, fits.iter().map(|f| f.iterations as i64)))?;
    d.set_item("bounded", PyArray1::from_iter(py, fits.iter().map(|f| f.bounded)))?;
    d.set_item("explained_ratio", PyArray1::from_iter(py, fits.iter().map(|f| f.explained_ratio)))?;
    d.set_item("x_m", PyArray1::from_iter(py, fits.iter().map(|f| est(f, &|e| e.x_m))))?;
    d.set_item("y_m", PyArray1::from_iter(py, fits.iter().map(|f| est(f, &|e| e.y_m))))?;
    d.set_item("n", PyArray1::from_iter(py, fits.iter().map(|f| est(f, &|e| e.path_loss_exponent))))?;
    d.set_item("a_db", PyArray1::from_iter(py, fits.iter().map(|f| est(f, &|e| e.a_db))))?;
    d.set_item("hdop", PyArray1::from_iter(py, fits.iter().map(|f| est(f, &|e| e.hdop))))?;
    d.set_item(
        "rss_residual_std_db",
        PyArray1::from_iter(py, fits.iter().map(|f| est(f, &|e| e.rss_residual_std_db))),
    )?;
    let ell = |f: &ApFit, g: &dyn Fn(&wifi::ErrorEllipse) -> f64| f.ellipse.as_ref().map_or(f64::NAN, g);
    d.set_item("semi_major_m", PyArray1::from_iter(py, fits.iter().map(|f| ell(f, &|e| e.semi_major_m))))?;
    d.set_item("semi_minor_m", PyArray1::from_iter(py, fits.iter().map(|f| ell(f, &|e| e.semi_minor_m))))?;
    d.set_item("orientation_rad", PyArray1::from_iter(py, fits.iter().map(|f| ell(f, &|e| e.orientation_rad))))?;
    let cov: Vec<f64> = fits
        .iter()
        .flat_map(|f| match &f.estimate {
            Some(e) => e.cov.iter().flatten().copied().collect::<Vec<_>>(),
            None => vec![f64::NAN; 16],
        })
        .collect();
    d.set_item("cov", PyArray1::from_vec(py, cov).reshape([fits.len(), 4, 4])?)?;
    Ok(d)
}

/// Localises one AP from observations (x_m, y_m, rss_dbm arrays of equal length). Returns the same keys
/// as `RadioMap.localize_aps` with scalar values (NaN where the AP could not be localised; `flag` says
/// why).
#[pyfunction]
#[pyo3(signature = (x_m, y_m, rss_dbm, config = None))]
fn localize_ap_py<'py>(
    py: Python<'py>,
    x_m: PyReadonlyArray1<'_, f64>,
    y_m: PyReadonlyArray1<'_, f64>,
    rss_dbm: PyReadonlyArray1<'_, f64>,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let (x, y, r) = (x_m.as_array(), y_m.as_array(), rss_dbm.as_array());
    if x.len() != y.len() || x.len() != r.len() {
        return Err(PyValueError::new_err(format!(
            "x_m, y_m, rss_dbm must have equal lengths, got {}, {}, {}",
            x.len(),
            y.len(),
            r.len()
        )));
    }
    let obs: Vec<ApObservation> = (0..x.len()).map(|i| ApObservation { x_m: x[i], y_m: y[i], rss_dbm: r[i] }).collect();
    let cfg = config_of(config);
    cfg.aps.validate().map_err(core_err)?;
    let fit = py.detach(|| localize_ap(&obs, &cfg.aps));
    let all = fits_to_dict(py, std::slice::from_ref(&fit), &["ap".to_string()])?;
    // Unwrap the length-1 arrays into scalars.
    let d = PyDict::new(py);
    for (k, v) in all.iter() {
        let key: String = k.extract()?;
        d.set_item(key, v.get_item(0)?)?;
    }
    Ok(d)
}

/// Predicted RSS (5-1) of an AP model `ap = (x_m, y_m, n, a_db)` at points, dBm.
#[pyfunction]
#[pyo3(signature = (ap, x_m, y_m, min_range_m = 1.0))]
fn predict_rss_dbm<'py>(
    py: Python<'py>,
    ap: (f64, f64, f64, f64),
    x_m: PyReadonlyArray1<'_, f64>,
    y_m: PyReadonlyArray1<'_, f64>,
    min_range_m: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (x, y) = (x_m.as_array(), y_m.as_array());
    if x.len() != y.len() {
        return Err(PyValueError::new_err("x_m and y_m must have equal lengths"));
    }
    let (ax, ay, n, a_db) = ap;
    if min_range_m.is_nan() || min_range_m <= 0.0 || ![ax, ay, n, a_db].iter().all(|v| v.is_finite()) {
        return Err(PyValueError::new_err("the model must be finite and min_range_m positive"));
    }
    let m = wifi::ApModel { x_m: ax, y_m: ay, n, a_db, sigma_db: 0.0, floor: None };
    Ok(PyArray1::from_iter(py, (0..x.len()).map(|i| m.predict_rss_dbm(x[i], y[i], min_range_m))))
}

/// AP importance (5-7 as a spread), dB: std of the RSS over `rp_count` RPs, unheard ones at the floor.
#[pyfunction]
#[pyo3(signature = (heard_rss_dbm, rp_count, missing_rss_dbm = -100.0))]
fn ap_importance_db(heard_rss_dbm: Vec<f64>, rp_count: usize, missing_rss_dbm: f64) -> f64 {
    wifi::aploc::ap_importance_db(&heard_rss_dbm, rp_count, missing_rss_dbm)
}

/// Fixes as a dict of arrays. `x_m`/`y_m`/`sigma_m` are NaN exactly where `has_position` is False.
fn fixes_to_dict<'py>(py: Python<'py>, fixes: &[WifiFix]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let pos = |f: &WifiFix, g: &dyn Fn(&wifi::FixPosition) -> f64| f.position.as_ref().map_or(f64::NAN, g);
    d.set_item("t_s", PyArray1::from_iter(py, fixes.iter().map(|f| f.t_s)))?;
    d.set_item("has_position", PyArray1::from_iter(py, fixes.iter().map(|f| f.position.is_some())))?;
    d.set_item("accepted", PyArray1::from_iter(py, fixes.iter().map(|f| f.accepted)))?;
    d.set_item("reason", fixes.iter().map(|f| f.reason.name()).collect::<Vec<_>>())?;
    d.set_item("x_m", PyArray1::from_iter(py, fixes.iter().map(|f| pos(f, &|p| p.x_m))))?;
    d.set_item("y_m", PyArray1::from_iter(py, fixes.iter().map(|f| pos(f, &|p| p.y_m))))?;
    d.set_item("sigma_m", PyArray1::from_iter(py, fixes.iter().map(|f| pos(f, &|p| p.sigma_m))))?;
    d.set_item("floor", PyArray1::from_iter(py, fixes.iter().map(|f| f.position.map_or(0, |p| p.floor))))?;
    d.set_item("building", PyArray1::from_iter(py, fixes.iter().map(|f| f.position.map_or(0, |p| p.building))))?;
    d.set_item("known_ap_count", PyArray1::from_iter(py, fixes.iter().map(|f| f.known_ap_count as i64)))?;
    d.set_item("ap_count", PyArray1::from_iter(py, fixes.iter().map(|f| f.ap_count as i64)))?;
    d.set_item("cost", PyArray1::from_iter(py, fixes.iter().map(|f| f.cost)))?;
    d.set_item("hdop", PyArray1::from_iter(py, fixes.iter().map(|f| f.hdop)))?;
    d.set_item("history_distance_m", PyArray1::from_iter(py, fixes.iter().map(|f| f.history_distance_m)))?;
    d.set_item("dropped_rps", PyArray1::from_iter(py, fixes.iter().map(|f| f.dropped_rps as i64)))?;
    d.set_item("profile_scans", PyArray1::from_iter(py, fixes.iter().map(|f| f.profile_scans as i64)))?;
    d.set_item("device_offset_db", PyArray1::from_iter(py, fixes.iter().map(|f| f.device_offset_db)))?;
    d.set_item("averaged_scans", PyArray1::from_iter(py, fixes.iter().map(|f| f.averaged_scans as i64)))?;
    d.set_item("dr_aligned", PyArray1::from_iter(py, fixes.iter().map(|f| f.dr_aligned)))?;
    Ok(d)
}

fn fix_to_dict<'py>(py: Python<'py>, f: &WifiFix) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", f.t_s)?;
    d.set_item("method", f.method.name())?;
    d.set_item("accepted", f.accepted)?;
    d.set_item("reason", f.reason.name())?;
    match f.position {
        Some(p) => {
            d.set_item("x_m", p.x_m)?;
            d.set_item("y_m", p.y_m)?;
            d.set_item("floor", p.floor)?;
            d.set_item("building", p.building)?;
            d.set_item("sigma_m", p.sigma_m)?;
            d.set_item("cov_xy_m2", p.cov_xy_m2.to_vec())?;
        }
        None => {
            for k in ["x_m", "y_m", "floor", "building", "sigma_m", "cov_xy_m2"] {
                d.set_item(k, py.None())?;
            }
        }
    }
    d.set_item("known_ap_count", f.known_ap_count)?;
    d.set_item("ap_count", f.ap_count)?;
    d.set_item("cost", f.cost)?;
    d.set_item("hdop", f.hdop)?;
    d.set_item("history_distance_m", f.history_distance_m)?;
    d.set_item("neighbours", f.neighbours.iter().map(|n| (n.rp, n.distance)).collect::<Vec<_>>())?;
    d.set_item("dropped_rps", f.dropped_rps)?;
    d.set_item("profile_scans", f.profile_scans)?;
    d.set_item("device_offset_db", f.device_offset_db)?;
    d.set_item("averaged_scans", f.averaged_scans)?;
    d.set_item("dr_aligned", f.dr_aligned)?;
    Ok(d)
}

/// Locates the rows of a dense (m, a) RSS matrix (NaN = not heard; columns are the map's APs). With
/// `independent` every row is a scan of its own (no averaging, no history); otherwise the rows are one
/// walk in time order at `t_s`.
#[pyfunction]
#[pyo3(signature = (map, rss_dbm, method = "wifi", config = None, independent = true, t_s = None))]
fn locate_dense<'py>(
    py: Python<'py>,
    map: &PyRadioMap,
    rss_dbm: PyReadonlyArray2<'_, f64>,
    method: &str,
    config: Option<&PyConfig>,
    independent: bool,
    t_s: Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let method = method_of(method)?;
    let cols = rss_dbm.as_array().ncols();
    if cols != map.inner.ap_count() {
        return Err(PyValueError::new_err(format!("{cols} columns for a map of {} APs", map.inner.ap_count())));
    }
    let scans = dense_rows(&rss_dbm);
    let times: Vec<f64> = match &t_s {
        Some(t) => t.as_array().to_vec(),
        None => (0..scans.len()).map(|i| i as f64).collect(),
    };
    if times.len() != scans.len() {
        return Err(PyValueError::new_err(format!("{} times for {} scans", times.len(), scans.len())));
    }
    let cfg = config_of(config);
    let m = map.inner.clone();
    let fixes = py
        .detach(move || -> indoornav_core::Result<Vec<WifiFix>> {
            if independent {
                locate_independent_parallel(&m, &cfg.wifi, method, &scans)
            } else {
                let mut loc = WifiLocator::new(&cfg.wifi, method)?;
                Ok(scans.iter().zip(&times).map(|(s, t)| loc.locate(&m, *t, s, &[])).collect())
            }
        })
        .map_err(core_err)?;
    fixes_to_dict(py, &fixes)
}

/// Locates every row of a UJIIndoorLoc-layout table against a map (WAPs matched by name), each row on
/// its own. Returns the fix arrays plus the table's truth: `true_x_m`, `true_y_m`, `true_floor`,
/// `true_building`, `phone_id`, `user_id`.
#[pyfunction]
#[pyo3(signature = (map, path, method = "wifi", config = None))]
fn locate_uji<'py>(
    py: Python<'py>,
    map: &PyRadioMap,
    path: std::path::PathBuf,
    method: &str,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let method = method_of(method)?;
    let cfg = config_of(config);
    let m = map.inner.clone();
    let out = py.detach(move || {
        let table = indoornav_io::uji::read_uji(&path).map_err(Err)?;
        let scans = table.scans_for(m.ap_names());
        let fixes = locate_independent_parallel(&m, &cfg.wifi, method, &scans).map_err(Ok)?;
        Ok((table, fixes))
    });
    let (table, fixes) = match out {
        Ok(v) => v,
        Err(Err(e)) => return Err(read_err(e)),
        Err(Ok(e)) => return Err(core_err(e)),
    };
    let d = fixes_to_dict(py, &fixes)?;
    let rows = &table.rows;
    d.set_item("true_x_m", PyArray1::from_iter(py, rows.iter().map(|r| r.x_m)))?;
    d.set_item("true_y_m", PyArray1::from_iter(py, rows.iter().map(|r| r.y_m)))?;
    d.set_item("true_floor", PyArray1::from_iter(py, rows.iter().map(|r| r.floor)))?;
    d.set_item("true_building", PyArray1::from_iter(py, rows.iter().map(|r| r.building)))?;
    d.set_item("phone_id", PyArray1::from_iter(py, rows.iter().map(|r| r.phone_id)))?;
    d.set_item("user_id", PyArray1::from_iter(py, rows.iter().map(|r| r.user_id)))?;
    Ok(d)
}

/// Reads a UJIIndoorLoc-layout table into arrays: `wap_names`, `rss_dbm` (n, w) with NaN for not
/// detected, `x_m`, `y_m`, `floor`, `building`, `space_id`, `relative_position`, `user_id`, `phone_id`,
/// `timestamp`, `line`.
#[pyfunction]
fn read_uji<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let table = py.detach(move || indoornav_io::uji::read_uji(&path)).map_err(read_err)?;
    let d = PyDict::new(py);
    let w = table.wap_names.len();
    let mut dense = vec![f64::NAN; table.rows.len() * w];
    for (i, r) in table.rows.iter().enumerate() {
        for &(c, v) in &r.rss {
            dense[i * w + c as usize] = v;
        }
    }
    let rows = &table.rows;
    d.set_item("wap_names", table.wap_names.clone())?;
    d.set_item("rss_dbm", PyArray1::from_vec(py, dense).reshape([rows.len(), w])?)?;
    d.set_item("x_m", PyArray1::from_iter(py, rows.iter().map(|r| r.x_m)))?;
    d.set_item("y_m", PyArray1::from_iter(py, rows.iter().map(|r| r.y_m)))?;
    d.set_item("floor", PyArray1::from_iter(py, rows.iter().map(|r| r.floor)))?;
    d.set_item("building", PyArray1::from_iter(py, rows.iter().map(|r| r.building)))?;
    d.set_item("space_id", PyArray1::from_iter(py, rows.iter().map(|r| r.space_id)))?;
    d.set_item("relative_position", PyArray1::from_iter(py, rows.iter().map(|r| r.relative_position)))?;
    d.set_item("user_id", PyArray1::from_iter(py, rows.iter().map(|r| r.user_id)))?;
    d.set_item("phone_id", PyArray1::from_iter(py, rows.iter().map(|r| r.phone_id)))?;
    d.set_item("timestamp", PyArray1::from_iter(py, rows.iter().map(|r| r.timestamp)))?;
    d.set_item("line", PyArray1::from_iter(py, rows.iter().map(|r| r.line as i64)))?;
    Ok(d)
}

/// Streaming WiFi positioning with one method, one scan at a time.
#[pyclass(name = "WifiLocator", module = "indoornav._core")]
pub struct PyWifiLocator {
    map: Arc<RadioMap>,
    inner: WifiLocator,
}

#[pymethods]
impl PyWifiLocator {
    #[new]
    #[pyo3(signature = (map, method = "wifi", config = None))]
    fn new(map: &PyRadioMap, method: &str, config: Option<&PyConfig>) -> PyResult<Self> {
        let method = method_of(method)?;
        let cfg = config_of(config);
        let inner = WifiLocator::new(&cfg.wifi, method).map_err(core_err)?;
        Ok(PyWifiLocator { map: map.inner.clone(), inner })
    }

    /// Locates one scan: AP indices into the map (negative or out of range = unknown) and RSS in dBm;
    /// `links` are (t_s of an earlier scan, dx_m, dy_m) dead-reckoned displacements from there to here.
    #[pyo3(signature = (t_s, ap, rss_dbm, links = Vec::new()))]
    fn locate<'py>(
        &mut self,
        py: Python<'py>,
        t_s: f64,
        ap: Vec<i64>,
        rss_dbm: Vec<f64>,
        links: Vec<(f64, f64, f64)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if ap.len() != rss_dbm.len() {
            return Err(PyValueError::new_err(format!("{} AP indices for {} RSS values", ap.len(), rss_dbm.len())));
        }
        let scan: Vec<(u32, f64)> =
            ap.iter().zip(&rss_dbm).map(|(&a, &r)| (u32::try_from(a).unwrap_or(wifi::UNKNOWN_AP), r)).collect();
        let links: Vec<ProfileLink> =
            links.into_iter().map(|(t, dx, dy)| ProfileLink { t_s: t, dx_m: dx, dy_m: dy }).collect();
        let fix = self.inner.locate(&self.map, t_s, &scan, &links);
        fix_to_dict(py, &fix)
    }

    /// The last scan's RMS fingerprint distance to every RP of the map, dB (what the particle filter's WiFi
    /// likelihood reads); empty before the first usable scan.
    fn distances_to_rps<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut out = Vec::new();
        self.inner.distances_to_rps(&self.map, &mut out);
        PyArray1::from_vec(py, out)
    }

    /// Forgets earlier scans and fixes.
    fn reset(&mut self) {
        self.inner.reset();
    }

    #[getter]
    fn method(&self) -> &'static str {
        self.inner.method().name()
    }
}

/// Every WiFi RP of a site map located against the other walks' RPs (leave one walk out inside the
/// survey): the residuals the WiFi error model is learned from, as arrays.
#[pyfunction]
#[pyo3(signature = (site_map, config = None, method = "wifi", with_links = true))]
fn survey_residuals<'py>(
    py: Python<'py>,
    site_map: &PySiteMap,
    config: Option<&PyConfig>,
    method: &str,
    with_links: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let method = method_of(method)?;
    let cfg = config_of(config);
    let site = site_map.inner.clone();
    let res = py.detach(move || wifi::survey_residuals(&site, &cfg.wifi, method, with_links)).map_err(core_err)?;
    let d = PyDict::new(py);
    let q = |r: &wifi::SurveyResidual, g: &dyn Fn(&wifi::MatchQuality) -> f64| r.quality.as_ref().map_or(f64::NAN, g);
    d.set_item("walk", PyArray1::from_iter(py, res.iter().map(|r| r.walk as i64)))?;
    d.set_item("t_s", PyArray1::from_iter(py, res.iter().map(|r| r.t_s)))?;
    d.set_item("true_x_m", PyArray1::from_iter(py, res.iter().map(|r| r.true_xy_m[0])))?;
    d.set_item("true_y_m", PyArray1::from_iter(py, res.iter().map(|r| r.true_xy_m[1])))?;
    d.set_item("x_m", PyArray1::from_iter(py, res.iter().map(|r| r.fix_xy_m[0])))?;
    d.set_item("y_m", PyArray1::from_iter(py, res.iter().map(|r| r.fix_xy_m[1])))?;
    d.set_item("error_m", PyArray1::from_iter(py, res.iter().map(|r| r.error_m())))?;
    d.set_item("accepted", PyArray1::from_iter(py, res.iter().map(|r| r.accepted)))?;
    d.set_item("reason", res.iter().map(|r| r.reason.name()).collect::<Vec<_>>())?;
    d.set_item("floor_hit", PyArray1::from_iter(py, res.iter().map(|r| r.floor_hit)))?;
    d.set_item("nearest_rp_m", PyArray1::from_iter(py, res.iter().map(|r| r.nearest_rp_m)))?;
    d.set_item("best_rms_db", PyArray1::from_iter(py, res.iter().map(|r| q(r, &|m| m.best_rms_db))))?;
    d.set_item("spread_m", PyArray1::from_iter(py, res.iter().map(|r| q(r, &|m| m.spread_m))))?;
    d.set_item("ap_count", PyArray1::from_iter(py, res.iter().map(|r| q(r, &|m| m.ap_count as f64))))?;
    d.set_item("shared_ap_ratio", PyArray1::from_iter(py, res.iter().map(|r| q(r, &|m| m.shared_ap_ratio))))?;
    d.set_item("rival_ratio", PyArray1::from_iter(py, res.iter().map(|r| q(r, &|m| m.rival_ratio))))?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRadioMap>()?;
    m.add_function(wrap_pyfunction!(survey_residuals, m)?)?;
    m.add_class::<PyWifiLocator>()?;
    m.add_function(wrap_pyfunction!(locate_dense, m)?)?;
    m.add_function(wrap_pyfunction!(locate_uji, m)?)?;
    m.add_function(wrap_pyfunction!(read_uji, m)?)?;
    m.add("localize_ap", wrap_pyfunction!(localize_ap_py, m)?)?;
    m.add_function(wrap_pyfunction!(predict_rss_dbm, m)?)?;
    m.add_function(wrap_pyfunction!(ap_importance_db, m)?)?;
    Ok(())
}
