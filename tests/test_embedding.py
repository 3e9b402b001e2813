"""The embedding interfaces against ``indoornav locate``: a shipped IPIN walk replayed through the C interface
(examples/c/replay.c) and through the Java binding (bindings/java) gives the trajectory CSV that ``indoornav
locate`` writes, every row within 1e-6 (kinds and floors exactly), for structure 2 and ``dr`` from the known
start and for the particle filter ``pf`` with no known start (``--init none``); and misuse from C is an error code
with a message, never a crash (examples/c/misuse.c).

The native library is built by cargo with the profile ``$INDOORNAV_FFI_PROFILE`` (default ``test``: after
``cargo test`` it is already there); the tests skip with a message when gcc, javac or java are missing."""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
IPIN = REPO / "data" / "ipin2023-floor0" / "01 Logfiles" / "01 IPIN2023_T3_TrainingTrials (training)"
TEST_WALK = IPIN / "IPIN2023_T3_TrainingTrial01_repetition01.txt.gz"
MAP_WALKS = [IPIN / f"IPIN2023_T3_TrainingTrial01_repetition0{k}.txt.gz" for k in (2, 3, 4)]
# (strategy, --init): structure 2 and dr from the known start, the particle filter from nothing.
CASES = [("dr+wifi+mm@dr+wifi", "truth"), ("dr", "truth"), ("pf", "none")]
TOLERANCE = 1e-6

PROFILE = os.environ.get("INDOORNAV_FFI_PROFILE", "test")
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
LIBDIR = TARGET / ("debug" if PROFILE in ("dev", "test") else PROFILE)

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not found: the C examples cannot be built")
needs_cargo = pytest.mark.skipif(shutil.which("cargo") is None, reason="cargo not found: the library cannot be built")


def _missing_java() -> str:
    missing = [t for t in ("javac", "java") if shutil.which(t) is None]
    return f"{' and '.join(missing)} not found: the Java binding cannot be built" if missing else ""


def _env() -> dict:
    return {**os.environ, "INDOORNAV_FFI_PROFILE": PROFILE, "CARGO_TARGET_DIR": str(TARGET)}


def _run(args: list, **kw) -> subprocess.CompletedProcess:
    p = subprocess.run([str(a) for a in args], capture_output=True, text=True, env=_env(), **kw)
    assert p.returncode == 0, f"{args[:3]} exited {p.returncode}:\n{p.stderr[-4000:]}"
    return p


@pytest.fixture(scope="module")
def site_map(tmp_path_factory) -> Path:
    """The site map of the other three repetitions (``indoornav survey``)."""
    out = tmp_path_factory.mktemp("embedding") / "site.db"
    _run([sys.executable, "-m", "indoornav", "survey", *MAP_WALKS, "--out", out])
    return out


@pytest.fixture(scope="module")
def locate_csv(site_map, tmp_path_factory) -> dict:
    """``indoornav locate`` of the test walk, per case, as CSV text."""
    d = tmp_path_factory.mktemp("locate")
    out = {}
    for s, init in CASES:
        f = d / f"{s.replace('+', '_').replace('@', '_at_')}_{init}.csv"
        _run([sys.executable, "-m", "indoornav", "locate", site_map, TEST_WALK, "--strategy", s, "--init", init,
              "--out", f])
        out[s, init] = f.read_text(encoding="utf-8")
    return out


def _rows(text: str) -> tuple[list, list]:
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def max_difference(reference: str, got: str) -> float:
    """The largest absolute difference over every numeric cell; asserts the same header, row count, kinds,
    floors and empty cells."""
    head_a, rows_a = _rows(reference)
    head_b, rows_b = _rows(got)
    assert head_b == head_a
    assert len(rows_b) == len(rows_a), f"{len(rows_b)} rows, locate wrote {len(rows_a)}"
    exact = {head_a.index("kind"), head_a.index("floor")}
    worst = 0.0
    for k, (a, b) in enumerate(zip(rows_a, rows_b)):
        for j, (x, y) in enumerate(zip(a, b)):
            if j in exact or x == "" or y == "":
                assert x == y, f"row {k + 1}, {head_a[j]}: {y!r}, locate wrote {x!r}"
                continue
            d = abs(float(x) - float(y))
            assert math.isfinite(d), f"row {k + 1}, {head_a[j]}: {y!r} vs {x!r}"
            worst = max(worst, d)
    return worst


@needs_cargo
@needs_gcc
@pytest.mark.parametrize("via", ["c", "java"])
@pytest.mark.parametrize(("strategy", "init"), CASES)
def test_the_replay_through_the_embedding_equals_locate(via, strategy, init, site_map, locate_csv):
    if via == "java" and _missing_java():
        pytest.skip(_missing_java())
    p = _run([REPO / "scripts" / "replay-via.sh", via, "--init", init, site_map, TEST_WALK, strategy])
    ref = locate_csv[strategy, init]
    worst = max_difference(ref, p.stdout)
    assert worst <= TOLERANCE, f"{via} {strategy} --init {init}: max difference {worst}"
    rows = _rows(ref)[1]
    assert len(rows) > 150, "the walk gives a real trajectory"
    if init == "none":
        # No known start: the output begins where the engine started itself, after the walk's first second.
        assert rows[0][0] == "start" and float(rows[0][1]) > 1.0, rows[0]
    # Not required, but what we expect of one engine fed the same events: the same text.
    print(f"{via} {strategy} --init {init}: {len(rows)} rows, max |difference| {worst:g}, "
          f"identical text {p.stdout == ref}")


@needs_cargo
@needs_gcc
def test_misuse_from_c_is_an_error_code_and_a_message_never_a_crash(site_map, tmp_path):
    _run(["cargo", "build", "--quiet", "--locked", "-p", "indoornav-ffi", "--profile", PROFILE], cwd=REPO)
    exe = tmp_path / "misuse"
    flags = ["-std=c11", "-O1", "-g", "-Wall", "-Wextra", "-Werror", f"-I{REPO / 'include'}"]
    # The sanitizers watch the C side where gcc has them.
    probe = subprocess.run(["gcc", "-fsanitize=address,undefined", "-x", "c", "-", "-o", tmp_path / "probe"],
                           input="int main(void){return 0;}", capture_output=True, text=True)
    if probe.returncode == 0:
        flags.append("-fsanitize=address,undefined")
    _run(["gcc", *flags, REPO / "examples" / "c" / "misuse.c", f"-L{LIBDIR}", "-lindoornav_ffi",
          f"-Wl,-rpath,{LIBDIR}", "-lm", "-o", exe])
    not_a_map = tmp_path / "walk.csv"
    not_a_map.write_text("kind,t_s\nstep,1.0\n", encoding="utf-8")
    p = subprocess.run([exe, site_map, not_a_map], capture_output=True, text=True,
                       env={**os.environ, "ASAN_OPTIONS": "detect_leaks=0"})
    assert p.returncode == 0, f"misuse exited {p.returncode}:\n{p.stdout}\n{p.stderr[-4000:]}"
    cases = [line for line in p.stdout.splitlines() if line[:4] in ("ok  ", "FAIL")]
    assert len(cases) >= 30 and all(c.startswith("ok") for c in cases), p.stdout
    # Every error case came with a message naming the function.
    errors = [c for c in cases if " got INDOORNAV_ERR_" in c]
    assert errors and all("| indoornav_" in c for c in errors), p.stdout
