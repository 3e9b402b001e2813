#!/usr/bin/env python3
"""How far off the start heading from the magnetometer is, per site: leave one walk out.

For every survey walk of a floor, the site's compass (the rotation from the levelled magnetometer heading to
the site frame, ``magnetic/heading.rs``) is learned from that walk alone and from all the others (a circular
mean of the single-walk rotations weighted by their straight steps, which is what the survey pools). The
difference is the error the held-out walk's start heading would have had, where its field was trusted. Prints
a table per floor and writes JSON.

    python scripts/compass_heading_error.py FLOOR_DIR [FLOOR_DIR ...] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from indoornav import datasets, io, survey


def per_walk_rotations(floor_dir: Path) -> list[tuple[str, float, int]]:
    out = []
    paths = [w.path for w in datasets.discover(floor_dir).walks]
    for k, p in enumerate(paths):
        rec = io.read(p)
        try:
            m = survey.build_site_map([rec])
        except Exception as e:  # a walk too short or without truth: it says nothing about the compass
            print(f"  {Path(p).name}: no map ({e})", file=sys.stderr)
            continue
        h = m.heading
        if h and h.get("steps", 0) > 0:
            out.append((Path(p).stem, float(h["rotation_rad"]), int(h["steps"])))
        print(f"\r  {floor_dir.name}: {k + 1}/{len(paths)} walks", end="", file=sys.stderr)
    print(file=sys.stderr)
    return out


def loo_errors_deg(rot: list[tuple[str, float, int]]) -> np.ndarray:
    r = np.array([x[1] for x in rot])
    w = np.array([x[2] for x in rot], dtype=float)
    s, c = w * np.sin(r), w * np.cos(r)
    err = []
    for k in range(len(r)):
        others = math.atan2(s.sum() - s[k], c.sum() - c[k])
        err.append(math.degrees(math.atan2(math.sin(r[k] - others), math.cos(r[k] - others))))
    return np.array(err)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("floors", nargs="+", type=Path)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    rows = {}
    print(f"{'floor':40s} {'walks':>5s} {'median |err|':>12s} {'p75 |err|':>9s} {'p95 |err|':>9s} {'max':>6s}  (deg)")
    for f in a.floors:
        rot = per_walk_rotations(f)
        if len(rot) < 2:
            print(f"{str(f):40s} fewer than two walks with a compass")
            continue
        e = np.abs(loo_errors_deg(rot))
        rows[str(f)] = {
            "walks": len(rot),
            "abs_error_deg": {q: float(np.percentile(e, p)) for q, p in (("p50", 50), ("p75", 75), ("p95", 95))},
            "max_abs_error_deg": float(e.max()),
            "per_walk": {w: float(x) for (w, _, _), x in zip(rot, loo_errors_deg(rot))},
        }
        q = rows[str(f)]["abs_error_deg"]
        print(f"{str(f)[-40:]:40s} {len(rot):5d} {q['p50']:12.1f} {q['p75']:9.1f} {q['p95']:9.1f} {e.max():6.1f}")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
