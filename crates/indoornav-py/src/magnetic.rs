//! DTW and magnetic matching for Python: the DTW cost of pairs and batches, features from magnetometer
//! samples, measured profiles, a map of magnetic paths with the matcher, and the level-1/level-2 rules.
//! Wrapped by `indoornav.magnetic`.

use numpy::{PyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::rows_to_array;
use crate::config::PyConfig;
use crate::errors::core_err;
use crate::marshal::to_py;
use crate::recording::PyRecording;
use crate::sitemap::PySiteMap;
use indoornav_core::dtw::{dtw_cost_with, DtwOptions, DtwScratch};
use indoornav_core::error::Error;
use indoornav_core::magnetic::{
    self, features_from_attitude, features_from_up, level1_check, Level1Features, MagFeatures, MagIndex, MagMatcher,
    MagneticConfig, MeasuredProfile, ProfileBuffer, SearchArea,
};
use indoornav_core::qc::{Reason, Verdict};
use indoornav_core::sitemap::{MagPath, MagRp};
use indoornav_core::survey;

fn magnetic_config(config: Option<&PyConfig>) -> MagneticConfig {
    config.map(|c| c.inner.magnetic.clone()).unwrap_or_default()
}

/// A sequence as (values, points, dim): 1-D arrays are one-dimensional sequences, 2-D arrays (n, dim).
fn sequence(what: &str, a: &PyReadonlyArrayDyn<'_, f64>) -> Result<(Vec<f64>, usize, usize), Error> {
    let shape = a.shape().to_vec();
    let (n, dim) = match shape.as_slice() {
        [n] => (*n, 1),
        [n, d] => (*n, *d),
        _ => return Err(Error::invalid(what, format!("expected a 1-D or 2-D array, got shape {shape:?}"))),
    };
    let values: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(what, format!("value {i} is not finite: {}", values[i])));
    }
    Ok((values, n, dim))
}

/// An (n, k) array as rows of k values.
fn rows<const K: usize>(what: &str, a: &PyReadonlyArrayDyn<'_, f64>) -> Result<Vec<[f64; K]>, Error> {
    let shape = a.shape().to_vec();
    if shape.len() != 2 || shape[1] != K {
        return Err(Error::invalid(what, format!("expected shape (n, {K}), got {shape:?}")));
    }
    let v = a.as_array();
    Ok((0..shape[0]).map(|i| std::array::from_fn(|k| v[[i, k]])).collect())
}

fn vector(what: &str, a: &PyReadonlyArrayDyn<'_, f64>) -> Result<Vec<f64>, Error> {
    if a.ndim() != 1 {
        return Err(Error::invalid(what, format!("expected a 1-D array, got shape {:?}", a.shape())));
    }
    Ok(a.as_array().iter().copied().collect())
}

/// DTW cost (4-7): sum of squared differences along the best warping path (sqrt of it is dtaidistance's
/// distance). `a` and `b` are (n,) or (n, dim) arrays; `band` is the Sakoe-Chiba half-width in columns.
#[pyfunction]
#[pyo3(signature = (a, b, band = None, abandon_above = f64::INFINITY))]
fn dtw_cost(
    py: Python<'_>,
    a: PyReadonlyArrayDyn<'_, f64>,
    b: PyReadonlyArrayDyn<'_, f64>,
    band: Option<usize>,
    abandon_above: f64,
) -> PyResult<f64> {
    let (a, _, da) = sequence("dtw_cost: a", &a).map_err(core_err)?;
    let (b, _, db) = sequence("dtw_cost: b", &b).map_err(core_err)?;
    if da != db {
        return Err(core_err(Error::invalid("dtw_cost", format!("dimensions differ: {da} and {db}"))));
    }
    if a.is_empty() || b.is_empty() {
        return Err(core_err(Error::invalid("dtw_cost", "empty sequence")));
    }
    let opts = DtwOptions { band, abandon_above };
    Ok(py.detach(|| dtw_cost_with(&a, &b, da, &opts, &mut DtwScratch::default())))
}

/// DTW cost of one query against each of many candidates (one call, one scratch, GIL released).
#[pyfunction]
#[pyo3(signature = (query, candidates, band = None))]
fn dtw_cost_many<'py>(
    py: Python<'py>,
    query: PyReadonlyArrayDyn<'py, f64>,
    candidates: Vec<PyReadonlyArrayDyn<'py, f64>>,
    band: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (q, _, dq) = sequence("dtw_cost_many: query", &query).map_err(core_err)?;
    let mut cands = Vec::with_capacity(candidates.len());
    for (i, c) in candidates.iter().enumerate() {
        let (v, _, dc) = sequence(&format!("dtw_cost_many: candidate {i}"), c).map_err(core_err)?;
        if dc != dq || v.is_empty() {
            return Err(core_err(Error::invalid(
                "dtw_cost_many",
                format!("candidate {i} has dimension {dc} or is empty (query dimension {dq})"),
            )));
        }
        cands.push(v);
    }
    let opts = DtwOptions { band, abandon_above: f64::INFINITY };
    let out: Vec<f64> = py.detach(|| {
        let mut scratch = DtwScratch::default();
        cands.iter().map(|c| dtw_cost_with(&q, c, dq, &opts, &mut scratch)).collect()
    });
    Ok(PyArray1::from_vec(py, out))
}

/// Features (B, B_D, B_H) per sample from magnetometer (n, 3) and up directions (n, 3) in the device frame.
#[pyfunction]
fn mag_features<'py>(
    py: Python<'py>,
    mag_ut: PyReadonlyArrayDyn<'py, f64>,
    up_device: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let m = rows::<3>("mag_features: mag_ut", &mag_ut).map_err(core_err)?;
    let u = rows::<3>("mag_features: up_device", &up_device).map_err(core_err)?;
    if m.len() != u.len() {
        return Err(core_err(Error::invalid(
            "mag_features",
            format!("{} samples but {} up vectors", m.len(), u.len()),
        )));
    }
    let f: Vec<[f64; 3]> = m
        .iter()
        .zip(&u)
        .enumerate()
        .map(|(i, (m, u))| {
            features_from_up(*m, *u)
                .map(|f| f.to_array())
                .map_err(|e| Error::invalid(format!("sample {i}"), e.to_string()))
        })
        .collect::<Result<_, _>>()
        .map_err(core_err)?;
    rows_to_array(py, &f)
}

/// Features per sample from magnetometer (n, 3) and attitudes q_nav_device (n, 4), w first.
#[pyfunction]
fn mag_features_from_attitude<'py>(
    py: Python<'py>,
    mag_ut: PyReadonlyArrayDyn<'py, f64>,
    q_nav_device: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let m = rows::<3>("mag_features_from_attitude: mag_ut", &mag_ut).map_err(core_err)?;
    let q = rows::<4>("mag_features_from_attitude: q_nav_device", &q_nav_device).map_err(core_err)?;
    if m.len() != q.len() {
        return Err(core_err(Error::invalid("mag_features_from_attitude", "sample and attitude counts differ")));
    }
    let f: Vec<[f64; 3]> = m
        .iter()
        .zip(&q)
        .enumerate()
        .map(|(i, (m, q))| {
            features_from_attitude(*m, *q)
                .map(|f| f.to_array())
                .map_err(|e| Error::invalid(format!("sample {i}"), e.to_string()))
        })
        .collect::<Result<_, _>>()
        .map_err(core_err)?;
    rows_to_array(py, &f)
}

/// A measured profile (what the matcher takes): resampled features, level-1 features and fault.
#[pyclass(name = "MeasuredProfile", module = "indoornav._core", frozen)]
#[derive(Clone)]
pub struct PyMeasuredProfile {
    inner: MeasuredProfile,
}

#[pymethods]
impl PyMeasuredProfile {
    /// From magnetometer features at dead-reckoned distances and the step boundaries (distances), through
    /// the streaming profile buffer: the profile of the last `profile_length_steps` steps.
    #[staticmethod]
    #[pyo3(signature = (distance_m, features, step_distance_m, config = None))]
    fn from_samples(
        distance_m: PyReadonlyArrayDyn<'_, f64>,
        features: PyReadonlyArrayDyn<'_, f64>,
        step_distance_m: PyReadonlyArrayDyn<'_, f64>,
        config: Option<&PyConfig>,
    ) -> PyResult<Self> {
        let cfg = magnetic_config(config);
        let d = vector("from_samples: distance_m", &distance_m).map_err(core_err)?;
        let f = rows::<3>("from_samples: features", &features).map_err(core_err)?;
        let steps = vector("from_samples: step_distance_m", &step_distance_m).map_err(core_err)?;
        let f: Vec<MagFeatures> = f.into_iter().map(MagFeatures::from_array).collect();
        let inner = ProfileBuffer::profile_of_samples(&cfg, &d, &f, &steps).map_err(core_err)?;
        Ok(PyMeasuredProfile { inner })
    }

    /// From features already resampled at `spacing_m` (n, 3) in walking order, raw intensities.
    #[staticmethod]
    #[pyo3(signature = (features, spacing_m = None, mode = None, config = None))]
    fn from_resampled(
        features: PyReadonlyArrayDyn<'_, f64>,
        spacing_m: Option<f64>,
        mode: Option<&str>,
        config: Option<&PyConfig>,
    ) -> PyResult<Self> {
        let mut cfg = magnetic_config(config);
        if let Some(m) = mode {
            cfg.profile_mode = m.to_string();
        }
        let mode = cfg.profile_mode().map_err(core_err)?;
        let f: Vec<MagFeatures> = rows::<3>("from_resampled: features", &features)
            .map_err(core_err)?
            .into_iter()
            .map(MagFeatures::from_array)
            .collect();
        let spacing = spacing_m.unwrap_or(cfg.profile_spacing_m);
        let inner = MeasuredProfile::from_resampled(&f, spacing, mode, &cfg).map_err(core_err)?;
        Ok(PyMeasuredProfile { inner })
    }

    /// (n, 3) profile values as matched (differenced or raw), microtesla.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let r: Vec<[f64; 3]> = self.inner.values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        rows_to_array(py, &r)
    }
    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.mode.name()
    }
    #[getter]
    fn spacing_m(&self) -> f64 {
        self.inner.spacing_m
    }
    #[getter]
    fn length_m(&self) -> f64 {
        self.inner.length_m()
    }
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps
    }
    #[getter]
    fn b_range_ut(&self) -> f64 {
        self.inner.level1.b_range_ut
    }
    #[getter]
    fn b_std_ut(&self) -> f64 {
        self.inner.level1.b_std_ut
    }
    #[getter]
    fn max_gap_m(&self) -> f64 {
        self.inner.max_gap_m
    }
    /// Reason code of a data fault, or None when the profile can be matched.
    #[getter]
    fn fault(&self) -> Option<&'static str> {
        self.inner.fault.map(|f| f.name())
    }
    /// Dead-reckoned turn over the profile (chord of the first half to chord of the second half, rad), when
    /// the steps came with headings.
    #[getter]
    fn turn_rad(&self) -> Option<f64> {
        self.inner.turn_rad
    }
    /// Dead-reckoned walking direction at the end (chord of the last third, rad), when the steps came with
    /// headings.
    #[getter]
    fn end_heading_rad(&self) -> Option<f64> {
        self.inner.end_heading_rad
    }
    /// Dead-reckoned distance at the last point (the step the profile ends at), metres.
    #[getter]
    fn end_distance_m(&self) -> f64 {
        self.inner.end_distance_m
    }
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "<MeasuredProfile {} points, {:.1} m, {}, fault={}>",
            self.inner.len(),
            self.inner.length_m(),
            self.inner.mode.name(),
            self.inner.fault.map(|f| f.name()).unwrap_or("none")
        )
    }
}

/// Magnetic paths of a site prepared for matching, with a matcher.
#[pyclass(name = "MagneticMap", module = "indoornav._core")]
pub struct PyMagneticMap {
    index: MagIndex,
    matcher: MagMatcher,
}

#[pymethods]
impl PyMagneticMap {
    /// `paths`: one (n, 6) array per survey path, columns x_m, y_m, s_m, b_ut, b_d_ut, b_h_ut, in walking
    /// order; `floors` one floor per path (default 0).
    #[new]
    #[pyo3(signature = (paths, floors = None, config = None))]
    fn new(
        paths: Vec<PyReadonlyArrayDyn<'_, f64>>,
        floors: Option<Vec<i32>>,
        config: Option<&PyConfig>,
    ) -> PyResult<Self> {
        let cfg = magnetic_config(config);
        if let Some(f) = &floors {
            if f.len() != paths.len() {
                return Err(core_err(Error::invalid(
                    "MagneticMap",
                    format!("{} paths but {} floors", paths.len(), f.len()),
                )));
            }
        }
        let mut mag_paths = Vec::with_capacity(paths.len());
        for (p, arr) in paths.iter().enumerate() {
            let r = rows::<6>(&format!("MagneticMap: path {p}"), arr).map_err(core_err)?;
            let rps = r
                .iter()
                .map(|v| MagRp {
                    x_m: v[0],
                    y_m: v[1],
                    s_m: v[2],
                    b_ut: v[3],
                    b_d_ut: v[4],
                    b_h_ut: v[5],
                    at_step: false,
                })
                .collect();
            mag_paths.push(MagPath { walk: p as u32, floor: floors.as_ref().map_or(0, |f| f[p]), rps });
        }
        let index = MagIndex::from_paths_with(&mag_paths, &cfg).map_err(core_err)?;
        let matcher = MagMatcher::new(&cfg).map_err(core_err)?;
        Ok(PyMagneticMap { index, matcher })
    }

    /// The magnetic paths of a site map, prepared the way the engine prepares them (`MagIndex::build`).
    #[staticmethod]
    #[pyo3(signature = (site_map, config = None))]
    fn from_site_map(site_map: &PySiteMap, config: Option<&PyConfig>) -> PyResult<Self> {
        let cfg = magnetic_config(config);
        let index = MagIndex::build(&site_map.inner, &cfg).map_err(core_err)?;
        let matcher = MagMatcher::new(&cfg).map_err(core_err)?;
        Ok(PyMagneticMap { index, matcher })
    }

    /// Resampled points over all segments.
    #[getter]
    fn point_count(&self) -> usize {
        self.index.point_count()
    }

    /// Gap-free segments.
    #[getter]
    fn segment_count(&self) -> usize {
        self.index.segments().len()
    }

    /// Switches the exact speed-ups (lower bounds, early abandoning) on or off; results do not change.
    #[pyo3(signature = (lower_bounds = true, early_abandoning = true))]
    fn set_pruning(&mut self, lower_bounds: bool, early_abandoning: bool) {
        self.matcher.set_pruning(indoornav_core::dtw::Pruning {
            lb_kim: lower_bounds,
            lb_keogh: lower_bounds,
            early_abandon: early_abandoning,
        });
    }

    /// Matches a profile; `circle` = (x_m, y_m, radius_m) limits the search area, `floor` the floor.
    /// Returns a dict (see `indoornav.magnetic.MagMatch`).
    #[pyo3(signature = (profile, circle = None, floor = None))]
    fn match_profile<'py>(
        &mut self,
        py: Python<'py>,
        profile: &PyMeasuredProfile,
        circle: Option<(f64, f64, f64)>,
        floor: Option<i32>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut area = match circle {
            None => SearchArea::whole(),
            Some((x, y, r)) => SearchArea::circle(x, y, r),
        };
        area.floor = floor;
        let PyMagneticMap { index, matcher } = self;
        let p = &profile.inner;
        let r = py.detach(|| matcher.match_profile(index, p, &area)).map_err(core_err)?;
        to_py(py, &r)
    }
}

/// Level 1 (4.3.3): None when a profile with this B range and standard deviation (uT) may be matched,
/// else the reason code.
#[pyfunction]
#[pyo3(signature = (b_range_ut, b_std_ut, config = None))]
fn mag_level1_check(b_range_ut: f64, b_std_ut: f64, config: Option<&PyConfig>) -> Option<&'static str> {
    level1_check(&Level1Features { b_range_ut, b_std_ut }, &magnetic_config(config)).map(|o| o.name())
}

/// Level-2 threshold rule (4.3.3) on the distance between a fix and the current estimate: (used, sigma_m,
/// reason); a refused fix has an infinite sigma (the thesis's sigma_mmMax).
#[pyfunction]
#[pyo3(signature = (d_m, config = None))]
fn mag_level2_threshold_rule(d_m: f64, config: Option<&PyConfig>) -> (bool, f64, &'static str) {
    match magnetic_config(config).level2_rule().judge(d_m, 0.0, [[0.0; 2]; 2]) {
        Verdict::Keep(r) => (true, magnetic_config(config).level2_sigma_m, r.name()),
        Verdict::Scale(sigma_m, r) => (true, sigma_m, r.name()),
        Verdict::Refuse(r) => (false, f64::INFINITY, r.name()),
    }
}

/// Search radius around a DR/WiFi estimate from its 2x2 covariance (5.4).
#[pyfunction]
#[pyo3(signature = (cov_xy_m2, config = None))]
fn mag_dr_search_radius_m(cov_xy_m2: [[f64; 2]; 2], config: Option<&PyConfig>) -> f64 {
    magnetic::dr_search_radius_m(cov_xy_m2, &magnetic_config(config))
}

/// Magnetic features (B, B_D, B_H) of every magnetometer sample of a recording, levelled with the attitude
/// filter exactly as the survey levels its walks (`survey::prepare`): the same attitude output rate
/// (`survey.attitude_rate_hz`), interpolation and range checks, so measured profiles and map RPs agree.
/// `offset_ut` (device frame) is subtracted from every reading first (a hard-iron correction).
/// Returns a dict: `t_s`, `feat_ut` (n, 3), and the counts `used`, `no_attitude`, `out_of_range`, `invalid`.
#[pyfunction]
#[pyo3(signature = (recording, config = None, offset_ut = None))]
fn mag_feature_series<'py>(
    py: Python<'py>,
    recording: &PyRecording,
    config: Option<&PyConfig>,
    offset_ut: Option<[f64; 3]>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let rec = recording.inner.clone();
    let (series, stats) = py
        .detach(|| -> Result<_, Error> {
            let rec = match offset_ut {
                Some(o) => std::sync::Arc::new(magnetic::without_mag_offset(&rec, o)),
                None => rec,
            };
            let track = survey::prepare::survey_attitude(&rec, &cfg)?;
            Ok(survey::prepare::mag_feature_series(&rec, &track, &cfg.magnetic, cfg.survey.max_mag_gap_s))
        })
        .map_err(core_err)?;
    let d = PyDict::new(py);
    d.set_item("t_s", PyArray1::from_slice(py, &series.t_s))?;
    d.set_item("feat_ut", rows_to_array(py, &series.feat_ut)?)?;
    d.set_item("used", stats.used)?;
    d.set_item("no_attitude", stats.no_attitude)?;
    d.set_item("out_of_range", stats.out_of_range)?;
    d.set_item("invalid", stats.invalid)?;
    Ok(d)
}

/// The residual device-frame offset of the magnetometer of one or more recordings of one phone, pooled
/// (`magnetic::calibration`), over `[t_from_s, t_to_s]` of each (default: all of it), levelled with the
/// survey's attitude track. Returns (offset_ut, observability, samples).
#[pyfunction]
#[pyo3(signature = (recordings, config = None, t_from_s = None, t_to_s = None, ridge_ratio = 0.01))]
fn mag_hard_iron(
    py: Python<'_>,
    recordings: Vec<PyRef<'_, PyRecording>>,
    config: Option<&PyConfig>,
    t_from_s: Option<f64>,
    t_to_s: Option<f64>,
    ridge_ratio: f64,
) -> PyResult<([f64; 3], f64, usize)> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let recs: Vec<_> = recordings.iter().map(|r| r.inner.clone()).collect();
    let h = py
        .detach(|| -> Result<_, Error> {
            let mut e = magnetic::HardIronEstimator::new();
            for rec in &recs {
                let track = survey::prepare::survey_attitude(rec, &cfg)?;
                e.push_recording(
                    rec,
                    &track,
                    t_from_s.unwrap_or(f64::NEG_INFINITY),
                    t_to_s.unwrap_or(f64::INFINITY),
                    cfg.magnetic.min_field_ut,
                    cfg.magnetic.max_field_ut,
                    cfg.survey.max_mag_gap_s,
                )?;
            }
            e.estimate(ridge_ratio)
                .ok_or_else(|| Error::insufficient("hard-iron estimate", "no usable magnetometer reading"))
        })
        .map_err(core_err)?;
    Ok((h.offset_ut, h.observability, h.samples))
}

/// The steps the survey labels a walk with (`survey::prepare::pdr_steps`: its attitude track, the default
/// step model): dict of `t_s`, `heading_rad` (raw attitude heading), `length_m`. For
/// `SurveyBuilder.add_walk_with_inputs` with features of one's own.
#[pyfunction]
#[pyo3(signature = (recording, config = None))]
fn mag_survey_steps<'py>(
    py: Python<'py>,
    recording: &PyRecording,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
    let rec = recording.inner.clone();
    let steps = py
        .detach(|| -> Result<_, Error> {
            let track = survey::prepare::survey_attitude(&rec, &cfg)?;
            Ok(survey::prepare::pdr_steps(&rec, &track, &cfg, None))
        })
        .map_err(core_err)?;
    let d = PyDict::new(py);
    d.set_item("t_s", PyArray1::from_iter(py, steps.iter().map(|s| s.t_s)))?;
    d.set_item("heading_rad", PyArray1::from_iter(py, steps.iter().map(|s| s.heading_rad)))?;
    d.set_item("length_m", PyArray1::from_iter(py, steps.iter().map(|s| s.length_m)))?;
    Ok(d)
}

/// Replays a walk through the streaming profile buffer the way the engine does (`push_timed` for every
/// magnetometer sample, `step_timed` or `step_timed_heading` at every step, in time order) and returns the
/// profile after each step: one `MeasuredProfile` per step, faults included.
#[pyfunction]
#[pyo3(signature = (mag_t_s, feat_ut, step_t_s, step_distance_m, step_heading_rad = None, config = None))]
fn mag_walk_profiles(
    py: Python<'_>,
    mag_t_s: PyReadonlyArrayDyn<'_, f64>,
    feat_ut: PyReadonlyArrayDyn<'_, f64>,
    step_t_s: PyReadonlyArrayDyn<'_, f64>,
    step_distance_m: PyReadonlyArrayDyn<'_, f64>,
    step_heading_rad: Option<PyReadonlyArrayDyn<'_, f64>>,
    config: Option<&PyConfig>,
) -> PyResult<Vec<PyMeasuredProfile>> {
    let cfg = magnetic_config(config);
    let t = vector("mag_walk_profiles: mag_t_s", &mag_t_s).map_err(core_err)?;
    let f = rows::<3>("mag_walk_profiles: feat_ut", &feat_ut).map_err(core_err)?;
    let st = vector("mag_walk_profiles: step_t_s", &step_t_s).map_err(core_err)?;
    let sd = vector("mag_walk_profiles: step_distance_m", &step_distance_m).map_err(core_err)?;
    let sh = match &step_heading_rad {
        Some(h) => Some(vector("mag_walk_profiles: step_heading_rad", h).map_err(core_err)?),
        None => None,
    };
    let f: Vec<MagFeatures> = f.into_iter().map(MagFeatures::from_array).collect();
    let out = py.detach(|| ProfileBuffer::walk_profiles(&cfg, &t, &f, &st, &sd, sh.as_deref())).map_err(core_err)?;
    Ok(out.into_iter().map(|inner| PyMeasuredProfile { inner }).collect())
}

/// The temporal consistency check of magnetic fixes along one walk (`magnetic::ConsistencyCheck`).
#[pyclass(name = "MagConsistency", module = "indoornav._core")]
pub struct PyMagConsistency {
    inner: magnetic::ConsistencyCheck,
}

#[pymethods]
impl PyMagConsistency {
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(config: Option<&PyConfig>) -> Self {
        PyMagConsistency { inner: magnetic::ConsistencyCheck::new(&magnetic_config(config)) }
    }

    /// True when `magnetic.consistency_radius_m` is positive.
    #[getter]
    fn enabled(&self) -> bool {
        self.inner.enabled()
    }

    /// Judges a fix at dead-reckoned distance `dr_distance_m` and dead-reckoned position (dr_x_m, dr_y_m),
    /// then remembers it: (confirmed, compared, closest_m, reason).
    fn check(
        &mut self,
        dr_distance_m: f64,
        dr_x_m: f64,
        dr_y_m: f64,
        fix_x_m: f64,
        fix_y_m: f64,
    ) -> (bool, usize, f64, &'static str) {
        let o = self.inner.check(dr_distance_m, [dr_x_m, dr_y_m], [fix_x_m, fix_y_m]);
        (o.confirmed, o.compared, o.closest_m, o.verdict.name())
    }

    /// Forgets every earlier fix.
    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// Every magnetic outcome code.
#[pyfunction]
fn mag_outcome_names() -> Vec<&'static str> {
    Reason::MAGNETIC.iter().map(|o| o.name()).collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dtw_cost, m)?)?;
    m.add_function(wrap_pyfunction!(dtw_cost_many, m)?)?;
    m.add_function(wrap_pyfunction!(mag_features, m)?)?;
    m.add_function(wrap_pyfunction!(mag_features_from_attitude, m)?)?;
    m.add_function(wrap_pyfunction!(mag_level1_check, m)?)?;
    m.add_function(wrap_pyfunction!(mag_level2_threshold_rule, m)?)?;
    m.add_function(wrap_pyfunction!(mag_dr_search_radius_m, m)?)?;
    m.add_function(wrap_pyfunction!(mag_outcome_names, m)?)?;
    m.add_function(wrap_pyfunction!(mag_feature_series, m)?)?;
    m.add_function(wrap_pyfunction!(mag_walk_profiles, m)?)?;
    m.add_function(wrap_pyfunction!(mag_hard_iron, m)?)?;
    m.add_function(wrap_pyfunction!(mag_survey_steps, m)?)?;
    m.add_class::<PyMeasuredProfile>()?;
    m.add_class::<PyMagneticMap>()?;
    m.add_class::<PyMagConsistency>()?;
    Ok(())
}
