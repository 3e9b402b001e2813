"""The fault-injection suite of issue 18 on the sample shipped in data/: the held-out Microsoft walk of the demo,
damaged in each way of ``scripts/fault_injection.py`` (seeded), through ``indoornav info`` and ``indoornav
locate`` (``dr`` and ``dr+wifi+mm@dr+wifi`` against a site map of the other 21 walks; the IPIN sample's map as
the map of another site). Each fault must give its class: ``clear_error``, ``handled`` or ``identical``; never
silently wrong.

The faults of the engine side of issue 18 pass like the others: the engine reports a stopped sensor and keeps
positioning with WiFi (defect 3), makes the position uncertain and raises a condition after an hour without
sensors (defect 8), aligns a 2 s log as the streaming engine does (defect 9), and locate refuses a map of
another site (defect 2)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _load_script():
    spec = importlib.util.spec_from_file_location("fault_injection", REPO / "scripts" / "fault_injection.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fault_injection"] = mod
    spec.loader.exec_module(mod)
    return mod


FI = _load_script()

# The faults the engine side of issue 18 handles (they were strict xfails before it): each is a test like the
# others, and the suite checks that they stay marked as engine defects in the script.
ENGINE_SIDE = {
    "sensors_stop": 3,  # the output goes on with WiFi alone and the notes say the sensors stopped
    "one_hour_gap": 8,  # the covariance after an hour without sensors, and a sensor-gap note
    "two_seconds": 9,  # a 2 s log aligns in locate as in the streaming engine
    "other_site_map": 2,  # a map of another site is refused naming both
}


def _param(f):
    return pytest.param(f, id=f.name)


@pytest.fixture(scope="module")
def bench(sample_data, tmp_path_factory):
    from indoornav.io import list_logs

    floor = [Path(p) for p in list_logs(sample_data / "ilc2020-site2-F2")]
    other = [Path(p) for p in list_logs(sample_data / "ipin2023-floor0")]
    return FI.bench_for(floor, other, tmp_path_factory.mktemp("faults"), seed=18)


def test_every_fault_of_the_issue_is_in_the_suite():
    names = {f.name for f in FI.FAULTS}
    assert {
        "spike", "saturated", "frozen", "time_backwards", "time_jump", "negative_time", "concatenated",
        "dropped_lines", "repeated_lines", "reordered", "nan", "truncated", "crlf", "bom", "sensors_stop",
        "one_hour_gap", "two_seconds", "no_wifi", "other_site_map",
    } <= names  # fmt: skip
    assert all(f.expect in FI.CLASSES for f in FI.FAULTS)
    assert {f.name: f.engine_defect for f in FI.FAULTS if f.name in ENGINE_SIDE} == ENGINE_SIDE


def test_the_faults_are_seeded(bench):
    w = FI.Walk(bench.walk_text)
    a = FI.repeated_lines(w, FI.random.Random("18:repeated_lines"))
    b = FI.repeated_lines(w, FI.random.Random("18:repeated_lines"))
    c = FI.repeated_lines(w, FI.random.Random("19:repeated_lines"))
    assert a == b and a != c and len(a) > len(w.text())


@pytest.mark.parametrize("fault", [_param(f) for f in FI.FAULTS])
def test_fault(bench, fault):
    outcome = bench.run(fault)
    assert outcome.got == fault.expect, f"{fault.name} ({fault.what}): {outcome.got}: {outcome.why}"


def test_the_judge_catches_a_silent_stop(bench):
    """The suite can fail: the outcome of defect 1 as it was (the output stopped at 10 s of 25.6 s, exit 0, the
    spike not reported) is silently wrong."""
    w = FI.Walk(bench.walk_text)
    f = next(f for f in FI.FAULTS if f.name == "out_of_range")
    clean = bench.clean
    stopped = {}
    for c, r in clean.items():
        if c == "info":
            stopped[c] = r
            continue
        doc = FI.json.loads(r.output)
        track = doc["features"][0]
        keep = [i for i, t in enumerate(track["properties"]["t_s"]) if t <= 10.0]
        track["geometry"]["coordinates"] = [track["geometry"]["coordinates"][i] for i in keep]
        track["properties"]["t_s"] = [track["properties"]["t_s"][i] for i in keep]
        stopped[c] = FI.Run(0, "", "", FI.json.dumps(doc))
    got, why = FI.judge(f, bench.work / "clean.txt", stopped, clean, w)
    assert got == "silently_wrong", why
