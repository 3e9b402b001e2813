#!/usr/bin/env python3
"""Where the floor from WiFi fails: the engine's single-scan rule against how far the scan is from the survey of
its own floor.

Leave one walk out inside each building map of ``floors_from_wifi.py`` (cached in ``--cache``): every survey
scan of a walk is classified by the floor of its best RP among the other walks' (``floor_wifi_variants.py``'s
``best-rp``, the engine's rule), and binned by the distance from the scan's labelled position to the nearest RP
of its own floor from another walk. A scan far from every other walk of its floor was taken where, for this
fold, the floor has no radio map: only the floors above and below can explain it. A second table bins the
same scans by their margin: how much worse (RMS, dB) the second floor's best RP matches than the best floor's.

    python scripts/floor_wifi_coverage.py [--buildings site1,site2,ipin] [--cache out/floors] [--json OUT]

Printed per building and floor (and written with ``--json``): scans, the share on the right floor, and that
share per distance bin and per margin bin (with the scans in each). A few seconds per building once its map
is cached (site2 takes about a minute to survey, site1 about two).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from floor_wifi_variants import MISSING_DBM, best_per_floor, dense  # noqa: E402
from floors_from_wifi import add_building_options, building_maps, write_json  # noqa: E402

#: Distance bins, metres: [lo, hi).
BINS_M = ((0.0, 6.0), (6.0, 10.0), (10.0, 20.0), (20.0, float("inf")))
#: Margin bins, dB: [lo, hi).
MARGIN_BINS_DB = ((0.0, 1.0), (1.0, 2.0), (2.0, float("inf")))


def scan_checks(site) -> np.ndarray:
    """Per survey scan: (true floor, right floor by the best RP, distance to the nearest own-floor RP of
    another walk in metres (infinite when there is none), margin in dB between the best RP of the second
    floor and that of the best (infinite on a map of one floor))."""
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
    out = np.empty((len(x), 4))
    for q in range(len(x)):
        per_floor = best_per_floor(rms[q], floor, floors)
        order = np.argsort(per_floor)
        best = floors[order[0]]
        margin = per_floor[order[1]] - per_floor[order[0]] if len(floors) > 1 else np.inf
        own = (floor == floor[q]) & (walk != walk[q])
        out[q] = (floor[q], best == floor[q], dist[q, own].min() if own.any() else np.inf, margin)
    return out


def binned(checks: np.ndarray, on: np.ndarray, column: int, bins, unit: str) -> list[dict]:
    """Scans and share right per bin of ``column``; the bin ends are keyed with their unit (``from_m``)."""
    out = []
    for lo, hi in bins:
        m = on & (checks[:, column] >= lo) & (checks[:, column] < hi)
        n = int(m.sum())
        # JSON has no infinity: an open bin's upper end is null.
        to = None if hi == float("inf") else hi
        out.append({f"from_{unit}": lo, f"to_{unit}": to, "scans": n, "hit": float(checks[m, 1].mean()) if n else None})
    return out


def rows_of(name: str, checks: np.ndarray) -> list[dict]:
    rows = []
    for f in sorted({int(v) for v in checks[:, 0]}) + [None]:
        on = np.ones(len(checks), bool) if f is None else checks[:, 0] == f
        rows.append(
            {
                "building": name,
                "floor": "all" if f is None else f,
                "scans": int(on.sum()),
                "hit": float(checks[on, 1].mean()),
                "bins": binned(checks, on, 2, BINS_M, "m"),
                "margin_bins": binned(checks, on, 3, MARGIN_BINS_DB, "db"),
            }
        )
    return rows


def bin_label(lo: float, hi: float, unit: str) -> str:
    return f"over {lo:.0f} {unit}" if hi == float("inf") else f"{lo:.0f}-{hi:.0f} {unit}"


def print_table(rows: list[dict], key: str, bins, unit: str) -> None:
    print("| building | floor | scans | single scan | " + " | ".join(bin_label(lo, hi, unit) for lo, hi in bins) + " |")
    print("|---|---:|---:|---:|" + "---:|" * len(bins))
    for r in rows:
        cells = [f"{100 * b['hit']:.0f} % ({b['scans']})" if b["scans"] else "-" for b in r[key]]
        print(f"| {r['building']} | {r['floor']} | {r['scans']} | {100 * r['hit']:.1f} % | " + " | ".join(cells) + " |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_building_options(ap)
    args = ap.parse_args()
    rows = []
    for name, site in building_maps(args):
        rows += rows_of(name, scan_checks(site))
    print("By the distance to the nearest RP of the scan's floor in another walk:")
    print_table(rows, "bins", BINS_M, "m")
    print("\nBy the margin of the best floor over the second (best RP each, RMS):")
    print_table(rows, "margin_bins", MARGIN_BINS_DB, "dB")
    if args.json:
        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
