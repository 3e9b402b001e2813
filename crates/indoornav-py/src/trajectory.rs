//! Trajectories out to Python as a dict of numpy arrays (wrapped by `indoornav.trajectory.Trajectory`).

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::rows_to_array;
use indoornav_core::trajectory::Trajectory;

/// Converts a trajectory: epoch arrays (`t_s`, `x_m`, `y_m`, `floor`, `heading_rad`, `cov_xy_m2` (n, 2, 2),
/// `kind` as a list of names),
/// fix arrays prefixed `fix_` (`fix_t_s`, `fix_source`, `fix_x_m`, `fix_y_m`, `fix_sigma_m`, `fix_used`,
/// `fix_reason`, `fix_innovation_m`, `fix_cost`), and `strategy` and `notes`.
#[allow(dead_code)] // used by every strategy binding as they land
pub fn trajectory_to_dict<'py>(py: Python<'py>, traj: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let e = &traj.epochs;
    d.set_item("strategy", traj.strategy.clone())?;
    d.set_item("notes", traj.notes.clone())?;
    d.set_item("t_s", PyArray1::from_iter(py, e.iter().map(|p| p.t_s)))?;
    d.set_item("x_m", PyArray1::from_iter(py, e.iter().map(|p| p.x_m)))?;
    d.set_item("y_m", PyArray1::from_iter(py, e.iter().map(|p| p.y_m)))?;
    d.set_item("floor", PyArray1::from_iter(py, e.iter().map(|p| p.floor)))?;
    d.set_item("heading_rad", PyArray1::from_iter(py, e.iter().map(|p| p.heading_rad)))?;
    d.set_item("kind", e.iter().map(|p| p.kind.name()).collect::<Vec<_>>())?;
    let cov: Vec<[f64; 4]> =
        e.iter().map(|p| [p.cov_xy_m2[0][0], p.cov_xy_m2[0][1], p.cov_xy_m2[1][0], p.cov_xy_m2[1][1]]).collect();
    d.set_item("cov_xy_m2", rows_to_array(py, &cov)?.reshape([e.len(), 2, 2])?)?;
    let f = &traj.fixes;
    d.set_item("fix_t_s", PyArray1::from_iter(py, f.iter().map(|x| x.t_s)))?;
    d.set_item("fix_source", f.iter().map(|x| x.source.name()).collect::<Vec<_>>())?;
    d.set_item("fix_x_m", PyArray1::from_iter(py, f.iter().map(|x| x.x_m)))?;
    d.set_item("fix_y_m", PyArray1::from_iter(py, f.iter().map(|x| x.y_m)))?;
    d.set_item("fix_sigma_m", PyArray1::from_iter(py, f.iter().map(|x| x.sigma_m)))?;
    d.set_item("fix_used", PyArray1::from_iter(py, f.iter().map(|x| x.used)))?;
    d.set_item("fix_reason", f.iter().map(|x| x.reason.name()).collect::<Vec<_>>())?;
    d.set_item("fix_innovation_m", PyArray1::from_iter(py, f.iter().map(|x| x.innovation_m)))?;
    d.set_item("fix_cost", PyArray1::from_iter(py, f.iter().map(|x| x.cost)))?;
    Ok(d)
}
