#!/usr/bin/env python3
"""When a strategy's error is made: its error at each truth point against the time since the walk's first
estimate, pooled over the walks of an evaluation, in bins (0-10, 10-20, 20-30, 30-60, 60-120 s, later).

Shows whether a mean from nothing is the price of the first seconds (the cloud still finding its place) or of
the whole walk. Per bin: truth points, mean error, and the bin's share of the summed error.

    python scripts/error_by_time.py DATASET_DIR [--protocol loo] [--strategy pf] [--init none] \
        [--test-every N] [--jobs 2] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from indoornav.datasets import discover
from indoornav.evaluate import evaluate

BINS_S = [(0.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 60.0), (60.0, 120.0), (120.0, float("inf"))]


def error_by_time(walks: list, strategy: str) -> tuple[np.ndarray, np.ndarray]:
    """(time since the first estimate, error) of every scored truth point of ``strategy``."""
    since, err = [], []
    for w in walks:
        run = w.runs.get(strategy)
        score = None if run is None else run.score
        if score is None or score.first_estimate_s is None:
            continue
        keep = score.covered
        since.append(score.truth_t_s[keep] - score.first_estimate_s)
        err.append(score.error_m[keep])
    if not since:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(since), np.concatenate(err)


def binned(since_s: np.ndarray, error_m: np.ndarray) -> list[dict]:
    total = float(error_m.sum())
    rows = []
    for lo, hi in BINS_S:
        m = (since_s >= lo) & (since_s < hi)
        rows.append(
            {
                "from_s": lo,
                "to_s": None if hi == float("inf") else hi,
                "n": int(m.sum()),
                "mean_m": float(error_m[m].mean()) if m.any() else None,
                "share_of_error": float(error_m[m].sum() / total) if total > 0 else None,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--protocol", default="loo")
    ap.add_argument("--strategy", default="pf")
    ap.add_argument("--init", default="none", choices=["none", "truth"])
    ap.add_argument("--test-every", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    ev = evaluate(
        discover(a.dataset), a.protocol, [a.strategy], init=a.init, jobs=a.jobs, test_every=a.test_every,
        progress=False,
    )
    since, err = error_by_time(ev.walks, a.strategy)
    if err.size == 0:
        print(f"{a.strategy}: no scored truth point in {a.dataset}", file=sys.stderr)
        return 1
    rows = binned(since, err)
    print(f"{a.strategy} --init {a.init}, {a.dataset} ({a.protocol}): mean {err.mean():.2f} m over {err.size} points")
    print("since first estimate | points | mean error | share of summed error")
    for r in rows:
        span = f"{r['from_s']:.0f}+ s" if r["to_s"] is None else f"{r['from_s']:.0f}-{r['to_s']:.0f} s"
        mean = "-" if r["mean_m"] is None else f"{r['mean_m']:.2f} m"
        share = "-" if r["share_of_error"] is None else f"{r['share_of_error']:.2f}"
        print(f"{span:>20} | {r['n']:6d} | {mean:>10} | {share}")
    if a.json:
        a.json.write_text(json.dumps({"dataset": str(a.dataset), "strategy": a.strategy, "init": a.init,
                                      "mean_m": float(err.mean()), "bins": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
