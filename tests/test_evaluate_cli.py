"""`indoornav evaluate` and `indoornav locate` end to end: the real recordings with test-double strategies."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

import eval_doubles as D
from indoornav import strategies as S
from indoornav import datasets
from indoornav.cli import main
from indoornav.evaluate import evaluate, to_json
from indoornav.trajectory import CSV_COLUMNS
from indoornav.evaluate import table_csv

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO / "docs" / "schemas" / "evaluate.schema.json"


@pytest.fixture
def doubles(monkeypatch):
    """Only the test doubles are plugged in (so ``all`` means them); logs are read by the real readers."""
    saved = dict(S._REGISTRY)
    S._REGISTRY.clear()
    S.register("fake", D.truth_plus_noise, label="T", description="truth plus seeded noise", needs_map=False)
    S.register("offset", D.truth_offset, label="O", description="truth shifted by (3, 4) m", needs_map=False)
    S.register("flaky", D.fails_on_some, description="fails on some walks", needs_map=False)
    S.register("buggy", D.raises_bug, description="raises a ZeroDivisionError", needs_map=False)
    S.register("needs-map", D.map_user, description="uses a site map", needs_map=True)
    yield
    S._REGISTRY.clear()
    S._REGISTRY.update(saved)


def validate(result: dict) -> None:
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema (pip install .[test]) validates the JSON")
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(result)


@pytest.mark.shared_data
def test_evaluate_ipin_folds_end_to_end(shared_data, doubles, tmp_path, capsys):
    out_json = tmp_path / "out.json"
    rc = main(
        [
            "evaluate",
            str(shared_data / "ipin2023-floor0"),
            "--protocol",
            "folds",
            "--strategies",
            "fake,flaky",
            "--json",
            str(out_json),
            "--jobs",
            "2",
        ]
    )
    cap = capsys.readouterr()
    assert rc == 1  # flaky fails on the five repetition-02 walks
    result = json.loads(out_json.read_text())
    validate(result)
    assert (result["dataset"], result["protocol"], result["init"]) == ("ipin2023-floor0", "folds", "truth")
    fake = result["strategies"]["fake"]
    assert len(fake["per_walk"]) == 20 and fake["failed_walks"] == []
    # 280 POSI landmarks (PROVENANCE.md) less the 60 the 20 start poses are made of (--init truth: the first
    # point and the 8 m heading chord, the 2nd or 3rd point); coverage counts the scored points only.
    assert fake["overall"]["n"] == 220 and fake["overall"]["coverage"] == 1.0
    assert set(fake["per_device"]) == {"samsung SM-A520F", "samsung SM-G930F"}
    assert 0.5 < fake["overall"]["mean_m"] < 3.0  # truth + N(0, 1.5^2) per axis
    # One in four WiFi fixes of the double is 20 m off: share_over_10m = 0.25 exactly.
    assert fake["fixes"]["wifi"]["share_over_10m"] == pytest.approx(0.25)
    assert fake["fixes"]["wifi"]["rejected"] == fake["fixes"]["wifi"]["n"] // 4
    flaky = result["strategies"]["flaky"]
    assert flaky["failed_walks"] == [f"IPIN2023_T3_TrainingTrial0{t}_repetition02" for t in range(1, 6)]
    assert {f["reason"] for f in result["failures"]} == {
        f"IPIN2023_T3_TrainingTrial0{t}_repetition02.txt: deliberate failure of the test double" for t in range(1, 6)
    }
    # Failed walks' truth points count as not covered.
    n_rep2 = sum(w["n_truth"] for w in flaky["per_walk"] if "repetition02" in w["walk"])
    assert flaky["overall"]["coverage"] == pytest.approx((220 - n_rep2) / 220)
    # The table on stdout and in the report folder; failures on stderr; no traceback.
    assert "| group | statistic | fake (T) | flaky |" in cap.out
    assert "failed: flaky on IPIN2023_T3_TrainingTrial01_repetition02" in cap.err
    assert "Traceback" not in cap.err


def test_evaluate_the_shipped_sample_end_to_end(sample_data, doubles, tmp_path, capsys):
    """The real sample in data/ (IPIN 2023 trial 01, four repetitions on two phones, gzip) with the doubles:
    the table, the JSON and the report."""
    out_json, report = tmp_path / "out.json", tmp_path / "report"
    rc = main(["evaluate", str(sample_data / "ipin2023-floor0"), "--protocol", "folds", "--strategies",
               "fake,flaky,offset", "--json", str(out_json), "--report", str(report), "--jobs", "2"])  # fmt: skip
    cap = capsys.readouterr()
    assert rc == 1
    result = json.loads(out_json.read_text())
    validate(result)
    assert [f["name"] for f in result["folds"]] == ["rep01", "rep02", "rep03", "rep04"]
    assert result["devices"] == ["samsung SM-A520F", "samsung SM-G930F"]
    assert result["strategies"]["offset"]["overall"]["p75_m"] == pytest.approx(5.0)
    assert result["strategies"]["flaky"]["failed_walks"] == ["IPIN2023_T3_TrainingTrial01_repetition02"]
    assert "| group | statistic | fake (T) | flaky | offset (O) |" in cap.out
    assert (report / "table.md").read_text() == cap.out
    assert (report / "table.csv").read_text().startswith("group,statistic,fake (T),flaky,offset (O)\n")
    page = (report / "index.html").read_text()
    assert '<table id="summary">' in page and "deliberate failure of the test double" in page
    assert page.count("data:image/png;base64,") == 1 + 4  # the CDF and one figure per walk
    assert (report / "cdf.png").stat().st_size > 1000
    assert json.loads((report / "evaluate.json").read_text())["strategies"].keys() == result["strategies"].keys()


@pytest.mark.shared_data
def test_table_layout_like_thesis_5_2(shared_data, doubles, tmp_path, monkeypatch):
    # ``all`` includes the strategy that needs a map; the test's map builder stands in for the real survey
    # to keep this fast.
    monkeypatch.setattr(S, "build_map", D.recording_map_builder)
    out = tmp_path / "t.json"
    rc = main(
        ["evaluate", str(shared_data / "ipin2023-floor0"), "--protocol", "cross-device", "--strategies", "all",
         "--json", str(out), "--no-progress"]
    )  # fmt: skip
    assert rc == 1  # all = every plugged-in double that can run (with a map builder: needs-map too), failing ones too
    rows = list(csv.reader(io.StringIO(table_csv(json.loads(out.read_text())))))
    assert rows[0] == ["group", "statistic", "fake (T)", "offset (O)", "flaky", "buggy", "needs-map"]
    groups = [r[0] for r in rows[1:]]
    assert groups == ["samsung SM-A520F"] * 4 + ["samsung SM-G930F"] * 4 + ["Overall"] * 5 + ["General"] * 4
    assert [r[1] for r in rows[1:5]] == ["Mean", "RMS", "p75", "p80"]
    # The offset double is exactly 5 m off at every truth point.
    offset = [r[3] for r in rows[1:]]
    assert offset[:4] == ["5.000"] * 4 and offset[12] == "1.0000"
    buggy = [r[5] for r in rows[1:]]
    assert buggy[12] == "0.0000" and buggy[0] == ""  # never covered, no statistic


@pytest.mark.shared_data
def test_cross_device_reports_each_direction_and_the_worse(shared_data, doubles, tmp_path):
    out = tmp_path / "cd.json"
    assert main(["evaluate", str(shared_data / "ipin2023-floor0"), "--protocol", "cross-device", "--strategies",
                 "fake,offset", "--json", str(out), "--no-progress", "--init", "wifi"]) == 0  # fmt: skip
    result = json.loads(out.read_text())
    validate(result)
    cd = result["strategies"]["fake"]["cross_device"]
    assert [(d["train_device"], d["test_device"]) for d in cd["directions"]] == [
        ("samsung SM-A520F", "samsung SM-G930F"),
        ("samsung SM-G930F", "samsung SM-A520F"),
    ]
    assert cd["worse"]["rms_m"] == max(d["rms_m"] for d in cd["directions"])
    assert sum(d["n"] for d in cd["directions"]) == result["strategies"]["fake"]["overall"]["n"]
    # The old name of the start from nothing is an alias: the strategy is told `none`.
    assert all(w["notes"] == ["init none"] for w in result["strategies"]["fake"]["per_walk"])
    assert result["strategies"]["fake"]["overall"]["n"] == 280  # --init wifi: every landmark is scored
    off = result["strategies"]["offset"]
    assert off["overall"]["mean_m"] == pytest.approx(5.0) and off["general"]["rms_m"] == pytest.approx(5.0)


@pytest.mark.shared_data
def test_jobs_do_not_change_the_result(shared_data, doubles, tmp_path):
    outs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}.json"
        assert main(["evaluate", str(shared_data / "ilc2020-site2-F2"), "--protocol", "loo", "--strategies",
                     "fake", "--json", str(out), "--jobs", jobs, "--no-progress"]) == 0  # fmt: skip
        r = json.loads(out.read_text())
        for k in ("jobs", "elapsed_s"):
            r.pop(k)
        for s in r["strategies"].values():
            s.pop("runtime_s")
            for w in s["per_walk"]:
                w.pop("elapsed_s")
        outs.append(r)
    assert outs[0] == outs[1]
    # 308 waypoints (PROVENANCE.md), less the 115 the 43 start poses are made of (first point + 8 m chord)
    assert outs[0]["strategies"]["fake"]["overall"]["n"] == 308 - 115


def test_walks_without_truth_are_listed_not_failed(tmp_path, doubles, capsys):
    fp = tmp_path / "F1" / "path_data_files"
    D.write_ilc_log(fp / "a.txt", waypoints=((0, 0, 0), (10, 10, 0), (20, 10, 10)))
    D.write_ilc_log(fp / "b.txt", waypoints=((0, 5, 5), (8, 5, 10)))  # never 8 m from its start
    D.write_ilc_log(fp / "empty.txt", waypoints=())
    out = tmp_path / "o.json"
    rc = main(["evaluate", str(tmp_path), "--protocol", "loo", "--strategies", "offset", "--json", str(out)])
    err = capsys.readouterr().err
    assert rc == 0
    result = json.loads(out.read_text())
    validate(result)
    assert result["walks_without_truth"] == ["empty"]
    entry = next(w for w in result["strategies"]["offset"]["per_walk"] if w["walk"] == "empty")
    assert entry["no_truth"] and entry["n"] == 0 and entry["coverage"] == 0.0 and entry["mean_m"] is None
    # a: the start pose is its first point and the chord to the second (10 m away); b: only its first point
    assert result["strategies"]["offset"]["overall"]["n"] == 1 + 1
    assert "not scored (no truth points): empty" in err


def test_buggy_strategy_is_reported_and_the_run_goes_on(tmp_path, doubles, capsys):
    fp = tmp_path / "F1" / "path_data_files"
    for k in range(3):
        D.write_ilc_log(fp / f"w{k}.txt", waypoints=((0, k, 0), (5, k + 5, 0)))
    out = tmp_path / "o.json"
    rc = main(["evaluate", str(tmp_path), "--protocol", "loo", "--strategies", "buggy,offset", "--json", str(out)])
    err = capsys.readouterr().err
    assert rc == 1
    result = json.loads(out.read_text())
    assert [f["reason"] for f in result["failures"]] == ["ZeroDivisionError: division by zero inside a buggy strategy"] * 3
    assert result["strategies"]["offset"]["overall"]["n"] == 3
    assert "Traceback" not in err and err.count("failed: buggy") == 3


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--strategies", "nope"], "unknown strategy 'nope'; known strategies: fake, offset,"),
        (["--strategies", "fake", "--jobs", "-1"], "--jobs"),
    ],
)
def test_expected_errors_are_one_line(tmp_path, doubles, capsys, argv, message):
    for k in range(2):
        D.write_ilc_log(tmp_path / "F1" / "path_data_files" / f"w{k}.txt")
    rc = main(["evaluate", str(tmp_path), "--protocol", "loo"] + argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_no_logs_and_inapplicable_protocol_are_errors(tmp_path, doubles, capsys):
    assert main(["evaluate", str(tmp_path), "--protocol", "loo", "--strategies", "fake"]) == 2
    assert "no logs found" in capsys.readouterr().err
    D.write_ilc_log(tmp_path / "F1" / "path_data_files" / "w.txt")
    D.write_ilc_log(tmp_path / "F1" / "path_data_files" / "v.txt")
    assert main(["evaluate", str(tmp_path), "--protocol", "folds", "--strategies", "fake"]) == 2
    assert "use --protocol loo" in capsys.readouterr().err
    # The map protocol needs its map, the map goes with that protocol only, and --test-every counts from 1.
    assert main(["evaluate", str(tmp_path), "--protocol", "map", "--strategies", "fake"]) == 2
    assert "give it with --map SITE.db" in capsys.readouterr().err
    site = tmp_path / "site.db"
    site.write_bytes(b"")
    assert main(["evaluate", str(tmp_path), "--protocol", "loo", "--map", str(site), "--strategies", "fake"]) == 2
    assert "goes with --protocol map" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path), "--protocol", "loo", "--test-every", "0", "--strategies", "fake"]) == 2
    assert "--test-every must be 1 or more" in capsys.readouterr().err


def test_test_every_runs_every_nth_test_walk_with_its_folds_map(tmp_path, doubles):
    for name in ("a", "b", "c", "d", "e"):
        D.write_ilc_log(tmp_path / "F1" / "path_data_files" / f"{name}.txt")
    ds = datasets.discover(tmp_path)
    ev = evaluate(ds, "loo", ["fake"], test_every=2, progress=False)
    assert [w.walk.id for w in ev.walks] == ["a", "c", "e"]
    assert [f.name for f in ev.folds] == ["loo:a", "loo:c", "loo:e"]
    assert all(len(f.train) == 4 for f in ev.folds)
    assert to_json(ev)["test_every"] == 2


# --- locate ------------------------------------------------------------------------------------------------


def test_locate_writes_csv_and_geojson(tmp_path, doubles, capsys):
    log = D.write_ilc_log(tmp_path / "w.txt", waypoints=((0, 0, 0), (4, 4, 0), (8, 4, 4)))
    args = ["locate", "-", str(log), "--strategy", "offset", "--init", "truth", "--out", str(tmp_path / "t.csv")]
    assert main(args) == 0
    assert "at 2 of 2 truth points: mean 5.00 m" in capsys.readouterr().err  # the given start is not scored
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert CSV_COLUMNS[:3] == ("kind", "t_s", "unix_time_s") and CSV_COLUMNS[-1] == "cov_nn_m2"
    # The Microsoft log's header gives its start: every row has its absolute time.
    assert float(rows[1]["unix_time_s"]) - float(rows[0]["unix_time_s"]) == pytest.approx(1.0, abs=1e-6)
    assert float(rows[0]["x_m"]) == pytest.approx(3.0) and float(rows[0]["y_m"]) == pytest.approx(4.0)
    assert len(rows) == 9  # 1 Hz over 8 s with the truth times (all on the grid here)

    # GeoJSON is WGS84: the floor's geojson_map.json next to the log places the plan frame on the globe.
    D.write_ilc_floor_geojson(tmp_path, lon0_deg=120.0, lat0_deg=30.0)
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(tmp_path / "t.geojson")]) == 0
    g = json.loads((tmp_path / "t.geojson").read_text())
    assert g["type"] == "FeatureCollection" and g["indoornav"]["georef"]["kind"] == "ilc-plan"
    track = g["features"][0]
    assert track["geometry"]["type"] == "LineString" and len(track["geometry"]["coordinates"]) == 9
    fixes = [f for f in g["features"] if f["properties"]["kind"] == "fix"]
    assert len(fixes) == 8 and {f["properties"]["source"] for f in fixes} == {"wifi"}
    lonlat = np.array(track["geometry"]["coordinates"], dtype=float)
    assert np.all(np.isfinite(lonlat))
    # A few metres from the box's south-west corner: 1e-4 deg is about 10 m.
    assert np.all(np.abs(lonlat - [120.0, 30.0]) < 2e-4), lonlat


def test_locate_errors(tmp_path, doubles, capsys):
    log = D.write_ilc_log(tmp_path / "w.txt")
    assert main(["locate", "-", str(log), "--strategy", "needs-map", "--out", str(tmp_path / "t.csv")]) == 2
    assert "needs a site map" in capsys.readouterr().err
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(tmp_path / "t.kml")]) == 2
    assert ".csv or .geojson" in capsys.readouterr().err
    assert main(["locate", "-", str(log), "--strategy", "flaky", "--out", str(tmp_path / "t.csv")]) == 0
    assert main(["locate", "-", str(log), "--strategy", "buggy", "--out", str(tmp_path / "t.csv")]) == 2
    assert "ZeroDivisionError" in capsys.readouterr().err


def test_unwritable_outputs_are_one_line_errors(tmp_path, doubles, capsys):
    log = D.write_ilc_log(tmp_path / "F1" / "path_data_files" / "w.txt")
    D.write_ilc_log(tmp_path / "F1" / "path_data_files" / "v.txt")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["evaluate", str(tmp_path / "F1"), "--protocol", "loo", "--strategies", "fake", "--no-progress",
                 "--json", str(blocker / "out.json")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "cannot write" in err and "Traceback" not in err
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(blocker / "t.csv")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_a_lambda_runner_with_jobs_is_a_clear_error(tmp_path, doubles):
    for k in range(2):
        D.write_ilc_log(tmp_path / "F1" / "path_data_files" / f"w{k}.txt")
    S.register("lambda", lambda m, r, c, i: D.truth_offset(m, r, c, i), description="not picklable", needs_map=False)
    from indoornav.datasets import discover
    from indoornav.evaluate import evaluate

    with pytest.raises(S.StrategyError, match="module-level function"):
        evaluate(discover(tmp_path), "loo", ["lambda"], jobs=2, progress=False)


def test_a_non_finite_trajectory_is_a_failure_not_a_number(tmp_path, doubles):
    for k in range(2):
        D.write_ilc_log(tmp_path / "F1" / "path_data_files" / f"w{k}.txt", waypoints=((0, 0, 0), (4, 4, 0)))
    S.register("nan", D.returns_nan, description="returns NaN positions", needs_map=False)
    out = tmp_path / "o.json"
    assert main(["evaluate", str(tmp_path), "--protocol", "loo", "--strategies", "nan", "--json", str(out)]) == 1
    result = json.loads(out.read_text())
    assert {f["reason"] for f in result["failures"]} == {
        "strategy 'nan' returned an invalid trajectory: trajectory offset: non-finite positions"
    }
    assert result["strategies"]["nan"]["overall"]["n"] == 0 and result["strategies"]["nan"]["overall"]["mean_m"] is None
