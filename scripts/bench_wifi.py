#!/usr/bin/env python3
"""Speed of our single-scan KNN against scikit-learn's KNeighborsRegressor on the same radio map.

A synthetic map the size of Microsoft site2/F2 (about 600 RPs over 237 x 220 m, 2,000 APs, a few hundred
heard per scan; log-distance model with 4 dB shadowing), the same preprocessing on both sides (RSS below
-85 dBm dropped, missing at -100 dBm, Euclidean over all APs), k = 4 weighted by 1/d, our quality control
switched off. The script first checks that both give the same positions, then times them per query:

- ours, batch: ``locate_dense`` over all queries (one call, the loop in Rust);
- ours, streaming: one ``WifiLocator.locate`` call per scan from Python (what an app loop pays);
- scikit-learn, batch: one ``predict`` over all queries (BLAS on the dense matrix);
- scikit-learn, one query per ``predict`` call.

Then the trade-off of differential fingerprints (5-13): accuracy and time per query of ``wifi`` and
``wifi-diff`` with all AP pairs and with only the pairs among the scan's strongest N APs
(``wifi.diff_max_aps_count``), for a test phone that reads like the survey phone and for one that reads
10 dB strong (device diversity, the case the differential form exists for).

    python scripts/bench_wifi.py [--queries N] [--repeat R]

Runs in a few seconds; each timing is the best of R repeats.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from indoornav._core import Config, RadioMap, WifiLocator, locate_dense


def site2_like(seed: int, n_queries: int, offset_db: float = 0.0):
    rng = np.random.default_rng(seed)
    w, h, n_aps = 237.0, 220.0, 2000
    ap = rng.uniform([0, 0], [w, h], (n_aps, 2))
    n, a = rng.uniform(2.5, 3.5, n_aps), rng.uniform(30, 40, n_aps)

    def rss(xy, offset=0.0):
        d = np.maximum(1.0, np.linalg.norm(xy[:, None, :] - ap[None], axis=2))
        r = np.round(-10 * n * np.log10(d) - a + rng.normal(0, 4.0, d.shape) + offset)
        r[r < -86] = np.nan  # not heard: about 300 APs per scan, as site2/F2
        return np.minimum(r, -1.0)

    gx, gy = np.meshgrid(np.arange(0, w, 9.2), np.arange(0, h, 9.2))
    rp = np.column_stack([gx.ravel(), gy.ravel()])
    q = rng.uniform([0, 0], [w, h], (n_queries, 2))
    return rp, rss(rp), q, rss(q, offset_db)


# Our quality control and every refinement beyond plain KNN switched off, and the preprocessing spelled out
# (not left to the defaults, which have moved since: -90 / -95 dBm), so both sides see the same numbers.
QC_OFF = """
[wifi]
max_best_rms_db = 0.0
use_rp_spread_check = false
use_history_check = false
average_scans_count = 1
min_aps_count = 1
min_rss_dbm = -85.0
missing_rss_dbm = -100.0
use_device_offset = false
use_dr_alignment = false
"""


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--queries", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from sklearn.neighbors import KNeighborsRegressor

    rp_xy, rp_rss, q_xy, q_rss = site2_like(7, args.queries)
    keep = np.any(q_rss >= -85, axis=1)
    q_rss = q_rss[keep]
    cfg = Config.from_toml(QC_OFF)
    rmap = RadioMap.from_dense(rp_xy, rp_rss, config=cfg)
    heard = np.mean(np.sum(~np.isnan(rp_rss), axis=1))
    print(f"map: {rmap.rp_count} RPs, {rmap.ap_count} APs, {heard:.0f} APs heard per RP scan; {len(q_rss)} queries")

    def dense(m):
        out = m.copy()
        out[np.isnan(out) | (out < -85)] = -100.0
        return out

    X, Q = dense(rp_rss), dense(q_rss)
    knn = KNeighborsRegressor(n_neighbors=4, weights="distance", metric="euclidean", algorithm="brute").fit(X, rp_xy)

    ours = locate_dense(rmap, q_rss, "wifi", cfg)
    theirs = knn.predict(Q)
    diff = np.max(np.abs(np.column_stack([ours["x_m"], ours["y_m"]]) - theirs))
    print(f"same positions: max |ours - sklearn| = {diff:.2e} m")
    assert diff < 1e-6, diff

    scans = []
    for row in q_rss:
        idx = np.flatnonzero(~np.isnan(row))
        scans.append((idx.tolist(), row[idx].tolist()))
    loc = WifiLocator(rmap, "wifi", cfg)
    n1 = min(100, len(Q))

    def stream():
        for i, (idx, r) in enumerate(scans):
            loc.locate(float(i), idx, r)

    def sk_single():
        for i in range(n1):
            knn.predict(Q[i : i + 1])

    m = len(Q)
    rows = [
        ("ours, batch (locate_dense)", best_of(args.repeat, lambda: locate_dense(rmap, q_rss, "wifi", cfg)) / m),
        ("ours, streaming (WifiLocator.locate)", best_of(args.repeat, lambda: (loc.reset(), stream())) / m),
        ("scikit-learn, batch predict", best_of(args.repeat, lambda: knn.predict(Q)) / m),
        ("scikit-learn, one query per predict", best_of(args.repeat, sk_single) / n1),
    ]
    print(f"\n{'':40s} {'us per query':>14s}")
    for name, t in rows:
        print(f"{name:40s} {t * 1e6:14.1f}")
    print(f"\nspeed ratio, batch vs batch:        {rows[2][1] / rows[0][1]:.1f}x")
    print(f"speed ratio, per scan vs per query: {rows[3][1] / rows[1][1]:.1f}x")
    diff_tradeoff(args.repeat)


def diff_tradeoff(repeat: int) -> None:
    print("\ndifferential fingerprints (5-13): error over 400 queries, time per query (batch)")
    print(f"{'method':28s} {'offset dB':>9s} {'mean m':>8s} {'p75 m':>8s} {'us/query':>9s}")
    for offset in (0.0, 10.0):
        rp_xy, rp_rss, q_xy, q_rss = site2_like(11, 400, offset)
        keep = np.sum(q_rss >= -85, axis=1) >= 4
        q_xy, q_rss = q_xy[keep], q_rss[keep]
        for name, method, cap in [
            ("wifi", "wifi", 0),
            ("wifi-diff, all pairs", "wifi-diff", 0),
            ("wifi-diff, strongest 50", "wifi-diff", 50),
            ("wifi-diff, strongest 20", "wifi-diff", 20),
            ("wifi-diff, strongest 10", "wifi-diff", 10),
        ]:
            cfg = Config.from_toml(QC_OFF + f"diff_max_aps_count = {cap}\n")
            rmap = RadioMap.from_dense(rp_xy, rp_rss, config=cfg)
            fx = locate_dense(rmap, q_rss, method, cfg)
            ok = fx["accepted"]
            err = np.hypot(fx["x_m"][ok] - q_xy[ok, 0], fx["y_m"][ok] - q_xy[ok, 1])
            t = best_of(repeat, lambda: locate_dense(rmap, q_rss, method, cfg)) / len(q_rss)
            print(f"{name:28s} {offset:9.0f} {err.mean():8.2f} {np.percentile(err, 75):8.2f} {t * 1e6:9.1f}")


if __name__ == "__main__":
    main()
