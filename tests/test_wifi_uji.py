"""UJIIndoorLoc-layout import and ``indoornav fingerprint-eval`` on the shipped synthetic table.

``tests/data/uji_small.csv`` is made by ``scripts/make_uji_small.py`` (seeded): two buildings with three
floors each, training rows (USERID 1-3) on a 6 m grid, 60 test rows (USERID 0) at random places."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import indoornav
from indoornav import cli, wifi

DATA = Path(__file__).resolve().parent / "data" / "uji_small.csv"
KEYS = {"n", "mean_m", "p50_m", "p75_m", "building_hit", "floor_hit"}


@pytest.fixture(scope="module")
def split(tmp_path_factory) -> tuple[Path, Path]:
    """The shipped table split by USERID into a training and a test file (same header)."""
    d = tmp_path_factory.mktemp("uji")
    lines = DATA.read_text(encoding="ascii").splitlines()
    user = lines[0].split(",").index("USERID")
    train, test = d / "train.csv", d / "test.csv"
    train.write_text("\n".join([lines[0]] + [l for l in lines[1:] if l.split(",")[user] != "0"]) + "\n")
    test.write_text("\n".join([lines[0]] + [l for l in lines[1:] if l.split(",")[user] == "0"]) + "\n")
    return train, test


def test_the_table_reads_as_its_generator_wrote_it():
    t = wifi.read_uji_table(DATA)
    assert len(t) == 384 and len(t.wap_names) == 40
    assert t.rss_dbm.shape == (384, 40)
    assert t.wap_names[0] == "WAP001" and t.wap_names[-1] == "WAP040"
    heard = t.rss_dbm[~np.isnan(t.rss_dbm)]
    assert heard.max() <= -1 and heard.min() >= -100
    # Four WAP columns are never detected, as in the real table.
    assert int(np.all(np.isnan(t.rss_dbm), axis=0).sum()) == 4
    assert set(np.unique(t.building)) == {0, 1} and set(np.unique(t.floor)) == {0, 1, 2}
    assert (t.user_id == 0).sum() == 60
    assert -7700 < t.x_m.min() and t.y_m.min() > 4864000  # projected metres, not degrees
    assert t.line[0] == 2 and np.all(np.diff(t.timestamp) > 0)


def test_fingerprint_eval_hits_buildings_and_floors(split, tmp_path, capsys):
    train, test = split
    out = tmp_path / "eval.json"
    assert cli.main(["fingerprint-eval", str(train), str(test), "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert set(s) == KEYS
    assert s["n"] == 60
    # The synthetic truth: buildings 20 dB apart, floors 15 dB per floor: both classified without error.
    assert s["building_hit"] == 1.0 and s["floor_hit"] >= 0.95
    assert s["mean_m"] < 6.0 and s["p50_m"] <= s["p75_m"]
    printed = capsys.readouterr().out
    assert "building_hit" in printed and "60 of 60" in printed


@pytest.mark.parametrize("method", ["wifi-diff", "wifi-trilat"])
def test_other_single_scan_methods(split, method):
    train, test = split
    r = wifi.fingerprint_eval(train, test, method)
    assert set(r.summary) == KEYS
    assert r.located >= 50 and r.summary["building_hit"] == 1.0
    assert r.summary["mean_m"] < 10.0
    assert sum(r.reasons.values()) == r.rows == 60


def test_profile_method_is_refused_for_tables(split):
    train, test = split
    with pytest.raises(indoornav.StrategyError, match="displacements"):
        wifi.fingerprint_eval(train, test, "wifi-profile")
    assert cli.main(["fingerprint-eval", str(train), str(test), "--method", "wifi"]) == 0


def test_statistics_match_a_hand_computation(split):
    train, test = split
    r = wifi.fingerprint_eval(train, test)
    e = np.sort(r.errors_m)
    # Linear interpolation percentiles (numpy's default), computed by hand.
    def pct(p: float) -> float:
        k = (len(e) - 1) * p / 100.0
        lo = math.floor(k)
        return float(e[lo] + (e[min(lo + 1, len(e) - 1)] - e[lo]) * (k - lo))
    assert r.summary["p75_m"] == pytest.approx(pct(75))
    assert r.summary["p50_m"] == pytest.approx(pct(50))
    assert r.summary["mean_m"] == pytest.approx(float(e.mean()))


def test_read_errors_name_line_and_field(tmp_path):
    header = "WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID,SPACEID,RELATIVEPOSITION,USERID,PHONEID,TIMESTAMP"
    bad = tmp_path / "bad.csv"
    bad.write_text(header + "\n-50,100,1,2,0,0,0,0,0,0,0\n-50,-200,1,2,0,0,0,0,0,0,0\n")
    with pytest.raises(indoornav.ReadError) as ei:
        wifi.read_uji_table(bad)
    assert ei.value.line == 3 and ei.value.field == "WAP002" and ei.value.path == str(bad)
    bad.write_text(header + "\n-50,100,1,2,zero,0,0,0,0,0,0\n")
    with pytest.raises(indoornav.ReadError) as ei:
        wifi.read_uji_table(bad)
    assert ei.value.line == 2 and ei.value.field == "FLOOR"
    bad.write_text("A,B\n1,2\n")
    with pytest.raises(indoornav.ReadError):
        wifi.read_uji_table(bad)
    with pytest.raises(indoornav.ReadError):
        wifi.read_uji_table(tmp_path / "missing.csv")
    # The command prints one line and exits 2.
    assert cli.main(["fingerprint-eval", str(bad), str(bad)]) == 2
