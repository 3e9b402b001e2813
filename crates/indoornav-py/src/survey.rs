//! Site survey from Python: walk-survey labelling, the site-map builder and the survey-quality report.

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::config::PyConfig;
use crate::errors::{core_err, InputError};
use crate::recording::PyRecording;
use crate::sitemap::PySiteMap;
use indoornav_core::survey::label::Labelling;
use indoornav_core::survey::quality::{mag_windows, Summary};
use indoornav_core::survey::{self, MagFeatureSeries, SiteMapBuilder, SurveyStep, WalkSurvey};
use indoornav_core::Config;

fn config_or_default(config: Option<&PyConfig>) -> Config {
    config.map(|c| c.inner.clone()).unwrap_or_default()
}

fn steps_from_arrays(
    t_s: &PyReadonlyArray1<'_, f64>,
    heading_rad: &PyReadonlyArray1<'_, f64>,
    length_m: Option<&PyReadonlyArray1<'_, f64>>,
) -> PyResult<Vec<SurveyStep>> {
    let t = t_s.as_array();
    let h = heading_rad.as_array();
    if t.len() != h.len() {
        return Err(InputError::new_err(format!("{} step times but {} headings", t.len(), h.len())));
    }
    let l: Vec<f64> = match length_m {
        Some(a) => {
            let a = a.as_array();
            if a.len() != t.len() {
                return Err(InputError::new_err(format!("{} step times but {} step lengths", t.len(), a.len())));
            }
            a.to_vec()
        }
        None => vec![f64::NAN; t.len()],
    };
    Ok(t.iter().zip(h.iter()).zip(l).map(|((t, h), l)| SurveyStep { t_s: *t, heading_rad: *h, length_m: l }).collect())
}

fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("count", s.count)?;
    d.set_item("mean", s.mean)?;
    d.set_item("min", s.min)?;
    d.set_item("p10", s.p10)?;
    d.set_item("p50", s.p50)?;
    d.set_item("p90", s.p90)?;
    d.set_item("max", s.max)?;
    Ok(d)
}

/// The labelling as a dict: `heading_offset_rad`, `residual_rms_m`, `notes`, `floor_changes` (list of
/// dicts), `links` (dict of arrays, one entry per link), `segments` (list of dicts with knot arrays).
fn labelling_dict<'py>(py: Python<'py>, lab: &Labelling) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("heading_offset_rad", lab.heading_offset_rad)?;
    d.set_item("residual_rms_m", lab.residual_rms_m)?;
    d.set_item("notes", lab.notes.clone())?;
    let links = PyDict::new(py);
    let l = &lab.links;
    links.set_item("t_start_s", PyArray1::from_iter(py, l.iter().map(|x| x.t_start_s)))?;
    links.set_item("t_end_s", PyArray1::from_iter(py, l.iter().map(|x| x.t_end_s)))?;
    links.set_item("floor", PyArray1::from_iter(py, l.iter().map(|x| x.floor)))?;
    links.set_item("truth_distance_m", PyArray1::from_iter(py, l.iter().map(|x| x.truth_distance_m)))?;
    links.set_item("steps", PyArray1::from_iter(py, l.iter().map(|x| x.steps as u64)))?;
    links.set_item("pdr_path_length_m", PyArray1::from_iter(py, l.iter().map(|x| x.pdr_path_length_m)))?;
    links.set_item("mode", l.iter().map(|x| x.mode.name()).collect::<Vec<_>>())?;
    links.set_item("residual_m", PyArray1::from_iter(py, l.iter().map(|x| x.residual_m)))?;
    links.set_item("labelled_step_length_m", PyArray1::from_iter(py, l.iter().map(|x| x.labelled_step_length_m)))?;
    links.set_item("extra_rotation_rad", PyArray1::from_iter(py, l.iter().map(|x| x.extra_rotation_rad)))?;
    d.set_item("links", links)?;
    let fcs = PyList::empty(py);
    for fc in &lab.floor_changes {
        let f = PyDict::new(py);
        f.set_item("t_from_s", fc.t_from_s)?;
        f.set_item("t_to_s", fc.t_to_s)?;
        f.set_item("floor_from", fc.floor_from)?;
        f.set_item("floor_to", fc.floor_to)?;
        fcs.append(f)?;
    }
    d.set_item("floor_changes", fcs)?;
    let segs = PyList::empty(py);
    for s in &lab.segments {
        let sd = PyDict::new(py);
        sd.set_item("floor", s.floor)?;
        sd.set_item("t_s", PyArray1::from_slice(py, &s.t_s))?;
        sd.set_item("x_m", PyArray1::from_iter(py, s.xy_m.iter().map(|p| p[0])))?;
        sd.set_item("y_m", PyArray1::from_iter(py, s.xy_m.iter().map(|p| p[1])))?;
        sd.set_item("step_t_s", PyArray1::from_slice(py, &s.step_t_s))?;
        segs.append(sd)?;
    }
    d.set_item("segments", segs)?;
    Ok(d)
}

/// Labels a walk from its truth points and given steps. Returns the labelling dict plus, when `t_s` is
/// given, `x_m`, `y_m` (NaN where unlabelled) and `floor` at those times.
#[pyfunction]
#[pyo3(signature = (recording, step_t_s, step_heading_rad, step_length_m = None, t_s = None, config = None))]
fn label_walk<'py>(
    py: Python<'py>,
    recording: &PyRecording,
    step_t_s: PyReadonlyArray1<'py, f64>,
    step_heading_rad: PyReadonlyArray1<'py, f64>,
    step_length_m: Option<PyReadonlyArray1<'py, f64>>,
    t_s: Option<PyReadonlyArray1<'py, f64>>,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config_or_default(config);
    let steps = steps_from_arrays(&step_t_s, &step_heading_rad, step_length_m.as_ref())?;
    let rec = recording.inner.clone();
    let name = survey::walk::walk_name(&rec);
    let lab = py.detach(|| survey::label_walk(&name, &rec.truth, &steps, &cfg.survey)).map_err(core_err)?;
    let d = labelling_dict(py, &lab)?;
    if let Some(t) = t_s {
        let pos = lab.positions_at(t.as_array().as_slice().unwrap_or(&t.as_array().to_vec()));
        d.set_item("x_m", PyArray1::from_iter(py, pos.iter().map(|p| p.map_or(f64::NAN, |p| p.x_m))))?;
        d.set_item("y_m", PyArray1::from_iter(py, pos.iter().map(|p| p.map_or(f64::NAN, |p| p.y_m))))?;
        d.set_item("floor", PyArray1::from_iter(py, pos.iter().map(|p| p.map_or(i32::MIN, |p| p.floor))))?;
    }
    Ok(d)
}

/// What one walk contributed, kept for the build report.
#[derive(Clone)]
struct WalkReport {
    survey: WalkSurvey,
}

/// Builds a site map walk by walk (so a caller can show progress and read logs one at a time).
#[pyclass(name = "SurveyBuilder", module = "indoornav._core")]
pub struct PySurveyBuilder {
    config: Config,
    builder: Option<SiteMapBuilder>,
    reports: Vec<WalkReport>,
}

impl PySurveyBuilder {
    fn builder(&mut self) -> PyResult<&mut SiteMapBuilder> {
        self.builder.as_mut().ok_or_else(|| InputError::new_err("this SurveyBuilder has already been finished"))
    }

    fn add(&mut self, py: Python<'_>, w: WalkSurvey) -> PyResult<Py<PyDict>> {
        let report = walk_report_dict(py, &w)?;
        let keep = w.clone();
        let b = self.builder()?;
        b.add_walk(w).map_err(core_err)?;
        // The per-walk report keeps the labelling, not the RPs (those are in the map).
        let mut slim = keep;
        slim.mag_paths.clear();
        slim.scans.clear();
        self.reports.push(WalkReport { survey: slim });
        Ok(report.unbind())
    }
}

fn walk_report_dict<'py>(py: Python<'py>, w: &WalkSurvey) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", w.walk.name.clone())?;
    d.set_item("device", w.walk.device.clone())?;
    d.set_item("source_path", w.walk.source_path.clone())?;
    d.set_item("truth_points", w.walk.truth_points)?;
    d.set_item("labelling_residual_rms_m", w.walk.labelling_residual_rms_m)?;
    d.set_item("mag_rps", w.mag_paths.iter().map(|p| p.1.len()).sum::<usize>())?;
    d.set_item("mag_paths", w.mag_paths.len())?;
    d.set_item("wifi_rps", w.scans.len())?;
    d.set_item("unlabelled_scans", w.unlabelled_scans)?;
    d.set_item("notes", w.notes.clone())?;
    d.set_item("labelling", labelling_dict(py, &w.labelling)?)?;
    Ok(d)
}

#[pymethods]
impl PySurveyBuilder {
    #[new]
    #[pyo3(signature = (config = None))]
    fn py_new(config: Option<&PyConfig>) -> Self {
        let config = config_or_default(config);
        PySurveyBuilder { builder: Some(SiteMapBuilder::new(&config)), config, reports: Vec::new() }
    }

    /// Surveys a raw recording end to end (attitude, PDR steps, magnetic features, labelling, RPs) and adds
    /// it. Returns the walk's report (labelling residual per link, RP counts, notes).
    fn add_recording<'py>(&mut self, py: Python<'py>, recording: &PyRecording) -> PyResult<Py<PyDict>> {
        let rec = recording.inner.clone();
        let cfg = self.config.clone();
        let w = py.detach(|| survey::survey_recording(&rec, &cfg, None)).map_err(core_err)?;
        // The floor plan's polygons that come with the log's dataset, once per floor.
        if let Some(floor) = w.labelling.segments.first().map(|s| s.floor) {
            if !self.builder()?.has_plan(floor) {
                if let Some(polys) = indoornav_io::plan_polygons_for(&rec).map_err(crate::errors::read_err)? {
                    self.builder()?.add_plan_polygons(polys);
                }
            }
        }
        self.add(py, w)
    }

    /// Adds a walk with its steps and magnetic features given explicitly: step times, walking headings
    /// (rad, any constant offset) and optional PDR lengths (m); magnetic feature times and an (n, 3) array
    /// of [B, B_D, B_H] in microtesla (None for a walk without magnetometer). Returns the walk's report.
    #[pyo3(signature = (recording, step_t_s, step_heading_rad, step_length_m = None, mag_t_s = None, mag_feat_ut = None))]
    #[allow(clippy::too_many_arguments)]
    fn add_walk_with_inputs<'py>(
        &mut self,
        py: Python<'py>,
        recording: &PyRecording,
        step_t_s: PyReadonlyArray1<'py, f64>,
        step_heading_rad: PyReadonlyArray1<'py, f64>,
        step_length_m: Option<PyReadonlyArray1<'py, f64>>,
        mag_t_s: Option<PyReadonlyArray1<'py, f64>>,
        mag_feat_ut: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Py<PyDict>> {
        let steps = steps_from_arrays(&step_t_s, &step_heading_rad, step_length_m.as_ref())?;
        let mag = match (mag_t_s, mag_feat_ut) {
            (Some(t), Some(f)) => {
                let f = f.as_array();
                if f.ncols() != 3 {
                    return Err(InputError::new_err(format!("mag_feat_ut must be (n, 3), got {:?}", f.shape())));
                }
                Some(MagFeatureSeries {
                    t_s: t.as_array().to_vec(),
                    feat_ut: f.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
                })
            }
            (None, None) => None,
            _ => return Err(InputError::new_err("give both mag_t_s and mag_feat_ut, or neither")),
        };
        let rec = recording.inner.clone();
        let cfg = self.config.clone();
        let w = py.detach(|| survey::survey_walk(&rec, &steps, mag.as_ref(), &cfg)).map_err(core_err)?;
        self.add(py, w)
    }

    /// Finishes the map (statistics of every AP; APs heard too rarely are flagged). With
    /// `localize_aps=False` no AP position is estimated. The builder cannot be used afterwards.
    #[pyo3(signature = (localize_aps = true))]
    fn finish(&mut self, py: Python<'_>, localize_aps: bool) -> PyResult<PySiteMap> {
        let b =
            self.builder.take().ok_or_else(|| InputError::new_err("this SurveyBuilder has already been finished"))?;
        let map = py.detach(move || b.finish(localize_aps));
        Ok(PySiteMap::new(map))
    }

    /// Number of walks added.
    #[getter]
    fn walk_count(&self) -> usize {
        self.reports.len()
    }

    /// The per-walk reports (as returned when each walk was added).
    fn walk_reports<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for r in &self.reports {
            out.append(walk_report_dict(py, &r.survey)?)?;
        }
        Ok(out)
    }
}

fn quality_dict<'py>(py: Python<'py>, q: &survey::SurveyQuality) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("cell_m", q.cell_m)?;
    d.set_item("coverage_radius_m", q.coverage_radius_m)?;
    d.set_item("aps_per_scan", summary_dict(py, &q.aps_per_scan)?)?;
    d.set_item("weighted_aps_per_scan", summary_dict(py, &q.weighted_aps_per_scan)?)?;
    d.set_item("aps_by_flag", q.aps_by_flag.clone())?;
    d.set_item("labelling_residual_m", summary_dict(py, &q.labelling_residual_m)?)?;
    let m = &q.magnetic;
    let md = PyDict::new(py);
    md.set_item("windows", m.windows)?;
    md.set_item("min_range_ut", m.min_range_ut)?;
    md.set_item("distinctive_ratio", m.distinctive_ratio)?;
    md.set_item("b_min_ut", m.b_min_max_ut[0])?;
    md.set_item("b_max_ut", m.b_min_max_ut[1])?;
    for (k, name) in ["b", "b_d", "b_h"].iter().enumerate() {
        md.set_item(format!("{name}_range_ut"), summary_dict(py, &m.range_ut[k])?)?;
        md.set_item(format!("{name}_std_ut"), summary_dict(py, &m.std_ut[k])?)?;
    }
    d.set_item("magnetic", md)?;
    let floors = PyList::empty(py);
    for f in &q.floors {
        let fd = PyDict::new(py);
        fd.set_item("floor", f.floor)?;
        fd.set_item("path_length_m", f.path_length_m)?;
        fd.set_item("mag_rps", f.mag_rps)?;
        fd.set_item("wifi_rps", f.wifi_rps)?;
        fd.set_item("hull_area_m2", f.hull_area_m2)?;
        fd.set_item("mag_rps_per_m", f.mag_rps_per_m)?;
        fd.set_item("wifi_rps_per_100m2", f.wifi_rps_per_100m2)?;
        fd.set_item("cells_in_hull", f.cells_in_hull)?;
        fd.set_item("mag_coverage_ratio", f.mag_coverage_ratio)?;
        fd.set_item("wifi_coverage_ratio", f.wifi_coverage_ratio)?;
        fd.set_item("thin_cells", f.thin_cells_xy_m.len())?;
        fd.set_item("thin_cells_x_m", PyArray1::from_iter(py, f.thin_cells_xy_m.iter().map(|p| p[0])))?;
        fd.set_item("thin_cells_y_m", PyArray1::from_iter(py, f.thin_cells_xy_m.iter().map(|p| p[1])))?;
        fd.set_item("hull_x_m", PyArray1::from_iter(py, f.hull_xy_m.iter().map(|p| p[0])))?;
        fd.set_item("hull_y_m", PyArray1::from_iter(py, f.hull_xy_m.iter().map(|p| p[1])))?;
        floors.append(fd)?;
    }
    d.set_item("floors", floors)?;
    Ok(d)
}

/// The survey-quality report of a map (see `docs/algorithms/survey.md`), with the quality settings of
/// `config` (defaults when None).
#[pyfunction]
#[pyo3(signature = (map, config = None))]
fn survey_quality<'py>(py: Python<'py>, map: &PySiteMap, config: Option<&PyConfig>) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config_or_default(config);
    let inner = map.inner.clone();
    let q = py.detach(|| survey::survey_quality(&inner, &cfg.survey));
    quality_dict(py, &q)
}

/// Magnetic distinctiveness per window of `window_steps` steps (as fig. 4-5): arrays `path`, `rp_start`,
/// `rp_end`, `x_m`, `y_m`, and `range_ut`, `std_ut` of shape (n, 3) over [B, B_D, B_H].
#[pyfunction]
#[pyo3(signature = (map, window_steps = 10))]
fn magnetic_windows<'py>(py: Python<'py>, map: &PySiteMap, window_steps: usize) -> PyResult<Bound<'py, PyDict>> {
    let w = mag_windows(&map.inner, window_steps);
    let d = PyDict::new(py);
    d.set_item("path", PyArray1::from_iter(py, w.iter().map(|x| x.path as u64)))?;
    d.set_item("rp_start", PyArray1::from_iter(py, w.iter().map(|x| x.rp_start as u64)))?;
    d.set_item("rp_end", PyArray1::from_iter(py, w.iter().map(|x| x.rp_end as u64)))?;
    d.set_item("x_m", PyArray1::from_iter(py, w.iter().map(|x| x.x_m)))?;
    d.set_item("y_m", PyArray1::from_iter(py, w.iter().map(|x| x.y_m)))?;
    let range: Vec<[f64; 3]> = w.iter().map(|x| x.range_ut).collect();
    let std: Vec<[f64; 3]> = w.iter().map(|x| x.std_ut).collect();
    d.set_item("range_ut", crate::arrays::rows_to_array(py, &range)?)?;
    d.set_item("std_ut", crate::arrays::rows_to_array(py, &std)?)?;
    Ok(d)
}

/// Weighted AP count of every WiFi RP of the map (thesis 5.5.1, fig. 5-12 bands).
#[pyfunction]
fn weighted_ap_counts<'py>(py: Python<'py>, map: &PySiteMap) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_iter(py, map.inner.wifi_rps.iter().map(|r| survey::weighted_ap_count(r.rss.iter().map(|e| e.1))))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySurveyBuilder>()?;
    m.add_function(wrap_pyfunction!(label_walk, m)?)?;
    m.add_function(wrap_pyfunction!(survey_quality, m)?)?;
    m.add_function(wrap_pyfunction!(magnetic_windows, m)?)?;
    m.add_function(wrap_pyfunction!(weighted_ap_counts, m)?)?;
    Ok(())
}
