"""The survey residuals the WiFi error model is learned from (docs/algorithms/wifi-error-model.md), on real
data: every survey scan located against the other walks' RPs. Pins the figures the page reports for IPIN
level 0 and site2-F4 (the engine is deterministic; the bounds are for summation order only)."""

from __future__ import annotations

import numpy as np
import pytest

from indoornav import _core, io, survey
from indoornav._core import Config
from indoornav.datasets import discover

pytestmark = pytest.mark.shared_data


def residuals(folder):
    recs = [io.read(w.path, strict=True) for w in discover(folder).walks]
    site = survey.build_site_map(recs, config=Config.default(), localize_aps=False)
    return _core.survey_residuals(site, Config.default(), "wifi", True)


def consecutive_correlation(r) -> float:
    e = np.stack([np.asarray(r["x_m"]) - r["true_x_m"], np.asarray(r["y_m"]) - r["true_y_m"]], axis=1)
    ok = np.asarray(r["accepted"]) & np.isfinite(e).all(axis=1)
    w = np.asarray(r["walk"])
    pair = (w[1:] == w[:-1]) & ok[1:] & ok[:-1]
    a, b = e[1:][pair], e[:-1][pair]
    return float((a * b).sum() / (0.5 * ((a * a).sum() + (b * b).sum())))


@pytest.mark.parametrize(
    "rel, n, accepted, median_m, rho",
    [
        ("ipin2023-floor0", 918, 914, 2.3, 0.63),
        ("ilc2020-sites/data/site2/F4", 406, 182, 12.7, 0.97),
    ],
)
def test_survey_residuals_per_floor(shared_data, rel, n, accepted, median_m, rho):
    folder = shared_data / rel
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    r = residuals(folder)
    e = np.asarray(r["error_m"])
    ok = np.asarray(r["accepted"]) & np.isfinite(e)
    assert len(e) == n and int(ok.sum()) == accepted
    assert float(np.median(e[ok])) == pytest.approx(median_m, abs=0.05)
    assert consecutive_correlation(r) == pytest.approx(rho, abs=0.005)
    # Every accepted residual has its match quality, and a worse best-RP match goes with larger errors.
    rms = np.asarray(r["best_rms_db"])[ok]
    assert np.isfinite(rms).all()
    lo, hi = np.quantile(rms, [0.25, 0.75])
    assert np.quantile(e[ok][rms >= hi], 0.8) > 1.4 * np.quantile(e[ok][rms <= lo], 0.8)
