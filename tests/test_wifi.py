"""WiFi positioning through the Python API: equivalence with scikit-learn's KNN, synthetic accuracy,
streaming behaviour and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import indoornav
from indoornav import wifi
from indoornav._core import Config, RadioMap, WifiLocator, locate_dense

FLOOR_DBM = -100.0
THRESHOLD_DBM = -85.0


def synthetic(seed: int, n_aps: int = 30, spacing: float = 2.0, n_queries: int = 200, shadow_db: float = 4.0):
    """APs with the log-distance model (5-1) and shadowing; RPs on a grid; queries at random places.
    RSS below -95 dBm is not heard (NaN)."""
    rng = np.random.default_rng(seed)
    w, h = 60.0, 40.0
    ap_xy = rng.uniform([0, 0], [w, h], size=(n_aps, 2))
    n = rng.uniform(2.5, 3.5, n_aps)
    a = rng.uniform(30, 40, n_aps)

    def rss(xy: np.ndarray) -> np.ndarray:
        d = np.maximum(1.0, np.linalg.norm(xy[:, None, :] - ap_xy[None, :, :], axis=2))
        r = -10 * n * np.log10(d) - a + rng.normal(0, shadow_db, d.shape)
        r = np.minimum(r, -1.0)
        r[r < -95] = np.nan
        return r

    gx, gy = np.meshgrid(np.arange(0, w + 1e-9, spacing), np.arange(0, h + 1e-9, spacing))
    rp_xy = np.column_stack([gx.ravel(), gy.ravel()])
    q_xy = rng.uniform([0, 0], [w, h], size=(n_queries, 2))
    return rp_xy, rss(rp_xy), q_xy, rss(q_xy), ap_xy, n, a


def qc_off() -> Config:
    return Config.from_toml(
        """
        [wifi]
        max_best_rms_db = 0.0
        use_rp_spread_check = false
        use_history_check = false
        average_scans_count = 1
        min_aps_count = 1
        min_rss_dbm = -85.0
        missing_rss_dbm = -100.0
        use_device_offset = false
        """
    )


def sklearn_preprocess(m: np.ndarray) -> np.ndarray:
    """The same preprocessing as the engine: RSS below the threshold dropped, missing at the floor value."""
    out = m.copy()
    out[np.isnan(out) | (out < THRESHOLD_DBM)] = FLOOR_DBM
    return out


def test_single_scan_knn_equals_sklearn_kneighbors_regressor():
    sklearn_neighbors = pytest.importorskip("sklearn.neighbors")
    rp_xy, rp_rss, _, q_rss, *_ = synthetic(1)
    # Every query must keep at least one AP above the threshold, else the engine refuses it (weak_rss).
    keep = np.any(q_rss >= THRESHOLD_DBM, axis=1)
    q_rss = q_rss[keep]
    rmap = RadioMap.from_dense(rp_xy, rp_rss, config=qc_off())
    ours = locate_dense(rmap, q_rss, "wifi", qc_off())
    assert ours["accepted"].all(), set(ours["reason"])
    knn = sklearn_neighbors.KNeighborsRegressor(n_neighbors=4, weights="distance", metric="euclidean", algorithm="brute")
    knn.fit(sklearn_preprocess(rp_rss), rp_xy)
    theirs = knn.predict(sklearn_preprocess(q_rss))
    np.testing.assert_allclose(np.column_stack([ours["x_m"], ours["y_m"]]), theirs, rtol=0, atol=1e-6)


def test_a_scan_identical_to_an_rp_takes_that_rp_position():
    """Our rule: a zero fingerprint distance gives that RP all the weight, so the fix is the RP's position
    exactly. scikit-learn means the same, but computes Euclidean distances as |a|^2 + |b|^2 - 2ab, which for
    identical 30-AP fingerprints around -90 dBm leaves a residue of about 1e-5 dB instead of 0: the neighbour
    then gets a weight of ~1e5 instead of all of it, and its answer moves by up to ~1e-5 m (1.9.1 gives
    4.0000008 for 4.0). It is compared at 1e-3 m, far above that residue and far below any real error."""
    sklearn_neighbors = pytest.importorskip("sklearn.neighbors")
    rp_xy, rp_rss, *_ = synthetic(2, n_queries=1)
    q = rp_rss[[5, 40, 77]]  # queries identical to RPs
    rmap = RadioMap.from_dense(rp_xy, rp_rss, config=qc_off())
    ours = locate_dense(rmap, q, "wifi", qc_off())
    np.testing.assert_array_equal(np.column_stack([ours["x_m"], ours["y_m"]]), rp_xy[[5, 40, 77]])
    knn = sklearn_neighbors.KNeighborsRegressor(n_neighbors=4, weights="distance").fit(sklearn_preprocess(rp_rss), rp_xy)
    theirs = knn.predict(sklearn_preprocess(q))
    np.testing.assert_allclose(theirs, rp_xy[[5, 40, 77]], rtol=0, atol=1e-3)


# Differencing doubles the per-component noise: without a device offset it is a little worse than plain.
@pytest.mark.parametrize("method, limit_m", [("wifi", 4.0), ("wifi-diff", 6.5)])
def test_synthetic_accuracy_with_default_quality_control(method, limit_m):
    rp_xy, rp_rss, q_xy, q_rss, *_ = synthetic(3)
    rmap = RadioMap.from_dense(rp_xy, rp_rss)
    fx = locate_dense(rmap, q_rss, method)
    ok = fx["accepted"]
    assert ok.mean() > 0.9, {r: fx["reason"].count(r) for r in set(fx["reason"])}
    err = np.hypot(fx["x_m"][ok] - q_xy[ok, 0], fx["y_m"][ok] - q_xy[ok, 1])
    assert err.mean() < limit_m, err.mean()
    # The reported sigma is of the size of the error, not orders of magnitude off.
    assert 0.3 < np.median(fx["sigma_m"][ok]) / np.median(err) < 3.0
    # Positions are NaN exactly where there is none.
    assert np.isfinite(fx["x_m"][fx["has_position"]]).all()
    assert np.isnan(fx["x_m"][~fx["has_position"]]).all()


def test_trilateration_after_localizing_the_aps():
    rp_xy, rp_rss, q_xy, q_rss, ap_xy, *_ = synthetic(4)
    rmap = RadioMap.from_dense(rp_xy, rp_rss)
    aps = rmap.localize_aps()
    assert rmap.model_count == sum(f == "ok" for f in aps["flag"]) >= 28
    ok_ap = np.array([f == "ok" for f in aps["flag"]])
    ap_err = np.hypot(aps["x_m"][ok_ap] - ap_xy[ok_ap, 0], aps["y_m"][ok_ap] - ap_xy[ok_ap, 1])
    assert np.median(ap_err) < 1.5, ap_err
    fx = locate_dense(rmap, q_rss, "wifi-trilat")
    ok = fx["accepted"]
    assert ok.mean() > 0.8
    err = np.hypot(fx["x_m"][ok] - q_xy[ok, 0], fx["y_m"][ok] - q_xy[ok, 1])
    assert err.mean() < 6.0, err.mean()
    assert np.all(fx["hdop"][ok] <= 4.0)  # wifi.max_trilat_hdop, level-1 criterion 6


def test_streaming_locator_profile_with_links_and_reasons():
    rp_xy, rp_rss, *_ = synthetic(5, n_queries=1)
    rmap = RadioMap.from_dense(rp_xy, rp_rss)
    rng = np.random.default_rng(9)
    loc = WifiLocator(rmap, "wifi-profile")
    assert loc.method == "wifi-profile"
    path = [(2.0 * i, 4.0 + 2.0 * i, 20.0) for i in range(20)]
    errs = []
    for i, (t, x, y) in enumerate(path):
        # The scan at (x, y): nearest RP's fingerprint plus noise, as a stand-in phone.
        j = int(np.argmin(np.hypot(rp_xy[:, 0] - x, rp_xy[:, 1] - y)))
        row = rp_rss[j] + rng.normal(0, 2.0, rp_rss.shape[1])
        idx = np.flatnonzero(~np.isnan(row))
        links = [(pt, x - px, y - py) for (pt, px, py) in path[max(0, i - 3) : i]]
        f = loc.locate(t, idx.tolist(), row[idx].tolist(), links)
        assert f["reason"] in {"accepted", "history_inconsistent", "rp_spread"}
        assert f["profile_scans"] == min(i, 3)
        if f["accepted"]:
            errs.append(np.hypot(f["x_m"] - x, f["y_m"] - y))
    assert len(errs) >= 15 and np.mean(errs) < 4.0


def test_bad_input_is_a_reason_never_a_crash():
    rp_xy, rp_rss, *_ = synthetic(6, n_queries=1)
    rmap = RadioMap.from_dense(rp_xy, rp_rss)
    good_idx = np.flatnonzero(rp_rss[10] > -80)[:8].tolist()
    good = rp_rss[10, good_idx].tolist()
    for method in wifi.METHODS:
        loc = WifiLocator(rmap, method)
        cases = {
            "no_known_ap": ([-1, 10_000], [-50.0, -60.0]),
            "duplicate_ap": (good_idx + [good_idx[0]], good + [good[0]]),
            "rss_out_of_range": (good_idx, [5.0] + good[1:]),
        }
        for why, (idx, rss) in cases.items():
            f = loc.locate(0.0, idx, rss)
            assert f["reason"] == why and not f["accepted"] and f["x_m"] is None, (method, f)
        f = loc.locate(0.0, good_idx, [-130.0] + good[1:])
        assert f["reason"] == "rss_out_of_range"
        f = loc.locate(0.0, good_idx, [float("nan")] + good[1:])
        assert f["reason"] == "rss_out_of_range"
    one = RadioMap.from_dense(rp_xy[:1], rp_rss[:1])
    f = WifiLocator(one, "wifi").locate(0.0, good_idx, good)
    assert f["reason"] == "radio_map_too_small" and f["x_m"] is None
    with pytest.raises(indoornav.StrategyError):
        WifiLocator(rmap, "wifi-nonsense")
    with pytest.raises(ValueError):
        WifiLocator(rmap, "wifi").locate(0.0, [1, 2], [-50.0])
    with pytest.raises(indoornav.InputError):
        RadioMap.from_dense(rp_xy[:2], np.array([[10.0, np.nan], [-50.0, -60.0]]))
    with pytest.raises(ValueError):
        RadioMap.from_dense(rp_xy[:3], rp_rss[:2])


def test_ap_fit_helpers():
    rng = np.random.default_rng(7)
    x, y = rng.uniform(0, 40, 400), rng.uniform(0, 30, 400)
    d = np.maximum(1, np.hypot(x - 15, y - 12))
    r = -10 * 2.8 * np.log10(d) - 36 + rng.normal(0, 3, x.size)
    fit = wifi.localize(x, y, r)
    assert fit.ok and fit.error_to(15, 12) < 1.0
    assert abs(fit.n - 2.8) < 0.3 and abs(fit.a_db - 36) < 2.0
    assert fit.mahalanobis_to(15, 12) < wifi.ellipse_scale(0.99)
    np.testing.assert_allclose(fit.cov, fit.cov.T)
    pred = wifi.predict_rss_dbm(fit, np.array([15.0, 25.0]), np.array([22.0, 12.0]))
    assert pred.shape == (2,) and np.all(pred < -36)
    assert abs(wifi.STANDARD_ELLIPSE_PROBABILITY - 0.3935) < 1e-4
    few = wifi.localize(x[:3], y[:3], r[:3])
    assert few.flag == "too_few_observations" and np.isnan(few.x_m)
    assert indoornav._core.ap_importance_db([-60.0], 2, -100.0) == pytest.approx(20.0)
