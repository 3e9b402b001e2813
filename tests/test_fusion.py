"""The fusion engine from Python (indoornav.locate): the strategy table, errors, streaming == batch on a real
walk, bad input through the streaming API, and a regression figure on the real sample in data/."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import indoornav
from indoornav import io, strategies
from indoornav.locate import Engine, PreparedMap

REPO = Path(__file__).resolve().parents[1]
ILC = REPO / "data" / "ilc2020-site2-F2" / "data" / "site2" / "F2" / "path_data_files"

DESIGN_TABLE = {
    "dr": "A",
    "wifi": "B",
    "wifi-diff": "B",
    "wifi-profile": "B",
    "wifi-trilat": "B",
    "dr+wifi": "C",
    "mm": "D",
    "mm@wifi": "E",
    "mm@dr+wifi": "F",
    "dr+wifi+mm@wifi": "G",
    "dr+wifi+mm@dr+wifi": "H",
    "dr+mm1": "ch. 4",
    "dr+mm2": "ch. 4",
    "dr+mm3": "ch. 4",
    "pf": "S3",
}


def test_every_strategy_of_the_design_table_is_registered():
    names = [s[0] for s in indoornav.locate.strategies()]
    assert {n: label for n, label, _ in indoornav.locate.strategies()} == DESIGN_TABLE
    assert set(names) <= set(strategies.known())
    assert "outside_map" in indoornav.locate.condition_names()


def test_unknown_strategy_and_init_are_typed_errors():
    prepared = PreparedMap(None)
    rec = io.read(sorted(ILC.glob("*.gz"))[0])
    with pytest.raises(indoornav.StrategyError, match="dr\\+wifi\\+mm@dr\\+wifi"):
        indoornav.locate(prepared, rec, "dr+magic")
    with pytest.raises(indoornav.StrategyError, match="truth, none"):
        indoornav.locate(prepared, rec, "dr", init="gps")
    # A WiFi strategy on a map without WiFi reference points says so.
    with pytest.raises(indoornav.InsufficientDataError, match="WiFi reference points"):
        indoornav.locate(prepared, rec, "dr+wifi")


@pytest.fixture(scope="module")
def ilc():
    """The sample's walks, a site map surveyed from all but the last one, and that one to position."""
    logs = sorted(ILC.glob("*.gz"))
    recs = [io.read(p) for p in logs]
    test = recs[-1]
    site = indoornav.survey.build_site_map(recs[:-1])
    return site, indoornav.locate.prepare(site), test


def truth_errors(traj, rec) -> np.ndarray:
    """Errors at the truth points after the first, the estimate interpolated in time (held at the ends)."""
    t = rec.truth_t_s[1:]
    x = np.interp(t, traj.t_s, traj.x_m)
    y = np.interp(t, traj.t_s, traj.y_m)
    return np.hypot(x - rec.truth_xy_m[1:, 0], y - rec.truth_xy_m[1:, 1])


def test_structure_2_on_a_held_out_real_walk(ilc):
    site, prepared, rec = ilc
    h = indoornav.locate(prepared, rec, "dr+wifi+mm@dr+wifi")
    h.validate()
    d = h.diagnostics
    assert d["start"] == "known_pose" and d["steps"] > 20
    # Every fix offered is in the trajectory with its outcome.
    assert len(h.fix_t_s) == d["wifi"]["attempts"] + d["mm"]["attempts"]
    assert set(h.fix_source) <= {"wifi", "mm"}
    assert d["wifi"]["used"] > 0 and d["mm"]["used"] > 0
    assert all(r for r in h.fix_reason)
    # Regression figure (measured 2026-12-13 on this walk; see docs/algorithms/fusion.md).
    e = truth_errors(h, rec)
    assert np.all(np.isfinite(e)) and e.mean() < 6.0, e
    # The same map object serves another strategy; the map given as a SiteMap gives the same result.
    again = indoornav.locate(site, rec, "dr+wifi+mm@dr+wifi")
    assert np.array_equal(again.x_m, h.x_m)


def test_wifi_start_uses_no_truth(ilc):
    _, prepared, rec = ilc
    traj = indoornav.locate(prepared, rec, "dr+wifi", init="wifi")
    traj.validate()
    d = traj.diagnostics
    assert d["start"] in ("wifi", "")  # started from WiFi, or never (then WiFi alone), never from the truth
    assert d["start"] != "known_pose"
    assert len(traj) > 0


def _events(rec):
    ev = []
    for t, v in zip(rec.gyro_t_s, rec.gyro_rps):
        ev.append((t, 0, v))
    for t, v in zip(rec.accel_t_s, rec.accel_mps2):
        ev.append((t, 1, v))
    for t, v in zip(rec.mag_t_s, rec.mag_ut):
        ev.append((t, 2, v))
    w = rec.wifi
    for k, t in enumerate(w["scan_t_s"]):
        rows = np.flatnonzero(w["row_scan"] == k)
        ev.append((t, 3, [(rec.bssids[w["row_ap"][i]], float(w["row_rss_dbm"][i])) for i in rows]))
    ev.sort(key=lambda e: (e[0], e[1]))
    return ev


def _push(engine, e):
    t, kind, v = e
    if kind == 0:
        engine.push_gyro(t, *v)
    elif kind == 1:
        engine.push_accel(t, *v)
    elif kind == 2:
        engine.push_mag(t, *v)
    else:
        engine.push_wifi(t, v)


def test_streaming_equals_batch_on_a_real_walk(ilc):
    _, prepared, rec = ilc
    batch = indoornav.locate(prepared, rec, "dr+wifi+mm@dr+wifi")
    pose = indoornav._core.truth_start_pose(rec)
    eng = Engine(prepared, "dr+wifi+mm@dr+wifi", start_pose=pose, gyro_os_calibrated=len(rec.gyro_uncal_t_s) > 0)
    xs, next_read, reads = [], 0.0, 0
    for e in _events(rec):
        _push(eng, e)
        if e[0] >= next_read:  # an app reading the estimate at 2 Hz
            next_read = e[0] + 0.5
            est = eng.estimate()
            if est is not None:
                reads += 1
                assert math.isfinite(est["x_m"]) and est["mode"] in ("tracking", "dead_reckoning", "fixes_only")
            xs.extend(eng.drain()["x_m"])
    out = eng.finish()
    xs.extend(out["x_m"])
    assert reads > 2 * (rec.duration_s - 5) * 0.9 - 10
    assert np.array_equal(np.asarray(xs), batch.x_m)
    with pytest.raises(indoornav.InputError, match="finished"):
        eng.push_gyro(0.0, 0.0, 0.0, 0.0)


def test_bad_input_through_the_streaming_api(ilc):
    _, prepared, rec = ilc
    pose = indoornav._core.truth_start_pose(rec)
    eng = Engine(prepared, "dr+wifi+mm@dr+wifi", start_pose=pose, gyro_os_calibrated=len(rec.gyro_uncal_t_s) > 0)
    with pytest.raises(indoornav.InputError, match="WiFi scan"):
        eng.push_wifi(1.0, [("aa:bb", "loud")])
    events = _events(rec)
    for e in events:
        if e[1] == 2 and 3.0 < e[0] < 8.0:
            eng.push_mag(e[0], 3000.0, 3000.0, 3000.0)  # saturated
        elif e[1] == 3:
            # Unknown APs only: the scan locates nothing, the engine keeps going on DR.
            eng.push_wifi(e[0], [("00:00:00:00:00:0%d" % k, -60.0) for k in range(5)])
        else:
            _push(eng, e)
    eng.push_gyro(float("nan"), 0.0, 0.0, 0.0)
    eng.push_gyro(events[0][0], 0.0, 0.0, 0.0)  # far too late
    d = eng.diagnostics()
    assert d["mag_saturated"] > 50
    assert d["invalid_time_events"] == 1 and d["late_events"] == 1
    assert d["wifi"]["used"] == 0
    out = eng.finish()
    assert np.all(np.isfinite(out["x_m"])) and len(out["x_m"]) > d["steps"]
    assert any("saturated" in n for n in out["notes"])
