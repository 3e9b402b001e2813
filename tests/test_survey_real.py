"""Site maps from the real survey walks of the shared data: regression figures of the walk-survey labelling,
the RP and AP counts, the quality report, and an exact round trip of a real map through the file."""

from __future__ import annotations

import numpy as np
import pytest

from indoornav import io
from indoornav.survey import build_site_map, load_site_map, map_statistics, save_site_map


def _build(folder):
    reports: list = []
    site = build_site_map(io.list_logs(folder), reports=reports)
    return site, reports


@pytest.fixture(scope="module")
def ilc(shared_data):
    return _build(shared_data / "ilc2020-site2-F2")


@pytest.fixture(scope="module")
def ipin(shared_data):
    return _build(shared_data / "ipin2023-floor0")


def _links(reports, key):
    return np.concatenate([r["labelling"]["links"][key] for r in reports])


def test_ilc_site_map_from_all_43_walks(ilc, tmp_path):
    site, reports = ilc
    assert len(site.walks) == 43 and site.floors == [1]
    assert site.floor_plan is not None and site.floor_plan["image_path"].endswith("floor_image.png")
    # Figures measured when this test was written (docs/algorithms/survey.md), with some slack for changes
    # in the attitude and step modules upstream.
    assert 15_000 <= site.mag_rp_count <= 18_000
    assert 540 <= site.wifi_rp_count <= 620
    assert 1_800 <= site.ap_count <= 2_100
    resid = np.array([r["labelling_residual_rms_m"] for r in reports])
    assert np.all(np.isfinite(resid)) and np.median(resid) < 2.5 and resid.max() < 5.0
    link = _links(reports, "residual_m")
    assert len(link) == 265 and np.median(link) < 2.0
    # Every survey RP lies on the floor plan.
    mag = site.mag
    fp = site.floor_plan
    assert np.all((mag["x_m"] >= fp["x_min_m"]) & (mag["x_m"] <= fp["x_min_m"] + fp["width_m"]))
    assert np.all((mag["y_m"] >= fp["y_min_m"]) & (mag["y_m"] <= fp["y_min_m"] + fp["height_m"]))
    # Magnetic RPs: at most 0.1 m apart along every path, field values physical.
    for p in range(len(mag["path_start"])):
        s = mag["s_m"][mag["path"] == p]
        assert np.all(np.diff(s) >= 0) and np.diff(s).max() <= 0.1 + 1e-9
    assert 10.0 < mag["b_ut"].min() and mag["b_ut"].max() < 150.0
    flags = map_statistics(site, quality=False)["aps_by_flag"]
    assert flags.get("ok", 0) > 800 and set(flags) <= {"ok", "too_few_observations", "degenerate_geometry", "not_converged"}
    # A real map round-trips exactly.
    p = tmp_path / "ilc.db"
    save_site_map(site, p)
    assert load_site_map(p) == site


def test_ipin_site_map_from_all_20_walks(ipin):
    site, reports = ipin
    assert len(site.walks) == 20 and site.floors == [0]
    assert site.frame["origin_lat_deg"] is not None
    assert 18_000 <= site.mag_rp_count <= 22_500
    assert 850 <= site.wifi_rp_count <= 1_000
    assert 150 <= site.ap_count <= 177
    resid = np.array([r["labelling_residual_rms_m"] for r in reports])
    assert np.median(resid) < 1.6 and resid.max() < 5.0
    modes = _links(reports, "mode")
    # Trial 01 turns back at a landmark: those links close on themselves and are adjusted as traverses.
    assert set(modes) <= {"similarity", "traverse", "time"} and (modes == "similarity").mean() > 0.85
    ratio = _links(reports, "pdr_path_length_m") / np.maximum(_links(reports, "truth_distance_m"), 1e-9)
    straight = (modes == "similarity") & (_links(reports, "truth_distance_m") > 2.0)
    assert 0.85 < np.median(ratio[straight]) < 1.15


def test_quality_report_on_real_maps(ilc, ipin):
    for site, _ in (ilc, ipin):
        q = map_statistics(site)["survey_quality"]
        f = q["floors"][0]
        assert 9.9 < f["mag_rps_per_m"] < 12.0
        assert 0.0 < f["mag_coverage_ratio"] < 1.0 and f["thin_cells"] < f["cells_in_hull"]
        assert q["aps_per_scan"]["min"] >= 1
        m = q["magnetic"]
        assert m["windows"] > 1000 and 0.05 < m["distinctive_ratio"] < 0.8
