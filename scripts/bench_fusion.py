"""Speed and memory of the fusion engine on real data: structure 2 (and a few others) replayed over the longest
IPIN walk against a site map surveyed from the other IPIN walks.

    python scripts/bench_fusion.py [--data /work/shared/data] [--repeat 3]

Prints: the map (RPs, APs, build and prepare time), the replay time of each strategy and its real-time factor
(recording seconds per CPU second of the one thread that runs it, so other processes on a shared machine
do not count; the wall-clock figure is printed too; goal for structure 2 and for pf from nothing: at least 1000), the per-event cost of the
streaming engine seen from Python (p50/p99/max; includes the Python call, so an upper bound of the engine's
own cost, which `cargo bench -p indoornav-core --bench fusion` measures), and memory (resident set before and
after preparing the map and running the engine; budget for map + engine: 200 MB). The offline smoothed `pf`
(`smooth=True`) is timed and its peak memory shown beside the causal one.
"""

from __future__ import annotations

import argparse
import gc
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import indoornav
from indoornav import io
from indoornav.locate import Engine


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def peak_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def memory_child(db: str, log: str) -> None:
    """In a fresh process: resident memory of the map read and prepared plus one structure-2 engine run, above
    the interpreter, the package and the recording."""
    rec = io.read(log)
    gc.collect()
    base = rss_mb()
    prepared = indoornav.locate.prepare(indoornav.survey.load_site_map(db))
    mid = rss_mb()
    indoornav.locate(prepared, rec, "dr+wifi+mm@dr+wifi")
    after_h = rss_mb()
    indoornav.locate(prepared, rec, "pf", init="none")
    after_pf, peak_pf = rss_mb(), peak_mb()
    # Offline smoothing keeps the particles' past: its cost is the peak while it is held.
    indoornav.locate(prepared, rec, "pf", init="none", smooth=True)
    print(f"{base:.1f} {mid:.1f} {after_h:.1f} {after_pf:.1f} {peak_pf:.1f} {peak_mb():.1f}")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--memory-child":
        memory_child(argv[1], argv[2])
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="/work/shared/data")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--config", help="TOML file overriding some defaults")
    a = ap.parse_args(argv)
    config = indoornav.load_config(a.config) if a.config else None
    logs = io.list_logs(Path(a.data) / "ipin2023-floor0")
    recs = [io.read(p) for p in logs]
    longest = max(range(len(recs)), key=lambda i: recs[i].duration_s)
    rec = recs[longest]
    others = [r for i, r in enumerate(recs) if i != longest]
    print(f"longest IPIN walk: {Path(rec.path).name}, {rec.duration_s:.1f} s, device {rec.device}")

    t0 = time.perf_counter()
    site = indoornav.survey.build_site_map(others)
    t_build = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "site.db"
        indoornav.survey.save_site_map(site, db)
        t0 = time.perf_counter()
        prepared = indoornav.locate.prepare(indoornav.survey.load_site_map(db), config)
        t_prep = time.perf_counter() - t0
        out = subprocess.run(
            [sys.executable, __file__, "--memory-child", str(db), rec.path], capture_output=True, text=True, check=True
        )
        base, mid, after, after_pf, peak, peak_smooth = (float(v) for v in out.stdout.split())
    print(
        f"site map: {prepared.wifi_rp_count} WiFi RPs, {prepared.ap_count} APs, {prepared.mag_point_count} "
        f"magnetic points; survey {t_build:.2f} s; read + prepare {t_prep * 1000:.1f} ms"
    )

    names = ["dr", "dr+wifi", "mm@dr+wifi", "dr+wifi+mm@wifi", "dr+wifi+mm@dr+wifi", "pf"]
    runs = [(n, "truth", False) for n in names]
    runs.append(("pf", "none", False))  # the cold start: goal 1000x real time at the default particle count
    runs.append(("pf", "none", True))  # offline: the same run with the particles' past kept and smoothed
    for name, init, smooth in runs:
        best = cpu = float("inf")
        for _ in range(a.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            indoornav.locate(prepared, rec, name, config, init=init, smooth=smooth)
            best = min(best, time.perf_counter() - t0)
            cpu = min(cpu, time.process_time() - c0)
        print(
            f"replay {name + ' (' + init + (', smoothed' if smooth else '') + ')':28s} {best * 1000:8.1f} ms wall, {cpu * 1000:8.1f} ms CPU: "
            f"{rec.duration_s / cpu:8.0f}x real time on one core ({rec.duration_s / best:.0f}x by the wall clock)"
        )

    # Streaming from Python: every event pushed and timed alone.
    ev = []
    for t, v in zip(rec.gyro_t_s, rec.gyro_rps):
        ev.append((t, 0, tuple(v)))
    for t, v in zip(rec.accel_t_s, rec.accel_mps2):
        ev.append((t, 1, tuple(v)))
    for t, v in zip(rec.mag_t_s, rec.mag_ut):
        ev.append((t, 2, tuple(v)))
    w = rec.wifi
    for k, t in enumerate(w["scan_t_s"]):
        rows = np.flatnonzero(w["row_scan"] == k)
        ev.append((t, 3, [(rec.bssids[w["row_ap"][i]], float(w["row_rss_dbm"][i])) for i in rows]))
    ev.sort(key=lambda e: (e[0], e[1]))
    pose = indoornav._core.truth_start_pose(rec, config)
    eng = Engine(prepared, "dr+wifi+mm@dr+wifi", config, start_pose=pose, gyro_os_calibrated=len(rec.gyro_uncal_t_s) > 0)
    push = [eng.push_gyro, eng.push_accel, eng.push_mag]
    cost = np.empty(len(ev))
    clock = time.perf_counter_ns
    for i, (t, kind, v) in enumerate(ev):
        t0 = clock()
        if kind == 3:
            eng.push_wifi(t, v)
        else:
            push[kind](t, *v)
        cost[i] = clock() - t0
    eng.finish()
    us = cost / 1000.0
    wifi_us = us[[e[1] == 3 for e in ev]]
    print(
        f"streaming structure 2 from Python, {len(ev)} events: per event p50 {np.percentile(us, 50):.1f} us, "
        f"p99 {np.percentile(us, 99):.1f} us, max {us.max():.0f} us; WiFi scans p50 {np.percentile(wifi_us, 50):.0f} us"
    )
    print(
        f"memory (fresh process): {base:.0f} MB resident with the interpreter, the package and the recording; "
        f"+{mid - base:.1f} MB with the map read and prepared, +{after - base:.1f} MB after a structure-2 run "
        f"(map + engine; budget 200 MB), +{after_pf - base:.1f} MB after a pf run from nothing (budget 100 MB); "
        f"peak {peak:.0f} MB, {peak_smooth:.0f} MB with a smoothed pf run (offline; its past is freed after it)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
