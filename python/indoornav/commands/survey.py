"""``indoornav survey LOG... --out SITE.db [--config FILE]``: build a site map from survey walks.

Each LOG is a log file or a folder of logs. Walks are read and labelled one at a time, with a progress bar on
stderr; the map is written atomically (an interrupted run leaves no partial file at SITE.db). SITE.db may
name a new file or an existing indoornav site map, never another file and never one of the inputs; the
output paths are checked before any walk is read.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any, Optional

from ..config import load_config
from . import _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "survey",
        help="build a site map (WiFi + magnetic RPs, APs) from survey walks with truth points",
        description="Label survey walks (walk-survey, thesis 4.2.1) and build the site map file.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="survey log files or folders of logs")
    p.add_argument(
        "--out",
        required=True,
        metavar="SITE.db",
        help="site-map file to write (a new file, or an existing site map replaced atomically)",
    )
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument("--no-ap-localization", action="store_true", help="keep AP statistics only, do not localise APs")
    p.add_argument("--report", metavar="FILE.json", help="write the per-walk labelling report (residual per link) as JSON")
    p.add_argument(
        "--skip-bad-walks",
        action="store_true",
        help="leave out walks that cannot be read or labelled (listed on stderr; exit code 1) instead of stopping",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


class ProgressBar:
    """A one-line progress bar on stderr (a plain line per step when stderr is not a terminal)."""

    def __init__(self, total: Optional[int], enabled: bool = True, width: int = 30) -> None:
        self.total = total
        self.enabled = enabled
        self.width = width
        self.tty = sys.stderr.isatty()
        self.start = time.monotonic()

    def update(self, done: int, label: str) -> None:
        if not self.enabled:
            return
        elapsed = time.monotonic() - self.start
        if self.total:
            frac = min(1.0, done / self.total)
            filled = int(round(frac * self.width))
            bar = "#" * filled + "-" * (self.width - filled)
            text = f"[{bar}] {done}/{self.total} {elapsed:5.1f} s  {label}"
        else:
            text = f"{done} walks {elapsed:5.1f} s  {label}"
        if self.tty:
            sys.stderr.write("\r" + text[:120].ljust(120))
        else:
            sys.stderr.write(text + "\n")
        sys.stderr.flush()

    def close(self, message: str = "") -> None:
        if self.enabled:
            if self.tty:
                sys.stderr.write("\r" + " " * 120 + "\r")
            if message:
                sys.stderr.write(message + "\n")
            sys.stderr.flush()


def _expand(paths: list[str]) -> list[str]:
    out: list[str] = []
    for p in paths:
        if os.path.isdir(p):
            from .. import io as _io

            out.extend(_io.list_logs(p))
        else:
            out.append(p)
    return out


def run(args: argparse.Namespace) -> int:
    from ..survey import build_site_map, save_site_map

    config = load_config(args.config)
    logs = _expand(args.logs)
    if not logs:
        print("indoornav survey: error: no log files given", file=sys.stderr)
        return 2
    inputs = logs + [args.config] if args.config else logs
    _outputs.check(
        ("--out", args.out, _outputs.file_problem(args.out, inputs, site_map=True)),
        ("--report", args.report, _outputs.file_problem(args.report, inputs)),
    )
    bar = ProgressBar(len(logs), enabled=not args.quiet)
    reports: list[dict[str, Any]] = []
    skipped: list[tuple[str, str]] = []
    t0 = time.monotonic()
    try:
        site = build_site_map(
            logs,
            config=config,
            progress=lambda done, total, name: bar.update(done, name),
            localize_aps=not args.no_ap_localization,
            reports=reports,
            skip_bad_walks=args.skip_bad_walks,
            skipped=skipped,
        )
        _outputs.require(len(site.walks) > 0, f"no walk could be used; {args.out} not written")
        bar.update(len(logs), "writing " + args.out)
        save_site_map(site, args.out)
    finally:
        bar.close()
    elapsed = time.monotonic() - t0
    size = os.path.getsize(args.out)
    print(
        f"{args.out}: {len(site.walks)} walks, {site.mag_rp_count} magnetic RPs, {site.wifi_rp_count} WiFi RPs, "
        f"{site.ap_count} APs, {size / 1e6:.2f} MB, built in {elapsed:.1f} s"
    )
    walk_rms = [r["labelling_residual_rms_m"] for r in reports]
    links = [x for r in reports for x in r["labelling"]["links"]["residual_m"]]
    if links:
        import numpy as np

        print(
            f"labelling residual: per walk RMS median {np.nanmedian(walk_rms):.2f} m (max {np.nanmax(walk_rms):.2f} m); "
            f"per link median {np.median(links):.2f} m, p90 {np.percentile(links, 90):.2f} m over {len(links)} links"
        )
    if args.report:
        from ..survey import _jsonable

        _outputs.write_text(args.report, json.dumps(_jsonable(reports), indent=1))
    for path, reason in skipped:
        print(f"indoornav survey: skipped {path}: {reason}", file=sys.stderr)
    return 1 if skipped else 0
