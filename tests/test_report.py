"""The HTML report: self-contained (nothing online), and checked in a real headless browser (Debian's chromium)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import eval_doubles as D
from indoornav import strategies as S
from indoornav.datasets import discover
from indoornav.evaluate import evaluate, to_json
from indoornav.report import render, write_report


@pytest.fixture
def plugged():
    S.register("test-fake", D.truth_plus_noise, label="T", description="truth plus noise", needs_map=False)
    S.register("test-flaky", D.fails_on_some, description="fails on some walks", needs_map=False)
    yield ["test-fake", "test-flaky"]
    S.unregister("test-fake")
    S.unregister("test-flaky")


def synthetic_dataset(root: Path) -> Path:
    """Three ILC-format walks with a floor plan image, one of which the flaky double fails on, one without truth."""
    floor = root / "site" / "F1"
    rng = np.random.default_rng(3)
    from matplotlib.image import imsave

    floor.mkdir(parents=True)
    imsave(floor / "floor_image.png", rng.random((60, 80)), cmap="gray")
    (floor / "floor_info.json").write_text(json.dumps({"map_info": {"width": 80.0, "height": 60.0}}))
    fp = floor / "path_data_files"
    D.write_ilc_log(fp / "5dd36cb8_first.txt", waypoints=((0, 10, 10), (6, 20, 10), (12, 20, 20)))
    D.write_ilc_log(fp / "second.txt", waypoints=((0, 30, 30), (5, 35, 30), (9, 40, 34), (15, 50, 40)))
    D.write_ilc_log(fp / "no_truth.txt", waypoints=())
    return root


@pytest.fixture
def report_dir(tmp_path, plugged):
    ds = discover(synthetic_dataset(tmp_path / "ds"))
    ev = evaluate(ds, "loo", plugged, progress=False)
    result = to_json(ev)
    page = write_report(ev, result, tmp_path / "report")
    return page, ev, result


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs: list[tuple[str, str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href", "action", "poster", "data", "srcset", "background") and v is not None:
                self.refs.append((tag, k, v))


def test_report_is_self_contained(report_dir):
    page, ev, result = report_dir
    text = page.read_text()
    p = _Refs()
    p.feed(text)
    assert "link" not in p.tags and "iframe" not in p.tags
    for tag, attr, value in p.refs:
        assert value.startswith("data:image/png;base64,") or value.startswith("#"), (tag, attr, value[:60])
    # No URL anywhere outside the (escaped) text: no url(...) in styles, no scheme in attributes.
    assert "url(" not in text
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//|file:)""", text)
    # What it must show: the table, the failure with its reason, the walk without truth, config and version.
    assert '<table id="summary">' in text and "test-fake (T)" in text
    assert "deliberate failure of the test double" in text
    assert "no_truth" in text and "not scored" in text
    assert "Configuration used" in text and result["version"] in text
    n_images = len([r for r in p.refs if r[1] == "src"])
    assert n_images == 1 + 2  # the CDF and the two walks with truth points
    for name in ("table.md", "table.csv", "cdf.png", "evaluate.json"):
        assert (page.parent / name).is_file()


def test_report_figures_can_be_limited_and_drawn_in_parallel(report_dir):
    _, ev, result = report_dir
    html_one = render(ev, result, max_walk_figures=1)
    assert html_one.count("data:image/png;base64,") == 2
    html_two = render(ev, result, jobs=2)
    assert html_two.count("data:image/png;base64,") == 3


def _browser() -> str | None:
    env = os.environ.get("INDOORNAV_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def test_report_loads_in_headless_chromium_without_errors(report_dir, tmp_path):
    browser = _browser()
    if browser is None:
        pytest.skip("no headless browser: install Debian's chromium (scripts/test.sh does) or set INDOORNAV_CHROMIUM")
    page, _, result = report_dir
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # nothing online could load even if the page asked
        f"--user-data-dir={tmp_path / 'profile'}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    console = [ln for ln in proc.stderr.splitlines() if ":CONSOLE" in ln]
    assert console == [], console  # the page logs nothing: no script error, no blocked or failed resource
    body = re.search(r"<body([^>]*)>", dom)
    assert body, dom[:500]
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(1)))
    assert attrs.get("data-js-errors") == "0"
    assert attrs.get("data-broken-images") == "0"  # every embedded PNG decoded
    assert attrs.get("data-images") == "3"
    # The table is in the rendered DOM with a column per strategy and the general row.
    table = re.search(r'<table id="summary">.*?</table>', dom, re.S)
    assert table, "summary table missing from the rendered page"
    assert "test-fake (T)" in table.group(0) and "test-flaky" in table.group(0) and "General" in table.group(0)
    assert result["dataset"] in dom


def test_the_report_in_docs_matches_the_schema_and_is_self_contained():
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema (pip install .[test]) validates the JSON")
    docs = Path(__file__).resolve().parents[1] / "docs"
    schema = json.loads((docs / "schemas" / "evaluate.schema.json").read_text())
    reports = sorted((docs / "reports").glob("*/evaluate.json"))
    assert reports, "docs/reports/ holds the example report of docs/evaluation.md"
    for path in reports:
        jsonschema.Draft202012Validator(schema).validate(json.loads(path.read_text()))
        p = _Refs()
        p.feed((path.parent / "index.html").read_text())
        assert all(v.startswith(("data:image/png;base64,", "#")) for _, _, v in p.refs)
