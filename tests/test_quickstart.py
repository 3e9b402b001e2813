"""examples/quickstart.py runs from logs to a plot on the shipped data, and is clean under mypy --strict."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
QUICKSTART = REPO / "examples" / "quickstart.py"


def test_the_quickstart_runs_end_to_end(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(QUICKSTART), str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.splitlines()
    assert lines[0].startswith("site map: 21 walks")
    rows = {ln.split()[0]: ln.split() for ln in lines if ln.split() and ln.split()[0] in ("dr", "dr+wifi", "dr+wifi+mm@dr+wifi")}
    assert set(rows) == {"dr", "dr+wifi", "dr+wifi+mm@dr+wifi"}
    for name, cells in rows.items():
        n, mean_m, p75_m, max_m = int(cells[1]), float(cells[2]), float(cells[3]), float(cells[4])
        assert n > 0 and 0 <= mean_m <= max_m and p75_m <= max_m, (name, cells)
    # The fused strategy is no worse than dead reckoning alone on this walk (measured: see docs/deploy.md).
    assert float(rows["dr+wifi+mm@dr+wifi"][2]) <= float(rows["dr"][2]) + 1.0
    for name in ("site.db", "walk.csv", "walk.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "walk.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "N, 120." in r.stdout  # the GeoJSON track starts in Hangzhou


def test_the_quickstart_is_clean_under_mypy_strict(tmp_path):
    mypy = pytest.importorskip("mypy.api", reason="mypy (pip install .[test]) checks the example's types")
    cache = REPO / ".mypy_cache"  # reused between runs: a warm check takes a few seconds
    stdout, stderr, status = mypy.run(["--strict", "--cache-dir", str(cache), str(QUICKSTART)])
    assert status == 0, stdout + stderr
