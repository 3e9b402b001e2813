"""`indoornav info` in strict mode over every file of both shared walking datasets, its counts checked against
an independent count made here with plain Python line splitting."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from indoornav import io as nio
from indoornav.cli import main
from indoornav.config import config_as_dict, load_config

ILC_KEPT = {"TYPE_ACCELEROMETER", "TYPE_GYROSCOPE", "TYPE_MAGNETIC_FIELD", "TYPE_ROTATION_VECTOR",
            "TYPE_GYROSCOPE_UNCALIBRATED", "TYPE_MAGNETIC_FIELD_UNCALIBRATED", "TYPE_WIFI", "TYPE_BEACON",
            "TYPE_BLUE", "TYPE_WAYPOINT"}


def count_ilc(path, stale_s):
    types, fresh, out_of_order, last, stale = Counter(), set(), 0, None, 0
    with open(path, encoding="utf-8") as f:
        for line in f:
            p = line.rstrip("\n").split("\t")
            if p[0].startswith("#") or not line.strip():
                continue
            types[p[1]] += 1
            if p[1] not in ILC_KEPT:
                continue
            t = int(p[0])
            out_of_order += last is not None and t < last
            last = t
            if p[1] == "TYPE_WIFI":
                if t - int(p[6]) > stale_s * 1000:
                    stale += 1
                else:
                    fresh.add((t, p[3].lower()))
    return {"types": types, "scans": len({t for t, _ in fresh}), "rows": len(fresh), "stale": stale,
            "truth": types["TYPE_WAYPOINT"], "out_of_order": out_of_order}


def count_ipin(path):
    types, rows = Counter(), set()
    with open(path, encoding="utf-8") as f:
        for line in f:
            if line.startswith("%") or not line.strip():
                continue
            p = line.rstrip("\n").split(";")
            types[p[0]] += 1
            if p[0] == "WIFI":
                rows.add((p[1], p[-3].lower()))
    return {"types": types, "scans": len({t for t, _ in rows}), "rows": len(rows), "stale": 0,
            "truth": types["POSI"], "out_of_order": 0}


STREAMS = {
    "ilc2020": {"accel_t_s": "TYPE_ACCELEROMETER", "gyro_t_s": "TYPE_GYROSCOPE", "mag_t_s": "TYPE_MAGNETIC_FIELD",
                "orientation_t_s": "TYPE_ROTATION_VECTOR", "gyro_uncal_t_s": "TYPE_GYROSCOPE_UNCALIBRATED",
                "mag_uncal_t_s": "TYPE_MAGNETIC_FIELD_UNCALIBRATED"},
    "ipin": {"accel_t_s": "ACCE", "gyro_t_s": "GYRO", "mag_t_s": "MAGN", "orientation_t_s": "AHRS",
             "pressure_t_s": "PRES"},
}


def test_info_counts_match_an_independent_count(shared_data, capsys):
    ilc = shared_data / "ilc2020-site2-F2"
    ipin = shared_data / "ipin2023-floor0"
    assert main(["info", "--json", str(ilc), str(ipin)]) == 0
    recs = json.loads(capsys.readouterr().out)["recordings"]
    assert len(recs) == 43 + 20
    stale_s = config_as_dict(load_config())["reader"]["wifi_stale_threshold_s"]
    totals = Counter()
    for js in recs:
        rec = nio.read(js["path"])
        want = count_ilc(js["path"], stale_s) if js["format"] == "ilc2020" else count_ipin(js["path"])
        assert dict(rec.stats["records"]) == dict(want["types"]), js["path"]
        for attr, ty in STREAMS[js["format"]].items():
            assert len(getattr(rec, attr)) == want["types"][ty], (js["path"], attr)
        assert js["wifi_scans"] == want["scans"], js["path"]
        assert len(rec.wifi["row_ap"]) == want["rows"], js["path"]
        assert js["stale_wifi"] == want["stale"], js["path"]
        assert js["truth_points"] == want["truth"], js["path"]
        assert js["out_of_order"] == want["out_of_order"], js["path"]
        assert js["skipped"] == {} and js["unknown_types"] == {}
        totals[js["format"] + " scans"] += js["wifi_scans"]
        totals[js["format"] + " truth"] += js["truth_points"]
        totals[js["format"] + " rows"] += want["types"]["TYPE_WIFI" if js["format"] == "ilc2020" else "WIFI"]
    # The datasets' own PROVENANCE figures.
    assert totals["ilc2020 rows"] == 171_153 and totals["ilc2020 truth"] == 308 and totals["ilc2020 scans"] == 599
    assert totals["ipin rows"] == 23_228 and totals["ipin truth"] == 280 and totals["ipin scans"] == 1_396


@pytest.mark.parametrize("dataset", ["ilc2020-site2-F2", "ipin2023-floor0"])
def test_info_table_over_a_whole_dataset(shared_data, capsys, dataset):
    assert main(["info", str(shared_data / dataset)]) == 0
    out = capsys.readouterr().out
    assert f"{43 if dataset.startswith('ilc') else 20} recording(s)" in out


@pytest.mark.shared_data
def test_the_plausibility_checks_leave_every_real_log_as_it_was(shared_data):
    """Issue 18: no real log in the shared data has a sample the plausibility checks drop or flag, and the step
    detector's own defences (implausible samples, capped peaks, swing resets) never act on a real walk."""
    from indoornav import io
    from indoornav.pdr import detect_steps

    logs = io.list_logs(shared_data)
    assert len(logs) >= 400
    for log in logs:
        rec = io.read(log)
        assert rec.stats["plausibility"] == {}, log
        s = detect_steps(rec)["stats"]
        assert (s["implausible_samples"], s["capped_peaks"], s["swing_resets"]) == (0, 0, 0), (log, s)
