"""The Python API a newcomer meets first: indoornav.locate and indoornav.pdr are plain typed functions (the
modules stay importable), a bad strategy is a clear error, and a trajectory goes to CSV, GeoJSON and pandas."""

from __future__ import annotations

import csv
import inspect
import sys
import typing

import numpy as np
import pytest

import indoornav
from indoornav import StrategyError, io
from indoornav.trajectory import CSV_COLUMNS, Trajectory

IPIN_DIR = "ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"


@pytest.fixture(scope="module")
def ipin_walk(sample_data):
    return io.read(sorted((sample_data / IPIN_DIR).glob("*.txt.gz"))[0])


def test_locate_and_pdr_are_typed_functions_and_their_modules_stay_importable():
    for func in (indoornav.locate, indoornav.pdr):
        assert inspect.isfunction(func), func
        hints = typing.get_type_hints(func)
        assert "return" in hints and "recording" in hints
    assert typing.get_type_hints(indoornav.locate)["return"] is Trajectory
    from indoornav.locate import Engine, prepare, strategies  # the module, by name
    from indoornav.pdr import detect_steps

    assert callable(prepare) and callable(detect_steps) and Engine is not None
    assert len(strategies()) >= 14
    # Code written for the callable modules keeps working at run time.
    assert indoornav.locate.strategies() == strategies()  # type: ignore[attr-defined]
    assert indoornav.pdr.detect_steps is detect_steps  # type: ignore[attr-defined]
    from indoornav import strategies as S

    assert S.locate_module is sys.modules["indoornav.locate"]


@pytest.mark.parametrize("bad", [42, None, ["dr"], b"dr"])
def test_a_strategy_that_is_not_a_name_is_a_clear_error(ipin_walk, bad):
    with pytest.raises(StrategyError, match=r"strategy must be a strategy name \(str\).*known: dr"):
        indoornav.locate(None, ipin_walk, bad)


def test_an_unknown_strategy_name_lists_the_known_ones(ipin_walk):
    with pytest.raises(StrategyError, match="dr\\+wifi"):
        indoornav.locate(None, ipin_walk, "dr+magic")


def test_to_dataframe_matches_the_csv(ipin_walk, tmp_path):
    pd = pytest.importorskip("pandas")
    traj = indoornav.locate(None, ipin_walk, "dr")
    df = traj.to_dataframe()
    assert isinstance(df, pd.DataFrame) and tuple(df.columns) == CSV_COLUMNS and len(df) == len(traj)
    traj.to_csv(tmp_path / "t.csv")
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    assert [r["kind"] for r in rows] == list(df["kind"])
    assert set(df["kind"]) <= {"start", "step", "wifi", "mm"} and df["kind"].iloc[0] == "start"
    for col in ("t_s", "unix_time_s", "x_m", "y_m", "cov_nn_m2"):
        want = np.array([float(r[col]) if r[col] else np.nan for r in rows])
        np.testing.assert_allclose(df[col].to_numpy(), want, rtol=0, atol=1e-9, equal_nan=True)
    # The IPIN log's absolute start is known: unix time is its start plus t_s.
    assert np.all(np.isfinite(df["unix_time_s"])) and df["unix_time_s"].iloc[0] > 1.5e9


def test_to_dataframe_without_pandas_says_how_to_get_it(ipin_walk, monkeypatch):
    traj = indoornav.locate(None, ipin_walk, "dr")
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match="pip install pandas"):
        traj.to_dataframe()


def test_the_writers_are_public(ipin_walk, tmp_path):
    from indoornav.export import to_geojson, write_csv, write_geojson
    from indoornav.geo import georef_for

    traj = indoornav.locate(None, ipin_walk, "dr")
    write_csv(traj, tmp_path / "a.csv")
    assert (tmp_path / "a.csv").read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    g = georef_for(None, ipin_walk)
    write_geojson(traj, tmp_path / "a.geojson", g)
    assert to_geojson(traj, g)["features"][0]["geometry"]["type"] == "LineString"
