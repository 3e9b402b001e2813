#!/usr/bin/env python3
"""How far off the magnetic fixes structure 2 uses are, per floor, and what the filter looked like when they came.

For each floor, ``indoornav evaluate FLOOR --protocol loo --strategies dr+wifi+mm@dr+wifi --init truth`` (the
harness's own run; ``--test-every N`` for large floors), then for every magnetic fix the filter used inside the
truth span: its error against the truth interpolated at its time, its innovation, the sigma it was given,
and the filter's own error and standard deviation at the epoch just before it. Printed per floor: used fixes,
the share more than 10 m off, and the medians of each column for the fixes within 10 m and beyond.

    python scripts/mm_fix_errors.py FLOOR_DIR... [--test-every N] [--json OUT]

A fix that agrees with a filter that is already wrong (small innovation, large filter error) is a symptom;
one that pulls a good filter away (large innovation, small filter error) is a cause.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from indoornav.datasets import discover
from indoornav.evaluate import evaluate

H = "dr+wifi+mm@dr+wifi"
COLUMNS = ("error_m", "innovation_m", "sigma_m", "filter_error_m", "filter_sd_m")


def fixes_of(floor: Path, test_every: int) -> np.ndarray:
    ev = evaluate(discover(floor), "loo", [H], init="truth", jobs=2, progress=False, test_every=test_every)
    rows = []
    for w in ev.walks:
        run = w.runs.get(H)
        t = run.trajectory if run is not None else None
        if t is None or len(w.truth_t_s) < 2:
            continue
        tt, txy = w.truth_t_s, w.truth_xy_m
        for k in range(len(t.fix_t_s)):
            ft = t.fix_t_s[k]
            if t.fix_source[k] != "mm" or not t.fix_used[k] or not tt[0] <= ft <= tt[-1]:
                continue
            x, y = np.interp(ft, tt, txy[:, 0]), np.interp(ft, tt, txy[:, 1])
            i = int(np.searchsorted(t.t_s, ft)) - 1
            if i < 0:
                continue
            sd = float(np.sqrt(np.trace(t.cov_xy_m2[i]) / 2))
            rows.append(
                (
                    np.hypot(t.fix_x_m[k] - x, t.fix_y_m[k] - y),
                    t.fix_innovation_m[k],
                    t.fix_sigma_m[k],
                    np.hypot(t.x_m[i] - x, t.y_m[i] - y),
                    sd,
                )
            )
    return np.array(rows, dtype=float).reshape(-1, len(COLUMNS))


def summary(a: np.ndarray) -> dict:
    good, bad = a[a[:, 0] <= 10.0], a[a[:, 0] > 10.0]
    med = lambda m, j: float(np.median(m[:, j])) if len(m) else None  # noqa: E731
    out = {"used": len(a), "over_10m_share": float(np.mean(a[:, 0] > 10.0)) if len(a) else None}
    for j, c in enumerate(COLUMNS):
        out[c] = {"within_10m_median": med(good, j), "beyond_10m_median": med(bad, j)}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("floors", nargs="+", type=Path)
    ap.add_argument("--test-every", type=int, default=1)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    results = {}
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    print("| floor | used | > 10 m | " + " | ".join(f"{c} (<=10 / >10)" for c in COLUMNS) + " |")
    print("|---|---:|---:|" + "---:|" * len(COLUMNS))
    for floor in args.floors:
        if not floor.is_dir():
            print(f"{floor}: not a folder, skipped", file=sys.stderr)
            continue
        s = summary(fixes_of(floor, args.test_every))
        name = "/".join(floor.parts[-2:])
        results[name] = s
        cells = [f"{fmt(s[c]['within_10m_median'])} / {fmt(s[c]['beyond_10m_median'])}" for c in COLUMNS]
        share = "-" if s["over_10m_share"] is None else f"{100 * s['over_10m_share']:.0f} %"
        print(f"| {name} | {s['used']} | {share} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
