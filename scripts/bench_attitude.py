#!/usr/bin/env python3
"""Attitude filter throughput, ours against x-io Fusion (imufusion) in the same run, on one core.

    python scripts/bench_attitude.py [LOG] [--repeat N]

LOG defaults to the first IPIN log of the shipped sample (data/ipin2023-floor0: 232 s, 46,091 IMU samples).
Throughput is IMU samples (gyroscope + accelerometer + magnetometer readings) of the recording processed per
second of wall time, best of N runs, with the process pinned to one CPU:

- ours: ``indoornav.attitude`` (the Rust replay: mechanization, covariance propagation, every update,
  diagnostics; the numpy conversion of the output is included);
- Fusion: ``imufusion.Bias.update`` + ``imufusion.Ahrs.update`` once per gyro sample with the latest
  accelerometer and magnetometer values, through its Python API (the loop is Python's: the C library is faster
  than this, but this is how a Python user runs it).

The criterion bench (``cargo bench -p indoornav-core --bench attitude``) measures the engine alone.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", nargs="?", help="phone log (default: first IPIN log of the shipped sample)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    import imufusion

    import indoornav
    from indoornav import io

    sys.path.insert(0, str(REPO / "scripts"))
    from attitude_eval import run_fusion

    log = args.log or io.list_logs(REPO / "data" / "ipin2023-floor0")[0]
    rec = io.read(log)
    n = len(rec.gyro_t_s) + len(rec.accel_t_s) + len(rec.mag_t_s)
    print(f"{log}\n  {rec.duration_s:.0f} s, {n} IMU samples (gyro {len(rec.gyro_t_s)}, accel "
          f"{len(rec.accel_t_s)}, mag {len(rec.mag_t_s)}); imufusion {getattr(imufusion, '__version__', '?')}")
    ours = best_of(lambda: indoornav.attitude(rec), args.repeat)
    fusion = best_of(lambda: run_fusion(rec, rec.gyro_rps), max(1, args.repeat // 2))
    print(f"  ours    {ours * 1e3:8.1f} ms  {n / ours / 1e6:6.2f} M samples/s  ({rec.duration_s / ours:,.0f}x real time)")
    print(f"  Fusion  {fusion * 1e3:8.1f} ms  {n / fusion / 1e6:6.2f} M samples/s  ({rec.duration_s / fusion:,.0f}x real time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
