#!/usr/bin/env python3
"""Reader throughput on one core: indoornav's Rust readers against pandas ``read_csv`` on the same files.

    python scripts/bench_readers.py [DATA_DIR] [--repeat N]

DATA_DIR defaults to ``../shared/data`` (or ``$INDOORNAV_SHARED_DATA``); the shipped ``data/`` sample works
too (pandas then reads the gzip files, so its figure includes decompression, as ours does). Each reader runs
over every log of each dataset in turn; the best of ``--repeat`` passes is reported as MB/s of file bytes
(1 MB = 10^6 bytes). Both are single-threaded: indoornav reads one file at a time, and pandas' C parser is
single-threaded. pandas only splits the text into a table (no sorting, scans, stale filtering or
coordinate conversion), so it is a lower bar of work than ours.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

import indoornav
from indoornav import io as nio

try:
    import pandas as pd
except ImportError:  # pragma: no cover
    pd = None

REPO = Path(__file__).resolve().parents[1]


def best_time(fn, paths, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for p in paths:
            fn(p)
        best = min(best, time.perf_counter() - t0)
    return best


def pandas_reader(fmt):
    if fmt == "ilc2020":
        opts = dict(sep="\t", comment="#", names=range(10))
    else:
        opts = dict(sep=";", comment="%", names=range(11))
    return lambda p: pd.read_csv(p, header=None, quoting=csv.QUOTE_NONE, engine="c", low_memory=False, **opts)


def main(argv=None):
    env = os.environ.get("INDOORNAV_SHARED_DATA")
    default = Path(env) if env else REPO.parent / "shared" / "data"
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data", nargs="?", type=Path, default=default)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"no data at {args.data}", file=sys.stderr)
        return 2
    print(f"indoornav {indoornav.__version__}, pandas {pd.__version__ if pd else '(not installed)'}; data {args.data}")
    print(f"{'dataset':<24} {'files':>5} {'MB':>7} {'indoornav MB/s':>15} {'pandas MB/s':>12} {'ratio':>6}")
    for sub in sorted(p for p in args.data.iterdir() if p.is_dir()):
        try:
            logs = nio.list_logs(sub)
        except indoornav.ReadError:
            continue
        by_format = {}
        for p in logs:
            by_format.setdefault(nio.read(p).format, []).append(p)
        for fmt, paths in by_format.items():
            mb = sum(os.path.getsize(p) for p in paths) / 1e6
            ours = mb / best_time(nio.read, paths, args.repeat)
            theirs = mb / best_time(pandas_reader(fmt), paths, args.repeat) if pd else float("nan")
            print(f"{sub.name:<24} {len(paths):>5} {mb:>7.1f} {ours:>15.1f} {theirs:>12.1f} {ours / theirs:>6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
