"""The site-map file from Python: exact round trip, atomic writes, clear errors for foreign, corrupt and
newer-version files; map statistics and the map-info / map-plot commands."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import indoornav
from indoornav import cli
from indoornav.survey import SurveyBuilder, load_site_map, map_statistics, save_site_map, schema_version

from test_survey_synth import APS, Walk, read

RECT = [(2.0, 3.0), (2.0, 11.0), (14.0, 11.0), (14.0, 3.0), (2.0, 3.0)]


def build_map(tmp_path: Path, walks=(RECT, [(14.0, 3.0), (30.0, 3.0), (30.0, 20.0)])):
    b = SurveyBuilder()
    for i, corners in enumerate(walks):
        w = Walk(corners)
        rec = read(w.write_canonical(tmp_path / f"walk{i}"))
        mt, mf = w.mag_features()
        b.add_walk_with_inputs(rec, w.step_t, w.step_heading + 0.5, None, mt, mf)
    return b.finish(localize_aps=False)


@pytest.fixture()
def site(tmp_path):
    return build_map(tmp_path)


def test_a_map_round_trips_exactly(tmp_path, site):
    p = tmp_path / "site.db"
    save_site_map(site, p)
    back = load_site_map(p)
    assert back == site
    for k, v in site.mag.items():
        np.testing.assert_array_equal(back.mag[k], v)
    for k, v in site.wifi.items():
        np.testing.assert_array_equal(back.wifi[k], v)
    assert back.aps["bssid"] == site.aps["bssid"] and set(site.aps["bssid"]) == set(APS)
    assert back.config_toml == site.config_toml and back.software_version == indoornav.__version__
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".tmp"] == []


def test_a_failing_progress_callback_cancels_and_leaves_no_file(tmp_path, site):
    p = tmp_path / "site.db"
    calls = []

    def stop(fraction):
        calls.append(fraction)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        save_site_map(site, p, progress=stop)
    assert calls and not p.exists()
    assert list(tmp_path.glob(".site.db.*")) == []
    # An existing map survives a cancelled overwrite.
    save_site_map(site, p)
    with pytest.raises(KeyboardInterrupt):
        save_site_map(site, p, progress=stop)
    assert load_site_map(p) == site


def test_foreign_corrupt_and_newer_files_are_clear_errors(tmp_path, site):
    text = tmp_path / "notes.db"
    text.write_text("just text\n")
    with pytest.raises(indoornav.ReadError) as e:
        load_site_map(text)
    assert "not an indoornav site map" in str(e.value) and e.value.path == str(text)

    other = tmp_path / "other.db"
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE t (x)")
    with pytest.raises(indoornav.ReadError, match="not an indoornav site map"):
        load_site_map(other)

    newer = tmp_path / "newer.db"
    save_site_map(site, newer)
    with sqlite3.connect(newer) as c:
        c.execute(f"PRAGMA user_version = {schema_version() + 1}")
    with pytest.raises(indoornav.ReadError) as e:
        load_site_map(newer)
    msg = str(e.value)
    assert f"version {schema_version() + 1}" in msg and f"version {schema_version()}" in msg

    damaged = tmp_path / "damaged.db"
    save_site_map(site, damaged)
    with sqlite3.connect(damaged) as c:
        c.execute("DROP TABLE wifi_rss")
    with pytest.raises(indoornav.ReadError, match="corrupt"):
        load_site_map(damaged)

    with pytest.raises(indoornav.ReadError):
        load_site_map(tmp_path / "missing.db")


KILL_SCRIPT = """
import sys
from indoornav.survey import load_site_map, save_site_map
site = load_site_map(sys.argv[1])
print("ready", flush=True)
while True:
    save_site_map(site, sys.argv[2])
"""


def test_a_writer_process_killed_at_any_moment_never_leaves_a_partial_map(tmp_path, site):
    src = tmp_path / "src.db"
    save_site_map(site, src)
    target = tmp_path / "target.db"
    for delay in (0.0, 0.01, 0.03, 0.07, 0.15):
        proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(src), str(target)], stdout=subprocess.PIPE)
        assert proc.stdout.readline().strip() == b"ready"
        import time

        time.sleep(delay)
        proc.kill()
        proc.wait()
        if target.exists():
            assert load_site_map(target) == site
        for stray in tmp_path.glob(".target.db.*.tmp"):
            stray.unlink()


def test_statistics_and_map_info_json(tmp_path, site, capsys):
    p = tmp_path / "site.db"
    save_site_map(site, p)
    s = map_statistics(site, p)
    assert s["walks"] == 2 and s["floors"] == [0] and s["aps"] == 3
    assert s["mag_rps"] == site.mag_rp_count and s["wifi_rps"] == site.wifi_rp_count
    assert s["size_bytes"] == p.stat().st_size
    # Every AP is heard in every scan (about 30), enough to localise; localization was switched off.
    assert s["aps_by_flag"] == {"unflagged": 3}
    assert s["config"]["survey"]["mag_rp_spacing_m"] == 0.1
    q = s["survey_quality"]
    assert q["floors"][0]["mag_rps"] == site.mag_rp_count
    assert 0.0 < q["floors"][0]["mag_coverage_ratio"] <= 1.0
    assert q["aps_per_scan"]["p50"] == 3
    assert cli.main(["map-info", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mag_rps"] == site.mag_rp_count and "survey_quality" in out
    assert cli.main(["map-info", str(p), "--quality"]) == 0
    text = capsys.readouterr().out
    assert "magnetic RPs" in text and "coverage" in text
    assert cli.main(["map-info", str(tmp_path / "nope.db")]) == 2


def test_map_plot_writes_pngs(tmp_path, site, capsys):
    p = tmp_path / "site.db"
    save_site_map(site, p)
    out = tmp_path / "plots"
    assert cli.main(["map-plot", str(p), "--out", str(out)]) == 0
    names = sorted(x.name for x in out.iterdir())
    assert names == ["ap_estimates.png", "magnetic_intensity.png", "survey_quality.png", "weighted_ap_count.png"]
    assert all((out / n).stat().st_size > 5000 for n in names)
