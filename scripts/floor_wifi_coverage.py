#!/usr/bin/env python3
"""Where the floor from WiFi fails: the engine's single-scan rule against how far the scan is from the survey of
its own floor.

Leave one walk out inside each building map of ``floors_from_wifi.py`` (cached in ``--cache``): every survey
scan of a walk is classified by the floor of its best RP among the other walks' (``floor_wifi_variants.py``'s
``best-rp``, the engine's rule), and binned by the distance from the scan's labelled position to the nearest RP
of its own floor from another walk. A scan far from every other walk of its floor was taken where, for this
fold, the floor has no radio map: only the floors above and below can explain it.

    python scripts/floor_wifi_coverage.py [--buildings site1,site2,ipin] [--cache out/floors] [--json OUT]

Printed per building and floor (and written with ``--json``): scans, the share on the right floor, and that
share per distance bin (with the scans in it). site2 takes about a minute, site1 about two.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from floor_wifi_variants import MISSING_DBM, best_per_floor, dense  # noqa: E402
from floors_from_wifi import building_map  # noqa: E402
from wifi_floor_common import default_data_root  # noqa: E402

#: Distance bins, metres: [lo, hi).
BINS_M = ((0.0, 6.0), (6.0, 10.0), (10.0, 20.0), (20.0, float("inf")))


def scan_checks(site) -> np.ndarray:
    """Per survey scan: (true floor, right floor by the best RP, distance to the nearest own-floor RP of
    another walk in metres; infinite when there is none)."""
    x, walk, floor = dense(site)
    w = site.wifi
    xy = np.column_stack([w["x_m"], w["y_m"]])
    floors = np.unique(floor)
    # The RMS over the APs either side heard (missing at MISSING_DBM), for every pair at once: with u the
    # RSS above the missing level, a missing AP on both sides adds nothing to |u_q - u_r|^2, and the union's
    # size is |q| + |r| - |q and r|.
    u = x - MISSING_DBM
    heard = (u > 0).astype(float)
    norm2 = (u * u).sum(1)
    sq = np.maximum(norm2[:, None] + norm2[None, :] - 2.0 * (u @ u.T), 0.0)
    n = heard.sum(1)
    union = n[:, None] + n[None, :] - heard @ heard.T
    rms = np.sqrt(sq / np.maximum(union, 1.0))
    rms[walk[:, None] == walk[None, :]] = np.inf  # leave the scan's own walk out
    dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    out = np.empty((len(x), 3))
    for q in range(len(x)):
        best = floors[int(np.argmin(best_per_floor(rms[q], floor, floors)))]
        own = (floor == floor[q]) & (walk != walk[q])
        out[q] = (floor[q], best == floor[q], dist[q, own].min() if own.any() else np.inf)
    return out


def rows_of(name: str, checks: np.ndarray) -> list[dict]:
    rows = []
    for f in sorted({int(v) for v in checks[:, 0]}) + [None]:
        on = np.ones(len(checks), bool) if f is None else checks[:, 0] == f
        bins = []
        for lo, hi in BINS_M:
            m = on & (checks[:, 2] >= lo) & (checks[:, 2] < hi)
            n = int(m.sum())
            bins.append({"from_m": lo, "to_m": hi, "scans": n, "hit": float(checks[m, 1].mean()) if n else None})
        rows.append(
            {
                "building": name,
                "floor": "all" if f is None else f,
                "scans": int(on.sum()),
                "hit": float(checks[on, 1].mean()),
                "bins": bins,
            }
        )
    return rows


def bin_label(lo: float, hi: float) -> str:
    return f"over {lo:.0f} m" if hi == float("inf") else f"{lo:.0f}-{hi:.0f} m"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buildings", default="site1,site2,ipin")
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--cache", type=Path, default=Path("out/floors"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    root = args.data or default_data_root()
    rows = []
    for name in args.buildings.split(","):
        site = building_map(name, root, args.cache)
        if site is not None:
            rows += rows_of(name, scan_checks(site))
    print("| building | floor | scans | single scan | " + " | ".join(bin_label(lo, hi) for lo, hi in BINS_M) + " |")
    print("|---|---:|---:|---:|" + "---:|" * len(BINS_M))
    for r in rows:
        cells = [f"{100 * b['hit']:.0f} % ({b['scans']})" if b["scans"] else "-" for b in r["bins"]]
        print(f"| {r['building']} | {r['floor']} | {r['scans']} | {100 * r['hit']:.1f} % | " + " | ".join(cells) + " |")
    if args.json:
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(rows, indent=1) + "\n")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
