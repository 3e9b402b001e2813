"""Floors (issue 17): the map protocol, floor_hit and the IPIN score, the floor from WiFi inside a building map,
and the multi-floor IPIN walk against a building map of the other shared IPIN walks (real data; skips without it).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from indoornav import _core, datasets, io, survey
from indoornav.evaluate import ProtocolError, evaluate, to_json

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import floor_wifi_coverage  # noqa: E402

IPIN_LOGS = "01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"
# Trial 52 against the building map of the other 32 shared IPIN walks, --init none (measured 2026-12-20;
# pf moved on purpose 2026-12-21, mean 3.585 -> 3.223, IPIN score 4.670 -> 3.706, by the WiFi likelihood
# at the site's scale and the injection's reference read as a particle reads a scan; the tempering of scans
# that disagree with the cloud leaves both within 0.01 m; docs/algorithms/cold-start.md). Moved again
# 2026-12-21, mean 3.223 -> 3.305, IPIN score 3.706 -> 3.994: the survey's compass is now read against the
# steps' own raw heading, so the IPIN building map has a compass and pf's start headings come from it
# (docs/algorithms/cold-start.md, "The site's compass"); structure 2 does not move.
H_MEAN_M = 4.986
H_IPIN_SCORE_M = 7.770
PF_MEAN_M = 3.305
PF_IPIN_SCORE_M = 3.994


def _walks(root: Path) -> datasets.Dataset:
    return datasets.discover(root)


@pytest.fixture(scope="module")
def sample_map(tmp_path_factory, sample_data):
    """A map of the shipped IPIN level-0 sample without its first walk, and that walk."""
    ds = _walks(sample_data / "ipin2023-floor0")
    test, train = ds.walks[0], ds.walks[1:]
    path = tmp_path_factory.mktemp("floors") / "site.db"
    survey.save_site_map(survey.build_site_map([w.path for w in train]), path)
    return path, dataclasses.replace(ds, walks=(test,)), ds


def test_protocol_map_positions_every_walk_against_the_given_map(sample_map):
    path, one, _ = sample_map
    ev = evaluate(one, "map", ["dr+wifi"], init="none", site_map_path=str(path), progress=False)
    r = to_json(ev)
    o = r["strategies"]["dr+wifi"]["overall"]
    assert r["protocol"] == "map" and len(ev.folds) == 1 and ev.folds[0].train == ()
    assert o["n"] > 0 and o["floor_hit"] == 1.0
    # One floor: the IPIN score is the p75 itself.
    assert o["ipin_score_m"] == pytest.approx(o["p75_m"])
    assert r["truth_floors"] == [0]


def test_a_walk_read_away_from_its_georeference_is_scored_in_the_map_frame(sample_map, tmp_path, capsys):
    """Copied out of its dataset, an IPIN log has no `.cal` and takes its first landmark as the origin (about
    23 m from the map's); the map protocol and `locate` re-express its truth in the map's frame, so the run
    and its errors are those of the log read in place."""
    path, one, _ = sample_map
    moved = tmp_path / "moved" / one.walks[0].path.name
    moved.parent.mkdir()
    moved.write_bytes(one.walks[0].path.read_bytes())
    in_place, away = io.read(one.walks[0].path), io.read(moved)
    assert "first POSI landmark" in away.frame["description"] and "calib_mapa" in in_place.frame["description"]
    site_map = survey.load_site_map(path)
    back, shift = _core.express_in_map_frame(site_map, away)
    assert shift is not None and 10.0 < np.hypot(*shift) < 40.0
    np.testing.assert_allclose(back.truth_xy_m, in_place.truth_xy_m, atol=1e-3)
    assert back.frame == in_place.frame
    # Already in the map's frame: the very recording back, no shift.
    assert _core.express_in_map_frame(site_map, in_place)[1] is None
    runs = [
        to_json(evaluate(ds, "map", ["dr+wifi"], init="truth", site_map_path=str(path), progress=False))
        for ds in (one, datasets.discover(moved.parent))
    ]
    a, b = (r["strategies"]["dr+wifi"]["overall"] for r in runs)
    assert a["n"] == b["n"] > 0 and b["mean_m"] == pytest.approx(a["mean_m"], abs=1e-6)
    # locate says what it did, and the run is the one of the log read in place.
    from indoornav.cli import main

    errors = []
    for log in (one.walks[0].path, moved):
        out = tmp_path / f"{len(errors)}.json"
        assert main(["locate", str(path), str(log), "--strategy", "dr+wifi", "--init", "truth", "--out",
                     str(tmp_path / f"{len(errors)}.csv"), "--json", str(out)]) == 0
        errors.append(json.loads(out.read_text())["errors"])
    assert "re-expressed in the map's frame" in capsys.readouterr().err
    assert errors[1]["n"] == errors[0]["n"] and errors[1]["mean_m"] == pytest.approx(errors[0]["mean_m"], abs=1e-6)


def test_protocol_map_refuses_a_survey_walk_and_a_missing_map(sample_map, tmp_path):
    path, _, ds = sample_map
    inside = dataclasses.replace(ds, walks=(ds.walks[1],))
    with pytest.raises(ProtocolError, match="survey walks of the given site map"):
        evaluate(inside, "map", ["dr+wifi"], init="none", site_map_path=str(path), progress=False)
    with pytest.raises(ProtocolError, match="--map SITE.db"):
        evaluate(inside, "map", ["dr+wifi"], init="none", progress=False)
    with pytest.raises(ProtocolError, match="goes with --protocol map"):
        evaluate(inside, "loo", ["dr+wifi"], init="none", site_map_path=str(path), progress=False)
    with pytest.raises(ProtocolError, match="no such file"):
        evaluate(inside, "map", ["dr+wifi"], init="none", site_map_path=str(tmp_path / "none.db"), progress=False)


def test_the_survey_floor_check_on_a_one_floor_map_finds_that_floor(sample_map):
    path, _, _ = sample_map
    checks = _core.survey_floor_check(survey.load_site_map(path))
    assert len(checks) == 3
    assert all(c["floor"] == 0 and c["walk_floor"] == 0 and c["scan_hits"] == c["scans"] > 0 for c in checks)


# --- real data: the IPIN building (levels 0 and -2) --------------------------------------------------------


@pytest.fixture(scope="module")
def ipin_building(shared_data, tmp_path_factory):
    l0 = shared_data / "ipin2023-floor0" / IPIN_LOGS
    l2 = shared_data / "ipin2023-floor-2-and-multifloor" / IPIN_LOGS
    survey_logs = sorted(l0.glob("*.txt")) + sorted(p for p in l2.glob("*.txt") if "Trial52_" not in p.name)
    path = tmp_path_factory.mktemp("ipin") / "building.db"
    survey.save_site_map(survey.build_site_map(survey_logs), path)
    multi = tmp_path_factory.mktemp("t52")
    (multi / "t52.txt").symlink_to(l2 / "IPIN2023_T3_TrainingTrial52_repetition01.txt")
    return path, multi


def test_the_floor_from_wifi_inside_the_ipin_building_map(ipin_building):
    checks = _core.survey_floor_check(survey.load_site_map(ipin_building[0]))
    by_floor = {f: [c for c in checks if c["floor"] == f] for f in (0, -2)}
    assert [len(v) for v in by_floor.values()] == [20, 12]
    scans = sum(c["scans"] for c in checks)
    # Measured (scripts/floors_from_wifi.py --buildings ipin): 1277 scans, single scans 99.6 % right, the
    # tracker and the walk vote 100 %.
    assert scans == 1277
    assert sum(c["scan_hits"] for c in checks) / scans == pytest.approx(0.9961, abs=2e-3)
    assert all(c["tracked_hits"] == c["scans"] and c["walk_floor"] == c["floor"] for c in checks)


def test_the_multi_floor_walk_against_the_building_map(ipin_building):
    path, multi = ipin_building
    ev = evaluate(
        datasets.discover(multi),
        "map",
        ["dr+wifi+mm@dr+wifi", "pf"],
        init="none",
        site_map_path=str(path),
        progress=False,
    )
    r = to_json(ev)
    assert r["truth_floors"] == [-2, 0]
    h, pf = (r["strategies"][n]["overall"] for n in ("dr+wifi+mm@dr+wifi", "pf"))
    # Measured 2026-12-20: the barometer finds the four changes (0 -> -2 -> 0 -> -2 -> 0); the floor shown
    # while a change is under way puts every landmark at the foot and head of the stairs on the right floor.
    assert h["n"] == pf["n"] == 12
    assert h["floor_hit"] == 1.0 and pf["floor_hit"] == 1.0
    # Structure 2: the IPIN score is its p75 (no floor penalty), 7.8 m.
    assert h["ipin_score_m"] == pytest.approx(h["p75_m"])
    assert h["mean_m"] == pytest.approx(H_MEAN_M, abs=0.01)
    assert h["ipin_score_m"] == pytest.approx(H_IPIN_SCORE_M, abs=0.01)
    # pf: on level -2 the walk is where the survey never went (the nearest level -2 RP is 36-42 m from its
    # landmarks): the RPs right above speak for the particles there, and no particles are injected there or
    # while the barometer says the walker is between floors. IPIN score 3.7 m (the bound: 5 m).
    assert pf["mean_m"] == pytest.approx(PF_MEAN_M, abs=0.01)
    assert pf["ipin_score_m"] == pytest.approx(PF_IPIN_SCORE_M, abs=0.01)
    assert pf["ipin_score_m"] <= 5.0


def test_the_barometer_alone_finds_the_four_floor_changes_of_the_multi_floor_walk(shared_data):
    log = shared_data / "ipin2023-floor-2-and-multifloor" / IPIN_LOGS / "IPIN2023_T3_TrainingTrial52_repetition01.txt"
    track = _core.baro_floor_changes(io.read(log))
    changes = track["changes"]
    assert len(track["t_s"]) == len(track["altitude_m"]) > 2000
    # 0 -> -2 -> 0 -> -2 -> 0: levels 0 and -2 are 5.5-6.3 m apart.
    assert [c["altitude_change_m"] > 0 for c in changes] == [False, True, False, True]
    assert all(5.0 < abs(c["altitude_change_m"]) < 7.0 for c in changes)
    # Each between the last landmark on the old floor and the first on the new (docs/algorithms/barometer.md),
    # confirmed after it ended.
    landmarks = [(60.4, 88.2), (116.7, 145.7), (156.6, 184.6), (215.5, 245.4)]
    for c, (a, b) in zip(changes, landmarks):
        assert a < c["start_t_s"] < c["end_t_s"] < b
        assert c["end_t_s"] < c["confirmed_t_s"] < c["end_t_s"] + 15.0
        assert c["kind"] == "stairs" and c["steps_count"] > 20


# --- real data: the Microsoft site2 building (F1-F4) -----------------------------------------------------

# Every 47th walk of site2 leave one walk out, pf --init none (measured 2026-12-20; the mean moved on
# purpose 2026-12-21, 5.848 -> 5.291, by the WiFi likelihood at the site's scale, as PF_MEAN_M above, and
# the tempering of scans that disagree with the cloud: 5.179 without it).
SITE2_SAMPLE_N = 22
SITE2_SAMPLE_FLOOR_HIT = 1.0
SITE2_SAMPLE_MEAN_M = 5.291

SITE2_FLOORS = (
    "ilc2020-sites/data/site2/F1",
    "ilc2020-site2-F2/data/site2/F2",
    "ilc2020-sites/data/site2/F3",
    "ilc2020-sites/data/site2/F4",
)


def test_the_floor_from_wifi_inside_the_site2_building_map(shared_data):
    logs = [p for rel in SITE2_FLOORS for p in sorted((shared_data / rel / "path_data_files").iterdir())]
    site = survey.build_site_map(logs)
    checks = _core.survey_floor_check(site)
    assert len(checks) == 188
    # Measured (scripts/floors_from_wifi.py --buildings site2): tracked share of scans on the right floor per
    # floor (0-3 = F1-F4), and the walk votes. The thinly surveyed upper floors are where WiFi alone fails.
    tracked = {}
    for f in (0, 1, 2, 3):
        cs = [c for c in checks if c["floor"] == f]
        tracked[f] = sum(c["tracked_hits"] for c in cs) / sum(c["scans"] for c in cs)
    assert tracked == pytest.approx({0: 0.985, 1: 0.909, 2: 0.842, 3: 0.586}, abs=2e-3)
    assert sum(c["walk_floor"] == c["floor"] for c in checks) == 177
    # Where it fails (scripts/floor_wifi_coverage.py --buildings site2): the best-RP rule by the distance from
    # the scan to the nearest RP of its own floor in another walk. Within 6 m of the floor's other survey
    # scans 97 % or more are right, on every floor; F4's misses are the scans its other walks never came near.
    rows = {r["floor"]: r for r in floor_wifi_coverage.rows_of("site2", floor_wifi_coverage.scan_checks(site))}
    f4 = [(b["scans"], b["hit"]) for b in rows[3]["bins"]]
    assert [n for n, _ in f4] == [133, 47, 169, 57]
    assert [h for _, h in f4] == pytest.approx([0.985, 0.681, 0.533, 0.140], abs=1e-3)
    near = rows["all"]["bins"][0]
    assert near["scans"] == 1916 and near["hit"] == pytest.approx(0.980, abs=1e-3)
    assert all(r["bins"][0]["hit"] >= 0.97 for r in rows.values())
    # And the rule knows when it is unsure: scans whose best floor beats the second by over 2 dB are right
    # on every floor (98 % on F4), the errors sit in the scans with a margin under 1 dB.
    sure = [(b["scans"], b["hit"]) for b in (rows[3]["margin_bins"][2], rows["all"]["margin_bins"][2])]
    assert [n for n, _ in sure] == [155, 1794]
    assert [h for _, h in sure] == pytest.approx([0.981, 0.997], abs=1e-3)
    unsure = rows["all"]["margin_bins"][0]
    assert unsure["scans"] == 422 and unsure["hit"] == pytest.approx(0.472, abs=1e-3)


def test_pf_from_nothing_in_the_site2_building_leave_one_walk_out(shared_data, tmp_path):
    # The building as one folder of its four floors, every 47th walk (4 walks, one per floor's stretch of the
    # sorted ids), each against the map of the 187 others: the pinned sample of the every-4th-walk run of the
    # closing note.
    for rel in SITE2_FLOORS:
        floor = tmp_path / Path(rel).name / "path_data_files"
        floor.mkdir(parents=True)
        for p in (shared_data / rel / "path_data_files").iterdir():
            (floor / p.name).symlink_to(p)
        for extra in ("floor_info.json", "floor_image.png", "geojson_map.json"):
            (floor.parent / extra).symlink_to(shared_data / rel / extra)
    ev = evaluate(datasets.discover(tmp_path), "loo", ["pf"], init="none", test_every=47, progress=False)
    o = to_json(ev)["strategies"]["pf"]["overall"]
    assert len(ev.walks) == 4 and len(to_json(ev)["truth_floors"]) >= 3  # walks of several floors
    assert o["n"] == SITE2_SAMPLE_N
    assert o["floor_hit"] == pytest.approx(SITE2_SAMPLE_FLOOR_HIT, abs=1e-3)
    assert o["mean_m"] == pytest.approx(SITE2_SAMPLE_MEAN_M, abs=0.01)


def test_the_uji_tables_of_a_site_map_hold_its_rps_and_hold_out_every_nth_walk(sample_map, tmp_path):
    from indoornav import wifi

    site = survey.load_site_map(sample_map[0])
    train, test = tmp_path / "train.csv", tmp_path / "test.csv"
    counts = wifi.write_uji_tables([site, site], train, test, test_every=3)
    w = site.wifi
    rps = len(w["walk"])
    held_out = int(sum(int(k) % 3 == 2 for k in w["walk"]))
    assert held_out > 0
    assert counts == {"train_rows": 2 * (rps - held_out), "test_rows": 2 * held_out, "waps": len(site.aps["bssid"])}
    tr, te = wifi.read_uji_table(train), wifi.read_uji_table(test)
    assert sorted(set(te.user_id.tolist())) == sorted({int(k) for k in w["walk"] if int(k) % 3 == 2})
    assert not set(te.user_id.tolist()) & set(tr.user_id.tolist())
    assert sorted(set(tr.building.tolist())) == [0, 1]
    # The first RP of the first training walk, WAP by WAP, in whole dBm.
    first = next(rp for rp in range(rps) if int(w["walk"][rp]) % 3 != 2)
    expect = np.full(len(site.aps["bssid"]), np.nan)
    rows = w["row_rp"] == first
    expect[w["row_ap"][rows]] = np.round(w["row_rss_dbm"][rows])
    np.testing.assert_array_equal(tr.rss_dbm[0], expect)
    assert (tr.x_m[0], tr.y_m[0], tr.floor[0]) == pytest.approx((w["x_m"][first], w["y_m"][first], w["floor"][first]), abs=1e-3)
    with pytest.raises(ValueError, match="test_every"):
        wifi.write_uji_tables([site], tmp_path / "a.csv", tmp_path / "b.csv", test_every=1)
    assert not (tmp_path / "a.csv").exists()


def test_single_scans_of_the_ipin_building_in_the_uji_layout(ipin_building, tmp_path):
    """fingerprint-eval on a UJIIndoorLoc-layout table made from the building map: every 4th survey walk's
    scans against the others' (scripts/uji_from_buildings.py does the same for every shared building)."""
    from indoornav import wifi

    site = survey.load_site_map(ipin_building[0])
    counts = wifi.write_uji_tables([site], tmp_path / "train.csv", tmp_path / "test.csv", test_every=4)
    res = wifi.fingerprint_eval(tmp_path / "train.csv", tmp_path / "test.csv", "wifi")
    assert counts == {"train_rows": 858, "test_rows": 419, "waps": 192}
    # Measured 2026-12-20: 416 of 419 rows located, every one on the right floor; mean 3.289 m, p75 4.292 m.
    assert res.located == 416
    assert res.summary["building_hit"] == 1.0
    assert res.summary["floor_hit"] == 1.0
    assert res.summary["mean_m"] == pytest.approx(3.289, abs=1e-3)
    assert res.summary["p75_m"] == pytest.approx(4.292, abs=1e-3)
