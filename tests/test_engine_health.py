"""The engine side of issue 18 through the command line and the Python API: a map of another site is refused
(defect 2) unless ``--allow-foreign-map``; a log without WiFi under ``--init none`` is an error (defect 10);
the streaming engine reports stopped inertial sensors and goes on with WiFi (defect 3); a streamed scan that
reads an AP twice is kept (defect 11); a short log aligns in ``locate`` (defect 9)."""

from __future__ import annotations

import gzip
import math
import re

import numpy as np
import pytest

import indoornav
from indoornav import _core
from indoornav.cli import main
from indoornav.io import list_logs


@pytest.fixture(scope="module")
def maps(sample_data, tmp_path_factory):
    work = tmp_path_factory.mktemp("health")
    floor = sorted(list_logs(sample_data / "ilc2020-site2-F2"))
    other = sorted(list_logs(sample_data / "ipin2023-floor0"))
    held, train = floor[-1], floor[:-1]
    own, foreign = work / "own.db", work / "other.db"
    assert main(["survey", *train, "--out", str(own), "--quiet"]) in (0, 1)
    assert main(["survey", *other, "--out", str(foreign), "--quiet"]) in (0, 1)
    return {"work": work, "held": held, "own": own, "foreign": foreign, "other_log": other[0]}


def _one_line(capsys, *needles):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_a_map_of_another_site_is_refused_naming_both(maps, capsys):
    out = maps["work"] / "t.geojson"
    rc = main(["locate", str(maps["foreign"]), maps["held"], "--strategy", "dr+wifi", "--out", str(out)])
    assert rc == 2 and not out.exists()
    line = _one_line(capsys, str(maps["foreign"]), maps["held"], "another site", "--allow-foreign-map")
    # Both sites are named.
    assert indoornav.io.read(maps["held"]).site in line
    assert indoornav.survey.load_site_map(maps["foreign"]).site in line


def test_the_override_runs_with_a_warning(maps, capsys):
    out = maps["work"] / "forced.csv"
    argv = ["locate", str(maps["foreign"]), maps["held"], "--strategy", "dr+wifi", "--init", "truth", "--out", str(out)]
    assert main(argv + ["--allow-foreign-map"]) == 0 and out.exists()
    err = capsys.readouterr().err
    assert re.search(r"warning: .*another site.*--allow-foreign-map", err), err


def test_the_own_map_passes_the_check(maps):
    rec = indoornav.io.read(maps["held"])
    fit = _core.check_site_map(indoornav.survey.load_site_map(maps["own"]), rec)
    assert fit["shared_aps"] > 0.5 * fit["log_aps"] and fit["warnings"] == []
    with pytest.raises(indoornav.ForeignMapError, match="another site"):
        _core.check_site_map(indoornav.survey.load_site_map(maps["foreign"]), rec)
    assert issubclass(indoornav.ForeignMapError, indoornav.InputError)


def _without_wifi(src: str, dest) -> str:
    text = gzip.decompress(open(src, "rb").read()).decode() if src.endswith(".gz") else open(src).read()
    dest.write_text("".join(ln for ln in text.splitlines(True) if "\tTYPE_WIFI\t" not in ln))
    return str(dest)


@pytest.mark.parametrize("init", ["none", "wifi"])
def test_no_wifi_and_a_start_from_nothing_is_an_error(maps, capsys, init):
    log = _without_wifi(maps["held"], maps["work"] / "nowifi.txt")
    out = maps["work"] / f"nowifi-{init}.geojson"
    rc = main(["locate", str(maps["own"]), log, "--strategy", "dr+wifi+mm@dr+wifi", "--init", init, "--out", str(out)])
    assert rc == 2 and not out.exists()
    _one_line(capsys, log, "no WiFi scan")
    # With the known start the walk is dead-reckoned as before.
    known = maps["work"] / f"nowifi-{init}-known.csv"
    assert main(["locate", str(maps["own"]), log, "--strategy", "dr+wifi", "--init", "truth", "--out", str(known)]) == 0


def test_a_two_second_log_aligns_in_locate(maps, capsys):
    text = gzip.decompress(open(maps["held"], "rb").read()).decode()
    start = int(re.search(r"startTime:(\d+)", text).group(1))
    keep = [ln for ln in text.splitlines(True) if ln.startswith("#") or int(ln.split("\t", 1)[0]) - start <= 2000]
    log = maps["work"] / "two.txt"
    log.write_text("".join(keep))
    out = maps["work"] / "two.csv"
    assert main(["locate", "-", str(log), "--strategy", "dr", "--init", "truth", "--out", str(out)]) == 0, capsys.readouterr().err


def _events(rec):
    ev = [(t, 0, v) for t, v in zip(rec.gyro_t_s, rec.gyro_rps)]
    ev += [(t, 1, v) for t, v in zip(rec.accel_t_s, rec.accel_mps2)]
    ev += [(t, 2, v) for t, v in zip(rec.mag_t_s, rec.mag_ut)]
    w = rec.wifi
    for k, t in enumerate(w["scan_t_s"]):
        rows = np.flatnonzero(w["row_scan"] == k)
        ev.append((t, 3, [(rec.bssids[w["row_ap"][i]], float(w["row_rss_dbm"][i])) for i in rows]))
    ev.sort(key=lambda e: (e[0], e[1]))
    return ev


def _push(eng, e):
    t, kind, v = e
    if kind == 0:
        eng.push_gyro(t, *v)
    elif kind == 1:
        eng.push_accel(t, *v)
    elif kind == 2:
        eng.push_mag(t, *v)
    else:
        eng.push_wifi(t, v)


@pytest.fixture(scope="module")
def streaming(maps):
    rec = indoornav.io.read(maps["held"])
    prepared = _core.PreparedMap(indoornav.survey.load_site_map(maps["own"]))
    return rec, prepared


def test_the_streaming_engine_says_when_the_inertial_sensors_stop(streaming):
    rec, prepared = streaming
    pose = _core.truth_start_pose(rec)
    eng = _core.Engine(prepared, "dr+wifi+mm@dr+wifi", start_pose=pose, gyro_os_calibrated=True)
    stop = 12.0
    modes = []
    for e in _events(rec):
        if e[1] != 3 and e[0] >= stop:
            continue
        _push(eng, e)
        est = eng.estimate()
        if est is not None:
            modes.append((e[0], est["mode"], est["conditions"]))
    late = [m for m in modes if m[0] > stop + 5.0]
    assert late and all(m[1] in ("wifi_only", "holding") for m in late), late[-3:]
    assert "inertial_stale" in late[-1][2]
    d = eng.diagnostics()
    assert d["health"]["accel"]["state"] == "stale" and d["health"]["wifi"]["state"] == "healthy"
    out = eng.finish()
    assert any("accelerometer: stopped" in n for n in out["notes"]), out["notes"]
    assert math.isfinite(out["x_m"][-1])


def test_a_streamed_scan_with_a_repeated_bssid_is_kept(streaming):
    rec, prepared = streaming
    pose = _core.truth_start_pose(rec)

    def run(dup):
        eng = _core.Engine(prepared, "dr+wifi+mm@dr+wifi", start_pose=pose, gyro_os_calibrated=True)
        xs = []
        for e in _events(rec):
            if dup and e[1] == 3 and e[2]:
                b, r = e[2][0]
                e = (e[0], 3, e[2] + [(b, r - 5.0)])
            _push(eng, e)
            xs.extend(eng.drain()["x_m"])
        out = eng.finish()
        return xs + list(out["x_m"]), out["diagnostics"]

    clean, dc = run(False)
    dup, dd = run(True)
    assert clean == dup
    # (a repeated AP the map does not know is ignored anyway, and not counted)
    assert 0.5 * len(rec.wifi["scan_t_s"]) < dd["health"]["duplicate_ap_readings"] <= len(rec.wifi["scan_t_s"])
    assert dc["health"]["duplicate_ap_readings"] == 0
    assert "duplicate_ap" not in dd["wifi"]["by_reason"]
