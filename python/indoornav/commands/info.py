"""``indoornav info PATH... [--json [FILE|-]] [--lenient] [--config FILE] [--format NAME]``: what is in each log.

Per recording: format, device, duration, the rate of each sensor stream, WiFi scans, distinct APs and the
median scan period, truth points, and what the reader counted (lines out of order, stale WiFi entries,
skipped lines by reason, unknown record types, and what the plausibility checks found per stream and reason,
with a warning for each kind of damage). Strict by default: the first malformed line, or a time going back
(a concatenated or restarted log), ends the command with exit code 2 and one line ``file:line: field:
reason``; ``--lenient`` drops and counts instead.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
from typing import Any, Optional

import numpy as np

from .. import _core
from .._core import InputError, ReadError, Recording
from ..config import load_config
from ..io import FORMATS, list_logs, read
from . import _cli, _outputs

# (name in the output, time attribute) of every sensor stream whose rate is reported.
STREAMS = [
    ("accel", "accel_t_s"),
    ("gyro", "gyro_t_s"),
    ("mag", "mag_t_s"),
    ("pressure", "pressure_t_s"),
    ("orientation", "orientation_t_s"),
    ("gyro_uncal", "gyro_uncal_t_s"),
    ("mag_uncal", "mag_uncal_t_s"),
]


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "info",
        help="summarise logs: streams, rates, WiFi, truth, and what the reader skipped",
        description="Summarise every log at the given paths: streams and rates, WiFi scans, truth points, the site "
        "frame's origin, and what the reader skipped or found implausible.",
        **_cli.examples(
            "indoornav info data/",
            "indoornav info walk.txt --json -          # JSON on stdout (a bare --json too)",
            "indoornav info logs/ --lenient --json info.json",
        ),
    )
    p.add_argument("paths", nargs="*", metavar="PATH", help="log files or directories (searched recursively)")
    _cli.add_json(p, "the summaries", bare_means_stdout=True)
    _cli.add_lenient(p)
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument("--format", choices=FORMATS, help="read every file as this format (default: detect)")
    return p


def rate_hz(t_s: np.ndarray) -> Optional[float]:
    """Mean sample rate over the stream's span, None with fewer than two samples or no span."""
    if len(t_s) < 2:
        return None
    span = float(t_s[-1] - t_s[0])
    return (len(t_s) - 1) / span if span > 0 else None


def median_period_s(t_s: np.ndarray) -> Optional[float]:
    d = np.diff(t_s)
    d = d[d > 0]
    return float(np.median(d)) if len(d) else None


def summary(rec: Recording, path: Optional[str] = None) -> dict[str, Any]:
    """The per-recording JSON object of ``indoornav info --json``. ``path`` is where it was read from (a
    canonical directory keeps the path and format of its original source in ``rec``; here they are the
    directory and ``canonical``)."""
    canonical = path is not None and (os.path.isdir(path) or os.path.basename(path) == "meta.toml")
    rates = {}
    for name, attr in STREAMS:
        r = rate_hz(getattr(rec, attr))
        if r is not None:
            rates[name] = round(r, 3)
    wifi = rec.wifi
    stats = rec.stats
    period = median_period_s(wifi["scan_t_s"])
    return {
        "path": path if path is not None else rec.path,
        "format": "canonical" if canonical else rec.format,
        "device": rec.device,
        "duration_s": round(rec.duration_s, 3),
        "rates_hz": rates,
        "wifi_scans": int(len(wifi["scan_t_s"])),
        "aps": int(len(np.unique(wifi["row_ap"]))),
        "scan_period_s": None if period is None else round(period, 3),
        "truth_points": int(len(rec.truth_t_s)),
        "out_of_order": int(stats["out_of_order"]),
        "stale_wifi": int(stats["stale_wifi"]),
        "skipped": dict(stats["skipped"]),
        "unknown_types": dict(stats["unknown_types"]),
        "plausibility": {k: dict(v) for k, v in stats["plausibility"].items()},
        "warnings": warnings(stats["plausibility"]),
    }


# What each plausibility reason means in a warning (docs/formats/plausibility.md): the noun counted and what
# happened to it; `saturated` and `gap` samples are kept, the others dropped.
REASON_TEXT = {
    "not_finite": ("sample", "dropped: not a finite number"),
    "out_of_range": ("sample", "dropped: a value no phone sensor produces"),
    "spike": ("sample", "dropped: a one-sample spike"),
    "saturated": ("sample", "at the sensor's full scale (kept)"),
    "repeated": ("sample", "dropped: a line written twice"),
    "frozen": ("sample", "dropped: the sensor kept repeating one sample"),
    "time_backwards": ("record", "dropped: time goes back (a concatenated or restarted log?)"),
    "time_jump": ("record", "dropped: a wrong timestamp far ahead"),
    "gap": ("gap", "longer than reader.sensor_gap_s (nothing dropped)"),
}


def warnings(plausibility: dict[str, dict[str, int]]) -> list[str]:
    """One line per stream and reason the plausibility checks counted."""
    out = []
    for stream, counts in sorted(plausibility.items()):
        for reason, n in sorted(counts.items()):
            noun, text = REASON_TEXT.get(reason, ("sample", reason))
            out.append(f"{stream}: {n} {noun}{'' if n == 1 else 's'} {text}")
    return out


def _start(ns: int) -> str:
    if ns == 0:
        return "unknown"
    t = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return t.strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + " UTC"


def _counts(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(d.items())) if d else "none"


def table(rec: Recording, s: dict[str, Any]) -> str:
    stats = rec.stats
    rates = "  ".join(f"{k} {v:.1f} Hz" for k, v in s["rates_hz"].items()) or "no sensor streams"
    period = "-" if s["scan_period_s"] is None else f"{s['scan_period_s']:.2f} s"
    fmt = s["format"] if s["format"] == rec.format else f"{s['format']} (first read from {rec.format} {rec.path})"
    lines = [
        s["path"],
        f"  format {fmt}   device {s['device'] or '?'}   site {rec.site or '?'}   floor {rec.floor or '?'}",
        f"  duration {s['duration_s']:.1f} s   start {_start(rec.start_unix_ns)}   lines {stats['lines']}",
        f"  rates    {rates}",
        f"  wifi     {s['wifi_scans']} scans, {s['aps']} APs, median scan period {period}; "
        f"dropped {s['stale_wifi']} stale and {stats['duplicate_wifi']} duplicate entries",
        f"  truth    {s['truth_points']} points; frame: {rec.frame['description']}",
        f"  reader   {s['out_of_order']} records out of order (sorted); skipped: {_counts(s['skipped'])}; "
        f"unknown types: {_counts(s['unknown_types'])}",
        f"           ignored types: {_counts(stats['ignored_types'])}",
        f"  checks   {_checks(s['plausibility'])}",
    ]
    lines += [f"  WARNING  {w}" for w in s["warnings"]]
    return "\n".join(lines)


def _checks(plausibility: dict[str, dict[str, int]]) -> str:
    if not plausibility:
        return "every sample plausible"
    return "; ".join(f"{stream}: {_counts(c)}" for stream, c in sorted(plausibility.items()))


def error_line(e: ReadError) -> str:
    """``file:line: field: reason``, leaving out the parts the error does not have."""
    where = e.path if e.line is None else f"{e.path}:{e.line}"
    reason = getattr(e, "reason", None) or str(e)
    return f"{where}: {e.field}: {reason}" if e.field else f"{where}: {reason}"


def run(args: argparse.Namespace) -> int:
    _cli.take_bare_json_input(args, "paths")
    if not args.paths:
        raise InputError("no PATH given: name log files or folders (indoornav info --help)")
    json_out = _cli.json_file(args)
    _outputs.check(("--json", json_out, _outputs.file_problem(json_out, args.paths)))
    config = load_config(args.config)
    out = []
    try:
        for p in args.paths:
            for log in list_logs(p):
                rec = read(log, format=args.format, strict=not args.lenient, config=config)
                s = summary(rec, log)
                out.append(s)
                if not args.json:
                    print(table(rec, s), flush=True)
    except ReadError as e:
        print(f"indoornav info: error: {error_line(e)}", file=sys.stderr)
        return 2
    if args.json:
        _cli.emit_json(args, {"recordings": out})
    else:
        total = sum(s["duration_s"] for s in out)
        print(f"{len(out)} recording(s), {total / 60:.1f} min in total (indoornav {_core.__version__})")
    return 0
