#!/usr/bin/env python3
"""WiFi single-scan, differential and profile matching on ilc2020-site2-F2, leave one walk out.

Every scan of a walk is labelled by interpolating its truth waypoints in time (the survey labelling of a
later phase will replace this); the radio map of a walk is every other walk's scans. Each walk is run
through a streaming ``WifiLocator``; profile matching gets, as a stand-in for PDR, the displacements
between the truth-interpolated positions of the last three scans (within 6 s). Prints per method the
errors of the accepted fixes and the reasons of the others, the criterion-3 study (error against the best
RP's RMS difference, quality control off) and what profile matching changes against the single scan.

    python scripts/wifi_ilc_loo.py [DATASET_DIR]   (default ../shared/data/ilc2020-site2-F2)

Uses the engine's default configuration; runs in a few seconds.
"""

from __future__ import annotations

import collections
import sys
from pathlib import Path

import numpy as np

import indoornav.io as nio
from indoornav._core import Config, RadioMap, WifiLocator


def load(root: Path):
    walks, names = [], {}
    for path in nio.list_logs(root):
        rec = nio.read(path)
        t_truth, xy = rec.truth_t_s, rec.truth_xy_m
        w = rec.wifi
        scans = []
        for s, t in enumerate(w["scan_t_s"]):
            if len(t_truth) < 2 or t < t_truth[0] or t > t_truth[-1]:
                continue
            rows = np.flatnonzero(w["row_scan"] == s)
            aps = [names.setdefault(rec.bssids[a], len(names)) for a in w["row_ap"][rows]]
            x, y = np.interp(t, t_truth, xy[:, 0]), np.interp(t, t_truth, xy[:, 1])
            scans.append((float(t), float(x), float(y), aps, w["row_rss_dbm"][rows].tolist()))
        walks.append(scans)
    return walks, len(names)


def dense(scans, n_aps):
    m = np.full((len(scans), n_aps), np.nan)
    for i, s in enumerate(scans):
        m[i, s[3]] = s[4]
    return m


def run(walks, n_aps, method, cfg, links=3, max_dt_s=6.0):
    out = {}
    reasons = collections.Counter()
    for k, walk in enumerate(walks):
        train = [s for j, w in enumerate(walks) if j != k for s in w]
        rmap = RadioMap.from_dense(np.array([[s[1], s[2]] for s in train]), dense(train, n_aps), config=cfg)
        loc = WifiLocator(rmap, method, cfg)
        for i, s in enumerate(walk):
            lk = [(p[0], s[1] - p[1], s[2] - p[2]) for p in walk[max(0, i - links) : i] if s[0] - p[0] < max_dt_s]
            f = loc.locate(s[0], s[3], s[4], lk)
            reasons[f["reason"]] += 1
            err = np.hypot(f["x_m"] - s[1], f["y_m"] - s[2]) if f["x_m"] is not None else np.nan
            out[(k, i)] = (f["accepted"], err, f["cost"])
    return out, reasons


def stats(e):
    e = np.asarray(e)
    return (
        f"n {e.size:3d}  mean {e.mean():5.2f}  rms {np.sqrt(np.mean(e**2)):5.2f}  p50 {np.median(e):5.2f}  "
        f"p75 {np.percentile(e, 75):5.2f}  >10 m {np.mean(e > 10) * 100:4.1f} %"
    )


def main() -> None:
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("../shared/data/ilc2020-site2-F2")
    walks, n_aps = load(root)
    print(f"{len(walks)} walks, {sum(map(len, walks))} labelled scans, {n_aps} BSSIDs")
    print("\ndefault configuration (accepted fixes):")
    cfg = Config.default()
    for method in ("wifi", "wifi-diff", "wifi-profile"):
        res, reasons = run(walks, n_aps, method, cfg)
        e = [v[1] for v in res.values() if v[0]]
        print(f"  {method:13s} {stats(e)}   {dict(reasons)}")
    off = Config.from_toml(
        "[wifi]\nmax_best_rms_db = 0.0\nmax_best_diff_rms_db = 0.0\nuse_history_check = false\n"
        "use_rp_spread_check = false\naverage_scans_count = 1\n"
    )
    single, _ = run(walks, n_aps, "wifi", off)
    print("\ncriterion 3 (quality control off): error against the best RP's RMS difference per AP")
    r = np.array([(v[2], v[1]) for v in single.values() if np.isfinite(v[1])])
    edges = [0, 12, 14, 17, 19, 21, 1e9]
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (r[:, 0] >= lo) & (r[:, 0] < hi)
        if m.any():
            print(f"  {lo:4.0f}-{hi if hi < 1e9 else 'inf':>4} dB: n {m.sum():3d}  mean {r[m, 1].mean():6.1f} m  "
                  f">10 m {np.mean(r[m, 1] > 10) * 100:3.0f} %")
    prof, _ = run(walks, n_aps, "wifi-profile", off)
    ea = np.array([single[k][1] for k in single])
    eb = np.array([prof[k][1] for k in single])
    print("\nprofile against single scan (quality control off, no averaging):")
    print(f"  single  {stats(ea[np.isfinite(ea)])}")
    print(f"  profile {stats(eb[np.isfinite(eb)])}")
    print(f"  errors > 10 m removed {int(np.nansum((ea > 10) & (eb <= 10)))}, added {int(np.nansum((ea <= 10) & (eb > 10)))}")


if __name__ == "__main__":
    main()
