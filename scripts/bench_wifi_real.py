#!/usr/bin/env python3
"""Cost per scan of each WiFi method on the real Microsoft site2/F2 map (issue 7 benchmark).

The site map is surveyed from every walk of ``ilc2020-site2-F2`` but the held-out ones (the last
``--held-out`` walks in name order), as ``indoornav survey`` builds it; the held-out walks' scans, with their
dead-reckoned links (as the engine passes them), go one at a time through a streaming ``WifiLocator`` per
method, as an app would call it. Each call is timed on its own (``time.perf_counter_ns``, Python call
overhead included, a few microseconds); the table gives the median and the p99 per scan over ``--repeat``
passes, and the share of accepted fixes.

    python scripts/bench_wifi_real.py [--data DIR] [--held-out N] [--repeat R]

Runs in a few seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import wifi_eval  # noqa: E402  (the evaluation script's scan and link preparation)

import indoornav  # noqa: E402
from indoornav import io as nio  # noqa: E402
from indoornav import survey  # noqa: E402
from indoornav._core import Config, RadioMap, WifiLocator  # noqa: E402

METHODS = ("wifi", "wifi-diff", "wifi-profile", "wifi-trilat")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=None, help="the shared data folder (default: found as the tests do)")
    ap.add_argument("--held-out", type=int, default=8, help="walks left out of the map and positioned")
    ap.add_argument("--repeat", type=int, default=3, help="passes over the held-out scans per method")
    args = ap.parse_args()
    root = (args.data or wifi_eval.default_data_root()) / "ilc2020-site2-F2"
    if not root.is_dir():
        print(f"no {root}: this benchmark needs the shared data (set INDOORNAV_SHARED_DATA)", file=sys.stderr)
        return 2
    config = Config.default()
    logs = nio.list_logs(root)
    recs = [nio.read(p, config=config) for p in logs]
    train, test = recs[: -args.held_out], recs[-args.held_out :]
    t0 = time.perf_counter()
    site = survey.build_site_map(train, config=config)
    rmap = RadioMap.from_site_map(site, config)
    print(
        f"site map from {len(train)} walks in {time.perf_counter() - t0:.1f} s: {rmap.rp_count} WiFi RPs, "
        f"{rmap.ap_count} APs ({rmap.model_count} with a path-loss model)"
    )
    models = indoornav.pdr.fit_step_models(train, config=config)
    walks = [wifi_eval.test_walk(r, Path(r.path).name, models.get(r.device), config, 10) for r in test]
    index = {n: i for i, n in enumerate(rmap.ap_names)}
    scans = [
        [(s.t_s, [index.get(b, -1) for b in s.bssids], s.rss_dbm, s.links) for s in w.scans] for w in walks
    ]
    n_scans = sum(len(w) for w in scans)
    heard = np.mean([len(s[1]) for w in scans for s in w])
    print(f"{n_scans} scans of {len(test)} held-out walks, {heard:.0f} APs per scan\n")
    print(f"{'method':14s} {'median us':>10s} {'p99 us':>10s} {'accepted':>9s}")
    for method in METHODS:
        times, accepted = [], 0
        for _ in range(args.repeat):
            accepted = 0
            for walk in scans:
                loc = WifiLocator(rmap, method, config)
                for t_s, aps, rss, links in walk:
                    a = time.perf_counter_ns()
                    fix = loc.locate(t_s, aps, rss, links)
                    times.append(time.perf_counter_ns() - a)
                    accepted += bool(fix["accepted"])
        us = np.asarray(times) / 1e3
        print(f"{method:14s} {np.median(us):10.1f} {np.percentile(us, 99):10.1f} {accepted / n_scans:9.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
