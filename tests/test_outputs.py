"""Outputs that cannot destroy (issue 18, defects 4 and 5): every output path of every command is checked before
the work starts, with one line per bad path and exit code 2, never a traceback; `survey --out` replaces only a
site map and never one of its inputs; results are written atomically; an empty result is an error, not an
empty file."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from indoornav import strategies as S
from indoornav.cli import main
from indoornav.commands._outputs import is_site_map_file
from indoornav.trajectory import Trajectory


@pytest.fixture(scope="module")
def walks(sample_data):
    logs = sorted((sample_data / "ilc2020-site2-F2").rglob("*.txt.gz"))
    return [str(p) for p in logs]


def one_error_line(capsys, *needles):
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for n in needles:
        assert n in err, err
    return err


def test_survey_never_replaces_one_of_its_inputs(walks, tmp_path, capsys):
    # Defect 4: `survey --out` named one of the survey logs and turned it into an SQLite file.
    log = tmp_path / "walk.txt.gz"
    shutil.copy(walks[0], log)
    before = log.read_bytes()
    assert main(["survey", str(log), walks[1], "--out", str(log), "--quiet"]) == 2
    one_error_line(capsys, f"--out {log}", "is one of the inputs")
    assert log.read_bytes() == before


def test_survey_replaces_a_site_map_but_no_other_file(walks, tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    assert main(["survey", *walks[:2], "--out", str(notes), "--quiet"]) == 2
    one_error_line(capsys, "is not an indoornav site map")
    assert notes.read_text() == "my notes\n"
    site = tmp_path / "site.db"
    assert main(["survey", *walks[:2], "--out", str(site), "--quiet"]) == 0
    assert is_site_map_file(site)
    capsys.readouterr()
    assert main(["survey", *walks[2:4], "--out", str(site), "--quiet"]) == 0, "an existing site map is replaced"
    assert is_site_map_file(site)


def test_an_unwritable_report_stops_survey_before_any_map_is_written(walks, tmp_path, capsys):
    # Defect 5: the report path failed with a traceback, and only after the map was written.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    site = tmp_path / "site.db"
    assert main(["survey", *walks[:2], "--out", str(site), "--report", str(blocker / "r.json"), "--quiet"]) == 2
    one_error_line(capsys, f"--report {blocker / 'r.json'}", f"{blocker} is not a folder")
    assert not site.exists()
    # Every bad path is one line.
    assert main(["survey", *walks[:2], "--out", str(tmp_path), "--report", str(blocker / "r.json"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "--out" in err and "--report" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "args, flag",
    [
        (["map-plot", "{map}", "--out", "{blocker}"], "--out"),
        (["locate", "{map}", "{log}", "--strategy", "dr", "--out", "{dir}/x.csv/"], "--out"),
        (["locate", "{map}", "{log}", "--strategy", "dr", "--out", "{blocker}/t.csv"], "--out"),
        (["calibrate", "{log}", "--json", "{blocker}/c.json"], "--json"),
        (["calibrate", "{log}", "--plot", "{blocker}/c.png"], "--plot"),
        (["fit-steps", "{log}", "--out", "{blocker}"], "--out"),
        (["fit-steps", "{log}", "--out", "{dir}/m", "--json", "{blocker}/f.json"], "--json"),
        (["evaluate", "{dir}/data", "--protocol", "loo", "--strategies", "dr", "--report", "{blocker}"], "--report"),
        (["evaluate", "{dir}/data", "--protocol", "loo", "--strategies", "dr", "--json", "{blocker}/e.json"], "--json"),
    ],
)
def test_every_bad_output_path_is_one_line_before_any_work(walks, tmp_path, capsys, args, flag):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    (tmp_path / "x.csv").mkdir()
    (tmp_path / "data").mkdir()
    for w in walks[:3]:
        shutil.copy(w, tmp_path / "data")
    site = tmp_path / "site.db"
    assert main(["survey", *walks[:3], "--out", str(site), "--quiet"]) == 0
    capsys.readouterr()
    fill = {"map": str(site), "log": walks[3], "blocker": str(blocker), "dir": str(tmp_path)}
    argv = [a.format(**fill) for a in args]
    assert main(argv) == 2
    one_error_line(capsys, f"cannot write {flag} ")
    assert not [p for p in tmp_path.rglob(".*.tmp*")], "no temporary file left behind"


def test_locate_never_writes_over_its_inputs(walks, tmp_path, capsys):
    # A log that happens to end in .csv (the format is read from the content).
    log_csv = tmp_path / "log.csv"
    shutil.copy(walks[0], log_csv)
    before = log_csv.read_bytes()
    assert main(["locate", "-", str(log_csv), "--strategy", "dr", "--out", str(log_csv)]) == 2
    one_error_line(capsys, "is one of the inputs")
    assert log_csv.read_bytes() == before


def _empty(site_map, recording, config, init) -> Trajectory:
    z = np.zeros(0)
    return Trajectory("empty", z, z, z, np.zeros(0, dtype=np.int32), z, np.zeros((0, 2, 2)))


def _broken(site_map, recording, config, init) -> Trajectory:
    raise ZeroDivisionError("a strategy bug")


@pytest.fixture
def odd_strategies():
    saved = dict(S._REGISTRY)
    S.register("empty", _empty, description="returns no epoch", needs_map=False)
    S.register("broken", _broken, description="raises", needs_map=False)
    yield
    S._REGISTRY.clear()
    S._REGISTRY.update(saved)


def test_an_empty_result_is_an_error_and_no_file(walks, tmp_path, capsys, odd_strategies):
    out = tmp_path / "t.csv"
    assert main(["locate", "-", walks[0], "--strategy", "empty", "--out", str(out)]) == 2
    one_error_line(capsys, "gave no position", walks[0])
    assert not out.exists()


def test_a_failed_run_leaves_the_previous_output_as_it_was(walks, tmp_path, capsys, odd_strategies):
    out = tmp_path / "t.geojson"
    assert main(["locate", "-", walks[0], "--strategy", "dr", "--init", "truth", "--out", str(out)]) == 0
    before = out.read_bytes()
    capsys.readouterr()
    for name in ("empty", "broken"):
        assert main(["locate", "-", walks[0], "--strategy", name, "--out", str(out)]) == 2
        one_error_line(capsys)
        assert out.read_bytes() == before, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.geojson"]


def test_no_device_with_a_model_is_an_error_without_json(tmp_path, capsys, sample_data):
    from test_fit_steps import Walk

    d = Walk([(0.0, 0.0), (0.0, 9.0)]).write_canonical(tmp_path / "short")
    j = tmp_path / "m.json"
    assert main(["fit-steps", str(d), "--out", str(tmp_path / "models"), "--json", str(j)]) == 2
    err = capsys.readouterr().err
    assert "not fitted: synthetic phone:" in err and "no device has enough truth segments" in err
    assert not j.exists()


def test_the_checks_themselves():
    from indoornav.commands import _outputs as O

    assert O.file_problem("") == "empty path"
    assert "is a folder" in O.file_problem(".")
    assert O.folder_problem("/proc/self/nope/deeper") is not None
    with pytest.raises(O.OutputPathError) as e:
        O.check(("--a", "x.json", None), ("--b", "x.json", None), ("--c", None, "ignored"))
    assert e.value.problems == ["cannot write --b x.json: it is also the --a output"]
    assert dataclasses.is_dataclass(Trajectory)
