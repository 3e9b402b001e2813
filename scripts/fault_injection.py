#!/usr/bin/env python3
"""Fault injection (issue 18, "never silently wrong"): damages a real Microsoft walk in each of the ways a
phone, an app or a user damages logs, runs every damaged copy through ``indoornav info`` and ``indoornav
locate`` (strategies ``dr`` and ``dr+wifi+mm@dr+wifi`` against a site map built from the other walks of the
floor), and checks each outcome against the class the fault must give:

- ``clear_error``: every command exits non-zero with one line naming the file (for a reader fault also the
  line and the field), never a traceback;
- ``handled``: every command runs, the output is finite, not empty, not cut short, and the fault is reported
  (by the reader's counts in ``indoornav info``, or for the engine-side faults in the trajectory's notes);
- ``identical``: the output is identical to the clean run's (``info`` may differ only in the named counts).

Anything else that exits 0 is *silently wrong*; that count must be 0. The faults marked "engine" are the
ones the engine side of issue 18 handles (defects 2, 3, 8, 9: a map of another site refused, stopped sensors
reported with the output going on on WiFi, an hour's gap in the covariance, a 2 s log aligned). ``--markdown``
writes the table as the page ``docs/reports/faults/README.md``.

    python scripts/fault_injection.py [--data ../shared/data] [--seed 18] [--only NAME,...] [--json OUT]
                                      [--keep DIR] [--markdown docs/reports/faults/README.md]

Faults are seeded (``--seed``); the walk is the demo's held-out walk (``5dd611a5d48f840006f14c7f``, 25.6 s)
when the dataset has it. Without the shared data the script says so and exits 0; ``tests/test_faults.py`` runs
the same faults on the sample shipped in ``data/``.
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import json
import math
import os
import random
import re
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

DEFAULT_WALK = "5dd611a5d48f840006f14c7f"
SENSORS = (
    "TYPE_ACCELEROMETER",
    "TYPE_GYROSCOPE",
    "TYPE_MAGNETIC_FIELD",
    "TYPE_ROTATION_VECTOR",
    "TYPE_GYROSCOPE_UNCALIBRATED",
    "TYPE_MAGNETIC_FIELD_UNCALIBRATED",
    "TYPE_ACCELEROMETER_UNCALIBRATED",
)
STRATEGIES = ("dr", "dr+wifi+mm@dr+wifi")
CLASSES = ("handled", "clear_error", "identical")


# ---------------------------------------------------------------------------------------------------------
# The walk and the faults


class Walk:
    """A Microsoft path file as lines, with the start time and helpers to find and change records."""

    def __init__(self, text: str) -> None:
        self.lines = text.split("\n")
        if self.lines and self.lines[-1] == "":
            self.lines.pop()
        m = re.search(r"startTime:(\d+)", text)
        if not m:
            raise ValueError("not a Microsoft path file with a startTime header")
        self.start_ms = int(m.group(1))

    def text(self, lines: Optional[list[str]] = None) -> str:
        return "\n".join(self.lines if lines is None else lines) + "\n"

    @staticmethod
    def fields(line: str) -> list[str]:
        return line.split("\t")

    def rel_s(self, line: str) -> Optional[float]:
        """Seconds from the start of a data line, None for a header line."""
        if line.startswith("#"):
            return None
        try:
            return (int(line.split("\t", 1)[0]) - self.start_ms) / 1000.0
        except ValueError:
            return None

    def kind(self, line: str) -> str:
        f = line.split("\t")
        return f[1] if len(f) > 1 and not line.startswith("#") else ""

    def first(self, ty: str, at_s: float) -> int:
        """Index of the first `ty` line at or after `at_s`."""
        return next(i for i, ln in enumerate(self.lines) if self.kind(ln) == ty and (self.rel_s(ln) or -1) >= at_s)

    def with_time(self, i: int, t_ms: int) -> list[str]:
        out = list(self.lines)
        f = self.fields(out[i])
        f[0] = str(t_ms)
        out[i] = "\t".join(f)
        return out

    def end_s(self) -> float:
        return max(t for t in (self.rel_s(ln) for ln in self.lines) if t is not None)


def _set_value(w: Walk, i: int, col: int, value: str, lines: Optional[list[str]] = None) -> list[str]:
    out = list(w.lines if lines is None else lines)
    f = out[i].split("\t")
    f[col] = value
    out[i] = "\t".join(f)
    return out


def spike(w: Walk, rng: random.Random) -> str:
    # 15 g on z for one sample: within a 16 g sensor's range, far from its neighbours.
    return w.text(_set_value(w, w.first("TYPE_ACCELEROMETER", 10.0), 4, "150.0"))


def out_of_range(w: Walk, rng: random.Random) -> str:
    # The 1e5 m/s^2: no phone produces it.
    return w.text(_set_value(w, w.first("TYPE_ACCELEROMETER", 10.0), 4, "100000.0"))


def saturated(w: Walk, rng: random.Random) -> str:
    # A 2 g accelerometer clipping z at full scale for 25 samples (0.5 s).
    i0 = w.first("TYPE_ACCELEROMETER", 10.0)
    idx = [i for i in range(i0, len(w.lines)) if w.kind(w.lines[i]) == "TYPE_ACCELEROMETER"][:25]
    lines = list(w.lines)
    for i in idx:
        lines = _set_value(w, i, 4, "19.6133", lines)
    return w.text(lines)


def frozen(w: Walk, rng: random.Random) -> str:
    # The gyroscope repeats its sample at 8 s for 10 s.
    i0 = w.first("TYPE_GYROSCOPE", 8.0)
    held = w.fields(w.lines[i0])[2:]
    lines = list(w.lines)
    for i, ln in enumerate(lines):
        t = w.rel_s(ln)
        if w.kind(ln) == "TYPE_GYROSCOPE" and t is not None and 8.0 <= t < 18.0:
            lines[i] = "\t".join(w.fields(ln)[:2] + held)
    return w.text(lines)


def time_backwards(w: Walk, rng: random.Random) -> str:
    i = w.first("TYPE_ACCELEROMETER", 12.0)
    return w.text(w.with_time(i, int(w.fields(w.lines[i])[0]) - 60_000))


def time_jump(w: Walk, rng: random.Random) -> str:
    i = w.first("TYPE_GYROSCOPE", 12.0)
    return w.text(w.with_time(i, int(w.fields(w.lines[i])[0]) + 3 * 3_600_000))


def negative_time(w: Walk, rng: random.Random) -> str:
    return w.text(w.with_time(w.first("TYPE_MAGNETIC_FIELD", 12.0), -1))


def concatenated(w: Walk, rng: random.Random) -> str:
    return w.text() * 3


def dropped_lines(w: Walk, rng: random.Random) -> str:
    # Every line of 3 s in the middle lost.
    return w.text([ln for ln in w.lines if not (10.0 <= (w.rel_s(ln) if w.rel_s(ln) is not None else -1) < 13.0)])


def repeated_lines(w: Walk, rng: random.Random) -> str:
    out = []
    for ln in w.lines:
        out.append(ln)
        if not ln.startswith("#") and rng.random() < 0.02:
            out.append(ln)
    return w.text(out)


def reordered(w: Walk, rng: random.Random) -> str:
    # The sensor lines of 10-12 s written after those of 14 s: 2-4 s late, beyond the streaming engine's 1 s
    # reorder buffer, within the reader's 5 s.
    moved = [w.kind(ln) in SENSORS and 10.0 <= w.rel_s(ln) < 12.0 for ln in w.lines]
    block = [ln for ln, m in zip(w.lines, moved) if m]
    rest = [ln for ln, m in zip(w.lines, moved) if not m]
    at = next(i for i, ln in enumerate(rest) if (w.rel_s(ln) or -1) >= 14.0)
    return w.text(rest[:at] + block + rest[at:])


def nan_value(w: Walk, rng: random.Random) -> str:
    return w.text(_set_value(w, w.first("TYPE_ACCELEROMETER", 10.0), 2, "NaN"))


def truncated(w: Walk, rng: random.Random) -> str:
    text = w.text()
    cut = int(len(text) * 0.6)
    while text[cut] in "\n\t":
        cut += 1
    return text[: cut + 3]


def crlf(w: Walk, rng: random.Random) -> str:
    return w.text().replace("\n", "\r\n")


def bom(w: Walk, rng: random.Random) -> str:
    return "\ufeff" + w.text()


def bom_truncated(w: Walk, rng: random.Random) -> str:
    return "\ufeff" + truncated(w, rng)


def sensors_stop(w: Walk, rng: random.Random) -> str:
    # Every inertial and magnetic stream stops at 12 s; WiFi scans and waypoints go on.
    return w.text([ln for ln in w.lines if not (w.kind(ln) in SENSORS and w.rel_s(ln) >= 12.0)])


GAP_S = 3600.0


def one_hour_gap(w: Walk, rng: random.Random) -> str:
    # Nothing for an hour from 12 s: every later record (and the end time) one hour later.
    out = []
    for ln in w.lines:
        t = w.rel_s(ln)
        if t is not None and t >= 12.0:
            f = w.fields(ln)
            f[0] = str(int(f[0]) + int(GAP_S * 1000))
            ln = "\t".join(f)
        elif "endTime:" in ln:
            ln = re.sub(r"endTime:(\d+)", lambda m: f"endTime:{int(m.group(1)) + int(GAP_S * 1000)}", ln)
        out.append(ln)
    return w.text(out)


def two_seconds(w: Walk, rng: random.Random) -> str:
    out = []
    for ln in w.lines:
        t = w.rel_s(ln)
        if t is None:
            out.append(re.sub(r"endTime:\d+", f"endTime:{w.start_ms + 2000}", ln))
        elif t <= 2.0:
            out.append(ln)
    return w.text(out)


def no_wifi(w: Walk, rng: random.Random) -> str:
    return w.text([ln for ln in w.lines if w.kind(ln) != "TYPE_WIFI"])


def unchanged(w: Walk, rng: random.Random) -> str:
    return w.text()


def _count(stream: str, reason: str) -> Callable[[dict], bool]:
    return lambda info: info["plausibility"].get(stream, {}).get(reason, 0) > 0


ENGINE_NOTE = re.compile(r"(?i)\b(stale|stopped|stops|unhealthy|no longer|sensor gap|gap in the|not tracking)\b")


@dataclass(frozen=True)
class Fault:
    name: str
    what: str
    expect: str
    make: Callable[[Walk, random.Random], str]
    # Which commands run: "info" and the strategies.
    commands: tuple[str, ...] = ("info",) + STRATEGIES
    # For `handled`: how `info` reports it (a predicate on its JSON), or None for the engine's notes.
    report: Optional[Callable[[dict], bool]] = None
    # For `identical`: the info keys that may differ (the reader reports the fault there).
    info_may_differ: frozenset = frozenset()
    init: str = "truth"
    other_site_map: bool = False
    # The issue-18 defect fixed on the engine side, for the faults that belong to it.
    engine_defect: Optional[int] = None
    # For `handled`: the output must reach this close to the clean run's end, s (None: no such check).
    coverage_s: Optional[float] = 3.0
    time_shift_s: float = 0.0
    needs_report_line: bool = True


FAULTS = [
    Fault("spike", "one accelerometer sample of 150 m/s^2", "handled", spike, report=_count("accel", "spike")),
    Fault("out_of_range", "one accelerometer sample of 1e5 m/s^2 (defect 1)", "handled", out_of_range,
          report=_count("accel", "out_of_range")),
    Fault("saturated", "accelerometer z at 2 g full scale for 0.5 s", "handled", saturated,
          report=_count("accel", "saturated")),
    Fault("frozen", "the gyroscope repeats one sample for 10 s", "handled", frozen, report=_count("gyro", "frozen")),
    Fault("time_backwards", "one accelerometer line 60 s early", "clear_error", time_backwards),
    Fault("time_jump", "one gyroscope line 3 h late", "clear_error", time_jump),
    Fault("negative_time", "one magnetometer line at time -1 (defect 7)", "clear_error", negative_time),
    Fault("concatenated", "the walk written three times into one file (defect 7)", "clear_error", concatenated),
    Fault("dropped_lines", "every line of 3 s lost", "handled", dropped_lines, report=_count("accel", "gap")),
    Fault("repeated_lines", "2 % of the lines written twice", "handled", repeated_lines,
          report=lambda i: _count("accel", "repeated")(i) or _count("gyro", "repeated")(i)),
    Fault("reordered", "2 s of sensor lines 2-4 s late (beyond a 1 s reorder buffer)", "identical", reordered,
          info_may_differ=frozenset({"out_of_order"})),
    Fault("nan", "one accelerometer value NaN", "clear_error", nan_value),
    Fault("truncated", "the file cut in the middle of a line", "clear_error", truncated),
    Fault("crlf", "CRLF line endings", "identical", crlf),
    Fault("bom", "a UTF-8 byte-order mark (defect 6)", "identical", bom),
    Fault("bom_truncated", "a byte-order mark and a cut file (defect 6)", "clear_error", bom_truncated),
    Fault("sensors_stop", "the inertial sensors stop at 12 s while WiFi goes on (defect 3)", "handled",
          sensors_stop, engine_defect=3, coverage_s=None),
    Fault("one_hour_gap", "nothing for one hour from 12 s (defect 8)", "handled", one_hour_gap, engine_defect=8,
          time_shift_s=GAP_S),
    Fault("two_seconds", "a 2 s log (defect 9)", "handled", two_seconds, engine_defect=9, coverage_s=None,
          needs_report_line=False),
    Fault("no_wifi", "a log without WiFi, --init wifi (defect 10)", "clear_error", no_wifi,
          commands=("dr+wifi+mm@dr+wifi",), init="wifi"),
    Fault("other_site_map", "a site map of another site (defect 2)", "clear_error", unchanged,
          commands=("dr+wifi+mm@dr+wifi",), other_site_map=True, engine_defect=2),
]


# ---------------------------------------------------------------------------------------------------------
# Running the commands


@dataclass
class Run:
    rc: int
    out: str
    err: str
    output: Optional[str] = None  # the GeoJSON locate wrote, if any
    csv: Optional[str] = None  # the CSV (with the covariance), for the faults that look at it


def cli(argv: list[str]) -> tuple[int, str, str]:
    """Runs ``indoornav ARGV`` in this process; (exit code, stdout, stderr). A traceback is kept in stderr."""
    from indoornav.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = int(main(argv))
        except SystemExit as e:
            rc = int(e.code or 0)
        except BaseException:  # a crash is an outcome too: keep its traceback
            import traceback

            traceback.print_exc()
            rc = 99
    return rc, out.getvalue(), err.getvalue()


def run_command(cmd: str, log: Path, site_map: Path, work: Path, init: str, csv: bool = False) -> Run:
    """`info --json LOG`, or `locate MAP LOG --strategy CMD` writing GeoJSON (and CSV too with `csv`)."""
    if cmd == "info":
        rc, out, err = cli(["info", "--json", str(log)])
        return Run(rc, out, err)
    texts = []
    for suffix in (".geojson", ".csv") if csv else (".geojson",):
        dest = work / f"{log.stem}.{cmd.replace('+', '_').replace('@', '_at_')}{suffix}"
        if dest.exists():
            dest.unlink()
        argv = ["locate", str(site_map), str(log), "--strategy", cmd, "--init", init, "--out", str(dest)]
        rc, out, err = cli(argv)
        texts.append(dest.read_text(encoding="utf-8") if dest.exists() else None)
    return Run(rc, out, err, texts[0], texts[1] if csv else None)


def _info(run: Run) -> dict:
    return json.loads(run.out)["recordings"][0]


def _track(run: Run) -> dict:
    doc = json.loads(run.output or "{}")
    feats = doc.get("features") or [{}]
    return feats[0].get("properties", {}) | {"coordinates": feats[0].get("geometry", {}).get("coordinates", [])}


def _finite_track(tr: dict) -> bool:
    xy = tr.get("coordinates") or []
    return bool(xy) and all(c is not None and math.isfinite(c) for p in xy for c in p)


@dataclass
class Outcome:
    fault: str
    expect: str
    got: str  # one of CLASSES, "silently_wrong" or "unexpected_error"
    why: str
    engine_defect: Optional[int] = None
    runs: dict[str, Run] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.got == self.expect


def covariance_after(r: Run, t_s: float) -> float:
    """Trace of the position covariance (m^2) at the first epoch at or after `t_s`, from the CSV (read by its
    header: ``t_s``, ``cov_ee_m2``, ``cov_nn_m2``); 0 if none."""
    import csv

    for row in csv.DictReader(io.StringIO(r.csv or "")):
        if row.get("t_s") and float(row["t_s"]) >= t_s:
            return float(row.get("cov_ee_m2") or 0.0) + float(row.get("cov_nn_m2") or 0.0)
    return 0.0


def judge(f: Fault, log: Path, runs: dict[str, Run], clean: dict[str, Run], walk: Walk) -> tuple[str, str]:
    """The outcome class of a fault's runs, with a short reason."""
    failed = {c: r for c, r in runs.items() if r.rc != 0}
    if f.expect == "clear_error":
        if len(failed) < len(runs):
            ok = [c for c in runs if c not in failed]
            return "silently_wrong", f"exit 0 from {', '.join(ok)}"
        for c, r in runs.items():
            lines = [ln for ln in r.err.splitlines() if ln.strip()]
            if "Traceback" in r.err or len(lines) != 1:
                return "unexpected_error", f"{c}: not one line: {r.err.strip()[:200]}"
            line = lines[0]
            names = str(log) in line or (f.other_site_map and ".db" in line)
            if not names:
                return "unexpected_error", f"{c}: the message does not name the file: {line[:200]}"
            if f.engine_defect is None and f.name != "no_wifi" and not re.search(re.escape(str(log)) + r":\d+: ", line):
                return "unexpected_error", f"{c}: no line number: {line[:200]}"
        return "clear_error", lines[0][:160]
    if failed:
        c, r = next(iter(failed.items()))
        return "unexpected_error", f"{c} exit {r.rc}: {r.err.strip().splitlines()[-1][:200] if r.err.strip() else ''}"
    if f.expect == "identical":
        for c, r in runs.items():
            if c == "info":
                a, b = _info(r), _info(clean[c])
                keys = set(a) | set(b)
                diff = sorted(k for k in keys if k != "path" and k not in f.info_may_differ and a.get(k) != b.get(k))
                if diff:
                    return "silently_wrong", f"info differs in {', '.join(diff)}"
            elif r.output != clean[c].output:
                return "silently_wrong", f"{c}: the trajectory differs from the clean run's"
        return "identical", "same output as the clean run"
    # handled
    for c, r in runs.items():
        if c == "info":
            if f.report is not None and not f.report(_info(r)):
                return "silently_wrong", f"info does not report it: {_info(r)['plausibility']}"
            continue
        tr = _track(r)
        if not _finite_track(tr):
            return "silently_wrong", f"{c}: empty or non-finite trajectory"
        if f.coverage_s is not None:
            end, clean_end = tr["t_s"][-1], _track(clean[c])["t_s"][-1] + f.time_shift_s
            if end < clean_end - f.coverage_s:
                return "silently_wrong", f"{c}: the output stops at {end:.1f} s, the clean run's at {clean_end:.1f} s"
        reported = any(ENGINE_NOTE.search(n) for n in tr.get("notes", []))
        if f.name == "one_hour_gap":
            # After an hour without any sensor the position is unknown: the covariance must say so, or a
            # condition in the notes.
            cov = covariance_after(r, 12.0 + f.time_shift_s)
            if not reported and cov < 100.0:
                return "silently_wrong", f"{c}: after the gap the covariance is {cov:.2f} m^2 and nothing reports it"
        elif f.report is None and f.needs_report_line and not reported:
            return "silently_wrong", f"{c}: nothing in the trajectory's notes reports it"
        if f.name == "sensors_stop" and c != "dr":
            wifi_end = max(walk.rel_s(ln) for ln in walk.lines if walk.kind(ln) == "TYPE_WIFI")
            if tr["t_s"][-1] < wifi_end - 3.0:
                return "silently_wrong", f"{c}: the output stops at {tr['t_s'][-1]:.1f} s while WiFi goes on"
    return "handled", "runs, finite, reported"


# ---------------------------------------------------------------------------------------------------------
# The bench: the walk, the maps, the clean runs


@dataclass
class Bench:
    work: Path
    walk_text: str
    site_map: Path
    other_map: Path
    seed: int
    clean: dict[str, Run] = field(default_factory=dict)

    def log(self, name: str, text: str) -> Path:
        p = self.work / f"{name}.txt"
        p.write_bytes(text.encode("utf-8"))
        return p

    def setup(self) -> None:
        w = Walk(self.walk_text)
        clean_log = self.log("clean", w.text())
        for cmd in ("info",) + STRATEGIES:
            self.clean[cmd] = run_command(cmd, clean_log, self.site_map, self.work, "truth")
            if self.clean[cmd].rc != 0:
                raise RuntimeError(f"the clean walk fails in {cmd}: {self.clean[cmd].err}")

    def run(self, f: Fault) -> Outcome:
        w = Walk(self.walk_text)
        rng = random.Random(f"{self.seed}:{f.name}")
        log = self.log(f.name, f.make(w, rng))
        site_map = self.other_map if f.other_site_map else self.site_map
        csv = f.name == "one_hour_gap"
        runs = {c: run_command(c, log, site_map, self.work, f.init, csv=csv) for c in f.commands}
        got, why = judge(f, log, runs, self.clean, w)
        return Outcome(f.name, f.expect, got, why, f.engine_defect, runs)


def build_map(logs: list[Path], out: Path) -> Path:
    rc, _, err = cli(["survey", *map(str, logs), "--out", str(out), "--quiet"])
    if rc not in (0, 1):
        raise RuntimeError(f"survey failed: {err}")
    return out


def read_text(p: Path) -> str:
    data = p.read_bytes()
    return (gzip.decompress(data) if data[:2] == b"\x1f\x8b" else data).decode("utf-8")


def bench_for(floor_logs: list[Path], other_logs: list[Path], work: Path, seed: int,
              walk: str = DEFAULT_WALK) -> Bench:  # fmt: skip
    """A bench on the walk named `walk` (else the last) of `floor_logs`, the map from the others."""
    floor_logs = sorted(floor_logs)
    held = next((p for p in floor_logs if p.name.startswith(walk)), floor_logs[-1])
    train = [p for p in floor_logs if p != held]
    site_map = build_map(train, work / "site.db")
    other_map = build_map(other_logs, work / "other-site.db")
    b = Bench(work, read_text(held), site_map, other_map, seed)
    b.setup()
    return b


def table(outcomes: list[Outcome]) -> str:
    rows = [f"{'fault':16s} {'expected':12s} {'outcome':16s} {'':8s} why"]
    for o in outcomes:
        tag = "ok" if o.ok else (f"engine {o.engine_defect}" if o.engine_defect else "FAIL")
        rows.append(f"{o.fault:16s} {o.expect:12s} {o.got:16s} {tag:8s} {o.why}")
    count = lambda g: sum(1 for o in outcomes if o.got == g)  # noqa: E731
    silent = [o for o in outcomes if o.got == "silently_wrong"]
    engine = [o for o in silent if o.engine_defect]
    rows.append("")
    rows.append(
        f"faults tried {len(outcomes)}: handled {count('handled')}, clear errors {count('clear_error')}, "
        f"identical {count('identical')}, silently wrong {len(silent)}"
        + (f" ({len(engine)} engine side: defects {', '.join(str(o.engine_defect) for o in engine)})" if engine else "")
        + f", unexpected errors {count('unexpected_error')}; as expected {sum(o.ok for o in outcomes)}"
    )
    return "\n".join(rows)


def markdown(outcomes: list[Outcome], seed: int, bench_note: str) -> str:
    """The outcomes as the docs page: how it was made, the summary line, one row per fault."""
    summary = table(outcomes).splitlines()[-1]
    rows = ["| fault | what | expected | outcome | why |", "|---|---|---|---|---|"]
    what = {f.name: f.what for f in FAULTS}
    for o in outcomes:
        why = o.why.replace("|", "\\|").replace("\n", " ")
        rows.append(f"| `{o.fault}` | {what.get(o.fault, '')} | {o.expect} | {o.got} | {why} |")
    return "\n".join([
        "# Fault injection (issue 18): never silently wrong",
        "",
        "Written by `python scripts/fault_injection.py --markdown docs/reports/faults/README.md` (seed "
        f"{seed}): {bench_note}. Each damaged copy goes through `indoornav info` and `indoornav locate` "
        "(`dr`, `dr+wifi+mm@dr+wifi`); the classes are explained in the script's docstring. "
        "`tests/test_faults.py` runs the same faults on the sample in `data/`.",
        "",
        f"**{summary}**",
        "",
        *rows,
        "",
    ])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = Path(__file__).resolve().parents[1]
    found = next((p for p in (here.parent / "shared" / "data", here.parent.parent / "shared" / "data") if p.is_dir()),
                 here.parent / "shared" / "data")  # fmt: skip
    ap.add_argument("--data", default=os.environ.get("INDOORNAV_SHARED_DATA", str(found)))
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--only", help="comma-separated fault names")
    ap.add_argument("--json", help="write the outcomes as JSON here")
    ap.add_argument("--keep", help="keep the damaged logs, maps and outputs in this folder")
    ap.add_argument("--markdown", help="write the table as a Markdown page here (docs/reports/faults/README.md)")
    args = ap.parse_args()
    data = Path(args.data)
    floor = data / "ilc2020-site2-F2"
    other = data / "ilc2020-sites" / "data" / "site1" / "F1" / "path_data_files"
    if not floor.is_dir():
        print(f"skipping: the shared data is not at {data} (set INDOORNAV_SHARED_DATA or --data)")
        return 0
    from indoornav.io import list_logs

    floor_logs = [Path(p) for p in list_logs(floor)]
    other_logs = [Path(p) for p in list_logs(other)][:12] if other.is_dir() else []
    if not other_logs:
        other_logs = [Path(p) for p in list_logs(data / "ipin2023-floor0")][:4]
    faults = FAULTS
    if args.only:
        names = set(args.only.split(","))
        faults = [f for f in FAULTS if f.name in names]
    with contextlib.ExitStack() as stack:
        work = Path(args.keep) if args.keep else Path(stack.enter_context(tempfile.TemporaryDirectory()))
        work.mkdir(parents=True, exist_ok=True)
        print(f"building the site map from {len(floor_logs) - 1} walks of {floor.name} and one of another site "
              f"({len(other_logs)} walks) ...", file=sys.stderr)  # fmt: skip
        bench = bench_for(floor_logs, other_logs, work, args.seed)
        bench_note = (f"the walk `{DEFAULT_WALK}` of `{floor.name}` against a map of the other {len(floor_logs) - 1} "
                      f"walks; the map of another site from {len(other_logs)} walks of "
                      f"`{other.relative_to(data) if other.is_dir() else 'ipin2023-floor0'}`")  # fmt: skip
        outcomes = [bench.run(f) for f in faults]
        # The page names the damaged files by their place in the work folder, not by a temporary path.
        page = markdown(outcomes, args.seed, bench_note).replace(str(work) + os.sep, "WORK/")
    print(table(outcomes))
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(page, encoding="utf-8")
    if args.json:
        Path(args.json).write_text(json.dumps([
            {"fault": o.fault, "expected": o.expect, "outcome": o.got, "why": o.why, "engine_defect": o.engine_defect}
            for o in outcomes
        ], indent=1) + "\n")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
