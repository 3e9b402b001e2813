"""The survey's magnetic error model (docs/algorithms/magnetic-matching.md, "The survey's magnetic error
model") on real floors: what the survey's own leave-one-walk-out matches say, and what structure 2 does with
it where they are no better than chance (Microsoft site2/F4). The engine is deterministic; the bounds are
for summation order only."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from indoornav import io, locate, survey
from indoornav._core import Config
from indoornav.datasets import discover

pytestmark = pytest.mark.shared_data

F4 = "ilc2020-sites/data/site2/F4"
# Structure 2 on site2/F4 with `fusion.use_mm_survey_model = false` (the thesis's rule, before the model).
THESIS_S2_F4_MEAN_M = 5.0110


def site_map(folder, leave_out=None):
    walks = [w for w in discover(folder).walks if w.path.name != leave_out]
    recs = [io.read(w.path, strict=True) for w in walks]
    return survey.build_site_map(recs, config=Config.default(), localize_aps=False)


def floor_dir(shared_data, rel):
    folder = shared_data / rel
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    return folder


@pytest.mark.parametrize(
    "rel, matched, tried, median_m, sigma_m, beats",
    [
        ("ipin2023-floor0", 197, 988, 0.22, 0.51, True),
        ("ilc2020-site2-F2", 96, 858, 3.26, 3.11, True),
        (F4, 35, 628, 9.09, 6.00, False),
    ],
)
def test_the_model_per_floor(shared_data, rel, matched, tried, median_m, sigma_m, beats):
    models = survey.magnetic_error_model(site_map(floor_dir(shared_data, rel)))
    assert len(models) == 1
    m = models[0]
    assert (m["matched"], m["tried"]) == (matched, tried)
    assert m["median_error_m"] == pytest.approx(median_m, abs=0.01)
    assert m["sigma_m"] == pytest.approx(sigma_m, abs=0.01)
    assert m["chance_median_error_m"] == pytest.approx(10 / 2**0.5)
    assert m["beats_chance"] is beats


def test_structure_2_does_not_match_where_the_survey_fixes_are_no_better_than_chance(shared_data):
    folder = floor_dir(shared_data, F4)
    held_out = "5dd3a32544333f00067aa5ab.txt.gz"
    site = site_map(folder, leave_out=held_out)
    rec = io.read(folder / "path_data_files" / held_out, strict=True)
    traj = locate(site, rec, "dr+wifi+mm@dr+wifi")
    assert any("magnetic matching was not used" in n for n in traj.notes), traj.notes
    assert "mm" not in traj.fix_source
    # With the thesis's fixed sigma (the model off) the same walk is matched.
    off = Config.from_toml("[fusion]\nuse_mm_survey_model = false\n")
    thesis = locate(site, rec, "dr+wifi+mm@dr+wifi", config=off)
    assert "mm" in thesis.fix_source
    assert not any("magnetic matching was not used" in n for n in thesis.notes)


def test_structure_2_on_site2_f4_with_and_without_the_model(shared_data, tmp_path):
    """Leave one walk out on site2/F4 with a known start: the model takes structure 2 from 5.01 to 4.82 m;
    `dr` (4.72 m) and `dr+wifi` (4.58 m) do not move."""
    folder = floor_dir(shared_data, F4)
    off = tmp_path / "off.toml"
    off.write_text("[fusion]\nuse_mm_survey_model = false\n")
    means = {}
    for tag, extra in (("model", []), ("thesis", ["--config", str(off)])):
        out = tmp_path / f"{tag}.json"
        cmd = [sys.executable, "-m", "indoornav", "evaluate", str(folder), "--protocol", "loo", "--init", "truth"]
        cmd += ["--strategies", "dr,dr+wifi,dr+wifi+mm@dr+wifi", "--jobs", "2", "--json", str(out), "--no-progress"]
        subprocess.run(cmd + extra, check=True, capture_output=True)
        res = json.loads(out.read_text())["strategies"]
        means[tag] = {name: s["overall"]["mean_m"] for name, s in res.items()}
    for tag in means:
        assert means[tag]["dr"] == pytest.approx(4.7171, abs=1e-3)
        assert means[tag]["dr+wifi"] == pytest.approx(4.5814, abs=1e-3)
    assert means["model"]["dr+wifi+mm@dr+wifi"] == pytest.approx(4.8192, abs=1e-3)
    assert means["thesis"]["dr+wifi+mm@dr+wifi"] == pytest.approx(THESIS_S2_F4_MEAN_M, abs=1e-3)
