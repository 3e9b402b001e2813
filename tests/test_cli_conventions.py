"""One convention across the commands: ``--json [FILE|-]`` with nothing else on stdout when the JSON goes
there, ``--no-progress`` (alias ``--quiet``), ``--lenient`` wherever logs are read, examples in every
``--help``, and the floor plan of a site map found from any folder."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
from pathlib import Path

import pytest

import eval_doubles as D
from indoornav import strategies as S
from indoornav.cli import COMMANDS, build_parser, main

ILC = "ilc2020-site2-F2/data/site2/F2/path_data_files"
IPIN_DIR = "ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"


@pytest.fixture(scope="module")
def ilc_logs(sample_data):
    return [str(p) for p in sorted((sample_data / ILC).glob("*.txt.gz"))]


@pytest.fixture(scope="module")
def small_map(ilc_logs, tmp_path_factory):
    out = tmp_path_factory.mktemp("map") / "site.db"
    assert main(["survey", *ilc_logs[:3], "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture
def doubles():
    saved = dict(S._REGISTRY)
    S._REGISTRY.clear()
    S.register("fake", D.truth_plus_noise, label="T", description="truth plus seeded noise", needs_map=False)
    yield
    S._REGISTRY.clear()
    S._REGISTRY.update(saved)


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


@pytest.mark.parametrize("name", COMMANDS)
def test_every_help_ends_with_an_example(name):
    text = _subparsers()[name].format_help()
    assert "examples:\n  indoornav " + name in text, text


def test_the_progress_and_lenient_flags_are_the_same_everywhere():
    subs = _subparsers()
    for name in ("survey", "evaluate"):
        action = next(a for a in subs[name]._actions if "--no-progress" in a.option_strings)
        assert action.option_strings == ["--no-progress", "--quiet"] and action.dest == "no_progress", name
    for name in ("info", "calibrate", "fit-steps", "survey", "locate", "evaluate"):
        assert any("--lenient" in a.option_strings for a in subs[name]._actions), name


def _stdout_json(capsys) -> dict:
    out = capsys.readouterr().out
    return json.loads(out)  # fails on anything but one JSON document


def test_json_to_stdout_is_clean_in_every_command(sample_data, ilc_logs, small_map, tmp_path, capsys, doubles):
    ipin = sorted((sample_data / IPIN_DIR).glob("*.txt.gz"))
    assert main(["info", str(ipin[0]), "--json", "-"]) == 0
    assert len(_stdout_json(capsys)["recordings"]) == 1
    assert main(["info", "--json", str(ipin[0])]) == 0  # the bare flag before the path, as before
    assert len(_stdout_json(capsys)["recordings"]) == 1
    assert main(["map-info", str(small_map), "--json", "-"]) == 0
    assert _stdout_json(capsys)["mag_rps"] > 0
    assert main(["map-info", str(small_map), "--json"]) == 0
    assert _stdout_json(capsys)["mag_rps"] > 0
    assert main(["calibrate", str(ipin[0]), "--json", "-"]) == 0
    assert len(_stdout_json(capsys)["walks"]) == 1
    assert main(["fit-steps", *map(str, ipin[:2]), "--out", str(tmp_path / "m"), "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["models"] and "device" in captured.err  # the table went to stderr
    data = tmp_path / "data" / "F1" / "path_data_files"
    for name in ("w", "v"):
        D.write_ilc_log(data / f"{name}.txt", waypoints=((0, 0, 0), (4, 4, 0), (8, 4, 4)))
    args = ["evaluate", str(tmp_path / "data"), "--protocol", "loo", "--strategies", "fake", "--no-progress"]
    assert main([*args, "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["strategies"]["fake"] and "fake" in captured.err
    assert not (Path.cwd() / "-").exists()  # '-' is stdout, never a file of that name
    log = data / "w.txt"
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(tmp_path / "t.csv"), "--json", "-"]) == 0
    s = _stdout_json(capsys)
    assert s["epochs"] > 0 and s["errors"]["n"] == 3 and s["out"].endswith("t.csv")
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(tmp_path / "u.csv"),
                 "--json", str(tmp_path / "s.json")]) == 0  # fmt: skip
    assert json.loads((tmp_path / "s.json").read_text())["epochs"] == s["epochs"]


def test_lenient_reads_a_damaged_log_where_strict_stops(tmp_path, capsys, doubles):
    log = D.write_ilc_log(tmp_path / "F1" / "path_data_files" / "w.txt", waypoints=((0, 0, 0), (4, 4, 0), (8, 4, 4)))
    lines = log.read_text().splitlines()
    lines.insert(5, "1574135869970\tTYPE_ACCELEROMETER\tnot-a-number\t0.2\t9.8\t3")
    log.write_text("\n".join(lines) + "\n")
    out = tmp_path / "t.csv"
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "w.txt:6" in err and err.count("\n") == 1
    assert main(["locate", "-", str(log), "--strategy", "fake", "--out", str(out), "--lenient"]) == 0
    assert out.exists()
    assert main(["info", str(log)]) == 2
    assert main(["info", str(log), "--lenient", "--json", "-"]) == 0
    capsys.readouterr()


def test_survey_progress_flags(ilc_logs, tmp_path, capsys):
    for flag in ("--no-progress", "--quiet"):
        assert main(["survey", *ilc_logs[:2], "--out", str(tmp_path / "a.db"), flag]) == 0
        assert "[" not in capsys.readouterr().err
    assert main(["survey", *ilc_logs[:2], "--out", str(tmp_path / "a.db")]) == 0
    err = capsys.readouterr().err
    assert "survey [" in err and "2/2 walks" in err


def test_the_floor_plan_is_found_from_any_folder_and_moves_with_the_map(ilc_logs, sample_data, tmp_path, monkeypatch):
    from indoornav.mapplots import find_floor_image
    from indoornav.survey import load_site_map

    # A copy of the floor (plan and walks) so it can be moved; the survey runs in yet another folder.
    floor = tmp_path / "site" / "F2"
    shutil.copytree(sample_data / "ilc2020-site2-F2/data/site2/F2", floor)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    logs = [str(floor / "path_data_files" / Path(p).name) for p in ilc_logs[:2]]
    db = tmp_path / "site" / "maps" / "site.db"
    db.parent.mkdir()
    assert main(["survey", *logs, "--out", str(db), "--no-progress"]) == 0
    with sqlite3.connect(db) as conn:
        stored = conn.execute("SELECT image_path FROM floor_plan").fetchone()[0]
    assert stored == os.path.join("..", "F2", "floor_image.png")
    monkeypatch.chdir(tmp_path)
    assert Path(load_site_map(db).floor_plan["image_path"]) == (floor / "floor_image.png").resolve()
    # Move the map and the floor together: the plan is still found.
    shutil.move(str(tmp_path / "site"), str(tmp_path / "moved"))
    site = load_site_map(tmp_path / "moved" / "maps" / "site.db")
    assert find_floor_image(site) == (tmp_path / "moved" / "F2" / "floor_image.png").resolve()


def test_a_map_written_before_relative_plan_paths_still_opens(ilc_logs, sample_data, tmp_path, monkeypatch):
    from indoornav.mapplots import find_floor_image
    from indoornav.survey import load_site_map

    db = tmp_path / "old.db"
    assert main(["survey", *ilc_logs[:2], "--out", str(db), "--no-progress"]) == 0
    # An older map stored the path relative to the folder the survey ran in (here: the repository).
    with sqlite3.connect(db) as conn:
        conn.execute("UPDATE floor_plan SET image_path = ?", (f"data/{ILC.rsplit('/', 1)[0]}/floor_image.png",))
    monkeypatch.chdir(tmp_path)
    site = load_site_map(db)
    assert site.floor_plan["image_path"].startswith("data/")
    found = find_floor_image(site)  # found next to the survey walks
    assert found is not None and found.resolve() == (sample_data / ILC).parent.joinpath("floor_image.png").resolve()
